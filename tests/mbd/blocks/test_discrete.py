"""Discrete blocks against independent references: closed-form sums, hand-written recurrences of
the documented equations (float, and stored-integer ones for fixed point), and
``control.forced_response`` of the discrete systems (1e-12, absolute, on responses of order 1).

Every model here is purely discrete (or samples a continuous source), so the simulator only
executes the discrete recurrences; no solver is involved."""
from fractions import Fraction

import control
import numpy as np
import pytest

from mbd.blocks import (Constant, Delay, DiscreteIntegrator, DiscretePID, DiscreteStateSpace,
                        DiscreteTransferFunction, Integrator, RateTransition, Step, Sum, UnitDelay,
                        ZeroOrderHold)
from mbd.compiler import compile_model
from mbd.diagram import Component, Diagram
from mbd.errors import ParameterError, SampleTimeError
from mbd.simulate import simulate


# ===================================================================== helpers
def _counter(d, name, period):
    """A discrete counter at ``period``: output ``j + 1`` at its j-th sample hit (built from
    Sum and UnitDelay only)."""
    one = d.add(Constant(1.0), f"{name}_one")
    s = d.add(Sum("++", sample_time=period), name)
    z = d.add(UnitDelay(0.0, sample_time=period), f"{name}_z")
    d.connect(one, s.inp.u1)
    d.connect(z, s.inp.u2)
    d.connect(s, z)
    return s


def _driven(block, source, t_end, name="m", **sim):
    d = Diagram(name)
    src = d.add(source, "src")
    blk = d.add(block, "blk")
    d.connect(src, blk)
    d.log(blk.out.y, name="y")
    return simulate(d, t_end, **sim)


def _nearest(x: Fraction) -> int:
    """Round to nearest, ties toward +inf (the rounding of parameter quantization)."""
    return int((x + Fraction(1, 2)).__floor__())


def _best_frac(value: float, word: int = 16) -> int:
    """The largest fraction length whose ``word``-bit type (unsigned for value >= 0) holds
    ``value`` rounded to nearest (docs/fixed-point.md: best-precision parameter type)."""
    signed = value < 0
    hi = (1 << (word - 1)) - 1 if signed else (1 << word) - 1
    lo = -(1 << (word - 1)) if signed else 0
    f = 40
    while not lo <= _nearest(Fraction(value) * 2**f) <= hi:
        f -= 1
    return f


def _sat(q: int, word: int) -> int:
    lo, hi = -(1 << (word - 1)), (1 << (word - 1)) - 1
    return max(lo, min(hi, q))


# ===================================================================== delays
def test_delay_n_outputs_the_input_n_samples_earlier():
    d = Diagram("m")
    cnt = _counter(d, "cnt", 0.01)                       # u[k] = k + 1
    dl = d.add(Delay(3, initial=-1.0, sample_time=0.01), "dl")
    d.connect(cnt, dl)
    d.log(dl.out.y, name="y")
    r = simulate(d, 0.2)
    k = np.arange(21)
    np.testing.assert_array_equal(r["y"], np.where(k >= 3, k - 2, -1.0))
    assert sum(s.kind == "discrete" and s.origin == "m/dl" for s in compile_model(d).states) == 3


def test_delay_of_one_equals_unit_delay():
    d = Diagram("m")
    cnt = _counter(d, "cnt", 0.1)
    a = d.add(Delay(1, initial=4.0, sample_time=0.1), "a")
    b = d.add(UnitDelay(4.0, sample_time=0.1), "b")
    d.connect(cnt, a)
    d.connect(cnt, b)
    d.log(a.out.y, name="a")
    d.log(b.out.y, name="b")
    r = simulate(d, 1.0)
    np.testing.assert_array_equal(r["a"], r["b"])
    np.testing.assert_array_equal(r["a"], [4.0] + list(range(1, 11)))


@pytest.mark.parametrize("n", [0, -2, 1.5, True])
def test_delay_length_is_validated_naming_the_block_path(n):
    d = Diagram("m")
    sub = d.add(Diagram("sub"))
    dl = sub.add(Delay(n, sample_time=0.1), "dl")
    i, o = sub.inport("u"), sub.outport("y")
    sub.connect(i, dl, o)
    d.connect(d.add(Constant(1.0), "c"), sub.inp.u)
    with pytest.raises(ParameterError, match=r"m/sub/dl: Delay length n must be an integer >= 1"):
        compile_model(d)


@pytest.mark.parametrize("make", [lambda: Delay(2), lambda: UnitDelay(),
                                  lambda: DiscreteTransferFunction([1.0], [1.0, -0.5])])
def test_discrete_states_inheriting_a_continuous_rate_are_an_error(make):
    # Outside a component an inherited block takes its input's rate; from a continuous source
    # that is continuous, where a discrete update would never run.
    d = Diagram("m")
    blk = d.add(make(), "blk")
    d.connect(d.add(Step(time=0.1), "st"), blk)
    # the compiler's one check for every block with discrete states
    with pytest.raises(SampleTimeError, match=r"^m/blk: has discrete states but resolves to a continuous"):
        compile_model(d)


# ===================================================================== integrator
def test_forward_euler_is_the_closed_form_left_sum():
    # u[k] = k + 1, K = 0.5, Ts = 0.1: y[k] = x0 + K*Ts * sum_{i<k} (i + 1) = x0 + 0.05 k(k+1)/2
    d = Diagram("m")
    cnt = _counter(d, "cnt", 0.1)
    it = d.add(DiscreteIntegrator(0.5, "forward", initial=2.0, sample_time=0.1), "it")
    d.connect(cnt, it)
    d.log(it.out.y, name="y")
    r = simulate(d, 3.0)
    k = np.arange(31)
    np.testing.assert_allclose(r["y"], 2.0 + 0.05 * k * (k + 1) / 2, rtol=0, atol=1e-12)
    assert it.direct_feedthrough() == set()


def test_backward_euler_is_the_closed_form_right_sum():
    # y[k] = x0 + K*Ts * sum_{i<=k} (i + 1) = x0 + 0.05 (k+1)(k+2)/2: the first output already
    # contains K*Ts*u[0] (x[-1] = initial).
    d = Diagram("m")
    cnt = _counter(d, "cnt", 0.1)
    it = d.add(DiscreteIntegrator(0.5, "backward", initial=2.0, sample_time=0.1), "it")
    d.connect(cnt, it)
    d.log(it.out.y, name="y")
    r = simulate(d, 3.0)
    k = np.arange(31)
    np.testing.assert_allclose(r["y"], 2.0 + 0.05 * (k + 1) * (k + 2) / 2, rtol=0, atol=1e-12)
    assert it.direct_feedthrough() == {"u"}


@pytest.mark.parametrize("method, num", [("forward", [0.25]), ("backward", [0.25, 0.0])])
def test_integrators_match_forced_response_of_their_transfer_functions(method, num):
    # forward: K Ts / (z - 1); backward: K Ts z / (z - 1), with K = 2.5, Ts = 0.1
    G = control.tf(num, [1.0, -1.0], 0.1)
    r = _driven(DiscreteIntegrator(2.5, method, sample_time=0.1),
                Step(time=0.3, initial=-0.4, final=0.6), 4.0)
    u = np.where(r.time >= 0.3, 0.6, -0.4)
    ref = control.forced_response(G, r.time, u).outputs
    np.testing.assert_allclose(r["y"], ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("method", ["forward", "backward"])
def test_integrator_limits_clamp_the_state_so_it_leaves_the_limit_at_once(method):
    # u = +1 until t = 1, then -1; K = 1, Ts = 0.1; state clamped to [-0.3, 0.4].
    lo, hi, c = -0.3, 0.4, 0.1
    r = _driven(DiscreteIntegrator(1.0, method, lower=lo, upper=hi, sample_time=0.1),
                Step(time=1.0, initial=1.0, final=-1.0), 2.5)
    u = np.where(r.time >= 1.0, -1.0, 1.0)
    x, ref = 0.0, []
    for uk in u:
        nxt = min(max(x + c * uk, lo), hi)
        ref.append(x if method == "forward" else nxt)
        x = nxt
    np.testing.assert_allclose(r["y"], ref, rtol=0, atol=1e-12)
    k_rev = 10 if method == "backward" else 11
    assert r["y"][k_rev - 1] == pytest.approx(hi)             # sat at the upper limit ...
    assert r["y"][k_rev] == pytest.approx(hi - c)             # ... and leaves it the first step after
    assert r["y"].min() == pytest.approx(lo) and r["y"].max() == pytest.approx(hi)


def test_integrator_in_a_fixed_point_component_is_bit_true():
    # Component at 0.01 s, sfix16_En8 interface and state, K = 3: K*Ts = 0.03 is one parameter,
    # quantized to nearest in its 16-bit best-precision type; inc = floor(c_q * u_q * 2^-f_c);
    # x = sat(x + inc), clamped to upper = 0.5 -> 128 stored.
    m = Diagram("m")
    c = m.add(Component("c", 0.01))
    ui, yo = c.inport("u", "sfix16_En8"), c.outport("y", "sfix16_En8")
    it = c.add(DiscreteIntegrator(3.0, upper=0.5, lower=-0.75), "it")
    c.connect(ui, it, yo)
    m.connect(m.add(Step(time=0.1, initial=1.5, final=-0.7), "st"), c.inp.u)
    m.log(c.out.y, name="y")
    rx = simulate(m, 0.8, mode="fixed")
    rf = simulate(m, 0.8, mode="float")

    fc = _best_frac(0.03)
    cq = _nearest(Fraction(0.03) * 2**fc)
    assert (fc, cq) == (21, 62915)
    t = np.arange(81) / 100
    uq = [_nearest(Fraction(1.5 if tk < 0.1 else -0.7) * 256) for tk in t]   # the inport: nearest
    x, ref = 0, []
    for q in uq:
        ref.append(x)
        x = min(max(_sat(x + ((cq * q) >> fc), 16), -192), 128)
    np.testing.assert_array_equal(rx.stored["y"], ref)
    # float mode: ideal K*Ts = 0.03 in double
    xf, reff = 0.0, []
    for tk in t:
        reff.append(xf)
        xf = min(max(xf + 0.03 * (1.5 if tk < 0.1 else -0.7), -0.75), 0.5)
    np.testing.assert_allclose(rf["y"], reff, rtol=0, atol=1e-12)


def test_integrator_takes_ts_from_its_inputs_rate_outside_components():
    # Inherited sample time, driven by a 0.2 s zero-order hold: Ts = 0.2.
    d = Diagram("m")
    zoh = d.add(ZeroOrderHold(0.2), "zoh")
    it = d.add(DiscreteIntegrator(1.0), "it")
    d.connect(d.add(Constant(1.0), "c"), zoh, it)
    d.log(it.out.y, name="y")
    r = simulate(d, 1.0)
    np.testing.assert_allclose(r["y"], 0.2 * np.arange(6), rtol=0, atol=1e-12)


def test_tunable_integrator_gain_is_the_calibration_k_ts():
    m = Diagram("m")
    c = m.add(Component("c", 0.02))
    ui, yo = c.inport("u", "sfix16_En8"), c.outport("y", "sfix16_En8")
    it = c.add(DiscreteIntegrator(2.0, tunable=True), "it")
    c.connect(ui, it, yo)
    m.connect(m.add(Constant(1.0), "k"), c.inp.u)
    m.log(c.out.y, name="y")
    p = compile_model(m, "fixed")
    (cal,) = [q for q in p.params if q.origin == "m/c/it"]
    assert cal.name == "it/k_ts" and cal.value == pytest.approx(0.04)
    assert cal.stored == _nearest(Fraction(2.0 * 0.02) * 2**_best_frac(2.0 * 0.02))


@pytest.mark.parametrize("kwargs, message", [
    (dict(method="trapezoidal", sample_time=0.1), "method must be 'forward' or 'backward'"),
    (dict(lower=1.0, upper=0.0, sample_time=0.1), "needs lower < upper"),
    (dict(initial=2.0, upper=1.0, sample_time=0.1), "initial = 2.0 lies outside the limits"),
    (dict(rnd="banker", sample_time=0.1), "unknown rounding mode"),
    (dict(), "must run at one discrete rate"),   # inherited from a constant source
])
def test_integrator_parameters_are_validated_naming_the_block_path(kwargs, message):
    d = Diagram("m")
    it = d.add(DiscreteIntegrator(1.0, **kwargs), "it")
    d.connect(d.add(Constant(1.0), "c"), it)
    with pytest.raises(ParameterError, match=rf"^m/it: .*{message}"):
        compile_model(d)


# ===================================================================== transfer functions, state space
def _tf_response(block, G, t_end, step_time=0.3):
    r = _driven(block, Step(time=step_time, initial=0.2, final=1.0), t_end)
    u = np.where(r.time >= step_time, 1.0, 0.2)
    return r, control.forced_response(G, r.time, u).outputs


def test_transfer_function_in_z_matches_forced_response():
    num, den = [0.3, -0.1, 0.05], [1.0, -1.1, 0.58, -0.12]     # proper, feedthrough, 3 states
    G = control.tf(num, den, 0.05)
    r, ref = _tf_response(DiscreteTransferFunction(num, den, sample_time=0.05), G, 3.0)
    np.testing.assert_allclose(r["y"], ref, rtol=0, atol=1e-12)


def test_transfer_function_in_z_inverse_matches_the_same_system():
    # (0.4 + 0.2 z^-1) / (2 - 1.2 z^-1 + 0.4 z^-2) = (0.4 z^2 + 0.2 z) / (2 z^2 - 1.2 z + 0.4)
    G = control.tf([0.4, 0.2, 0.0], [2.0, -1.2, 0.4], 0.1)
    blk = DiscreteTransferFunction([0.4, 0.2], [2.0, -1.2, 0.4], variable="z^-1", sample_time=0.1)
    r, ref = _tf_response(blk, G, 4.0)
    np.testing.assert_allclose(r["y"], ref, rtol=0, atol=1e-12)
    assert blk.direct_feedthrough() == {"u"}
    np.testing.assert_allclose(blk.den, [1.0, -0.6, 0.2])


def test_control_transfer_function_brings_its_sample_time():
    G = control.tf([0.2], [1.0, -0.8], 0.05)                 # strictly proper: no feedthrough
    blk = DiscreteTransferFunction(G)
    assert blk.sample_time.period == 0.05 and blk.direct_feedthrough() == set()
    d = Diagram("m")
    d.add(UnitDelay(sample_time=0.01), "fast")                # a 10 ms rate: base tick 0.01 s
    d.connect(d.add(Constant(0.0), "z"), d.children["fast"])
    d.connect(d.add(Constant(1.0), "c"), d.add(blk, "tf"))
    d.log(blk.out.y, name="y")
    r = simulate(d, 1.0)
    slow_t = np.arange(21) * 0.05
    ref = control.forced_response(G, slow_t, np.ones(21)).outputs
    np.testing.assert_allclose(r["y"], np.repeat(ref, 5)[:101], rtol=0, atol=1e-12)  # held


def test_state_space_mimo_matches_forced_response_and_feeds_through_only_nonzero_d_columns():
    A = [[0.9, 0.2, 0.0], [-0.1, 0.7, 0.1], [0.0, 0.05, 0.5]]
    B = [[1.0, 0.0], [0.0, 0.5], [0.3, -0.2]]
    C = [[1.0, 0.0, 0.5], [0.0, -1.0, 0.2]]
    D = [[0.4, 0.0], [0.0, 0.0]]                               # only u1 feeds through
    x0 = [0.1, -0.2, 0.3]
    sys = control.ss(A, B, C, D, 0.1)
    blk = DiscreteStateSpace(A, B, C, D, x0, sample_time=0.1)
    assert [p.name for p in blk.inputs] == ["u1", "u2"] and [p.name for p in blk.outputs] == ["y1", "y2"]
    assert blk.direct_feedthrough() == {"u1"}
    d = Diagram("m")
    d.add(blk, "ss")
    d.connect(d.add(Step(time=0.5, initial=0.0, final=1.0), "s1"), blk.inp.u1)
    d.connect(d.add(Step(time=1.2, initial=0.3, final=-0.5), "s2"), blk.inp.u2)
    d.log(blk.out.y1, name="y1")
    d.log(blk.out.y2, name="y2")
    r = simulate(d, 4.0)
    u = np.vstack([np.where(r.time >= 0.5, 1.0, 0.0), np.where(r.time >= 1.2, -0.5, 0.3)])
    ref = control.forced_response(sys, r.time, u, initial_state=x0).outputs
    np.testing.assert_allclose(r["y1"], ref[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["y2"], ref[1], rtol=0, atol=1e-12)


def test_control_state_space_is_accepted():
    sys = control.ss([[0.5, 0.1], [0.0, 0.8]], [[1.0], [0.5]], [[1.0, 1.0]], [[0.0]], 0.1)
    r = _driven(DiscreteStateSpace(sys), Constant(1.0), 2.0)
    ref = control.forced_response(sys, r.time, np.ones_like(r.time)).outputs
    np.testing.assert_allclose(r["y"], ref, rtol=0, atol=1e-12)


def test_fixed_point_transfer_function_is_bit_true():
    # H = 0.25 / (z - 0.5): x[k+1] = 0.5 x[k] + u[k], y = 0.25 x, in a component with
    # sfix16_En8 input, sfix16_En10 state, sfix16_En8 output; coefficients in their 16-bit
    # best-precision types (0.5 -> ufix16_En16, 0.25 -> ufix16_En17: exact). Products are
    # converted to the accumulator (= state type) with floor.
    m = Diagram("m")
    c = m.add(Component("c", 0.1))
    ui, yo = c.inport("u", "sfix16_En8"), c.outport("y", "sfix16_En8")
    tf = c.add(DiscreteTransferFunction([0.25], [1.0, -0.5], dtype="sfix16_En8", state_type="sfix16_En10"), "tf")
    c.connect(ui, tf, yo)
    m.connect(m.add(Step(time=0.3, initial=1.7, final=-2.3), "st"), c.inp.u)
    m.log(c.out.y, name="y")
    r = simulate(m, 2.0, mode="fixed")
    t = np.arange(21) / 10
    uq = [_nearest(Fraction(1.7 if tk < 0.3 else -2.3) * 256) for tk in t]
    x, ref = 0, []
    for q in uq:
        # y: 0.25 x in En10 (floor: x >> 2), then En10 -> En8 (floor: >> 2)
        ref.append(((32768 * x) >> 17) >> 2)
        # x: 0.5 x -> En10 (floor), + u (En8 -> En10 exact: << 2), sat16
        x = _sat(((32768 * x) >> 16) + (q << 2), 16)
    np.testing.assert_array_equal(r.stored["y"], ref)


@pytest.mark.parametrize("make, message", [
    (lambda: DiscreteTransferFunction([1.0, 2.0, 3.0], [1.0, 0.5], sample_time=0.1), "improper"),
    (lambda: DiscreteTransferFunction([1.0], [0.0, 0.0], sample_time=0.1), "denominator is zero"),
    (lambda: DiscreteTransferFunction(control.tf([1.0], [1.0, 1.0]), sample_time=0.1), "continuous"),
    (lambda: DiscreteTransferFunction(control.tf([1.0], [1.0, 0.5], 0.2), sample_time=0.1), "dt=0.2"),
    (lambda: DiscreteStateSpace([[1.0, 0.0], [0.0, 1.0]], [[1.0]], [[1.0, 0.0]], sample_time=0.1), "B has shape"),
    (lambda: DiscreteStateSpace([[0.5]], [[1.0]], [[1.0]], [[0.0]], x0=[1, 2], sample_time=0.1), "x0 has 2 entries"),
    (lambda: DiscreteStateSpace(control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]), sample_time=0.1), "continuous"),
])
def test_linear_block_parameters_are_validated_naming_the_block_path(make, message):
    d = Diagram("m")
    blk = d.add(make(), "lin")
    d.connect(d.add(Constant(1.0), "c"), blk)
    with pytest.raises(ParameterError, match=rf"^m/lin: .*{message}"):
        compile_model(d)


# ===================================================================== PID
def _pid_loop(anti_windup, kb=0.0, lower=-1.3, upper=1.3, t_end=3.0):
    """Unit feedback of a DiscretePID (10 ms) around the plant 0.1/(z - 0.9), reference step
    0 -> 1.2 at t = 0.05 s."""
    d = Diagram("loop")
    r = d.add(Step(time=0.05, initial=0.0, final=1.2, sample_time=0.01), "r")
    e = d.add(Sum("+-", sample_time=0.01), "e")
    pid = d.add(DiscretePID(1.0, 20.0, 0.05, 20.0, lower=lower, upper=upper, anti_windup=anti_windup,
                            kb=kb, sample_time=0.01), "pid")
    plant = d.add(DiscreteTransferFunction([0.1], [1.0, -0.9], sample_time=0.01), "plant")
    d.connect(r, e.inp.u1)
    d.connect(plant, e.inp.u2)
    d.connect(e, pid, plant)
    d.log(pid.out.y, name="u")
    d.log(plant.out.y, name="y")
    return simulate(d, t_end)


def _pid_reference(n_steps, anti_windup, kb=0.0, lower=-1.3, upper=1.3):
    """The documented PID equations, and the plant x[k+1] = 0.9 x + u, y = 0.1 x, in numpy."""
    Ts, kp, ki, kd, N = 0.01, 1.0, 20.0, 0.05, 20.0
    ki_ts, kb_ts, n_ts = ki * Ts, kb * Ts, N * Ts
    xi = xf = xp = 0.0
    us, ys = [], []
    for k in range(n_steps):
        y = 0.1 * xp
        e = (1.2 if k * Ts >= 0.05 else 0.0) - y
        p = kp * e
        w = kd * e - xf
        v = (p + xi) + N * w
        vs = min(max(v, lower), upper)
        us.append(vs)
        ys.append(y)
        inc = ki_ts * e
        if anti_windup == "back_calculation":
            inc = inc + kb_ts * (vs - v)
        if anti_windup == "clamping" and ((v > upper and inc > 0) or (v < lower and inc < 0)):
            pass
        else:
            xi = xi + inc
        xf = xf + n_ts * w
        xp = 0.9 * xp + vs
    return np.array(us), np.array(ys)


@pytest.mark.parametrize("anti_windup, kb", [("none", 0.0), ("back_calculation", 20.0), ("clamping", 0.0)])
def test_pid_closed_loop_matches_the_documented_recurrence(anti_windup, kb):
    r = _pid_loop(anti_windup, kb)
    u, y = _pid_reference(len(r.time), anti_windup, kb)
    np.testing.assert_allclose(r["u"], u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["y"], y, rtol=0, atol=1e-12)
    assert r["u"].max() == pytest.approx(1.3)                 # the actuator does saturate


def test_pid_without_limits_is_linear_and_matches_forced_response():
    # Open loop, no limits: C(z) = kp + ki Ts/(z-1) + kd N / (1 + N Ts/(z-1))
    Ts, kp, ki, kd, N = 0.01, 1.5, 4.0, 0.2, 30.0
    z = control.tf([1.0, 0.0], [1.0], Ts)
    C = kp + ki * Ts / (z - 1) + kd * N / (1 + N * Ts / (z - 1))
    r = _driven(DiscretePID(kp, ki, kd, N, sample_time=Ts), Step(time=0.05, initial=0.0, final=0.5), 1.0)
    u = np.where(r.time >= 0.05, 0.5, 0.0)
    ref = control.forced_response(C, r.time, u).outputs
    np.testing.assert_allclose(r["y"], ref, rtol=0, atol=1e-12)


def test_pid_anti_windup_shortens_saturation_and_overshoot():
    base = _pid_loop("none")
    saturated = np.sum(base["u"] >= 1.3 - 1e-12)
    assert saturated > 50
    for aw, kb in (("back_calculation", 20.0), ("clamping", 0.0)):
        r = _pid_loop(aw, kb)
        assert r["y"].max() < base["y"].max() - 0.03            # less overshoot than with windup
        assert np.sum(r["u"] >= 1.3 - 1e-12) < saturated / 2    # leaves saturation much sooner


def test_fixed_point_pi_with_clamping_is_bit_true_and_exposes_calibrations():
    # sfix16_En8 error and output; acc/state default sfix32_En22 (two more integer bits);
    # kp = 1 -> ufix16_En16? (1 needs 65536 > 65535, so En15), ki*Ts = 0.01 -> ufix16_En22.
    m = Diagram("m")
    c = m.add(Component("c", 0.01))
    ei, yo = c.inport("e", "sfix16_En8"), c.outport("y", "sfix16_En8")
    pid = c.add(DiscretePID(kp=1.0, ki=1.0, lower=-2.0, upper=2.0, anti_windup="clamping",
                            dtype="sfix16_En8"), "pid")
    c.connect(ei, pid, yo)
    m.connect(m.add(Step(time=0.6, initial=1.5, final=-1.0), "st"), c.inp.e)
    m.log(c.out.y, name="y")
    r = simulate(m, 1.5, mode="fixed")

    prog = compile_model(m, "fixed")
    cals = {p.name: p for p in prog.params if p.origin == "m/c/pid"}
    assert set(cals) == {"pid/kp", "pid/ki_ts"}
    fkp, fki = _best_frac(1.0), _best_frac(0.01)
    kpq, kiq = _nearest(Fraction(1) * 2**fkp), _nearest(Fraction(0.01) * 2**fki)
    assert (fkp, fki) == (15, 22) and cals["pid/kp"].stored == kpq and cals["pid/ki_ts"].stored == kiq

    fa = 22                                                      # acc / state fraction length
    lo, hi = -2 * 2**fa, 2 * 2**fa
    t = np.arange(151) / 100
    xi, ref = 0, []
    for tk in t:
        e = _nearest(Fraction(1.5 if tk < 0.6 else -1.0) * 256)
        p = _sat((kpq * e) << (fa - fkp - 8), 32) if fa - fkp - 8 >= 0 else _sat((kpq * e) >> (fkp + 8 - fa), 32)
        v = _sat(p + xi, 32)
        vs = min(max(v, lo), hi)
        ref.append(_sat(vs >> (fa - 8), 16))
        inc = _sat((kiq * e) >> (fki + 8 - fa), 32)
        if not ((v > hi and inc > 0) or (v < lo and inc < 0)):
            xi = _sat(xi + inc, 32)
    np.testing.assert_array_equal(r.stored["y"], ref)
    assert max(ref) == 512                                      # saturated at 2.0 ...
    assert r["y"][60] < 2.0                                     # ... and out of it as soon as e reverses


@pytest.mark.parametrize("kwargs, message", [
    (dict(kd=0.1, n=250.0, sample_time=0.01), "0 < N\\*Ts < 2"),
    (dict(ki=1.0, anti_windup="back_calculation", lower=-1, upper=1, sample_time=0.01), "kb > 0"),
    (dict(anti_windup="integrator_reset", sample_time=0.01), "anti_windup must be"),
    (dict(lower=1.0, upper=-1.0, sample_time=0.01), "needs lower < upper"),
    (dict(kb=-1.0, sample_time=0.01), "kb must be >= 0"),
    (dict(), "must run at one discrete rate"),
])
def test_pid_parameters_are_validated_naming_the_block_path(kwargs, message):
    d = Diagram("m")
    pid = d.add(DiscretePID(**kwargs), "pid")
    d.connect(d.add(Constant(1.0), "c"), pid)
    with pytest.raises(ParameterError, match=rf"^m/pid: .*{message}"):
        compile_model(d)


# ===================================================================== zero-order hold, rate transition
def test_rate_transitions_between_10_ms_and_50_ms_sample_hold_and_delay():
    d = Diagram("m")
    fast = _counter(d, "fast", 0.01)           # fast[k] = k + 1
    slow = _counter(d, "slow", 0.05)           # slow[j] = j + 1, at t = 0.05 j
    f2s = d.add(RateTransition(0.05), "f2s")
    s2f = d.add(RateTransition(0.01), "s2f")
    s2f_d = d.add(RateTransition(0.01, delay=True, initial=-7.0), "s2f_d")
    d.connect(fast, f2s)
    d.connect(slow, s2f)
    d.connect(slow, s2f_d)
    for b in (f2s, s2f, s2f_d):
        d.log(b.out.y, name=b.name)
    r = simulate(d, 0.5)
    k = np.arange(51)
    np.testing.assert_array_equal(r["f2s"], 5 * (k // 5) + 1)     # sampled at slow hits, held
    # slow to fast: the fast side runs first at a common tick (rate-monotonic, as on the ECU) and
    # sees the slow value of the previous hit: 0 at k = 0, then j + 1 from tick 5j + 1 to 5j + 5
    np.testing.assert_array_equal(r["s2f"], (k + 4) // 5)
    np.testing.assert_array_equal(r["s2f_d"], np.where(k < 5, -7.0, k // 5))   # previous period
    assert s2f_d.direct_feedthrough() == set() and s2f.direct_feedthrough() == {"u"}


def test_without_a_rate_transition_the_rate_change_is_an_error():
    d = Diagram("m")
    fast = _counter(d, "fast", 0.01)
    z = d.add(UnitDelay(sample_time=0.05), "z")
    d.connect(fast, z)
    with pytest.raises(SampleTimeError, match="m/z"):
        compile_model(d)


def test_rate_transition_between_a_50_ms_and_a_10_ms_component_in_fixed_point():
    m = Diagram("m")
    slow = m.add(Component("slow", 0.05))
    so = slow.outport("y", "int16")
    one = slow.add(Constant(1.0, dtype="int16"), "one")
    s = slow.add(Sum("++", dtype="int16"), "s")
    z = slow.add(UnitDelay(0.0, "int16"), "z")
    slow.connect(one, s.inp.u1)
    slow.connect(z, s.inp.u2)
    slow.connect(s, z)
    slow.connect(s, so)
    fast = m.add(Component("fast", 0.01))
    fi, fo = fast.inport("u", "int16"), fast.outport("y", "int16")
    fz = fast.add(UnitDelay(0.0, "int16"), "z")
    fast.connect(fi, fz, fo)
    rt = m.add(RateTransition(0.01, delay=True), "rt")
    m.connect(slow.out.y, rt, fast.inp.u)
    m.log(fast.out.y, name="y")
    m.log(rt.out.y, name="rt")
    for mode in ("fixed", "float"):
        r = simulate(m, 0.5, mode=mode)
        k = np.arange(51)
        np.testing.assert_array_equal(r["rt"], k // 5)
        np.testing.assert_array_equal(r["y"], np.concatenate([[0], (k // 5)[:-1]]))
    # the resolved ratio Ts_in / Ts = 50 ms / 10 ms lives in the compiled program, not on the block
    assert compile_model(m, "fixed").checked["m/rt"].values["ratio"] == 5
    assert not hasattr(rt, "ratio")


def test_zero_order_hold_samples_a_continuous_ramp():
    d = Diagram("m")
    ramp = d.add(Integrator(0.0), "ramp")                         # dx/dt = 1: x = t
    d.connect(d.add(Constant(1.0), "one"), ramp)
    zoh = d.add(ZeroOrderHold(0.05), "zoh")
    d.connect(ramp, zoh)
    fast = _counter(d, "fast", 0.01)                              # a 10 ms rate: base tick 0.01
    d.log(zoh.out.y, name="y")
    d.log(fast, name="fast")
    r = simulate(d, 0.5)
    k = np.arange(51)
    np.testing.assert_allclose(r["y"], 0.05 * (k // 5), rtol=0, atol=1e-12)


@pytest.mark.parametrize("make, message", [
    (lambda: RateTransition(), "needs a discrete sample time"),
    (lambda: RateTransition(0.05, delay=True), "integer multiple"),
])
def test_rate_transition_is_validated_naming_the_block_path(make, message):
    d = Diagram("m")
    fast = _counter(d, "fast", 0.01)
    rt = d.add(make(), "rt")
    d.connect(fast, rt)
    with pytest.raises(ParameterError, match=rf"^m/rt: .*{message}"):
        compile_model(d)
