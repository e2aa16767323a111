"""The step IR: the typed operations of a step function.

Every block lowers to these operations, and only to these. The Python backend (``mbd.pybackend``)
executes them and the C backend (``codegen``) prints them; both take the meaning of each operation
from ``mbd.fixpt``. ``docs/ir.md`` is the reference for each operation.

An :class:`Op` writes at most one :class:`Var` (``dst``), reads the vars in ``args`` and carries
its static attributes in ``attrs``. Vars are assigned exactly once (SSA); a value that must survive
from one step to the next lives in a :class:`State`. ``origin`` is the path of the block that
emitted the op, for traceability.

The IR is closed: :class:`OpKind` lists every kind, :data:`OP_SCHEMAS` the attributes of each
(name, what values it takes) and :data:`OP_ARITY` its operands. An op is validated when it is
built (:class:`~mbd.errors.IRError` naming the kind, the attribute and the origin block); its
``attrs`` are then an immutable :class:`Attrs` that takes part in equality and hashing.
"""
from __future__ import annotations

import numbers
import struct
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Callable, Protocol

from mbd.errors import IRError, UnsupportedOpError
from mbd.fixpt import Comparison, Overflow, Rounding
from mbd.types import DataType

if TYPE_CHECKING:
    from collections.abc import Sequence


class OpKind(StrEnum):
    """Every op kind of the step IR (docs/ir.md, "Operations"). A member equals its string
    (``OpKind.ADD == "add"``)."""

    CONST = "const"
    PARAM = "param"
    TIME = "time"
    INPUT = "input"
    STATE = "state"
    CONVERT = "convert"
    ADD = "add"
    SUB = "sub"
    MUL = "mul"
    DIV = "div"
    NEG = "neg"
    ABS = "abs"
    MIN = "min"
    MAX = "max"
    SHIFT = "shift"
    CMP = "cmp"
    NOT = "not"
    AND = "and"
    OR = "or"
    XOR = "xor"
    SELECT = "select"
    LOOKUP1D = "lookup1d"
    LOOKUP2D = "lookup2d"
    CALL = "call"
    UPDATE = "update"
    DERIVATIVE = "derivative"


class StateKind(StrEnum):
    """How a :class:`State` changes: ``discrete`` through ``update`` ops at its block's sample
    hits, ``continuous`` through the solver from ``derivative`` ops."""

    DISCRETE = "discrete"
    CONTINUOUS = "continuous"


class CompileMode(StrEnum):
    """How the components of a model compute (``mbd.compiler.compile_model``): ``float`` with
    every fixed-point type overridden to double (MIL-float), ``fixed`` in their declared types
    (MIL-fixed)."""

    FLOAT = "float"
    FIXED = "fixed"


#: The float math functions of the ``call`` op (C99 ``<math.h>`` semantics), with their number
#: of arguments. ``mbd.fixpt.MATH_FUNCTIONS`` implements them.
FLOAT_FUNCTIONS: Mapping[str, int] = MappingProxyType({
    "sqrt": 1, "exp": 1, "log": 1, "sin": 1, "cos": 1, "tan": 1, "tanh": 1, "atan": 1,
    "atan2": 2, "pow": 2, "floor": 1, "ceil": 1,
})


@dataclass(frozen=True)
class Var:
    """A typed SSA value. ``hint`` is a readable name used by backends, not an identity."""

    id: int
    type: DataType
    hint: str = ""

    def __repr__(self) -> str:
        return f"%{self.id}:{self.type.name}"


@dataclass(eq=False)
class State:
    """A value that persists between steps.

    ``kind`` is :class:`StateKind`: ``"discrete"`` (updated by ``update`` ops at the block's
    sample hits) or ``"continuous"`` (integrated by the solver from ``derivative`` ops; always
    double). ``init`` is a stored value of ``type``. Identity is the object (two states are one
    only if they are the same object)."""

    id: int
    name: str
    type: DataType
    init: Any
    kind: StateKind
    origin: str
    unit: str | None = None

    def __post_init__(self) -> None:
        try:
            self.kind = StateKind(self.kind)
        except ValueError:
            raise IRError(f"{self.origin}: state {self.name!r}: kind {self.kind!r} is not one of "
                          f"{', '.join(StateKind)}", block_path=self.origin, field="kind") from None

    def __repr__(self) -> str:
        return f"State({self.origin}/{self.name}:{self.type.name})"


@dataclass(eq=False)
class Param:
    """A calibration (tunable) parameter: it becomes a field of the calibration struct in C.

    ``value`` is the real value the user asked for; ``stored`` is its stored value in ``type``
    (quantized offline to nearest with saturation for fixed-point types)."""

    name: str
    type: DataType
    value: float
    stored: Any
    origin: str
    unit: str | None = None
    description: str = ""


# ===================================================================== attribute schemas
class _Bad(Exception):
    """Raised by an attribute check with what the value should have been."""


def _stored_value(v: Any) -> int | float:
    # a stored value: an int for fixed-point, integer and boolean types, a float for floating
    # types (checked against dst's type in Op.__post_init__)
    if type(v) is int or type(v) is float:  # the common case, without the ABC checks below
        return v
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, numbers.Integral):
        return int(v)
    if isinstance(v, numbers.Real):
        return v if isinstance(v, float) else float(v)
    raise _Bad("a stored value (an int, or a float for floating types)")


def _instance(cls: type) -> Callable[[Any], Any]:
    def check(v: Any) -> Any:
        if not isinstance(v, cls):
            raise _Bad(f"a {cls.__name__}")
        return v
    return check


def _enum(cls: type[StrEnum]) -> Callable[[Any], Any]:
    members = cls._value2member_map_

    def check(v: Any) -> Any:
        if type(v) is cls:
            return v
        try:
            return members[v]   # a member equals (and hashes as) its string
        except (KeyError, TypeError):
            raise _Bad(f"one of {', '.join(cls)}") from None
    return check


def _integer(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, numbers.Integral):
        raise _Bad("an int")
    return int(v)


def _boolean(v: Any) -> bool:
    if not isinstance(v, bool):
        raise _Bad("a bool")
    return v


def _func(v: Any) -> str:
    if not isinstance(v, str) or v not in FLOAT_FUNCTIONS:
        raise _Bad(f"one of the math functions {', '.join(FLOAT_FUNCTIONS)}")
    return v


def _vector(v: Any) -> tuple[int | float, ...]:
    if isinstance(v, (str, bytes)) or not isinstance(v, Iterable):
        raise _Bad("a sequence of stored values")
    return tuple(_stored_value(x) for x in v)


def _matrix(v: Any) -> tuple[tuple[int | float, ...], ...]:
    if isinstance(v, (str, bytes)) or not isinstance(v, Iterable):
        raise _Bad("a sequence of rows of stored values")
    return tuple(_vector(row) for row in v)


def _text(v: Any) -> str:
    if not isinstance(v, str):
        raise _Bad("a str")
    return v


@dataclass(frozen=True)
class AttrSpec:
    """One attribute of an op kind: its ``name``, what it takes (``takes``, for docs and errors)
    and ``check``, which returns the value in its immutable canonical form (an enum member, a
    tuple for a sequence) or raises for a value outside the schema."""

    name: str
    takes: str
    check: Callable[[Any], Any] = field(repr=False, compare=False)


_RND = AttrSpec("rnd", "Rounding", _enum(Rounding))
_OVF = AttrSpec("ovf", "Overflow", _enum(Overflow))
_ARITH = (_RND, _OVF)

#: The attributes of every op kind, each required (docs/ir.md has the table).
OP_SCHEMAS: Mapping[OpKind, tuple[AttrSpec, ...]] = MappingProxyType({
    OpKind.CONST: (AttrSpec("value", "stored value of dst's type", _stored_value),),
    OpKind.PARAM: (AttrSpec("param", "Param", _instance(Param)),),
    OpKind.TIME: (AttrSpec("major", "bool", _boolean),),
    OpKind.INPUT: (AttrSpec("port", "str", _text),),
    OpKind.STATE: (AttrSpec("state", "State", _instance(State)),),
    OpKind.CONVERT: _ARITH,
    OpKind.ADD: _ARITH,
    OpKind.SUB: _ARITH,
    OpKind.MUL: _ARITH,
    OpKind.DIV: _ARITH,
    OpKind.NEG: _ARITH,
    OpKind.ABS: _ARITH,
    OpKind.MIN: _ARITH,
    OpKind.MAX: _ARITH,
    OpKind.SHIFT: (AttrSpec("n", "int", _integer), _RND, _OVF),
    OpKind.CMP: (AttrSpec("op", "Comparison", _enum(Comparison)),),
    OpKind.NOT: (),
    OpKind.AND: (),
    OpKind.OR: (),
    OpKind.XOR: (),
    OpKind.SELECT: (),
    OpKind.LOOKUP1D: (AttrSpec("bp", "tuple of stored values", _vector),
                      AttrSpec("bp_type", "DataType", _instance(DataType)),
                      AttrSpec("table", "tuple of stored values", _vector),
                      AttrSpec("table_type", "DataType", _instance(DataType)), _RND),
    OpKind.LOOKUP2D: (AttrSpec("bpx", "tuple of stored values", _vector),
                      AttrSpec("bpx_type", "DataType", _instance(DataType)),
                      AttrSpec("bpy", "tuple of stored values", _vector),
                      AttrSpec("bpy_type", "DataType", _instance(DataType)),
                      AttrSpec("table", "tuple of rows of stored values", _matrix),
                      AttrSpec("table_type", "DataType", _instance(DataType)), _RND),
    OpKind.CALL: (AttrSpec("func", "name in FLOAT_FUNCTIONS", _func),),
    OpKind.UPDATE: (AttrSpec("state", "State", _instance(State)),),
    OpKind.DERIVATIVE: (AttrSpec("state", "State", _instance(State)),),
})

#: Every op kind with its attribute names (kept for readers of the old table).
OP_KINDS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {k.value: tuple(a.name for a in spec) for k, spec in OP_SCHEMAS.items()})

#: The number of operands of every op kind (``call``: the arity of its function, see
#: :data:`FLOAT_FUNCTIONS`, given here as None).
OP_ARITY: Mapping[OpKind, int | None] = MappingProxyType({
    **{k: 0 for k in (OpKind.CONST, OpKind.PARAM, OpKind.TIME, OpKind.INPUT, OpKind.STATE)},
    **{k: 1 for k in (OpKind.CONVERT, OpKind.NEG, OpKind.ABS, OpKind.SHIFT, OpKind.NOT,
                      OpKind.LOOKUP1D, OpKind.UPDATE, OpKind.DERIVATIVE)},
    **{k: 2 for k in (OpKind.ADD, OpKind.SUB, OpKind.MUL, OpKind.DIV, OpKind.MIN, OpKind.MAX,
                      OpKind.CMP, OpKind.AND, OpKind.OR, OpKind.XOR, OpKind.LOOKUP2D)},
    OpKind.SELECT: 3,
    OpKind.CALL: None,
})

#: The kinds that write no var (``dst`` is None); every other kind writes exactly one.
NO_DST: frozenset[OpKind] = frozenset({OpKind.UPDATE, OpKind.DERIVATIVE})


def _exact(v: Any) -> Any:
    """``v`` with every float replaced by its IEEE 754 bit pattern (tuples followed), for
    equality and hashing that tell -0.0 from 0.0 and let a NaN equal itself."""
    if isinstance(v, float):
        return ("float", struct.pack("<d", v))
    if isinstance(v, tuple):
        return tuple(_exact(x) for x in v)
    return v


class Attrs(Mapping[str, Any]):
    """The immutable attributes of an op: a read-only mapping, equal to any mapping with the
    same items and hashable (its values are enum members, ints, floats, tuples, types, and
    States and Params, which hash by identity)."""

    __slots__ = ("_items",)

    def __init__(self, items: "Mapping[str, Any] | Iterable[tuple[str, Any]]" = ()) -> None:
        self._items: dict[str, Any] = dict(items)

    def __getitem__(self, key: str) -> Any:
        return self._items[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(frozenset((k, _exact(v)) for k, v in self._items.items()))

    def __eq__(self, other: object) -> bool:
        # floats compare by bit pattern: a const of -0.0 is not a const of 0.0 (1/x tells them
        # apart), and a NaN value equals itself
        if isinstance(other, Mapping):
            theirs = dict(other.items())
            return self._items.keys() == theirs.keys() and all(
                _exact(v) == _exact(theirs[k]) for k, v in self._items.items())
        return NotImplemented

    def __repr__(self) -> str:
        return f"Attrs({self._items!r})"


def _fail(kind: str, origin: str, message: str, attr: str | None = None) -> IRError:
    where = f"{origin}: " if origin else ""
    what = f"op {str(kind)!r}" + (f" attribute {attr!r}" if attr else "")
    return IRError(f"{where}{what}: {message}", block_path=origin or None, field=attr)


def validate_attrs(kind: OpKind, attrs: Mapping[str, Any], origin: str = "") -> Attrs:
    """``attrs`` checked against :data:`OP_SCHEMAS` ``[kind]`` and made immutable (each value in
    its canonical form). A missing, unknown or invalid attribute is an :class:`IRError` naming
    the kind, the attribute and ``origin``."""
    spec = OP_SCHEMAS[kind]
    names = {a.name for a in spec}
    unknown = sorted(set(attrs) - names)
    if unknown:
        raise _fail(kind, origin, f"unknown attribute(s) {', '.join(map(repr, unknown))}; "
                    f"{kind} takes {', '.join(sorted(names)) or 'none'}", unknown[0])
    out: dict[str, Any] = {}
    for a in spec:
        if a.name not in attrs:
            raise _fail(kind, origin, f"missing (it takes {a.takes})", a.name)
        try:
            out[a.name] = a.check(attrs[a.name])
        except _Bad as e:
            raise _fail(kind, origin, f"{attrs[a.name]!r} is not {e}", a.name) from None
    return Attrs(out)


def reads_major_time(op: "Op") -> bool:
    """True for a ``time`` op that reads the major-step (tick) time in every solver stage."""
    return op.kind == OpKind.TIME and bool(op.attrs.get("major", False))


@dataclass(frozen=True)
class Op:
    """One operation: ``dst = kind(*args; attrs)``, emitted by the block at ``origin``.

    Built only valid: ``kind`` is an :class:`OpKind` (a string naming one is converted),
    ``attrs`` follow :data:`OP_SCHEMAS` and become an immutable :class:`Attrs`, ``args`` have
    the kind's arity, ``dst`` is None exactly for ``update``/``derivative``, and a ``const``'s
    value is an int for an integer, fixed-point or boolean ``dst``. Every field takes part in
    equality and hashing: two converts that differ only in rounding differ."""

    kind: OpKind
    dst: Var | None
    args: tuple[Var, ...] = ()
    attrs: Mapping[str, Any] = field(default_factory=Attrs)
    origin: str = ""

    def __post_init__(self) -> None:
        try:
            kind = self.kind if type(self.kind) is OpKind else OpKind(self.kind)
        except ValueError:
            raise _fail(str(self.kind), self.origin, f"unknown IR op kind; expected one of "
                        f"{', '.join(OpKind)}") from None
        attrs = validate_attrs(kind, self.attrs, self.origin)
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "attrs", attrs)
        args = tuple(self.args)
        object.__setattr__(self, "args", args)
        if any(not isinstance(a, Var) for a in args):
            raise _fail(kind, self.origin, f"operands must be Vars, got {args!r}")
        want = OP_ARITY[kind]
        if want is None:
            want = FLOAT_FUNCTIONS[attrs["func"]]
        if len(args) != want:
            raise _fail(kind, self.origin, f"takes {want} operand(s), got {len(args)}")
        if (self.dst is None) != (kind in NO_DST):
            raise _fail(kind, self.origin, "writes no var" if kind in NO_DST else "needs a dst var")
        if self.dst is not None and not isinstance(self.dst, Var):
            raise _fail(kind, self.origin, f"dst must be a Var, got {self.dst!r}")
        if kind == OpKind.CONST and self.dst is not None and self.dst.type.is_integer \
                and not isinstance(attrs["value"], int):
            raise _fail(kind, self.origin, f"the stored value of a {self.dst.type.name} must be an "
                        f"int, got {attrs['value']!r}", "value")

    def __repr__(self) -> str:
        a = ", ".join(repr(x) for x in self.args)
        at = ", ".join(f"{k}={str(v)!r}" if isinstance(v, StrEnum) else f"{k}={v!r}"
                       for k, v in self.attrs.items() if k in ("rnd", "ovf", "op", "n", "func", "value"))
        lhs = f"{self.dst!r} = " if self.dst is not None else ""
        return f"{lhs}{self.kind.value}({a}{'; ' + at if at else ''})  # {self.origin}"


# ===================================================================== backends
#: The op kinds the Python backend (``mbd.pybackend``: simulation and component step) runs.
PYTHON_BACKEND_OPS: frozenset[OpKind] = frozenset(OpKind)
#: The op kinds the C component printer (``codegen.cprint.print_component``) prints: an ECU has
#: no simulation clock (``time``) and a component no continuous state (``derivative``).
C_COMPONENT_OPS: frozenset[OpKind] = frozenset(OpKind) - {OpKind.TIME, OpKind.DERIVATIVE}
#: The op kinds the C closed loop (``codegen.closedloop.print_closed_loop``) prints: a closed
#: loop has no external inputs (``input``).
C_CLOSED_LOOP_OPS: frozenset[OpKind] = frozenset(OpKind) - {OpKind.INPUT}


class _BlockCodeLike(Protocol):
    path: str
    output_ops: "Sequence[Op]"
    update_ops: "Sequence[Op]"
    derivative_ops: "Sequence[Op]"


class _ProgramLike(Protocol):
    @property
    def blocks(self) -> "Sequence[_BlockCodeLike]": ...


def check_supported(program: _ProgramLike, backend_ops: "Iterable[OpKind | str]", backend_name: str) -> None:
    """Refuse, before a backend prints or runs anything, a program with an op kind outside
    ``backend_ops``: :class:`~mbd.errors.UnsupportedOpError` naming the backend, the first such
    op kind and every block that emits it (``block_path`` is the first block)."""
    allowed = {OpKind(k) for k in backend_ops}
    found: dict[OpKind, list[str]] = {}
    for code in program.blocks:
        for op in (*code.output_ops, *code.update_ops, *code.derivative_ops):
            if op.kind not in allowed:
                paths = found.setdefault(op.kind, [])
                if op.origin not in paths:
                    paths.append(op.origin)
    if found:
        kind = min(found, key=list(OpKind).index)
        paths = found[kind]
        raise UnsupportedOpError(f"{', '.join(paths)}: the {backend_name} does not support the IR op "
                                 f"{kind.value!r} (docs/ir.md, \"Backends\")",
                                 block_path=paths[0], field=kind.value, backend=backend_name)
