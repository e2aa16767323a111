"""Unit tests of mbd.fixpt, one or more per rule of docs/fixed-point.md (rule ID in each name).

Expected values are worked out by hand (the arithmetic is in the comments) or by an independent
formula over ``fractions.Fraction`` (``ref_round``, in ``_exact.py``), never copied from the code's output.
"""
from __future__ import annotations

import math
import random
from fractions import Fraction

import numpy as np
import pytest

from mbd import fixpt as fx
from mbd.errors import DataTypeError, ParameterError
from mbd.types import (BOOLEAN, DOUBLE, INT8, INT16, INT32, SINGLE, UINT8, fixdt,
                       parse_type)

from support.exact import ref_round

T = parse_type
MODES = fx.ROUNDING_MODES
INF, NAN = math.inf, math.nan


def ref_fit(q: int, signed: bool, word: int, ovf: str) -> int:
    lo, hi = (-(2 ** (word - 1)), 2 ** (word - 1) - 1) if signed else (0, 2**word - 1)
    if ovf == "saturate":
        return max(lo, min(hi, q))
    return (q - lo) % 2**word + lo


# ============================================================================ R1 type names
def test_R1_type_names_parse_with_negative_and_large_fraction_lengths():
    assert T("sfix16_En8") == fixdt(True, 16, 8)
    assert T("ufix8_En12") == fixdt(False, 8, 12)  # fraction longer than the word
    assert T("sfix16_E2").frac == -2 and T("sfix16_E2").eps == 4.0
    assert T("int16") == INT16 and T("uint8") == UINT8 and T("boolean") == BOOLEAN
    assert T("ufix12") == fixdt(False, 12, 0)


@pytest.mark.parametrize("bad", ["sfix", "fix16_En3", "int12", "sfix33_En2", "sfix1", "float"])
def test_R1_unknown_type_names_raise(bad):
    with pytest.raises(DataTypeError):
        T(bad)


# The fraction length bound: -992 <= F <= 1074 (docs/fixed-point.md R1). At the bound every stored
# value's real value q * 2^-F is exact in double (checked against Fraction, exactly); one past it
# the type itself is refused with a DataTypeError naming the type and the bound.
@pytest.mark.parametrize("name, stored", [
    ("sfix16_En1074", [1, -1, 12345, -(2**15), 2**15 - 1]),
    ("ufix32_En1074", [1, 2**32 - 1]),
    ("sfix32_E992", [1, -(2**31), 2**31 - 1]),
    ("ufix32_E992", [1, 2**32 - 1]),
])
def test_R1_fraction_length_at_the_bound_converts_every_stored_value_exactly(name, stored):
    t = T(name)
    for q in stored:
        exact = Fraction(q) * Fraction(2) ** -t.frac
        got = fx.convert(q, t, DOUBLE, "nearest", "saturate")
        assert math.isfinite(got) and Fraction(got) == exact, (name, q)
        # single: the exact value rounded once to binary32 (numpy rounds the exact double)
        want_single = float(np.float32(float(exact))) if abs(exact) < 2**128 else math.copysign(INF, q)
        assert fx.convert(q, t, SINGLE, "nearest", "saturate") == want_single, (name, q)
        # and back: the exact real value quantizes to the same stored value
        assert fx.quantize(got, t) == q


def test_R1_smallest_and_largest_real_values_at_the_bound():
    assert fx.convert(1, T("sfix16_En1074"), DOUBLE, "nearest", "saturate") == math.ldexp(1.0, -1074) > 0
    biggest = fx.convert(2**32 - 1, T("ufix32_E992"), DOUBLE, "nearest", "saturate")
    assert biggest == (2**32 - 1) * 2.0**992 < 1.7976931348623157e308


@pytest.mark.parametrize("name, frac, bound", [
    ("sfix16_En1075", 1075, 1074), ("ufix32_En1075", 1075, 1074), ("sfix16_En1100", 1100, 1074),
    ("sfix16_E993", -993, -992), ("ufix32_E993", -993, -992), ("sfix16_E1100", -1100, -992),
])
def test_R1_fraction_length_one_past_the_bound_raises_naming_type_and_bound(name, frac, bound):
    message = rf"^{name}: fraction length {frac} is beyond {bound}"
    with pytest.raises(DataTypeError, match=message):
        T(name)
    with pytest.raises(DataTypeError, match=message):
        fixdt(name.startswith("s"), int(name[4:6]), frac)
    # the reported failures: an OverflowError (E1100) and a silent 0.0 (En1100) before
    with pytest.raises(DataTypeError, match=message):
        fx.convert(3, name, "double", "nearest", "saturate")


def test_R13_best_precision_type_stays_within_the_fraction_length_bound():
    tiny = fx.best_precision_type(math.ldexp(1.0, -1074), 16)
    assert tiny.frac == 1074 and fx.quantize(math.ldexp(1.0, -1074), tiny) == 1
    assert fx.best_precision_type(3 * math.ldexp(1.0, -1070), 16).frac == 1074   # stored 48
    with pytest.raises(ParameterError, match="too large for any 16-bit"):
        fx.best_precision_type(1e305, 16)     # > (2^16 - 1) * 2^992 ~ 2.7e303
    # 1e303 / 2^992 ~ 23900 fits 15 bits, 1e303 / 2^991 ~ 47800 does not
    assert fx.best_precision_type(1e303, 16, signed=True).frac == -992


def test_R1_unknown_modes_raise_naming_the_mode():
    with pytest.raises(DataTypeError, match="'banker'"):
        fx.check_rounding("banker")
    with pytest.raises(DataTypeError, match="'clip'"):
        fx.check_overflow("clip")
    with pytest.raises(DataTypeError, match="'trunc'"):
        fx.converter(INT16, INT8, "trunc", "wrap")
    with pytest.raises(DataTypeError):
        fx.adder(INT16, INT16, INT16, "floor", "sat")
    assert fx.check_rounding("convergent") == "convergent"
    assert fx.check_overflow("wrap") == "wrap"


# ============================================================================ R2 real value
def test_R2_real_value_is_stored_times_two_to_minus_frac():
    assert fx.real(384, T("sfix16_En8")) == 1.5  # 384 / 256
    assert fx.real(-3, T("sfix8_E2")) == -12.0  # -3 * 4
    assert fx.real(1, T("ufix8_En12")) == 2.0**-12
    assert fx.real(1, BOOLEAN) == 1.0
    assert fx.real(0.25, DOUBLE) == 0.25


def test_R2_boolean_operands_are_ufix1():
    # true + true = 2 in uint8; true * 200 = 200; true - true = 0
    assert fx.add(1, BOOLEAN, 1, BOOLEAN, UINT8, "floor", "wrap") == 2
    assert fx.mul(1, BOOLEAN, 200, UINT8, UINT8, "floor", "wrap") == 200
    assert fx.sub(1, BOOLEAN, 1, BOOLEAN, INT8, "floor", "wrap") == 0
    # true (1) into sfix8_En4 is 1.0 -> stored 16
    assert fx.convert(1, BOOLEAN, T("sfix8_En4"), "floor", "wrap") == 16


# ============================================================================ R3 rounding
#           2.5  -2.5  3.5  -3.5   (ties: x / 2 with x = 5, -5, 7, -7)
TIES = {
    "floor":      (2, -3, 3, -4),
    "ceiling":    (3, -2, 4, -3),
    "zero":       (2, -2, 3, -3),
    "nearest":    (3, -2, 4, -3),
    "round":      (3, -3, 4, -4),
    "convergent": (2, -2, 4, -4),
}
#           2.25 -2.25 2.75 -2.75  (non-ties: x / 4 with x = 9, -9, 11, -11)
NON_TIES = {
    "floor":      (2, -3, 2, -3),
    "ceiling":    (3, -2, 3, -2),
    "zero":       (2, -2, 2, -2),
    "nearest":    (2, -2, 3, -3),
    "round":      (2, -2, 3, -3),
    "convergent": (2, -2, 3, -3),
}


@pytest.mark.parametrize("mode", MODES)
def test_R3_shift_round_ties_and_non_ties(mode):
    assert tuple(fx.shift_round(x, 1, mode) for x in (5, -5, 7, -7)) == TIES[mode]
    assert tuple(fx.shift_round(x, 2, mode) for x in (9, -9, 11, -11)) == NON_TIES[mode]


@pytest.mark.parametrize("mode", MODES)
def test_R3_div_round_ties_and_non_ties(mode):
    assert tuple(fx.div_round(x, 2, mode) for x in (5, -5, 7, -7)) == TIES[mode]
    # the same with a negative divisor: 5/-2 = -2.5 ...
    assert tuple(fx.div_round(-x, -2, mode) for x in (5, -5, 7, -7)) == TIES[mode]
    assert tuple(fx.div_round(x, 4, mode) for x in (9, -9, 11, -11)) == NON_TIES[mode]
    # 7/3 = 2.33, -7/3, 8/3 = 2.67, -8/3
    expected = {"floor": (2, -3, 2, -3), "ceiling": (3, -2, 3, -2), "zero": (2, -2, 2, -2)}
    got = tuple(fx.div_round(n, 3, mode) for n in (7, -7, 8, -8))
    assert got == expected.get(mode, (2, -2, 3, -3))


def test_R3_convergent_ties_to_even():
    # 0.5 -> 0, 1.5 -> 2, 2.5 -> 2, -0.5 -> 0, -1.5 -> -2
    assert [fx.shift_round(x, 1, "convergent") for x in (1, 3, 5, -1, -3)] == [0, 2, 2, 0, -2]
    assert fx.quantize(0.5, INT8, "convergent") == 0
    assert fx.quantize(1.5, INT8, "convergent") == 2


def test_R3_nearest_ties_toward_plus_infinity_round_away_from_zero():
    # -0.5: nearest -> 0, round -> -1; 0.5: both -> 1
    assert fx.shift_round(-1, 1, "nearest") == 0 and fx.shift_round(-1, 1, "round") == -1
    assert fx.shift_round(1, 1, "nearest") == 1 and fx.shift_round(1, 1, "round") == 1


def test_R3_left_shift_and_zero_shift_are_exact():
    assert fx.shift_round(-3, -4, "floor") == -48
    assert fx.shift_round(-3, 0, "ceiling") == -3


def test_R3_div_round_by_zero_raises():
    with pytest.raises(ZeroDivisionError):
        fx.div_round(1, 0, "floor")


@pytest.mark.parametrize("mode", MODES)
def test_R3_primitives_match_the_definition_exhaustively(mode):
    for x in range(-130, 131):
        for s in range(0, 6):
            assert fx.shift_round(x, s, mode) == ref_round(Fraction(x, 2**s), mode), (x, s)
        for d in (-7, -3, -2, 1, 2, 3, 6, 10):
            assert fx.div_round(x, d, mode) == ref_round(Fraction(x, d), mode), (x, d)


def test_R3_primitives_are_exact_beyond_64_bits():
    x = -(3 << 200) - (1 << 99)  # = -(3 * 2**100 + 0.5) * 2**100: a tie at shift 100
    assert fx.shift_round(x, 100, "nearest") == -(3 << 100)
    assert fx.shift_round(x, 100, "round") == -(3 << 100) - 1
    assert fx.div_round(10**40 + 1, 10**20, "ceiling") == 10**20 + 1


# ============================================================================ R4 overflow
def test_R4_saturate_and_wrap_at_both_ends_signed():
    assert fx.saturate(128, INT8) == 127 and fx.saturate(-129, INT8) == -128
    assert fx.wrap(128, INT8) == -128  # 0x80
    assert fx.wrap(-129, INT8) == 127  # 0x7F
    assert fx.wrap(256 + 5, INT8) == 5
    assert fx.wrap(-(2**40) - 1, INT8) == -1  # low 8 bits all ones
    assert fx.wrap(2**31, INT32) == -(2**31)


def test_R4_saturate_and_wrap_unsigned_and_boolean():
    assert fx.saturate(-1, UINT8) == 0 and fx.wrap(-1, UINT8) == 255
    assert fx.saturate(300, UINT8) == 255 and fx.wrap(300, UINT8) == 44  # 300 - 256
    assert fx.wrap(2, BOOLEAN) == 0 and fx.wrap(3, BOOLEAN) == 1
    assert fx.saturate(5, BOOLEAN) == 1
    assert fx.fit(300, UINT8, "saturate") == 255 and fx.fit(300, UINT8, "wrap") == 44
    with pytest.raises(DataTypeError):
        fx.fit(3, UINT8, "modulo")


# ============================================================================ R5 conversion
@pytest.mark.parametrize("mode", MODES)
def test_R5_fixed_to_fixed_conversion_rounds_ties(mode):
    # sfix16_En8 392 = 1.53125 -> sfix8_En4: 392 / 16 = 24.5 (a tie); -392 -> -24.5
    src, dst = T("sfix16_En8"), T("sfix8_En4")
    pos = {"floor": 24, "ceiling": 25, "zero": 24, "nearest": 25, "round": 25, "convergent": 24}
    neg = {"floor": -25, "ceiling": -24, "zero": -24, "nearest": -24, "round": -25,
           "convergent": -24}
    assert fx.convert(392, src, dst, mode, "saturate") == pos[mode]
    assert fx.convert(-392, src, dst, mode, "saturate") == neg[mode]


def test_R5_conversion_overflow_and_negative_fraction_lengths():
    # int16 1000 -> int8: saturate 127; wrap 1000 - 4*256 = -24
    assert fx.convert(1000, INT16, INT8, "floor", "saturate") == 127
    assert fx.convert(1000, INT16, INT8, "floor", "wrap") == -24
    assert fx.convert(-1000, INT16, UINT8, "floor", "saturate") == 0
    # int16 -> sfix8_E2 (resolution 4): 100/4 = 25; 102/4 = 25.5; 1000/4 = 250 > 127
    e2 = T("sfix8_E2")
    assert fx.convert(100, INT16, e2, "floor", "wrap") == 25
    assert fx.convert(102, INT16, e2, "nearest", "wrap") == 26
    assert fx.convert(102, INT16, e2, "floor", "wrap") == 25
    assert fx.convert(1000, INT16, e2, "floor", "saturate") == 127
    # sfix8_E2 -> int16 is a left shift: 25 * 4
    assert fx.convert(25, e2, INT16, "floor", "wrap") == 100
    # sfix8_En2 5 (1.25) -> sfix16_En6: 5 * 16
    assert fx.convert(5, T("sfix8_En2"), T("sfix16_En6"), "zero", "wrap") == 80


def test_R5_quantize_is_exact_on_the_float():
    q15 = T("sfix16_En15")
    # 0.1 * 32768 = 3276.8 (the double 0.1 is a hair above 0.1, still 3276.80...)
    assert fx.quantize(0.1, q15) == 3277 and fx.quantize(0.1, q15, "floor") == 3276
    # the double just above 2.5 is not a tie: convergent gives 3, not 2
    above = math.nextafter(2.5, INF)
    assert fx.quantize(2.5, INT8, "convergent") == 2 and fx.quantize(above, INT8, "convergent") == 3
    below = math.nextafter(-2.5, 0.0)  # -2.4999...: nearest -2, round -2, floor -3
    assert fx.quantize(below, INT8, "round") == -2 and fx.quantize(-2.5, INT8, "round") == -3
    # a huge double wraps as the exact integer it is
    assert fx.quantize(1e300, INT32, "floor", "wrap") == ref_fit(int(1e300), True, 32, "wrap")
    assert fx.quantize(1e300, INT32, "floor", "saturate") == 2**31 - 1
    # resolution 2**-40: 2**-41 is a tie between 0 and 1 LSB
    assert fx.quantize(2.0**-41, T("ufix8_En40"), "nearest") == 1
    assert fx.quantize(2.0**-41, T("ufix8_En40"), "convergent") == 0


def test_R5_conversion_to_and_from_floats():
    # 2**24 + 1 is halfway between the binary32 values 2**24 and 2**24 + 2: ties to even
    assert fx.convert(2**24 + 1, INT32, SINGLE, "floor", "wrap") == 2.0**24
    assert fx.convert(2**24 + 3, INT32, SINGLE, "floor", "wrap") == 2.0**24 + 4
    assert fx.convert(384, T("sfix16_En8"), DOUBLE, "floor", "wrap") == 1.5
    assert fx.convert(0.1, DOUBLE, SINGLE, "floor", "wrap") == float(np.float32(0.1))
    assert fx.to_single(0.1) == 0.100000001490116119384765625
    # binary32 max is (2 - 2**-23) * 2**127; halfway to 2**128 rounds (to even) to infinity
    fmax = (2 - 2.0**-23) * 2.0**127
    assert fx.to_single(fmax + 2.0**103) == INF  # exactly the halfway point
    assert fx.to_single(math.nextafter(fmax + 2.0**103, 0)) == fmax
    assert fx.to_single(-1e39) == -INF and math.isnan(fx.to_single(NAN))
    assert fx.convert(fmax, SINGLE, DOUBLE, "floor", "wrap") == fmax


# ============================================================================ R6 arithmetic
def test_R6_add_aligns_binary_points_then_rounds_once():
    # sfix8_En4 23 (1.4375) + sfix8_En2 -5 (-1.25) = 0.1875; into sfix8_En2: 0.75 LSB
    a, b, out = T("sfix8_En4"), T("sfix8_En2"), T("sfix8_En2")
    assert fx.add(23, a, -5, b, out, "nearest", "saturate") == 1
    assert fx.add(23, a, -5, b, out, "floor", "saturate") == 0
    # full precision out: 0.1875 * 16 = 3
    assert fx.add(23, a, -5, b, T("sfix16_En4"), "floor", "wrap") == 3


def test_R6_add_and_sub_overflow():
    # int8 100 + 100 = 200: saturate 127, wrap 200 - 256 = -56
    assert fx.add(100, INT8, 100, INT8, INT8, "floor", "saturate") == 127
    assert fx.add(100, INT8, 100, INT8, INT8, "floor", "wrap") == -56
    assert fx.add(100, INT8, 100, INT8, INT16, "floor", "wrap") == 200
    # uint8 3 - 5 = -2: saturate 0, wrap 254
    assert fx.sub(3, UINT8, 5, UINT8, UINT8, "floor", "saturate") == 0
    assert fx.sub(3, UINT8, 5, UINT8, UINT8, "floor", "wrap") == 254
    assert fx.sub(3, UINT8, 5, UINT8, INT8, "floor", "wrap") == -2


def test_R6_multiply_full_precision_product():
    q8 = T("sfix16_En8")
    # 1.5 * 2.25 = 3.375 = 864 / 256
    assert fx.mul(384, q8, 576, q8, q8, "floor", "saturate") == 864
    # 257/256 squared = 66049 / 65536 = 258.0039 / 256: floor/nearest 258, ceiling 259
    assert fx.mul(257, q8, 257, q8, q8, "nearest", "saturate") == 258
    assert fx.mul(257, q8, 257, q8, q8, "ceiling", "saturate") == 259
    # -1.00390625 * 1.00390625 = -258.0039 / 256: floor -259, zero -258
    assert fx.mul(-257, q8, 257, q8, q8, "floor", "saturate") == -259
    assert fx.mul(-257, q8, 257, q8, q8, "zero", "saturate") == -258
    # int8 100 * 100 = 10000 = 39*256 + 16: wrap 16, saturate 127
    assert fx.mul(100, INT8, 100, INT8, INT8, "floor", "wrap") == 16
    assert fx.mul(100, INT8, 100, INT8, INT8, "floor", "saturate") == 127
    # int32 min squared = 2**62: in sfix32_E31 that is stored 2**31 > max, saturates;
    # in sfix32_E32 it is stored 2**30
    assert fx.mul(-(2**31), INT32, -(2**31), INT32, T("sfix32_E31"), "floor", "saturate") == 2**31 - 1
    assert fx.mul(-(2**31), INT32, -(2**31), INT32, T("sfix32_E32"), "floor", "saturate") == 2**30


def test_R6_negation_and_absolute_value_of_the_most_negative_value():
    # -(-128) = 128: int8 saturates to 127, wraps to -128; int16 holds it
    assert fx.neg(-128, INT8, INT8, "floor", "saturate") == 127
    assert fx.neg(-128, INT8, INT8, "floor", "wrap") == -128
    assert fx.neg(-128, INT8, INT16, "floor", "wrap") == 128
    assert fx.abs_(-128, INT8, INT8, "floor", "saturate") == 127
    assert fx.abs_(-128, INT8, UINT8, "floor", "saturate") == 128
    assert fx.neg(5, UINT8, UINT8, "floor", "saturate") == 0
    # |-2.75| (sfix8_En2 -11) into sfix8_En1: 5.5 LSB -> nearest 6, floor 5
    assert fx.abs_(-11, T("sfix8_En2"), T("sfix8_En1"), "nearest", "wrap") == 6
    assert fx.abs_(-11, T("sfix8_En2"), T("sfix8_En1"), "floor", "wrap") == 5


def test_R6_min_and_max_of_exact_reals_across_binary_points():
    a, b, out = T("sfix8_En4"), T("sfix8_En1"), T("sfix8_En2")
    # min(1.5, 1.0) = 1.0 -> 4;  max = 1.5 -> 6
    assert fx.min_(24, a, 2, b, out, "floor", "wrap") == 4
    assert fx.max_(24, a, 2, b, out, "floor", "wrap") == 6
    # max(0.0625, -64) into int8: 0.0625 -> ceiling 1, floor 0
    assert fx.max_(1, a, -128, b, INT8, "ceiling", "wrap") == 1
    assert fx.max_(1, a, -128, b, INT8, "floor", "wrap") == 0
    assert fx.min_(1, a, -128, b, INT8, "floor", "wrap") == -64


# ============================================================================ R7 boolean
def test_R7_conversion_to_boolean_is_nonzero():
    assert fx.convert(1, T("sfix8_En4"), BOOLEAN, "floor", "saturate") == 1  # 0.0625 != 0
    assert fx.convert(-3, INT8, BOOLEAN, "floor", "wrap") == 1  # no rounding, no wrap
    assert fx.convert(0, INT8, BOOLEAN, "floor", "wrap") == 0
    assert fx.convert(0.3, DOUBLE, BOOLEAN, "floor", "wrap") == 1
    assert fx.quantize(-0.0, BOOLEAN) == 0
    assert fx.add(1, INT8, -1, INT8, BOOLEAN, "floor", "wrap") == 0
    assert fx.add(2, INT8, -1, INT8, BOOLEAN, "floor", "wrap") == 1
    assert fx.div(1, INT8, 3, INT8, BOOLEAN, "floor", "wrap") == 1  # 1/3 != 0


# ============================================================================ R8 division
@pytest.mark.parametrize("mode", MODES)
def test_R8_division_rounds_once(mode):
    # int16 7/2 = 3.5, -7/2 = -3.5 (ties), 7/-2
    assert tuple(fx.div(n, INT16, 2, INT16, INT16, mode, "wrap") for n in (7, -7)) == TIES[mode][2:]
    assert fx.div(7, INT16, -2, INT16, INT16, mode, "wrap") == TIES[mode][3]


def test_R8_division_with_fraction_lengths():
    q8 = T("sfix16_En8")
    # 1.0 / 3.0 into sfix16_En15: 32768/3 = 10922.67
    assert fx.div(256, q8, 768, q8, T("sfix16_En15"), "nearest", "saturate") == 10923
    assert fx.div(256, q8, 768, q8, T("sfix16_En15"), "floor", "saturate") == 10922
    # into sfix16_E2: 100/3 = 33.33 real, / 4 = 8.33 stored
    assert fx.div(100, INT16, 3, INT16, T("sfix16_E2"), "floor", "saturate") == 8
    assert fx.div(100, INT16, 3, INT16, T("sfix16_E2"), "ceiling", "saturate") == 9
    # rounding once: 249/100 = 2.49 -> nearest 2 (rounding to 1 fraction bit first, 2.5, then to
    # an integer would give 3)
    assert fx.div(249, INT16, 100, INT16, INT16, "nearest", "saturate") == 2
    # 1 / (1/256) = 256 does not fit int8: saturate 127, wrap 0
    assert fx.div(1, INT8, 1, T("sfix8_En8"), INT8, "floor", "saturate") == 127
    assert fx.div(1, INT8, 1, T("sfix8_En8"), INT8, "floor", "wrap") == 0


@pytest.mark.parametrize("ovf", fx.OVERFLOW_MODES)
def test_R8_division_by_zero(ovf):
    assert fx.div(5, INT16, 0, INT16, INT8, "floor", ovf) == 127
    assert fx.div(-5, INT16, 0, INT16, INT8, "floor", ovf) == -128
    assert fx.div(0, INT16, 0, INT16, INT8, "floor", ovf) == 0
    assert fx.div(-5, INT16, 0, INT16, UINT8, "floor", ovf) == 0
    assert fx.div(5, INT16, 0, INT16, T("ufix8_En4"), "floor", ovf) == 255
    assert fx.div(5, INT16, 0, INT16, BOOLEAN, "floor", ovf) == 1
    assert fx.div(-5, INT16, 0, INT16, BOOLEAN, "floor", ovf) == 0


def test_R8_float_division_by_zero_is_ieee_and_never_raises():
    assert fx.div(1.0, DOUBLE, 0.0, DOUBLE, DOUBLE, "floor", "wrap") == INF
    assert fx.div(-1.0, DOUBLE, 0.0, DOUBLE, DOUBLE, "floor", "wrap") == -INF
    assert fx.div(1.0, DOUBLE, -0.0, DOUBLE, DOUBLE, "floor", "wrap") == -INF
    assert math.isnan(fx.div(0.0, DOUBLE, 0.0, DOUBLE, DOUBLE, "floor", "wrap"))
    assert fx.div(1.0, SINGLE, 0.0, SINGLE, SINGLE, "floor", "wrap") == INF
    # into a fixed output: +-inf saturate (even with wrap), NaN -> 0
    assert fx.div(1.0, DOUBLE, 0.0, DOUBLE, INT8, "floor", "wrap") == 127
    assert fx.div(-3, INT16, 0, INT16, DOUBLE, "floor", "wrap") == -INF
    assert fx.div(0.0, DOUBLE, 0, INT8, INT8, "floor", "wrap") == 0


# ============================================================================ R9 comparison
def test_R9_compare_exact_reals_across_binary_points():
    # sfix8_En1 3 = 1.5; sfix16_En8 384 = 1.5
    a, b = T("sfix8_En1"), T("sfix16_En8")
    expected = {"==": 1, "!=": 0, "<": 0, "<=": 1, ">": 0, ">=": 1}
    for op, want in expected.items():
        assert fx.compare(op, 3, a, 384, b) == want, op
    # 1.5 vs 1.5 + 1/256: only the last bit of b differs
    assert fx.compare("<", 3, a, 385, b) == 1 and fx.compare("==", 3, a, 385, b) == 0
    # ufix8 1 vs sfix8_En7 127 = 0.9921875
    assert fx.compare(">", 1, UINT8, 127, T("sfix8_En7")) == 1
    # sfix8_E2 1 = 4 vs int8 3; and -1 = -4 vs 3 (signed vs unsigned)
    assert fx.compare(">", 1, T("sfix8_E2"), 3, INT8) == 1
    assert fx.compare("<", -1, T("sfix8_E2"), 3, UINT8) == 1
    assert fx.compare("==", 1, BOOLEAN, 1, INT8) == 1


def test_R9_compare_with_floats_and_nan():
    assert fx.compare("==", 1.5, DOUBLE, 384, T("sfix16_En8")) == 1
    assert fx.compare("<", 1.4999999, DOUBLE, 384, T("sfix16_En8")) == 1
    # int32 2**31 - 1 is exact in double, and 2**31 - 0.5 lies above it
    assert fx.compare(">", 2**31 - 0.5, DOUBLE, 2**31 - 1, INT32) == 1
    for op in ("==", "<", "<=", ">", ">="):
        assert fx.compare(op, NAN, DOUBLE, 0, INT8) == 0
    assert fx.compare("!=", NAN, DOUBLE, NAN, DOUBLE) == 1
    with pytest.raises(ParameterError):
        fx.comparator("=<", INT8, INT8)


# ============================================================================ R10 mixed
def test_R10_mixed_float_and_fixed_compute_in_double():
    q8 = T("sfix16_En8")
    # the double 0.1 + 1.0 = 1.1 (1.100000000000000088...) -> * 256 = 281.6: nearest 282, floor 281
    assert fx.add(0.1, DOUBLE, 256, q8, q8, "nearest", "saturate") == 282
    assert fx.add(0.1, DOUBLE, 256, q8, q8, "floor", "saturate") == 281
    assert fx.add(0.1, DOUBLE, 256, q8, DOUBLE, "floor", "saturate") == 0.1 + 1.0
    # fixed x fixed -> double: (2**31 - 1)**2 needs 62 bits, rounded once to double
    assert fx.mul(2**31 - 1, INT32, 2**31 - 1, INT32, DOUBLE, "floor", "wrap") == float((2**31 - 1) ** 2)


def test_R10_single_arithmetic_is_binary32():
    a, b = float(np.float32(0.1)), float(np.float32(0.2))
    assert fx.add(a, SINGLE, b, SINGLE, SINGLE, "floor", "wrap") == float(np.float32(a) + np.float32(b))
    assert fx.mul(a, SINGLE, b, SINGLE, SINGLE, "floor", "wrap") == float(np.float32(a) * np.float32(b))
    assert fx.div(a, SINGLE, b, SINGLE, SINGLE, "floor", "wrap") == float(np.float32(a) / np.float32(b))
    assert fx.sub(a, SINGLE, b, SINGLE, SINGLE, "floor", "wrap") == float(np.float32(a) - np.float32(b))
    rng = random.Random(7)
    for _ in range(2000):
        x, y = (float(np.float32(rng.uniform(-1e6, 1e6))) for _ in range(2))
        assert fx.add(x, SINGLE, y, SINGLE, SINGLE, "floor", "wrap") == float(np.float32(x) + np.float32(y))
        assert fx.mul(x, SINGLE, y, SINGLE, SINGLE, "floor", "wrap") == float(np.float32(x) * np.float32(y))


# ============================================================================ R11 NaN / inf
def test_R11_infinities_saturate_even_when_wrapping_and_nan_is_zero():
    assert fx.quantize(INF, INT8, "floor", "wrap") == 127
    assert fx.quantize(-INF, INT8, "floor", "wrap") == -128
    assert fx.quantize(-INF, UINT8, "floor", "wrap") == 0
    assert fx.quantize(NAN, INT8, "floor", "wrap") == 0
    assert fx.quantize(NAN, BOOLEAN) == 0
    assert fx.convert(INF, DOUBLE, T("ufix8_En4"), "floor", "wrap") == 255
    assert math.isnan(fx.min_(NAN, DOUBLE, 1.0, DOUBLE, DOUBLE, "floor", "wrap"))
    assert math.isnan(fx.max_(1.0, DOUBLE, NAN, DOUBLE, DOUBLE, "floor", "wrap"))
    assert fx.max_(1.0, DOUBLE, NAN, DOUBLE, INT8, "floor", "wrap") == 0
    assert fx.quantize(INF, DOUBLE) == INF and math.isnan(fx.quantize(NAN, SINGLE))


# ============================================================================ R12 shifts
@pytest.mark.parametrize("mode", MODES)
def test_R12_right_shift_rounds_with_the_mode(mode):
    # int8 -7 >> 1 = -3.5 (a tie); 7 >> 1 = 3.5
    assert fx.shift(-7, INT8, -1, INT8, mode, "wrap") == TIES[mode][3]
    assert fx.shift(7, INT8, -1, INT8, mode, "wrap") == TIES[mode][2]


def test_R12_float_shift_is_c_ldexp_overflowing_to_infinity():
    # C99 ldexp: a result beyond DBL_MAX is +-HUGE_VAL (Python's math.ldexp raises instead); below
    # the smallest subnormal 2^-1074 it rounds to nearest, ties to even (2^-1075 is a tie to 0)
    assert fx.shift(1e308, DOUBLE, 4, DOUBLE, "nearest", "saturate") == math.inf
    assert fx.shift(-1e308, DOUBLE, 4, DOUBLE, "nearest", "saturate") == -math.inf
    assert fx.shift(1.0, DOUBLE, 1100, DOUBLE, "nearest", "saturate") == math.inf
    assert fx.shift(1.0, DOUBLE, -1074, DOUBLE, "nearest", "saturate") == 5e-324
    assert fx.shift(1.0, DOUBLE, -1075, DOUBLE, "nearest", "saturate") == 0.0
    assert fx.shift(1.5, DOUBLE, -1074, DOUBLE, "nearest", "saturate") == 2 * 5e-324
    # an overflow into a fixed output saturates, even in wrap mode (R11)
    assert fx.shift(1e308, DOUBLE, 4, INT8, "floor", "wrap") == 127


def test_R12_left_shift_overflows_and_real_value_shift():
    # int8 40 << 2 = 160: saturate 127, wrap 160 - 256 = -96
    assert fx.shift(40, INT8, 2, INT8, "floor", "saturate") == 127
    assert fx.shift(40, INT8, 2, INT8, "floor", "wrap") == -96
    assert fx.shift(-7, INT8, -1, INT8, "floor", "wrap") == -7 >> 1  # floor is C's arithmetic >>
    # sfix8_En4 24 (1.5) * 2**3 = 12.0 -> sfix16_En4 192
    assert fx.shift(24, T("sfix8_En4"), 3, T("sfix16_En4"), "floor", "wrap") == 192
    # 1.5 * 2**-3 = 0.1875 -> sfix8_En4 3
    assert fx.shift(24, T("sfix8_En4"), -3, T("sfix8_En4"), "floor", "wrap") == 3
    assert fx.shift(3.0, DOUBLE, -1, DOUBLE, "floor", "wrap") == 1.5
    assert fx.shift(3.0, DOUBLE, -1, INT8, "ceiling", "wrap") == 2


# ============================================================================ R13 parameters
def test_R13_best_precision_type():
    # pi * 2**14 = 51471.85 <= 65535, pi * 2**15 = 102943.7 > 65535
    assert fx.best_precision_type(math.pi) == T("ufix16_En14")
    # -pi * 2**13 = -25735.9 >= -32768, -pi * 2**14 = -51471.9 < -32768
    assert fx.best_precision_type(-math.pi) == T("sfix16_En13")
    assert fx.best_precision_type(math.pi, signed=True) == T("sfix16_En13")
    # -1 * 2**15 = -32768 fits exactly; -1 * 2**7 = -128 in 8 bits
    assert fx.best_precision_type(-1.0) == T("sfix16_En15")
    assert fx.best_precision_type(-1.0, word=8) == T("sfix8_En7")
    # 1e6 / 16 = 62500 <= 65535, 1e6 / 8 = 125000 > 65535: negative fraction length
    assert fx.best_precision_type(1e6) == T("ufix16_E4")
    # 1e-6 * 2**35 = 34359.7, * 2**36 = 68719.5 > 65535: fraction longer than the word
    assert fx.best_precision_type(1e-6) == T("ufix16_En35")
    # 65535.5 at frac 0 rounds (nearest) to 65536, overflow; at frac -1: 32767.75 -> 32768
    assert fx.best_precision_type(65535.5) == T("ufix16_E1")
    assert fx.best_precision_type(0) == T("ufix16_En16")
    assert fx.best_precision_type(0, signed=True) == T("sfix16_En15")
    with pytest.raises(ParameterError):
        fx.best_precision_type(-1.0, signed=False)
    with pytest.raises(ParameterError):
        fx.best_precision_type(NAN)


def test_R13_quantize_parameter_to_nearest_and_the_lossy_diagnostic():
    p = fx.quantize_parameter(0.1, "sfix16_En15", name="Kp")
    # 0.1 * 32768 = 3276.8 -> 3277
    assert p.stored == 3277 and p.quantized == 3277 / 32768
    assert p.abs_error == float(abs(Fraction(3277, 32768) - Fraction(0.1)))
    assert p.rel_error == pytest.approx(float(abs(Fraction(3277, 32768) - Fraction(0.1)) / Fraction(0.1)))
    # rel 6.1e-5 > 2**-15 = 3.05e-5 (one LSB of a signed 16-bit word relative to full scale): lossy
    assert p.lossy
    # best precision for 0.001 is ufix16_En25: 33554.432 -> 33554, rel 1.29e-5 < 2**-16: not lossy
    small = fx.quantize_parameter(0.001)
    assert small.type == T("ufix16_En25") and small.stored == 33554 and not small.lossy
    # the same value in a type scaled for 1.0: 0.001 * 2**15 = 32.768 -> 33, rel 7.1e-3 > 2**-15
    wide = fx.quantize_parameter(0.001, "sfix16_En15")
    assert wide.stored == 33 and wide.lossy
    exact = fx.quantize_parameter(0.75, "sfix16_En15")
    assert exact.stored == 24576 and exact.abs_error == 0 and exact.rel_error == 0 and not exact.lossy
    # best precision for 3.14159: ufix16_En14, 51471.85 -> 51472; rel 3.7e-6 < 2**-14
    best = fx.quantize_parameter(3.14159)
    assert best.type == T("ufix16_En14") and best.stored == 51472 and not best.lossy
    # 1e-6 in sfix16_En8 quantizes to 0: relative error inf, lossy
    tiny = fx.quantize_parameter(1e-6, "sfix16_En8")
    assert tiny.stored == 0 and tiny.rel_error == INF and tiny.lossy
    zero = fx.quantize_parameter(0.0, "sfix16_En8")
    assert zero.rel_error == 0 and not zero.lossy
    # a tie goes up (nearest): 2.5 LSB of int8 -> 3
    assert fx.quantize_parameter(2.5, INT8).stored == 3
    assert fx.quantize_parameter(-2.5, INT8).stored == -2


def test_R13_unrepresentable_parameters_raise():
    q15 = T("sfix16_En15")
    # max_real + eps/2 = 1 - 2**-15 + 2**-16 = 1 - 2**-16 is accepted and saturates to 32767
    assert fx.quantize_parameter(1 - 2.0**-16, q15).stored == 32767
    assert fx.quantize_parameter(-1 - 2.0**-16, q15).stored == -32768
    with pytest.raises(ParameterError, match=r"Kp: value 1\.0 is not representable in sfix16_En15"):
        fx.quantize_parameter(1.0, q15, name="Kp")
    with pytest.raises(ParameterError):
        fx.quantize_parameter(1 - 2.0**-16 + 2.0**-40, q15)
    # the lower edge of uint8 is 0 - 1/2; -0.5 rounds (ties toward +inf) to 0
    assert fx.quantize_parameter(-0.5, UINT8).stored == 0
    with pytest.raises(ParameterError):
        fx.quantize_parameter(-0.6, UINT8)
    with pytest.raises(ParameterError):
        fx.quantize_parameter(INF, q15)
    with pytest.raises(ParameterError):
        fx.quantize_parameter(1e39, SINGLE)


def test_R13_float_and_boolean_parameters():
    d = fx.quantize_parameter(0.1, DOUBLE)
    assert d.stored == 0.1 and d.abs_error == 0 and not d.lossy
    s = fx.quantize_parameter(0.1, SINGLE)
    assert s.stored == float(np.float32(0.1))
    assert s.abs_error == float(abs(Fraction(float(np.float32(0.1))) - Fraction(0.1)))
    assert not s.lossy  # rel 1.5e-8 < 2**-23
    b = fx.quantize_parameter(0.7, BOOLEAN)
    assert b.stored == 1 and b.abs_error == pytest.approx(0.3)


# ============================================================================ R14 lookup tables
def test_R14_lookup1d_interpolates_and_clamps():
    f = fx.interpolator1d(INT16, (0, 10, 20), INT16, (0, 100, 50), INT16, INT16, "floor")
    # x=3: 30; x=15: 100 + 5*(-50)/10 = 75; x=17: 100 - 35 = 65
    assert [f(x) for x in (0, 3, 10, 15, 17, 20)] == [0, 30, 100, 75, 65, 50]
    assert f(-5) == 0 and f(25) == 50  # clamped to the end points
    assert f(-32768) == 0 and f(32767) == 50


@pytest.mark.parametrize("mode", MODES)
def test_R14_lookup1d_rounds_once(mode):
    f = fx.interpolator1d(INT16, (0, 10), INT16, (0, 7), INT16, INT16, mode)
    # x=5: 3.5 (a tie); x=3: 2.1; x=7: 4.9
    assert f(5) == TIES[mode][2]
    assert f(3) == ref_round(Fraction(21, 10), mode) and f(7) == ref_round(Fraction(49, 10), mode)
    g = fx.interpolator1d(INT16, (0, 10), INT16, (0, -7), INT16, INT16, mode)
    assert g(5) == TIES[mode][3]


def ref_lookup1d(x, tx, bp, tbp, table, ttab, out, rnd):
    """Independent reference: reals as Fractions, linear scan for the segment."""
    def r(q, t):
        return Fraction(q) / Fraction(2) ** t.frac

    xs = min(max(r(x, tx), r(bp[0], tbp)), r(bp[-1], tbp))
    b = [r(v, tbp) for v in bp]
    t = [r(v, ttab) for v in table]
    for i in range(len(b) - 1):
        if b[i] <= xs <= b[i + 1]:
            y = t[i] + (xs - b[i]) * (t[i + 1] - t[i]) / (b[i + 1] - b[i])
            break
    return ref_fit(ref_round(y * Fraction(2) ** out.frac, rnd), out.signed, out.word, "saturate")


def random_fixed(rng: random.Random, wmin=2, wmax=16, fmin=-4, fmax=20):
    return fixdt(rng.random() < 0.5, rng.randint(wmin, wmax), rng.randint(fmin, fmax))


def test_R14_lookup1d_exact_against_fraction_reference():
    rng = random.Random(2026)
    for _ in range(300):
        tx, tbp, ttab, out = (random_fixed(rng) for _ in range(4))
        n = rng.randint(2, min(6, tbp.max_stored - tbp.min_stored + 1))
        bp = tuple(sorted(rng.sample(range(tbp.min_stored, tbp.max_stored + 1), n)))
        table = tuple(rng.randint(ttab.min_stored, ttab.max_stored) for _ in range(n))
        rnd = rng.choice(MODES)
        f = fx.interpolator1d(tx, bp, tbp, table, ttab, out, rnd)
        for _ in range(20):
            x = rng.randint(tx.min_stored, tx.max_stored)
            assert f(x) == ref_lookup1d(x, tx, bp, tbp, table, ttab, out, rnd), (tx, bp, tbp, table, ttab, out, rnd, x)


def test_R14_lookup2d_bilinear_and_clamped():
    f = fx.interpolator2d(INT16, INT16, (0, 10), INT16, (0, 100), INT16,
                          ((0, 0), (0, 100)), INT16, INT16, "nearest")
    # z = 100 * (x/10) * (y/100): (5, 50) -> 25; (3, 30) -> 9; (10, 100) -> 100
    assert f(5, 50) == 25 and f(3, 30) == 9 and f(10, 100) == 100
    assert f(20, 500) == 100 and f(-3, 50) == 0  # clamped
    # (1, 1) -> 0.1: nearest 0, ceiling 1
    assert f(1, 1) == 0
    g = fx.interpolator2d(INT16, INT16, (0, 10), INT16, (0, 100), INT16,
                          ((0, 0), (0, 100)), INT16, INT16, "ceiling")
    assert g(1, 1) == 1
    # rows follow bpx: t[1][0] = 7 is the value at (x=10, y=0)
    h = fx.interpolator2d(INT16, INT16, (0, 10, 20), INT16, (0, 100), INT16,
                          [[0, 1], [7, 2], [3, 4]], INT16, INT16, "floor")
    assert h(10, 0) == 7 and h(20, 100) == 4 and h(10, 100) == 2 and h(15, 0) == 5


def ref_lookup2d(x, y, tx, ty, bpx, tbpx, bpy, tbpy, table, ttab, out, rnd):
    def r(q, t):
        return Fraction(q) / Fraction(2) ** t.frac

    bx, by = [r(v, tbpx) for v in bpx], [r(v, tbpy) for v in bpy]
    xs = min(max(r(x, tx), bx[0]), bx[-1])
    ys = min(max(r(y, ty), by[0]), by[-1])
    i = next(k for k in range(len(bx) - 1) if bx[k] <= xs <= bx[k + 1])
    j = next(k for k in range(len(by) - 1) if by[k] <= ys <= by[k + 1])
    u = (xs - bx[i]) / (bx[i + 1] - bx[i])
    v = (ys - by[j]) / (by[j + 1] - by[j])
    def t(a, b):
        return r(table[a][b], ttab)

    z = ((1 - u) * (1 - v) * t(i, j) + u * (1 - v) * t(i + 1, j)
         + (1 - u) * v * t(i, j + 1) + u * v * t(i + 1, j + 1))
    return ref_fit(ref_round(z * Fraction(2) ** out.frac, rnd), out.signed, out.word, "saturate")


def test_R14_lookup2d_exact_against_fraction_reference():
    rng = random.Random(2027)
    for _ in range(200):
        tx, ty, tbx, tby, ttab, out = (random_fixed(rng) for _ in range(6))
        nx = rng.randint(2, min(4, tbx.max_stored - tbx.min_stored + 1))
        ny = rng.randint(2, min(4, tby.max_stored - tby.min_stored + 1))
        bpx = tuple(sorted(rng.sample(range(tbx.min_stored, tbx.max_stored + 1), nx)))
        bpy = tuple(sorted(rng.sample(range(tby.min_stored, tby.max_stored + 1), ny)))
        table = tuple(tuple(rng.randint(ttab.min_stored, ttab.max_stored) for _ in range(ny))
                      for _ in range(nx))
        rnd = rng.choice(MODES)
        f = fx.interpolator2d(tx, ty, bpx, tbx, bpy, tby, table, ttab, out, rnd)
        for _ in range(10):
            x = rng.randint(tx.min_stored, tx.max_stored)
            y = rng.randint(ty.min_stored, ty.max_stored)
            assert f(x, y) == ref_lookup2d(x, y, tx, ty, bpx, tbx, bpy, tby, table, ttab, out, rnd)


def test_R14_lookup_float_types_use_the_same_formula_in_double():
    f = fx.interpolator1d(DOUBLE, (0.0, 1.0, 3.0), DOUBLE, (0.0, 10.0, 0.0), DOUBLE, DOUBLE, "floor")
    # x=2: 10 + (2-1)*(0-10)/(3-1) = 5
    assert f(0.5) == 5.0 and f(2.0) == 5.0 and f(-1.0) == 0.0 and f(9.0) == 0.0
    assert math.isnan(f(NAN))
    # fixed input, double table, int8 output: x = 1.5 (sfix8_En1 3) -> 10 - 2.5 = 7.5 -> nearest 8
    g = fx.interpolator1d(T("sfix8_En1"), (0.0, 1.0, 3.0), DOUBLE, (0.0, 10.0, 0.0), DOUBLE, INT8, "nearest")
    assert g(3) == 8 and g(-100) == 0
    h = fx.interpolator2d(DOUBLE, DOUBLE, (0.0, 1.0), DOUBLE, (0.0, 1.0), DOUBLE,
                          ((0.0, 0.0), (0.0, 1.0)), DOUBLE, DOUBLE, "floor")
    assert h(0.5, 0.5) == 0.25 and h(2.0, 2.0) == 1.0


def test_R14_lookup_parameter_errors():
    with pytest.raises(ParameterError):
        fx.interpolator1d(INT16, (0, 10, 10), INT16, (0, 1, 2), INT16, INT16, "floor")
    with pytest.raises(ParameterError):
        fx.interpolator1d(INT16, (0, 10), INT16, (0, 1, 2), INT16, INT16, "floor")
    with pytest.raises(ParameterError):
        fx.interpolator1d(INT16, (0,), INT16, (0,), INT16, INT16, "floor")
    with pytest.raises(ParameterError):
        fx.interpolator2d(INT16, INT16, (0, 1), INT16, (0, 1), INT16, ((0, 1), (2,)), INT16, INT16, "floor")
    with pytest.raises(DataTypeError):
        fx.interpolator1d(INT16, (0, 10), INT16, (0, 1), INT16, INT16, "up")


# ============================================================================ R15 factories
def test_R15_factories_are_cached_and_wrappers_agree():
    assert fx.converter(INT16, INT8, "floor", "wrap") is fx.converter(INT16, INT8, "floor", "wrap")
    assert fx.adder(INT8, INT8, INT16, "floor", "wrap") is fx.adder(INT8, INT8, INT16, "floor", "wrap")
    f = fx.interpolator1d(INT16, [0, 10], INT16, [0, 7], INT16, INT16, "floor")
    assert f is fx.interpolator1d(INT16, (0, 10), INT16, (0, 7), INT16, INT16, "floor")
    rng = random.Random(5)
    a, b, out = T("sfix12_En5"), T("ufix10_En2"), T("sfix9_En1")
    mult = fx.multiplier(a, b, out, "round", "wrap")
    for _ in range(200):
        x, y = rng.randint(a.min_stored, a.max_stored), rng.randint(b.min_stored, b.max_stored)
        assert fx.mul(x, a, y, b, out, "round", "wrap") == mult(x, y)
        # and the result is the exact product rounded once: (x/32)*(y/4)*2 = x*y/64
        assert mult(x, y) == ref_fit(ref_round(Fraction(x * y, 64), "round"), True, 9, "wrap")


# ============================================================================ randomized, exact
def _real(q, t):
    return Fraction(q) * Fraction(2) ** -t.frac


def test_R6_R9_R12_unary_minmax_compare_shift_against_fraction_reference():
    """neg, abs, min, max, compare and shift on random types/operands against Fractions."""
    rng = random.Random(2028)
    ops = {"==": lambda x, y: x == y, "!=": lambda x, y: x != y, "<": lambda x, y: x < y,
           "<=": lambda x, y: x <= y, ">": lambda x, y: x > y, ">=": lambda x, y: x >= y}
    for _ in range(1500):
        ta, tb, out = (random_fixed(rng, 2, 32, -10, 40) for _ in range(3))
        rnd, ovf = rng.choice(MODES), rng.choice(fx.OVERFLOW_MODES)
        n = rng.randint(-20, 20)
        cmp = rng.choice(list(ops))
        fns = (fx.negator(ta, out, rnd, ovf), fx.absolute(ta, out, rnd, ovf),
               fx.minimum(ta, tb, out, rnd, ovf), fx.maximum(ta, tb, out, rnd, ovf),
               fx.shifter(ta, n, out, rnd, ovf), fx.comparator(cmp, ta, tb))

        def to_out(r, out=out, rnd=rnd, ovf=ovf):
            return ref_fit(ref_round(r * Fraction(2) ** out.frac, rnd), out.signed, out.word, ovf)

        for _ in range(8):
            a = rng.choice([ta.min_stored, ta.max_stored, rng.randint(ta.min_stored, ta.max_stored)])
            b = rng.randint(tb.min_stored, tb.max_stored)
            ra, rb = _real(a, ta), _real(b, tb)
            want = (to_out(-ra), to_out(abs(ra)), to_out(min(ra, rb)), to_out(max(ra, rb)),
                    to_out(ra * Fraction(2) ** n), int(ops[cmp](ra, rb)))
            got = tuple(f(a) for f in fns[:2]) + (fns[2](a, b), fns[3](a, b), fns[4](a), fns[5](a, b))
            assert got == want, (ta, tb, out, rnd, ovf, n, cmp, a, b)


def test_R10_fixed_to_float_and_back_against_numpy():
    """Fixed -> single is one rounding of the exact real to binary32; double -> fixed is exact."""
    rng = random.Random(2029)
    for _ in range(3000):
        t = random_fixed(rng, 2, 32, -10, 40)
        q = rng.randint(t.min_stored, t.max_stored)
        exact = q * 2.0**-t.frac  # exact: |q| < 2**32 and the scale is a power of two
        assert fx.convert(q, t, DOUBLE, "floor", "wrap") == exact
        assert fx.convert(q, t, SINGLE, "floor", "wrap") == float(np.float32(exact))
        # back from double with any mode is exact: the real is representable
        assert fx.convert(exact, DOUBLE, t, rng.choice(MODES), "wrap") == q


@pytest.mark.parametrize("func, args, expected", [
    # C99 Annex F: pow(+-0, y<0 odd) = +-inf, pow(+-0, y<0 not odd) = +inf; overflow keeps the sign
    ("pow", (0.0, -1.0), np.inf), ("pow", (-0.0, -1.0), -np.inf), ("pow", (-0.0, -2.0), np.inf),
    ("pow", (-10.0, 309.0), -np.inf), ("pow", (10.0, 309.0), np.inf),
    ("pow", (-8.0, 1.0 / 3.0), np.nan),          # negative base, non-integer exponent: domain error
    ("sin", (np.inf,), np.nan), ("cos", (-np.inf,), np.nan), ("sqrt", (-1.0,), np.nan),
    ("exp", (1000.0,), np.inf), ("floor", (np.inf,), np.inf), ("floor", (-2.5,), -3.0),
])
def test_R16_math_functions_follow_c99_instead_of_raising(func, args, expected):
    got = fx.MATH_FUNCTIONS[func](*args)
    assert isinstance(got, float)
    if np.isnan(expected):
        assert np.isnan(got)
    else:
        assert got == expected


def test_R16_ieee_division_never_raises():
    # IEEE 754: x/+0 = +inf for x > 0, x/-0 = -inf, 0/0 = NaN
    assert fx.ieee_div(1.0, 0.0) == INF and fx.ieee_div(1.0, -0.0) == -INF
    assert fx.ieee_div(-2.0, 0.0) == -INF and np.isnan(fx.ieee_div(0.0, 0.0))
    assert fx.ieee_div(1.0, 4.0) == 0.25
