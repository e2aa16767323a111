"""The double-precision backend: a whole closed loop printed as one C unit, compiled, and run
against MIL. The C run must equal the Python backend bit for bit (same ops, same association,
same libm, no fused multiply-add), in both modes."""
from pathlib import Path

import cffi
import numpy as np
import pytest

from codegen.closedloop import print_closed_loop
from models import cruise_control as cc
from mbd.simulate import Simulator

from support.cbuild import load_extension

RUNTIME = Path(__file__).resolve().parents[2] / "codegen" / "runtime"
FLAGS = ["-std=c99", "-O2", "-fno-wrapv", "-ffp-contract=off", "-UNDEBUG"]

pytestmark = pytest.mark.sil  # every test compiles its loop


def build(program, tmp_path: Path):
    """Compile the program's closed loop with cffi into tmp_path; return (ffi, lib)."""
    src = print_closed_loop(program, "loop")
    (tmp_path / "mbd_target.h").write_text("#define MBD_ARITHMETIC_SHIFT 1\n#define MBD_USE_FLOAT 1\n")
    ffi = cffi.FFI()
    ffi.cdef("int64_t loop_run(int64_t n_ticks, double *log, double *final_states);")
    return load_extension(ffi, "loop", tmp_path, src, include_dirs=[str(tmp_path), str(RUNTIME)],
                          extra_compile_args=FLAGS, libraries=["m"])


@pytest.mark.parametrize("mode", ["float", "fixed"])
@pytest.mark.parametrize("scenario", ["hill_6deg", "set_speed_step"])
@pytest.mark.sil
def test_closed_loop_in_c_is_bit_identical_to_mil(tmp_path, mode, scenario):
    sc = cc.SCENARIOS[scenario]
    sim = Simulator(sc.build(), mode=mode, dt=sc.dt)
    t_end = 30.0
    ref = sim.run(t_end)
    ffi, lib = build(sim.program, tmp_path)
    n = sim.n_ticks(t_end)
    signals = sim.program.signals
    log = ffi.new("double[]", len(signals) * (n + 1))
    final = ffi.new("double[]", len(sim.program.states))
    assert lib.loop_run(n, log, final) == n
    got = np.frombuffer(ffi.buffer(log), dtype=np.float64).reshape(len(signals), n + 1)
    for i, sig in enumerate(signals):
        want = ref.stored[sig.name].astype(np.float64)
        bad = np.flatnonzero(got[i] != want)
        assert bad.size == 0, (f"{sig.name}: first divergence at t={ref.time[bad[0]]}: "
                               f"C {got[i][bad[0]]!r} vs MIL {want[bad[0]]!r}")
    states = list(ref.final_states.values())
    for st, c_value, real in zip(sim.program.states, np.frombuffer(ffi.buffer(final), dtype=np.float64), states):
        stored = c_value * (2.0 ** -st.type.frac if st.type.is_fixed else 1.0)
        assert stored == real, st


@pytest.mark.sil
def test_closed_loop_with_the_generated_ecu_code_is_bit_identical_to_mil_fixed(tmp_path):
    """Accelerated SIL: plant and scenario printed from the IR, the controller through the
    generated cruise_ctrl_step_10ms of generated_c/adas, all in one C run."""
    from codegen.package import generate_ecu
    from mbd.compiler import component_interface
    from models.ecus import ECUS

    gen = generate_ecu(ECUS["adas"], tmp_path / "gen")
    code = gen.components[0]
    sc = cc.SCENARIOS["hill_6deg"]
    model = sc.build()
    sim = Simulator(model, mode="fixed", dt=sc.dt)
    ref = sim.run(30.0)
    src = print_closed_loop(sim.program, "sil", components={model.find("cruise_ctrl").path: code})
    assert "cruise_ctrl_step_10ms(" in src and "/* cruise/cruise_ctrl/pi */" not in src
    (tmp_path / "mbd_target.h").write_text(
        "#ifndef MBD_TARGET_H\n#define MBD_TARGET_H\n#define MBD_ARITHMETIC_SHIFT 1\n#define MBD_USE_FLOAT 1\n#endif\n")
    ffi = cffi.FFI()
    ffi.cdef("int64_t sil_run(int64_t n_ticks, double *log, double *final_states);")
    ffi, lib = load_extension(ffi, "sil", tmp_path, src, sources=[str(gen.path / "cruise_ctrl.c")],
                              include_dirs=[str(gen.path)], extra_compile_args=FLAGS + ["-DMBD_HOST_BUILD"],
                              libraries=["m"])
    n = sim.n_ticks(30.0)
    signals = sim.program.signals
    log = ffi.new("double[]", len(signals) * (n + 1))
    final = ffi.new("double[]", len(sim.program.states))
    lib.sil_run(n, log, final)
    got = np.frombuffer(ffi.buffer(log), dtype=np.float64).reshape(len(signals), n + 1)
    for i, sig in enumerate(signals):
        np.testing.assert_array_equal(got[i], ref.stored[sig.name].astype(np.float64), err_msg=sig.name)
    assert component_interface(model.find("cruise_ctrl")).outports[0].type.name == "sfix16_En14"


def _delay_line_model():
    """A counter c (a UnitDelay fed back through +1) at 30 ms offset 10 ms into a Delay of 3,
    and a 20 ms UnitDelay sampling an integrator of 1 (x = t): the state commits of the delay
    line must take effect together (x2 := old x1, x3 := old x2), the sampler commits a
    continuous state."""
    from mbd.blocks import Constant, Delay, Integrator, Sum, UnitDelay
    from mbd.diagram import Diagram

    m = Diagram("dl")
    x = m.add(Integrator(0.0), "x")
    m.connect(m.add(Constant(1.0), "one"), x)
    sampler = m.add(UnitDelay(0.0, sample_time=0.02), "sampler")
    m.connect(x, sampler)
    c = m.add(UnitDelay(0, dtype="int16", sample_time=(0.03, 0.01)), "c")
    inc = m.add(Sum("++", dtype="int16"), "inc")
    m.connect(c, inc.inp.u1)
    m.connect(m.add(Constant(1, "int16"), "step"), inc.inp.u2)
    m.connect(inc, c)
    d = m.add(Delay(3, dtype="int16"), "d")
    m.connect(c, d)
    m.log(c.out.y, name="c")
    m.log(d.out.y, name="d")
    m.log(sampler.out.y, name="sampled")
    return m


def test_state_writes_take_effect_together_in_the_c_loop(tmp_path):
    sim = Simulator(_delay_line_model(), mode="fixed", dt=0.01)
    n = 40
    ref = sim.run(n * 0.01)
    ffi, lib = build(sim.program, tmp_path)
    signals = sim.program.signals
    log = ffi.new("double[]", len(signals) * (n + 1))
    final = ffi.new("double[]", len(sim.program.states))
    assert lib.loop_run(n, log, final) == n
    got = dict(zip([s.name for s in signals],
                   np.frombuffer(ffi.buffer(log), dtype=np.float64).reshape(len(signals), n + 1)))
    # by hand: the 30 ms rate hits at ticks 1, 4, 7, ...; at its j-th hit c = j and the delay
    # shows c three hits ago (its initial 0 before); both read 0 before the first hit
    hits = [(k - 1) // 3 if k >= 1 else None for k in range(n + 1)]
    want_c = [0 if j is None else j for j in hits]
    want_d = [0 if j is None else max(j - 3, 0) for j in hits]
    assert list(got["c"]) == want_c and list(ref.stored["c"]) == want_c
    assert list(got["d"]) == want_d and list(ref.stored["d"]) == want_d
    # the sampler shows x = t of its previous 20 ms hit (0 before its second hit)
    want_s = [0.02 * (k // 2 - 1) if k >= 2 else 0.0 for k in range(n + 1)]
    np.testing.assert_allclose(got["sampled"], want_s, rtol=0, atol=1e-12)
    assert np.array_equal(got["sampled"], ref.stored["sampled"])
