"""Fixed-point arithmetic: the one place that defines what every typed operation computes.

The simulator and the C backend both take their meaning from here (``docs/fixed-point.md`` is the
normative spec; rule IDs such as R5 below refer to it).

Values are *stored values*:

* fixed-point and integer types: a Python ``int`` ``q``; the real value is ``q * 2**-frac``;
* ``boolean``: the ``int`` 0 or 1 (it behaves as ``ufix1`` in arithmetic);
* ``double``: a Python ``float``; ``single``: a Python ``float`` already rounded to binary32.

Python computes every fixed-point result exactly with unbounded ints and applies the output type
(rounding, then overflow) once at the end. No fixed-only path touches a float.

The operation factories (:func:`converter`, :func:`adder`, ...) precompute every shift and limit
and return a small closure on stored values; they are cached, so binding the same operation twice
costs nothing. The convenience wrappers (:func:`convert`, :func:`add`, ...) call the factories.
Operands must be valid stored values of their declared types: a closure leaves out the overflow
step when the output type provably holds every result for operands in range.
"""
from __future__ import annotations

import math
import operator
import struct
from bisect import bisect_right
from dataclasses import dataclass
from enum import StrEnum
from fractions import Fraction
from functools import lru_cache
from typing import TYPE_CHECKING, Any, Callable, Union

from mbd.errors import DataTypeError, ParameterError
from mbd.intervals import Interval

if TYPE_CHECKING:
    from collections.abc import Sequence

from mbd.types import DOUBLE, MAX_FRACTION_LENGTH, MIN_FRACTION_LENGTH, DataType, fixdt, parse_type

__all__ = [
    "Rounding", "Overflow", "Comparison", "ROUNDING_MODES", "OVERFLOW_MODES", "COMPARISON_OPS", "check_rounding", "check_overflow",
    "shift_round", "div_round", "saturate", "wrap", "fit",
    "quantize", "real", "to_single",
    "converter", "adder", "subtracter", "multiplier", "divider", "negator", "absolute",
    "minimum", "maximum", "comparator", "shifter", "interpolator1d", "interpolator2d",
    "convert", "add", "sub", "mul", "div", "neg", "abs_", "min_", "max_", "compare", "shift",
    "QuantizedParameter", "best_precision_type", "quantize_parameter",
]

V = Union[int, float]
"""A stored value: ``int`` for fixed-point, integer and boolean types, ``float`` for floating types."""

TypeLike = Union[DataType, str]

#: An operation closure of the factories below, on stored values: ints for fixed-point, integer and
#: boolean types, floats for floating types. Which of the two depends on the DataTypes the closure
#: was made for, which a static type cannot express, so operands and result are Any.
Unary = Callable[[Any], "V"]
Binary = Callable[[Any, Any], "V"]

class Rounding(StrEnum):
    """Simulink rounding modes (docs/fixed-point.md R3). ``nearest``: ties toward +inf;
    ``round``: ties away from zero; ``convergent``: ties to even. A member equals its string
    (``Rounding.FLOOR == "floor"``), so modes read from YAML or the command line need no
    conversion."""

    FLOOR = "floor"
    CEILING = "ceiling"
    ZERO = "zero"
    NEAREST = "nearest"
    ROUND = "round"
    CONVERGENT = "convergent"


class Overflow(StrEnum):
    """Overflow modes (R4): ``saturate`` clamps to the type's range, ``wrap`` is modulo 2**word."""

    SATURATE = "saturate"
    WRAP = "wrap"


class Comparison(StrEnum):
    """The relational operators of the IR's ``cmp`` (R9), on exact real values."""

    EQ = "=="
    NE = "!="
    LT = "<"
    LE = "<="
    GT = ">"
    GE = ">="


#: the rounding modes, in declaration order (members of :class:`Rounding`)
ROUNDING_MODES: tuple[Rounding, ...] = tuple(Rounding)
#: the overflow modes, in declaration order (members of :class:`Overflow`)
OVERFLOW_MODES: tuple[Overflow, ...] = tuple(Overflow)
#: the comparison operators, in declaration order (members of :class:`Comparison`)
COMPARISON_OPS: tuple[Comparison, ...] = tuple(Comparison)

_INF = math.inf
_UFIX1 = fixdt(False, 1, 0)  # what a boolean operand is in arithmetic (R2)
_SINGLE_STRUCT = struct.Struct("<f")
_COMPARE_FUNCS = {
    "==": operator.eq, "!=": operator.ne, "<": operator.lt,
    "<=": operator.le, ">": operator.gt, ">=": operator.ge,
}


# ===================================================================== mode checks
def check_rounding(mode: str) -> Rounding:
    """``mode`` as a :class:`Rounding` member, or :class:`DataTypeError` if it names none."""
    try:
        return Rounding(mode)
    except ValueError:
        raise DataTypeError(
            f"unknown rounding mode {mode!r}; expected one of {', '.join(ROUNDING_MODES)}", field="rnd"
        ) from None


def check_overflow(mode: str) -> Overflow:
    """``mode`` as an :class:`Overflow` member, or :class:`DataTypeError` if it names none."""
    try:
        return Overflow(mode)
    except ValueError:
        raise DataTypeError(
            f"unknown overflow mode {mode!r}; expected one of {', '.join(OVERFLOW_MODES)}", field="ovf"
        ) from None


def _type(t: TypeLike) -> DataType:
    return parse_type(t)


# ===================================================================== integer primitives
def shift_round(x: int, shift: int, rnd: str) -> int:
    """Exactly ``round(x * 2**-shift)`` with rounding mode ``rnd`` (R3).

    ``shift <= 0`` is an exact left shift ``x << -shift``. For ``shift = s > 0``, with
    ``h = 2**(s-1)`` (one half of the divisor ``2**s``) and ``>>`` the floor shift:

    * floor:      ``x >> s``
    * ceiling:    ``-((-x) >> s)``
    * zero:       floor for ``x >= 0``, ceiling for ``x < 0``
    * nearest:    ``(x + h) >> s``                      (ties toward +inf)
    * round:      ``(|x| + h) >> s`` with the sign of x (ties away from zero)
    * convergent: ``(x + h - 1 + ((x >> s) & 1)) >> s`` (ties to even)
    """
    rounder = _SHIFT_ROUNDERS.get(rnd)
    if rounder is None:
        check_rounding(rnd)
        raise AssertionError(f"no shift rounder for {rnd!r}")  # check_rounding raised already
    if shift <= 0:
        return x << -shift
    return rounder(x, shift)


def _sr_floor(x: int, s: int) -> int:
    return x >> s


def _sr_ceiling(x: int, s: int) -> int:
    return -((-x) >> s)


def _sr_zero(x: int, s: int) -> int:
    return x >> s if x >= 0 else -((-x) >> s)


def _sr_nearest(x: int, s: int) -> int:
    return (x + (1 << (s - 1))) >> s


def _sr_round(x: int, s: int) -> int:
    h = 1 << (s - 1)
    return (x + h) >> s if x >= 0 else -((h - x) >> s)


def _sr_convergent(x: int, s: int) -> int:
    return (x + (1 << (s - 1)) - 1 + ((x >> s) & 1)) >> s


# For s > 0 only; shift_round handles s <= 0.
_SHIFT_ROUNDERS: dict[str, Callable[[int, int], int]] = {
    "floor": _sr_floor, "ceiling": _sr_ceiling, "zero": _sr_zero,
    "nearest": _sr_nearest, "round": _sr_round, "convergent": _sr_convergent,
}


def div_round(n: int, d: int, rnd: str) -> int:
    """Exactly ``round(n / d)`` with rounding mode ``rnd`` (R3); raises ``ZeroDivisionError`` if
    ``d == 0``.

    With ``d > 0`` (the signs of n and d are flipped together otherwise), ``q, r = divmod(n, d)``
    gives ``n/d = q + r/d`` with ``0 <= r < d``; the result is ``q`` or ``q + 1``:

    * floor: ``q``; ceiling: ``q + (r > 0)``; zero: ``q + (r > 0 and n < 0)``;
    * nearest: ``q + (2r >= d)``; round: ``q + (2r > d or (2r == d and n >= 0))``;
    * convergent: ``q + (2r > d or (2r == d and q odd))``.
    """
    if rnd not in _SHIFT_ROUNDERS:
        check_rounding(rnd)
    if d == 0:
        raise ZeroDivisionError("div_round: division by zero")
    if d < 0:
        n, d = -n, -d
    q, r = divmod(n, d)
    if r == 0:
        return q
    if rnd == "floor":
        return q
    if rnd == "ceiling":
        return q + 1
    if rnd == "zero":
        return q + 1 if n < 0 else q
    r2 = r << 1
    if rnd == "nearest":
        return q + 1 if r2 >= d else q
    if rnd == "round":
        return q + 1 if r2 > d or (r2 == d and n >= 0) else q
    return q + 1 if r2 > d or (r2 == d and q & 1) else q  # convergent


def _limits(t: DataType) -> tuple[int, int]:
    if t.is_float:
        raise DataTypeError(f"{t.name} has no stored-integer range")
    return t.min_stored, t.max_stored


def saturate(q: int, t: DataType) -> int:
    """Clamp the stored integer ``q`` to ``[t.min_stored, t.max_stored]`` (R4)."""
    lo, hi = _limits(t)
    return lo if q < lo else hi if q > hi else q


def wrap(q: int, t: DataType) -> int:
    """``q`` modulo ``2**word`` into the range of ``t`` (two's complement for signed types) (R4).

    Unsigned: ``q & (2**w - 1)``; signed: ``((q + 2**(w-1)) & (2**w - 1)) - 2**(w-1)``.
    ``boolean`` wraps as ``ufix1``: ``q & 1``.
    """
    _limits(t)
    mask = (1 << t.word) - 1
    if t.signed:
        off = 1 << (t.word - 1)
        return ((q + off) & mask) - off
    return q & mask


def fit(q: int, t: DataType, ovf: str) -> int:
    """Apply overflow mode ``ovf`` (``saturate`` or ``wrap``) to the stored integer ``q``."""
    if check_overflow(ovf) == "saturate":
        return saturate(q, t)
    return wrap(q, t)


# ===================================================================== closures for the primitives
def _make_rshift(s: int, rnd: str) -> Callable[[int], int]:
    """A closure for ``round(v * 2**-s)`` (see :func:`shift_round`)."""
    if s == 0:
        return _identity
    if s < 0:
        k = -s
        return lambda v: v << k
    h = 1 << (s - 1)
    if rnd == "floor":
        return lambda v: v >> s
    if rnd == "ceiling":
        return lambda v: -((-v) >> s)
    if rnd == "zero":
        return lambda v: v >> s if v >= 0 else -((-v) >> s)
    if rnd == "nearest":
        return lambda v: (v + h) >> s
    if rnd == "round":
        return lambda v: (v + h) >> s if v >= 0 else -((h - v) >> s)
    if rnd == "convergent":
        hm1 = h - 1
        return lambda v: (v + hm1 + ((v >> s) & 1)) >> s
    check_rounding(rnd)
    raise AssertionError("unreachable")


def _identity(v: Any) -> Any:
    return v


def _make_fit(t: DataType, ovf: str) -> Callable[[int], int]:
    lo, hi = _limits(t)
    if ovf == "saturate":
        return lambda v: lo if v < lo else hi if v > hi else v
    mask = (1 << t.word) - 1
    if t.signed:
        off = 1 << (t.word - 1)
        return lambda v: ((v + off) & mask) - off
    return lambda v: v & mask


def _requantizer(
    shift: int, out: DataType, rnd: str, ovf: str, vrange: Interval | None = None
) -> Callable[[int], int]:
    """A closure taking an exact integer ``v`` with fraction length ``out.frac + shift`` to a
    stored value of the fixed-point or boolean type ``out``.

    ``vrange`` bounds the possible ``v`` (:mod:`mbd.intervals`, the range analysis the C printer
    shares); when the rounded range provably fits ``out`` the overflow step is left out (rounding
    is monotonic, so the rounded extremes bound every result).
    """
    if out.is_bool:
        # Any nonzero real is true (R7); the exact value is nonzero iff v is.
        return lambda v: 1 if v else 0
    rs = _make_rshift(shift, rnd)
    lo, hi = out.min_stored, out.max_stored
    if vrange is not None and vrange.rounded(rs).fits(out):
        return rs
    ft = _make_fit(out, ovf)
    if rs is _identity:
        return ft
    if ovf == "saturate":
        return lambda v: lo if (r := rs(v)) < lo else hi if r > hi else r
    return lambda v: ft(rs(v))


def _arith_view(t: DataType) -> DataType:
    """The fixed-point type a value of ``t`` is in arithmetic: boolean is ufix1."""
    return _UFIX1 if t.is_bool else t


def _stored_range(t: DataType) -> Interval:
    """The stored values of a fixed-point or boolean type (boolean as ufix1: ``[0, 1]``)."""
    return Interval.of_type(t)


# ===================================================================== real <-> stored
def to_single(x: float) -> float:
    """Round ``x`` to the nearest IEEE binary32 value (ties to even); beyond the binary32 range
    the result is ``+-inf`` as IEEE 754 specifies; NaN stays NaN."""
    try:
        single: float = _SINGLE_STRUCT.unpack(_SINGLE_STRUCT.pack(x))[0]
        return single
    except OverflowError:
        # struct refuses exactly the finite values that a C cast rounds to infinity.
        return math.copysign(_INF, x)


def _float_to_fixed(x: float, frac: int, rnd: str) -> int:
    """Exactly ``round(x * 2**frac)`` for a finite float, int or Fraction ``x`` (no float
    arithmetic)."""
    try:
        n, d = x.as_integer_ratio()
    except AttributeError:  # e.g. numpy integer scalars: any rational, exactly
        n, d = Fraction(x).as_integer_ratio()
    if d & (d - 1) == 0:  # floats are dyadic: d is a power of two
        return shift_round(n, d.bit_length() - 1 - frac, rnd)
    if frac >= 0:
        return div_round(n << frac, d, rnd)
    return div_round(n, d << -frac, rnd)


def quantize(x: float, t: TypeLike, rnd: str = "nearest", ovf: str = "saturate") -> V:
    """The stored value of type ``t`` that represents the real number ``x`` (R5, R11).

    * fixed point: ``fit(round(x * 2**frac), t, ovf)`` where the product is formed exactly (a float
      is a dyadic rational ``n / 2**k``, so this is :func:`shift_round` of ``n`` by ``k - frac``);
      ``+-inf`` saturate to the extreme stored value even with ``wrap``; NaN gives 0.
    * boolean: ``1 if x != 0 else 0`` (NaN gives 0).
    * double: ``float(x)``; single: ``to_single(x)``.
    """
    t = _type(t)
    check_rounding(rnd)
    check_overflow(ovf)
    q = _make_from_double(t, rnd, ovf)
    return float(x) if q is None else q(x)


def real(q: V, t: TypeLike) -> float:
    """The real value of the stored value ``q`` of type ``t`` as a float: ``q * 2**-frac`` for
    fixed point (exact for stored values of up to 53 significant bits), ``float(q)`` otherwise."""
    t = _type(t)
    if t.is_fixed:
        return math.ldexp(q, -t.frac)
    return float(q)


def _make_to_double(t: DataType) -> Callable[[V], float] | None:
    """Stored value of ``t`` -> its real value in double (exact for every stored value of a
    word of at most 32 bits); None when that is the identity (float types hold floats)."""
    if t.is_float:
        return None
    if t.is_fixed and t.frac != 0:
        scale = math.ldexp(1.0, -t.frac)
        return lambda q: q * scale
    return float


@lru_cache(maxsize=None)
def _make_from_double(t: DataType, rnd: str, ovf: str) -> Callable[[float], V] | None:
    """Real value (float or int) -> stored value of ``t`` (see :func:`quantize`); None for
    ``double``, where it is the identity on the double results it is applied to."""
    if t.is_float:
        if t.word == 64:
            return None
        return to_single
    if t.is_bool:
        return lambda x: 1 if (x != 0 and x == x) else 0
    lo, hi = t.min_stored, t.max_stored
    frac = t.frac
    ft = _make_fit(t, ovf)
    rounder = _SHIFT_ROUNDERS[rnd]

    def from_double(x: float) -> int:
        if x != x:
            return 0
        if x == _INF:
            return hi
        if x == -_INF:
            return lo
        try:
            n, d = x.as_integer_ratio()
        except AttributeError:
            n, d = Fraction(x).as_integer_ratio()
        if d & (d - 1):  # not dyadic (a Fraction): divide exactly
            return ft(_float_to_fixed(x, frac, rnd))
        s = d.bit_length() - 1 - frac  # x * 2**frac = n * 2**-s
        return ft(rounder(n, s) if s > 0 else n << -s)

    return from_double


def _compose1(f: Callable[[Any], Any] | None, g: Callable[[Any], Any] | None) -> Callable[[Any], Any]:
    """``x -> g(f(x))`` with None standing for the identity."""
    if f is None:
        return _identity if g is None else g
    if g is None:
        return f
    return lambda x: g(f(x))


def _checked(rnd: str, ovf: str) -> None:
    check_rounding(rnd)
    check_overflow(ovf)


def _any_float(*types: DataType) -> bool:
    return any(t.is_float for t in types)


# ===================================================================== op factories
@lru_cache(maxsize=None)
def converter(src: TypeLike, dst: TypeLike, rnd: str, ovf: str) -> Unary:
    """Conversion of a stored value of ``src`` to ``dst`` (R5).

    Fixed -> fixed: ``fit(shift_round(q, src.frac - dst.frac, rnd), dst, ovf)``.
    Float -> fixed: :func:`quantize`. Fixed -> float: the exact real, rounded to ``dst``.
    Anything -> boolean: ``1`` if the real value is nonzero, else ``0`` (NaN gives 0).
    """
    src, dst = _type(src), _type(dst)
    _checked(rnd, ovf)
    if src.is_float or dst.is_float:
        return _compose1(_make_to_double(src), _make_from_double(dst, rnd, ovf))
    s = _arith_view(src)
    return _requantizer(s.frac - _arith_view(dst).frac, dst, rnd, ovf, _stored_range(src))


def _binary_float(ta: DataType, tb: DataType, out: DataType, rnd: str, ovf: str,
                  op: Callable[[float, float], float]) -> Binary:
    ra, rb = _make_to_double(ta), _make_to_double(tb)
    q = _make_from_double(out, rnd, ovf)
    if ra is None and rb is None:  # float operands are their own reals
        return op if q is None else (lambda a, b: q(op(a, b)))
    ra, rb = ra or _identity, rb or _identity
    if q is None:
        return lambda a, b: op(ra(a), rb(b))
    return lambda a, b: q(op(ra(a), rb(b)))


def _aligned_pair(ta: DataType, tb: DataType) -> tuple[int, int, int]:
    """Common fraction length ``f = max(fa, fb)`` and the left shifts that align a and b to it."""
    fa, fb = _arith_view(ta).frac, _arith_view(tb).frac
    f = max(fa, fb)
    return f, f - fa, f - fb


def _additive(ta: DataType, tb: DataType, out: DataType, rnd: str, ovf: str,
              sign: int) -> Binary:
    f, sa, sb = _aligned_pair(ta, tb)
    ra, rb = _stored_range(ta).scale(sa), _stored_range(tb).scale(sb)
    vr = ra + rb if sign > 0 else ra - rb
    conv = _requantizer(f - _arith_view(out).frac, out, rnd, ovf, vr)
    if sign > 0:
        if sa == 0 and sb == 0:
            return lambda a, b: conv(a + b)
        return lambda a, b: conv((a << sa) + (b << sb))
    if sa == 0 and sb == 0:
        return lambda a, b: conv(a - b)
    return lambda a, b: conv((a << sa) - (b << sb))


@lru_cache(maxsize=None)
def adder(ta: TypeLike, tb: TypeLike, out: TypeLike, rnd: str, ovf: str) -> Binary:
    """``a + b``: the exact sum (binary points aligned by left shifts to ``max(fa, fb)``),
    then converted to ``out`` with ``rnd`` and ``ovf`` (R6). Any float type: computed in double (R10)."""
    ta, tb, out = _type(ta), _type(tb), _type(out)
    _checked(rnd, ovf)
    if _any_float(ta, tb, out):
        return _binary_float(ta, tb, out, rnd, ovf, operator.add)
    return _additive(ta, tb, out, rnd, ovf, +1)


@lru_cache(maxsize=None)
def subtracter(ta: TypeLike, tb: TypeLike, out: TypeLike, rnd: str, ovf: str) -> Binary:
    """``a - b``: the exact difference, then converted to ``out`` (R6). Any float type: in double."""
    ta, tb, out = _type(ta), _type(tb), _type(out)
    _checked(rnd, ovf)
    if _any_float(ta, tb, out):
        return _binary_float(ta, tb, out, rnd, ovf, operator.sub)
    return _additive(ta, tb, out, rnd, ovf, -1)


@lru_cache(maxsize=None)
def multiplier(ta: TypeLike, tb: TypeLike, out: TypeLike, rnd: str, ovf: str) -> Binary:
    """``a * b``: the exact product ``qa * qb`` (fraction length ``fa + fb``), then converted to
    ``out`` (R6). Any float type: computed in double (R10)."""
    ta, tb, out = _type(ta), _type(tb), _type(out)
    _checked(rnd, ovf)
    if _any_float(ta, tb, out):
        return _binary_float(ta, tb, out, rnd, ovf, operator.mul)
    va, vb = _arith_view(ta), _arith_view(tb)
    conv = _requantizer(va.frac + vb.frac - _arith_view(out).frac, out, rnd, ovf,
                        _stored_range(ta) * _stored_range(tb))
    return lambda a, b: conv(a * b)


def ieee_div(x: float, y: float) -> float:
    """IEEE 754 division in double: ``x/0`` is ``+-inf`` (sign of x times sign of the zero),
    ``0/0`` and ``nan/0`` are NaN. Never raises."""
    if y == 0:
        if x == 0 or x != x:
            return math.nan
        return math.copysign(_INF, x) * math.copysign(1.0, y)
    return x / y


@lru_cache(maxsize=None)
def divider(ta: TypeLike, tb: TypeLike, out: TypeLike, rnd: str, ovf: str) -> Binary:
    """``a / b`` rounded ONCE to ``out`` (R8).

    Fixed: with ``k = fo + fb - fa`` the stored result is
    ``fit(div_round(qa * 2**k, qb, rnd), out, ovf)`` (for ``k < 0`` the divisor is scaled by
    ``2**-k`` instead). Division by zero (fixed or boolean ``out``): ``qa > 0`` gives the maximum
    stored value of ``out``, ``qa < 0`` the minimum, ``qa == 0`` gives 0, whatever ``ovf``.
    Any float type: IEEE division in double (``x/0 = +-inf``, ``0/0 = nan``), then converted
    to ``out`` with :func:`quantize` (so ``+-inf`` saturate and NaN gives 0 for fixed ``out``).
    """
    ta, tb, out = _type(ta), _type(tb), _type(out)
    _checked(rnd, ovf)
    if _any_float(ta, tb, out):
        return _binary_float(ta, tb, out, rnd, ovf, ieee_div)
    fa, fb, fo = _arith_view(ta).frac, _arith_view(tb).frac, _arith_view(out).frac
    k = fo + fb - fa
    lo, hi = out.min_stored, out.max_stored
    if out.is_bool:
        # True iff the quotient is nonzero; a / 0 follows the division-by-zero rule (min is 0).
        return lambda a, b: (1 if a else 0) if b else (1 if a > 0 else 0)
    ft = _make_fit(out, ovf)
    if k >= 0:
        def div_fixed(a: int, b: int) -> int:
            if b == 0:
                return hi if a > 0 else lo if a < 0 else 0
            return ft(div_round(a << k, b, rnd))
    else:
        nk = -k

        def div_fixed(a: int, b: int) -> int:
            if b == 0:
                return hi if a > 0 else lo if a < 0 else 0
            return ft(div_round(a, b << nk, rnd))
    return div_fixed


@lru_cache(maxsize=None)
def negator(ta: TypeLike, out: TypeLike, rnd: str, ovf: str) -> Unary:
    """``-a`` exactly, then converted to ``out`` (R6); ``-min`` of a signed type overflows
    unless ``out`` is wider. Float: in double."""
    ta, out = _type(ta), _type(out)
    _checked(rnd, ovf)
    if _any_float(ta, out):
        return _compose1(_compose1(_make_to_double(ta), operator.neg),
                         _make_from_double(out, rnd, ovf))
    conv = _requantizer(_arith_view(ta).frac - _arith_view(out).frac, out, rnd, ovf, -_stored_range(ta))
    return lambda a: conv(-a)


@lru_cache(maxsize=None)
def absolute(ta: TypeLike, out: TypeLike, rnd: str, ovf: str) -> Unary:
    """``|a|`` exactly, then converted to ``out`` (R6). Float: in double."""
    ta, out = _type(ta), _type(out)
    _checked(rnd, ovf)
    if _any_float(ta, out):
        return _compose1(_compose1(_make_to_double(ta), abs), _make_from_double(out, rnd, ovf))
    conv = _requantizer(_arith_view(ta).frac - _arith_view(out).frac, out, rnd, ovf, abs(_stored_range(ta)))
    return lambda a: conv(abs(a))


def _nan_min(x: float, y: float) -> float:
    if x != x or y != y:
        return math.nan
    return x if x <= y else y


def _nan_max(x: float, y: float) -> float:
    if x != x or y != y:
        return math.nan
    return x if x >= y else y


def _minmax(ta: DataType, tb: DataType, out: DataType, rnd: str, ovf: str,
            is_min: bool) -> Binary:
    if _any_float(ta, tb, out):
        return _binary_float(ta, tb, out, rnd, ovf, _nan_min if is_min else _nan_max)
    f, sa, sb = _aligned_pair(ta, tb)
    # the hull of both operands bounds min and max alike (what the C printer assumes too)
    vr = _stored_range(ta).scale(sa).hull(_stored_range(tb).scale(sb))
    conv = _requantizer(f - _arith_view(out).frac, out, rnd, ovf, vr)
    if is_min:
        def pick(a: int, b: int) -> int:
            x, y = a << sa, b << sb
            return conv(x if x <= y else y)
    else:
        def pick(a: int, b: int) -> int:
            x, y = a << sa, b << sb
            return conv(x if x >= y else y)
    return pick


@lru_cache(maxsize=None)
def minimum(ta: TypeLike, tb: TypeLike, out: TypeLike, rnd: str, ovf: str) -> Binary:
    """The smaller of the exact real values of a and b, converted to ``out`` (R6).
    Float: in double; NaN if either operand is NaN."""
    ta, tb, out = _type(ta), _type(tb), _type(out)
    _checked(rnd, ovf)
    return _minmax(ta, tb, out, rnd, ovf, True)


@lru_cache(maxsize=None)
def maximum(ta: TypeLike, tb: TypeLike, out: TypeLike, rnd: str, ovf: str) -> Binary:
    """The larger of the exact real values of a and b, converted to ``out`` (R6).
    Float: in double; NaN if either operand is NaN."""
    ta, tb, out = _type(ta), _type(tb), _type(out)
    _checked(rnd, ovf)
    return _minmax(ta, tb, out, rnd, ovf, False)


@lru_cache(maxsize=None)
def comparator(op: str, ta: TypeLike, tb: TypeLike) -> Callable[[Any, Any], int]:
    """``a op b`` on the EXACT real values, 1 if true else 0 (R9).

    Fixed: both stored values are left-shifted to the common fraction length ``max(fa, fb)``
    and compared as integers. Any float operand: compared in double, which is exact because
    every fixed-point value of up to 32 bits is a double; a NaN compares unequal to everything
    (only ``!=`` is true).
    """
    ta, tb = _type(ta), _type(tb)
    if op not in _COMPARE_FUNCS:
        raise ParameterError(f"unknown comparison {op!r}; expected one of {', '.join(COMPARISON_OPS)}")
    fn = _COMPARE_FUNCS[op]
    if _any_float(ta, tb):
        ra, rb = _make_to_double(ta) or _identity, _make_to_double(tb) or _identity
        return lambda a, b: 1 if fn(ra(a), rb(b)) else 0
    _, sa, sb = _aligned_pair(ta, tb)
    if sa == 0 and sb == 0:
        return lambda a, b: 1 if fn(a, b) else 0
    return lambda a, b: 1 if fn(a << sa, b << sb) else 0


def c_ldexp(x: float, n: int) -> float:
    """C99 ``ldexp``: Python's raises ``OverflowError`` where C returns ``±HUGE_VAL``."""
    try:
        return math.ldexp(x, n)
    except OverflowError:
        return math.copysign(math.inf, x)


@lru_cache(maxsize=None)
def shifter(ta: TypeLike, n: int, out: TypeLike, rnd: str, ovf: str) -> Unary:
    """The real value of a times ``2**n``, converted to ``out`` (R12).

    Fixed: the stored integer of a, read with fraction length ``fa - n``, converted to ``out``;
    i.e. ``fit(shift_round(qa, fa - n - fo, rnd), out, ovf)``. With ``out == ta`` this is the
    bit shift of the stored integer: ``n > 0`` shifts left (and overflows per ``ovf``), ``n < 0``
    shifts right rounding with ``rnd`` (``floor`` is the arithmetic shift ``>>``).
    Float: C's ``ldexp(x, n)`` in double (one rounding; ``±inf`` where it overflows, as C gives),
    then converted to ``out``.
    """
    ta, out = _type(ta), _type(out)
    n = int(n)
    _checked(rnd, ovf)
    if _any_float(ta, out):
        return _compose1(_compose1(_make_to_double(ta), lambda x: c_ldexp(x, n)),
                         _make_from_double(out, rnd, ovf))
    return _requantizer(_arith_view(ta).frac - n - _arith_view(out).frac, out, rnd, ovf,
                        _stored_range(ta))


# ===================================================================== lookup tables
def _check_breakpoints(bp: tuple[V, ...], what: str) -> None:
    if len(bp) < 2:
        raise ParameterError(f"{what}: a lookup table needs at least 2 breakpoints, got {len(bp)}")
    for lo, hi in zip(bp, bp[1:]):
        if not lo < hi:
            raise ParameterError(f"{what}: breakpoints must be strictly increasing ({lo} then {hi})")


def _segment(b: list[Any], x: Any) -> int:
    """Index i of the segment ``b[i] <= x <= b[i+1]`` for a clamped x; an interior breakpoint
    starts the segment to its right (both give the same table value)."""
    return min(bisect_right(b, x) - 1, len(b) - 2)


def interpolator1d(tx: TypeLike, bp: "Sequence[V]", tbp: TypeLike, table: "Sequence[V]", ttab: TypeLike, out: TypeLike,
                   rnd: str) -> Unary:
    """1-D linear interpolation with end clamping, rounded once to ``out`` and saturated (R14).

    ``bp`` are strictly increasing stored values of ``tbp``; ``table`` the stored values of
    ``ttab``, of the same length ``>= 2``. x is clamped to ``[bp[0], bp[-1]]``; with
    ``b_i <= x <= b_{i+1}`` the result is

        ``y = t_i + (x - b_i) * (t_{i+1} - t_i) / (b_{i+1} - b_i)``

    computed exactly as a rational number and rounded once with ``rnd`` to ``out``, saturated.
    If any type is float the same formula is evaluated in double (in that order) and converted
    to ``out``; a NaN x gives NaN.
    """
    return _interpolator1d(_type(tx), tuple(bp), _type(tbp), tuple(table), _type(ttab),
                           _type(out), rnd)


@lru_cache(maxsize=None)
def _interpolator1d(tx: DataType, bp: tuple[Any, ...], tbp: DataType, table: tuple[Any, ...], ttab: DataType,
                    out: DataType, rnd: str) -> Unary:
    check_rounding(rnd)
    if len(table) != len(bp):
        raise ParameterError(f"lookup table: {len(bp)} breakpoints but {len(table)} table values")
    _check_breakpoints(bp, "lookup table")
    if _any_float(tx, tbp, ttab, out):
        rx = _make_to_double(tx) or float
        rb, rt = _make_to_double(tbp) or float, _make_to_double(ttab) or float
        b: list[Any] = [rb(v) for v in bp]  # floats here, stored ints in the fixed-point branch
        t = [rt(v) for v in table]
        q = _make_from_double(out, rnd, "saturate") or _identity
        b0, bn = b[0], b[-1]
        if tx == tbp == ttab == out == DOUBLE:
            # the same formula with the differences precomputed (identical IEEE results), no
            # conversions: this closure runs at every RK4 stage of a plant's input
            segs: list[tuple[float, float, float, float]] = [
                (b[i], t[i], t[i + 1] - t[i], b[i + 1] - b[i]) for i in range(len(b) - 1)]
            last = len(segs) - 1

            def lookup_double(x: float) -> float:
                if x != x:
                    return math.nan
                x = b0 if x < b0 else bn if x > bn else x
                i = bisect_right(b, x) - 1
                bi, ti, dti, dbi = segs[i if i < last else last]
                return ti + (x - bi) * dti / dbi

            return lookup_double

        def lookup_float(x: V) -> V:
            xr = rx(x)
            if xr != xr:
                return q(math.nan)
            xr = b0 if xr < b0 else bn if xr > bn else xr
            i = _segment(b, xr)
            return q(t[i] + (xr - b[i]) * (t[i + 1] - t[i]) / (b[i + 1] - b[i]))

        return lookup_float
    fx, fb = _arith_view(tx).frac, _arith_view(tbp).frac
    f = max(fx, fb)
    sx, sb = f - fx, f - fb
    b = [v << sb for v in bp]
    b0, bn = b[0], b[-1]
    k = _arith_view(out).frac - _arith_view(ttab).frac
    segments = [(b[i], b[i + 1] - b[i], table[i], table[i + 1] - table[i]) for i in range(len(b) - 1)]
    ft = _requantizer(0, out, rnd, "saturate")

    def lookup(x: int) -> int:
        xv = x << sx
        xv = b0 if xv < b0 else bn if xv > bn else xv
        bi, d, ti, dt = segments[_segment(b, xv)]
        # y * 2**fo = (ti*d + (x - bi)*dt) * 2**(fo - ft) / d, rounded once.
        num = ti * d + (xv - bi) * dt
        if k >= 0:
            return ft(div_round(num << k, d, rnd))
        return ft(div_round(num, d << -k, rnd))

    return lookup


def interpolator2d(tx: TypeLike, ty: TypeLike, bpx: "Sequence[V]", tbpx: TypeLike, bpy: "Sequence[V]",
                   tbpy: TypeLike, table: "Sequence[Sequence[V]]", ttab: TypeLike, out: TypeLike,
                   rnd: str) -> Binary:
    """2-D bilinear interpolation with end clamping of both inputs, rounded once (R14).

    ``table[i][j]`` is the value at ``(bpx[i], bpy[j])``: rows follow ``bpx``, columns ``bpy``.
    With x in segment i (``ex = x - bx_i``, ``dx = bx_{i+1} - bx_i``) and y in segment j
    (``ey``, ``dy``), the exact result is

        ``z = [(dx-ex)(dy-ey) t_ij + ex(dy-ey) t_{i+1,j} + (dx-ex)ey t_{i,j+1} + ex ey t_{i+1,j+1}] / (dx dy)``

    rounded once with ``rnd`` to ``out`` and saturated. If any type is float: in double, first
    along x (the 1-D formula at columns j and j+1), then along y; a NaN input gives NaN.
    """
    tab = tuple(tuple(row) for row in table)
    return _interpolator2d(_type(tx), _type(ty), tuple(bpx), _type(tbpx), tuple(bpy), _type(tbpy),
                           tab, _type(ttab), _type(out), rnd)


@lru_cache(maxsize=None)
def _interpolator2d(tx: DataType, ty: DataType, bpx: tuple[Any, ...], tbpx: DataType, bpy: tuple[Any, ...],
                    tbpy: DataType, table: tuple[tuple[Any, ...], ...], ttab: DataType, out: DataType,
                    rnd: str) -> Binary:
    check_rounding(rnd)
    _check_breakpoints(bpx, "2-D lookup table (x)")
    _check_breakpoints(bpy, "2-D lookup table (y)")
    if len(table) != len(bpx) or any(len(row) != len(bpy) for row in table):
        raise ParameterError(
            f"2-D lookup table: expected {len(bpx)} rows of {len(bpy)} values (rows follow bpx)"
        )
    if _any_float(tx, ty, tbpx, tbpy, ttab, out):
        rx, ry = _make_to_double(tx) or float, _make_to_double(ty) or float
        rbx, rby = _make_to_double(tbpx) or float, _make_to_double(tbpy) or float
        rt = _make_to_double(ttab) or float
        bx: list[Any] = [rbx(v) for v in bpx]  # floats here, stored ints in the fixed-point branch
        by: list[Any] = [rby(v) for v in bpy]
        t = [[rt(v) for v in row] for row in table]
        q = _make_from_double(out, rnd, "saturate") or _identity

        def lookup2_float(x: V, y: V) -> V:
            xr, yr = rx(x), ry(y)
            if xr != xr or yr != yr:
                return q(math.nan)
            xr = bx[0] if xr < bx[0] else bx[-1] if xr > bx[-1] else xr
            yr = by[0] if yr < by[0] else by[-1] if yr > by[-1] else yr
            i, j = _segment(bx, xr), _segment(by, yr)
            u = (xr - bx[i]) / (bx[i + 1] - bx[i])
            z0 = t[i][j] + u * (t[i + 1][j] - t[i][j])
            z1 = t[i][j + 1] + u * (t[i + 1][j + 1] - t[i][j + 1])
            return q(z0 + (yr - by[j]) * (z1 - z0) / (by[j + 1] - by[j]))

        return lookup2_float
    fx, fbx = _arith_view(tx).frac, _arith_view(tbpx).frac
    fy, fby = _arith_view(ty).frac, _arith_view(tbpy).frac
    gx, gy = max(fx, fbx), max(fy, fby)
    sx, sbx, sy, sby = gx - fx, gx - fbx, gy - fy, gy - fby
    bx = [v << sbx for v in bpx]
    by = [v << sby for v in bpy]
    k = _arith_view(out).frac - _arith_view(ttab).frac
    ft = _requantizer(0, out, rnd, "saturate")

    def lookup2(x: int, y: int) -> int:
        xv, yv = x << sx, y << sy
        xv = bx[0] if xv < bx[0] else bx[-1] if xv > bx[-1] else xv
        yv = by[0] if yv < by[0] else by[-1] if yv > by[-1] else yv
        i, j = _segment(bx, xv), _segment(by, yv)
        dx, dy = bx[i + 1] - bx[i], by[j + 1] - by[j]
        ex, ey = xv - bx[i], yv - by[j]
        r0, r1 = table[i], table[i + 1]
        num = ((dx - ex) * (dy - ey) * r0[j] + ex * (dy - ey) * r1[j]
               + (dx - ex) * ey * r0[j + 1] + ex * ey * r1[j + 1])
        den = dx * dy
        if k >= 0:
            return ft(div_round(num << k, den, rnd))
        return ft(div_round(num, den << -k, rnd))

    return lookup2


# ===================================================================== convenience wrappers
def convert(q: V, src: TypeLike, dst: TypeLike, rnd: str, ovf: str) -> V:
    """``converter(src, dst, rnd, ovf)(q)``."""
    return converter(src, dst, rnd, ovf)(q)


def add(a: V, ta: TypeLike, b: V, tb: TypeLike, out: TypeLike, rnd: str, ovf: str) -> V:
    """``adder(ta, tb, out, rnd, ovf)(a, b)``."""
    return adder(ta, tb, out, rnd, ovf)(a, b)


def sub(a: V, ta: TypeLike, b: V, tb: TypeLike, out: TypeLike, rnd: str, ovf: str) -> V:
    """``subtracter(ta, tb, out, rnd, ovf)(a, b)``."""
    return subtracter(ta, tb, out, rnd, ovf)(a, b)


def mul(a: V, ta: TypeLike, b: V, tb: TypeLike, out: TypeLike, rnd: str, ovf: str) -> V:
    """``multiplier(ta, tb, out, rnd, ovf)(a, b)``."""
    return multiplier(ta, tb, out, rnd, ovf)(a, b)


def div(a: V, ta: TypeLike, b: V, tb: TypeLike, out: TypeLike, rnd: str, ovf: str) -> V:
    """``divider(ta, tb, out, rnd, ovf)(a, b)``."""
    return divider(ta, tb, out, rnd, ovf)(a, b)


def neg(a: V, ta: TypeLike, out: TypeLike, rnd: str, ovf: str) -> V:
    """``negator(ta, out, rnd, ovf)(a)``."""
    return negator(ta, out, rnd, ovf)(a)


def abs_(a: V, ta: TypeLike, out: TypeLike, rnd: str, ovf: str) -> V:
    """``absolute(ta, out, rnd, ovf)(a)``."""
    return absolute(ta, out, rnd, ovf)(a)


def min_(a: V, ta: TypeLike, b: V, tb: TypeLike, out: TypeLike, rnd: str, ovf: str) -> V:
    """``minimum(ta, tb, out, rnd, ovf)(a, b)``."""
    return minimum(ta, tb, out, rnd, ovf)(a, b)


def max_(a: V, ta: TypeLike, b: V, tb: TypeLike, out: TypeLike, rnd: str, ovf: str) -> V:
    """``maximum(ta, tb, out, rnd, ovf)(a, b)``."""
    return maximum(ta, tb, out, rnd, ovf)(a, b)


def compare(op: str, a: V, ta: TypeLike, b: V, tb: TypeLike) -> int:
    """``comparator(op, ta, tb)(a, b)``."""
    return comparator(op, ta, tb)(a, b)


def shift(a: V, ta: TypeLike, n: int, out: TypeLike, rnd: str, ovf: str) -> V:
    """``shifter(ta, n, out, rnd, ovf)(a)``."""
    return shifter(ta, n, out, rnd, ovf)(a)


# ===================================================================== parameters
@dataclass(frozen=True)
class QuantizedParameter:
    """A real parameter value quantized offline into its type, with what that cost (R13).

    ``abs_error = |quantized - value|`` and ``rel_error = abs_error / |value|`` (0 when
    ``value == 0``, which is always exact; ``inf`` when a nonzero value quantizes to 0).
    """

    value: float
    type: DataType
    stored: V
    quantized: float
    abs_error: float
    rel_error: float

    @property
    def relative_lsb(self) -> float:
        """One LSB of the parameter type relative to its full scale: ``2**-(W-1)`` for a signed
        and ``2**-W`` for an unsigned fixed-point type, ``eps`` for floating types, 1 for boolean."""
        t = self.type
        if t.is_fixed:
            return 2.0 ** -(t.word - 1 if t.signed else t.word)
        return t.eps

    @property
    def lossy(self) -> bool:
        """The precision-loss diagnostic: the relative error exceeds one LSB of the parameter type
        relative to its full scale (``rel_error > relative_lsb``). A best-precision type never
        fires it; a type whose range is too wide for the value (or too coarse) does."""
        return self.rel_error > self.relative_lsb


def representable(value: float, t: TypeLike) -> bool:
    """True when nearest rounding brings ``value`` into ``t``'s range without saturating beyond
    half an LSB: ``t.min_real - eps/2 <= value <= t.max_real + eps/2`` (R13). Every float value is
    representable in a floating type."""
    t = _type(t)
    if t.is_float:
        return math.isfinite(value) and (t.word == 64 or not math.isinf(to_single(float(value))))
    if t.is_bool:
        return math.isfinite(value)
    if not math.isfinite(value):
        return False
    exact, scale = Fraction(value), Fraction(2) ** -t.frac
    half = scale / 2
    return t.min_stored * scale - half <= exact <= t.max_stored * scale + half


def _check_finite(value: float, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name}: expected a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"{name}: value {value} is not finite")
    return value if isinstance(value, int) else v


def best_precision_type(value: float, word: int = 16, signed: bool | None = None) -> DataType:
    """The fixed-point type of ``word`` bits with the largest fraction length (possibly negative,
    possibly larger than ``word``) into which ``value`` quantizes to nearest without overflow (R13).

    ``signed`` defaults to ``value < 0``; an unsigned type for a negative value is refused.
    ``value == 0`` gives fraction length ``word - 1`` (signed) or ``word`` (unsigned). The fraction
    length stays within the bounds of R1: a value so small that it wants more than
    ``MAX_FRACTION_LENGTH`` gets that (the quantization is then lossy, a diagnostic where a
    parameter is quantized), and a value too large for any ``word``-bit type with a fraction
    length of at least ``MIN_FRACTION_LENGTH`` is a ParameterError.
    """
    value = _check_finite(value, "best_precision_type")
    if signed is None:
        signed = value < 0
    if value < 0 and not signed:
        raise ParameterError(f"value {value} is negative and needs a signed type")
    probe = fixdt(signed, word, 0)  # validates the word length
    lo, hi = probe.min_stored, probe.max_stored
    if value == 0:
        return fixdt(signed, word, word - 1 if signed else word)
    # |value| = m * 2**e with 0.5 <= m < 1: frac = word - signed - e puts |value| * 2**frac in
    # [2**(w-s-1), 2**(w-s)); one more bit can still fit (a negative power of two), so start
    # two above and step down to the first that fits.
    _, e = math.frexp(value)
    frac = min(word - int(signed) - e + 2, MAX_FRACTION_LENGTH)
    while frac >= MIN_FRACTION_LENGTH:
        q = _float_to_fixed(value, frac, "nearest")
        if lo <= q <= hi:
            return fixdt(signed, word, frac)
        frac -= 1
    raise ParameterError(f"value {value!r} is too large for any {word}-bit fixed-point type: it would need "
                         f"a fraction length below {MIN_FRACTION_LENGTH} (docs/fixed-point.md R1)")


def quantize_parameter(value: float, t: TypeLike | None = None, word: int = 16,
                       signed: bool | None = None, name: str = "parameter") -> QuantizedParameter:
    """Quantize a parameter offline: to NEAREST with saturation (R13).

    If ``t`` is None, :func:`best_precision_type` ``(value, word, signed)`` is used. A fixed-point
    value outside ``[t.min_real - eps/2, t.max_real + eps/2]`` (what nearest rounding can bring into
    range) raises :class:`ParameterError`. Boolean: stored is ``value != 0``. Float ``t``: stored is
    the value rounded to ``t`` (exact for double); a value beyond the range of ``single`` raises.
    """
    value = _check_finite(value, name)
    t = best_precision_type(value, word, signed) if t is None else _type(t)
    exact = Fraction(value)
    if t.is_float:
        stored: V = float(value) if t.word == 64 else to_single(float(value))
        if math.isinf(stored):
            raise ParameterError(f"{name}: value {value} is not representable in {t.name} "
                                 f"(range [{t.min_real}, {t.max_real}])")
        qexact = Fraction(stored)
    elif t.is_bool:
        stored = 1 if value != 0 else 0
        qexact = Fraction(stored)
    else:
        if not representable(value, t):
            raise ParameterError(f"{name}: value {value} is not representable in {t.name} "
                                 f"(range [{t.min_real}, {t.max_real}])")
        stored = saturate(_float_to_fixed(value, t.frac, "nearest"), t)
        qexact = Fraction(stored) * Fraction(2) ** -t.frac
    abs_err = abs(qexact - exact)
    if value == 0:
        rel = 0.0 if abs_err == 0 else _INF
    elif qexact == 0:
        rel = _INF
    else:
        rel = float(abs_err / abs(exact))
    return QuantizedParameter(value=float(value), type=t, stored=stored,
                              quantized=real(stored, t), abs_error=float(abs_err), rel_error=rel)


# ===================================================================== floating-point functions
# The IR's ``call`` op: C99 <math.h> on doubles, with C's answers instead of Python's exceptions
# (NaN for a domain error, +-inf for an overflow or a pole), so both backends agree (R16).
def _c_exp(x: float) -> float:
    try:
        return math.exp(x)
    except OverflowError:
        return _INF


def _c_unary(f: Callable[[float], float]) -> Callable[[float], float]:
    """``f`` with C99's answers instead of exceptions: NaN for a domain error (sqrt(-1), sin(inf))."""
    def g(x: float) -> float:
        try:
            return f(x)
        except ValueError:
            return math.nan
    return g


def _c_log(x: float) -> float:
    if x == 0.0:
        return -_INF
    try:
        return math.log(x)
    except ValueError:
        return math.nan


def _c_pow(a: float, b: float) -> float:
    """C99 pow: pow(0, negative) is +-inf, overflow keeps the sign of the result."""
    try:
        return math.pow(a, b)
    except ZeroDivisionError:
        odd = b == math.floor(b) and math.fmod(b, 2.0) != 0.0
        return math.copysign(_INF, a) if odd else _INF
    except ValueError:
        if a == 0.0:
            odd = b == math.floor(b) and math.fmod(b, 2.0) != 0.0
            return math.copysign(_INF, a) if odd else _INF
        return math.nan
    except OverflowError:
        odd = b == math.floor(b) and math.fmod(b, 2.0) != 0.0
        return -_INF if (a < 0 and odd) else _INF


def _c_round(f: Callable[[float], int]) -> Callable[[float], float]:
    """C99 floor/ceil: a double result, and non-finite arguments returned unchanged."""
    def g(x: float) -> float:
        return float(f(x)) if math.isfinite(x) else x
    return g


#: float math functions as the generated code calls them (C99 <math.h> semantics: no exceptions)
MATH_FUNCTIONS: dict[str, Callable[..., float]] = {
    "sqrt": _c_unary(math.sqrt), "exp": _c_exp, "log": _c_log,
    "sin": _c_unary(math.sin), "cos": _c_unary(math.cos), "tan": _c_unary(math.tan),
    "tanh": math.tanh, "atan": math.atan, "atan2": math.atan2, "pow": _c_pow,
    "floor": _c_round(math.floor), "ceil": _c_round(math.ceil),
}
