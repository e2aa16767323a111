"""vmodel.assessments against independent references: numpy written out in the test, brute-force
loops, closed-form formulas, python-control (step_info, frequency sweeps) and rtamt."""
from __future__ import annotations

import math

import control
import numpy as np
import pytest
from support.stl_oracle import rtamt_robustness

from vmodel.assessments import (
    Outcome, assess_always, assess_bound, assess_eventually, assess_margin, assess_step, assess_trigger_response,
    loop_margins, step_metrics, trigger_response_events,
)
from mbd.errors import AssessmentError
from vmodel.expr import parse_expression as P

s = control.tf("s")


# ---------------------------------------------------------------------------------------------
# always / eventually


def _sine():
    t = np.arange(0, 10.0001, 0.01)
    return t, {"x": np.sin(t), "v": np.cos(t)}


def test_always_margin_and_worst_time() -> None:
    t, env = _sine()
    out = assess_always(t, P("x < 0.9"), env, (0.0, 1.0), unit="m")
    inside = t <= 1.0
    assert out.passed
    assert out.margin == pytest.approx(0.9 - np.sin(t[inside]).max())
    assert out.worst_time == pytest.approx(1.0) and out.unit == "m"
    # measured: the bounded quantity's worst value, the largest x in the window
    assert out.measured == pytest.approx(np.sin(t[inside]).max())
    assert "m at t=1 s" in out.detail and "max x = " in out.detail
    out = assess_always(t, P("x < 0.9"), env)
    i = int(np.argmax(np.sin(t)))
    assert not out.passed and out.margin == pytest.approx(0.9 - np.sin(t[i])) and out.worst_time == t[i]


@pytest.mark.parametrize("text, worst, best", [
    ("abs(x) < 2", lambda x: np.abs(x).max(), lambda x: np.abs(x).min()),
    ("0.2 < x", lambda x: x.min(), lambda x: x.max()),
    ("x >= -3", lambda x: x.min(), lambda x: x.max()),
])
def test_measured_is_the_extreme_of_the_bounded_quantity(text, worst, best) -> None:
    t, env = _sine()
    x = env["x"]
    q = np.abs(x) if "abs" in text else x
    assert assess_always(t, P(text), env).measured == pytest.approx(worst(q))
    assert assess_eventually(t, P(text), env).measured == pytest.approx(best(q))
    # no single bounded quantity: the margin is what is measured
    out = assess_always(t, P("x < 2 and v > -2"), env)
    assert out.measured == out.margin
    # a range of one quantity: its value at the least robust sample, where it is nearest a bound
    out = assess_always(t, P("-0.9 <= x <= 0.95"), env)
    k = int(np.argmin(np.minimum(x + 0.9, 0.95 - x)))
    assert out.measured == pytest.approx(x[k]) and out.worst_time == t[k]


def test_always_strict_boundary_fails_with_margin_zero() -> None:
    t = np.arange(5.0)
    out = assess_always(t, P("x < 1"), {"x": np.array([0.0, 1.0, 0.5, 0.0, 0.0])})
    assert not out.passed and out.margin == 0.0 and out.worst_time == 1.0


def test_temporal_operators_inside_a_window_see_the_whole_trace() -> None:
    t = np.arange(11.0)
    x = np.where(t >= 7, 5.0, 0.0)
    out = assess_always(t, P("eventually(x > 1, 0, 3)"), {"x": x}, (4.0, 6.0))
    assert out.passed and out.margin == 4.0


def test_eventually_best_point() -> None:
    t, env = _sine()
    out = assess_eventually(t, P("v > 0.5"), env, (4.0, 6.5))
    inside = (t >= 4.0) & (t <= 6.5)
    i = int(np.argmax(np.cos(t[inside])))
    assert out.passed and out.margin == pytest.approx(np.cos(t[inside][i]) - 0.5)
    assert out.worst_time == pytest.approx(t[inside][i])
    assert not assess_eventually(t, P("v > 1.5"), env).passed


@pytest.mark.parametrize("window", [(-1.0, 2.0), (5.0, 11.0), (3.0, 2.0), (1.001, 1.009), (math.nan, 1.0), "ab"])
def test_bad_windows(window) -> None:
    t, env = _sine()
    with pytest.raises(AssessmentError):
        assess_always(t, P("x < 2"), env, window)


def test_window_to_the_end_and_other_errors() -> None:
    t, env = _sine()
    assert assess_always(t, P("x < 2"), env, (5.0, math.inf)).passed
    with pytest.raises(AssessmentError):
        assess_always(t, P("x + 1"), env)
    with pytest.raises(AssessmentError):
        assess_always(np.array([]), P("x < 1"), {"x": np.array([])})
    with pytest.raises(AssessmentError, match="'w'"):
        assess_eventually(t, P("w < 1"), env)


# ---------------------------------------------------------------------------------------------
# trigger-response


def test_trigger_response_delays_by_hand() -> None:
    t = np.arange(0, 10.0001, 0.1)
    brake = ((t >= 1.0) & (t < 2.0)) | ((t >= 5.0) & (t < 5.5))
    # the response comes 0.3 s after the first edge and 0.7 s after the second, and holds 1 s
    lamp = ((t >= 1.3 - 1e-9) & (t < 2.5)) | ((t >= 5.7 - 1e-9) & (t < 7.0))
    env = {"brake": brake.astype(float), "lamp": lamp.astype(float)}
    ok = assess_trigger_response(t, P("brake > 0.5"), P("lamp > 0.5"), env, within=0.8, hold=1.0)
    assert ok.passed and not ok.vacuous
    assert ok.measured == pytest.approx(0.7)
    assert ok.margin == pytest.approx(0.5)                 # the response's robustness, lamp = 1 > 0.5
    late = assess_trigger_response(t, P("brake > 0.5"), P("lamp > 0.5"), env, within=0.5, hold=1.0)
    assert not late.passed and late.worst_time == pytest.approx(5.0) and late.margin == pytest.approx(-0.5)
    # only the first trigger was answered: a failing check reports no delay (0.3 s is the other event's)
    assert math.isnan(late.measured)
    short = assess_trigger_response(t, P("brake > 0.5"), P("lamp > 0.5"), env, within=0.8, hold=1.3)
    assert not short.passed and short.worst_time == pytest.approx(1.0)
    ev = trigger_response_events(t, P("brake > 0.5"), P("lamp > 0.5"), env, within=0.8, hold=1.0)
    np.testing.assert_allclose(ev.times, [1.0, 5.0])
    np.testing.assert_allclose(ev.delays, [0.3, 0.7])
    windowed = trigger_response_events(t, P("brake > 0.5"), P("lamp > 0.5"), env, 0.8, 1.0, window=(3.0, 10.0))
    np.testing.assert_allclose(windowed.times, [5.0])


def test_trigger_true_at_the_first_sample_is_an_event() -> None:
    t = np.arange(6.0)
    env = {"a": np.array([1.0, 1, 0, 0, 0, 0]), "b": np.array([0.0, 0, 0, 0, 0, 0])}
    out = assess_trigger_response(t, P("a > 0"), P("b > 0"), env, within=1.0)
    assert not out.passed and out.worst_time == 0.0 and out.margin == 0.0 and math.isnan(out.measured)


def test_trigger_never_occurs_is_vacuous() -> None:
    t = np.arange(6.0)
    out = assess_trigger_response(t, P("a > 5"), P("b > 0"), {"a": np.zeros(6), "b": np.zeros(6)}, within=1.0)
    assert out.passed and out.vacuous and out.margin == math.inf and out.worst_time is None
    assert math.isnan(out.measured) and "never occurred" in out.detail


def test_a_hold_cut_off_by_the_end_of_the_trace_is_inconclusive() -> None:
    t = np.arange(10.0)
    a = np.zeros(10)
    a[8] = 1
    b = np.zeros(10)
    b[9] = 1
    # the hold of 3 s would end past the trace: the one sample that exists shows nothing held
    out = assess_trigger_response(t, P("a > 0.5"), P("b > 0.5"), {"a": a, "b": b}, within=2.0, hold=3.0)
    assert not out.passed and out.detail.startswith("inconclusive") and out.worst_time == 8.0
    # the same response with its whole hold inside the trace passes
    a = np.zeros(10)
    a[2] = 1
    b = np.zeros(10)
    b[3:7] = 1
    out = assess_trigger_response(t, P("a > 0.5"), P("b > 0.5"), {"a": a, "b": b}, within=2.0, hold=3.0)
    assert out.passed and out.measured == 1.0


def test_trigger_response_errors() -> None:
    t = np.arange(6.0)
    env = {"a": np.zeros(6), "b": np.zeros(6)}
    for kwargs in ({"within": -1.0}, {"within": 1.0, "hold": math.inf}, {"within": "x"}):
        with pytest.raises(AssessmentError):
            assess_trigger_response(t, P("a > 0"), P("b > 0"), env, **kwargs)
    with pytest.raises(AssessmentError):
        assess_trigger_response(t, P("a"), P("b > 0"), env, within=1.0)
    with pytest.raises(AssessmentError, match="uniform"):
        assess_trigger_response(np.array([0, 1, 2, 3, 4, 6.0]), P("a > -1"), P("b > 0"), env, within=1.0)


def _brute_events(t, trig, r_rob, resp, nw, nh):
    """Per rising edge k: loops over t' in [k, k + nw] and the hold [t', t' + nh], cut at the end."""
    n = t.size
    out = []
    for k in range(n):
        if not trig[k] or (k > 0 and trig[k - 1]):
            continue
        best_r, best_ok, delay = -math.inf, False, math.nan
        for j in range(k, min(k + nw, n - 1) + 1):
            hold = range(j, min(j + nh, n - 1) + 1)
            r = min(r_rob[i] for i in hold)
            ok = all(resp[i] for i in hold)
            best_r = max(best_r, r)
            if ok and not best_ok:
                best_ok, delay = True, t[j] - t[k]
        out.append((t[k], best_ok, best_r, delay))
    return out


def test_trigger_response_against_brute_force() -> None:
    rng = np.random.default_rng(11)
    for _ in range(60):
        n = int(rng.integers(2, 60))
        dt = float(rng.choice([0.01, 0.1, 0.5]))
        t = np.arange(n) * dt
        env = {"a": rng.normal(size=n), "b": np.round(rng.normal(size=n), 1)}
        nw, nh = int(rng.integers(0, 8)), int(rng.integers(0, 5))
        trig, resp = P("a > 0.3"), P("b >= -0.2")
        ev = trigger_response_events(t, trig, resp, env, within=nw * dt, hold=nh * dt)
        expected = _brute_events(t, env["a"] > 0.3, env["b"] + 0.2, env["b"] >= -0.2, nw, nh)
        assert ev.times.size == len(expected)
        for k, (tk, ok, r, delay) in enumerate(expected):
            assert ev.times[k] == tk and bool(ev.passed[k]) == ok and ev.robustness[k] == pytest.approx(r)
            assert (math.isnan(ev.delays[k]) and math.isnan(delay)) or ev.delays[k] == pytest.approx(delay)
        out = assess_trigger_response(t, trig, resp, env, within=nw * dt, hold=nh * dt)
        good = env["b"] >= -0.2

        def conclusive(k: int) -> bool:   # a whole hold [j, j + nh] inside the trace answers it
            return any(good[j:j + nh + 1].all() for j in range(k, min(k + nw, n - 1) + 1) if j + nh <= n - 1)

        if expected:
            ks = [int(round(e[0] / dt)) for e in expected]
            assert out.passed == all(e[1] and conclusive(k) for e, k in zip(expected, ks))
            assert out.margin == pytest.approx(min(e[2] for e in expected))
        else:
            assert out.vacuous


def test_trigger_response_agrees_withrtamt_robustness() -> None:
    """Per trigger event t_k, the robustness is rtamt's ``eventually[0,T](always[0,D](response))``
    at t_k; rtamt's ``rise`` is positive exactly at our events; and the sign of the whole STL
    requirement ``always(rise(A) -> eventually[0,T] always[0,D] B)`` is our verdict. Its value is
    not our margin: the implication's robustness max(-rho_rise, rho_B) at samples that are not
    edges counts how far the trigger is from rising, which trigger-response does not measure."""
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(80):
        n = int(rng.integers(3, 70))
        dt_ms = int(rng.choice([10, 20, 100]))
        t = np.arange(n) * dt_ms / 1000
        env = {"a": rng.normal(size=n), "b": rng.normal(size=n)}
        kw, kh = int(rng.integers(0, 10)), int(rng.integers(0, 6))
        T, D = kw * dt_ms, kh * dt_ms
        ev = trigger_response_events(t, P("a > 0.2"), P("b < 0.5"), env, within=T / 1000, hold=D / 1000)
        target = rtamt_robustness(f"eventually[0ms:{T}ms](always[0ms:{D}ms](b < 0.5))", t, env, dt_ms)
        idx = np.rint(ev.times / (dt_ms / 1000)).astype(int)
        np.testing.assert_allclose(ev.robustness, target[idx], rtol=0, atol=1e-12)
        rise = rtamt_robustness("rise(a > 0.2)", t, env, dt_ms)
        np.testing.assert_array_equal(np.flatnonzero(rise > 0), idx)
        whole = rtamt_robustness(f"always((rise(a > 0.2)) -> (eventually[0ms:{T}ms](always[0ms:{D}ms](b < 0.5))))",
                       t, env, dt_ms)[0]
        out = assess_trigger_response(t, P("a > 0.2"), P("b < 0.5"), env, within=T / 1000, hold=D / 1000)
        if whole != 0 and out.margin != 0:
            assert bool(ev.passed.all()) == (whole > 0)
        # the verdict also refuses a hold the trace cuts off, which STL's finite-trace rule accepts
        assert out.passed == bool(ev.passed.all() and not ev.inconclusive.any()) or ev.times.size == 0
        checked += idx.size
    assert checked > 100


# ---------------------------------------------------------------------------------------------
# step metrics


def _shifted(sys, T, t_step: float, y0: float, gain: float, n_pre: int = 50):
    """The step response of sys from 0, scaled by gain, started at y0 at time t_step."""
    _, ystd = control.step_response(sys, T=T)
    dt = T[1] - T[0]
    t = np.concatenate((t_step + np.arange(-n_pre, 0) * dt, t_step + T))
    y = np.concatenate((np.full(n_pre, y0), y0 + gain * ystd))
    return t, y, ystd


SYSTEMS = [1 / (s**2 + 2 * z * s + 1) for z in (0.1, 0.3, 0.5, 0.7, 1.0, 1.5)] + [
    (-s + 1) / (s**2 + s + 1), 2.5 / (0.5 * s + 1), (s + 3) / (s**2 + 2 * s + 3)]


@pytest.mark.parametrize("sys", SYSTEMS, ids=[f"sys{i}" for i in range(len(SYSTEMS))])
@pytest.mark.parametrize("t_step, y0, gain", [(0.0, 0.0, 1.0), (2.0, 3.0, 1.7), (1.5, 10.0, -4.0), (0.5, -2.0, -0.3)])
def test_step_metrics_agree_with_step_info(sys, t_step, y0, gain) -> None:
    T = np.linspace(0, 60, 6001)
    ref = control.step_info(sys, T=T)                      # from 0, final value = dcgain
    t, y, _ = _shifted(sys, T, t_step, y0, gain)
    y_final = y0 + gain * float(sys.dcgain())
    m = step_metrics(t, y, t_step, y_final=y_final)
    assert m.y_initial == y0 and m.y_final == y_final
    assert m.rise_time == pytest.approx(ref["RiseTime"], abs=1e-9)
    assert m.settling_time == pytest.approx(ref["SettlingTime"], abs=1e-9)
    assert m.overshoot == pytest.approx(ref["Overshoot"], rel=1e-9, abs=1e-9)
    assert m.undershoot == pytest.approx(ref["Undershoot"], rel=1e-9, abs=1e-9)
    assert abs(m.peak - y0) == pytest.approx(abs(gain) * ref["Peak"], rel=1e-9)
    if ref["Overshoot"] > 0.1:
        # a monotone response peaks on a plateau at its end, where rounding picks the sample
        assert m.peak_time == pytest.approx(ref["PeakTime"], abs=1e-9)
    assert math.isnan(m.steady_state_error)


def test_first_order_lag_closed_form() -> None:
    tau, dt = 0.5, 1e-4
    t = np.arange(0, 8, dt)
    y = 1 - np.exp(-t / tau)
    m = step_metrics(t, y, 0.0, y_final=1.0)
    assert m.rise_time == pytest.approx(tau * math.log(9), abs=2 * dt)
    assert m.settling_time == pytest.approx(tau * math.log(50), abs=2 * dt)
    assert m.overshoot == 0.0 and m.undershoot == 0.0
    m5 = step_metrics(t, y, 0.0, y_final=1.0, settling_band=0.05, rise_limits=(0.05, 0.95))
    assert m5.settling_time == pytest.approx(tau * math.log(20), abs=2 * dt)
    assert m5.rise_time == pytest.approx(tau * math.log(0.95 / 0.05), abs=2 * dt)


@pytest.mark.parametrize("zeta", [0.1, 0.2, 0.45, 0.7, 0.9])
def test_second_order_overshoot_formula(zeta) -> None:
    wn, dt = 3.0, 1e-4
    t = np.arange(0, 40 / (zeta * wn), dt)
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    y = 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)
    m = step_metrics(t, y, 0.0, y_final=1.0)
    assert m.overshoot == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), abs=1e-5)
    assert m.peak_time == pytest.approx(math.pi / wd, abs=dt)
    assert m.peak == pytest.approx(1 + math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), abs=1e-7)


def test_downward_step_from_a_non_zero_initial_value() -> None:
    tau, dt, t_step = 0.4, 1e-3, 1.2345
    t = np.arange(0, 10, dt)
    y = np.where(t <= t_step, 10.0, 10.0 - 4.0 * (1 - np.exp(-(t - t_step) / tau)))
    m = step_metrics(t, y, t_step, y_final=6.0)
    assert m.y_initial == 10.0                         # the last sample at or before t_step
    assert m.rise_time == pytest.approx(tau * math.log(9), abs=2 * dt)
    assert m.settling_time == pytest.approx(tau * math.log(50), abs=2 * dt)
    assert m.overshoot == 0.0 and m.undershoot == 0.0
    assert m.peak == pytest.approx(y.min()) and m.peak_time == pytest.approx(t[-1] - t_step)
    # with an overshoot below the final value
    yo = y - 0.5 * np.where(t > t_step, np.sin(np.pi * np.clip(t - t_step, 0, 2) / 2) ** 2, 0)
    mo = step_metrics(t, yo, t_step, y_final=6.0)
    assert mo.overshoot == pytest.approx(100 * (6.0 - yo.min()) / 4.0)
    assert mo.peak == pytest.approx(yo.min())


def test_defaults_undershoot_reference_and_step_between_samples() -> None:
    t = np.arange(0, 5.0001, 0.5)
    y = np.array([2.0, 2.0, 2.0, 1.5, 3.0, 4.2, 4.0, 4.0, 4.0, 4.0, 4.0])
    m = step_metrics(t, y, 1.2, reference=4.1)        # y_initial = y(1.0) = 2, y_final = y[-1] = 4
    assert m.y_initial == 2.0 and m.y_final == 4.0
    assert m.undershoot == pytest.approx(100 * 0.5 / 2.0)
    assert m.undershoot_time == pytest.approx(1.5 - 1.2)
    assert m.overshoot == pytest.approx(100 * 0.2 / 2.0)
    assert m.peak == 4.2 and m.peak_time == pytest.approx(2.5 - 1.2)
    assert m.rise_time == pytest.approx(0.5)          # 10 % (2.2) first at t=2.0, 90 % (3.8) at t=2.5
    assert m.settling_time == pytest.approx(3.0 - 1.2)  # 4.2 is outside 2 % of 2, 4.0 at t=3 is in
    assert m.steady_state_error == pytest.approx(0.1)


def test_response_that_never_completes_the_rise() -> None:
    t = np.arange(0, 5.0001, 0.1)
    y = 0.5 * (1 - np.exp(-t))
    m = step_metrics(t, y, 0.0, y_final=1.0)
    assert m.rise_time == math.inf and m.settling_time == math.inf and m.overshoot == 0.0
    assert m.peak == pytest.approx(y[-1])


@pytest.mark.parametrize("kwargs", [
    {"t_step": -1.0}, {"t_step": 5.0}, {"t_step": 1.0, "y_final": 0.0}, {"t_step": 1.0, "settling_band": 0.0},
    {"t_step": 1.0, "rise_limits": (0.9, 0.1)},
])
def test_step_metric_errors(kwargs) -> None:
    t = np.arange(0, 5.0001, 0.1)
    with pytest.raises(AssessmentError):
        step_metrics(t, np.where(t > 1, 1.0, 0.0), **kwargs)


def test_step_metric_bad_traces() -> None:
    with pytest.raises(AssessmentError):
        step_metrics([0, 1, 1, 2], [0, 0, 1, 1], 0.5)
    with pytest.raises(AssessmentError):
        step_metrics([0, 1, 2], [0, math.nan, 1], 0.5)
    with pytest.raises(AssessmentError):
        step_metrics([0, 1, 2], [0, 1], 0.5)


def _lag(t_step=1.0, tau=0.5, dt=1e-3, t_end=10.0, y0=2.0, dy=3.0):
    t = np.arange(0, t_end + dt / 2, dt)
    y = np.where(t <= t_step, y0, y0 + dy * (1 - np.exp(-(t - t_step) / tau)))
    return t, y


def test_assess_step_margins_units_and_worst_times() -> None:
    tau, dt, t_step = 0.5, 1e-3, 1.0
    t, y = _lag(t_step, tau, dt)
    out = assess_step(t, y, t_step, "settling_time", maximum=3.0, y_final=5.0)
    assert out.passed and out.unit == "s"
    assert out.measured == pytest.approx(tau * math.log(50), abs=2 * dt)
    assert out.margin == pytest.approx(3.0 - tau * math.log(50), abs=2 * dt)
    assert out.worst_time == pytest.approx(t_step + tau * math.log(50), abs=2 * dt)
    assert "settling time" in out.detail and "<= 3 s" in out.detail
    out = assess_step(t, y, t_step, "rise_time", minimum=1.5, maximum=5.0, y_final=5.0)
    assert not out.passed and out.margin == pytest.approx(tau * math.log(9) - 1.5, abs=2 * dt)
    assert out.worst_time == pytest.approx(t_step - tau * math.log(0.1), abs=2 * dt)   # reaching 90 %
    out = assess_step(t, y, t_step, "overshoot", maximum=10.0)
    assert out.passed and out.unit == "%" and out.margin == pytest.approx(10.0)
    out = assess_step(t, y, t_step, "peak", maximum=5.5, unit="m/s")
    assert out.unit == "m/s" and out.margin == pytest.approx(5.5 - y.max())
    out = assess_step(t, y, t_step, "steady_state_error", maximum=0.01, reference=5.0, unit="m/s")
    assert out.passed and out.measured == pytest.approx(3.0 * math.exp(-9 / tau))
    assert out.worst_time == t[-1]
    out = assess_step(t, y, t_step, "undershoot", maximum=1.0)
    assert out.passed and out.measured == 0.0 and out.worst_time is None


def test_assess_step_overshoot_worst_time_is_the_peak() -> None:
    zeta, wn, dt, t_step = 0.3, 2.0, 1e-3, 0.5
    t = np.arange(0, 20, dt)
    tau = np.clip(t - t_step, 0, None)
    wd = wn * math.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * tau) * np.sin(wd * tau + math.acos(zeta)) / math.sqrt(1 - zeta**2)
    os_pct = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    out = assess_step(t, y, t_step, "overshoot", maximum=25.0, y_final=1.0)
    assert not out.passed and out.margin == pytest.approx(25.0 - os_pct, abs=1e-4)
    assert out.worst_time == pytest.approx(t_step + math.pi / wd, abs=dt)


def test_assess_step_that_never_settles() -> None:
    t, y = _lag(t_end=10.0)
    out = assess_step(t, y, 1.0, "settling_time", maximum=4.0, y_final=6.0)     # y never gets near 6
    assert not out.passed and out.measured == math.inf
    assert out.margin == pytest.approx(4.0 - (10.0 - 1.0))
    out = assess_step(t, y, 1.0, "settling_time", maximum=20.0, y_final=6.0)    # trace shorter than the limit
    assert not out.passed and out.margin == 0.0
    assert "not reached" in out.detail


def test_assess_step_errors() -> None:
    t, y = _lag()
    with pytest.raises(AssessmentError, match="unknown step metric"):
        assess_step(t, y, 1.0, "decay_ratio", maximum=1.0)
    with pytest.raises(AssessmentError, match="reference"):
        assess_step(t, y, 1.0, "steady_state_error", maximum=1.0)
    with pytest.raises(AssessmentError, match="minimum, a maximum"):
        assess_step(t, y, 1.0, "overshoot")


# ---------------------------------------------------------------------------------------------
# frequency domain

G3DB = 10 ** (-3 / 20)        # control.bandwidth's "-3 dB", not 1/sqrt(2)


@pytest.mark.parametrize("K", [0.5, 2.0, 10.0])
def test_margins_of_an_integrator_lag_loop_in_closed_form(K) -> None:
    lm = loop_margins(K / (s * (s + 1)))
    wc = math.sqrt((-1 + math.sqrt(1 + 4 * K**2)) / 2)             # K / (w sqrt(w^2 + 1)) = 1
    assert lm.gain_crossover == pytest.approx(wc, rel=1e-6)
    assert lm.phase_margin_deg == pytest.approx(180 - 90 - math.degrees(math.atan(wc)), rel=1e-6)
    assert lm.gain_margin_db == math.inf and math.isnan(lm.phase_crossover)
    # |K / (K - w^2 + j w)| = G3DB
    wb = math.sqrt(((2 * K - 1) + math.sqrt((1 - 2 * K) ** 2 - 4 * K**2 * (1 - 1 / G3DB**2))) / 2)
    assert lm.bandwidth == pytest.approx(wb, rel=1e-6)
    assert lm.closed_loop_stable
    gm = assess_margin(K / (s * (s + 1)), "gain_margin", minimum=6.0)
    assert gm.passed and gm.margin == math.inf and gm.unit == "dB"


@pytest.mark.parametrize("K", [1.0, 3.0])
def test_gain_margin_of_a_third_order_loop_in_closed_form(K) -> None:
    lm = loop_margins(K / (s * (s + 1) * (s + 2)))     # phase -180 deg at w = sqrt(2), |L| = K / 6 there
    assert lm.phase_crossover == pytest.approx(math.sqrt(2), rel=1e-6)
    assert lm.gain_margin_db == pytest.approx(20 * math.log10(6 / K), rel=1e-6)
    out = assess_margin(K / (s * (s + 1) * (s + 2)), "gain_margin", minimum=6.0)
    assert out.passed == (20 * math.log10(6 / K) >= 6.0)
    assert out.margin == pytest.approx(20 * math.log10(6 / K) - 6.0, rel=1e-6)
    assert out.worst_time is None and "rad/s" in out.detail


def test_unstable_closed_loop_fails_whatever_the_margins() -> None:
    out = assess_margin(10 / (s * (s + 1) * (s + 2)), "phase_margin", maximum=360.0)
    assert not out.passed and out.margin == -math.inf and "unstable" in out.detail
    assert not loop_margins(10 / (s * (s + 1) * (s + 2))).closed_loop_stable


def _sweep(num, den, Ts, n=400_001):
    """|L| and unwrapped phase of a discrete L on the unit circle, up to Nyquist, by numpy."""
    w = np.linspace(1e-6, math.pi / Ts, n)
    z = np.exp(1j * w * Ts)
    L = np.polyval(num, z) / np.polyval(den, z)
    return w, L


def _crossing(w, f):
    i = np.flatnonzero(np.diff(np.sign(f)) != 0)[0]
    return w[i] - f[i] * (w[i + 1] - w[i]) / (f[i + 1] - f[i])


@pytest.mark.parametrize("Kp, Ki", [(1.5, 2.0), (4.0, 6.0), (0.8, 0.5)])
def test_discrete_pi_on_a_zoh_lag_against_a_frequency_sweep(Kp, Ki) -> None:
    tau, Ts = 0.5, 0.1
    plant = control.c2d(control.tf(1, [tau, 1]), Ts, "zoh")
    pi = control.tf([Kp + Ki * Ts, -Kp], [1, -1], Ts)               # Kp + Ki Ts z / (z - 1)
    delay = control.tf([1], [1, 0], Ts)                                # one sample of computation
    lm = loop_margins(pi * plant * delay)
    # the same loop written out by hand: ZOH of 1/(tau s + 1) is (1 - a)/(z - a), a = exp(-Ts/tau)
    a = math.exp(-Ts / tau)
    num = np.polymul([Kp + Ki * Ts, -Kp], [1 - a])
    den = np.polymul(np.polymul([1, -1], [1, -a]), [1, 0])
    w, L = _sweep(num, den, Ts)
    mag, ph = np.abs(L), np.unwrap(np.angle(L))
    wc = _crossing(w, mag - 1)
    assert lm.gain_crossover == pytest.approx(wc, rel=1e-4)
    assert lm.phase_margin_deg == pytest.approx(180 + math.degrees(np.interp(wc, w, ph)), abs=1e-2)
    w180 = _crossing(w, ph + math.pi)
    assert lm.phase_crossover == pytest.approx(w180, rel=1e-4)
    assert lm.gain_margin_db == pytest.approx(-20 * math.log10(np.interp(w180, w, mag)), abs=1e-3)
    T = L / (1 + L)
    wb = _crossing(w, np.abs(T) - G3DB * abs(np.polyval(num, 1) / (np.polyval(num, 1) + np.polyval(den, 1))))
    assert lm.bandwidth == pytest.approx(wb, rel=1e-4)
    out = assess_margin(pi * plant * delay, "bandwidth", minimum=0.1, maximum=100.0)
    assert out.unit == "rad/s" and out.measured == pytest.approx(wb, rel=1e-4)


@pytest.mark.parametrize("Kp, Ki", [(0.5, 0.1), (2.0, 1.0)])
def test_a_phase_crossover_at_the_nyquist_frequency_gives_a_finite_gain_margin(Kp, Ki) -> None:
    """A PI on a ZOH-sampled lag with no computation delay: the phase reaches -180 deg only at
    z = -1, where python-control 0.10.2 reports no crossover. By hand, with a = exp(-Ts/tau) and
    the PI Kp + Ki Ts z / (z - 1): L(-1) = (Kp + Ki Ts / 2) (1 - a) / (-1 - a), and the gain margin
    is 1 / |L(-1)|."""
    tau, Ts = 2.0, 0.05
    a = math.exp(-Ts / tau)
    loop = control.tf([Kp + Ki * Ts, -Kp], [1, -1], Ts) * control.tf([1 - a], [1, -a], Ts)
    at_nyquist = (Kp + Ki * Ts / 2) * (1 - a) / (-1 - a)
    assert at_nyquist < 0
    lm = loop_margins(loop)
    assert lm.gain_margin_db == pytest.approx(-20 * math.log10(-at_nyquist), rel=1e-9)
    assert lm.phase_crossover == pytest.approx(math.pi / Ts)
    # the sweep agrees: the phase never passes -180 deg before the Nyquist frequency
    w, L = _sweep(np.polymul([Kp + Ki * Ts, -Kp], [1 - a]), np.polymul([1, -1], [1, -a]), Ts)
    assert np.unwrap(np.angle(L))[:-1].min() > -math.pi


def test_margin_errors() -> None:
    with pytest.raises(AssessmentError, match="unknown margin"):
        assess_margin(1 / (s + 1), "delay_margin", minimum=1.0)
    with pytest.raises(AssessmentError, match="SISO"):
        loop_margins(control.rss(2, 2, 2))
    with pytest.raises(AssessmentError):
        loop_margins("1/(s+1)")


# ---------------------------------------------------------------------------------------------
# a plain bound


def test_assess_bound() -> None:
    rom = assess_bound(3000, maximum=4096, unit="B", what="ROM")
    assert rom == Outcome(True, 1096.0, None, 3000.0, "B", "ROM 3000 B <= 4096 B")
    assert assess_bound(4096, maximum=4096).passed                              # inclusive
    two = assess_bound(0.5, minimum=0.4, maximum=0.55)
    assert two.passed and two.margin == pytest.approx(0.05)
    low = assess_bound(0.3, minimum=0.4, maximum=0.55)
    assert not low.passed and low.margin == pytest.approx(-0.1) and "< 0.4" in low.detail
    nan = assess_bound(math.nan, maximum=1.0)
    assert not nan.passed and nan.margin == -math.inf
    with pytest.raises(AssessmentError):
        assess_bound(1.0)
    with pytest.raises(AssessmentError):
        assess_bound(1.0, minimum=2.0, maximum=1.0)
    with pytest.raises(AssessmentError):
        assess_bound("big", maximum=1.0)  # type: ignore[arg-type]


def test_a_response_settling_off_its_reference_fails_against_the_reference() -> None:
    """A first-order response from 20 that settles at 24 while the set speed is 25: against its own
    final value it settles (tau ln 50 after the step), against the reference it never does."""
    tau = 2.0
    t = np.arange(0, 60.0, 0.01)
    y = np.where(t < 5, 20.0, 24.0 - 4.0 * np.exp(-(t - 5) / tau))
    own = assess_step(t, y, 5.0, "settling_time", maximum=15.0)
    assert own.passed and own.measured == pytest.approx(tau * math.log(50), abs=0.011)
    ref = assess_step(t, y, 5.0, "settling_time", maximum=15.0, y_final=25.0, reference=25.0)
    assert not ref.passed and math.isinf(ref.measured)
