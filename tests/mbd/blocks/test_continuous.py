"""Continuous blocks against python-control and closed forms.

Solvers (chosen so the stated bounds are honestly met):

* linear blocks with slow dynamics (poles of magnitude <= ~1.5 rad/s) use the default fixed-step
  RK4 at ``dt = 1e-3`` s: its global error is ~ T * h^4 * |lambda|^5 / 120, far below 1e-12 over
  a few seconds; the input is a constant applied from t = 0 (which ``forced_response``'s
  piecewise-linear input interpolation represents exactly);
* the Padé transport delay (poles of magnitude ~ 2*order/delay) uses ``solver="scipy"`` with
  ``method="DOP853"``, ``rtol=1e-13``, ``atol=1e-15``, stopping at every base tick (1e-3 s);
* the limited integrator is compared with its closed form within one RK4 step's increment,
  which is what its docstring promises.
"""
import control
import numpy as np
import pytest

from mbd.blocks import Constant, Integrator, StateSpace, Step, Sum, TransferFunction, TransportDelay
from mbd.compiler import compile_model
from mbd.diagram import Component, Diagram
from mbd.errors import ParameterError, SampleTimeError
from mbd.simulate import simulate

DT = 1e-3


def _driven(block, value, t_end, **sim):
    d = Diagram("m")
    src = d.add(Constant(value), "src")
    blk = d.add(block, "blk")
    d.connect(src, blk)
    d.log(blk.out.y, name="y")
    return simulate(d, t_end, **sim)


def _forced(sys, t, u, **kw):
    return control.forced_response(sys, t, u, **kw).outputs


# ===================================================================== transfer function
def test_transfer_function_step_response_matches_forced_response():
    G = control.tf([0.5, 1.0], [1.0, 0.8, 1.0])          # strictly proper: no feedthrough
    blk = TransferFunction(G)
    assert blk.direct_feedthrough() == set()
    r = _driven(blk, 1.0, 5.0, dt=DT)
    ref = _forced(G, r.time, np.ones_like(r.time))
    np.testing.assert_allclose(r["y"], ref, rtol=0, atol=1e-12)


def test_biproper_transfer_function_feeds_through_and_matches_forced_response():
    num, den = [2.0, 1.0, 0.5], [4.0, 2.0, 2.0]          # b0 != 0 once den is monic
    G = control.tf(num, den)
    blk = TransferFunction(num, den)
    assert blk.direct_feedthrough() == {"u"}
    r = _driven(blk, -0.7, 4.0, dt=DT)
    ref = _forced(G, r.time, np.full_like(r.time, -0.7))
    np.testing.assert_allclose(r["y"], ref, rtol=0, atol=1e-12)


def test_transfer_function_in_a_feedback_loop_matches_the_closed_loop():
    # r -> (+/-) -> G -> y, y fed back: no algebraic loop, since G is strictly proper.
    G = control.tf([1.0], [1.0, 1.0, 0.0])              # 1 / (s (s + 1))
    d = Diagram("m")
    e = d.add(Sum("+-"), "e")
    g = d.add(TransferFunction(G), "g")
    d.connect(d.add(Constant(1.0), "r"), e.inp.u1)
    d.connect(e, g)
    d.connect(g, e.inp.u2)
    d.log(g.out.y, name="y")
    r = simulate(d, 6.0, dt=DT)
    ref = _forced(control.feedback(G, 1), r.time, np.ones_like(r.time))
    np.testing.assert_allclose(r["y"], ref, rtol=0, atol=1e-12)


# ===================================================================== state space
def test_mimo_state_space_with_feedthrough_matches_forced_response():
    A = [[-0.5, 1.0, 0.0], [-1.0, -0.5, 0.2], [0.0, 0.0, -0.3]]
    B = [[1.0, 0.0], [0.0, 0.5], [0.2, -1.0]]
    C = [[1.0, 0.0, 0.5], [0.0, 1.0, 0.0]]
    D = [[0.0, 0.0], [0.3, 0.0]]                         # only u1 feeds through (to y2)
    x0 = [0.2, -0.1, 0.4]
    sys = control.ss(A, B, C, D)
    blk = StateSpace(sys, x0=x0)
    assert [p.name for p in blk.inputs] == ["u1", "u2"] and [p.name for p in blk.outputs] == ["y1", "y2"]
    assert blk.direct_feedthrough() == {"u1"}
    d = Diagram("m")
    d.add(blk, "ss")
    d.connect(d.add(Constant(1.0), "c1"), blk.inp.u1)
    d.connect(d.add(Constant(-0.5), "c2"), blk.inp.u2)
    d.log(blk.out.y1, name="y1")
    d.log(blk.out.y2, name="y2")
    r = simulate(d, 4.0, dt=DT)
    u = np.vstack([np.ones_like(r.time), np.full_like(r.time, -0.5)])
    ref = _forced(sys, r.time, u, initial_state=x0)
    np.testing.assert_allclose(r["y1"], ref[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["y2"], ref[1], rtol=0, atol=1e-12)
    assert len(compile_model(d).continuous_states) == 3   # one continuous state per order


def test_state_space_matrices_are_realized_as_given():
    # dx/dt = -0.4 x + 2 u, y = 0.5 x + u, x(0) = 1: closed form y = 0.5 (5u + (1 - 5u) e^-0.4t) + u
    r = _driven(StateSpace([[-0.4]], [[2.0]], [[0.5]], [[1.0]], x0=1.0), 0.3, 3.0, dt=DT)
    u = 0.3
    expected = 0.5 * (5 * u + (1 - 5 * u) * np.exp(-0.4 * r.time)) + u
    np.testing.assert_allclose(r["y"], expected, rtol=0, atol=1e-12)


# ===================================================================== transport delay
@pytest.mark.parametrize("delay, order", [(1.0, 5), (0.4, 3)])
def test_transport_delay_is_the_pade_approximant(delay, order):
    P = control.tf(*control.pade(delay, order))
    blk = TransportDelay(delay, order)
    assert blk.sys.n == order and blk.direct_feedthrough() == {"u"}
    r = _driven(blk, 1.0, 2.0, solver="scipy", method="DOP853", rtol=1e-13, atol=1e-15)
    ref = _forced(P, r.time, np.ones_like(r.time))
    np.testing.assert_allclose(r["y"], ref, rtol=0, atol=1e-12)
    assert r["y"][0] == pytest.approx((-1.0) ** order)     # not a buffer: it jumps at once
    assert r["y"][-1] == pytest.approx(1.0, abs=1e-3)       # ... and settles on the delayed step


def test_transport_delay_frequency_response_is_all_pass_with_the_documented_phase_accuracy():
    blk = TransportDelay(0.5, 5)
    S = blk.sys
    for wt in (0.5, 2.0, 4.0, 6.0):
        w = wt / 0.5
        h = (S.C @ np.linalg.solve(1j * w * np.eye(S.n) - S.A, S.B) + S.D)[0, 0]
        assert abs(h) == pytest.approx(1.0, abs=1e-9)
        phase_err = np.degrees(abs(np.angle(h * np.exp(1j * wt))))
        assert phase_err < 1.0                              # the docstring: < 1 degree up to 6


def test_zero_transport_delay_is_the_identity():
    blk = TransportDelay(0.0)
    assert blk.sys.n == 0
    r = _driven(blk, 0.25, 0.01, dt=DT)
    np.testing.assert_array_equal(r["y"], 0.25)


# ===================================================================== integrator with limits
def test_integrator_without_limits_is_unchanged():
    r = _driven(Integrator(0.5), 2.0, 1.0, dt=DT)
    np.testing.assert_allclose(r["y"], 0.5 + 2.0 * r.time, rtol=0, atol=1e-12)


def test_limited_integrator_stops_at_the_limit_and_leaves_it_when_the_input_reverses():
    # u = +1 until t = 1, then -2; limits [-0.2, 0.5]. Closed form: y = min(t, 0.5) until 1,
    # then y = max(0.5 - 2 (t - 1), -0.2). Within one RK4 step's increment (2 * h) of it.
    d = Diagram("m")
    it = d.add(Integrator(0.0, lower=-0.2, upper=0.5), "it")
    d.connect(d.add(Step(time=1.0, initial=1.0, final=-2.0), "u"), it)
    d.log(it.out.y, name="y")
    r = simulate(d, 2.0, dt=DT)
    t = r.time
    expected = np.where(t < 1.0, np.minimum(t, 0.5), np.maximum(0.5 - 2.0 * (t - 1.0), -0.2))
    np.testing.assert_allclose(r["y"], expected, rtol=0, atol=2 * 2.0 * DT)
    assert r["y"].max() <= 0.5 and r["y"].min() >= -0.2     # the output never leaves the limits
    # no windup: 0.5 s of pushing against the limit does not delay the descent by 0.5 s
    assert r["y"][t.searchsorted(1.1)] < 0.5 - 0.15


# ===================================================================== validation
@pytest.mark.parametrize("make, message", [
    (lambda: TransferFunction(control.tf([1.0], [1.0, 0.5], 0.1)), "discrete \\(dt=0.1\\)"),
    (lambda: TransferFunction(control.tf([1.0], [1.0, 0.5], True)), "discrete"),
    (lambda: TransferFunction([1.0, 0.0, 0.0], [1.0, 1.0]), "improper"),
    (lambda: TransferFunction(control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])), "expected a control.TransferFunction"),
    (lambda: StateSpace(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1)), "discrete"),
    (lambda: StateSpace([[-1.0, 0.0]], [[1.0]], [[1.0]]), "A must be square"),
    (lambda: StateSpace([[-1.0]], [[1.0]], [[1.0, 2.0]]), "C has shape"),
    (lambda: TransportDelay(-0.1), "delay must be finite and >= 0"),
    (lambda: TransportDelay(0.1, order=0), "order must be an integer"),
    (lambda: Integrator(0.0, lower=1.0, upper=0.0), "needs lower < upper"),
    (lambda: Integrator(2.0, upper=1.0), "initial = 2.0 lies outside"),
])
def test_parameters_are_validated_naming_the_block_path(make, message):
    d = Diagram("m")
    plant = d.add(Diagram("plant"))
    blk = plant.add(make(), "blk")
    i, o = plant.inport("u"), plant.outport("y")
    plant.connect(i, blk, o)
    d.connect(d.add(Constant(1.0), "c"), plant.inp.u)
    with pytest.raises(ParameterError, match=rf"^m/plant/blk: .*{message}"):
        compile_model(d)


def test_continuous_blocks_are_refused_inside_components():
    d = Diagram("m")
    c = d.add(Component("ctrl", 0.01))
    i, o = c.inport("u", "double"), c.outport("y", "double")
    tf = c.add(TransferFunction([1.0], [1.0, 1.0]), "tf")
    c.connect(i, tf, o)
    d.connect(d.add(Constant(1.0), "r"), c.inp.u)
    with pytest.raises(SampleTimeError, match="m/ctrl/tf"):
        compile_model(d)
