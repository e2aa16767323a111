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
from vmodel.expr import parse_expression, quantity_unit, unit_text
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


# ---------------------------------------------------------------------------------------------
# the unit a measured value or margin is shown in: the unit algebra's, not the signals' set

#: the units of the signals the expressions below read
SHOWN_UNITS = {"v": "m/s", "v_ref": "m/s", "throttle": "1", "grade": "deg", "pct": "%", "a": "m/s", "dt": "s",
               "force": "N", "mass": "kg", "speed_rpm": "rpm", "raw": None}


@pytest.mark.parametrize("expr, dims, scale", [
    # expected by hand from the rules (docs/requirements.md, "Units"); dims over (m, kg, s, A, K, rad)
    ("v < 25", (1, 0, -1, 0, 0, 0), 1.0),                       # a number takes the unit of what it bounds
    ("abs(v - v_ref) < 1", (1, 0, -1, 0, 0, 0), 1.0),           # abs and - keep m/s
    ("v * 3.6 < 90", (1, 0, -1, 0, 0, 0), 1.0),                 # a number scales; nothing is converted
    ("v - 3.6 * v_ref < 1", (1, 0, -1, 0, 0, 0), 1.0),
    ("v / v_ref < 1.1", (0, 0, 0, 0, 0, 0), 1.0),               # a ratio is dimensionless
    ("abs(v - v_ref) / v_ref < 0.05", (0, 0, 0, 0, 0, 0), 1.0),
    ("pct < 50", (0, 0, 0, 0, 0, 0), 0.01),                     # % is dimensionless at scale 1/100
    ("a / dt < 2", (1, 0, -2, 0, 0, 0), 1.0),                   # m/s over s: an acceleration
    ("force / mass < 2", (1, 0, -2, 0, 0, 0), 1.0),             # N = kg m s^-2, over kg
    ("speed_rpm / 60 < 100", (0, 0, -1, 0, 0, 1), 2 * 3.141592653589793 / 60),
    ("always(v < 30, 0, 5) and not v_ref > 40", (1, 0, -1, 0, 0, 0), 1.0),   # and/not of m/s: m/s
    ("abs(v - v_ref)", (1, 0, -1, 0, 0, 0), 1.0),               # a numeric expression: its value's unit
])
def test_the_measured_unit_follows_the_unit_algebra(expr, dims, scale):
    u = quantity_unit(parse_expression(expr), SHOWN_UNITS)
    assert u is not None and u.dims == dims and u.scale == pytest.approx(scale)


@pytest.mark.parametrize("expr, shown", [
    ("abs(v - v_ref) < 1", "m/s"),
    ("v * 3.6 < 90", "m/s"),
    ("v / v_ref < 1.1", ""),                    # dimensionless at scale 1: shown as a plain number
    ("abs(v - v_ref) / v_ref < 0.05", ""),
    ("0 <= throttle <= 1", ""),                 # declared "1"
    ("pct < 50", "%"),                          # a dimensionless unit with a scale is shown
    ("grade < 7", "deg"),
    ("v * v / v < 30", "m/s"),                  # written as the signal declares it, not m/s*m/s/(m/s)
    ("a / dt < 2", "m/s/s"),
    ("grade < 7 and v > 0", ""),                # a robustness in deg at some samples, m/s at others
    ("raw < 1", ""),                            # no declared unit
    ("raw * v < 1", ""),                        # unknown times m/s: unknown
    ("2 < 3", ""),                              # only numbers
])
def test_the_shown_unit(expr, shown):
    assert unit_text(parse_expression(expr), SHOWN_UNITS) == shown


def test_no_unit_for_a_mismatch_or_no_declared_unit():
    assert quantity_unit(parse_expression("v - grade < 1"), SHOWN_UNITS) is None      # refused at load anyway
    assert quantity_unit(parse_expression("raw < 1"), SHOWN_UNITS) is None
    assert quantity_unit(parse_expression("True"), SHOWN_UNITS) is None


RATIO_FILE = """\
feature: ratio
model: models.cruise_control
requirements:
  - id: R-SYS-001
    level: system
    text: The speed stays within 10 % above the set speed.
    rationale: A ratio, dimensionless.
    traces: [vehicle]
    verified_by: {scenario: hill_4deg, assessment: always, expr: "v / v_ref < 1.1", modes: [mil-float]}
  - id: R-SYS-002
    level: system
    text: The speed stays close to the set speed.
    rationale: A difference, in m/s.
    traces: [vehicle]
    verified_by: {scenario: hill_4deg, assessment: always, expr: "abs(v - v_ref) < 1.0", modes: [mil-float]}
"""


def test_the_verdict_table_shows_a_ratio_without_a_unit(tmp_path, capsys):
    """End to end on a MIL-only selection (no compiler): the ratio's measured value and margin
    have no unit, the difference's are in m/s; the report's evidence and plot say the same; the
    progress line of a requirement with one check says "1 check"."""
    from vmodel.cli import main
    from vmodel.verify import Options, verify
    from vmodel.selection import Selection
    from vmodel.vocabulary import Mode

    folder = tmp_path / "requirements"
    folder.mkdir()
    (folder / "ratio.yaml").write_text(RATIO_FILE)
    runs = tmp_path / "runs"
    code = main(["verify", "--requirements", str(folder), "--mode", "mil-float", "--no-coverage",
                 "--run-cache", str(runs), "--out", str(tmp_path / "report")])
    out, err = capsys.readouterr()
    assert code == 0, out + err
    ratio = next(line for line in out.splitlines() if line.startswith("R-SYS-001")).split()
    diff = next(line for line in out.splitlines() if line.startswith("R-SYS-002")).split()
    # requirement, mode, check, verdict, measured, margin, scenario: no unit token for the ratio
    assert ratio[:4] == ["R-SYS-001", "mil-float", "always", "PASS"] and ratio[-1] == "hill_4deg" and len(ratio) == 7
    measured, margin = float(ratio[4]), float(ratio[5])
    assert 0.95 < measured < 1.1 and margin == pytest.approx(1.1 - measured, abs=1e-3)
    assert diff[:4] == ["R-SYS-002", "mil-float", "always", "PASS"] and diff[5] == "m/s" and diff[7] == "m/s"
    assert "R-SYS-001: PASS (1 check)" in err and "(1 checks)" not in err
    md = (tmp_path / "report" / "report.md").read_text()
    assert "m/s" not in next(line for line in md.splitlines() if "R-SYS-001" in line and "PASS" in line and "margin" in line)

    report = verify(Options(requirements_dir=folder, report_dir=None, coverage=False, run_cache_dir=runs,
                            selection=Selection(modes=(Mode.MIL_FLOAT,))))
    ev = {r.id: r.evidence[0] for r in report.features[0].requirements}
    assert ev["R-SYS-001"].unit == "" and ev["R-SYS-001"].plot.unit == "" and ev["R-SYS-001"].plot.margin_unit == ""
    assert ev["R-SYS-002"].unit == "m/s" and ev["R-SYS-002"].plot.unit == "m/s"
