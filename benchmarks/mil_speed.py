"""MIL-float speed: mbd against a hand-written Python loop and against python-control.

The cruise-control set-speed step (100 s; plant RK4 at 1 ms, PI at 10 ms) is simulated three
ways in one process:

* **mbd** MIL-float: ``models.cruise_control``'s ``set_speed_step`` scenario, compiled once;
* **hand-written**: a plain Python loop of the same equations (the baseline);
* **python-control**: plant and controller as discrete ``nlsys`` at 10 ms, the plant's update
  function taking ten RK4 substeps of 1 ms, run by ``input_output_response``.

It prints wall times and the ratios to the baseline, checks that all three agree on the final
speed to 1e-9 m/s, and exits 1 if they do not. Targets: mbd within 2x of the hand-written loop,
at least 10x faster than python-control. Usage: ``python benchmarks/mil_speed.py [--repeat N]``.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from models import cruise_control as cc
from timing import best_of

T_END = 100.0
H = 1e-3          # plant RK4 step
TS = 0.01         # controller period
SUB = 10          # RK4 substeps per controller period
V0 = 20.0


def _params():
    p = cc.VEHICLE
    return (p["m"], p["g"], p["Cr"], p["Cd"], p["rho"], p["A"], p["Tm"], p["wm"], p["beta"],
            cc.GEAR_RATIOS[cc.GEAR])


def hand_written() -> list[float]:
    """The same closed loop written directly: returns the speed at every controller tick."""
    m, g, Cr, Cd, rho, A, Tm, wm, beta, an = _params()
    kp, ki, kaw = cc.KP, cc.KI, cc.KAW
    step_time, v_ref0, v_ref1 = cc.SET_SPEED_STEP
    theta = 0.0

    def f(v: float, u: float) -> float:
        w = an * v
        torque = Tm * (1.0 - beta * (w / wm - 1.0) ** 2)
        sgn = 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)
        return (an * torque * u - m * g * Cr * sgn - 0.5 * rho * Cd * A * abs(v) * v
                - m * g * math.sin(theta)) / m

    v = V0
    integ = cc.equilibrium_throttle(V0)
    u_sat = 0.0
    n = int(round(T_END / H))
    trace = []
    for k in range(n + 1):
        if k % SUB == 0:
            trace.append(v)
            v_ref = v_ref1 if k * H >= step_time else v_ref0
            e = v_ref - v
            u = kp * e + integ
            u_sat = min(max(u, 0.0), 1.0)
            integ += TS * (ki * e + kaw * (u_sat - u))
        if k == n:
            break
        k1 = f(v, u_sat)
        k2 = f(v + 0.5 * H * k1, u_sat)
        k3 = f(v + 0.5 * H * k2, u_sat)
        k4 = f(v + H * k3, u_sat)
        v += H / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
    return trace


def python_control() -> np.ndarray:
    """Plant and PI as discrete nlsys at 10 ms (plant: ten 1 ms RK4 substeps per update)."""
    import control as ct

    m, g, Cr, Cd, rho, A, Tm, wm, beta, an = _params()
    kp, ki, kaw = cc.KP, cc.KI, cc.KAW
    step_time, v_ref0, v_ref1 = cc.SET_SPEED_STEP

    def f(v, u):
        w = an * v
        torque = Tm * (1.0 - beta * (w / wm - 1.0) ** 2)
        return (an * torque * u - m * g * Cr * np.sign(v) - 0.5 * rho * Cd * A * abs(v) * v) / m

    def plant_update(t, x, u, params):
        v, thr = x[0], u[0]
        for _ in range(SUB):
            k1 = f(v, thr)
            k2 = f(v + 0.5 * H * k1, thr)
            k3 = f(v + 0.5 * H * k2, thr)
            k4 = f(v + H * k3, thr)
            v = v + H / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
        return [v]

    def ctrl_update(t, x, u, params):
        e = u[0] - u[1]
        un = kp * e + x[0]
        us = min(max(un, 0.0), 1.0)
        return [x[0] + TS * (ki * e + kaw * (us - un))]

    def ctrl_output(t, x, u, params):
        return [min(max(kp * (u[0] - u[1]) + x[0], 0.0), 1.0)]

    plant = ct.nlsys(plant_update, lambda t, x, u, params: x, inputs=["u"], outputs=["v"], states=["v"],
                     dt=TS, name="vehicle")
    ctrl = ct.nlsys(ctrl_update, ctrl_output, inputs=["v_ref", "v"], outputs=["u"], states=["I"],
                    dt=TS, name="pi")
    loop = ct.interconnect([plant, ctrl], inplist=["pi.v_ref"], inputs=["v_ref"], outlist=["vehicle.v"],
                           outputs=["v"], dt=TS)
    n = int(round(T_END / TS))
    T = np.arange(n + 1) * TS
    v_ref = np.where(T >= step_time, v_ref1, v_ref0)
    x0 = [V0, cc.equilibrium_throttle(V0)]  # interconnect orders states plant, then controller
    resp = ct.input_output_response(loop, T, v_ref, x0)
    # input_output_response reports v[k] at T[k], the controller ticks
    return np.asarray(resp.outputs, dtype=float).ravel()


def main(argv: list[str] | None = None) -> int:
    from mbd.simulate import Simulator

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per variant; the best is kept")
    args = ap.parse_args(argv)
    sc = cc.SCENARIOS["set_speed_step"]
    t0 = time.perf_counter()
    sim = Simulator(sc.build(), mode="float", dt=sc.dt)
    compile_s = time.perf_counter() - t0
    t_mbd, res = best_of(lambda: sim.run(T_END), args.repeat)
    t_hand, v_hand = best_of(hand_written, args.repeat)
    t_ct, v_ct = best_of(python_control, max(1, args.repeat // 3))
    v_mbd = res["v"][::SUB]                     # the speed at the controller ticks
    v_hand = np.asarray(v_hand)
    print(f"cruise-control set-speed step, {T_END:g} s, plant RK4 {H * 1e3:g} ms, PI {TS * 1e3:g} ms")
    print("  (mbd logs v, v_ref, throttle and grade every 1 ms; the baseline keeps v every 10 ms)")
    print(f"  {'variant':<22}{'wall [s]':>10}{'ratio':>9}   final v [m/s]")
    for name, t, v in (("hand-written (base)", t_hand, v_hand), ("mbd MIL-float", t_mbd, v_mbd),
                       ("python-control", t_ct, v_ct)):
        print(f"  {name:<22}{t:>10.3f}{t / t_hand:>8.2f}x   {v[-1]:.12f}")
    print(f"  mbd compile (once, not in the ratio): {compile_s:.3f} s")
    print(f"mbd / hand-written = {t_mbd / t_hand:.2f}x (target <= 2)")
    print(f"python-control / mbd = {t_ct / t_mbd:.1f}x (target >= 10)")
    final = max(abs(v_mbd[-1] - v_hand[-1]), abs(v_ct[-1] - v_hand[-1]))
    whole = max(np.max(np.abs(v_mbd - v_hand)), np.max(np.abs(v_ct - v_hand)))
    print(f"final-speed agreement: max |diff| = {final:.3e} m/s (required <= 1e-9)")
    print(f"whole-trajectory agreement at the 10 ms ticks: max |diff| = {whole:.3e} m/s")
    ok = final <= 1e-9 and whole <= 1e-9
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
