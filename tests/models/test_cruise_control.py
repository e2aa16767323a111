"""models.cruise_control against independent references: a hand-written closed loop of the
equations in shared/REFERENCES.md, scipy's root finder, and an integer re-implementation of the
controller's documented fixed-point equations."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from models import cruise_control as cc
from mbd.compiler import compile_model
from mbd.simulate import simulate

P = cc.VEHICLE
AN = cc.GEAR_RATIOS[4]


def accel(v: float, u: float, theta: float) -> float:
    """dv/dt of Åström & Murray §4.1, written out by hand."""
    torque = P["Tm"] * (1 - P["beta"] * (AN * v / P["wm"] - 1) ** 2)
    sgn = (v > 0) - (v < 0)
    force = (AN * torque * u - P["m"] * P["g"] * P["Cr"] * sgn - 0.5 * P["rho"] * P["Cd"] * P["A"] * abs(v) * v
             - P["m"] * P["g"] * math.sin(theta))
    return force / P["m"]


def grade(t: float, deg: float) -> float:
    """The scenario grade in rad: 0 until 5 s, a linear ramp to ``deg`` at 6 s, then held."""
    frac = min(max(t - 5.0, 0.0), 1.0)
    return math.radians(deg * frac)


def reference_float_loop(deg: float, t_end: float, set_speed=None) -> np.ndarray:
    """The closed loop by hand: PI with back-calculation at 10 ms, RK4 at 1 ms, speed per tick."""
    h, sub = 1e-3, 10
    u0 = brentq(lambda u: accel(20.0, u, 0.0), 0.0, 1.0, xtol=1e-15)
    v, integ, u_sat = 20.0, u0, 0.0
    n = int(round(t_end / h))
    out = np.empty(n + 1)
    for k in range(n + 1):
        t = k / 1000
        if k % sub == 0:
            v_ref = 20.0 if set_speed is None else (set_speed[2] if t >= set_speed[0] else set_speed[1])
            e = v_ref - v
            u = cc.KP * e + integ
            u_sat = min(max(u, 0.0), 1.0)
            integ += cc.KI * cc.TS * e + cc.KAW * cc.TS * (u_sat - u)
        out[k] = v
        if k == n:
            break
        th, t1 = (2 * k + 1) / 2000, (k + 1) / 1000
        k1 = accel(v, u_sat, grade(t, deg))
        k2 = accel(v + h / 2 * k1, u_sat, grade(th, deg))
        k3 = accel(v + h / 2 * k2, u_sat, grade(th, deg))
        k4 = accel(v + h * k3, u_sat, grade(t1, deg))
        v += h / 6 * (k1 + 2 * (k2 + k3) + k4)
    return out


def test_equilibrium_throttle_matches_a_root_of_the_hand_written_dynamics():
    expected = brentq(lambda u: accel(20.0, u, 0.0), 0.0, 1.0, xtol=1e-15)
    assert cc.equilibrium_throttle(20.0) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("name, deg, set_speed", [
    ("hill_4deg", 4.0, None), ("hill_6deg", 6.0, None), ("set_speed_step", 0.0, cc.SET_SPEED_STEP)])
def test_mil_float_equals_the_hand_written_closed_loop(name, deg, set_speed):
    sc = cc.SCENARIOS[name]
    t_end = min(sc.t_end, 30.0)
    r = simulate(sc.build(), t_end, mode="float", dt=sc.dt)
    ref = reference_float_loop(deg, t_end, set_speed)
    np.testing.assert_allclose(r["v"], ref, rtol=0, atol=1e-9)


def test_logged_signals_and_units():
    r = simulate(cc.SCENARIOS["hill_4deg"].build(), 6.0, dt=cc.DT)
    assert {"v", "v_ref", "throttle", "grade"} <= set(r.names)
    assert r.units["v"] == "m/s" and r.units["throttle"] == "1" and r.units["grade"] == "deg"
    assert r["grade"][-1] == pytest.approx(4.0) and r["grade"][5000] == 0.0


def _shr(x: int, s: int) -> int:
    """Floor rounding of x * 2**-s (s >= 0): Python's >> on ints is floor."""
    return x >> s


def _sat(x: int, bits: int) -> int:
    lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    return min(max(x, lo), hi)


def test_mil_fixed_controller_is_its_documented_integer_equations():
    """Replay the logged speed through the controller's equations in stored integers (module and
    DiscretePID docstrings: inputs rounded to nearest into sfix16_En8, e exact, products exact then
    floored into the sfix32_En24 accumulator, clamp in the accumulator, output floored to
    sfix16_En14, integrator += ki_ts*e + kb_ts*(u_sat - u)). Every throttle sample must match."""
    sc = cc.SCENARIOS["hill_6deg"]
    r = simulate(sc.build(), 20.0, mode="fixed", dt=sc.dt)
    # calibrations: 16-bit best precision, nearest (k_p = 0.5 -> ufix16_En16 = 32768;
    # k_i*T_s = 1e-3 -> ufix16_En25 = round(33554.432); k_aw*T_s = 0.02 -> ufix16_En21 = round(41943.04))
    kp_q, ki_q, kb_q = 32768, 33554, 41943
    one = 1 << 24
    xi = round(cc.equilibrium_throttle() * 2**24)
    v_q_ref = round(20.0 * 256)
    expected = []
    y = 0
    for k, v in enumerate(r["v"]):
        if k % 10 == 0:
            v_q = _sat(math.floor(v * 256 + 0.5), 16)           # nearest, ties toward +inf
            e = _sat(v_q_ref - v_q, 16)                           # En8 - En8: exact
            p = _sat(kp_q * e, 32)                                # En16 * En8 = En24: exact
            u = _sat(p + xi, 32)
            us = min(max(u, 0), one)
            y = _sat(_shr(us, 10), 16)                            # En24 -> En14, floor
            ki_e = _sat(_shr(ki_q * e, 9), 32)                    # En25 * En8 = En33 -> En24
            aw = _sat(_shr(kb_q * _sat(us - u, 32), 21), 32)      # En21 * En24 = En45 -> En24
            xi = _sat(xi + _sat(ki_e + aw, 32), 32)
        expected.append(y)
    np.testing.assert_array_equal(r.stored["throttle"], expected)
    assert r.types["throttle"].name == cc.THROTTLE_TYPE


def test_fixed_point_types_are_the_documented_ones():
    p = compile_model(cc.closed_loop(4.0), "fixed", solver_step=cc.DT)
    comp = {b.path: b for b in p.blocks if b.component == "cruise/cruise_ctrl"}
    assert comp["cruise/cruise_ctrl/v"].outputs["y"].type.name == cc.SPEED_TYPE
    assert comp["cruise/cruise_ctrl/error"].outputs["y"].type.name == cc.SPEED_TYPE
    assert comp["cruise/cruise_ctrl/pi"].outputs["y"].type.name == cc.THROTTLE_TYPE
    xi = next(s for s in p.states if s.origin == "cruise/cruise_ctrl/pi" and s.name == "xi")
    assert xi.type.name == cc.ACC_TYPE
    params = {q.name: q for q in p.params}
    assert params["pi/kp"].type.name == "ufix16_En16" and params["pi/kp"].stored == 32768
    assert params["pi/ki_ts"].stored == 33554 and params["pi/kb_ts"].stored == 41943
    assert not p.diagnostics   # best-precision calibrations lose less than one LSB


def test_throttle_saturates_on_6_degrees_and_stays_in_range():
    for mode in ("float", "fixed"):
        r = simulate(cc.SCENARIOS["hill_6deg"].build(), 40.0, mode=mode, dt=cc.DT)
        assert r["throttle"].min() >= 0.0 and r["throttle"].max() <= 1.0
        assert np.mean(r["throttle"] == 1.0) > 0.1             # saturated for a while
        assert abs(r["v"][-1] - 20.0) < 0.05                    # and recovers


def test_fixed_point_tracks_the_float_design():
    sc = cc.SCENARIOS["hill_4deg"]
    rf = simulate(sc.build(), 40.0, mode="float", dt=sc.dt)
    rx = simulate(sc.build(), 40.0, mode="fixed", dt=sc.dt)
    # the speed is quantized to 1/256 m/s at the controller's input: the loops stay within a few LSB
    assert np.max(np.abs(rf["v"] - rx["v"])) < 4 / 256


def test_component_interface_is_typed_with_its_calibrations():
    from mbd.compiler import component_interface
    itf = component_interface(cc.cruise_controller())
    assert itf.period == cc.TS and [r.period for r in itf.rates] == [cc.TS]
    assert [(s.name, s.type.name, s.unit) for s in itf.inports] == [
        ("v_ref", cc.SPEED_TYPE, "m/s"), ("v", cc.SPEED_TYPE, "m/s")]
    assert [(s.name, s.type.name) for s in itf.outports] == [("u", cc.THROTTLE_TYPE)]
    assert {p.name for p in itf.calibrations} == {"pi/kp", "pi/ki_ts", "pi/kb_ts"}
    flt = component_interface(cc.cruise_controller(), mode="float")
    assert {s.type.name for s in flt.inports + flt.outports} == {"double"}
