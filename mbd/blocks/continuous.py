"""Continuous blocks, for plants (always double; not allowed inside components)."""
from __future__ import annotations

from mbd.block import CONTINUOUS, Block, Port
from mbd.types import DOUBLE


class Integrator(Block):
    """``y = x``, ``dx/dt = u``, ``x(0) = initial``. No direct feedthrough."""

    continuous_states = True

    def __init__(self, initial: float = 0.0, name: str | None = None, unit: str | None = None):
        super().__init__(name, CONTINUOUS)
        self.initial = float(initial)
        self.inputs = [Port("u")]
        self.outputs = [Port("y", DOUBLE, unit)]
        self.feedthrough = set()

    def output(self, b, u):
        return {"y": b.read(b.state("x", DOUBLE, self.initial, kind="continuous"))}

    def derivatives(self, b, u):
        b.derivative(b.state("x", DOUBLE, self.initial, kind="continuous"), u["u"])
__all__ = ["Integrator"]
