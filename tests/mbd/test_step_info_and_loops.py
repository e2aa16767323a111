"""SimResult.step_info (python-control's step_info on a logged signal) and the loop one-liners of
mbd.scenario (margins and Bode plot of a model's LOOPS through python-control).

step_info is checked against control.step_info of the same samples shifted by hand, and against
the closed-form metrics of a first-order lag; the margins against control.margin of the cruise
speed loop built here by hand: the vehicle's dv/dt differentiated analytically at the operating
point, the zero-order-hold discretization of a first-order system written out, times the PI."""
from __future__ import annotations

import math

import control
import numpy as np
import pytest

import models.cruise_control as cruise
from mbd.blocks import Step, TransferFunction
from mbd.diagram import Diagram
from mbd.errors import ModelError, SimulationError
from mbd.scenario import bode, linearized_loop, loop_margins, operating_point
from mbd.simulate import simulate

TAU, Y0, Y1, T_STEP = 0.5, 2.0, 5.0, 1.0


def test_step_info_is_control_step_info_of_the_shifted_samples():
    d = Diagram("lag")
    src = d.add(Step(time=T_STEP, initial=0.0, final=Y1 - Y0), "sp")
    g = d.add(TransferFunction([1.0], [TAU, 1.0]), "g")
    d.connect(src, g, name="r")
    d.name_signal(g.out.y, "y")
    d.log("r", "y")
    res = simulate(d, 6.0, dt=1e-3)
    y = res["y"] + Y0                      # the same response around Y0, by hand
    res.signals["y"] = y
    info = res.step_info("y", T_STEP, setpoint=Y1)
    sel = res.time >= T_STEP - 1e-12
    expected = control.step_info(y[sel] - Y0, T=res.time[sel] - T_STEP, yfinal=Y1 - Y0)
    for k in ("RiseTime", "SettlingTime", "Overshoot", "Undershoot", "Peak", "PeakTime"):
        assert info[k] == pytest.approx(float(expected[k]), abs=1e-12), k
    for k in ("SettlingMin", "SettlingMax", "SteadyStateValue"):
        assert info[k] == pytest.approx(float(expected[k]) + Y0, abs=1e-12), k
    # and the closed form of a first-order lag: rise 10-90 % = tau ln 9, 2 % settling = tau ln 50
    assert info["RiseTime"] == pytest.approx(TAU * math.log(9), abs=2e-3)
    assert info["SettlingTime"] == pytest.approx(TAU * math.log(50), abs=2e-3)
    assert info["Overshoot"] == 0 and info["SteadyStateValue"] == pytest.approx(Y1, abs=1e-12)


def test_step_info_window_and_errors():
    d = Diagram("lag")
    src = d.add(Step(time=T_STEP, initial=0.0, final=1.0), "sp")
    g = d.add(TransferFunction([1.0], [TAU, 1.0]), "g")
    d.connect(src, g, name="r")
    d.name_signal(g.out.y, "y")
    d.log("y")
    res = simulate(d, 6.0, dt=1e-3)
    short = res.step_info("y", T_STEP, until=2.0)       # the final value: the sample at 2 s
    sel = (res.time >= T_STEP - 1e-12) & (res.time <= 2.0 + 1e-12)
    assert short["SteadyStateValue"] == pytest.approx(float(res["y"][sel][-1]))
    with pytest.raises(SimulationError, match="step from 0"):
        res.step_info("y", 0.0, until=0.5)               # nothing moves before the step
    with pytest.raises(SimulationError, match="no logged signal"):
        res.step_info("nope")


def hand_loop(v: float, u: float, theta_rad: float) -> control.TransferFunction:
    """L(z) = C(z) P(z) of the cruise speed loop, derived by hand (module docstring)."""
    p = cruise.VEHICLE
    an = cruise.GEAR_RATIOS[cruise.GEAR]
    m, tm, wm, beta = p["m"], p["Tm"], p["wm"], p["beta"]
    w = an * v / wm - 1.0
    # f = (an Tm (1 - beta w^2) u - m g Cr sign(v) - rho Cd A v|v| / 2 - m g sin(theta)) / m, v > 0
    a = (an * tm * u * (-2.0 * beta * w * an / wm) - p["rho"] * p["Cd"] * p["A"] * v) / m   # df/dv
    b = an * tm * (1.0 - beta * w * w) / m                                                     # df/du
    ts = cruise.TS
    e = math.exp(a * ts)
    plant = control.tf([b / a * (e - 1.0)], [1.0, -e], ts)       # ZOH of b / (s - a)
    pi = control.tf([cruise.KP, cruise.KI * ts - cruise.KP], [1.0, -1.0], ts)   # kp + ki ts / (z - 1)
    return pi * plant


def test_loop_margins_are_control_margins_of_the_hand_built_loop():
    sc = cruise.SCENARIOS["hill_4deg"]
    res = simulate(sc.build(), sc.t_end, dt=sc.dt, diagnostics="off")
    t, op = operating_point(res, 30.0)
    assert t == pytest.approx(30.0)
    expected = control.stability_margins(hand_loop(op["v"], op["throttle"], math.radians(op["grade"])))
    got = loop_margins(cruise, "speed", "hill_4deg", 30.0)
    assert got[1] == pytest.approx(float(expected[1]), rel=1e-6)          # phase margin [deg]
    assert got[4] == pytest.approx(float(expected[4]), rel=1e-6)          # gain crossover [rad/s]
    assert math.isinf(got[0]) == math.isinf(float(expected[0]))
    # the default operating point is the scenario's end
    assert loop_margins(cruise, "speed", "hill_4deg")[1] == pytest.approx(
        float(control.stability_margins(linearized_loop(cruise, "speed", "hill_4deg", sc.t_end))[1]))


def test_bode_returns_pythons_controls_plot_and_leaves_the_backend():
    import matplotlib
    import matplotlib.pyplot as plt

    backend = matplotlib.get_backend()
    cp = bode(cruise, "speed", "hill_4deg", 30.0)
    assert isinstance(cp, control.ControlPlot) and cp.figure is not None
    assert matplotlib.get_backend() == backend
    mag = np.abs(linearized_loop(cruise, "speed", "hill_4deg", 30.0)(np.exp(1j * 0.1 * cruise.TS)))
    assert mag > 1          # a PI loop has high gain at low frequency (what the plot shows)
    plt.close(cp.figure)


def test_unknown_loop_or_time_is_a_model_error():
    with pytest.raises(ModelError, match="no loop 'steer'"):
        loop_margins(cruise, "steer")
    with pytest.raises(ModelError, match="not inside"):
        loop_margins(cruise, "speed", "hill_4deg", 99.0)


def test_a_wrong_argument_of_a_loop_one_liner_is_a_model_error_naming_it():
    # the common slip: a run's result where the scenario's name goes
    sc = cruise.SCENARIOS["hill_4deg"]
    result = simulate(sc.build(), 0.05, dt=sc.dt)
    cases = [
        (lambda: loop_margins(cruise, "speed", result), "loop_margins: scenario: expected the name of one of the "
         "module's scenarios (a str) or None (its first scenario), got a SimResult"),
        (lambda: bode(cruise, 3), "bode: loop: expected the name of a loop of the module's LOOPS (a str), got 3 (an int)"),
        (lambda: linearized_loop("models.cruise_control", "speed"), "linearized_loop: module: expected a model module"),
        (lambda: loop_margins(cruise, "speed", "hill_4deg", "30"), "loop_margins: at: expected a time in seconds"),
        (lambda: loop_margins(cruise, "speed", "hill_4deg", float("nan")), "loop_margins: at: expected a time"),
    ]
    for call, start in cases:
        with pytest.raises(ModelError) as e:
            call()
        assert str(e.value).startswith(start), str(e.value)
