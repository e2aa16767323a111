"""How long ``mbd verify`` takes on everything shipped, cold and warm (issue 5: cold < 60 s, warm
< 15 s on a 2-core machine).

* **cold**: an empty SIL build cache (``MBD_SIL_CACHE`` pointed at a fresh folder), so every cffi
  build (the default and the coverage variant of each component) is compiled;
* **warm**: the same cache again, every build taken from it.

Each is a separate ``mbd verify`` process (as a user runs it: imports, report and all), timed
from the outside. The baseline, run in the same process as the figures, is the irreducible part
of the job: MIL-float and MIL-fixed runs of every scenario of every feature, in this process;
the ratios say how much the rest of the V (codegen check, SIL builds and runs, back-to-back,
assessments, plots, coverage, report) costs on top of simulating.

Run: ``python benchmarks/verify_timing.py [--repeat N]``.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from timing import best_of  # noqa: E402

COLD_TARGET, WARM_TARGET = 60.0, 15.0


def mil_baseline() -> float:
    """MIL-float and MIL-fixed of every scenario of every feature's model."""
    from vmodel.requirements import discover, load_requirements
    from mbd.scenario import load_model_module, scenarios_of
    from mbd.simulate import Simulator

    t0 = time.perf_counter()
    for path in discover(ROOT / "requirements"):
        module = load_model_module(load_requirements(path).model)
        for sc in scenarios_of(module).values():
            for mode in ("float", "fixed"):
                Simulator(sc.build(), mode=mode, dt=sc.dt).run(sc.t_end)
    return time.perf_counter() - t0


def verify_once(cache: Path, out: Path) -> float:
    env = dict(os.environ, MBD_SIL_CACHE=str(cache))
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "vmodel.cli", "verify", "--quiet", "--out", str(out)], cwd=ROOT, env=env,
                       capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    if r.returncode != 0:
        sys.exit(f"mbd verify exited {r.returncode}:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    return elapsed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=2, help="warm runs and baseline repetitions (best of)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="mbd-verify-bench-") as tmp:
        cache, out = Path(tmp) / "cache", Path(tmp) / "report"
        cold = verify_once(cache, out)                       # the cache starts empty
        warm, _ = best_of(lambda: verify_once(cache, out), args.repeat)
    baseline, _ = best_of(mil_baseline, args.repeat)
    print(f"MIL-float + MIL-fixed of every scenario (baseline): {baseline:6.2f} s")
    print(f"mbd verify, cold (empty build cache):              {cold:6.2f} s = {cold / baseline:5.1f}x baseline; "
          f"target < {COLD_TARGET:g} s: {'met' if cold < COLD_TARGET else 'NOT met'}")
    print(f"mbd verify, warm (best of {args.repeat}):                     {warm:6.2f} s = {warm / baseline:5.1f}x baseline; "
          f"target < {WARM_TARGET:g} s: {'met' if warm < WARM_TARGET else 'NOT met'}")


if __name__ == "__main__":
    main()
