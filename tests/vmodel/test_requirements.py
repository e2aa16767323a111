"""Requirement files: loading, the schema, and errors that name file, line, ID and field."""
from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from mbd.errors import RequirementError
from models.ecus import ECUS
from vmodel.requirements import (LEVELS, MODES, component_traces, load_feature, load_requirements,
                                 load_traces)

ROOT = Path(__file__).resolve().parents[2]

BASE = """\
feature: demo
model: models.cruise_control
requirements:
  - id: D-SYS-001
    level: system
    text: The speed stays close to the set speed.
    rationale: Drivers notice more.
    traces: [vehicle, cruise_ctrl]
    verified_by:
      scenario: hill_4deg
      assessment: always
      expr: abs(v - v_ref) < 1.0
  - id: D-SW-001
    level: software
    parent: D-SYS-001
    text: The throttle stays in range.
    rationale: The actuator's range.
    traces: [cruise_ctrl/pi]
    verified_by:
      - {scenario: hill_4deg, assessment: always, expr: "0 <= throttle <= 1", modes: [mil-fixed]}
      - {assessment: bit_exact}
"""


def write(tmp_path: Path, text: str, name: str = "demo.yaml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def line_of(text: str, needle: str, nth: int = 0) -> int:
    lines = [i + 1 for i, line in enumerate(text.splitlines()) if needle in line]
    return lines[nth]


def error_of(tmp_path: Path, text: str, *, model: bool = False) -> RequirementError:
    p = write(tmp_path, text)
    with pytest.raises(RequirementError) as info:
        load_feature(p, ECUS) if model else load_requirements(p)
    return info.value


def test_the_base_file_loads_and_resolves_against_the_model(tmp_path):
    rs = load_feature(write(tmp_path, BASE), ECUS)
    assert [r.id for r in rs] == ["D-SYS-001", "D-SW-001"]
    sys_req, sw_req = rs.requirements
    assert sys_req.level == "system" and sys_req.parent is None and sw_req.parent == "D-SYS-001"
    assert sys_req.line == line_of(BASE, "id: D-SYS-001")
    (v,) = sys_req.verified_by
    assert v.modes == MODES and v.expr.names == frozenset({"v", "v_ref"})
    assert sw_req.verified_by[0].modes == ("mil-fixed",)
    # an equivalence without 'scenarios' covers every scenario of the model
    from models.cruise_control import SCENARIOS
    assert sw_req.verified_by[1].scenarios == tuple(SCENARIOS)


@pytest.mark.parametrize("old, new, needle, req_id, field, words", [
    # an unknown assessment, a wrong type, a missing field, an unknown field
    ("assessment: always\n", "assessment: sometimes\n", "assessment: sometimes", "D-SYS-001",
     "verified_by.assessment", "unknown assessment"),
    ("level: system", "level: 3", "level: 3", "D-SYS-001", "level", "must be one of"),
    ("    rationale: Drivers notice more.\n", "", "id: D-SYS-001", "D-SYS-001", "rationale", "missing field"),
    ("    text: The speed stays", "    txt: oops\n    text: The speed stays", "txt: oops", "D-SYS-001", "txt",
     "unknown field"),
    ("expr: abs(v - v_ref) < 1.0", "expr: [1, 2]", "expr: [1, 2]", "D-SYS-001", "verified_by.expr",
     "expression string"),
    ("expr: abs(v - v_ref) < 1.0", "expr: abs(v - v_ref)", "expr: abs(v - v_ref)", "D-SYS-001",
     "verified_by.expr", "not a condition"),
    ("expr: abs(v - v_ref) < 1.0", "expr: __import__('os').system('true') < 1", "expr: __import__",
     "D-SYS-001", "verified_by.expr", ""),
    ("expr: abs(v - v_ref) < 1.0", "expr: abs(v - v_ref) < 1.0\n      window: [10, 5]", "window:", "D-SYS-001",
     "verified_by.window", "t0 <= t1"),
    ('modes: [mil-fixed]', 'modes: [hil]', "modes: [hil]", "D-SW-001", "verified_by.modes", "non-empty list"),
    # the V's structure: a parent that does not exist, a duplicate ID, a level above its parent
    ("parent: D-SYS-001", "parent: D-SYS-404", "parent: D-SYS-404", "D-SW-001", "parent", "does not exist"),
    ("id: D-SW-001", "id: D-SYS-001", "id: D-SYS-001", "D-SYS-001", "id", "duplicate ID"),
    ("level: software", "level: system\n    parent_of_nothing: 1", "parent_of_nothing", "D-SW-001",
     "parent_of_nothing", "unknown field"),
])
def test_a_malformed_file_names_file_line_id_and_field(tmp_path, old, new, needle, req_id, field, words):
    assert old in BASE
    text = BASE.replace(old, new, 1)
    err = error_of(tmp_path, text)
    nth = 1 if needle == "id: D-SYS-001" and "duplicate" in words else 0
    assert err.file.endswith("demo.yaml") and err.line == line_of(text, needle, nth), str(err)
    assert err.req_id == req_id and err.field == field, str(err)
    assert words in str(err)
    assert str(err).startswith(f"{err.file}:{err.line}: {req_id}: {field}: ")


def test_a_unit_cannot_be_the_parent_of_a_system_requirement(tmp_path):
    text = BASE.replace("level: system", "level: unit").replace("level: software", "level: system")
    err = error_of(tmp_path, text)
    assert err.req_id == "D-SW-001" and err.field == "parent" and "cannot refine" in str(err)


def test_a_cycle_of_parents_is_named(tmp_path):
    text = BASE.replace("    level: system\n", "    level: system\n    parent: D-SW-001\n", 1)
    text = text.replace("level: system", "level: software", 1)
    err = error_of(tmp_path, text)
    assert err.field == "parent" and "cycle of parents" in str(err)
    assert "D-SYS-001 -> D-SW-001 -> D-SYS-001" in str(err) or "D-SW-001 -> D-SYS-001 -> D-SW-001" in str(err)


@pytest.mark.parametrize("old, new, field, words", [
    ("scenario: hill_4deg\n      assessment: always", "scenario: hill_40deg\n      assessment: always",
     "verified_by.scenario", "unknown scenario 'hill_40deg'"),
    ("expr: abs(v - v_ref) < 1.0", "expr: abs(speed - v_ref) < 1.0", "verified_by.expr", "unknown signal 'speed'"),
    ("traces: [vehicle, cruise_ctrl]", "traces: [vehicle, pi]", "traces", "no block 'pi'"),
    ("- {assessment: bit_exact}", "- {assessment: rom, component: brake_ctrl, max: 10}", "verified_by.component",
     "no ECU runs a component 'brake_ctrl'"),
    ("- {assessment: bit_exact}", "- {assessment: margin, scenario: hill_4deg, loop: yaw, at: 10, "
     "metric: phase_margin, min: 45}", "verified_by.loop", "unknown loop 'yaw'"),
    ("- {assessment: bit_exact}", "- {assessment: bit_exact, scenarios: [hill_4deg, moon]}",
     "verified_by.scenarios", "unknown scenario 'moon'"),
])
def test_names_are_checked_against_the_model(tmp_path, old, new, field, words):
    assert old in BASE
    text = BASE.replace(old, new, 1)
    err = error_of(tmp_path, text, model=True)
    assert err.field == field and words in str(err), str(err)
    assert err.req_id in ("D-SYS-001", "D-SW-001")
    # the line of the field at fault (a flow mapping is one line)
    first_new_line = new.splitlines()[0] if field != "traces" else "traces:"
    assert err.line == line_of(text, first_new_line.strip()), str(err)


def test_the_pi_hint_suggests_the_full_block_path(tmp_path):
    err = error_of(tmp_path, BASE.replace("traces: [vehicle, cruise_ctrl]", "traces: [pi]"), model=True)
    assert "did you mean cruise_ctrl/pi?" in str(err)


def test_invalid_yaml_and_not_a_mapping(tmp_path):
    err = error_of(tmp_path, "feature: demo\nrequirements: [\n")
    assert "not valid YAML" in str(err) and err.line is not None
    err = error_of(tmp_path, "- just\n- a list\n")
    assert "must be a mapping" in str(err)


def test_yaml_tags_that_construct_python_objects_are_refused(tmp_path):
    """safe_load: a !!python/object tag is a YAML error, never an object."""
    err = error_of(tmp_path, BASE.replace("text: The speed stays close to the set speed.",
                                          "text: !!python/object/apply:os.system ['true']"))
    assert "not valid YAML" in str(err)


def test_levels_and_modes_are_the_documented_ones():
    assert LEVELS == ("system", "software", "unit")
    assert MODES == ("mil-float", "mil-fixed", "sil")


def test_traces_map_component_instances_to_component_names(tmp_path):
    rs = load_requirements(write(tmp_path, BASE))
    traces = component_traces([rs], {"ctrl_instance": "cruise_ctrl"})
    assert traces["cruise_ctrl"] == ("D-SYS-001",) and traces["cruise_ctrl/pi"] == ("D-SW-001",)
    renamed = BASE.replace("cruise_ctrl/pi", "ctrl_instance/pi")
    traces = component_traces([load_requirements(write(tmp_path, renamed, "b.yaml"))], {"ctrl_instance": "cruise_ctrl"})
    assert traces["cruise_ctrl/pi"] == ("D-SW-001",)


def test_the_shipped_requirements_load_and_cover_every_level():
    rs = load_feature(ROOT / "requirements" / "cruise_control.yaml", ECUS)
    assert len(rs.requirements) >= 10
    assert {r.level for r in rs} == set(LEVELS)
    assert all(r.rationale for r in rs)
    assert all(r.parent is not None for r in rs if r.level != "system")
    traces = load_traces(ROOT / "requirements")
    assert "CC-UNIT-002" in traces["cruise_ctrl/pi"]


@pytest.mark.parametrize("old, new, needle, field, words", [
    ("rationale: Drivers notice more.\n", "rationale: Drivers notice more.\n    rationale: again\n",
     "rationale: again", "rationale", "duplicate key 'rationale' (first on line"),
    ("assessment: always\n", "assessment: always\n      assessment: eventually\n", "assessment: eventually",
     "verified_by.assessment", "duplicate key"),
    ("expr: abs(v - v_ref) < 1.0", "expr: abs(v - v_ref) < 1.0\n      window: [0, " + "9" * 400 + "]", "window:",
     "verified_by.window", "finite number of at most"),
    ("expr: abs(v - v_ref) < 1.0", "expr: always(abs(v - v_ref) < 1.0, 0, 1e308)", "expr: always",
     "verified_by.expr", "at most"),
    ("expr: abs(v - v_ref) < 1.0", "expr: 1 < 2", "expr: 1 < 2", "verified_by.expr", "reads no signal"),
])
def test_adversarial_values_are_refused_with_their_place(tmp_path, old, new, needle, field, words):
    assert old in BASE
    text = BASE.replace(old, new, 1)
    err = error_of(tmp_path, text)
    assert err.field == field and words in str(err), str(err)
    assert err.line == line_of(text, needle) and err.req_id == "D-SYS-001", str(err)


def test_an_id_with_a_trailing_newline_is_refused(tmp_path):
    err = error_of(tmp_path, BASE.replace("- id: D-SYS-001", '- id: "D-SYS-001\\n"'))
    assert err.field == "id" and "malformed" in str(err)


def test_an_id_defined_in_two_files_is_refused(tmp_path):
    folder = tmp_path / "reqs"
    folder.mkdir()
    write(folder, BASE, "demo.yaml")
    write(folder, BASE.replace("feature: demo", "feature: other").replace("D-SW-001", "O-SW-001"), "other.yaml")
    with pytest.raises(RequirementError, match="duplicate ID: also defined at") as info:
        load_traces(folder)
    assert info.value.req_id == "D-SYS-001" and info.value.file.endswith("other.yaml")


def test_a_model_that_does_not_import_names_the_file_and_line(tmp_path):
    err = error_of(tmp_path, BASE.replace("model: models.cruise_control", "model: models.no_such_model"), model=True)
    assert err.field == "model" and err.line == line_of(BASE, "model:") and "no model module" in str(err)


def test_a_step_at_the_end_of_its_scenario_is_refused(tmp_path):
    text = BASE.replace("- {assessment: bit_exact}", "- {scenario: hill_4deg, assessment: step, signal: v, at: 40, "
                        "metric: overshoot, max: 2}")
    err = error_of(tmp_path, text, model=True)
    assert err.field == "verified_by.at" and "a step needs a response after it" in str(err)


def test_verified_by_children_needs_children(tmp_path):
    rs = load_requirements(write(tmp_path, BASE.replace(
        "    verified_by:\n      scenario: hill_4deg\n      assessment: always\n      expr: abs(v - v_ref) < 1.0\n",
        "    verified_by: children\n")))
    assert rs.requirements[0].verified_by[0].evidence_modes == ("children",)
    err = error_of(tmp_path, BASE.replace("- {assessment: bit_exact}", "- {assessment: children}"))
    assert err.req_id == "D-SW-001" and err.field == "verified_by" and "no requirement names it as parent" in str(err)


@pytest.mark.parametrize("old, new, words", [
    ("    traces: [vehicle, cruise_ctrl]\n", "    traces: &t [vehicle, cruise_ctrl]\n    rationale2: *t\n",
     "anchors and aliases"),
    ("    verified_by:\n      - {scenario", "    verified_by: &a [*a]\n    x:\n      - {scenario", "anchors and aliases"),
    ("      expr: abs(v - v_ref) < 1.0\n", "      expr: abs(v - v_ref) < 1.0\n      <<: {window: [0, 1]}\n",
     "merge keys"),
])
def test_aliases_and_merge_keys_are_refused_before_anything_is_built(tmp_path, old, new, words):
    assert old in BASE
    err = error_of(tmp_path, BASE.replace(old, new, 1))
    assert words in str(err) and err.line is not None


def test_a_billion_laughs_is_refused_at_once(tmp_path):
    import time

    lol = "a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]\n" for i in range(1, 10))
    t0 = time.perf_counter()
    err = error_of(tmp_path, lol + BASE)
    assert "anchors and aliases" in str(err) and time.perf_counter() - t0 < 2.0


@pytest.mark.parametrize("old, new, field, words", [
    ("- {assessment: bit_exact}", "- {scenario: hill_4deg, assessment: step, signal: v, at: 5, metric: settling_time, "
     "band: 1.5, max: 10}", "verified_by.band", "below 1"),
    ("- {assessment: bit_exact}", "- {scenario: hill_4deg, assessment: step, signal: v, at: 5, "
     "metric: steady_state_error, max: 0.1}", "verified_by.reference", "needs 'reference'"),
    ("- {assessment: bit_exact}", "- {scenario: hill_4deg, assessment: trigger_response, trigger: v > 1, "
     "response: v > 2, within: 1e9}", "verified_by.within", "write 1000000000.0"),
])
def test_bad_step_and_trigger_fields_are_load_errors(tmp_path, old, new, field, words):
    err = error_of(tmp_path, BASE.replace(old, new, 1))
    assert err.field == field and words in str(err), str(err)


# ------------------------------------------------------------------------ regression: nesting
def test_a_deeply_nested_file_is_refused_naming_file_and_line(tmp_path):
    """5,000 nested lists used to end in a RecursionError inside yaml.compose."""
    text = "feature: demo\nmodel: models.cruise_control\nrequirements: " + "[" * 5000 + "]" * 5000 + "\n"
    err = error_of(tmp_path, text)
    assert str(err) == f"{tmp_path / 'demo.yaml'}:3: lists and mappings nested deeper than 32 levels (a requirement " \
        "file needs 6)"
    assert err.line == 3 and err.file == str(tmp_path / "demo.yaml")


def test_deep_block_mappings_are_refused_at_the_first_level_too_deep(tmp_path):
    text = "feature: demo\n" + "".join(" " * (2 * i) + f"k{i}:\n" for i in range(40))
    err = error_of(tmp_path, text)
    # the file is level 1, k0's value level 2, ...: k31's value is the 33rd mapping, on k32's line
    assert err.line == line_of(text, "k32:") and "nested deeper than 32 levels" in str(err)


def test_the_nesting_a_requirement_file_needs_is_accepted(tmp_path):
    from vmodel.requirements import MAX_NESTING

    assert MAX_NESTING >= 6
    rs = load_requirements(write(tmp_path, BASE.replace("expr: abs(v - v_ref) < 1.0",
                                                        "expr: abs(v - v_ref) < 1.0\n      window: [0, 10]")))
    assert rs.requirements[0].verified_by[0].window == (0.0, 10.0)


def test_a_deeply_nested_expression_names_the_field(tmp_path):
    """450 nested minus signs parsed, and then str() or .names of the tree hit the recursion
    limit wherever they were called from deeper in the stack."""
    text = BASE.replace("expr: abs(v - v_ref) < 1.0", "expr: " + "-" * 450 + "v < 1")
    err = error_of(tmp_path, text)
    assert str(err) == (f"{tmp_path / 'demo.yaml'}:{line_of(text, '-----')}: D-SYS-001: verified_by.expr: "
                        "expression nested deeper than 100 levels (at column 100)")


@pytest.mark.parametrize("text, words", [
    ("(" * 10_000 + "x" + ")" * 10_000 + " < 1", "expression longer than 10000 characters"),
    ("-" * 450 + "x < 1", "expression nested deeper than 100 levels (at column 100)"),
    ("-" * 9_000 + "x < 1", "expression nested too deeply (at most 100 levels)"),
    ("not " * 300 + "x < 1", "expression nested deeper than 100 levels"),
    ("+".join(["x"] * 200) + " < 1", "expression nested deeper than 100 levels"),
])
def test_deeply_nested_expressions_are_refused_without_recursion_error(text, words):
    from mbd.errors import ExpressionError
    from vmodel.expr import parse_expression

    with pytest.raises(ExpressionError) as info:
        parse_expression(text)
    assert words in str(info.value) and len(str(info.value)) < 200


def test_an_expression_at_the_depth_limit_works_from_deep_in_the_stack():
    """Whatever is accepted can be printed, inspected and evaluated with 600 frames already used
    (the default recursion limit is 1000)."""
    import numpy as np

    from vmodel.expr import MAX_DEPTH, parse_expression

    text = "-" * (MAX_DEPTH - 3) + "x < 1"            # Compare, the minus signs, Name: MAX_DEPTH deep
    e = parse_expression(text)

    def deep(k, f):
        return deep(k - 1, f) if k else f()

    assert deep(600, lambda: str(e)) == text
    assert deep(600, lambda: e.names) == {"x"}
    assert deep(600, lambda: e.value({"x": np.array([0.0, 2.0])}, np.array([0.0, 1.0]))).tolist() == [True, True]


def test_a_chain_of_1500_parents_loads(tmp_path):
    """The cycle check used to follow every chain from its start with a list for the chain: cubic
    work in the length (minutes here). Now each requirement is visited once: the time is YAML's."""
    import time

    n = 1500
    reqs = "".join(f"  - {{id: R{i}, level: system, text: t, rationale: r, verified_by: [], "
                   f"parent: {'R' + str(i - 1) if i else 'null'}}}\n" for i in range(n))
    t0 = time.perf_counter()
    rs = load_requirements(write(tmp_path, "feature: demo\nmodel: models.cruise_control\nrequirements:\n" + reqs))
    assert time.perf_counter() - t0 < 60
    assert len(rs.requirements) == n and rs.requirements[-1].parent == f"R{n - 2}"
