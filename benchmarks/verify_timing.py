"""How long ``mbd verify`` takes on everything shipped: cold, warm, and for one requirement, as
ratios to one MIL run of that requirement's scenario; optionally against an older checkout.

Issue 11's budget on a 2-core machine: a warm full ``mbd verify`` under 15 s, a warm single
requirement (``mbd verify --requirement CC-SYS-001``) under 5 s; issue 5's: cold under 60 s.

* **cold**: an empty SIL build cache (``MBD_SIL_CACHE`` pointed at a fresh folder; the run cache
  is ``runs/`` inside it, so it is empty too): every cffi build is compiled and every MIL and SIL
  run is made;
* **warm**: the same caches again: builds and runs are taken from them (best of ``--repeat``);
* **warm, --no-cache**: the builds from the cache, every run made again (what the run cache saves);
* **single requirement**: ``--requirement CC-SYS-001``, warm.

Each is a separate ``mbd verify --quiet`` process (as a user runs it: imports, report and all),
timed from the outside. The baseline, measured in this process, is one MIL-float run of the
requirement's scenario (``hill_4deg``: building its diagram, compiling and simulating it), the
irreducible unit of the job; each figure is also given as a multiple of it.

``--before DIR`` times the same commands in another checkout (e.g. a worktree at an older commit),
in this same run: ``python -m vmodel.cli verify`` with the working directory and ``PYTHONPATH`` at
DIR, with caches of its own. A checkout without ``--requirement`` runs its full verify for the
single-requirement figure (what a user of it had to run), which the table says.

Run: ``python benchmarks/verify_timing.py [--repeat N] [--before DIR]``.
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from timing import best_of  # noqa: E402

COLD_TARGET, WARM_TARGET, SINGLE_TARGET = 60.0, 15.0, 5.0


def mil_baseline(scenario: str, repeat: int) -> float:
    """One MIL-float run of ``scenario`` of the shipped model: build, compile, simulate (best of
    ``repeat``; the model module is imported once before)."""
    from mbd.scenario import build_scenario, get_scenario, load_model_module
    from mbd.simulate import Simulator

    module = load_model_module("models.cruise_control")
    sc = get_scenario(module, scenario)
    Simulator(build_scenario(module, sc), mode="float", dt=sc.dt).run(sc.t_end)   # warm the imports

    def once() -> None:
        Simulator(build_scenario(module, sc), mode="float", dt=sc.dt).run(sc.t_end)
    return best_of(once, repeat)[0]


@dataclass
class Checkout:
    """A checkout to time: its folder, its caches, and whether it knows --requirement."""

    name: str
    root: Path
    cache: Path
    out: Path
    figures: dict[str, float] = field(default_factory=dict)
    selects: bool = True

    def verify(self, *args: str) -> float:
        env = dict(os.environ, MBD_SIL_CACHE=str(self.cache), PYTHONPATH=str(self.root))
        cmd = [sys.executable, "-m", "vmodel.cli", "verify", "--quiet", "--out", str(self.out), *args]
        t0 = time.perf_counter()
        r = subprocess.run(cmd, cwd=self.root, env=env, capture_output=True, text=True)
        elapsed = time.perf_counter() - t0
        if r.returncode != 0:
            sys.exit(f"{self.name}: {' '.join(cmd[2:])} exited {r.returncode}:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
        return elapsed


def knows_requirement(root: Path) -> bool:
    env = dict(os.environ, PYTHONPATH=str(root))
    r = subprocess.run([sys.executable, "-m", "vmodel.cli", "verify", "--help"], cwd=root, env=env,
                       capture_output=True, text=True)
    return re.search(r"--requirement(?![\w-])", r.stdout) is not None     # not --requirements (the folder)


def measure(c: Checkout, requirement: str, repeat: int) -> None:
    c.figures["cold"] = c.verify()                               # the caches start empty
    c.figures["warm"] = best_of(lambda: c.verify(), repeat)[0]
    if c.selects:
        c.figures["warm, --no-cache"] = best_of(lambda: c.verify("--no-cache"), 1)[0]
        c.figures["single"] = best_of(lambda: c.verify("--requirement", requirement), repeat)[0]
    else:
        c.figures["single"] = c.figures["warm"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=2, help="warm runs and baseline repetitions (best of)")
    ap.add_argument("--before", metavar="DIR", help="also time the checkout in DIR (e.g. /work/before)")
    ap.add_argument("--requirement", default="CC-SYS-001", help="the single requirement (default CC-SYS-001)")
    ap.add_argument("--scenario", default="hill_4deg", help="its scenario, the baseline's (default hill_4deg)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="mbd-verify-bench-") as tmp:
        checkouts = [Checkout("after", ROOT, Path(tmp) / "after-cache", Path(tmp) / "after-report")]
        if args.before:
            before = Path(args.before).resolve()
            checkouts.insert(0, Checkout("before", before, Path(tmp) / "before-cache", Path(tmp) / "before-report",
                                         selects=knows_requirement(before)))
        for c in checkouts:
            measure(c, args.requirement, args.repeat)
    baseline = mil_baseline(args.scenario, args.repeat)

    print(f"baseline: one MIL-float run of {args.scenario} (build, compile, simulate), in this process: "
          f"{baseline:.3f} s")
    rows = [("cold", "mbd verify, cold (empty build and run caches)", COLD_TARGET),
            ("warm", f"mbd verify, warm (best of {args.repeat})", WARM_TARGET),
            ("warm, --no-cache", "mbd verify --no-cache, warm builds, every run made", None),
            ("single", f"mbd verify --requirement {args.requirement}, warm", SINGLE_TARGET)]
    width = max(len(label) for _, label, _ in rows)
    for c in checkouts:
        print(f"\n{c.name}: {c.root}" + ("" if c.selects else "  (no --requirement: its single-requirement "
                                               "figure is its full verify)"))
        for key, label, target in rows:
            if key not in c.figures:
                continue
            t = c.figures[key]
            verdict = "" if target is None else f"; target < {target:g} s: {'met' if t < target else 'NOT met'}"
            print(f"  {label:<{width}}  {t:6.2f} s = {t / baseline:6.1f}x baseline{verdict}")
    if len(checkouts) == 2:
        old, new = checkouts
        print("\nbefore -> after")
        for key, label, _ in rows:
            if key in old.figures and key in new.figures:
                print(f"  {label:<{width}}  {old.figures[key]:6.2f} s -> {new.figures[key]:6.2f} s "
                      f"({old.figures[key] / new.figures[key]:.1f}x faster)")


if __name__ == "__main__":
    main()
