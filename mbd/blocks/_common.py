"""Helpers shared by the block modules."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Sequence

from mbd import fixpt
from mbd.errors import MbdError, ParameterError
from mbd.fixpt import COMPARISON_OPS, Comparison, Overflow, Rounding
from mbd.types import BOOLEAN, DOUBLE, DataType, fixdt, parse_type

if TYPE_CHECKING:
    from mbd.block import Block
    from mbd.builder import Builder
    from mbd.ir import Var

#: Relational operators accepted by the comparison blocks; ``~=`` is Simulink's spelling of ``!=``.
RELATIONAL_OPS = COMPARISON_OPS
_OP_ALIASES = {"~=": Comparison.NE, "=": Comparison.EQ}
#: a boolean in arithmetic, and the narrowest type that holds the constant 1 exactly
UFIX1 = fixdt(False, 1, 0)


def opt_type(t: "DataType | str | None") -> DataType | None:
    return parse_type(t) if t is not None else None


def block_type(label: str, what: str, t: "DataType | str | None") -> DataType | None:
    """``opt_type`` whose error names the block: ``label: what: unknown data type ...``
    (``block_path`` is ``label``, ``field`` is ``what``)."""
    try:
        return opt_type(t)
    except MbdError as e:
        raise ParameterError(f"{label}: {what}: {e}", block_path=label, field=what) from None


def fail(block: "Block", message: str, field: str | None = None) -> ParameterError:
    """A ParameterError whose message starts with the block's path and that keeps it as
    ``block_path`` (and ``field``, the parameter at fault, when given); raise the returned error."""
    return ParameterError(f"{block.path}: {message}", block_path=block.path, field=field)


def check_modes(path: str, rnd: str, ovf: str = Overflow.SATURATE) -> None:
    """``rnd`` a :class:`~mbd.fixpt.Rounding` and ``ovf`` an :class:`~mbd.fixpt.Overflow`, or a
    ParameterError naming the block (``block_path``) and the parameter (``field``)."""
    for what, value, check in (("rnd", rnd, fixpt.check_rounding), ("ovf", ovf, fixpt.check_overflow)):
        try:
            check(value)
        except MbdError as e:  # re-raised with the block path
            raise ParameterError(f"{path}: {e}", block_path=path, field=what) from None


def real_number(block: "Block", what: str, value: Any) -> float:
    """``value`` as a finite float, or a ParameterError naming the block and ``what``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise fail(block, f"{what} must be a real number, got {value!r}", what) from None
    if not math.isfinite(v):
        raise fail(block, f"{what} must be finite, got {value!r}", what)
    return v


def opt_real_number(block: "Block", what: str, value: Any) -> float | None:
    """``real_number`` that lets ``None`` (an absent optional parameter) through."""
    return None if value is None else real_number(block, what, value)


def representable(path: str, what: str, value: float, t: DataType) -> None:
    """Raise ParameterError when ``value`` lies outside ``t``'s range (beyond half an LSB, R13)."""
    if not fixpt.representable(value, t):
        rng = f" (range [{t.min_real:g}, {t.max_real:g}])" if not t.is_float else ""
        raise ParameterError(f"{path}: {what} = {value!r} is not representable in {t.name}{rng}",
                             block_path=path, field=what)


def declared_in_type(b: "Builder", port: str) -> DataType:
    """The type of an input port of the block being lowered, before the data type override (for
    choosing and validating parameter types; the builder applies the override to whatever type
    it is then given)."""
    return b.port_types[(port, False)]


def normalize_op(block: "Block", op: str) -> Comparison:
    """``op`` (or its Simulink alias ``~=``, ``=``) as a :class:`~mbd.fixpt.Comparison`."""
    op = _OP_ALIASES.get(op, op) if isinstance(op, str) else op
    if op not in RELATIONAL_OPS:
        raise fail(block, f"unknown relational operator {op!r}; expected one of {', '.join(RELATIONAL_OPS)}", "op")
    return Comparison(op)


def compare_to_real(b: "Builder", op: str, u: "Var", value: float, hint: str = "") -> "Var":
    """``u <op> value`` on the exact real value of ``u`` and the exact real ``value``.

    Floating ``u``: compared with the double constant ``value``. Fixed-point, integer or boolean
    ``u`` (whose values lie on the grid ``k * 2**-frac``): the constant is placed on that grid so
    that the integer comparison is exact, i.e. ``u >= v`` is ``u >= ceil_grid(v)``, ``u > v`` is
    ``u > floor_grid(v)``, ``u <= v`` is ``u <= floor_grid(v)``, ``u < v`` is ``u < ceil_grid(v)``,
    and ``u == v`` is false (``!=`` true) when ``v`` is not on the grid. A ``value`` beyond the
    range of ``u``'s type gives the constant result of the comparison.
    """
    t = u.type
    if t.is_float:
        return b.cmp(op, u, b.const_stored(float(value), DOUBLE, "threshold"), hint)
    if t.is_bool:
        t = UFIX1  # a boolean is ufix1 in arithmetic; quantize the threshold on that grid
    lo, hi = t.min_real, t.max_real
    above, below = value > hi, value < lo
    if above or below:
        # the comparison has one result over the whole range of u
        truth = {"==": False, "!=": True, "<": above, "<=": above, ">": below, ">=": below}[op]
        return b.const_stored(1 if truth else 0, BOOLEAN, hint or "cmp")
    if op in ("==", "!="):
        q = fixpt.quantize(value, t, Rounding.NEAREST, Overflow.SATURATE)
        if fixpt.real(q, t) != value:
            return b.const_stored(1 if op == "!=" else 0, BOOLEAN, hint or "cmp")
    elif op in (">=", "<"):
        q = fixpt.quantize(value, t, Rounding.CEILING, Overflow.SATURATE)
    else:
        q = fixpt.quantize(value, t, Rounding.FLOOR, Overflow.SATURATE)
    return b.cmp(op, u, b.const_stored(q, t, "threshold"), hint)


def check_increasing(block: "Block", what: str, values: Sequence[float]) -> None:
    if len(values) < 2:
        raise fail(block, f"{what} needs at least 2 values, got {len(values)}")
    for a, c in zip(values, values[1:]):
        if not a < c:
            raise fail(block, f"{what} must be strictly increasing ({a!r} then {c!r})")


def check_quantized_increasing(block: "Block", what: str, values: Sequence[float], t: DataType) -> None:
    """Every value representable in ``t`` and still strictly increasing once quantized (nearest)."""
    for v in values:
        representable(block.path, what, v, t)
    q = [fixpt.quantize(float(v), t, Rounding.NEAREST, Overflow.SATURATE) for v in values]
    for (a, qa), (c, qc) in zip(zip(values, q), zip(values[1:], q[1:])):
        if not qa < qc:
            raise fail(block, f"{what} {a!r} and {c!r} are not strictly increasing once quantized "
                       f"to {t.name}; use a finer breakpoint type")
