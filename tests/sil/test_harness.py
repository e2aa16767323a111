"""SIL: the generated C of generated_c/ against the same plant, back to back with MIL."""
import numpy as np
import pytest

from vmodel.cli import main
from mbd.errors import SilError
from mbd.simulate import SimResult, Simulator
from mbd.types import parse_type
from models import cruise_control as cc
from models.ecus import ECUS
from sil import harness
from sil.baseline import check_baseline
from sil.compare import compare_bitexact, compare_tolerance

pytestmark = pytest.mark.sil


@pytest.mark.parametrize("scenario", list(cc.SCENARIOS))
@pytest.mark.parametrize("implementation", ["sil", "sil-accelerated"])
def test_sil_is_bit_exact_with_mil_fixed_on_every_scenario(scenario, implementation):
    sc = cc.SCENARIOS[scenario]
    ref = Simulator(sc.build(), mode="fixed", dt=sc.dt).run(sc.t_end)
    got = harness.run(sc.build(), sc.t_end, implementation, dt=sc.dt, ecus=ECUS)
    cmp = compare_bitexact(ref, got)
    assert cmp.ok, cmp.table()
    assert set(got.names) == set(ref.names) and got.types["throttle"].name == cc.THROTTLE_TYPE


@pytest.mark.parametrize("scenario", list(cc.SCENARIOS))
def test_committed_baselines_still_hold(scenario):
    sc = cc.SCENARIOS[scenario]
    got = harness.run(sc.build(), sc.t_end, "sil", dt=sc.dt, ecus=ECUS)
    cmp = check_baseline(got, "models.cruise_control", scenario)
    assert cmp.ok, cmp.table()


def test_mil_float_against_sil_within_the_type_derived_tolerance():
    # throttle: 64 LSB of sfix16_En14; speed: 64 LSB of the sfix16_En8 inport that samples it
    sc = cc.SCENARIOS["set_speed_step"]
    flt = Simulator(sc.build(), mode="float", dt=sc.dt).run(sc.t_end)
    got = harness.run(sc.build(), sc.t_end, "sil", dt=sc.dt, ecus=ECUS)
    tol = {"v": (64 / 256, 0.01), "v_ref": (64 / 256, 0.01), "throttle": (64 / 2**14, 0.01), "grade": (0.0, 0.01)}
    cmp = compare_tolerance(flt, got, tol)
    assert cmp.ok, cmp.table()
    worst = {s.name: s.max_error_lsb for s in cmp.signals}
    assert 0 < worst["throttle"] < 64


def _result(values, stored, t):
    return SimResult(np.asarray(t, float), {"y": np.asarray(values, float)}, {"y": np.asarray(stored)},
                     {"y": None}, {"y": parse_type("sfix16_En4")}, "x", {}, "m")


def test_a_divergence_is_reported_with_time_signal_and_both_values():
    ref = _result([0.0, 0.5, 1.0], [0, 8, 16], [0.0, 0.1, 0.2])
    got = _result([0.0, 0.5, 1.0625], [0, 8, 17], [0.0, 0.1, 0.2])
    cmp = compare_bitexact(ref, got)
    assert not cmp.ok
    d = cmp.first_divergence
    assert (d.time, d.signal, d.reference, d.value) == (0.2, "y", 1.0, 1.0625)
    assert cmp.signals[0].max_error_lsb == 1.0          # 0.0625 = one LSB of sfix16_En4
    tol = compare_tolerance(ref, got, {"y": (0.05, 0.0)})
    assert not tol.ok and "FAIL" in tol.table()
    assert compare_tolerance(ref, got, {"y": (0.0625, 0.0)}).ok


def test_stale_generated_code_is_refused_before_running():
    model = cc.closed_loop(4.0)
    model.children["cruise_ctrl"].children["pi"].kp = 0.7     # a different design than generated
    with pytest.raises(SilError, match="does not match the model"):
        harness.run(model, 1.0, "sil", dt=cc.DT, ecus=ECUS)


def test_cli_sil_prints_both_comparisons_and_writes_traces(tmp_path, capsys):
    assert main(["sil", "models.cruise_control", "--scenario", "hill_4deg", "--out", str(tmp_path),
                 "--check-baseline"]) == 0
    out = capsys.readouterr().out
    assert "MIL-fixed vs SIL (bit-exact)" in out and "MIL-float vs SIL (tolerance)" in out
    assert "baseline vs SIL" in out and "FAIL" not in out
    assert (tmp_path / "hill_4deg.csv").exists() and (tmp_path / "hill_4deg.png").exists()


@pytest.mark.parametrize("implementation", ["sil", "sil-accelerated"])
def test_a_prepared_run_starts_from_the_initial_state_every_time(implementation):
    sc = cc.SCENARIOS["hill_6deg"]
    runner = harness.prepare(sc.build(), implementation, dt=sc.dt, ecus=ECUS)
    first, second = runner.run(10.0), runner.run(10.0)
    assert compare_bitexact(first, second).ok


def test_cli_sil_under_the_sanitizers_is_clean_and_bit_exact(tmp_path, capsys):
    # ASan + UBSan (no recovery), in a subprocess with the ASan runtime preloaded
    assert main(["sil", "models.cruise_control", "--scenario", "hill_6deg", "--build", "sanitize",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "sanitize build" in out and "FAIL" not in out


def test_cli_sil_coverage_report(tmp_path, capsys):
    assert main(["sil", "models.cruise_control", "--scenario", "hill_6deg", "--build", "coverage",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    line = next(l for l in out.splitlines() if l.startswith("coverage of cruise_ctrl"))
    statements = float(line.split("statements ")[1].split(" %")[0])
    assert 90.0 <= statements <= 100.0                 # the 6 deg hill drives both PI limits
    assert (tmp_path / "coverage" / "coverage.html").exists()


def _wiring_component():
    from mbd.diagram import Component
    c = Component("wire", 0.01)
    c.connect(c.inport("u", "sfix16_En8"), c.outport("y", "sfix16_En8"))
    return c


def _wiring_loop():
    from mbd.blocks import Sine
    from mbd.diagram import Diagram
    d = Diagram("wl")
    c = d.add(_wiring_component(), "wire")
    d.connect(d.add(Sine(1.0, 1.0), "src"), c.inp.u)
    d.name_signal(c.out.y, "y")
    d.log("y")
    return d


@pytest.mark.parametrize("implementation", ["sil", "sil-accelerated"])
def test_a_component_that_is_only_wiring_runs_its_c(tmp_path, implementation):
    """Review of issue 10: a component whose outport is driven straight by its inport replaces no
    block, and the tick plan placed no call of it (the SIL run raised StopIteration). Its C is
    called after its inport, and the run is bit-exact with MIL-fixed, which quantizes the Sine to
    sfix16_En8 (1/256, to nearest) at the inport."""
    from codegen.ecu import ECU, ECUComponent
    from codegen.package import generate_ecu
    from codegen.profiles import HOST_X86_64

    gen = generate_ecu(ECU("wecu", HOST_X86_64.with_base_rate(0.01), (ECUComponent(_wiring_component, 0.01),)),
                       tmp_path / "gen")
    placements = {"wl/wire": harness.Placement(gen.path, "wire")}
    got = harness.run(_wiring_loop(), 0.05, implementation, cache_dir=tmp_path / "cache", placements=placements)
    ref = Simulator(_wiring_loop(), mode="fixed").run(0.05)
    assert compare_bitexact(ref, got).ok
    t = np.arange(6) * 0.01
    assert np.array_equal(got.signals["y"], np.round(np.sin(2 * np.pi * t) * 256) / 256)  # 1 Hz


def test_an_accelerated_run_without_a_component_is_refused_with_a_reason(tmp_path):
    from mbd.blocks import Sine
    from mbd.diagram import Diagram
    d = Diagram("nc")
    d.name_signal(d.add(Sine(1.0, 1.0), "src").only_output(), "s")
    d.log("s")
    with pytest.raises(SilError, match="needs a component whose generated C it runs"):
        harness.run(d, 0.02, "sil-accelerated", cache_dir=tmp_path, placements={})


def _no_compiler(*args, **kwargs):
    raise AssertionError("the compiler was invoked")


@pytest.mark.parametrize("implementation", ["sil", "sil-accelerated"])
def test_a_second_run_of_unchanged_c_reuses_every_build(tmp_path, implementation, monkeypatch):
    # issue 11: the accelerated loop's unit used to name a temporary folder in its text, so
    # every run compiled it again; now the key is the C text, the headers, compiler and flags
    import sil.build as sb

    sc = cc.SCENARIOS["set_speed_step"]
    first = harness.prepare(sc.build(), implementation, dt=sc.dt, ecus=ECUS, cache_dir=tmp_path)
    assert first.builds and not any(b.from_cache for b in first.builds)  # an empty cache: all compiled
    monkeypatch.setattr(sb, "_compile", _no_compiler)
    # the scenario built and prepared again, as a second `mbd sil` does: the same C, no compiler
    second = harness.prepare(sc.build(), implementation, dt=sc.dt, ecus=ECUS, cache_dir=tmp_path)
    assert [b.key for b in second.builds] == [b.key for b in first.builds]
    assert all(b.from_cache for b in second.builds)
    ref = Simulator(sc.build(), mode="fixed", dt=sc.dt).run(10.0)
    cmp = compare_bitexact(ref, second.run(10.0))
    assert cmp.ok, cmp.table()


# ===================================================================== the accelerated run's result
def _typed_component():
    """Outports of every kind a log holds: fixed point with a binary point, fixed point without
    one (int16), boolean, and the double the plant side gets back."""
    from mbd.blocks import CompareToConstant, DataTypeConversion, Gain
    from mbd.diagram import Component
    c = Component("typed", 0.01)
    u = c.inport("u", "sfix16_En8")
    c.connect(c.add(Gain(0.75, dtype="sfix16_En12"), "g").only_output(), c.outport("y", "sfix16_En12"))
    c.connect(u, c.children["g"].inp.u)
    c.connect(u, c.add(DataTypeConversion("int16", rnd="nearest"), "to_int").inp.u)
    c.connect(c.children["to_int"].only_output(), c.outport("n", "int16"))
    c.connect(u, c.add(CompareToConstant(">", 0.25), "pos").inp.u)
    c.connect(c.children["pos"].only_output(), c.outport("b", "boolean"))
    return c


def _typed_loop():
    from mbd.blocks import Gain, Sine
    from mbd.diagram import Diagram
    d = Diagram("tl")
    c = d.add(_typed_component(), "typed")
    d.connect(d.add(Sine(3.0, 2.0), "src"), c.inp.u)
    d.name_signal(d.add(Sine(1.0, 0.5), "plain").only_output(), "s")
    d.connect(c.out.y, d.add(Gain(2.0), "twice"))
    d.name_signal(d.children["twice"].only_output(), "y2")
    for name, port in (("y", c.out.y), ("n", c.out.n), ("b", c.out.b)):
        d.name_signal(port, name)
    d.log("s", "y", "n", "b", "y2")
    return d


def _the_result_from_the_plain_log(runner, t_end):
    """What the accelerated run's result must be: ``mbd.simulate.result_from_logs`` on the log of
    the unit's ``<loop>_run`` (every signal as a double, a fixed-point one as its stored integer)."""
    from mbd import fixpt
    from mbd.simulate import result_from_logs
    p = runner.probe.program
    n = runner.probe.n_ticks(t_end)
    log = np.empty((len(p.signals), n + 1))
    final = np.empty(max(1, len(p.states)))
    ffi = runner.unit.ffi
    runner.unit.run(n, ffi.from_buffer("double[]", log), ffi.from_buffer("double[]", final))
    stored = [row if s.var.type.is_float else row.astype(np.int64) for s, row in zip(p.signals, log)]
    finals = [v if s.type.is_float else int(v) for s, v in zip(p.states, final.tolist())]
    ref = result_from_logs(p, n, stored, finals, "sil-accelerated", runner.model.name)
    assert ref.final_states == {f"{s.origin}/{s.name}": fixpt.real(v, s.type) for s, v in zip(p.states, finals)}
    return ref


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def test_the_accelerated_result_is_result_from_logs_of_the_plain_log_to_the_bit(tmp_path):
    from codegen.ecu import ECU, ECUComponent
    from codegen.package import generate_ecu
    from codegen.profiles import HOST_X86_64

    gen = generate_ecu(ECU("tecu", HOST_X86_64.with_base_rate(0.01), (ECUComponent(_typed_component, 0.01),)),
                       tmp_path / "gen")
    runner = harness.prepare(_typed_loop(), "sil-accelerated", cache_dir=tmp_path / "cache",
                             placements={"tl/typed": harness.Placement(gen.path, "typed")})
    got = runner.run(2.0)
    ref = _the_result_from_the_plain_log(runner, 2.0)
    assert {n: str(t) for n, t in got.types.items()} == {n: str(t) for n, t in ref.types.items()}
    assert [str(got.types[n]) for n in ("y", "n", "b")] == ["sfix16_En12", "int16", "boolean"]
    assert got.names == ref.names and got.units == ref.units and got.final_states == ref.final_states
    assert _same_bits(got.time, ref.time)
    for name in ref.names:
        assert _same_bits(got.signals[name], ref.signals[name]), name
        assert _same_bits(got.stored[name], ref.stored[name]), name
    assert compare_bitexact(Simulator(_typed_loop(), mode="fixed").run(2.0), got).ok
    # the boolean is not constant, the int16 takes negative values: the test sees every branch
    assert set(got.stored["b"].tolist()) == {0, 1} and got.stored["n"].min() < 0


def test_the_accelerated_result_of_the_cruise_loop_is_result_from_logs_to_the_bit():
    sc = cc.SCENARIOS["hill_6deg"]
    runner = harness.prepare(sc.build(), "sil-accelerated", dt=sc.dt, ecus=ECUS)
    got, ref = runner.run(sc.t_end), _the_result_from_the_plain_log(runner, sc.t_end)
    assert _same_bits(got.time, ref.time) and got.final_states == ref.final_states
    for name in ref.names:
        assert _same_bits(got.signals[name], ref.signals[name]) and _same_bits(got.stored[name], ref.stored[name])


def test_the_accelerated_time_column_is_shared_and_read_only():
    sc = cc.SCENARIOS["set_speed_step"]
    runner = harness.prepare(sc.build(), "sil-accelerated", dt=sc.dt, ecus=ECUS)
    first, second, shorter = runner.run(10.0), runner.run(10.0), runner.run(5.0)
    assert second.time is first.time                  # computed once for 10,001 samples
    assert not first.time.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        first.time[0] = 1.0
    np.testing.assert_array_equal(shorter.time, np.arange(5001) / 1000.0)
    assert _same_bits(first.time, np.arange(10001) / 1000.0)
    # every signal's arrays are the run's own: the next run does not overwrite them
    v = first.signals["v"].copy()
    runner.run(10.0)
    assert _same_bits(first.signals["v"], v) and first.signals["v"] is not second.signals["v"]


def test_the_harness_records_fixed_point_diagnostics_instead_of_warning():
    """A harness run is a part of mbd sil and mbd verify, which print or report the diagnostics
    themselves: its simulators record them (here an inport fed 1000 into sfix16_En12, range
    [-8, 8)), and no Python warning escapes to name sil/harness.py."""
    import warnings

    from mbd.diagnostics import DiagnosticKind
    from support.block_harness import saturating_inport

    d = saturating_inport()          # an inport fed 1000 into sfix16_En12: it saturates every tick
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = harness.run(d, 1.0, "mil-fixed", dt=0.01)
    (sat,) = [x for x in got.diagnostics if x.kind == DiagnosticKind.SATURATION]
    assert sat.block_path == "m/c/u" and sat.count == 101 and sat.worst == 1000.0   # every tick of 0..1 s
