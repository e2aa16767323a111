"""Exact integer interval arithmetic: the one range analysis of stored fixed-point values.

An :class:`Interval` ``[lo, hi]`` is the set of integers ``lo <= v <= hi`` (never empty). Each
operation returns an interval that contains every result of the operation applied to members of
its operands: for ``+``, ``-``, ``*``, negation, ``abs``, exact scaling by ``2**k`` and the
rounding right shifts these are also the *smallest* such intervals (the bounds are attained),
because each of them is monotonic in each operand or attains its extremes at the corners.

Two users share it, and must agree for the generated C to be bit-exact with the model:

* ``mbd.fixpt`` leaves the overflow step (saturation or wrapping) out when the rounded range of the
  exact intermediate fits the output type (:func:`mbd.fixpt._requantizer`);
* ``codegen.cprint`` leaves the same saturation out, and picks the C type (``int32_t`` or
  ``int64_t``) of every intermediate from its interval (:meth:`Interval.fits_signed`).

Python integers are unbounded, so nothing here overflows.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from mbd.errors import DataTypeError
from mbd.types import DataType


@dataclass(frozen=True)
class Interval:
    """The integers ``lo .. hi`` (both included); ``lo <= hi`` is required."""

    lo: int
    hi: int

    def __post_init__(self) -> None:
        if not (isinstance(self.lo, int) and isinstance(self.hi, int)):
            raise TypeError(f"interval bounds must be integers, got [{self.lo!r}, {self.hi!r}]")
        if self.lo > self.hi:
            raise ValueError(f"empty interval [{self.lo}, {self.hi}]")

    # ----------------------------------------------------------------- construction
    @staticmethod
    def of_type(t: DataType) -> "Interval":
        """The stored values of a fixed-point or boolean type (boolean is ``[0, 1]``, as ``ufix1``
        in arithmetic); a floating type has no stored-integer range (:class:`DataTypeError`)."""
        if t.is_bool:
            return Interval(0, 1)
        if t.is_float:
            raise DataTypeError(f"{t.name} has no stored-integer range")
        return Interval(t.min_stored, t.max_stored)

    @staticmethod
    def signed(bits: int) -> "Interval":
        """The values of a two's complement integer of ``bits`` bits: ``[-2**(bits-1), 2**(bits-1) - 1]``."""
        return Interval(-(1 << (bits - 1)), (1 << (bits - 1)) - 1)

    @staticmethod
    def point(v: int) -> "Interval":
        return Interval(v, v)

    # ----------------------------------------------------------------- arithmetic
    def __add__(self, other: "Interval") -> "Interval":
        return Interval(self.lo + other.lo, self.hi + other.hi)

    def __sub__(self, other: "Interval") -> "Interval":
        return Interval(self.lo - other.hi, self.hi - other.lo)

    def __mul__(self, other: "Interval") -> "Interval":
        c = [x * y for x in (self.lo, self.hi) for y in (other.lo, other.hi)]
        return Interval(min(c), max(c))

    def __neg__(self) -> "Interval":
        return Interval(-self.hi, -self.lo)

    def __abs__(self) -> "Interval":
        lo = 0 if self.lo <= 0 <= self.hi else min(abs(self.lo), abs(self.hi))
        return Interval(lo, max(abs(self.lo), abs(self.hi)))

    def scale(self, k: int) -> "Interval":
        """``v * 2**k`` for ``k >= 0`` (exact)."""
        if k < 0:
            raise ValueError(f"scale by 2**{k}: use shr() for a right shift")
        return Interval(self.lo << k, self.hi << k)

    def shr(self, s: int) -> "Interval":
        """A hull of ``round(v * 2**-s)`` for ``s >= 0`` under *every* rounding mode: from
        ``floor(lo / 2**s)`` to ``ceil(hi / 2**s)``."""
        if s < 0:
            raise ValueError(f"right shift by {s}: use scale() for a left shift")
        return Interval(self.lo >> s, -((-self.hi) >> s))

    def rounded(self, rs: Callable[[int], int]) -> "Interval":
        """The image under a monotonic (non-decreasing) map ``rs``, such as a rounding right shift
        of ``mbd.fixpt``: ``[rs(lo), rs(hi)]``."""
        return Interval(rs(self.lo), rs(self.hi))

    def minimum(self, other: "Interval") -> "Interval":
        """The exact range of ``min(a, b)``."""
        return Interval(min(self.lo, other.lo), min(self.hi, other.hi))

    def maximum(self, other: "Interval") -> "Interval":
        """The exact range of ``max(a, b)``."""
        return Interval(max(self.lo, other.lo), max(self.hi, other.hi))

    def hull(self, other: "Interval") -> "Interval":
        """The smallest interval containing both (the range of ``c ? a : b`` for any ``c``)."""
        return Interval(min(self.lo, other.lo), max(self.hi, other.hi))

    def meet(self, other: "Interval") -> "Interval":
        """The intersection; :class:`ValueError` if it is empty."""
        return Interval(max(self.lo, other.lo), min(self.hi, other.hi))

    def clamp(self, bounds: "Interval") -> "Interval":
        """The exact range of ``v`` saturated to ``bounds`` (``min(max(v, lo), hi)``)."""
        lo = min(max(self.lo, bounds.lo), bounds.hi)
        hi = max(min(self.hi, bounds.hi), bounds.lo)
        return Interval(lo, hi)

    def widen(self, headroom: int) -> "Interval":
        """``[lo - headroom, hi + headroom]``: room for a rounding bias or a negation."""
        return Interval(self.lo - headroom, self.hi + headroom)

    # ----------------------------------------------------------------- containment
    def within(self, other: "Interval") -> bool:
        """Every member of ``self`` is a member of ``other``."""
        return other.lo <= self.lo and self.hi <= other.hi

    def fits(self, t: DataType) -> bool:
        """Every member is a stored value of the fixed-point or boolean type ``t``."""
        return self.within(Interval.of_type(t))

    def fits_signed(self, bits: int) -> bool:
        """Every member is a value of a ``bits``-bit two's complement integer (``int32_t``: 32)."""
        return self.within(Interval.signed(bits))

    def __contains__(self, v: int) -> bool:
        return self.lo <= v <= self.hi

    def __str__(self) -> str:
        return f"[{self.lo}, {self.hi}]"
