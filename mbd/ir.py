"""The step IR: the typed operations of a step function.

Every block lowers to these operations, and only to these. The Python backend (``mbd.pybackend``)
executes them and the C backend (``codegen``) prints them; both take the meaning of each operation
from ``mbd.fixpt``. ``docs/ir.md`` is the reference for each operation.

An :class:`Op` writes at most one :class:`Var` (``dst``), reads the vars in ``args`` and carries
its static attributes in ``attrs``. Vars are assigned exactly once (SSA); a value that must survive
from one step to the next lives in a :class:`State`. ``origin`` is the path of the block that
emitted the op, for traceability.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from mbd.types import DataType

#: Every op kind, with the attributes it carries. See docs/ir.md for the exact semantics.
OP_KINDS: dict[str, tuple[str, ...]] = {
    "const": ("value",),          # dst = value (a stored value of dst.type)
    "param": ("param",),          # dst = calibration parameter (a Param)
    "time": ("major",),           # dst = simulation time in seconds (double); major: the tick's time
                                  # even in a solver step's stages (sources that jump)
    "input": ("port",),           # dst = external input ``port`` of the program (a component inport)
    "state": ("state",),          # dst = current value of a State
    "convert": ("rnd", "ovf"),    # dst = convert(args[0]) to dst.type
    "add": ("rnd", "ovf"),        # dst = a + b, exact, then converted
    "sub": ("rnd", "ovf"),        # dst = a - b
    "mul": ("rnd", "ovf"),        # dst = a * b
    "div": ("rnd", "ovf"),        # dst = a / b rounded once; b == 0 is defined (docs/fixed-point.md)
    "neg": ("rnd", "ovf"),        # dst = -a
    "abs": ("rnd", "ovf"),        # dst = |a|
    "min": ("rnd", "ovf"),        # dst = min(a, b)
    "max": ("rnd", "ovf"),        # dst = max(a, b)
    "shift": ("n", "rnd", "ovf"),  # dst = a * 2**n
    "cmp": ("op",),               # dst (boolean) = a <op> b on exact real values
    "not": (),                    # dst (boolean) = not a
    "and": (),                    # dst (boolean) = a and b
    "or": (),                     # dst (boolean) = a or b
    "xor": (),                    # dst (boolean) = a xor b
    "select": (),                 # dst = args[1] if args[0] else args[2] (same type as dst)
    "lookup1d": ("bp", "bp_type", "table", "table_type", "rnd"),
    "lookup2d": ("bpx", "bpx_type", "bpy", "bpy_type", "table", "table_type", "rnd"),
    "call": ("func",),            # dst = func(*args), float only: sqrt exp log sin cos tan tanh atan2 pow
    "update": ("state",),         # state := args[0] at the end of the discrete update phase
    "derivative": ("state",),     # d(state)/dt = args[0] (continuous states only)
}

FLOAT_FUNCTIONS: dict[str, int] = {
    "sqrt": 1, "exp": 1, "log": 1, "sin": 1, "cos": 1, "tan": 1, "tanh": 1, "atan": 1,
    "atan2": 2, "pow": 2, "floor": 1, "ceil": 1,
}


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

    ``kind`` is ``"discrete"`` (updated by ``update`` ops at the block's sample hits) or
    ``"continuous"`` (integrated by the solver from ``derivative`` ops; always double).
    ``init`` is a stored value of ``type``.
    """

    id: int
    name: str
    type: DataType
    init: Any
    kind: str
    origin: str
    unit: str | None = None

    def __repr__(self) -> str:
        return f"State({self.origin}/{self.name}:{self.type.name})"


@dataclass(eq=False)
class Param:
    """A calibration (tunable) parameter: it becomes a field of the calibration struct in C.

    ``value`` is the real value the user asked for; ``stored`` is its stored value in ``type``
    (quantized offline to nearest with saturation for fixed-point types).
    """

    name: str
    type: DataType
    value: float
    stored: Any
    origin: str
    unit: str | None = None
    description: str = ""


def reads_major_time(op: "Op") -> bool:
    """True for a ``time`` op that reads the major-step (tick) time in every solver stage."""
    return op.kind == "time" and bool(op.attrs.get("major", False))


@dataclass(frozen=True)
class Op:
    kind: str
    dst: Var | None
    args: tuple[Var, ...] = ()
    attrs: dict[str, Any] = field(default_factory=dict, hash=False, compare=False)
    origin: str = ""

    def __post_init__(self) -> None:
        if self.kind not in OP_KINDS:
            raise ValueError(f"unknown IR op kind {self.kind!r}")

    def __repr__(self) -> str:
        a = ", ".join(repr(x) for x in self.args)
        at = ", ".join(f"{k}={v!r}" for k, v in self.attrs.items() if k in ("rnd", "ovf", "op", "n", "func", "value"))
        lhs = f"{self.dst!r} = " if self.dst is not None else ""
        return f"{lhs}{self.kind}({a}{'; ' + at if at else ''})  # {self.origin}"
