"""The API through which blocks emit step IR.

A :class:`Builder` appends ops to the section the compiler is currently lowering (a block's output,
update or derivative code) and applies the **data type override**: when the block sits inside a
component simulated in ``float`` mode, every fixed-point and integer type it names becomes
``double`` and every constant and calibration keeps its ideal (unquantized) value. That is the whole
difference between MIL-float and MIL-fixed; blocks never test for it.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from mbd import fixpt
from mbd.errors import DataTypeError, ParameterError
from mbd.fixpt import Comparison, Overflow, Rounding
from mbd.ir import FLOAT_FUNCTIONS, Op, OpKind, Param, State, StateKind, Var
from mbd.types import BOOLEAN, DOUBLE, DataType, parse_type

if TYPE_CHECKING:
    from mbd.block import SampleTime

DEFAULT_ROUNDING = Rounding.FLOOR
DEFAULT_OVERFLOW = Overflow.SATURATE


def is_overridden(t: DataType) -> bool:
    """True for the types the data type override makes double: fixed point, not built-in integers."""
    return t.is_fixed and not (t.frac == 0 and t.word in (8, 16, 32))


@dataclass(frozen=True)
class PrecisionLoss:
    """What quantizing one parameter cost: its ``name``, declared ``value``, the ``quantized``
    value in ``type`` (a type name) and the ``relative_error`` (``fixpt.QuantizedParameter``)."""

    name: str
    value: float
    quantized: float
    type: str
    relative_error: float


@dataclass(frozen=True)
class Diagnostic:
    """A compile-time note on a block: a removed dead block, or a parameter's precision loss
    (``loss`` set; the threshold is ``compile_model``'s ``precision_tolerance``)."""

    path: str
    message: str
    loss: PrecisionLoss | None = None


def precision_lost(q: fixpt.QuantizedParameter, tolerance: float | None) -> bool:
    """The precision-loss rule: the relative error of the quantization exceeds ``tolerance``, or,
    when it is None, one LSB of the type relative to its full scale (``q.lossy``)."""
    return q.lossy if tolerance is None else q.rel_error > tolerance


def precision_diagnostic(path: str, what: str, name: str, value: float, declared: DataType,
                         q: fixpt.QuantizedParameter) -> Diagnostic:
    return Diagnostic(path, f"{what} {name!r} = {value!r} quantized to {q.quantized!r} in {declared.name}: "
                            f"relative error {q.rel_error:.3g}",
                      PrecisionLoss(name, float(value), q.quantized, declared.name, q.rel_error))



class Builder:
    """Emits the ops of one block at a time; the compiler sets the block's facts (``origin``,
    ``sample``, ``port_types``, ``checked`` ...) before it asks the block to lower itself."""

    def __init__(self) -> None:
        self._next_var = 0
        self._next_state = 0
        self.states: list[State] = []
        self._states_by_key: dict[tuple[str, str], State] = {}
        self.ops: list[Op] = []
        self.origin: str = ""
        self.override_double: bool = False
        #: the block being lowered (the compiler's; blocks never need it)
        self.block: Any = None
        self.port_types: dict[tuple[str, bool], DataType] = {}
        self.declared_out_types: dict[str, DataType] = {}
        self.block_params: dict[str, Param] = {}
        #: compile-time notes (``mbd.compiler.Diagnostic``: precision losses of parameters)
        self.diagnostics: list[Any] = []
        #: the precision-loss threshold (``compile_model``'s ``precision_tolerance``)
        self.precision_tolerance: float | None = None
        self._kept: dict[str, Any] = {}
        #: the resolved sample time of the block being lowered (set by the compiler)
        self.sample: "SampleTime | None" = None
        #: the structural parameters of the block being lowered as its ``check`` normalized them
        self.checked: Mapping[str, Any] = MappingProxyType({})

    def structural(self, name: str) -> Any:
        """Structural parameter ``name`` of the block being lowered, as the block's
        :meth:`~mbd.block.Block.check` returned it (normalized: finite floats, tuples)."""
        try:
            return self.checked[name]
        except KeyError:
            raise AssertionError(f"{self.origin}: check() returned no structural parameter {name!r}") from None

    @property
    def period(self) -> float:
        """Sample period in seconds of the block being lowered; an error unless it is discrete."""
        if self.sample is None or not self.sample.is_discrete:
            raise ParameterError(f"{self.origin}: this block needs a discrete sample time, "
                                 f"but it resolved to {self.sample}", block_path=self.origin or None,
                                 field="sample_time")
        return self.sample.period

    # ----------------------------------------------------------------- types
    def t(self, t: "DataType | str") -> DataType:
        """The effective type: ``t`` itself, or double under the data type override.

        The override applies to fixed-point types, not to booleans and not to the built-in
        integers (``int8`` ... ``uint32``: fraction length 0 and a word of 8, 16 or 32 bits), as
        Simulink's data type override does: a counter or a mode index keeps its integer
        semantics in MIL-float."""
        try:
            t = parse_type(t)
        except DataTypeError as e:      # a type a block computed or took from its parameters
            raise DataTypeError(f"{self.origin}: {e}", block_path=self.origin or None) from None
        if self.override_double and is_overridden(t):
            return DOUBLE
        return t

    def in_type(self, port: str) -> DataType:
        """Effective type of an input port of the block being lowered."""
        return self.t(self.port_types[(port, False)])

    def out_type(self, port: str) -> DataType:
        """Effective type of an output port of the block being lowered."""
        return self.t(self.port_types[(port, True)])

    def declared_out_type(self, port: str) -> DataType:
        """Output type before the override (for choosing parameter types)."""
        return self.declared_out_types[port]

    # ----------------------------------------------------------------- plumbing
    def _var(self, t: DataType, hint: str = "") -> Var:
        self._next_var += 1
        return Var(self._next_var, t, hint)

    def _emit(self, kind: OpKind, dst_type: DataType, args: tuple[Var, ...] = (),
              hint: str = "", **attrs: Any) -> Var:
        """Append ``kind`` writing a new var of ``dst_type``, and return that var."""
        dst = self._var(dst_type, hint)
        self.ops.append(Op(kind, dst, tuple(args), attrs, self.origin))
        return dst

    def _emit_write(self, kind: OpKind, args: tuple[Var, ...], **attrs: Any) -> None:
        """Append ``kind`` that writes no var (``update``, ``derivative``)."""
        self.ops.append(Op(kind, None, tuple(args), attrs, self.origin))

    def emit_input(self, port: str, t: DataType, hint: str = "") -> Var:
        """The program's external input ``port`` (a root inport), of type ``t``."""
        return self._emit(OpKind.INPUT, t, hint=hint, port=port)

    def _modes(self, rnd: str | None, ovf: str | None) -> tuple[Rounding, Overflow]:
        try:
            return fixpt.check_rounding(rnd or DEFAULT_ROUNDING), fixpt.check_overflow(ovf or DEFAULT_OVERFLOW)
        except DataTypeError as e:
            raise DataTypeError(f"{self.origin}: {e}", block_path=self.origin or None, field=e.field) from None

    # ----------------------------------------------------------------- values
    def const(self, value: float, t: "DataType | str", hint: str = "") -> Var:
        """A constant with real value ``value``: quantized to nearest (saturating) in fixed point."""
        t = self.t(t)
        return self._emit(OpKind.CONST, t, hint=hint, value=fixpt.quantize(float(value), t, "nearest", "saturate"))

    def parameter(self, name: str, value: float, t: "DataType | str | None" = None, word: int = 16) -> Var:
        """A structural parameter as a constant, quantized offline to nearest with saturation.

        ``t`` None chooses the ``word``-bit type of best precision for ``value``. A value outside
        ``t``'s range is a ParameterError naming the block; a relative quantization error above
        one LSB of the type (or ``precision_tolerance``) is recorded as a precision-loss diagnostic. Under the data type
        override the constant is the ideal double value."""
        declared = parse_type(t) if t is not None else fixpt.best_precision_type(float(value), word)
        if self.override_double and is_overridden(declared):
            return self._emit(OpKind.CONST, DOUBLE, hint=name, value=float(value))
        q = fixpt.quantize_parameter(float(value), declared, name=f"{self.origin}: parameter {name!r}")
        if precision_lost(q, self.precision_tolerance):
            self.diagnostics.append(precision_diagnostic(self.origin, "parameter", name, value, declared, q))
        return self._emit(OpKind.CONST, declared, hint=name, value=q.stored)

    def const_stored(self, stored: Any, t: "DataType | str", hint: str = "") -> Var:
        return self._emit(OpKind.CONST, parse_type(t), hint=hint, value=stored)

    def param(self, name: str) -> Var:
        """Read calibration ``name`` of the block being lowered."""
        p = self.block_params[name]
        return self._emit(OpKind.PARAM, p.type, hint=name, param=p)

    def time(self, major: bool = False) -> Var:
        """The simulation time in seconds (double).

        ``major=False``: the time at which the block is evaluated, which inside a solver step is
        the stage time (``t + h/2``, ``t + h`` in RK4). ``major=True``: the time of the current
        major step (the tick, ``k * base_tick``) even inside the solver step, for sources that
        jump (docs/simulation.md, "Discontinuous sources"): their output then holds over the
        solver step and a jump takes effect at a tick, never inside a step."""
        return self._emit(OpKind.TIME, DOUBLE, hint="t", major=bool(major))

    def keep(self, value: Any) -> None:
        """Keep vars computed by the block's ``output`` for its ``update``: the update phase of a
        rate group runs after its output phase in the same step, so it may read them (instead of
        computing them twice)."""
        self._kept[self.origin] = value

    def kept(self) -> Any:
        """What the block's ``output`` kept with :meth:`keep`."""
        try:
            return self._kept[self.origin]
        except KeyError:
            raise AssertionError(f"{self.origin}: update() reads values that output() did not keep") from None

    def copy(self, x: Var, hint: str = "") -> Var:
        """A new var with the value of ``x``: a block that samples and holds must own its output
        (an alias of its input would show a reader the input's current value)."""
        return self._emit(OpKind.CONVERT, x.type, (x,), hint or x.hint, rnd="nearest", ovf="saturate")

    # ----------------------------------------------------------------- states
    def state(self, name: str, t: "DataType | str", init: float = 0.0, kind: str = StateKind.DISCRETE,
              unit: str | None = None) -> State:
        """Declare (once per block and name) a state with real initial value ``init``."""
        key = (self.origin, name)
        if key in self._states_by_key:
            return self._states_by_key[key]
        kind = StateKind(kind)
        t = DOUBLE if kind == StateKind.CONTINUOUS else self.t(t)
        if t.is_fixed:
            if not fixpt.representable(init, t):
                raise ParameterError(f"{self.origin}: initial value {init} of state {name!r} is not "
                                     f"representable in {t.name} (range [{t.min_real}, {t.max_real}])",
                                     block_path=self.origin or None, field=name)
        self._next_state += 1
        s = State(self._next_state, name, t, fixpt.quantize(float(init), t, "nearest", "saturate"),
                  kind, self.origin, unit)
        self.states.append(s)
        self._states_by_key[key] = s
        return s

    def read(self, s: State) -> Var:
        return self._emit(OpKind.STATE, s.type, hint=s.name, state=s)

    def update(self, s: State, value: Var) -> None:
        if value.type != s.type:
            value = self.convert(value, s.type)
        self._emit_write(OpKind.UPDATE, (value,), state=s)

    def derivative(self, s: State, value: Var) -> None:
        if value.type != DOUBLE:
            value = self.convert(value, DOUBLE)
        self._emit_write(OpKind.DERIVATIVE, (value,), state=s)

    # ----------------------------------------------------------------- arithmetic
    def convert(self, x: Var, t: "DataType | str", rnd: str | None = None, ovf: str | None = None,
                hint: str = "") -> Var:
        t = self.t(t)
        if x.type == t:
            return x
        r, o = self._modes(rnd, ovf)
        return self._emit(OpKind.CONVERT, t, (x,), hint, rnd=r, ovf=o)

    def _binary(self, kind: OpKind, a: Var, b: Var, t: "DataType | str", rnd: str | None, ovf: str | None,
                hint: str) -> Var:
        r, o = self._modes(rnd, ovf)
        return self._emit(kind, self.t(t), (a, b), hint, rnd=r, ovf=o)

    def add(self, a: Var, b: Var, t: "DataType | str", rnd: str | None = None, ovf: str | None = None, hint: str = "") -> Var:
        return self._binary(OpKind.ADD, a, b, t, rnd, ovf, hint)

    def sub(self, a: Var, b: Var, t: "DataType | str", rnd: str | None = None, ovf: str | None = None, hint: str = "") -> Var:
        return self._binary(OpKind.SUB, a, b, t, rnd, ovf, hint)

    def mul(self, a: Var, b: Var, t: "DataType | str", rnd: str | None = None, ovf: str | None = None, hint: str = "") -> Var:
        return self._binary(OpKind.MUL, a, b, t, rnd, ovf, hint)

    def div(self, a: Var, b: Var, t: "DataType | str", rnd: str | None = None, ovf: str | None = None, hint: str = "") -> Var:
        return self._binary(OpKind.DIV, a, b, t, rnd, ovf, hint)

    def min(self, a: Var, b: Var, t: "DataType | str", rnd: str | None = None, ovf: str | None = None, hint: str = "") -> Var:
        return self._binary(OpKind.MIN, a, b, t, rnd, ovf, hint)

    def max(self, a: Var, b: Var, t: "DataType | str", rnd: str | None = None, ovf: str | None = None, hint: str = "") -> Var:
        return self._binary(OpKind.MAX, a, b, t, rnd, ovf, hint)

    def neg(self, a: Var, t: "DataType | str", rnd: str | None = None, ovf: str | None = None, hint: str = "") -> Var:
        r, o = self._modes(rnd, ovf)
        return self._emit(OpKind.NEG, self.t(t), (a,), hint, rnd=r, ovf=o)

    def abs(self, a: Var, t: "DataType | str", rnd: str | None = None, ovf: str | None = None, hint: str = "") -> Var:
        r, o = self._modes(rnd, ovf)
        return self._emit(OpKind.ABS, self.t(t), (a,), hint, rnd=r, ovf=o)

    def shift(self, a: Var, n: int, t: "DataType | str", rnd: str | None = None, ovf: str | None = None, hint: str = "") -> Var:
        """``a * 2**n``: with ``t == a.type`` this is a bit shift of the stored integer."""
        r, o = self._modes(rnd, ovf)
        return self._emit(OpKind.SHIFT, self.t(t), (a,), hint, n=int(n), rnd=r, ovf=o)

    # ----------------------------------------------------------------- logic
    def cmp(self, op: str, a: Var, b: Var, hint: str = "") -> Var:
        """Boolean ``a op b`` on exact real values, ``op`` a :class:`~mbd.fixpt.Comparison`."""
        try:
            cmp = Comparison(op)
        except ValueError:
            raise DataTypeError(f"{self.origin}: unknown relational operator {op!r}",
                                block_path=self.origin or None, field="op") from None
        return self._emit(OpKind.CMP, BOOLEAN, (a, b), hint, op=cmp)

    def _as_bool(self, a: Var) -> Var:
        if a.type == BOOLEAN:
            return a
        return self.cmp("!=", a, self.const(0, a.type))

    def not_(self, a: Var, hint: str = "") -> Var:
        return self._emit(OpKind.NOT, BOOLEAN, (self._as_bool(a),), hint)

    def and_(self, a: Var, b: Var, hint: str = "") -> Var:
        return self._emit(OpKind.AND, BOOLEAN, (self._as_bool(a), self._as_bool(b)), hint)

    def or_(self, a: Var, b: Var, hint: str = "") -> Var:
        return self._emit(OpKind.OR, BOOLEAN, (self._as_bool(a), self._as_bool(b)), hint)

    def xor(self, a: Var, b: Var, hint: str = "") -> Var:
        return self._emit(OpKind.XOR, BOOLEAN, (self._as_bool(a), self._as_bool(b)), hint)

    def select(self, cond: Var, a: Var, b: Var, hint: str = "") -> Var:
        """``a`` if ``cond`` else ``b``; both must already have the result type."""
        if a.type != b.type:
            raise DataTypeError(f"{self.origin}: select branches differ in type ({a.type} vs {b.type})",
                                block_path=self.origin or None)
        return self._emit(OpKind.SELECT, a.type, (self._as_bool(cond), a, b), hint)

    # ----------------------------------------------------------------- tables and functions
    def lookup1d(self, x: Var, bp: Sequence[float], table: Sequence[float], bp_type: "DataType | str",
                 table_type: "DataType | str", t: "DataType | str", rnd: str | None = None, hint: str = "") -> Var:
        bpt, tt = self.t(bp_type), self.t(table_type)
        bps = tuple(fixpt.quantize(float(v), bpt, "nearest", "saturate") for v in bp)
        tab = tuple(fixpt.quantize(float(v), tt, "nearest", "saturate") for v in table)
        r, _ = self._modes(rnd, None)
        return self._emit(OpKind.LOOKUP1D, self.t(t), (x,), hint, bp=bps, bp_type=bpt, table=tab, table_type=tt, rnd=r)

    def lookup2d(self, x: Var, y: Var, bpx: Sequence[float], bpy: Sequence[float], table: Sequence[Sequence[float]],
                 bpx_type: "DataType | str", bpy_type: "DataType | str", table_type: "DataType | str",
                 t: "DataType | str", rnd: str | None = None, hint: str = "") -> Var:
        bxt, byt, tt = self.t(bpx_type), self.t(bpy_type), self.t(table_type)
        bx = tuple(fixpt.quantize(float(v), bxt, "nearest", "saturate") for v in bpx)
        by = tuple(fixpt.quantize(float(v), byt, "nearest", "saturate") for v in bpy)
        tab = tuple(tuple(fixpt.quantize(float(v), tt, "nearest", "saturate") for v in row) for row in table)
        r, _ = self._modes(rnd, None)
        return self._emit(OpKind.LOOKUP2D, self.t(t), (x, y), hint, bpx=bx, bpx_type=bxt, bpy=by, bpy_type=byt,
                          table=tab, table_type=tt, rnd=r)

    def call(self, func: str, *args: Var, hint: str = "") -> Var:
        """A float math function; arguments are converted to double first."""
        if func not in FLOAT_FUNCTIONS:
            raise DataTypeError(f"{self.origin}: unknown math function {func!r}",
                                block_path=self.origin or None, field="func")
        if len(args) != FLOAT_FUNCTIONS[func]:
            raise DataTypeError(f"{self.origin}: {func} takes {FLOAT_FUNCTIONS[func]} argument(s)",
                                block_path=self.origin or None, field="func")
        dargs = tuple(a if a.type.is_float else self.convert(a, DOUBLE) for a in args)
        t = dargs[0].type if all(a.type == dargs[0].type for a in dargs) else DOUBLE
        return self._emit(OpKind.CALL, t, dargs, hint, func=func)
