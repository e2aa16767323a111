"""Math blocks: gain, sum, saturation, ...

Fixed-point rule common to all: the result is computed exactly (full precision), then converted
to the output type with the block's rounding (``rnd``, default floor) and overflow (``ovf``,
default saturate). Inside a component simulated in float mode every fixed-point type is double.
"""
from __future__ import annotations

from mbd import fixpt
from mbd.block import Block, Port
from mbd.blocks._common import check_modes, opt_type, representable
from mbd.errors import ParameterError
from mbd.types import DataType


class Gain(Block):
    """``y = k * u``.

    Fixed point: ``k`` is quantized offline to nearest with saturation, in ``param_type`` or, if
    not given, the 16-bit type of best precision for ``|k|`` (signed if ``k < 0``); the
    precision-loss diagnostic reports the relative error when it exceeds one LSB of that type. The
    product ``k_q * u`` is exact, then converted to ``dtype`` (default: the input type) with
    ``rnd``/``ovf``. ``tunable=True`` makes ``k`` a calibration parameter."""

    def __init__(self, k: float, dtype: "DataType | str | None" = None, param_type: "DataType | str | None" = None,
                 rnd: str = "floor", ovf: str = "saturate", tunable: bool = False, name: str | None = None,
                 sample_time=None):
        super().__init__(name, sample_time)
        self.k = float(k)
        self.param_type = opt_type(param_type)
        self.rnd, self.ovf = rnd, ovf
        self.tunable = tunable
        self.inputs = [Port("u")]
        self.outputs = [Port("y", opt_type(dtype))]
        if tunable:
            self.calibration("k", self.k, self.param_type)

    def check(self) -> None:
        check_modes(self.path, self.rnd, self.ovf)
        if self.param_type is not None:
            representable(self.path, "gain k", self.k, self.param_type)

    def output(self, b, u):
        if self.tunable:
            k = b.param("k")
        else:
            pt = self.param_type or fixpt.best_precision_type(self.k, 16)
            k = b.const(self.k, pt, hint="k")
        return {"y": b.mul(k, u["u"], b.out_type("y"), self.rnd, self.ovf)}


class Sum(Block):
    """``y = s1*u1 + s2*u2 + ...`` for a sign string such as ``"+-"``.

    Fixed point: every input is first converted to the accumulator type ``acc_type`` (default:
    the output type) with ``rnd``/``ovf``; the terms are added left to right in the accumulator
    type (each partial sum converted with ``ovf``), and the accumulator is converted to the output
    type ``dtype`` (default: the first input's type). Inputs are named ``u1``, ``u2``, ..."""

    def __init__(self, signs: str = "++", dtype: "DataType | str | None" = None,
                 acc_type: "DataType | str | None" = None, rnd: str = "floor", ovf: str = "saturate",
                 name: str | None = None, sample_time=None):
        super().__init__(name, sample_time)
        if not signs or any(c not in "+-" for c in signs):
            raise ParameterError(f"Sum signs must be a non-empty string of '+' and '-', got {signs!r}")
        self.signs = signs
        self.acc_type = opt_type(acc_type)
        self.rnd, self.ovf = rnd, ovf
        self.inputs = [Port(f"u{i + 1}") for i in range(len(signs))]
        self.outputs = [Port("y", opt_type(dtype))]

    def check(self) -> None:
        check_modes(self.path, self.rnd, self.ovf)

    def output(self, b, u):
        out = b.out_type("y")
        acc = b.t(self.acc_type) if self.acc_type is not None else out
        terms = [b.convert(u[f"u{i + 1}"], acc, self.rnd, self.ovf) for i in range(len(self.signs))]
        if self.signs[0] == "+":
            total = terms[0]
        else:
            total = b.neg(terms[0], acc, self.rnd, self.ovf)
        for sign, term in zip(self.signs[1:], terms[1:]):
            total = (b.add if sign == "+" else b.sub)(total, term, acc, self.rnd, self.ovf)
        return {"y": b.convert(total, out, self.rnd, self.ovf)}


class Saturation(Block):
    """``y = min(max(u, lower), upper)``. The limits are quantized to the output type (nearest);
    the output type defaults to the input type, and ``u`` is converted to it with ``rnd``."""

    def __init__(self, lower: float, upper: float, dtype: "DataType | str | None" = None, rnd: str = "floor",
                 name: str | None = None, sample_time=None):
        super().__init__(name, sample_time)
        if not lower <= upper:
            raise ParameterError(f"Saturation needs lower <= upper, got [{lower}, {upper}]")
        self.lower, self.upper = float(lower), float(upper)
        self.rnd = rnd
        self.inputs = [Port("u")]
        self.outputs = [Port("y", opt_type(dtype))]

    def output(self, b, u):
        t = b.out_type("y")
        x = b.convert(u["u"], t, self.rnd, "saturate")
        lo, hi = b.const(self.lower, t, "lower"), b.const(self.upper, t, "upper")
        return {"y": b.min(b.max(x, lo, t), hi, t)}
__all__ = ["Gain", "Sum", "Saturation"]
