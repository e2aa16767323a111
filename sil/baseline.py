"""Regression baselines: SIL traces stored per scenario, compared with a new run of the same code.

``<baselines>/<model module>/<scenario>.npz`` (``[tool.mbd] baselines``, by default ``sil/baselines``) holds the time, the stored values (``stored/<name>``)
and the real values (``real/<name>``) of every logged signal of a SIL run, and each signal's type
(``types``: ``<name>=<type>``), compressed. A baseline is the same deterministic code on the same
inputs, so the check (:func:`check_baseline`, :func:`sil.compare.compare_baseline`) is not a
tolerance: the stored integers of every fixed-point, integer and boolean signal must be equal at
every sample, and a double signal (a plant output) within ``sil.compare.BASELINE_ULPS`` (4) units
in the last place, the room libm's rounding differences between machines need. A mismatch names the
signal, the time of its first differing sample and both values.

Regenerating (after an intended change of the model, the generator or the simulation semantics):
``mbd sil MODULE --update-baseline`` (every scenario, or ``--scenario NAME``) rewrites the files
through :func:`save_baseline`; review the change of the traces before committing them.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from mbd.errors import SilError
from mbd.files import atomic_write
from mbd.simulate import SimResult
from mbd.types import parse_type
from sil.compare import BASELINE_ULPS, Comparison, compare_baseline

#: the baseline folder when no ``root`` is given: ``sil/baselines`` of the working directory (the
#: command line passes the configured one, ``[tool.mbd] baselines``)
DEFAULT_BASELINES = Path("sil") / "baselines"


class BaselineError(SilError):
    """A baseline cannot be compared with a run: it is missing, or it records other signals, another
    time axis or other types than the run has (a changed model: regenerate it)."""


def baseline_path(module: str, scenario: str, root: Path | None = None) -> Path:
    """``<root>/<module>/<scenario>.npz``; ``root`` defaults to :data:`DEFAULT_BASELINES`."""
    return (Path(root) if root is not None else DEFAULT_BASELINES) / module / f"{scenario}.npz"


def save_baseline(result: SimResult, module: str, scenario: str, root: Path | None = None) -> Path:
    """Write the run's traces (atomically: a temporary file, then a rename)."""
    path = baseline_path(module, scenario, root)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {"time": result.time}
    for name in result.names:
        arrays[f"stored/{name}"] = result.stored[name]
        arrays[f"real/{name}"] = result.signals[name]
    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays, types=np.array([f"{n}={result.types[n].name}" for n in result.names]))
    atomic_write(path, write)   # the ordinary permissions, never half-written
    return path


def load_baseline(path: Path, like: SimResult) -> SimResult:
    """The run stored at ``path`` as a :class:`SimResult` (units and name taken from ``like``)."""
    with np.load(path) as z:
        names = [k[len("real/"):] for k in z.files if k.startswith("real/")]
        types = dict(entry.split("=", 1) for entry in (str(x) for x in z["types"])) if "types" in z.files else {}
        missing = [n for n in names if n not in types]
        if missing:
            raise BaselineError(f"{path}: no type recorded for {', '.join(missing)} (regenerate it with "
                                "--update-baseline)")
        return SimResult(z["time"].copy(), {n: z[f"real/{n}"].copy() for n in names},
                         {n: z[f"stored/{n}"].copy() for n in names}, {n: like.units.get(n) for n in names},
                         {n: parse_type(types[n]) for n in names}, "baseline", {}, like.name)


def check_baseline(result: SimResult, module: str, scenario: str, root: Path | None = None,
                   ulps: int = BASELINE_ULPS) -> Comparison:
    """Compare a run with its stored baseline (:func:`sil.compare.compare_baseline`): stored
    integers equal, doubles within ``ulps`` ulps. :class:`BaselineError` if there is none, or if it
    records other signals, another time axis or another type of a signal than the run."""
    path = baseline_path(module, scenario, root)
    if not path.exists():
        raise BaselineError(f"no baseline {path} (record it with `mbd sil {module} --scenario {scenario} "
                            "--update-baseline`)")
    ref = load_baseline(path, result)
    if sorted(ref.names) != sorted(result.names):
        raise BaselineError(f"{path}: baseline signals {sorted(ref.names)} differ from the run's {sorted(result.names)}")
    if len(ref.time) != len(result.time) or not np.array_equal(ref.time, result.time):
        raise BaselineError(f"{path}: the baseline's time axis differs from the run's ({len(ref.time)} vs "
                            f"{len(result.time)} samples)")
    for n in ref.names:
        if ref.types[n] != result.types[n]:
            raise BaselineError(f"{path}: signal {n} is {ref.types[n].name} in the baseline but "
                                f"{result.types[n].name} in the run")
    return compare_baseline(ref, result, ref.names, ulps, names=("baseline", result.mode.upper() or "run"))
