"""Discrete blocks: unit delay, ..."""
from __future__ import annotations

from mbd.block import Block, Port
from mbd.blocks._common import opt_type
from mbd.types import DataType


class UnitDelay(Block):
    """``y[k] = x[k]``, ``x[k+1] = u[k]``, ``x[0] = initial``. No direct feedthrough.

    The state has the output type: ``dtype`` if given (then the input must have that type), else
    the input's type. ``initial`` is quantized to it (nearest)."""

    def __init__(self, initial: float = 0.0, dtype: "DataType | str | None" = None, name: str | None = None,
                 sample_time=None):
        super().__init__(name, sample_time)
        self.initial = float(initial)
        t = opt_type(dtype)
        self.inputs = [Port("u", t)]
        self.outputs = [Port("y", t)]
        self.feedthrough = set()

    def output(self, b, u):
        x = b.state("x", b.out_type("y"), self.initial)
        return {"y": b.read(x)}

    def update(self, b, u):
        x = b.state("x", b.out_type("y"), self.initial)
        b.update(x, u["u"])
__all__ = ["UnitDelay"]
