"""Randomized differential testing of the whole toolchain (issue 4, section 5).

Random valid controller diagrams (``sil.fuzz``) go through the block lowering, the step IR, the
Python backend (MIL-fixed), the C printer and packaging, and gcc or clang with UBSan; the compiled
C must agree bit for bit with MIL-fixed on every output and state at every step, with no sanitizer
report. The default run checks 200 diagrams from a fixed seed; ``-m slow`` checks 5000. Every
regression under ``regressions/`` (a shrunk diagram that once failed) is replayed every run; the
ones of open bugs are strict xfails naming the bug.
"""
from __future__ import annotations

import json
import random
import shutil
from collections import Counter

import pytest

from mbd.types import parse_type
from sil import fuzz

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is needed to build the generated C")

SEED = 20261213
DIAGRAMS = 200
STEPS = 1000


def _report(capsys, text: str) -> None:
    with capsys.disabled():
        print("\n" + text)


# ===================================================================== the campaign
def test_random_diagrams_are_bit_exact_with_mil_fixed_and_free_of_undefined_behaviour(capsys):
    summary = fuzz.run_campaign(DIAGRAMS, seed=SEED, steps=STEPS)
    _report(capsys, str(summary))
    assert summary.failed == 0, str(summary)
    assert summary.diagrams == DIAGRAMS
    assert summary.steps == DIAGRAMS * STEPS
    assert summary.blocks >= 5 * DIAGRAMS
    # every block kind of the generator was drawn, so none silently dropped out
    assert set(summary.kinds) == set(fuzz.GENERATORS), set(fuzz.GENERATORS) - set(summary.kinds)
    # the refused draws are counted, and they are few
    assert summary.rejected < DIAGRAMS


@pytest.mark.slow
def test_5000_random_diagrams(capsys):
    summary = fuzz.run_campaign(5000, seed=SEED + 1, steps=500, max_blocks=16)
    _report(capsys, str(summary))
    assert summary.failed == 0, str(summary)
    assert summary.diagrams == 5000


# ===================================================================== regressions
REGRESSIONS = fuzz.load_regressions()


@pytest.fixture(scope="module")
def replayed():
    """Every regression checked in one build."""
    if not REGRESSIONS:
        return {}
    steps = max(r["steps"] for r in REGRESSIONS)
    results = fuzz.check_specs([r["spec"] for r in REGRESSIONS], steps, [r["seed"] for r in REGRESSIONS])
    return {r["name"]: res for r, res in zip(REGRESSIONS, results)}


@pytest.mark.parametrize("reg", [
    pytest.param(r, id=r["name"], marks=[pytest.mark.xfail(strict=True, reason=r["reason"])] if r["xfail"] else [])
    for r in REGRESSIONS])
def test_regression_replays(replayed, reg):
    res = replayed[reg["name"]]
    assert res.ok, res.describe()


def test_there_are_regressions_and_each_names_its_bug():
    assert REGRESSIONS
    for r in REGRESSIONS:
        assert r["reason"] and r["spec"]["blocks"], r["name"]
        fuzz.validate(r["spec"])


# ===================================================================== the generator
def test_specs_are_json_data_and_a_seed_gives_the_same_diagrams():
    a = [fuzz.random_spec(random.Random(5), 12, f"d{i}") for i in range(30)]
    b = [fuzz.random_spec(random.Random(5), 12, f"d{i}") for i in range(30)]
    assert a == b
    assert json.loads(json.dumps(a)) == a


def test_drawn_diagrams_cover_the_block_library_and_its_modes():
    rejected: Counter = Counter()
    r = random.Random(11)
    specs = [fuzz.random_valid_spec(r, 12, f"d{i}", rejected) for i in range(150)]
    kinds = Counter(b["kind"] for s in specs for b in s["blocks"])
    assert set(kinds) == set(fuzz.GENERATORS)
    modes = {b["args"].get("rnd") for s in specs for b in s["blocks"]} - {None}
    assert modes == set(fuzz.ROUNDINGS)
    assert {b["args"].get("ovf") for s in specs for b in s["blocks"]} - {None} == set(fuzz.OVERFLOWS)
    types = [ip["type"] for s in specs for ip in s["inports"]]
    assert any("_E" in t and "_En" not in t for t in types), "negative fraction lengths"
    fracs = [parse_type(t) for t in types]
    assert any(t.is_fixed and t.frac > t.word for t in fracs), "fraction lengths beyond the word"
    assert any(len({b["args"].get("sample_time") and tuple(b["args"]["sample_time"]) for b in s["blocks"]}) > 2
               for s in specs), "slower rates"
    assert sum(rejected.values()) > 0 and set(rejected) <= {"codegen", "parameter"}, rejected


def test_feedback_enters_only_blocks_without_direct_feedthrough():
    """The rule that keeps drawn diagrams free of algebraic loops."""
    r = random.Random(3)
    feedback = 0
    for i in range(200):
        spec = fuzz.random_spec(r, 14, f"d{i}")
        order = {ip["name"]: -1 for ip in spec["inports"]}
        order.update({b["name"]: k for k, b in enumerate(spec["blocks"])})
        for k, b in enumerate(spec["blocks"]):
            for src in b["in"]:
                if order[src] >= k:
                    feedback += 1
                    assert b["kind"] in ("UnitDelay", "Delay") or \
                        (b["kind"] == "DiscreteIntegrator" and b["args"]["method"] == "forward"), b
    assert feedback > 20


def test_refused_draws_are_rejections_with_their_reason():
    base = {"version": 1, "name": "r", "period": 0.01, "inports": [{"name": "in1", "type": "sfix32_En40"}],
            "outports": [{"name": "y1", "type": "boolean", "src": "b1"}]}
    wide = dict(base, inports=base["inports"] + [{"name": "in2", "type": "sfix32_E20"}],
                blocks=[{"name": "b1", "kind": "RelationalOperator", "args": {"op": "<"}, "in": ["in1", "in2"]}])
    with pytest.raises(fuzz.Rejected) as e:
        fuzz.validate(wide)
    assert e.value.reason == "codegen"
    bad = dict(base, blocks=[{"name": "b1", "kind": "Gain", "args": {"k": 300.0, "param_type": "int8",
                                                                     "dtype": "boolean"}, "in": ["in1"]}])
    with pytest.raises(fuzz.Rejected) as e:
        fuzz.validate(bad)
    assert e.value.reason == "parameter"


def test_shrink_finds_a_minimal_diagram(monkeypatch):
    # the draw this test was written for (the generator then steered around a since-fixed bug,
    # which changes the random stream): the test is about the shrinker, not the draw
    monkeypatch.setattr(fuzz, "AVOID", {"commit_reads_state"})
    r = random.Random(8)
    spec = next(s for s in (fuzz.random_valid_spec(r, 14, f"d{i}") for i in range(50))
                if len(s["blocks"]) > 8 and any(b["kind"] == "Lookup1D" for b in s["blocks"]))

    def has_lookup(s):
        try:
            fuzz.validate(s)
        except fuzz.Rejected:
            return False
        return any(b["kind"] == "Lookup1D" for b in s["blocks"])

    small = fuzz.shrink(spec, has_lookup)
    assert has_lookup(small)
    assert [b["kind"] for b in small["blocks"]] == ["Lookup1D"]
    assert len(small["outports"]) == 1 and len(small["inports"]) == 1
    assert small["blocks"][0]["args"]["rnd"] == "floor"


# ===================================================================== the oracle itself
def _chain_spec(name: str) -> dict:
    return {"version": 1, "name": name, "period": 0.01,
            "inports": [{"name": "in1", "type": "sfix16_En8"}, {"name": "in2", "type": "int8"}],
            "blocks": [{"name": "b1", "kind": "Sum", "args": {"signs": "+-", "dtype": "sfix16_En6",
                                                                "rnd": "nearest", "ovf": "wrap"},
                        "in": ["in1", "in2"]},
                       {"name": "b2", "kind": "DiscreteIntegrator",
                        "args": {"gain": 3.0, "dtype": "sfix32_En12", "ovf": "saturate"}, "in": ["b1"]}],
            "outports": [{"name": "y1", "type": "sfix16_En6", "src": "b1"},
                         {"name": "y2", "type": "sfix32_En12", "src": "b2"}]}


def test_the_check_reports_the_first_divergence_of_a_miscompiled_component():
    def miscompile(name, text):  # the difference becomes a sum, in C only
        if not name.startswith("bad"):
            return text
        wrong = text.replace("(int32_t)b1_v - (int32_t)b1_v_2", "(int32_t)b1_v + (int32_t)b1_v_2")
        assert wrong != text
        return wrong

    good, bad = fuzz.check_specs([_chain_spec("good"), _chain_spec("bad")], 200, 1, mutate=miscompile)
    assert good.ok, good.describe()
    assert bad.status == "mismatch", bad.describe()
    d = bad.divergence
    assert d["step"] >= 0 and d["what"] == "output" and d["signal"] == "y1" and d["c"] != d["mil"]


def test_a_sanitizer_report_fails_one_component_and_the_batch_goes_on():
    def overflow(name, text):  # signed overflow at the first step of one component
        if not name.startswith("ub"):
            return text
        probe = "{ volatile int32_t big = INT32_MAX; volatile int32_t sum = big + (int32_t)(in->in2 != 1000); (void)sum; }\n"
        return text.replace("out->y1 =", probe + "    out->y1 =", 1)

    specs = [_chain_spec("first"), _chain_spec("ub"), _chain_spec("last")]
    first, ub, last = fuzz.check_specs(specs, 100, 2, mutate=overflow)
    assert first.ok and last.ok, (first.describe(), last.describe())
    assert ub.status == "sanitizer", ub.describe()
    assert "signed integer overflow" in ub.message


def test_check_component_takes_a_component():
    comp = fuzz.build_component(_chain_spec("plain"))
    res = fuzz.check_component(comp, 300, random.Random(4), compiler="clang" if shutil.which("clang") else "gcc")
    assert res.ok, res.describe()
    assert res.steps == 300 and res.compared > 300
