"""mbd.intervals against brute force: every operation's interval is the smallest one containing
every result over all members of small operand intervals (or, for shr, the stated hull)."""
from __future__ import annotations

import itertools

import pytest

from mbd import fixpt
from mbd.errors import DataTypeError
from mbd.intervals import Interval
from mbd.types import BOOLEAN, DOUBLE, fixdt

#: every interval within [-5, 5]: small enough to enumerate, with both signs and zero crossings
SMALL = [Interval(lo, hi) for lo in range(-5, 6) for hi in range(lo, 6)]


def _tight(values) -> Interval:
    values = list(values)
    return Interval(min(values), max(values))


def _pairs():
    # every pair would be 66**2 = 4356: enough, and still fast
    return itertools.product(SMALL, SMALL)


def _members(i: Interval) -> range:
    return range(i.lo, i.hi + 1)


@pytest.mark.parametrize("name, op, iop", [
    ("add", lambda x, y: x + y, lambda a, b: a + b),
    ("sub", lambda x, y: x - y, lambda a, b: a - b),
    ("mul", lambda x, y: x * y, lambda a, b: a * b),
    ("min", min, Interval.minimum),
    ("max", max, Interval.maximum),
])
def test_binary_operations_are_the_tight_range(name, op, iop):
    for a, b in _pairs():
        want = _tight(op(x, y) for x in _members(a) for y in _members(b))
        assert iop(a, b) == want, (name, a, b)


def test_hull_contains_both_and_min_max_of_pairs():
    for a, b in _pairs():
        h = a.hull(b)
        assert a.within(h) and b.within(h)
        assert _tight([*_members(a), *_members(b)]) == h
        assert a.minimum(b).within(h) and a.maximum(b).within(h)


def test_unary_operations_are_the_tight_range():
    for a in SMALL:
        assert -a == _tight(-x for x in _members(a))
        assert abs(a) == _tight(abs(x) for x in _members(a))
        for k in range(4):
            assert a.scale(k) == _tight(x * 2 ** k for x in _members(a))


@pytest.mark.parametrize("rnd", fixpt.ROUNDING_MODES)
def test_shr_bounds_every_rounding_and_rounded_is_tight(rnd):
    for a in SMALL:
        for s in range(4):
            results = [fixpt.shift_round(x, s, rnd) for x in _members(a)]
            hull = a.shr(s)
            assert all(r in hull for r in results), (a, s, rnd)
            # the hull is floor(lo / 2^s) .. ceil(hi / 2^s), computed here with Python's // on reals
            assert hull == Interval(a.lo // 2 ** s, -((-a.hi) // 2 ** s))
            # a monotonic rounding's image is exactly [r(lo), r(hi)]
            assert a.rounded(lambda v: fixpt.shift_round(v, s, rnd)) == _tight(results)


def test_fits_in_types_and_integers():
    s8 = fixdt(True, 8, 3)
    assert Interval(-128, 127).fits(s8) and not Interval(-129, 0).fits(s8) and not Interval(0, 128).fits(s8)
    assert Interval(0, 255).fits(fixdt(False, 8, 0)) and not Interval(-1, 3).fits(fixdt(False, 8, 0))
    assert Interval.of_type(BOOLEAN) == Interval(0, 1)
    assert Interval(-(2 ** 31), 2 ** 31 - 1).fits_signed(32)
    assert not Interval(0, 2 ** 31).fits_signed(32) and Interval(0, 2 ** 31).fits_signed(64)
    assert Interval(-2, 2).widen(3) == Interval(-5, 5)
    assert Interval(-3, 9).meet(Interval(0, 20)) == Interval(0, 9)
    with pytest.raises(DataTypeError, match="double"):
        Interval.of_type(DOUBLE)


def test_empty_and_non_integer_intervals_are_refused():
    with pytest.raises(ValueError, match="empty"):
        Interval(1, 0)
    with pytest.raises(ValueError, match="empty"):
        Interval(0, 1).meet(Interval(3, 4))
    with pytest.raises(TypeError):
        Interval(0.5, 1)  # type: ignore[arg-type]


def test_fixpt_elides_saturation_exactly_when_the_interval_fits():
    """The shared analysis decides fixpt's elision: an adder whose exact range fits its output
    never clamps (and computes the exact sum), one whose range does not fit saturates."""
    s4 = fixdt(True, 4, 0)   # [-8, 7]
    s8 = fixdt(True, 8, 0)
    fits = fixpt.adder(s4, s4, s8, "floor", "saturate")   # [-16, 14] fits s8
    for a in range(-8, 8):
        for b in range(-8, 8):
            assert fits(a, b) == a + b
    clamps = fixpt.adder(s8, s8, s8, "floor", "saturate")
    assert clamps(100, 100) == 127 and clamps(-100, -100) == -128
