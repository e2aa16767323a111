"""Exact references for the fixed-point tests, written from the definitions of the rounding
modes (docs/fixed-point.md), independently of mbd.fixpt."""
from __future__ import annotations

import math
from fractions import Fraction


def ref_round(x: Fraction, mode: str) -> int:
    """``x`` rounded to an integer by one of the six rounding modes."""
    lo, hi = math.floor(x), math.ceil(x)
    if mode == "floor":
        return lo
    if mode == "ceiling":
        return hi
    if mode == "zero":
        return lo if x >= 0 else hi
    rest = x - lo
    if rest < Fraction(1, 2):
        return lo
    if rest > Fraction(1, 2):
        return hi
    return {"nearest": hi, "round": hi if x > 0 else lo, "convergent": lo if lo % 2 == 0 else hi}[mode]
