"""Math blocks: gain, sum, product, divide, abs, sign, min/max, saturation, dead zone, rate limiter,
relay, quantizer, data type conversion and float math functions.

Fixed-point rule common to all: the result is computed exactly (full precision), then converted
to the output type with the block's rounding (``rnd``, default floor) and overflow (``ovf``,
default saturate). Unless a block says otherwise its output type is ``dtype`` if given, else the
type of its first input. Inside a component simulated in float mode every fixed-point type is
double (and every parameter keeps its ideal value); the equations below then hold in double.

Inputs of multi-input blocks are named ``u1``, ``u2``, ...; single-input blocks have ``u``; every
block has one output ``y``.
"""
from __future__ import annotations

import math
from fractions import Fraction

from typing import TYPE_CHECKING

from mbd import fixpt
from mbd.block import Block, CheckContext, Checked, Port, SampleTimeLike
from mbd.blocks._common import (UFIX1, block_type, check_modes, compare_to_real, declared_in_type,
                                fail, real_number, representable)
from mbd.fixpt import Overflow, Rounding
from mbd.ir import FLOAT_FUNCTIONS
from mbd.types import BOOLEAN, DOUBLE, SINGLE, DataType, fixdt

if TYPE_CHECKING:
    from mbd.builder import Builder
    from mbd.ir import State, Var



class Gain(Block):
    """``y = k * u``.

    Fixed point: ``k`` is quantized offline to nearest with saturation, in ``param_type`` or, if
    not given, the 16-bit type of best precision for ``|k|`` (signed if ``k < 0``); the
    precision-loss diagnostic reports the relative error when it exceeds one LSB of that type. The
    product ``k_q * u`` is exact, then converted to ``dtype`` (default: the input type) with
    ``rnd``/``ovf``. ``tunable=True`` makes ``k`` a calibration parameter."""

    def __init__(self, k: float, dtype: "DataType | str | None" = None, param_type: "DataType | str | None" = None,
                 rnd: str = "floor", ovf: str = "saturate", tunable: bool = False, name: str | None = None,
                 sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.k = real_number(self, "gain k", k)
        self.param_type = block_type(self.path, "param_type", param_type)
        self.rnd, self.ovf = rnd, ovf
        self.tunable = tunable
        self.inputs = [Port("u")]
        self.outputs = [Port("y", block_type(self.path, "dtype", dtype))]
        if tunable:
            self.calibration("k", self.k, self.param_type)

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd, self.ovf)
        if self.param_type is not None:
            representable(self.path, "gain k", self.k, self.param_type)
        return Checked()

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        if self.tunable:
            k = b.param("k")
        else:
            out = b.out_type("y")
            # a floating-point gain keeps k in its own floating type: quantizing it to 16 bits
            # would only lose precision (and cost a mixed-type multiply)
            pt = self.param_type or (out if out.is_float else None)
            k = b.parameter("k", self.k, pt)
        return {"y": b.mul(k, u["u"], b.out_type("y"), self.rnd, self.ovf)}


class Sum(Block):
    """``y = s1*u1 + s2*u2 + ...`` for a sign string such as ``"+-"``.

    Fixed point: every input is first converted to the accumulator type ``acc_type`` (default:
    the output type) with ``rnd``/``ovf``; the terms are added left to right in the accumulator
    type (each partial sum converted with ``ovf``), and the accumulator is converted to the output
    type ``dtype`` (default: the first input's type). Inputs are named ``u1``, ``u2``, ..."""

    def __init__(self, signs: str = "++", dtype: "DataType | str | None" = None,
                 acc_type: "DataType | str | None" = None, rnd: str = "floor", ovf: str = "saturate",
                 name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        if not isinstance(signs, str) or not signs or any(c not in "+-" for c in signs):
            raise fail(self, f"Sum signs must be a non-empty string of '+' and '-', got {signs!r}")
        self.signs = signs
        self.acc_type = block_type(self.path, "acc_type", acc_type)
        self.rnd, self.ovf = rnd, ovf
        self.inputs = [Port(f"u{i + 1}") for i in range(len(signs))]
        self.outputs = [Port("y", block_type(self.path, "dtype", dtype))]

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd, self.ovf)
        return Checked()

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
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


class Product(Block):
    """Product and quotient of ``n = len(ops)`` inputs: ``y = u1 op2 u2 op3 u3 ...`` where ``ops``
    is a string of ``*`` and ``/`` (``"**"``: ``u1*u2``; ``"*/"``: ``u1/u2``; ``"/"``: ``1/u1``).

    Evaluated left to right. Every binary step is computed exactly and rounded **once** to the
    output type ``dtype`` (default: the type of ``u1``) with ``rnd``/``ovf`` (the intermediate
    results of a fixed-point product of more than two inputs are in the output type, as in
    Simulink). So with two inputs ``y = convert(u1 * u2)`` or ``y = convert(u1 / u2)`` exactly,
    and each further input adds one rounding. A leading ``/`` is ``1 / u1`` (1 is exact).
    Division follows the IR's ``div``: rounded once; a division by zero gives the maximum of the
    output type for a positive dividend, the minimum for a negative one, 0 for ``0/0`` in fixed
    point, and IEEE 754 (``+-inf``, NaN) in floating point. A single ``*`` input is
    ``y = convert(u1)``."""

    def __init__(self, ops: str = "**", dtype: "DataType | str | None" = None, rnd: str = "floor",
                 ovf: str = "saturate", name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        if not isinstance(ops, str) or not ops or any(c not in "*/" for c in ops):
            raise fail(self, f"Product ops must be a non-empty string of '*' and '/', got {ops!r}")
        self.ops = ops
        self.rnd, self.ovf = rnd, ovf
        self.inputs = [Port(f"u{i + 1}") for i in range(len(ops))]
        self.outputs = [Port("y", block_type(self.path, "dtype", dtype))]

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd, self.ovf)
        return Checked()

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        out, r, o = b.out_type("y"), self.rnd, self.ovf
        if self.ops[0] == "*":
            acc = u["u1"]
            if len(self.ops) == 1:
                acc = b.convert(acc, out, r, o)
        else:
            acc = b.div(b.const(1, UFIX1, "one"), u["u1"], out, r, o)
        for i, op in enumerate(self.ops[1:], start=2):
            acc = (b.mul if op == "*" else b.div)(acc, u[f"u{i}"], out, r, o)
        return {"y": acc}


class Divide(Product):
    """``y = u1 / u2``: :class:`Product` with ``ops="*/"`` (rounded once to the output type, default
    ``u1``'s type; division by zero as the IR's ``div`` defines it)."""

    def __init__(self, dtype: "DataType | str | None" = None, rnd: str = "floor", ovf: str = "saturate",
                 name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__("*/", dtype, rnd, ovf, name, sample_time)


class Abs(Block):
    """``y = |u|`` exactly, converted to ``dtype`` (default: the input type) with ``rnd``/``ovf``; so
    ``|min|`` of a signed type saturates to its maximum (or wraps) unless the output is wider."""

    def __init__(self, dtype: "DataType | str | None" = None, rnd: str = "floor", ovf: str = "saturate",
                 name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.rnd, self.ovf = rnd, ovf
        self.inputs = [Port("u")]
        self.outputs = [Port("y", block_type(self.path, "dtype", dtype))]

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd, self.ovf)
        return Checked()

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        return {"y": b.abs(u["u"], b.out_type("y"), self.rnd, self.ovf)}


class Sign(Block):
    """``y = +1`` if ``u > 0``, ``-1`` if ``u < 0``, else ``u`` itself (that is 0, or NaN for a NaN
    floating input), in ``dtype`` (default: the input type).

    The constants are quantized to nearest with saturation: in an unsigned type -1 becomes 0, and
    in a type whose range ends below 1 (``ufix8_En8``) +1 becomes its maximum."""

    def __init__(self, dtype: "DataType | str | None" = None, name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.inputs = [Port("u")]
        self.outputs = [Port("y", block_type(self.path, "dtype", dtype))]

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        x, t = u["u"], b.out_type("y")
        zero = b.const(0, x.type)
        rest = b.convert(x, t, "nearest", "saturate")  # only used when x is 0 or NaN: exact
        neg = b.select(b.cmp("<", x, zero), b.const(-1, t, "minus_one"), rest)
        return {"y": b.select(b.cmp(">", x, zero), b.const(1, t, "one"), neg)}


class MinMax(Block):
    """``y = min(u1, ..., un)`` (``kind="min"``) or ``max`` of the **exact** real values of the
    inputs, converted to ``dtype`` (default: ``u1``'s type) with ``rnd``/``ovf``.

    Inputs of different fixed-point types are compared exactly (across binary points) before
    anything is rounded; on a tie the first input wins. If any input is floating point, every
    input is converted to double (exact for fixed point) and the min/max is taken in double: NaN
    if any input is NaN."""

    def __init__(self, kind: str = "min", n: int = 2, dtype: "DataType | str | None" = None,
                 rnd: str = "floor", ovf: str = "saturate", name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        if kind not in ("min", "max"):
            raise fail(self, f"MinMax kind must be 'min' or 'max', got {kind!r}")
        if not isinstance(n, int) or n < 1:
            raise fail(self, f"MinMax needs n >= 1 inputs, got {n!r}")
        self.kind, self.n = kind, n
        self.rnd, self.ovf = rnd, ovf
        self.inputs = [Port(f"u{i + 1}") for i in range(n)]
        self.outputs = [Port("y", block_type(self.path, "dtype", dtype))]

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd, self.ovf)
        return Checked()

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        out, r, o = b.out_type("y"), self.rnd, self.ovf
        xs = [u[f"u{i + 1}"] for i in range(self.n)]
        pick = b.min if self.kind == "min" else b.max
        if self.n == 1:
            return {"y": b.convert(xs[0], out, r, o)}
        types = {x.type for x in xs}
        if any(t.is_float for t in types) or len(types) == 1:
            common = xs[0].type if len(types) == 1 else (SINGLE if types == {SINGLE} else DOUBLE)
            xs = [b.convert(x, common) for x in xs]  # exact: fixed point of <= 32 bits fits a double
            acc = xs[0]
            for x in xs[1:]:
                acc = pick(acc, x, common, r, o)
            return {"y": b.convert(acc, out, r, o)}
        if self.n == 2:
            return {"y": pick(xs[0], xs[1], out, r, o)}
        # mixed fixed-point types: input i wins iff it beats every earlier input strictly and every
        # later one or ties; compared exactly, then only the winner is converted.
        strict, loose = ("<", "<=") if self.kind == "min" else (">", ">=")
        conv = [b.convert(x, out, r, o) for x in xs]
        y = conv[-1]
        for i in range(self.n - 2, -1, -1):
            wins: Var | None = None
            for j, x in enumerate(xs):
                if j == i:
                    continue
                c = b.cmp(strict if j < i else loose, xs[i], x)
                wins = c if wins is None else b.and_(wins, c)
            assert wins is not None  # n >= 3: every input has another to beat
            y = b.select(wins, conv[i], y)
        return {"y": y}


class Saturation(Block):
    """``y = min(max(u', lower), upper)`` where ``u' = convert(u)`` to the output type ``dtype``
    (default: the input type) with ``rnd`` and saturation; the limits are quantized to the output
    type (nearest, saturating). Since rounding is monotonic this equals the exact clamp of ``u``
    converted once."""

    def __init__(self, lower: float, upper: float, dtype: "DataType | str | None" = None, rnd: str = "floor",
                 name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.lower = real_number(self, "lower", lower)
        self.upper = real_number(self, "upper", upper)
        if not self.lower <= self.upper:
            raise fail(self, f"Saturation needs lower <= upper, got [{lower}, {upper}]")
        self.rnd = rnd
        self.inputs = [Port("u")]
        self.outputs = [Port("y", block_type(self.path, "dtype", dtype))]

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd)
        return Checked()

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        t = b.out_type("y")
        x = b.convert(u["u"], t, self.rnd, "saturate")
        # limits are parameters of the output type: one outside its range is an error, not a clamp
        declared = b.declared_out_type("y")
        lo, hi = b.parameter("lower", self.lower, declared), b.parameter("upper", self.upper, declared)
        return {"y": b.min(b.max(x, lo, t), hi, t)}


class DeadZone(Block):
    """``y = u - upper`` if ``u > upper``, ``y = u - lower`` if ``u < lower``, else ``y = 0``.

    ``lower <= upper`` are quantized to the **input** type (nearest); they must lie in its range.
    The comparisons and differences use the quantized limits (so ``y`` is continuous at the
    limits), each difference exact, then converted to ``dtype`` (default: the input type) with
    ``rnd``/``ovf``."""

    def __init__(self, lower: float, upper: float, dtype: "DataType | str | None" = None, rnd: str = "floor",
                 ovf: str = "saturate", name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.lower, self.upper = lower, upper
        self.rnd, self.ovf = rnd, ovf
        self.inputs = [Port("u")]
        self.outputs = [Port("y", block_type(self.path, "dtype", dtype))]

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd, self.ovf)
        lower = real_number(self, "lower", self.lower)
        upper = real_number(self, "upper", self.upper)
        if not lower <= upper:
            raise fail(self, f"DeadZone needs lower <= upper, got [{lower}, {upper}]")
        return Checked({"lower": lower, "upper": upper})

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        x, t = u["u"], b.out_type("y")
        tin = declared_in_type(b, "u")
        lo = b.parameter("lower", b.structural("lower"), tin)
        hi = b.parameter("upper", b.structural("upper"), tin)
        below = b.select(b.cmp("<", x, lo), b.sub(x, lo, t, self.rnd, self.ovf), b.const(0, t))
        return {"y": b.select(b.cmp(">", x, hi), b.sub(x, hi, t, self.rnd, self.ovf), below)}


class RateLimiter(Block):
    """Discrete rate limiter, slew rates in output units per second.

    With ``Ts`` the block's sample period, ``R = rising * Ts`` and ``F = falling * Ts`` (``rising >= 0
    >= falling``):

        ``y[k] = y[k-1] + clamp(u[k] - y[k-1], F, R)  =  clamp(u[k], y[k-1] + F, y[k-1] + R)``

    evaluated in the second form (so ``y[k] == u[k]`` exactly when the rate is within the limits),
    with ``y[-1] = initial``. State update order: at each sample hit the output ``y[k]`` is computed
    from the state ``y[k-1]`` and the current input ``u[k]`` (direct feedthrough); the update phase
    then stores ``y[k]`` as the new state.

    Fixed point: the output (and state) type is ``dtype`` (default: the input type); ``R`` and
    ``F`` are quantized offline to it (nearest; a nonzero slope that quantizes to 0 is an error),
    ``y[k-1] + F`` and ``y[k-1] + R`` are then exact up to saturation, and ``u`` is converted with
    ``rnd`` and saturation. Since saturation and rounding are monotonic, the result equals the exact
    formula converted once to the output type. Overflow is always saturate.

    ``Ts`` is the block's resolved sample period (its own discrete ``sample_time``, the rate it
    inherits from its inputs, or its component's period); a RateLimiter that resolves to a
    continuous or constant rate is a ParameterError naming its path."""

    def __init__(self, rising: float, falling: float, initial: float = 0.0,
                 dtype: "DataType | str | None" = None, rnd: str = "floor", name: str | None = None,
                 sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.rising, self.falling, self.initial = rising, falling, initial
        self.rnd = rnd
        self.inputs = [Port("u")]
        self.outputs = [Port("y", block_type(self.path, "dtype", dtype))]

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd)
        v = {what: real_number(self, what, getattr(self, what)) for what in ("rising", "falling", "initial")}
        if v["rising"] < 0:
            raise fail(self, f"rising slew rate must be >= 0, got {v['rising']!r}")
        if v["falling"] > 0:
            raise fail(self, f"falling slew rate must be <= 0, got {v['falling']!r}")
        return Checked(v)

    def _limited(self, b: Builder, x: Var) -> tuple[State, Var]:
        t = b.out_type("y")
        ts = b.period
        declared = b.declared_out_type("y")
        steps = {}
        for what in ("rising", "falling"):
            rate = b.structural(what)
            step = rate * ts
            if declared.is_fixed and step != 0 and fixpt.quantize(step, declared) == 0:
                raise fail(self, f"{what} * Ts = {step!r} quantizes to 0 in {declared.name}; "
                           "use a finer output type")
            steps[what] = b.parameter(f"{what} * Ts", step, declared)
        state = b.state("y", t, b.structural("initial"))
        prev = b.read(state)
        hi = b.add(prev, steps["rising"], t, self.rnd, "saturate")
        lo = b.add(prev, steps["falling"], t, self.rnd, "saturate")
        xin = b.convert(x, t, self.rnd, "saturate")
        return state, b.min(b.max(xin, lo, t), hi, t)

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        state, y = self._limited(b, u["u"])
        b.keep((state, y))
        return {"y": y}

    def update(self, b: Builder, u: dict[str, Var]) -> None:
        state, y = b.kept()
        b.update(state, y)


class Relay(Block):
    """On/off relay with hysteresis.

    The state ``on`` (boolean, initially off) remembers the last decision. At each sample hit

        ``on[k] = 1 if u[k] >= on_point;  0 if u[k] <= off_point;  on[k-1] otherwise``

    (``on_point >= off_point``; when they are equal, ``u == on_point`` switches on), compared
    exactly on the real values of ``u`` and the points. The output is ``y[k] = on_value`` if
    ``on[k]`` else ``off_value``, in ``dtype`` (default: the input type), the values quantized to
    nearest and required to be in range. State update order: the output is computed from the state
    ``on[k-1]`` and the current input ``u[k]`` (direct feedthrough); the update phase then stores
    ``on[k]``. The relay needs a discrete rate (its own, inherited, or its component's); one that
    resolves to a continuous or constant rate is a ParameterError naming its path."""

    def __init__(self, on_point: float, off_point: float, on_value: float = 1.0, off_value: float = 0.0,
                 dtype: "DataType | str | None" = None, name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.on_point, self.off_point, self.on_value, self.off_value = on_point, off_point, on_value, off_value
        self.inputs = [Port("u")]
        self.outputs = [Port("y", block_type(self.path, "dtype", dtype))]

    def check(self, ctx: CheckContext) -> Checked:
        v = {what: real_number(self, what, getattr(self, what))
             for what in ("on_point", "off_point", "on_value", "off_value")}
        if v["on_point"] < v["off_point"]:
            raise fail(self, f"Relay needs on_point >= off_point, got {v['on_point']} < {v['off_point']}")
        return Checked(v)

    def _decide(self, b: Builder, x: Var) -> tuple[State, Var]:
        _ = b.period  # raises ParameterError unless the relay resolved to a discrete rate
        state = b.state("on", BOOLEAN, 0.0)
        prev = b.read(state)
        switch_on = compare_to_real(b, ">=", x, b.structural("on_point"))
        switch_off = compare_to_real(b, "<=", x, b.structural("off_point"))
        return state, b.or_(switch_on, b.and_(b.not_(switch_off), prev), hint="on")

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        declared = b.declared_out_type("y")
        state, on = self._decide(b, u["u"])
        b.keep((state, on))
        on_value = b.parameter("on_value", b.structural("on_value"), declared)
        off_value = b.parameter("off_value", b.structural("off_value"), declared)
        return {"y": b.select(on, on_value, off_value)}

    def update(self, b: Builder, u: dict[str, Var]) -> None:
        state, on = b.kept()
        b.update(state, on)


class Quantizer(Block):
    """``y = q * round(u / q)`` with ``round`` half away from zero, ``q = interval > 0``.

    Floating-point input: ``u / q`` in double, rounded half away from zero exactly (values of
    magnitude ``>= 2**52``, infinities and NaN are passed through: they are already integers or
    not numbers), times ``q``, then converted to ``dtype`` (default: the input type) with
    ``rnd``/``ovf``.

    Fixed-point input: ``q`` is quantized offline to ``param_type`` (default: the 16-bit unsigned
    type of best precision for ``q``, nearest) and ``q_q`` is used throughout. ``n = round(u / q_q)``
    is the exact quotient rounded once (mode ``round``) into a signed integer wide enough for every
    input value (an error if that needs more than 32 bits), then ``y = n * q_q`` exactly, converted
    to ``dtype`` with ``rnd``/``ovf``."""

    _BIG = 2.0 ** 52  # every double of at least this magnitude is an integer

    def __init__(self, interval: float, dtype: "DataType | str | None" = None,
                 param_type: "DataType | str | None" = None, rnd: str = "floor", ovf: str = "saturate",
                 name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.interval = interval
        self.param_type = block_type(self.path, "param_type", param_type)
        self.rnd, self.ovf = rnd, ovf
        self.inputs = [Port("u")]
        self.outputs = [Port("y", block_type(self.path, "dtype", dtype))]

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd, self.ovf)
        interval = real_number(self, "interval", self.interval)
        if interval <= 0:
            raise fail(self, f"quantization interval must be positive, got {interval!r}")
        if self.param_type is not None:
            representable(self.path, "interval", interval, self.param_type)
        return Checked({"interval": interval})

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        x, out = u["u"], b.out_type("y")
        interval = b.structural("interval")
        if x.type.is_float:
            return {"y": self._float(b, x, out, interval)}
        pt = self.param_type or fixpt.best_precision_type(interval, 16, signed=False)
        q_real = fixpt.quantize_parameter(interval, pt, name=f"{self.path}: interval").quantized
        if q_real <= 0:
            raise fail(self, f"interval {interval!r} quantizes to {q_real!r} in {pt.name}")
        tin = x.type
        biggest = max(abs(tin.min_real), abs(tin.max_real))
        word = math.ceil(Fraction(biggest) / Fraction(q_real)).bit_length() + 1
        if word > 32:
            raise fail(self, f"round(u / {q_real!r}) for u in {tin.name} needs a {word}-bit integer "
                       "(more than 32 bits); use a larger interval")
        q = b.parameter("interval", interval, pt)
        n = b.div(x, q, fixdt(True, max(word, 2), 0), Rounding.ROUND, Overflow.SATURATE, hint="n")
        return {"y": b.mul(n, q, out, self.rnd, self.ovf)}

    def _float(self, b: Builder, x: Var, out: DataType, interval: float) -> Var:
        q = b.const_stored(interval, DOUBLE, "interval")
        ratio = b.div(x, q, DOUBLE, hint="ratio")
        mag = b.abs(ratio, DOUBLE)
        small = b.cmp("<", mag, b.const(self._BIG, DOUBLE))
        safe = b.select(small, mag, b.const(0.0, DOUBLE))  # floor() only sees finite values
        whole = b.call("floor", safe)
        half_up = b.cmp(">=", b.sub(safe, whole, DOUBLE), b.const(0.5, DOUBLE))
        rounded = b.select(half_up, b.add(whole, b.const(1.0, DOUBLE), DOUBLE), whole)
        rounded = b.select(small, rounded, mag)
        signed = b.select(b.cmp("<", ratio, b.const(0.0, DOUBLE)), b.neg(rounded, DOUBLE), rounded)
        return b.convert(b.mul(signed, q, DOUBLE), out, self.rnd, self.ovf)


class DataTypeConversion(Block):
    """``y = convert(u)`` to ``dtype``: the real value of ``u`` rounded with ``rnd`` (default floor)
    and fitted with ``ovf`` (default saturate) into ``dtype`` (the conversion of the spec, R5: a
    float to fixed conversion saturates infinities and maps NaN to 0; to boolean, nonzero is 1).
    This is the explicit conversion a type-mismatch error asks for. Real-world-value mode only."""

    def __init__(self, dtype: "DataType | str", rnd: str = "floor", ovf: str = "saturate",
                 name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        t = block_type(self.path, "dtype", dtype)
        if t is None:
            raise fail(self, "DataTypeConversion needs an output dtype")
        self.dtype = t
        self.rnd, self.ovf = rnd, ovf
        self.inputs = [Port("u")]
        self.outputs = [Port("y", t)]

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd, self.ovf)
        return Checked()

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        return {"y": b.convert(u["u"], b.out_type("y"), self.rnd, self.ovf)}


class MathFunction(Block):
    """``y = func(u)`` or ``y = func(u1, u2)`` for a floating-point math function:
    ``sqrt exp log sin cos tan tanh atan`` (one input ``u``) and ``atan2 pow`` (``atan2(u1, u2)``,
    ``pow(u1, u2) = u1**u2``; two inputs).

    The function is evaluated in floating point with C99 ``<math.h>`` semantics and no exceptions
    (``sqrt(-1)`` and ``log(-1)`` are NaN, ``log(0)`` is ``-inf``). A fixed-point input is converted
    exactly to double first, so in a fixed-point component the function still runs in double. All
    inputs ``single``: evaluated in single; otherwise in double. The result is converted to
    ``dtype`` (default: ``single`` if every input is single, else ``double``) with ``rnd``/``ovf``."""

    FUNCTIONS = tuple(f for f in FLOAT_FUNCTIONS if f not in ("floor", "ceil"))

    def __init__(self, func: str, dtype: "DataType | str | None" = None, rnd: str = "floor",
                 ovf: str = "saturate", name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        if func not in self.FUNCTIONS:
            raise fail(self, f"unknown math function {func!r}; expected one of {', '.join(self.FUNCTIONS)}")
        self.func = func
        self.rnd, self.ovf = rnd, ovf
        self.dtype = block_type(self.path, "dtype", dtype)
        n = FLOAT_FUNCTIONS[func]
        self.inputs = [Port("u")] if n == 1 else [Port(f"u{i + 1}") for i in range(n)]
        self.outputs = [Port("y", self.dtype)]

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd, self.ovf)
        return Checked()

    def output_types(self, input_types: dict[str, DataType | None]) -> dict[str, DataType | None]:
        if self.dtype is not None:
            return {"y": self.dtype}
        ts = [input_types.get(p.name) for p in self.inputs]
        if any(t is None for t in ts):
            return {"y": None}
        return {"y": SINGLE if all(t == SINGLE for t in ts) else DOUBLE}

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        r = b.call(self.func, *(u[p.name] for p in self.inputs))
        return {"y": b.convert(r, b.out_type("y"), self.rnd, self.ovf)}


__all__ = ["Gain", "Sum", "Product", "Divide", "Abs", "Sign", "MinMax", "Saturation", "DeadZone",
           "RateLimiter", "Relay", "Quantizer", "DataTypeConversion", "MathFunction"]
