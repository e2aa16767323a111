"""Regression baselines: SIL traces stored per scenario, compared with the back-to-back rule.

``sil/baselines/<model module>/<scenario>.npz`` holds the time and the stored values of every logged
signal of a SIL run (compressed). A check compares a new run against it signal by signal with the
tolerance of :mod:`sil.compare` (``max(abs, rel * |ref|)``, from the types), and reports the first
divergence and the maximum error.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from mbd.errors import SilError
from mbd.simulate import SimResult
from sil.compare import Comparison, compare_tolerance, type_tolerance

BASELINES = Path(__file__).resolve().parent / "baselines"


def baseline_path(module: str, scenario: str, root: Path | None = None) -> Path:
    return (root or BASELINES) / module / f"{scenario}.npz"


def save_baseline(result: SimResult, module: str, scenario: str, root: Path | None = None) -> Path:
    """Write the run's traces (atomically: a temporary file, then a rename)."""
    path = baseline_path(module, scenario, root)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {"time": result.time}
    for name in result.names:
        arrays[f"stored/{name}"] = result.stored[name]
        arrays[f"real/{name}"] = result.signals[name]
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays, types=np.array([f"{n}={result.types[n].name}" for n in result.names]))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def check_baseline(result: SimResult, module: str, scenario: str, root: Path | None = None) -> Comparison:
    """Compare a run with its stored baseline (SilError if there is none or its signals differ)."""
    path = baseline_path(module, scenario, root)
    if not path.exists():
        raise SilError(f"no baseline {path} (record it with --update-baseline)")
    with np.load(path) as z:
        names = [k[len("real/"):] for k in z.files if k.startswith("real/")]
        if sorted(names) != sorted(result.names):
            raise SilError(f"{path}: baseline signals {sorted(names)} differ from the run's {sorted(result.names)}")
        if len(z["time"]) != len(result.time) or not np.array_equal(z["time"], result.time):
            raise SilError(f"{path}: the baseline's time axis differs from the run's ({len(z['time'])} vs "
                           f"{len(result.time)} samples)")
        ref = SimResult(z["time"], {n: z[f"real/{n}"] for n in names}, {n: z[f"stored/{n}"] for n in names},
                        dict(result.units), dict(result.types), "baseline", {}, result.name)
    tolerances = {n: type_tolerance(result.types[n]) for n in names}
    return compare_tolerance(ref, result, tolerances, names=("baseline", "SIL"))
