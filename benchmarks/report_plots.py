"""What the report's plots cost: drawing every plot of a verify of the shipped requirements
(vmodel.plots.render_all: evidence, Bode/Nyquist, overlays), and writing the whole report, as
ratios to one MIL-float run of hill_4deg, measured in this process (best of 5).

    PYTHONPATH=$PWD python benchmarks/report_plots.py

A verify of the shipped requirements (no coverage) is run once first, for the plot specs.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mbd.scenario import build_scenario, load_model_module, scenarios_of  # noqa: E402
from mbd.simulate import Simulator  # noqa: E402
from vmodel.plots import render_all  # noqa: E402
from vmodel.report import write_report  # noqa: E402
from vmodel.verify import Options, verify  # noqa: E402


def best(f, n: int = 5) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    import os

    os.chdir(ROOT)
    report = verify(Options(coverage=False, report_dir=None))
    specs = [(e.plot, str(k)) for k, e in enumerate(report.evidence) if e.plot is not None]
    specs += [(s.overlay, s.name) for f in report.features for s in f.scenarios if s.overlay is not None]
    module = load_model_module("models.cruise_control")
    sc = scenarios_of(module)["hill_4deg"]

    def mil() -> None:
        Simulator(build_scenario(module, sc), mode="float", dt=sc.dt).run(sc.t_end)

    with tempfile.TemporaryDirectory() as tmp:
        base = best(mil)
        plots = best(lambda: render_all(specs))
        whole = best(lambda: write_report(report, Path(tmp) / "report", root=ROOT))
    print(f"one MIL-float run of hill_4deg: {base:.3f} s (the baseline)")
    print(f"drawing the report's {len(specs)} plots: {plots:.3f} s = {plots / base:.2f} x the baseline "
          f"({1e3 * plots / len(specs):.1f} ms a plot)")
    print(f"writing the whole report (plots, pages of the cited files, HTML, Markdown, JUnit): {whole:.3f} s = "
          f"{whole / base:.2f} x the baseline")


if __name__ == "__main__":
    main()
