"""`mbd sim` end to end: one scenario simulated, written as CSV and plotted as PNG, from a fresh
process, the way a user runs it.

Each variant runs ``--repeat`` times (interleaved, the best kept), in this process's children:

* **python startup**: ``python -c pass``, the floor of any command;
* **imports**: ``python -c "import numpy, sympy, matplotlib.figure"``, what the command cannot
  avoid importing (the model is sympy, the plot is matplotlib; the trim point's solve loads only
  scipy's MINPACK extension, not ``scipy.optimize``, see ``mbd.plant._root_hybr``);
* **mbd sim**: ``python -m vmodel.cli sim models.cruise_control --scenario hill_6deg --out <tmp>``;
* with ``--before DIR`` (repeatable): the same command run from another checkout ``DIR`` (its
  working directory and ``PYTHONPATH``), e.g. the code before a change, interleaved with this
  one, so both are measured under the same load; its CSV is compared with this checkout's, byte
  for byte (a speed-up must not change a simulated bit);

and, in this process, **one MIL run** of the same scenario (model built, compiled and run, after
the imports), the work the command exists for. It prints the wall time and the CPU time (user +
system, less disturbed by other processes on a shared machine) of each, and the ratios of
`mbd sim` to the baselines. Target (issue 11): `mbd sim` under 2 s of wall time on an idle 2-core
machine. Usage: ``python benchmarks/sim_timing.py [--repeat N] [--scenario NAME] [--before DIR]...``.
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# the project folder: models/ is project data, not installed (run as python benchmarks/<name>.py)
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

ROOT = Path(__file__).resolve().parents[1]


def _child(argv: list[str], env: dict[str, str], cwd: Path = ROOT) -> tuple[float, float]:
    """(wall, cpu) seconds of one child process; a failing child stops the benchmark."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} exited {done.returncode}:\n{done.stdout}{done.stderr}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _env(root: Path) -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")])))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs per variant; the best is kept")
    ap.add_argument("--scenario", default="hill_6deg")
    ap.add_argument("--before", type=Path, action="append", default=[], metavar="DIR",
                    help="also time `mbd sim` of the checkout DIR (repeatable)")
    args = ap.parse_args(argv)
    py = sys.executable
    sim = ["-m", "vmodel.cli", "sim", "models.cruise_control", "--scenario", args.scenario, "--out"]
    floor = "imports (numpy, sympy, mpl)"
    with tempfile.TemporaryDirectory(prefix="mbd-sim-timing-") as tmp:
        outs = {"mbd sim (end to end)": Path(tmp) / "this"}
        # name -> (argv, working directory)
        variants: dict[str, tuple[list[str], Path]] = {
            "python startup": ([py, "-c", "pass"], ROOT),
            floor: ([py, "-c", "import numpy, sympy, matplotlib.figure"], ROOT),
            "mbd sim (end to end)": ([py, *sim, str(outs["mbd sim (end to end)"])], ROOT),
        }
        for i, other in enumerate(args.before):
            name = f"mbd sim of {other}"
            outs[name] = Path(tmp) / f"before{i}"
            variants[name] = ([py, *sim, str(outs[name])], other.resolve())
        best = {name: (float("inf"), float("inf")) for name in variants}
        for _ in range(max(1, args.repeat)):
            for name, (cmd, cwd) in variants.items():
                wall, cpu = _child(cmd, _env(cwd), cwd)
                best[name] = (min(best[name][0], wall), min(best[name][1], cpu))
        this = outs["mbd sim (end to end)"]
        written = sorted(p.name for p in this.iterdir())
        csv_name = f"{args.scenario}.csv"
        same = {name: (out / csv_name).read_bytes() == (this / csv_name).read_bytes()
                for name, out in outs.items() if out != this}
    # one MIL run in this process: the model built, compiled and run (imports already paid)
    from mbd.simulate import Simulator
    from models import cruise_control as cc

    sc = cc.SCENARIOS[args.scenario]
    mil = float("inf")
    for _ in range(max(1, args.repeat)):
        t0 = time.perf_counter()
        Simulator(sc.build(), mode="float", dt=sc.dt).run(sc.t_end)
        mil = min(mil, time.perf_counter() - t0)
    sim_wall, sim_cpu = best["mbd sim (end to end)"]
    print(f"mbd sim models.cruise_control --scenario {args.scenario} (wrote {', '.join(written)}); "
          f"best of {max(1, args.repeat)}, interleaved")
    width = max(38, *(len(n) + 2 for n in best))
    print(f"  {'variant':<{width}}{'wall [s]':>10}{'cpu [s]':>10}")
    for name, (wall, cpu) in best.items():
        print(f"  {name:<{width}}{wall:>10.3f}{cpu:>10.3f}")
    print(f"  {'one MIL run, in process':<{width}}{mil:>10.3f}")
    print(f"mbd sim / python startup = {sim_wall / best['python startup'][0]:.1f}x; "
          f"mbd sim / unavoidable imports = {sim_wall / best[floor][0]:.2f}x; "
          f"mbd sim / one MIL run = {sim_wall / mil:.1f}x")
    for name, identical in same.items():
        print(f"{name}: {best[name][0]:.2f} s wall -> this checkout {sim_wall / best[name][0]:.2f}x; "
              f"its {csv_name} is {'byte for byte the same' if identical else 'DIFFERENT'}")
    print(f"mbd sim end to end: {sim_wall:.2f} s wall, {sim_cpu:.2f} s cpu (target < 2 s wall on an idle machine)")
    return 0 if all(same.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
