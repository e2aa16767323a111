"""The assessment registry, and the two steps of reading a requirement file: loading it (no model
imported) and checking it against a model and an ECU map."""
from __future__ import annotations

import re
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Mapping

import numpy as np
import pytest

import models.cruise_control
from codegen.ecu import ECU, ECUComponent
from codegen.profiles import CORTEX_M4
from mbd.errors import ModelError, RequirementError
from models.ecus import ECUS
from sil import harness
from sil.compare import ComparisonKind
from vmodel.assessments import REGISTRY, Assessment, TraceAssessment, kinds, register, spec
from vmodel.assessments.base import number, text
from vmodel.assessments.measures import Outcome
from vmodel.requirements import check_against_model, load_feature, load_requirements
from vmodel.verdicts import ComparisonSummary
from vmodel.vocabulary import FAIL, LEVELS, PASS, RUN_MODES, Level, Mode, Verdict

ROOT = Path(__file__).resolve().parents[2]

ONE = """\
feature: demo
model: {model}
requirements:
  - id: D-SYS-001
    level: system
    text: The speed stays close to the set speed.
    rationale: Drivers notice more.
    traces: [vehicle]
    verified_by:
      - scenario: hill_4deg
        assessment: always
        expr: abs(v - v_ref) < 1.0
      - {{assessment: rom, component: cruise_ctrl, max: 4096}}
"""


def write(tmp_path: Path, text_: str, name: str = "demo.yaml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text_))
    return p


def line_of(text_: str, needle: str) -> int:
    return next(i + 1 for i, line in enumerate(text_.splitlines()) if needle in line)


@pytest.fixture
def scratch_kinds():
    """Kinds a test registers are removed again afterwards."""
    before = dict(REGISTRY)
    yield
    REGISTRY.clear()
    REGISTRY.update(before)


# ------------------------------------------------------------------------- the registry
def test_every_shipped_kind_is_registered_with_its_documented_fields():
    # (a superset: a kind added later must not need an edit here)
    assert set(kinds()) >= {"always", "eventually", "trigger_response", "step", "margin", "bit_exact",
                            "tolerance", "no_float", "rom", "ram", "children"}
    # the fields docs/requirements.md has always listed, plus the two every kind takes
    assert REGISTRY["trigger_response"].yaml_keys() == tuple(sorted(
        {"scenario", "trigger", "response", "within", "hold", "window", "modes", "assessment", "description"}))
    assert REGISTRY["step"].yaml_keys() == tuple(sorted(
        {"scenario", "signal", "at", "metric", "min", "max", "reference", "band", "rise", "modes", "assessment",
         "description"}))
    assert REGISTRY["children"].yaml_keys() == ("assessment", "description")


def test_every_kind_has_exactly_one_row_in_docs_assessments():
    doc = (ROOT / "docs" / "assessments.md").read_text()
    table = doc[doc.index("## The kinds"):doc.index("### Adding a kind")]
    rows = re.findall(r"^\| `([a-z_]+)`", table, flags=re.M)[1:]          # [0] is the header, `assessment`
    assert sorted(rows) == sorted(kinds()), "each registered kind needs one row in docs/assessments.md"


def test_a_new_kind_is_one_class_and_nothing_else(tmp_path, scratch_kinds):
    """A kind defined here, in no module of vmodel: the loader reads its fields, the check finds
    its unknown signal, and its evidence comes out of evaluate -- nothing else names it."""

    @register("scratch_final_value")
    @dataclass(frozen=True, kw_only=True)
    class FinalValue(TraceAssessment):
        signal: str = spec(text, required=True)
        maximum: float = spec(number(), required=True, key="max")
        signal_fields = ("signal",)

        def summary(self) -> str:
            return f"{self.scenario}: final {self.signal} <= {self.maximum:g}"

        def outcome(self, t, env: Mapping[str, np.ndarray], units) -> Outcome:
            last = float(env[self.signal][-1])
            return Outcome(last <= self.maximum, self.maximum - last, float(t[-1]), last, "", "final value")

        def plotted_condition(self):
            raise AssertionError("not drawn: plots are off")

    text_ = ONE.format(model="models.cruise_control").replace(
        "      - {assessment: rom, component: cruise_ctrl, max: 4096}",
        "      - {scenario: hill_4deg, assessment: scratch_final_value, signal: v, max: 30, modes: [mil-float]}")
    rs = load_requirements(write(tmp_path, text_))
    v = rs.requirements[0].verified_by[1]
    assert isinstance(v, FinalValue) and v.maximum == 30.0 and v.modes == (Mode.MIL_FLOAT,)
    assert v.summary() == "hill_4deg: final v <= 30"
    assert check_against_model(rs, models.cruise_control, ECUS) == []

    typo = load_requirements(write(tmp_path, text_.replace("signal: v,", "signal: vv,"), "typo.yaml"))
    (err,) = check_against_model(typo, models.cruise_control, ECUS)
    assert err.req_id == "D-SYS-001" and err.field == "verified_by.signal" and "unknown signal 'vv'" in str(err)

    # evaluated on a run whose last value is 27.5: passes with 30 - 27.5 = 2.5 to spare
    run = SimpleNamespace(time=np.array([0.0, 0.1, 0.2]), signals={"v": np.array([20.0, 25.0, 27.5])}, units={})
    ctx = SimpleNamespace(runs=lambda scenario: {Mode.MIL_FLOAT: run}, plots=False,
                          no_sil_reason=lambda scenario: None)
    (ev,) = v.evaluate("D-SYS-001", ctx)
    assert (ev.verdict, ev.kind, ev.mode, ev.measured, ev.margin, ev.scenario) == \
        (PASS, "scratch_final_value", "mil-float", 27.5, 2.5, "hill_4deg")
    run.signals["v"] = np.array([20.0, 25.0, 31.0])
    (ev,) = v.evaluate("D-SYS-001", ctx)
    assert ev.verdict == FAIL and ev.margin == -1.0


def test_register_refuses_what_would_break_later(scratch_kinds):
    with pytest.raises(TypeError, match="the name is taken"):
        @register("always")
        @dataclass(frozen=True, kw_only=True)
        class Again(Assessment):
            pass

    with pytest.raises(TypeError, match="not YAML fields"):
        @register("loose")
        @dataclass(frozen=True, kw_only=True)
        class Loose(Assessment):
            threshold: float = 1.0

    with pytest.raises(TypeError, match="frozen"):
        @register("mutable")
        @dataclass(kw_only=True)
        class Mutable(Assessment):
            pass

    with pytest.raises(TypeError, match="does not define summary, evaluate, evidence_modes"):
        @register("empty")
        @dataclass(frozen=True, kw_only=True)
        class Empty(Assessment):
            pass

    assert not {"loose", "mutable", "empty"} & set(REGISTRY)


def test_the_vocabulary_is_spelled_once():
    assert [str(v) for v in (PASS, FAIL)] == ["pass", "fail"] and Verdict("error") is Verdict.ERROR
    assert [Mode(m).label for m in RUN_MODES] == ["MIL-float", "MIL-fixed", "SIL"]
    assert LEVELS == (Level.SYSTEM, Level.SOFTWARE, Level.UNIT) and Level.UNIT.depth == 2
    # the run modes are implementations the SIL harness (a lower layer, which cannot import them) runs
    assert set(RUN_MODES) <= set(harness.IMPLEMENTATIONS)
    # bit_exact: the identifier of the comparison and of the assessment that reads it; "bit-exact"
    # is only how the report prints the comparison (its junit names, its table heads)
    assert ComparisonKind.BIT_EXACT == "bit_exact" and ComparisonKind.BIT_EXACT.label == "bit-exact"
    assert REGISTRY["bit_exact"].kind is ComparisonKind.BIT_EXACT
    assert ComparisonSummary(ComparisonKind.BIT_EXACT, "MIL-fixed", "SIL", True, "").label == "bit-exact"
    assert ComparisonSummary(ComparisonKind.TOLERANCE, "MIL-float", "SIL", True, "").label == "tolerance"


# ------------------------------------------------------------------------- load, then check
def test_loading_imports_no_model(tmp_path, monkeypatch):
    """A model module that fails when imported: loading the file is fine, the model is not even
    imported; only the check (load_feature) imports it, and its error names it at 'model:'."""
    (tmp_path / "exploding_model.py").write_text("raise RuntimeError('imported')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    text_ = ONE.format(model="exploding_model")
    rs = load_requirements(write(tmp_path, text_))
    assert "exploding_model" not in sys.modules and rs.model == "exploding_model"
    with pytest.raises(RequirementError) as info:
        load_feature(write(tmp_path, text_), ECUS)
    err = info.value
    assert err.field == "model" and err.line == line_of(text_, "model:") and "exploding_model" in str(err)
    assert "imported" in str(err)


def test_a_typo_in_a_signal_loads_and_fails_the_check_naming_file_id_and_field(tmp_path):
    text_ = ONE.format(model="models.cruise_control").replace("abs(v - v_ref)", "abs(v - v_rf)")
    path = write(tmp_path, text_)
    rs = load_requirements(path)                       # the file itself is fine
    errors = check_against_model(rs, models.cruise_control, ECUS)
    assert len(errors) == 1
    (err,) = errors
    assert isinstance(err, RequirementError)
    assert err.file.endswith("demo.yaml") and err.req_id == "D-SYS-001" and err.field == "verified_by.expr"
    assert err.line == line_of(text_, "expr:") and "unknown signal 'v_rf'" in str(err)
    assert str(err).startswith(f"{err.file}:{err.line}: D-SYS-001: verified_by.expr: ")


def test_the_check_returns_every_problem_in_file_order(tmp_path):
    text_ = ONE.format(model="models.cruise_control").replace("scenario: hill_4deg", "scenario: hill_44deg") \
        .replace("component: cruise_ctrl", "component: brake_ctrl").replace("traces: [vehicle]", "traces: [vehicel]")
    errors = check_against_model(load_requirements(write(tmp_path, text_)), models.cruise_control, ECUS)
    assert [(e.field, e.line) for e in errors] == [
        ("traces", line_of(text_, "traces:")),
        ("verified_by.scenario", line_of(text_, "scenario: hill_44deg")),
        ("verified_by.component", line_of(text_, "brake_ctrl"))]
    assert "unknown scenario 'hill_44deg'" in str(errors[1]) and "no ECU runs a component 'brake_ctrl'" in str(errors[2])


def test_the_components_come_from_the_ecu_map_given(tmp_path):
    rs = load_requirements(write(tmp_path, ONE.format(model="models.cruise_control")))
    assert check_against_model(rs, models.cruise_control, ECUS) == []
    (err,) = check_against_model(rs, models.cruise_control, {})
    assert err.field == "verified_by.component" and "no ECU runs a component 'cruise_ctrl'" in str(err)


def test_an_ecu_whose_component_fails_is_an_error_naming_it_not_no_components(tmp_path):
    def broken():
        raise RuntimeError("the factory is broken")

    ecus = {"body": ECU("body", CORTEX_M4.with_base_rate(0.01), (ECUComponent(broken),))}
    rs = load_requirements(write(tmp_path, ONE.format(model="models.cruise_control")))
    with pytest.raises(ModelError, match=r"ECU 'body': building a component: .*the factory is broken"):
        check_against_model(rs, models.cruise_control, ecus)


def test_an_equivalence_is_resolved_to_every_scenario_after_the_check(tmp_path):
    text_ = ONE.format(model="models.cruise_control").replace(
        "{assessment: rom, component: cruise_ctrl, max: 4096}", "{assessment: bit_exact}")
    rs = load_requirements(write(tmp_path, text_))
    assert rs.requirements[0].verified_by[1].scenarios == ()        # not known before the model is
    resolved = load_feature(write(tmp_path, text_), ECUS)
    assert resolved.requirements[0].verified_by[1].scenarios == tuple(models.cruise_control.SCENARIOS)


def test_a_field_of_the_wrong_type_is_named_as_a_verification_field(tmp_path):
    """Every field of a verification is named ``verified_by.<key>`` in its error, a string
    field too (the loader used to name a wrong ``scenario`` just ``scenario``)."""
    text_ = ONE.format(model="models.cruise_control").replace("scenario: hill_4deg", "scenario: [hill_4deg]")
    with pytest.raises(RequirementError) as info:
        load_requirements(write(tmp_path, text_))
    err = info.value
    assert (err.req_id, err.field, err.line) == ("D-SYS-001", "verified_by.scenario", line_of(text_, "scenario:"))
    assert "must be a non-empty string, got a list" in str(err)
