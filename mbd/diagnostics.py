"""Run-time diagnostics of MIL-fixed, as Simulink's "Data Validity" diagnostics give them.

Four kinds (:class:`DiagnosticKind`):

* ``saturation``: an op with ``ovf="saturate"`` (a lookup table's output too, R14) whose exact
  result, after rounding to the output type and before the overflow step (``docs/fixed-point.md``
  R4-R8), lies outside the output type's range, so that the result was clamped;
* ``wrap``: the same with ``ovf="wrap"``: the result was taken modulo ``2**word`` and changed;
* ``division_by_zero``: a ``div`` op with a fixed-point or boolean operand or result whose
  divisor was 0 (its result follows R8's rule: the extreme of the output type, or 0). A division
  of doubles by doubles gives IEEE's ``inf``/``nan`` and is not counted;
* ``precision_loss``: a block or calibration parameter whose quantization into its type has a
  relative error above a threshold (:class:`DiagnosticsConfig` ``precision_tolerance``; by
  default one LSB of the type relative to its full scale, ``mbd.fixpt.QuantizedParameter.lossy``).

The first three are counted while the simulation runs: with diagnostics on, the Python backend
wraps the closure of every fixed-point op that can overflow or divide by zero
(:meth:`Monitor.instrument`), and each event is counted on the op, attributed to the op's block
path and its destination signal. The check takes its condition from the exact result of
``mbd.fixpt``'s semantics before the overflow step (:func:`pre_overflow`), so a result that
merely lands on the type's limit is not a saturation. An op whose operand ranges provably keep
the result in range is not wrapped at all (the same range argument ``mbd.fixpt`` uses to leave
out the overflow step). With diagnostics off nothing is wrapped: the generated code is the
uninstrumented one.

What each :class:`FixedPointDiagnostic` holds: the kind, the block path, the signal, the
destination type, ``count`` (the evaluations of the op that had the event; an op evaluated once,
a constant or a folded constant expression, counts once), ``first_time`` (the time of the tick of
the first event, in seconds; None for a component stepped on its own), and ``worst``, the exact
result furthest out of range, in real-world units (``+-inf`` for an infinite double converted to
fixed point; None for a division by zero and a precision loss).

Each kind has an action (:class:`Action`): ``off`` (not checked, no cost), ``record`` (in the
result only), ``warn`` (in the result and as a Python warning of the kind's category,
:class:`mbd.errors.FixedPointWarning`) or ``error`` (the run stops at the first event with
:class:`mbd.errors.FixedPointDiagnosticError`; a precision loss stops it before it starts). The
default is ``warn`` for every kind, as Simulink's defaults for "Saturate on overflow", "Wrap on
overflow" and "Detect precision loss" are warnings; division by zero is a warning too, because in
fixed point it saturates silently.
"""
from __future__ import annotations

import bisect
import math
import operator
import sys
import warnings
from dataclasses import dataclass, fields, replace
from enum import StrEnum
from typing import TYPE_CHECKING, Any, Callable, Mapping

from mbd import fixpt
from mbd.errors import (DivisionByZeroWarning, FixedPointDiagnosticError, FixedPointWarning, ParameterError,
                        PrecisionLossWarning, SaturationWarning, WrapWarning)
from mbd.types import DataType

if TYPE_CHECKING:
    from mbd.compiler import Program
    from mbd.ir import Op

__all__ = ["DiagnosticEvent", "Action", "DiagnosticKind", "DiagnosticsConfig", "FixedPointDiagnostic", "Monitor", "pre_overflow",
           "precision_diagnostics", "report"]


class DiagnosticEvent(Exception):
    """Raised by an instrumented closure while the backend folds constants
    (:attr:`Monitor.folding`): the op had an event, so it is not folded but left to run, and be
    counted, at every evaluation. Never escapes the backend."""


class Action(StrEnum):
    """What a diagnostic does: ``off``, ``record``, ``warn`` or ``error`` (see the module docstring)."""

    OFF = "off"
    RECORD = "record"
    WARN = "warn"
    ERROR = "error"


class DiagnosticKind(StrEnum):
    SATURATION = "saturation"
    WRAP = "wrap"
    DIVISION_BY_ZERO = "division_by_zero"
    PRECISION_LOSS = "precision_loss"


#: the warning category of each kind
WARNING_CATEGORY: dict[DiagnosticKind, type[FixedPointWarning]] = {
    DiagnosticKind.SATURATION: SaturationWarning, DiagnosticKind.WRAP: WrapWarning,
    DiagnosticKind.DIVISION_BY_ZERO: DivisionByZeroWarning, DiagnosticKind.PRECISION_LOSS: PrecisionLossWarning}

_RUNTIME_KINDS = (DiagnosticKind.SATURATION, DiagnosticKind.WRAP, DiagnosticKind.DIVISION_BY_ZERO)


def _action(value: Any, key: str | None = None) -> Action:
    """``value`` as an action; a ParameterError naming ``diagnostics`` (and the mapping's ``key``,
    when it is one) otherwise."""
    try:
        return Action(value)
    except (ValueError, TypeError):
        where = "diagnostics" if key is None else f"diagnostics: {key}"
        raise ParameterError(f"{where}: unknown action {value!r}; expected one of "
                             f"{', '.join(Action)}", field=key or "diagnostics") from None


@dataclass(frozen=True)
class DiagnosticsConfig:
    """The action of each diagnostic kind, and the precision-loss threshold.

    ``precision_tolerance``: a parameter is reported when the relative error of its quantization
    exceeds it; None (the default) takes one LSB of the parameter's type relative to its full
    scale, ``2**-(W-1)`` signed, ``2**-W`` unsigned (``QuantizedParameter.relative_lsb``)."""

    saturation: Action = Action.WARN
    wrap: Action = Action.WARN
    division_by_zero: Action = Action.WARN
    precision_loss: Action = Action.WARN
    precision_tolerance: float | None = None

    @classmethod
    def of(cls, spec: "DiagnosticsConfig | str | Mapping[str, Any] | None") -> "DiagnosticsConfig":
        """A config from what ``simulate(diagnostics=...)`` takes: a config; one action for every
        kind (``"warn"``, ``"record"``, ``"error"``, ``"off"``); None (the defaults); or a mapping
        of kind -> action (the kinds it leaves out keep ``warn``), optionally with
        ``"precision_tolerance"`` and ``"default"`` (the action of the kinds not named)."""
        if spec is None:
            return cls()
        if isinstance(spec, DiagnosticsConfig):
            return spec
        if isinstance(spec, str):
            a = _action(spec)
            return cls(a, a, a, a)
        if not isinstance(spec, Mapping):
            raise ParameterError(f"diagnostics: expected an action name or a mapping of kind -> action, got {spec!r}",
                                 field="diagnostics")
        known = {f.name for f in fields(cls)} | {"default"}
        unknown = sorted(set(spec) - known)
        if unknown:
            raise ParameterError(f"diagnostics: unknown key(s) {', '.join(map(repr, unknown))}; expected "
                                 f"{', '.join(sorted(known))}", field=unknown[0])
        default = _action(spec.get("default", Action.WARN), "default")
        tol = spec.get("precision_tolerance")
        if tol is not None and not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol >= 0):
            raise ParameterError(f"diagnostics: precision_tolerance must be a finite number >= 0, got {tol!r}",
                                 field="precision_tolerance")
        acts = {k.value: _action(spec.get(k.value, default), k.value) for k in DiagnosticKind}
        return cls(**acts, precision_tolerance=None if tol is None else float(tol))

    def action(self, kind: DiagnosticKind | str) -> Action:
        return Action(getattr(self, DiagnosticKind(kind).value))

    @property
    def runtime(self) -> bool:
        """True when a run-time kind is checked (the simulation must be instrumented)."""
        return any(self.action(k) is not Action.OFF for k in _RUNTIME_KINDS)


@dataclass(frozen=True)
class FixedPointDiagnostic:
    """One diagnostic of a run (module docstring). ``value`` and ``relative_error`` are the
    declared value and the relative error of a precision loss (None otherwise); ``op`` is the IR
    op kind that had the event (``convert``, ``add``, ...; ``param`` for a precision loss)."""

    kind: DiagnosticKind
    block_path: str
    signal: str
    type: str
    count: int
    first_time: float | None
    worst: float | None
    op: str = ""
    value: float | None = None
    relative_error: float | None = None

    @property
    def message(self) -> str:
        where = f"{self.block_path} [{self.signal}]"
        when = "" if self.first_time is None else f", first at t = {self.first_time:g} s"
        times = f"{self.count} time{'s' if self.count != 1 else ''}"
        if self.kind is DiagnosticKind.SATURATION:
            return f"{where}: saturated {times} in {self.type}{when}; worst unsaturated value {self.worst:g}"
        if self.kind is DiagnosticKind.WRAP:
            return f"{where}: wrapped {times} in {self.type}{when}; worst unwrapped value {self.worst:g}"
        if self.kind is DiagnosticKind.DIVISION_BY_ZERO:
            return f"{where}: division by zero {times} ({self.type}){when}"
        return (f"{where}: parameter precision loss: {self.value!r} quantized to {self.worst!r} in {self.type}: "
                f"relative error {self.relative_error:.3g}")

    def __str__(self) -> str:
        return f"{self.kind.value}: {self.message}"


# ===================================================================== the exact result before overflow
def _frac(t: DataType) -> int:
    return 0 if t.is_bool else t.frac       # boolean is ufix1 in arithmetic (fixpt._arith_view)


def _to_real(t: DataType) -> Callable[[Any], float]:
    """Stored value of ``t`` -> its real value as a double (exact for the words of R1)."""
    if t.is_float:
        return float
    f = _frac(t)
    return (lambda q: math.ldexp(q, -f)) if f else float


def _exact_from_double(out: DataType, rnd: str) -> Callable[[float], float | int]:
    """A double -> ``round(x * 2**frac)`` exactly (``mbd.fixpt.quantize`` before its overflow
    step): ``+-inf`` stay infinite (they saturate), NaN gives 0 (what R5 stores for it)."""
    f = out.frac

    def q(x: float) -> float | int:
        if x != x:
            return 0
        if math.isinf(x):
            return x
        n, d = x.as_integer_ratio()
        return fixpt.shift_round(n, d.bit_length() - 1 - f, rnd)
    return q


def _nanmin(x: float, y: float) -> float:
    return math.nan if x != x or y != y else min(x, y)


def _nanmax(x: float, y: float) -> float:
    return math.nan if x != x or y != y else max(x, y)


_FLOAT_BINARY: dict[str, Callable[[float, float], float]] = {
    "add": operator.add, "sub": operator.sub, "mul": operator.mul, "div": fixpt.ieee_div,
    "min": _nanmin, "max": _nanmax}


def pre_overflow(kind: str, args: tuple[DataType, ...], out: DataType, rnd: str, n: int = 0
                 ) -> Callable[..., float | int]:
    """The exact result of op ``kind`` on stored operands of types ``args``, rounded to the
    fraction length of the fixed-point type ``out`` with ``rnd`` but NOT fitted to its range:
    the value that ``mbd.fixpt``'s closure then saturates or wraps (R5-R8, R12). An operand or
    an output of a floating type takes the double path of ``mbd.fixpt`` (the op in double on the
    real values, then :func:`_exact_from_double`). ``n`` is the shift of a ``shift`` op. The
    result of ``div`` by zero is not defined here (the caller checks the divisor first)."""
    fo = out.frac
    if any(t.is_float for t in args):
        reals = [_to_real(t) for t in args]
        q = _exact_from_double(out, rnd)
        if kind == "convert":
            (r0,) = reals
            return lambda a: q(r0(a))
        if kind in _FLOAT_BINARY:
            op, (ra, rb) = _FLOAT_BINARY[kind], reals
            return lambda a, b: q(op(ra(a), rb(b)))
        (r0,) = reals
        if kind == "neg":
            return lambda a: q(-r0(a))
        if kind == "abs":
            return lambda a: q(abs(r0(a)))
        if kind == "shift":
            return lambda a: q(fixpt.c_ldexp(r0(a), n))
        raise AssertionError(f"no pre-overflow rule for {kind}")
    sr = fixpt.shift_round
    if kind in ("convert", "neg", "abs", "shift"):
        s = _frac(args[0]) - fo - (n if kind == "shift" else 0)
        if kind == "neg":
            return lambda a: sr(-a, s, rnd)
        if kind == "abs":
            return lambda a: sr(abs(a), s, rnd)
        return lambda a: sr(a, s, rnd)
    fa, fb = _frac(args[0]), _frac(args[1])
    if kind == "mul":
        s = fa + fb - fo
        return lambda a, b: sr(a * b, s, rnd)
    if kind == "div":
        k = fo + fb - fa
        if k >= 0:
            return lambda a, b: fixpt.div_round(a << k, b, rnd)
        return lambda a, b: fixpt.div_round(a, b << -k, rnd)
    f = max(fa, fb)
    sa, sb, s = f - fa, f - fb, f - fo
    if kind == "add":
        return lambda a, b: sr((a << sa) + (b << sb), s, rnd)
    if kind == "sub":
        return lambda a, b: sr((a << sa) - (b << sb), s, rnd)
    if kind == "min":
        return lambda a, b: sr(min(a << sa, b << sb), s, rnd)
    if kind == "max":
        return lambda a, b: sr(max(a << sa, b << sb), s, rnd)
    raise AssertionError(f"no pre-overflow rule for {kind}")


def lookup_pre_overflow(op: "Op") -> Callable[..., float | int]:
    """:func:`pre_overflow` of a ``lookup1d``/``lookup2d`` op: the interpolation of
    ``mbd.fixpt.interpolator1d``/``interpolator2d`` rounded once to the output's fraction length,
    before the output's saturation (the fixed-point formula, or the double one then
    :func:`_exact_from_double`, exactly as those closures compute it)."""
    at, out, rnd = op.attrs, op.dst.type if op.dst is not None else None, op.attrs["rnd"]
    assert out is not None
    two = op.kind == "lookup2d"
    types = [a.type for a in op.args] + ([at["bpx_type"], at["bpy_type"]] if two else [at["bp_type"]]) + \
        [at["table_type"]]
    fo, ftab = _frac(out), _frac(at["table_type"])
    k = fo - ftab

    def rescale(num: int, den: int) -> int:
        return fixpt.div_round(num << k, den, rnd) if k >= 0 else fixpt.div_round(num, den << -k, rnd)

    if any(t.is_float for t in types + [out]):
        q = _exact_from_double(out, rnd)
        rt = _to_real(at["table_type"])
        if not two:
            rx, rb = _to_real(op.args[0].type), _to_real(at["bp_type"])
            b = [rb(v) for v in at["bp"]]
            t = [rt(v) for v in at["table"]]

            def pre1f(x: Any) -> float | int:
                xr = rx(x)
                if xr != xr:
                    return 0
                xr = b[0] if xr < b[0] else b[-1] if xr > b[-1] else xr
                i = min(bisect.bisect_right(b, xr) - 1, len(b) - 2)
                return q(t[i] + (xr - b[i]) * (t[i + 1] - t[i]) / (b[i + 1] - b[i]))
            return pre1f
        rx, ry = _to_real(op.args[0].type), _to_real(op.args[1].type)
        bx = [_to_real(at["bpx_type"])(v) for v in at["bpx"]]
        by = [_to_real(at["bpy_type"])(v) for v in at["bpy"]]
        tt = [[rt(v) for v in row] for row in at["table"]]

        def pre2f(x: Any, y: Any) -> float | int:
            xr, yr = rx(x), ry(y)
            if xr != xr or yr != yr:
                return 0
            xr = bx[0] if xr < bx[0] else bx[-1] if xr > bx[-1] else xr
            yr = by[0] if yr < by[0] else by[-1] if yr > by[-1] else yr
            i = min(bisect.bisect_right(bx, xr) - 1, len(bx) - 2)
            j = min(bisect.bisect_right(by, yr) - 1, len(by) - 2)
            u = (xr - bx[i]) / (bx[i + 1] - bx[i])
            z0 = tt[i][j] + u * (tt[i + 1][j] - tt[i][j])
            z1 = tt[i][j + 1] + u * (tt[i + 1][j + 1] - tt[i][j + 1])
            return q(z0 + (yr - by[j]) * (z1 - z0) / (by[j + 1] - by[j]))
        return pre2f
    if not two:
        fx, fb = _frac(op.args[0].type), _frac(at["bp_type"])
        f = max(fx, fb)
        sx, sb = f - fx, f - fb
        bq = [v << sb for v in at["bp"]]
        table = list(at["table"])

        def pre1(x: int) -> int:
            xv = x << sx
            xv = bq[0] if xv < bq[0] else bq[-1] if xv > bq[-1] else xv
            i = min(bisect.bisect_right(bq, xv) - 1, len(bq) - 2)
            d, dt = bq[i + 1] - bq[i], table[i + 1] - table[i]
            return rescale(table[i] * d + (xv - bq[i]) * dt, d)
        return pre1
    fx, fbx = _frac(op.args[0].type), _frac(at["bpx_type"])
    fy, fby = _frac(op.args[1].type), _frac(at["bpy_type"])
    gx, gy = max(fx, fbx), max(fy, fby)
    sx, sbx, sy, sby = gx - fx, gx - fbx, gy - fy, gy - fby
    bxq = [v << sbx for v in at["bpx"]]
    byq = [v << sby for v in at["bpy"]]
    table2 = [list(row) for row in at["table"]]

    def pre2(x: int, y: int) -> int:
        xv, yv = x << sx, y << sy
        xv = bxq[0] if xv < bxq[0] else bxq[-1] if xv > bxq[-1] else xv
        yv = byq[0] if yv < byq[0] else byq[-1] if yv > byq[-1] else yv
        i = min(bisect.bisect_right(bxq, xv) - 1, len(bxq) - 2)
        j = min(bisect.bisect_right(byq, yv) - 1, len(byq) - 2)
        dx, dy = bxq[i + 1] - bxq[i], byq[j + 1] - byq[j]
        ex, ey = xv - bxq[i], yv - byq[j]
        r0, r1 = table2[i], table2[i + 1]
        num = ((dx - ex) * (dy - ey) * r0[j] + ex * (dy - ey) * r1[j]
               + (dx - ex) * ey * r0[j + 1] + ex * ey * r1[j + 1])
        return rescale(num, dx * dy)
    return pre2


def _lookup_may_saturate(op: "Op") -> bool:
    """An interpolation lies between the table values around it (the clamped breakpoints keep it
    inside the table): if every table value, rounded to the output type (monotonic), is in its
    range, no fixed-point lookup can saturate."""
    at = op.attrs
    out = op.dst.type if op.dst is not None else None
    tt = at["table_type"]
    if out is None or any(t.is_float for t in [tt, out] + [a.type for a in op.args]):
        return True          # double arithmetic may round past a table value: checked
    values = [v for row in at["table"] for v in row] if op.kind == "lookup2d" else list(at["table"])
    s = _frac(tt) - _frac(out)
    lo, hi = out.min_stored, out.max_stored
    rnd = at["rnd"]
    return not all(lo <= fixpt.shift_round(v, s, rnd) <= hi for v in values)


def _may_overflow(kind: str, args: tuple[DataType, ...], out: DataType, pre: Callable[..., Any]) -> bool:
    """False when no operands in their types' ranges can give a result outside ``out``'s range.
    Every fixed-point rule above is monotonic in each operand (or, for ``mul``, bilinear; for
    ``abs`` monotonic on each side of 0), so its extremes are at the corners of the operand
    ranges (and at 0 for ``abs``). A float operand (unbounded, inf) may always overflow; a
    division is always checked (its divisor may be 0)."""
    if kind == "div" or any(t.is_float for t in args):
        return True
    corners: list[list[int]] = [[t.min_stored, t.max_stored] for t in args]
    if kind == "abs" and corners[0][0] < 0 < corners[0][1]:
        corners[0].append(0)
    lo, hi = out.min_stored, out.max_stored
    if len(corners) == 1:
        vals = [pre(a) for a in corners[0]]
    else:
        vals = [pre(a, b) for a in corners[0] for b in corners[1]]
    return not all(lo <= v <= hi for v in vals)


# ===================================================================== counting
class _Probe:
    """The counter of one op and one kind."""

    __slots__ = ("kind", "path", "signal", "type", "op", "frac", "lo", "hi", "count", "first_time", "worst",
                 "excess", "error", "monitor")

    def __init__(self, kind: DiagnosticKind, op: "Op", signal: str, error: bool, monitor: "Monitor") -> None:
        self.monitor = monitor
        assert op.dst is not None        # (only ops that compute a value are instrumented)
        t = op.dst.type
        self.kind, self.path, self.signal, self.type, self.op = kind, op.origin, signal, t.name, str(op.kind)
        self.frac = _frac(t)
        self.lo, self.hi = t.min_stored, t.max_stored
        self.error = error
        self.count = 0
        self.first_time: float | None = None
        self.worst: float | int | None = None
        self.excess: float | int = 0

    def hit(self, x: float | int | None) -> None:
        """One event; ``x`` the exact stored result (None: a division by zero)."""
        if self.monitor.folding:
            raise DiagnosticEvent()
        if self.count == 0:
            self.first_time = _event_time()
        self.count += 1
        if x is not None:
            excess = x - self.hi if x > self.hi else self.lo - x
            if excess > self.excess:
                self.excess, self.worst = excess, x
        if self.error:
            d = self.diagnostic()
            raise FixedPointDiagnosticError(f"{d.kind.value}: {d.message}", diagnostic=d)

    def diagnostic(self) -> FixedPointDiagnostic:
        return FixedPointDiagnostic(self.kind, self.path, self.signal, self.type, self.count, self.first_time,
                                    None if self.worst is None else _real(self.worst, self.frac), self.op)

    def restore(self, st: tuple) -> None:
        self.count, self.first_time, self.worst, self.excess = st


def _real(x: float | int, frac: int) -> float:
    if isinstance(x, float):
        return x
    try:
        return math.ldexp(x, -frac)
    except OverflowError:
        return math.copysign(math.inf, x)


def _event_time() -> float | None:
    """The simulation time of the event being counted: the ``t`` of the generated function that
    called the op (the tick's time in ``run``, the stage time in scipy's derivative function).
    Read from that frame, and only at an op's first event, so that counting needs no statement
    in the generated loop (the instrumented and the plain code differ only in the closures they
    call). Frames: 0 this function, 1 :meth:`_Probe.hit`, 2 the wrapper, 3 the generated code.
    A component stepped on its own (``step_<rate>``) has no time: None."""
    try:
        frame = sys._getframe(3)
    except ValueError:
        return None
    t = frame.f_locals.get("t")
    return None if t is None else float(t)


class Monitor:
    """The counters of one compiled simulation (module docstring). The Python backend calls
    :meth:`instrument` for each fixed-point op's closure, and sets :attr:`folding` while it folds
    constants (an op with an event is then not folded: a constant input that saturates is
    counted at every hit of the block that converts it, not once); :meth:`start_run` resets the
    counts, :meth:`diagnostics` aggregates them per kind, block path and signal."""

    def __init__(self, config: DiagnosticsConfig, program: "Program") -> None:
        self.config = config
        self.probes: list[_Probe] = []
        self._names: dict[int, str] = {}
        for b in program.blocks:
            for port, v in b.outputs.items():
                # a component inport's one output is the port itself, named as the interface names it
                own = f"inport {b.path.rsplit('/', 1)[-1]}" if b.role == "boundary-inport" else f"output {port}"
                self._names.setdefault(v.id, own)
        for sig in program.signals:
            self._names[sig.var.id] = sig.name   # a logged signal's name wins over its port's
        self.folding = False

    def _signal(self, op: "Op") -> str:
        v = op.dst
        assert v is not None
        return self._names.get(v.id) or (f"{v.hint} (internal)" if v.hint else f"%{v.id} (internal)")

    def _probe(self, kind: DiagnosticKind, op: "Op") -> _Probe | None:
        act = self.config.action(kind)
        if act is Action.OFF:
            return None
        p = _Probe(kind, op, self._signal(op), act is Action.ERROR, self)
        self.probes.append(p)
        return p

    def instrument(self, op: "Op", fn: Callable[..., Any], kind: str | None = None,
                   args: tuple[DataType, ...] | None = None, rnd: str | None = None, ovf: str | None = None
                   ) -> Callable[..., Any]:
        """``fn``, the closure of ``op`` (or the closure that converts its result), wrapped to
        count its events; ``fn`` itself when none can happen or none is checked. ``kind``,
        ``args``, ``rnd`` and ``ovf`` describe the closure when it is not ``op``'s own (the
        conversion of a ``call``'s double result)."""
        assert op.dst is not None
        out = op.dst.type
        if out.is_float or out.is_bool:
            # a boolean result is 1 iff the exact value is nonzero: nothing overflows, and the
            # division by zero of R8 (a > 0 gives 1) is still counted
            if not (out.is_bool and op.kind == "div"):
                return fn
        kind = kind or str(op.kind)
        args = args if args is not None else tuple(a.type for a in op.args)
        rnd = rnd or op.attrs.get("rnd", "nearest")
        ovf = ovf or op.attrs.get("ovf", "saturate")
        d0 = self._probe(DiagnosticKind.DIVISION_BY_ZERO, op) if kind == "div" else None
        ov: _Probe | None = None
        pre: Callable[..., Any] | None = None
        if kind in ("lookup1d", "lookup2d"):
            # a lookup's output conversion always saturates (R14); the breakpoint types matter
            # only to the interpolation (lookup_pre_overflow)
            if not out.is_bool and _lookup_may_saturate(op):
                pre, ov = lookup_pre_overflow(op), self._probe(DiagnosticKind.SATURATION, op)
        elif not out.is_bool:
            pre = pre_overflow(kind, args, out, rnd, int(op.attrs.get("n", 0)) if kind == "shift" else 0)
            if _may_overflow(kind, args, out, pre):
                ov = self._probe(DiagnosticKind.SATURATION if ovf == "saturate" else DiagnosticKind.WRAP, op)
        if ov is None and d0 is None:
            return fn
        return _wrapper(fn, pre, ov, d0, len(args), saturating=ovf == "saturate" or kind.startswith("lookup"))

    def start_run(self) -> None:
        """Every count back to zero (a Simulator runs many times)."""
        for p in self.probes:
            p.restore((0, None, None, 0))

    def diagnostics(self) -> list[FixedPointDiagnostic]:
        """The events so far, one per kind, block path and signal (ops of one block writing one
        signal, e.g. the RK4 stages, are summed: count, earliest first time, worst value), in
        the order the ops were compiled."""
        groups: dict[tuple, list[_Probe]] = {}
        for p in self.probes:
            if p.count:
                groups.setdefault((p.kind, p.path, p.signal), []).append(p)
        out = []
        for ps in groups.values():
            d = ps[0].diagnostic()
            if len(ps) > 1:
                times = [p.first_time for p in ps if p.first_time is not None]
                worst = max(ps, key=lambda p: _real(p.excess, p.frac) if p.worst is not None else -1.0)
                d = replace(d, count=sum(p.count for p in ps), first_time=min(times) if times else None,
                            worst=worst.diagnostic().worst)
            out.append(d)
        return out


def _wrapper(fn: Callable[..., Any], pre: Callable[..., Any] | None, ov: _Probe | None, d0: _Probe | None,
             arity: int, saturating: bool) -> Callable[..., Any]:
    """The instrumented closure. A saturating op's result can only have been clamped when it is
    at a limit of its type, so the exact result is computed only then; a wrapping op's must be
    computed every time (a wrapped result can be any value)."""
    lo, hi = (ov.lo, ov.hi) if ov is not None else (0, 0)
    if arity == 1:
        assert pre is not None and ov is not None
        if saturating:
            def sat1(a: Any) -> Any:
                r = fn(a)
                if (r == hi or r == lo) and not lo <= (x := pre(a)) <= hi:
                    ov.hit(x)
                return r
            return sat1

        def wrap1(a: Any) -> Any:
            if not lo <= (x := pre(a)) <= hi:
                ov.hit(x)
            return fn(a)
        return wrap1
    if d0 is not None:
        def div2(a: Any, b: Any) -> Any:
            if b == 0:
                d0.hit(None)
            elif ov is not None and pre is not None and not lo <= (x := pre(a, b)) <= hi:
                ov.hit(x)
            return fn(a, b)
        return div2
    assert pre is not None and ov is not None
    if saturating:
        def sat2(a: Any, b: Any) -> Any:
            r = fn(a, b)
            if (r == hi or r == lo) and not lo <= (x := pre(a, b)) <= hi:
                ov.hit(x)
            return r
        return sat2

    def wrap2(a: Any, b: Any) -> Any:
        if not lo <= (x := pre(a, b)) <= hi:
            ov.hit(x)
        return fn(a, b)
    return wrap2


# ===================================================================== parameters, and reporting
def precision_diagnostics(program: "Program") -> list[FixedPointDiagnostic]:
    """The program's precision-loss diagnostics (:class:`mbd.compiler.Diagnostic` with a
    ``loss``), as :class:`FixedPointDiagnostic` (count 1, ``worst`` the quantized value)."""
    out = []
    for d in program.diagnostics:
        loss = getattr(d, "loss", None)
        if loss is not None:
            out.append(FixedPointDiagnostic(DiagnosticKind.PRECISION_LOSS, d.path, loss.name, loss.type, 1, None,
                                            loss.quantized, "param", loss.value, loss.relative_error))
    return out


def report(found: list[FixedPointDiagnostic], config: DiagnosticsConfig, stacklevel: int = 2) -> None:
    """Act on ``found`` per ``config``: a warning of the kind's category for each ``warn``
    diagnostic; the first ``error`` one raised (:class:`FixedPointDiagnosticError`)."""
    for d in found:
        act = config.action(d.kind)
        if act is Action.ERROR:
            raise FixedPointDiagnosticError(f"{d.kind.value}: {d.message}", diagnostic=d)
    for d in found:
        if config.action(d.kind) is Action.WARN:
            warnings.warn(WARNING_CATEGORY[d.kind](d.message, diagnostic=d), stacklevel=stacklevel + 1)

