"""SIL speed on the cruise-control set-speed step (100 s): MIL-fixed, SIL (the generated C step
called once per controller tick, the plant in Python), accelerated SIL (the whole loop in C,
with the generated ECU code), and the fastest hand-written C loop of the same closed loop (the
baseline).

The hand loop is what a person writes for speed: the vehicle's RK4 inlined into the loop, the
parameters folded into the few constants the equations need (no division in the loop), the
level road's zero grade left out, the hand-written fixed-point PI of
``benchmarks/handwritten/pi_fixed.c`` in the same translation unit (so the compiler may inline
it) and no logging: it returns the final speed only. It is built by ``sil.build.build_unit``
with exactly the flags of the generated build (``sil.build.COMMON_FLAGS``: ``-O2``,
``-ffp-contract=off``, ...). Accelerated SIL logs its four signals every 1 ms, the hand loop
nothing, so the ratio charges mbd its logging.

Every variant runs in this process; each is compiled and built once, before timing, so the times
are of the runs (the best of ``--repeat``, the variants interleaved). Prints wall times and
ratios; targets: SIL <= 1.5x MIL-fixed, accelerated SIL <= 1.1x the hand C loop. Checks that SIL
and accelerated SIL are bit-exact with MIL-fixed and that the hand loop's final speed agrees with
MIL-fixed's to 1e-6 m/s (its own PI rounds the speed with lround, ties away from zero, where the
model's rounds ties up; the folded constants round differently): exit 1 if not.
Usage: ``python benchmarks/sil_speed.py [--repeat N]``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

# the project folder: models/ is project data, not installed (run as python benchmarks/<name>.py)
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from models import cruise_control as cc  # noqa: E402
from timing import interleaved  # noqa: E402
from models.ecus import ECUS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
T_END = 100.0

HAND_LOOP = r"""
#include <stdint.h>
#include <math.h>
#include "pi_fixed.h"
/* the closed loop by hand, written for speed: the vehicle (RK4, 1 ms) inlined with its
   parameters folded, and the hand-written fixed-point PI (10 ms, benchmarks/handwritten/pi_fixed.c);
   no logging, the final speed only */
int64_t hand_run(int64_t n, double *final, double u0)
{
    const pi_cal_t cal = {32768u, 33554u, 41943u};
    const double c_u = 12.0 * 190.0 / 1600.0;        /* an * Tm / m */
    const double c_w = 12.0 / 420.0;                 /* an / wm */
    const double c_r = 9.8 * 0.01;                   /* g * Cr */
    const double c_d = 0.5 * 1.3 * 0.32 * 2.4 / 1600.0;  /* rho Cd A / (2 m) */
    const double beta = 0.4, h = 0.001, hh = 0.0005, h6 = 0.001 / 6.0;
    pi_state_t s;
    double v = 20.0, cu = 0.0;
    int16_t thr = 0;
    int64_t k;
    s.xi = (int32_t)lround(u0 * 16777216.0);
    for (k = 0; ; ++k) {
        if (k % 10 == 0) {
            const int16_t vq = (int16_t)lround(v * 256.0), rq = k >= 5000 ? 25 * 256 : 20 * 256;
            pi_step(&s, &cal, rq, vq, &thr);
            cu = c_u * ((double)thr * (1.0 / 16384.0));
        }
        if (k == n) {
            break;
        }
        {
            double w = c_w * v - 1.0, x;
            const double k1 = cu * (1.0 - beta * w * w) - (v > 0.0 ? c_r : (v < 0.0 ? -c_r : 0.0)) - c_d * v * fabs(v);
            x = v + hh * k1;
            w = c_w * x - 1.0;
            const double k2 = cu * (1.0 - beta * w * w) - (x > 0.0 ? c_r : (x < 0.0 ? -c_r : 0.0)) - c_d * x * fabs(x);
            x = v + hh * k2;
            w = c_w * x - 1.0;
            const double k3 = cu * (1.0 - beta * w * w) - (x > 0.0 ? c_r : (x < 0.0 ? -c_r : 0.0)) - c_d * x * fabs(x);
            x = v + h * k3;
            w = c_w * x - 1.0;
            const double k4 = cu * (1.0 - beta * w * w) - (x > 0.0 ? c_r : (x < 0.0 ? -c_r : 0.0)) - c_d * x * fabs(x);
            v += h6 * (k1 + 2.0 * (k2 + k3) + k4);
        }
    }
    final[0] = v;
    return k;
}
"""


def main(argv=None) -> int:
    from codegen.closedloop import integer_signals
    from mbd.simulate import Simulator
    from sil import harness
    from sil.build import COMMON_FLAGS, build_unit

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="rounds (x10 for the C loops); the best is kept")
    args = ap.parse_args(argv)
    sc = cc.SCENARIOS["set_speed_step"]
    fixed = Simulator(sc.build(), mode="fixed", dt=sc.dt)
    # compiled and built once; the ECU map places the component in the checkout's generated_c/
    sil_runner = harness.prepare(sc.build(), "sil", dt=sc.dt, ecus=ECUS, generated=ROOT / "generated_c")
    acc_runner = harness.prepare(sc.build(), "sil-accelerated", dt=sc.dt, ecus=ECUS, generated=ROOT / "generated_c")
    src = (ROOT / "benchmarks" / "handwritten" / "pi_fixed.c").read_text() + HAND_LOOP
    unit = build_unit("hand", src, include_dirs=[ROOT / "benchmarks" / "handwritten"],
                      cdef="int64_t hand_run(int64_t n, double *final, double u0);")
    n = int(round(T_END / cc.DT))
    final = unit.ffi.new("double[]", 1)
    u0 = cc.equilibrium_throttle()
    (t_fixed, ref), (t_sil, sil) = interleaved([lambda: fixed.run(T_END), lambda: sil_runner.run(T_END)],
                                               args.repeat)
    p = acc_runner.probe.program
    # the accelerated run's own C entry point, logging into buffers allocated once
    ffi = acc_runner.unit.ffi
    log = np.empty(len(p.signals) * (n + 1))
    ints = np.empty(max(1, len(integer_signals(p))) * (n + 1), dtype=np.int64)
    states = np.empty(max(1, len(p.states)))
    log_c, ints_c, states_c = (ffi.from_buffer("double[]", log), ffi.from_buffer("int64_t[]", ints),
                               ffi.from_buffer("double[]", states))
    run_split = acc_runner.unit.function(f"{acc_runner.unit.name}_run_split")
    (t_acc, acc), (t_hand, _), (t_loop, _) = interleaved(
        [lambda: acc_runner.run(T_END), lambda: unit.lib.hand_run(n, final, u0),
         lambda: run_split(n, log_c, ints_c, states_c)], args.repeat * 10)
    # bit for bit: the stored and the real values of every signal, and the time column
    exact = all(ref.stored[s].tobytes() == r.stored[s].tobytes() and ref[s].tobytes() == r[s].tobytes()
                and ref.time.tobytes() == r.time.tobytes() for r in (sil, acc) for s in ref.names)
    hand_v = final[0]
    print(f"cruise-control set-speed step, {T_END:g} s, plant RK4 1 ms, PI 10 ms (builds cached; "
          f"flags {' '.join(COMMON_FLAGS)})")
    for name, t in (("MIL-fixed", t_fixed), ("SIL (C step per tick)", t_sil), ("accelerated SIL (all C)", t_acc),
                    ("  its C loop alone", t_loop), ("hand C loop (no logging)", t_hand)):
        print(f"  {name:<26}{t:>9.4f} s")
    print(f"SIL / MIL-fixed = {t_sil / t_fixed:.2f}x (target <= 1.5)")
    print(f"accelerated SIL / hand C loop = {t_acc / t_hand:.2f}x (target <= 1.1; the run, its result arrays included)")
    print(f"  the C loop alone (logging into a reused buffer) / hand C loop = {t_loop / t_hand:.2f}x")
    agree = abs(hand_v - ref["v"][-1]) <= 1e-6
    print(f"SIL and accelerated SIL bit-exact with MIL-fixed: {exact}; hand loop final speed "
          f"{hand_v:.9f} vs MIL-fixed {ref['v'][-1]:.9f} m/s (agree to 1e-6: {agree})")
    return 0 if exact and agree else 1


if __name__ == "__main__":
    sys.exit(main())
