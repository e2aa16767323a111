"""SIL speed on the cruise-control set-speed step (100 s): MIL-fixed, SIL (the generated C step
called once per controller tick, the plant in Python), accelerated SIL (the whole loop in C,
with the generated ECU code), and a hand-written C loop of the same closed loop (the baseline).

Every variant runs in this process; each is compiled and built once, before timing, so the
times are of the runs. Prints wall
times and ratios; targets: SIL <= 1.5x MIL-fixed, accelerated SIL <= 1.5x the hand-written C.
Usage: ``python benchmarks/sil_speed.py [--repeat N]``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from models import cruise_control as cc
from models.ecus import ECUS
from timing import best_of

ROOT = Path(__file__).resolve().parents[1]
T_END = 100.0

HAND_LOOP = r"""
#include <stdint.h>
#include <math.h>
#include "pi_fixed.h"
/* the closed loop by hand: the same vehicle (RK4, 1 ms) and the hand-written fixed-point PI
   (10 ms, benchmarks/handwritten/pi_fixed.c), logging the speed every millisecond */
static double accel(double v, double u)
{
    const double an = 12.0, m = 1600.0, g = 9.8;
    const double w = an * v;
    const double torque = 190.0 * (1.0 - 0.4 * (w / 420.0 - 1.0) * (w / 420.0 - 1.0));
    const double sgn = v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0);
    return (an * torque * u - m * g * 0.01 * sgn - 0.5 * 1.3 * 0.32 * 2.4 * fabs(v) * v) / m;
}
int64_t hand_run(int64_t n, double *log, double u0)
{
    const pi_cal_t cal = {32768u, 33554u, 41943u};
    pi_state_t s;
    double v = 20.0, u = 0.0, h = 0.001;
    int16_t thr = 0;
    int64_t k;
    s.xi = (int32_t)lround(u0 * 16777216.0);
    for (k = 0; k <= n; ++k) {
        if (k % 10 == 0) {
            const double t = (double)k / 1000.0;
            const double vr = t >= 5.0 ? 25.0 : 20.0;
            const int16_t vq = (int16_t)lround(v * 256.0), rq = (int16_t)lround(vr * 256.0);
            pi_step(&s, &cal, rq, vq, &thr);
            u = (double)thr / 16384.0;
        }
        log[k] = v;
        if (k == n) {
            break;
        }
        {
            const double k1 = accel(v, u), k2 = accel(v + h / 2 * k1, u);
            const double k3 = accel(v + h / 2 * k2, u), k4 = accel(v + h * k3, u);
            v = v + h / 6 * (k1 + 2.0 * (k2 + k3) + k4);
        }
    }
    return k;
}
"""


def main(argv=None) -> int:
    from mbd.simulate import Simulator
    from sil import harness
    from sil.build import build_unit

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    sc = cc.SCENARIOS["set_speed_step"]
    fixed = Simulator(sc.build(), mode="fixed", dt=sc.dt)
    t_fixed, ref = best_of(lambda: fixed.run(T_END), args.repeat)
    # compiled and built once; the ECU map places the component in the checkout's generated_c/
    sil_runner = harness.prepare(sc.build(), "sil", dt=sc.dt, ecus=ECUS, generated=ROOT / "generated_c")
    acc_runner = harness.prepare(sc.build(), "sil-accelerated", dt=sc.dt, ecus=ECUS, generated=ROOT / "generated_c")
    t_sil, sil = best_of(lambda: sil_runner.run(T_END), args.repeat)
    t_acc, acc = best_of(lambda: acc_runner.run(T_END), args.repeat)
    src = (ROOT / "benchmarks" / "handwritten" / "pi_fixed.c").read_text() + HAND_LOOP
    unit = build_unit("hand", src, include_dirs=[ROOT / "benchmarks" / "handwritten"],
                      cdef="int64_t hand_run(int64_t n, double *log, double u0);")
    n = int(round(T_END / cc.DT))
    log = unit.ffi.new("double[]", n + 1)
    t_hand, _ = best_of(lambda: unit.lib.hand_run(n, log, cc.equilibrium_throttle()), args.repeat)
    hand_v = np.frombuffer(unit.ffi.buffer(log), dtype=np.float64)
    exact = all(np.array_equal(ref.stored[s], r.stored[s]) for r in (sil, acc) for s in ref.names)
    print(f"cruise-control set-speed step, {T_END:g} s, plant RK4 1 ms, PI 10 ms (builds cached)")
    for name, t in (("MIL-fixed", t_fixed), ("SIL (C step per tick)", t_sil), ("accelerated SIL (all C)", t_acc),
                    ("hand-written C loop", t_hand)):
        print(f"  {name:<26}{t:>9.4f} s")
    print(f"SIL / MIL-fixed = {t_sil / t_fixed:.2f}x (target <= 1.5)")
    print(f"accelerated SIL / hand-written C = {t_acc / t_hand:.2f}x (target <= 1.5)")
    print(f"SIL and accelerated SIL bit-exact with MIL-fixed: {exact}; hand-written final speed "
          f"{hand_v[-1]:.6f} vs MIL {ref['v'][-1]:.6f} m/s")
    return 0 if exact else 1


if __name__ == "__main__":
    sys.exit(main())
