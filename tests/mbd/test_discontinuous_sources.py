"""Discontinuous sources act at major time steps (docs/simulation.md, "Discontinuous sources").

A Step or a Pulse reads the tick's time ``t_k`` in every stage of the solver step from ``t_k`` to
``t_(k+1)``: its output holds over the step and a jump at a tick takes effect from that tick on.
Before, RK4's last stage of the step *before* the jump (at ``t_(k+1)``) already saw it, which made
the jump act ``h/6`` early: an O(h) error where RK4 is O(h^4).

References are the exact solutions of ``y = 2/(0.1 s + 1) u`` for piecewise-constant ``u``
(``y -> 2u + (y0 - 2u) exp(-dt/0.1)`` on each constant piece), and the C closed loop
(``codegen.closedloop``) must be bit-identical to MIL."""
from __future__ import annotations

import math
from pathlib import Path

import cffi
import numpy as np
import pytest

from mbd.blocks import Pulse, Ramp, Sine, Step, Sum, TransferFunction
from mbd.compiler import compile_model
from mbd.diagram import Diagram
from mbd.ir import reads_major_time
from mbd.simulate import Simulator, simulate
from support.cbuild import load_extension

TAU, GAIN = 0.1, 2.0


def _lag(source, name: str = "lag") -> Diagram:
    d = Diagram(name)
    src = d.add(source, "src")
    g = d.add(TransferFunction([GAIN], [TAU, 1.0]), "g")
    d.connect(src, g)
    d.log(g.out.y, name="y")
    d.log(src.out.y, name="u")
    return d


def _exact_piecewise(pieces: list[tuple[float, float]], t_end: float) -> float:
    """y(t_end) of 2/(0.1 s + 1) from y(0) = 0 for u = value on [start, next start)."""
    y = 0.0
    for i, (start, value) in enumerate(pieces):
        stop = pieces[i + 1][0] if i + 1 < len(pieces) else t_end
        stop = min(stop, t_end)
        if stop <= start:
            continue
        y = GAIN * value + (y - GAIN * value) * math.exp(-(stop - start) / TAU)
    return y


def _order(hs: list[float], errors: list[float]) -> list[float]:
    return [math.log(errors[i] / errors[i + 1]) / math.log(hs[i] / hs[i + 1]) for i in range(len(hs) - 1)]


HS = [4e-3, 2e-3, 1e-3, 5e-4]


def test_rk4_is_fourth_order_with_a_step_exactly_on_a_tick():
    t_end = 1.0
    exact = GAIN * (1.0 - math.exp(-(t_end - 0.5) / TAU))
    errors = [abs(simulate(_lag(Step(time=0.5)), t_end, dt=h)["y"][-1] - exact) for h in HS]
    orders = _order(HS, errors)
    assert min(orders) > 3.5, (errors, orders)
    # along the whole trajectory too: the early jump made it h/6 * dy/dt = 3.3e-3 just after 0.5 s
    r = simulate(_lag(Step(time=0.5)), t_end, dt=1e-3)
    t = r.time
    want = np.where(t >= 0.5, GAIN * (1.0 - np.exp(-(t - 0.5) / TAU)), 0.0)
    assert np.max(np.abs(r["y"] - want)) < 1e-8


def test_rk4_is_fourth_order_with_pulse_edges_on_ticks():
    # on during [0.1 + 0.2 n, 0.2 + 0.2 n), amplitude 1.5, from t = 0.1
    t_end = 1.0
    pieces = [(0.0, 0.0)] + [(round(0.1 + 0.1 * j, 10), 1.5 if j % 2 == 0 else 0.0) for j in range(9)]
    exact = _exact_piecewise(pieces, t_end)
    src = lambda: Pulse(amplitude=1.5, period=0.2, width=0.5, delay=0.1)  # noqa: E731
    errors = [abs(simulate(_lag(src()), t_end, dt=h)["y"][-1] - exact) for h in HS]
    orders = _order(HS, errors)
    assert min(orders) > 3.5, (errors, orders)


def test_a_step_between_ticks_acts_from_the_first_tick_after_it():
    # Step at 0.5005 s on a 1 ms tick: u is 0 over the whole step [0.500, 0.501) (held), 1 from
    # the tick 0.501 on; so y is the exact response to a step at 0.501, to RK4's O(h^4).
    h, t_end = 1e-3, 1.0
    r = simulate(_lag(Step(time=0.5005)), t_end, dt=h)
    k = np.arange(len(r.time))
    np.testing.assert_array_equal(r["u"], (k >= 501).astype(float))
    exact = GAIN * (1.0 - math.exp(-(t_end - 0.501) / TAU))
    assert abs(r["y"][-1] - exact) < 1e-9


def test_scipy_solver_holds_a_step_over_the_solver_step():
    t_end = 1.0
    r = simulate(_lag(Step(time=0.5)), t_end, dt=1e-3, solver="scipy", rtol=1e-11, atol=1e-13)
    t = r.time
    exact = np.where(t >= 0.5, GAIN * (1.0 - np.exp(-(t - 0.5) / TAU)), 0.0)
    np.testing.assert_allclose(r["y"], exact, rtol=0, atol=1e-10)


def test_continuous_sources_keep_reading_the_stage_time():
    # a ramp and a sine are continuous: they read the stage time and stay fourth order
    d = Diagram("m")
    s = d.add(Step(time=0.5), "step")
    p = d.add(Pulse(period=0.2), "pulse")
    r = d.add(Ramp(slope=1.0), "ramp")
    w = d.add(Sine(frequency_hz=2.0), "sine")
    total = d.add(Sum("++++"), "sum")
    for i, b in enumerate((s, p, r, w)):
        d.connect(b, total.inp[f"u{i + 1}"])
    d.log(total.out.y, name="y")
    prog = compile_model(d)
    major = {c.path: [reads_major_time(op) for op in c.output_ops if op.kind == "time"] for c in prog.blocks}
    assert major["m/step"] == [True] and major["m/pulse"] == [True]
    assert major["m/ramp"] == [False] and major["m/sine"] == [False]
    # u = t for t >= 0: y(T) = 2 (T - tau + tau e^{-T/tau})
    t_end = 0.5
    exact = GAIN * (t_end - TAU + TAU * math.exp(-t_end / TAU))
    errors = [abs(simulate(_lag(Ramp(slope=1.0)), t_end, dt=h)["y"][-1] - exact) for h in HS]
    assert min(_order(HS, errors)) > 3.5, errors


def _closed_loop_run(program, tmp_path: Path) -> tuple[np.ndarray, np.ndarray]:
    from codegen.closedloop import print_closed_loop

    runtime = Path(__file__).resolve().parents[2] / "codegen" / "runtime"
    (tmp_path / "mbd_target.h").write_text("#define MBD_ARITHMETIC_SHIFT 1\n#define MBD_USE_FLOAT 1\n")
    ffi = cffi.FFI()
    ffi.cdef("int64_t loop_run(int64_t n_ticks, double *log, double *final_states);")
    ffi, lib = load_extension(ffi, "loop", tmp_path, print_closed_loop(program, "loop"),
                                     include_dirs=[str(tmp_path), str(runtime)],
                                     extra_compile_args=["-std=c99", "-O2", "-ffp-contract=off"],
                                     libraries=["m"])
    return ffi, lib


@pytest.mark.parametrize("source", ["step", "pulse"])
@pytest.mark.sil
def test_closed_loop_c_holds_the_source_over_the_step_bit_identical_to_mil(tmp_path, source):
    d = Diagram("m")
    src = d.add(Step(time=0.5) if source == "step" else Pulse(amplitude=1.5, period=0.2, delay=0.1), "src")
    sine = d.add(Sine(amplitude=0.1, frequency_hz=3.0), "sine")
    total = d.add(Sum("++"), "sum")
    d.connect(src, total.inp.u1)
    d.connect(sine, total.inp.u2)
    g = d.add(TransferFunction([GAIN], [TAU, 1.0]), "g")
    d.connect(total, g)
    d.log(g.out.y, name="y")
    sim = Simulator(d, dt=1e-3)
    t_end = 1.0
    ref = sim.run(t_end)
    ffi, lib = _closed_loop_run(sim.program, tmp_path)
    n = sim.n_ticks(t_end)
    log = ffi.new("double[]", n + 1)
    final = ffi.new("double[]", len(sim.program.states))
    assert lib.loop_run(n, log, final) == n
    got = np.frombuffer(ffi.buffer(log), dtype=np.float64)
    np.testing.assert_array_equal(got, ref["y"])
    if source == "step":     # and it is the fourth-order answer, not the one with the early jump
        sine_part = simulate(_lag(Sine(amplitude=0.1, frequency_hz=3.0)), t_end, dt=1e-3)["y"][-1]
        assert abs(got[-1] - sine_part - GAIN * (1.0 - math.exp(-(t_end - 0.5) / TAU))) < 1e-9
