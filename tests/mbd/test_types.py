"""Data type names, ranges and resolution (docs/fixed-point.md, type rules)."""
import pytest

from mbd.errors import DataTypeError
from mbd.types import BOOLEAN, DOUBLE, INT16, SINGLE, UINT8, fixdt, parse_type


@pytest.mark.parametrize("name, signed, word, frac", [
    ("sfix16_En8", True, 16, 8), ("ufix8_En4", False, 8, 4), ("sfix16_E2", True, 16, -2),
    ("sfix32_En31", True, 32, 31), ("ufix1", False, 1, 0), ("sfix12", True, 12, 0),
])
def test_parse_fixed_point_names(name, signed, word, frac):
    t = parse_type(name)
    assert (t.signed, t.word, t.frac) == (signed, word, frac)
    assert parse_type(t.name) == t


def test_integer_names_are_fixed_point_with_zero_fraction():
    assert parse_type("int16") == fixdt(True, 16, 0) == INT16
    assert parse_type("sfix16_En0") == INT16 and INT16.name == "int16"
    assert parse_type("uint8") == UINT8


def test_ranges_and_resolution_follow_real_equals_stored_times_two_to_minus_frac():
    t = parse_type("sfix16_En8")
    assert (t.min_stored, t.max_stored) == (-32768, 32767)
    assert t.min_real == -32768 / 256 and t.max_real == 32767 / 256 and t.eps == 1 / 256
    u = parse_type("ufix8_En4")
    assert (u.min_real, u.max_real, u.eps) == (0.0, 255 / 16, 1 / 16)
    e = parse_type("sfix16_E2")
    assert (e.min_real, e.max_real, e.eps) == (-32768 * 4, 32767 * 4, 4)


def test_float_and_boolean_types():
    assert parse_type("double") is DOUBLE and DOUBLE.is_float and DOUBLE.eps == 2.0 ** -52
    assert parse_type("single") is SINGLE and SINGLE.eps == 2.0 ** -23
    assert parse_type("boolean") is BOOLEAN and (BOOLEAN.min_stored, BOOLEAN.max_stored) == (0, 1)


@pytest.mark.parametrize("bad", ["sfix", "fix16_En3", "sfix33_En2", "int64", "sfix1", "", "float"])
def test_bad_type_names_are_rejected_with_the_name(bad):
    with pytest.raises(DataTypeError):
        parse_type(bad)
