"""What the fixed-point diagnostics (mbd.diagnostics) cost: MIL-fixed runs of every cruise scenario
with diagnostics ``"record"`` (the instrumented closures; ``"warn"``, the default, differs only in
issuing warnings once at the end), as a ratio to the same runs with ``"off"`` (the uninstrumented
code), in this process. MIL-float is measured the same way: it has no fixed-point op in a
component, so its ratio must be 1 within noise.

Run: ``python benchmarks/diagnostics_overhead.py [--repeat N]``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from timing import best_of  # noqa: E402

from mbd.simulate import Simulator  # noqa: E402
from models.cruise_control import SCENARIOS  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    for mode in ("fixed", "float"):
        total = {"off": 0.0, "record": 0.0}
        for name, sc in SCENARIOS.items():
            sims = {d: Simulator(sc.build(), mode=mode, dt=sc.dt, diagnostics=d) for d in ("off", "record")}
            row = {d: float("inf") for d in sims}
            # interleaved, best of each: the machine's load drifts less between the two
            for _ in range(args.repeat):
                for diag, sim in sims.items():
                    row[diag] = min(row[diag], best_of(lambda: sim.run(sc.t_end), 1)[0])
            for diag in sims:
                total[diag] += row[diag]
            print(f"MIL-{mode:5} {name:16} off {row['off']:.3f} s  record {row['record']:.3f} s  "
                  f"ratio {row['record'] / row['off']:.3f}")
        print(f"MIL-{mode:5} all scenarios: diagnostics on / off = {total['record'] / total['off']:.3f}")


if __name__ == "__main__":
    main()
