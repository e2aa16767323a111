"""Sources: constant, step, ..."""
from __future__ import annotations

from mbd.block import Block, Port
from mbd.blocks._common import opt_type, representable
from mbd.types import DOUBLE, DataType


class Constant(Block):
    """``y = value``, quantized to ``dtype`` (default double) to nearest; constant sample time.
    ``tunable=True`` makes the value a calibration parameter."""

    def __init__(self, value: float, dtype: "DataType | str | None" = None, tunable: bool = False,
                 name: str | None = None, sample_time=None):
        super().__init__(name, sample_time)
        self.value = float(value)
        self.dtype = opt_type(dtype) or DOUBLE
        self.tunable = tunable
        self.outputs = [Port("y", self.dtype)]
        if tunable:
            self.calibration("value", self.value, self.dtype)

    def check(self) -> None:
        representable(self.path, "value", self.value, self.dtype)

    def output(self, b, u):
        if self.tunable:
            return {"y": b.param("value")}
        return {"y": b.const(self.value, b.out_type("y"))}


class Step(Block):
    """``y = initial`` for ``t < time``, ``final`` from ``t >= time`` on (t in seconds)."""

    time_dependent = True

    def __init__(self, time: float = 1.0, initial: float = 0.0, final: float = 1.0,
                 dtype: "DataType | str | None" = None, name: str | None = None, sample_time=None):
        super().__init__(name, sample_time)
        self.step_time, self.initial, self.final = float(time), float(initial), float(final)
        self.outputs = [Port("y", opt_type(dtype) or DOUBLE)]

    def output(self, b, u):
        t = b.out_type("y")
        now = b.time()
        cond = b.cmp(">=", now, b.const(self.step_time, DOUBLE))
        return {"y": b.select(cond, b.const(self.final, t), b.const(self.initial, t))}
__all__ = ["Constant", "Step"]
