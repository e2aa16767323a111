"""A cache of the MIL and SIL runs of ``mbd verify``: a run is reused when neither the model nor
the generated code changed.

A run is one scenario in one mode (``mil-float``, ``mil-fixed``, ``sil``), simulated to its
``t_end``. Its entry is one ``<key>.npz`` file in the cache folder (``Options.run_cache_dir``;
``mbd verify`` uses ``runs/`` of the SIL build cache, i.e. ``build/sil-cache/runs`` unless
``[tool.mbd] build_cache``, ``--build-cache`` or ``$MBD_SIL_CACHE`` say otherwise, and
``--run-cache`` / ``--no-cache``).

**The key.** It is the sha256 of a JSON document holding:

* the **model hash**: the canonical form of the program the run executes, the step IR that
  ``mbd.compiler.compile_model`` makes of the scenario's diagram in that mode with the scenario's
  ``dt`` (:func:`codegen.package.canonical_program`: every block and its kind, every op with
  all its attributes and its exact constants, states with their initial values, calibrations with
  their values, rates, the base tick), plus the logged signals (names, vars, units, drivers),
  the components' boundaries and the program's name. The IR is closed and pure data: a plant's
  equations, a lookup table, a gain, a scenario's input blocks (a grade step, a set-point
  profile) are all ops of it, so any change of what is simulated changes it. A value that the
  canonical form cannot represent makes the run uncacheable (it runs, and is not stored);
* the run: ``t_end``, ``dt``, the solver, the mode;
* the **library**: the sha256 of every file of the ``mbd`` package (for SIL also of ``codegen``
  and ``sil``), so that a change of the simulator, the Python backend or the fixed-point
  arithmetic, which turn the same IR into numbers, is a miss; and the versions of Python and
  numpy;
* for a SIL run, the **generated code hash**: every file of the ECU folders of the scenario's
  components (path and contents), the build variant, and the C compiler (command, path and
  ``--version``, ``sil.build.find_compiler``).

Why the compiled program rather than the source of the model module: the source says what the
module *is*, not what it *builds*. A model reading a drive cycle from a CSV, a parameter from the
environment, or a helper from another module would change its runs with no change of its source;
the program is what was built from all of them. Compiling it costs a few milliseconds per run
(the diagram is built anyway to find the scenario's components), against the 0.1 to 1 s of the
run. The library hash is deliberately coarse (any file of the package, not only the modules a run
calls): a stale hit would be a wrong verdict, a spurious miss costs one run.

**Safety.** An entry is written to a temporary file in the cache folder and renamed into place
(``os.replace``), so a reader sees a whole entry or none, and two concurrent writers of one key
leave one of their (identical) entries. An entry that cannot be read (truncated, not a zip, a
missing array, another key's content) is a miss: it is deleted and the run is made again. A hit
is returned exactly as it was stored (the arrays, their dtypes, units, types and final states),
which is exactly what the fresh run returned.

**Size.** After a write, entries beyond :data:`MAX_BYTES` in total are deleted, least recently
used first (a hit touches its entry).

**Coverage.** The coverage of a component (``mbd verify``'s coverage build run through its
scenarios, read by gcovr) is kept too, as a folder ``coverage-<key>/`` with its figures and
gcovr's pages: its key (:meth:`RunCache.coverage_key`) is made of the SIL keys, in the coverage
build variant, of every run that feeds it, the component and gcovr's version.

Every lookup is counted (:attr:`RunCache.hits`, :attr:`RunCache.misses`) and recorded
(:attr:`RunCache.log`), so a test asserts a hit by the record, never by timing.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import shutil
import sys
import tempfile
import zipfile
from dataclasses import asdict, dataclass, field
from importlib import import_module, metadata
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from codegen.package import canonical_program
from mbd.diagnostics import DiagnosticKind, FixedPointDiagnostic
from mbd.errors import MbdError
from mbd.files import atomic_write, folder_mode
from mbd.simulate import SimResult
from mbd.types import parse_type

__all__ = ["FORMAT", "MAX_BYTES", "RunCache", "Lookup", "library_hash", "code_hash", "default_run_cache_dir"]

#: the layout of an entry and of its key; a change of either is a new format (every key changes)
FORMAT = 2
#: the cache folder's size beyond which the least recently used entries are deleted
MAX_BYTES = 1 << 30
#: the folder of the run cache inside the SIL build cache
RUNS_FOLDER = "runs"


def default_run_cache_dir(build_cache: Path) -> Path:
    """Where ``mbd verify`` keeps its runs: ``runs/`` of the SIL build cache ``build_cache``."""
    return Path(build_cache) / RUNS_FOLDER


@functools.lru_cache(maxsize=None)
def library_hash(packages: tuple[str, ...]) -> str:
    """sha256 of every file (path relative to the package, and contents) of the ``packages``
    (imported by name), byte code caches excluded. Computed once per process."""
    h = hashlib.sha256()
    for name in packages:
        root = Path(import_module(name).__file__ or "").parent
        for path in sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
            h.update(f"{name}/{path.relative_to(root).as_posix()}\0".encode("utf-8", "surrogatepass"))
            h.update(hashlib.sha256(path.read_bytes()).digest())
    return h.hexdigest()


def code_hash(folders: Iterable[Path]) -> str:
    """sha256 of every file of the ``folders`` (the ECU folders of generated C): its path below
    its folder, the folder's name, and its contents."""
    h = hashlib.sha256()
    for folder in sorted({Path(f).resolve() for f in folders}):
        for path in sorted(p for p in folder.rglob("*") if p.is_file()):
            h.update(f"{folder.name}/{path.relative_to(folder).as_posix()}\0".encode("utf-8", "surrogatepass"))
            h.update(hashlib.sha256(path.read_bytes()).digest())
    return h.hexdigest()


def _program_identity(program: Any) -> dict:
    """The model hash's document: the canonical step IR, and what it leaves out that a run logs
    (the signals, the components' boundaries, the name)."""
    from codegen.package import _canon  # the IR's canonical values: one definition for both hashes
    return {
        "program": canonical_program(program),
        "name": program.name,
        "signals": [[s.name, _canon(s.var), s.unit, s.source] for s in program.signals],
        "component_io": {path: {"inports": [[n, _canon(v)] for n, v in io.inports],
                                "outports": [[n, _canon(v)] for n, v in io.outports]}
                         for path, io in sorted(program.component_io.items())},
    }


def _digest(document: dict) -> str:
    text = json.dumps(document, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


@dataclass(frozen=True)
class Lookup:
    """One lookup of the cache: what was asked (``label``, e.g. ``cruise_control/hill_4deg
    mil-float``), its key (None: the run cannot be cached) and whether it was found."""

    label: str
    key: str | None
    hit: bool


@dataclass
class RunCache:
    """The runs in ``folder`` (None: a cache that stores nothing and finds nothing, ``--no-cache``)."""

    folder: Path | None
    max_bytes: int = MAX_BYTES
    hits: int = 0
    misses: int = 0
    #: every lookup, in order
    log: list[Lookup] = field(default_factory=list)
    #: entries that could not be read (and were deleted), by file name, with why
    corrupt: list[str] = field(default_factory=list)

    @property
    def enabled(self) -> bool:
        return self.folder is not None

    # ---------------------------------------------------------------- keys
    def mil_key(self, program: Any, *, mode: str, t_end: float, dt: float | None, solver: str = "rk4") -> str | None:
        """The key of a MIL run of ``program`` (compiled in ``mode``) to ``t_end``; None when the
        program has a value the canonical form cannot hold (then it is not cached)."""
        return self._key("mil", program, mode=mode, t_end=t_end, dt=dt, solver=solver, packages=("mbd",))

    def sil_key(self, program: Any, *, t_end: float, dt: float | None, ecu_dirs: Iterable[Path],
                variant: str = "default", implementation: str = "sil") -> str | None:
        """The key of a SIL run: ``program`` is the scenario compiled in fixed point (what the
        SIL harness compiles around the components' C), ``ecu_dirs`` the ECU folders of the
        generated C it builds."""
        from sil.build import build_environment, find_compiler
        try:
            compiler = find_compiler().as_dict()
        except MbdError:
            return None       # no compiler: the run fails on its own, and nothing is stored
        # the environment flags go into the compile (CFLAGS=-O0, -fwrapv...): a run built with
        # others is another run, as it is another build to the build cache
        return self._key("sil", program, mode=implementation, t_end=t_end, dt=dt, solver="rk4",
                         packages=("mbd", "codegen", "sil"), code=code_hash(ecu_dirs), variant=variant,
                         compiler=compiler, build_env=build_environment())

    def _key(self, kind: str, program: Any, *, mode: str, t_end: float, dt: float | None, solver: str,
             packages: tuple[str, ...], **more: Any) -> str | None:
        if self.folder is None:
            return None
        try:
            identity = _program_identity(program)
        except (MbdError, TypeError, ValueError):
            return None
        return _digest({"format": FORMAT, "kind": kind, "mode": str(mode), "t_end": repr(float(t_end)),
                        "dt": None if dt is None else repr(float(dt)), "solver": solver,
                        "model": identity, "library": library_hash(packages),
                        "python": sys.version, "numpy": np.__version__, "machine": platform.machine(), **more})

    # ---------------------------------------------------------------- entries
    def _path(self, key: str) -> Path:
        assert self.folder is not None
        return self.folder / f"{key}.npz"

    def get(self, key: str | None, label: str = "") -> SimResult | None:
        """The run stored under ``key``, or None (counted as a miss) when there is none or it
        cannot be read."""
        result = None
        if key is not None and self.folder is not None:
            path = self._path(key)
            if path.is_file():
                result = self._read(path, key)
                if result is not None:
                    try:
                        os.utime(path)             # recently used: kept longest
                    except OSError:
                        pass
        self.log.append(Lookup(label, key, result is not None))
        if result is None:
            self.misses += 1
        else:
            self.hits += 1
        return result

    def _read(self, path: Path, key: str) -> SimResult | None:
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"][()]))
                if meta.get("format") != FORMAT or meta.get("key") != key:
                    raise ValueError("the entry is not the one its name says")
                time = z["time"]
                signals: dict[str, np.ndarray] = {}
                stored: dict[str, np.ndarray] = {}
                for i, name in enumerate(meta["names"]):
                    stored[name] = z[f"stored{i}"]
                    # a float signal is one array, as the simulator returns it
                    signals[name] = z[f"signal{i}"] if f"signal{i}" in z.files else stored[name]
                types = {n: parse_type(t) for n, t in meta["types"].items()}
                finals = {k: _from_json(v) for k, v in meta["final_states"].items()}
                result = SimResult(time, signals, stored, dict(meta["units"]), types, meta["mode"], finals, meta["name"])
                # the run's fixed-point diagnostics, as the run found them (the report lists them)
                result.diagnostics = [FixedPointDiagnostic(**{**d, "kind": DiagnosticKind(d["kind"])})
                                      for d in meta["diagnostics"]]
                return result
        except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile, MbdError) as e:
            self.corrupt.append(f"{path.name}: {type(e).__name__}: {e}")
            try:
                path.unlink()
            except OSError:
                pass
            return None

    def put(self, key: str | None, result: SimResult) -> None:
        """Store ``result`` under ``key`` (nothing when the key is None or the cache is off).
        A cache folder that cannot be written is not an error: the run is simply not kept."""
        if key is None or self.folder is None:
            return
        names = list(result.signals)
        arrays: dict[str, np.ndarray] = {"time": np.asarray(result.time)}
        for i, name in enumerate(names):
            arrays[f"stored{i}"] = np.asarray(result.stored[name])
            if result.signals[name] is not result.stored[name]:
                arrays[f"signal{i}"] = np.asarray(result.signals[name])
        try:
            finals = {k: _to_json(v) for k, v in result.final_states.items()}
        except TypeError:
            return        # not representable exactly: not cached
        meta = {"format": FORMAT, "key": key, "names": names, "mode": result.mode, "name": result.name,
                "units": {n: result.units.get(n) for n in names},
                "types": {n: t.name for n, t in result.types.items()}, "final_states": finals,
                "diagnostics": [{**asdict(d), "kind": str(d.kind)} for d in result.diagnostics]}
        arrays["meta"] = np.array(json.dumps(meta, allow_nan=True))
        def write(tmp: Path) -> None:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)  # type: ignore[arg-type]  # (no key is "allow_pickle")

        try:
            # whole or not at all, with the ordinary mode (a shared cache is readable by others)
            atomic_write(self._path(key), write)
        except OSError:
            return
        self._prune()

    # ---------------------------------------------------------------- coverage
    def coverage_key(self, component: str, run_keys: Iterable[str | None]) -> str | None:
        """The key of a component's coverage made of the runs ``run_keys`` (SIL keys in the
        coverage variant, in the order they run; None if any run cannot be cached)."""
        keys = list(run_keys)
        if self.folder is None or not keys or any(k is None for k in keys):
            return None
        try:
            gcovr = metadata.version("gcovr")
        except metadata.PackageNotFoundError:
            gcovr = "unknown"
        return _digest({"format": FORMAT, "kind": "coverage", "component": component, "runs": keys,
                        "gcovr": gcovr})

    def get_coverage(self, key: str | None, label: str, into: Path) -> dict | None:
        """The figures stored under ``key`` (a dict), with gcovr's pages copied into ``into``;
        None (a miss) when there is no whole entry."""
        found = None
        if key is not None and self.folder is not None:
            entry = self.folder / f"coverage-{key}"
            try:
                meta = json.loads((entry / "figures.json").read_text())
                if meta.get("format") != FORMAT or meta.get("key") != key:
                    raise ValueError("the entry is not the one its name says")
                shutil.copytree(entry / "pages", into)
                found = meta["figures"]
                os.utime(entry)
            except FileNotFoundError:
                pass
            except (OSError, ValueError, KeyError, TypeError) as e:
                self.corrupt.append(f"{entry.name}: {type(e).__name__}: {e}")
                shutil.rmtree(entry, ignore_errors=True)
                shutil.rmtree(into, ignore_errors=True)
                found = None
        self.log.append(Lookup(label, key, found is not None))
        if found is None:
            self.misses += 1
        else:
            self.hits += 1
        return found

    def put_coverage(self, key: str | None, figures: dict, pages: Path) -> None:
        """Store a component's coverage ``figures`` and gcovr's ``pages`` (a folder) under ``key``;
        the entry appears whole or not at all (a folder renamed into place)."""
        if key is None or self.folder is None:
            return
        entry = self.folder / f"coverage-{key}"
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(dir=self.folder, prefix=".tmp-coverage-"))
            try:
                os.chmod(tmp, folder_mode())   # mkdtemp's 0700, as mkstemp's 0600 above
                shutil.copytree(pages, tmp / "pages")
                (tmp / "figures.json").write_text(json.dumps({"format": FORMAT, "key": key, "figures": figures}))
                os.rename(tmp, entry)
            except OSError:
                shutil.rmtree(tmp, ignore_errors=True)      # e.g. another process put it first
        except OSError:
            return

    def _prune(self) -> None:
        assert self.folder is not None
        try:
            entries = [(p.stat().st_mtime, p.stat().st_size, p) for p in self.folder.glob("*.npz")]
        except OSError:
            return
        total = sum(size for _, size, _ in entries)
        for _, size, path in sorted(entries, key=lambda e: e[0]):
            if total <= self.max_bytes:
                break
            try:
                path.unlink()
                total -= size
            except OSError:
                pass


def _to_json(v: Any) -> Any:
    """A final state's value (a float or an int, as ``mbd.fixpt.real`` gives it) for JSON, exact."""
    if isinstance(v, (bool, np.bool_)):
        return {"bool": bool(v)}
    if isinstance(v, (int, np.integer)):
        return {"int": int(v)}
    if isinstance(v, (float, np.floating)):
        return {"float": float(v).hex()}
    raise TypeError(f"a final state of type {type(v).__name__} is not stored")


def _from_json(v: Any) -> Any:
    if "bool" in v:
        return v["bool"]
    if "int" in v:
        return v["int"]
    return float.fromhex(v["float"])
