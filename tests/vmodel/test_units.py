"""Units in requirement expressions: a requirement that adds, subtracts or compares signals of
incompatible units is refused when its file is checked against the model, naming the file, the
requirement and both signals with their units; numbers, ratios and dimensionless signals are
allowed where they are meant. The units of the cruise model (models/cruise_control.py): v and
v_ref in m/s, throttle in 1, grade in deg."""
from __future__ import annotations

from pathlib import Path

import pytest

from mbd.errors import RequirementError
from mbd.units import UnitError, parse_unit
from models.ecus import ECUS
from vmodel.expr import parse_expression
from vmodel.requirements import load_feature

ROOT = Path(__file__).resolve().parents[2]

FILE = """\
feature: demo
model: models.cruise_control
requirements:
  - id: D-SYS-001
    level: system
    text: The speed stays close to the set speed.
    rationale: Drivers notice more.
    traces: [vehicle]
    verified_by:
      scenario: hill_4deg
      assessment: always
      expr: EXPR
"""


def load(tmp_path: Path, expr: str):
    p = tmp_path / "demo.yaml"
    p.write_text(FILE.replace("EXPR", expr))
    return load_feature(p, ECUS)


@pytest.mark.parametrize("expr, left, right", [
    ("abs(v - grade) < 1", "v is in m/s", "grade in deg"),
    ("v < grade", "v is in m/s", "grade in deg"),
    ("throttle + grade > 0", "throttle is in 1", "grade in deg"),
    ("max(v_ref, grade) < 30", "v_ref is in m/s", "grade in deg"),
    ("always(v * throttle - grade > -100, 0, 1)", "v * throttle is in m/s", "grade in deg"),
])
def test_mixed_units_are_refused_naming_file_requirement_and_signals(tmp_path, expr, left, right):
    with pytest.raises(RequirementError) as e:
        load(tmp_path, f'"{expr}"')
    msg = str(e.value)
    assert "demo.yaml:12:" in msg and "D-SYS-001" in msg and "verified_by.expr" in msg
    assert left in msg and right in msg and "incompatible units" in msg
    assert e.value.req_id == "D-SYS-001" and e.value.field == "verified_by.expr"


@pytest.mark.parametrize("expr", [
    "abs(v - v_ref) < 1.0",          # a number takes the unit of what it bounds
    '"0 <= throttle <= 1"',          # a dimensionless signal and numbers
    "v / v_ref > 0.9",               # a ratio is dimensionless
    "throttle * 100 < 101",
    "grade < 7 and v > 0",           # each comparison in its own unit
    "2 * v - v_ref < 25",            # a number scales a quantity
    "v - 0.5 * v_ref > 0",
])
def test_consistent_units_are_accepted(tmp_path, expr):
    rs = load(tmp_path, expr)
    assert rs.requirements[0].id == "D-SYS-001"


def test_the_shipped_requirements_check_clean():
    assert load_feature(ROOT / "requirements" / "cruise_control.yaml", ECUS).requirements


def test_same_dimension_other_scale_is_refused_too():
    # v in m/s, w in km/h: compatible dimensions, but the expression subtracts the numbers as logged
    (m,) = parse_expression("v - w < 1").unit_mismatches({"v": "m/s", "w": "km/h"})
    assert m.scale_only and (m.left_unit, m.right_unit) == ("m/s", "km/h") and m.signals == ("v", "w")
    assert parse_expression("v - w < 1").unit_mismatches({"v": "m/s", "w": "m*s^-1"}) == []
    # a signal without a declared unit is not checked
    assert parse_expression("v - w < 1").unit_mismatches({"v": "m/s", "w": None}) == []


def test_unit_table():
    assert parse_unit("km/h").scale == pytest.approx(1000 / 3600) and parse_unit("km/h").compatible(parse_unit("m/s"))
    assert parse_unit("N*m").same(parse_unit("Nm")) and parse_unit("m/s^2").same(parse_unit("m/s**2"))
    assert parse_unit("%").dimensionless and parse_unit("%").scale == 0.01
    assert not parse_unit("deg").dimensionless and parse_unit("deg").compatible(parse_unit("rad"))
    assert parse_unit("rpm").compatible(parse_unit("rad/s")) and not parse_unit("Hz").compatible(parse_unit("rad/s"))
    with pytest.raises(UnitError, match="furlong"):
        parse_unit("furlong/s")
