"""Randomized differential testing of the whole toolchain (issue 4 section 5, issue 9 section 7).

Random valid controller diagrams (``difftest.fuzz``: fixed, integer, boolean, double and single types,
mixed fixed/float ops, extreme doubles and NaN on floating inports, multi-rate with offsets and rate
transitions, non-default calibrations, Lookup1D/2D) go through the block lowering, the step IR, the
Python backend (MIL-fixed), the C printer and packaging (one ECU folder per batch, manifest
included), ``sil.build.build_components`` with its interface checks, and gcc or clang with UBSan
(every other batch also with the strict flags and -Werror); the compiled C must agree bit for bit
with MIL-fixed on every output and state at every step, with no sanitizer report. Small closed
loops with plant-side lookups are run as accelerated SIL against MIL-fixed.

The default run (the gate CI runs) checks a quick campaign of 40 diagrams and one loop from a fixed
seed, drawing everything, in four batches (gcc and clang, each also strict); ``-m slow`` runs the
200-diagram campaign with its coverage checks, and 2000 diagrams and 20 loops. What the generator
draws is checked without compiling (the tests of the generator below, in the fast tier). Every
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
from difftest import fuzz

pytestmark = pytest.mark.tools("gcc")     # builds the generated C

SEED = 20261213
DIAGRAMS = 200          # the campaign with its coverage checks (-m slow)
STEPS = 600
LOOPS = 3
QUICK = 40              # the default gate's campaign: four batches of ten


def _report(capsys, text: str) -> None:
    with capsys.disabled():
        print("\n" + text)


# ===================================================================== the campaign
@pytest.mark.sil
def test_a_quick_campaign_is_bit_exact_with_mil_fixed_and_free_of_undefined_behaviour(capsys):
    """The default gate's campaign: 40 diagrams drawing everything and one closed loop, through the
    whole pipeline, in four batches of ten so that both compilers build with UBSan, plain and
    strict (-Werror); not one failure."""
    summary = fuzz.run_campaign(QUICK, seed=SEED, steps=STEPS, max_blocks=14, batch_size=10, loops=1)
    _report(capsys, str(summary))
    assert summary.failed == 0, str(summary)
    assert summary.diagrams == QUICK and summary.loops == 1 and summary.steps == QUICK * STEPS
    assert summary.blocks >= 5 * QUICK and summary.rejected < QUICK


@pytest.mark.slow
@pytest.mark.sil
def test_random_diagrams_are_bit_exact_with_mil_fixed_and_free_of_undefined_behaviour(capsys):
    """Everything drawn (fuzz.FEATURES, nothing avoided): mixed fixed/float, floating inports with
    extremes, multi-rate with offsets, non-default calibrations, Lookup1D and Lookup2D, plant-side
    lookups in closed loops; built through sil.build with its interface check, gcc and clang,
    UBSan, and every other batch strict with -Werror."""
    summary = fuzz.run_campaign(DIAGRAMS, seed=SEED, steps=STEPS, max_blocks=14, loops=LOOPS)
    _report(capsys, str(summary))
    assert summary.failed == 0, str(summary)
    assert summary.diagrams == DIAGRAMS and summary.loops == LOOPS
    assert summary.steps == DIAGRAMS * STEPS
    assert summary.blocks >= 5 * DIAGRAMS
    # every block kind of the generator was drawn, so none silently dropped out
    assert set(summary.kinds) >= set(fuzz.GENERATORS), set(fuzz.GENERATORS) - set(summary.kinds)
    # and every feature and type family
    assert {"mixed fixed/float", "multi-rate", "offsets", "non-default calibrations",
            "float inports with extremes", "lookup 1D", "lookup 2D", "plant-side lookups"} <= set(summary.features), \
        summary.features
    assert {"double", "single", "boolean", "integer", "fixed signed", "fixed unsigned", "mixed"} <= set(summary.families)
    # the refused draws are counted, and they are few
    assert summary.rejected < DIAGRAMS


@pytest.mark.slow
@pytest.mark.sil          # it compiles every diagram (the compiler guard of tests/conftest.py)
def test_2000_random_diagrams_drawing_everything(capsys):
    """The long run: everything drawn; it prints the counts per block kind, type family, feature
    and known defect (``benchmarks/differential.py -n 5000`` is the longer one)."""
    summary = fuzz.run_campaign(2000, seed=SEED + 2, steps=500, max_blocks=16, loops=20)
    _report(capsys, str(summary))
    assert summary.diagrams == 2000 and summary.loops == 20
    assert summary.failed == 0, str(summary)


# ===================================================================== regressions
REGRESSIONS = fuzz.load_regressions()


@pytest.fixture(scope="module")
def replayed():
    """Every regression checked, one build per compiler and strictness."""
    return fuzz.replay_regressions(REGRESSIONS) if REGRESSIONS else {}


def _marks(r: dict) -> list:
    marks = [pytest.mark.xfail(strict=True, reason=r["reason"])] if r["xfail"] else []
    if r.get("compiler") == "clang" and shutil.which("clang") is None:
        marks.append(pytest.mark.skip(reason="built with clang, which is not installed"))
    return marks


@pytest.mark.parametrize("reg", [pytest.param(r, id=r["name"], marks=_marks(r)) for r in REGRESSIONS])
@pytest.mark.sil
def test_regression_replays(replayed, reg):
    res = replayed[reg["name"]]
    assert res.ok, res.describe()


def test_there_are_regressions_and_each_names_its_bug():
    assert REGRESSIONS
    for r in REGRESSIONS:
        if "loop" in r:  # a closed loop: its recipe makes a model
            assert r["reason"] and fuzz.loop_model(r["loop"])[0].components(), r["name"]
            continue
        assert r["reason"] and r["spec"]["blocks"], r["name"]
        try:
            fuzz.validate(r["spec"])
        except fuzz.Rejected as e:  # a block the C printer does not print yet, a refused period: its build fails
            assert e.reason in ("unprinted", "generator:SampleTimeError") and r["xfail"] and \
                r["status"] == "build_error", (r["name"], e)


# ===================================================================== the generator
def test_specs_are_json_data_and_a_seed_gives_the_same_diagrams():
    a = [fuzz.random_spec(random.Random(5), 12, f"d{i}") for i in range(30)]
    b = [fuzz.random_spec(random.Random(5), 12, f"d{i}") for i in range(30)]
    assert a == b
    assert json.loads(json.dumps(a)) == a


def test_the_generator_types_every_signal_as_compiling_does():
    """The generator keeps no type rules of its own (``fuzz.infer_out_type`` asks
    ``mbd.compiler.infer_output_types``): the type it gives every signal of a drawn spec, block
    by block (``fuzz.spec_types``), is the type compiling the spec gives that block's output."""
    from mbd.compiler import component_interface
    from mbd.errors import MbdError

    r = random.Random(11)
    checked = 0
    seen = set()
    for i in range(30):
        spec = fuzz.random_spec(r, 12, f"t{i}")
        try:
            program = component_interface(fuzz.build_component(spec), "fixed").program
        except MbdError:        # a draw the toolchain refuses (counted by the campaign as rejected)
            continue
        kind_of = {b["name"]: b["kind"] for b in spec["blocks"]}
        types = fuzz.spec_types(spec)
        for code in program.blocks:
            name = code.path.rsplit("/", 1)[-1]
            if name in kind_of and "y" in code.outputs:
                assert types[name] == code.outputs["y"].type, (spec["name"], name, kind_of[name])
                checked += 1
                seen.add(kind_of[name])
    assert checked > 100 and len(seen) >= 20, (checked, sorted(seen))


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
    # (generator:SampleTimeError: a period written as 0.3 next to 3 * 0.1, known defect 10)
    assert sum(rejected.values()) > 0 and \
        set(rejected) <= {"codegen", "parameter", "unprinted", "generator:SampleTimeError"}, rejected
    features = Counter(f for s in specs for f in fuzz.spec_features(s))
    assert {"multi-rate", "offsets", "rate transition delay", "non-default calibrations", "mixed fixed/float",
            "float inports with extremes", "lookup 1D", "lookup 2D"} <= set(features), features
    families = Counter(fuzz.block_family(s, b) for s in specs for b in s["blocks"])
    assert {"double", "single", "mixed", "boolean", "integer", "fixed signed", "fixed unsigned"} <= set(families)
    # extreme calibrations: some at a type's minimum or maximum
    assert any(v in (-(2 ** 31), 2 ** 31 - 1, 2 ** 32 - 1, -32768, 32767, 65535) or
               (isinstance(v, float) and abs(v) > 1e300) for s in specs for v in s["cal"].values())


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


@pytest.mark.sil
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


@pytest.mark.sil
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


@pytest.mark.sil
def test_check_component_takes_a_component():
    comp = fuzz.build_component(_chain_spec("plain"))
    res = fuzz.check_component(comp, 300, random.Random(4), compiler="clang" if shutil.which("clang") else "gcc")
    assert res.ok, res.describe()
    assert res.steps == 300 and res.compared > 300


# ===================================================================== issue 9: the widened campaign
def test_a_version_1_spec_still_loads_and_round_trips_as_version_2():
    old = _chain_spec("v1")
    assert old["version"] == 1 and "cal" not in old
    new = fuzz.migrate(old)
    assert new["version"] == fuzz.SPEC_VERSION == 2 and new["cal"] == {} and "cal" not in old
    fuzz.validate(old)
    assert json.loads(json.dumps(new)) == new
    assert all(r["spec"]["version"] == 2 and "cal" in r["spec"] for r in REGRESSIONS if "spec" in r)


def test_floats_compare_by_bit_pattern_and_nan_equals_nan():
    assert fuzz._same(1.5, 1.5) and fuzz._same(3, 3) and not fuzz._same(3, 4)
    assert not fuzz._same(0.0, -0.0)
    assert fuzz._same(float("nan"), -float("nan"))
    assert not fuzz._same(float("nan"), 0.0) and not fuzz._same(float("inf"), 1.7976931348623157e308)
    assert fuzz._same(2.0, 2)  # a double state MIL keeps as an int 2 is the double 2.0


def _tunable_spec(name: str, cal: dict) -> dict:
    return {"version": 2, "name": name, "period": 0.01, "inports": [{"name": "in1", "type": "int16"}],
            "blocks": [{"name": "b1", "kind": "Gain", "args": {"k": 3.0, "param_type": "int16", "dtype": "int32",
                                                                "tunable": True}, "in": ["in1"]}],
            "outports": [{"name": "y1", "type": "int32", "src": "b1"}], "cal": cal}


@pytest.mark.sil
def test_non_default_calibrations_are_written_into_the_c_struct_and_given_to_mil(monkeypatch):
    spec = _tunable_spec("tuned", {"b1/k": -32768})
    comp, program = fuzz.validate(spec)
    assert [p.name for p in program.params] == ["b1/k"]
    assert fuzz.check_spec(spec, 100, 3).ok
    # without the values on the MIL side, C (which reads its struct) differs: the check sees it
    monkeypatch.setattr(fuzz, "apply_calibrations", lambda program, cal: program)
    res = fuzz.check_spec(spec, 100, 3)
    assert res.status == "mismatch", res.describe()
    with pytest.raises(fuzz.Rejected) as e:
        fuzz.validate(_tunable_spec("bad", {"b9/k": 1}))
    assert e.value.reason == "generator:cal"


def test_shrink_simplifies_calibrations_lookup2d_and_offsets():
    spec = {"version": 2, "name": "s", "period": 0.01,
            "inports": [{"name": "in1", "type": "double"}, {"name": "in2", "type": "sfix16_En4"}],
            "blocks": [{"name": "b1", "kind": "Gain", "args": {"k": 2.0, "tunable": True, "dtype": "double"},
                        "in": ["in1"]},
                       {"name": "b2", "kind": "RateTransition", "args": {"sample_time": [0.03, 0.01]}, "in": ["b1"]},
                       {"name": "b3", "kind": "Lookup2D",
                        "args": {"bpx": [0.0, 1.0, 2.0], "bpy": [-1.0, 0.0, 1.0, 2.0], "table_type": "int16",
                                 "table": [[1, 2, 3, 4], [5, 6, 7, 8], [9, 10, 11, 12]], "rnd": "nearest",
                                 "sample_time": [0.03, 0.01]},
                        "in": ["b2", "b2"]},
                       {"name": "b4", "kind": "RateTransition", "args": {"sample_time": None}, "in": ["b3"]}],
            "outports": [{"name": "y1", "type": "int16", "src": "b4"}], "cal": {"b1/k": 1e308}}

    def has_lookup2d(s):
        return any(b["kind"] == "Lookup2D" for b in s["blocks"])

    small = fuzz.shrink(spec, has_lookup2d)
    (b,) = small["blocks"]
    assert b["kind"] == "Lookup2D" and len(b["args"]["bpx"]) == 2 and len(b["args"]["bpy"]) == 2
    assert [len(row) for row in b["args"]["table"]] == [2, 2]
    assert small["cal"] == {} and b["args"]["rnd"] == "floor"
    assert not (b["args"].get("sample_time") or [0, 0])[1]


@pytest.mark.sil
def test_build_components_checks_every_component_against_its_model(tmp_path):
    from codegen.package import generate_ecu
    from codegen.ecu import ECU, ECUComponent
    from sil.build import build_components

    a, b = fuzz.migrate(_chain_spec("ca")), _tunable_spec("cb", {})
    ecu = ECU("pair", fuzz._fuzz_profile(), (ECUComponent(lambda: fuzz.build_component(a)),
                                             ECUComponent(lambda: fuzz.build_component(b))))
    gen = generate_ecu(ecu, tmp_path)
    other = fuzz.build_component(dict(_tunable_spec("cb", {}), inports=[{"name": "in1", "type": "int8"}]))
    refused = {}
    built = build_components(gen.path, ["ca", "cb"], cache_dir=tmp_path / "cache",
                             models={"ca": fuzz.build_component(a), "cb": other}, refused=refused)
    assert list(built) == ["ca"] and list(refused) == ["cb"]
    assert "inputs[0]: manifest ('in1', 'int16') vs model ('in1', 'int8')" in str(refused["cb"])
    assert built["ca"].fields("in") == ("in1", "in2") and built["ca"].rates == ("10ms",)
    with pytest.raises(Exception, match="does not match the model"):
        build_components(gen.path, ["ca", "cb"], cache_dir=tmp_path / "cache", models={"cb": other})


@pytest.mark.sil
def test_a_strict_warning_is_the_build_error_of_its_component(tmp_path):
    (tmp_path / "good.c").write_text("int good(int x);\nint good(int x) { return x + 1; }\n")
    (tmp_path / "bad.c").write_text("int bad(int x);\nint bad(int x) { int unused = x; return 2; }\n")
    found = fuzz.strict_warnings(tmp_path, ["good", "bad"], "clang" if shutil.which("clang") else "gcc")
    assert list(found) == ["bad"] and "unused" in found["bad"]


def test_a_failure_is_mapped_to_the_known_defect_it_shows():
    reg = {r["name"]: r for r in REGRESSIONS}
    for name, defect in (("known_k4_multirate_held", "4:"), ("known_k6_lookup2d_unprinted", "6:"),
                         ("known_k8_dead_block_unused_local", "8:"), ("known_k9_same_signal_tautological", "9:"),
                         ("known_k5_loop_duplicate_mbd_lut_1", "5:"),
                         ("known_k3_nan_to_boolean", "3:"), ("known_k1_divide_float_out_fixed_divisor", "1/2:")):
        r = reg[name]
        res = fuzz.Result(name, r["status"], divergence=r["divergence"], message=r["message"], spec=r.get("spec"))
        assert fuzz.known_defect(res).startswith(defect), (name, fuzz.known_defect(res))
    assert fuzz.known_defect(fuzz.Result("x", "mismatch", divergence={"step": 0, "inputs": {"in1": 3}},
                                         spec=_chain_spec("x"))) == ""


def test_closed_loops_with_lookups_on_both_sides_are_drawn():
    r = random.Random(1)
    recs = [fuzz.loop_recipe(r, f"l{i}") for i in range(20)]
    assert {x["plant"] for x in recs} == {"pwl", "lookup", "both"} and {x["inside"] for x in recs} == {"lookup"}
    model, ctrl = fuzz.loop_model(recs[0])
    assert ctrl().name == "l0_ctrl" and set(model.components()) == {"ctrl"}
