"""MIL-float speed: mbd against the fastest hand-written Python loop and against python-control.

The cruise-control set-speed step (100 s; plant RK4 at 1 ms, PI at 10 ms) is simulated three
ways in one process:

* **mbd** MIL-float: ``models.cruise_control``'s ``set_speed_step`` scenario, compiled once;
* **hand loop** (the baseline): the loop a person writes for speed, doing the same work as mbd:
  RK4 inlined into the loop body, every value in a local variable, the parameters folded into
  the few constants the equations need, and the same four signals (v, v_ref, throttle, grade)
  logged every 1 ms into preallocated lists;
* **python-control**: plant and controller as discrete ``nlsys`` at 10 ms, the plant's update
  function taking ten RK4 substeps of 1 ms, run by ``input_output_response``.

It prints wall times and the ratios to the baseline (each the best of ``--repeat`` runs, the
variants interleaved so that a busy machine disturbs them alike) and checks that mbd and the
hand loop agree on the speed at every millisecond, and python-control at every controller tick,
to 1e-9 m/s (exit 1 if not). The hand loop folds the parameters into other constants than the
model's expression does (``an*Tm/m`` once instead of per evaluation), so the two round
differently: they differ by some 4e-14 m/s after 100,000 steps, and 1e-9 m/s leaves that room
four orders of magnitude while staying far below anything a requirement looks at. Targets: mbd at most 1.0x the hand loop, at least 10x
faster than python-control. Usage: ``python benchmarks/mil_speed.py [--repeat N]``.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

# the project folder: models/ is project data, not installed (run as python benchmarks/<name>.py)
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from models import cruise_control as cc  # noqa: E402
from timing import interleaved  # noqa: E402

T_END = 100.0
H = 1e-3          # plant RK4 step
TS = 0.01         # controller period
SUB = 10          # RK4 substeps per controller period
V0 = 20.0


def _params():
    p = cc.VEHICLE
    return (p["m"], p["g"], p["Cr"], p["Cd"], p["rho"], p["A"], p["Tm"], p["wm"], p["beta"],
            cc.GEAR_RATIOS[cc.GEAR])


def hand_loop() -> tuple[list[float], list[float], list[float], list[float]]:
    """The closed loop as a person writes it for speed; returns the logs of v, v_ref, throttle
    and grade, one value per millisecond (grade is level: its log is filled once)."""
    m, g, Cr, Cd, rho, A, Tm, wm, beta, an = _params()
    c_u = an * Tm / m                # throttle -> acceleration at full torque
    c_w = an / wm                    # speed -> engine speed / peak-torque speed
    c_r = g * Cr                     # rolling resistance
    c_d = 0.5 * rho * Cd * A / m     # aerodynamic drag
    kp, ts_ki, ts_kaw = cc.KP, TS * cc.KI, TS * cc.KAW
    step_time, vr0, vr1 = cc.SET_SPEED_STEP
    k_step = round(step_time / H)    # the set-speed step, in ticks
    hh, h6 = 0.5 * H, H / 6.0
    n = round(T_END / H)
    log_v, log_r, log_u, log_g = [0.0] * (n + 1), [0.0] * (n + 1), [0.0] * (n + 1), [0.0] * (n + 1)
    v, integ, u, e, un = V0, cc.equilibrium_throttle(V0), 0.0, 0.0, 0.0
    for k in range(n + 1):
        vr = vr1 if k >= k_step else vr0
        tick = k % SUB == 0
        if tick:
            e = vr - v
            un = kp * e + integ
            u = 0.0 if un < 0.0 else (1.0 if un > 1.0 else un)
        log_v[k] = v
        log_r[k] = vr
        log_u[k] = u
        if k == n:
            break
        if tick:
            integ += ts_ki * e + ts_kaw * (u - un)
        cu = c_u * u
        w = c_w * v - 1.0
        k1 = cu * (1.0 - beta * w * w) - (c_r if v > 0.0 else (-c_r if v < 0.0 else 0.0)) \
            - c_d * v * (v if v >= 0.0 else -v)
        x = v + hh * k1
        w = c_w * x - 1.0
        k2 = cu * (1.0 - beta * w * w) - (c_r if x > 0.0 else (-c_r if x < 0.0 else 0.0)) \
            - c_d * x * (x if x >= 0.0 else -x)
        x = v + hh * k2
        w = c_w * x - 1.0
        k3 = cu * (1.0 - beta * w * w) - (c_r if x > 0.0 else (-c_r if x < 0.0 else 0.0)) \
            - c_d * x * (x if x >= 0.0 else -x)
        x = v + H * k3
        w = c_w * x - 1.0
        k4 = cu * (1.0 - beta * w * w) - (c_r if x > 0.0 else (-c_r if x < 0.0 else 0.0)) \
            - c_d * x * (x if x >= 0.0 else -x)
        v += h6 * (k1 + 2.0 * (k2 + k3) + k4)
    return log_v, log_r, log_u, log_g


def hand_arrays() -> tuple[np.ndarray, ...]:
    """:func:`hand_loop` and its logs as numpy arrays, with the time column (what a SimResult holds)."""
    logs = hand_loop()
    n = len(logs[0])
    return (np.arange(n, dtype=np.float64) / 1000.0,) + tuple(np.fromiter(log, np.float64, n) for log in logs)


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
    ap.add_argument("--repeat", type=int, default=9, help="rounds of runs; the best of each variant is kept")
    args = ap.parse_args(argv)
    sc = cc.SCENARIOS["set_speed_step"]
    t0 = time.perf_counter()
    sim = Simulator(sc.build(), mode="float", dt=sc.dt)
    compile_s = time.perf_counter() - t0
    n = sim.n_ticks(T_END)
    (t_hand, hand), (t_loop, _), (t_hand_np, _), (t_mbd, res) = interleaved(
        [hand_loop, lambda: sim.compiled.run(n), hand_arrays, lambda: sim.run(T_END)], args.repeat)
    (t_ct, v_ct), = interleaved([python_control], max(1, args.repeat // 9))
    v_hand = np.asarray(hand[0])
    v_mbd = res["v"]
    print(f"cruise-control set-speed step, {T_END:g} s, plant RK4 {H * 1e3:g} ms, PI {TS * 1e3:g} ms")
    print("  (mbd and the hand loop both log v, v_ref, throttle and grade every 1 ms)")
    print(f"  {'variant':<40}{'wall [s]':>10}{'ratio':>9}")
    for name, t, base in (("hand loop, lists (base)", t_hand, t_hand), ("mbd generated loop, lists", t_loop, t_hand),
                          ("hand loop + numpy arrays (base)", t_hand_np, t_hand_np),
                          ("mbd Simulator.run (a SimResult)", t_mbd, t_hand_np), ("python-control", t_ct, t_hand_np)):
        print(f"  {name:<40}{t:>10.4f}{t / base:>8.2f}x")
    print(f"  mbd compile (once, not in the ratio): {compile_s:.3f} s")
    print(f"mbd MIL-float / hand loop = {t_loop / t_hand:.2f}x (the loops; target <= 1.0)")
    print(f"mbd MIL-float / hand loop = {t_mbd / t_hand_np:.2f}x (with the result arrays; target <= 1.0)")
    print(f"python-control / mbd = {t_ct / t_mbd:.1f}x (target >= 10)")
    whole = float(np.max(np.abs(v_mbd - v_hand)))
    thr = float(np.max(np.abs(res["throttle"] - np.asarray(hand[2]))))
    same_ref = np.array_equal(res["v_ref"], np.asarray(hand[1])) and np.array_equal(res["grade"], np.asarray(hand[3]))
    ct = float(np.max(np.abs(v_ct - v_hand[::SUB])))
    print(f"final speed: hand {v_hand[-1]:.12f}, mbd {v_mbd[-1]:.12f}, python-control {v_ct[-1]:.12f} m/s")
    print(f"mbd vs hand loop, every 1 ms: max |v diff| = {whole:.3e} m/s, max |throttle diff| = {thr:.3e} "
          f"(required <= 1e-9); v_ref and grade logs identical: {same_ref}")
    print(f"python-control vs hand loop at the 10 ms ticks: max |v diff| = {ct:.3e} m/s (required <= 1e-9)")
    ok = same_ref and whole <= 1e-9 and thr <= 1e-9 and ct <= 1e-9
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
