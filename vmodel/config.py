"""The project's configuration: the ``[tool.mbd]`` table of its ``pyproject.toml``.

A project is a folder holding a ``pyproject.toml``; its user modules (the model modules and the
ECU map, ``models.*`` in this repository) are imported from that folder, and every folder the
toolchain reads or writes is relative to it. :func:`load_config` finds the file in the working
directory or the nearest folder above it; without one, the working directory is the project and
every field has its default. The command line (``vmodel.cli``) is the only code that reads this
and the only code that puts the project folder on ``sys.path``: the library packages take the
ECU map and every folder as arguments.

The table, with its defaults (every path relative to the folder holding ``pyproject.toml``)::

    [tool.mbd]
    ecus = "models.ecus"              # dotted module defining ECUS: ECU name -> codegen.ecu.ECU
    models = []                       # the model modules; with exactly one, `mbd sim` / `mbd sil`
                                      # may omit it
    requirements = "requirements"     # requirement folder, one <feature>.yaml each
    generated = "generated_c"         # generated C, one folder per ECU
    baselines = "sil/baselines"       # SIL baselines, <model module>/<scenario>.npz
    build_cache = "build/sil-cache"   # cffi build cache ($MBD_SIL_CACHE overrides it)
    output = "build"                  # output root: sim/, sil/ and report/ below it

A field of the wrong type, an unknown field, or a file that is not TOML is a :class:`ConfigError`
naming the file and the field. Command-line options (``--ecus``, ``--generated``, ...) override
the table through :meth:`Config.with_overrides`.
"""
from __future__ import annotations

import dataclasses
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from codegen.ecu import ECU
from mbd.errors import MbdError, ModelError
from mbd.scenario import import_user_module

PYPROJECT = "pyproject.toml"
#: the environment variable that names the SIL build cache, above the table's ``build_cache``
CACHE_ENV = "MBD_SIL_CACHE"


class ConfigError(MbdError, ValueError):
    """The ``[tool.mbd]`` table (or a command-line override of it) is malformed. ``file`` is the
    ``pyproject.toml`` read (None for an override), ``field`` the field at fault."""

    def __init__(self, message: str, file: Path | None = None, field: str | None = None):
        if file is not None and field in ("tool", "tool.mbd"):
            where = f"{file}: [{field}]"      # the table itself, not a field of it
        elif file is not None and field:
            where = f"{file}: [tool.mbd] {field}"
        else:
            where = str(file) if file else field
        super().__init__(f"{where}: {message}" if where else message)
        self.file = file
        self.field = field


#: the table's path fields: field -> default, relative to the project folder
_PATH_DEFAULTS: dict[str, str] = {
    "requirements": "requirements",
    "generated": "generated_c",
    "baselines": "sil/baselines",
    "build_cache": "build/sil-cache",
    "output": "build",
}
DEFAULT_ECUS = "models.ecus"


@dataclass(frozen=True)
class Config:
    """Where a project's data is. Every path is absolute (made so against :attr:`root`)."""

    #: the project folder: the one holding :attr:`file`, else the working directory
    root: Path
    #: the ``pyproject.toml`` read, or None when there is none
    file: Path | None
    #: dotted name of the ECU map module (``ECUS``: ECU name -> ``codegen.ecu.ECU``)
    ecus: str = DEFAULT_ECUS
    #: dotted names of the project's model modules (may be empty)
    models: tuple[str, ...] = ()
    requirements: Path = Path(_PATH_DEFAULTS["requirements"])
    generated: Path = Path(_PATH_DEFAULTS["generated"])
    baselines: Path = Path(_PATH_DEFAULTS["baselines"])
    #: the table's ``build_cache``, or ``$MBD_SIL_CACHE`` when that is set
    build_cache: Path = Path(_PATH_DEFAULTS["build_cache"])
    #: the output root; :attr:`sim_out`, :attr:`sil_out` and :attr:`report_out` are below it
    output: Path = Path(_PATH_DEFAULTS["output"])

    @property
    def sim_out(self) -> Path:
        return self.output / "sim"

    @property
    def sil_out(self) -> Path:
        return self.output / "sil"

    @property
    def report_out(self) -> Path:
        return self.output / "report"

    def with_overrides(self, **overrides: Any) -> "Config":
        """A copy with the given fields replaced (None: keep), as the command line gives them: a
        path relative to the working directory, a module name as a dotted string."""
        changes: dict[str, Any] = {}
        for name, value in overrides.items():
            if value is None:
                continue
            if name == "ecus":
                changes[name] = _module_name(value, None, "--ecus")
            elif name in _PATH_DEFAULTS:
                changes[name] = Path(value).expanduser().absolute()
            else:
                raise ConfigError(f"no configuration field {name!r}", None, name)
        return dataclasses.replace(self, **changes)


def find_pyproject(start: Path | None = None) -> Path | None:
    """The ``pyproject.toml`` in ``start`` (default: the working directory) or the nearest folder
    above it that has one; None if there is none."""
    here = (start or Path.cwd()).absolute()
    for folder in (here, *here.parents):
        candidate = folder / PYPROJECT
        if candidate.is_file():
            return candidate
    return None


def _module_name(value: Any, file: Path | None, field: str) -> str:
    parts = value.split(".") if isinstance(value, str) else []
    if not parts or not all(p.isidentifier() for p in parts):
        raise ConfigError(f"must be a dotted module name such as 'models.ecus', not {value!r}", file, field)
    return value


def config_from_table(table: Mapping[str, Any], root: Path, file: Path | None = None,
                      environ: Mapping[str, str] | None = None) -> Config:
    """The :class:`Config` of a ``[tool.mbd]`` table whose relative paths are relative to
    ``root``. ``environ`` (default ``os.environ``) supplies ``$MBD_SIL_CACHE``."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"must be a table, not {type(table).__name__}", file, "tool.mbd")
    known = {"ecus", "models", *_PATH_DEFAULTS}
    for key in table:
        if key not in known:
            raise ConfigError(f"unknown field (the fields are {', '.join(sorted(known))})", file, str(key))
    root = root.absolute()
    ecus = _module_name(table.get("ecus", DEFAULT_ECUS), file, "ecus")
    models = table.get("models", [])
    if not isinstance(models, list):
        raise ConfigError(f"must be a list of dotted module names, not {type(models).__name__}", file, "models")
    model_names = tuple(_module_name(m, file, f"models[{i}]") for i, m in enumerate(models))
    paths: dict[str, Path] = {}
    for name, default in _PATH_DEFAULTS.items():
        value = table.get(name, default)
        if not isinstance(value, str) or not value:
            raise ConfigError(f"must be a non-empty path string, not {value!r}", file, name)
        paths[name] = root / Path(value).expanduser()
    env = os.environ if environ is None else environ
    if env.get(CACHE_ENV):
        paths["build_cache"] = Path(env[CACHE_ENV]).expanduser().absolute()
    return Config(root, file, ecus, model_names, **paths)


def load_config(start: Path | None = None, environ: Mapping[str, str] | None = None) -> Config:
    """The configuration of the project that ``start`` (default: the working directory) is in:
    the ``[tool.mbd]`` table of :func:`find_pyproject`'s file (a missing table: every default),
    or, without a file, every default relative to ``start``."""
    file = find_pyproject(start)
    if file is None:
        return config_from_table({}, (start or Path.cwd()).absolute(), None, environ)
    try:
        data = tomllib.loads(file.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"not valid TOML: {e}", file) from None
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"cannot be read: {e}", file) from None
    tool = data.get("tool", {})
    if not isinstance(tool, Mapping):
        raise ConfigError(f"must be a table, not {type(tool).__name__}", file, "tool")
    return config_from_table(tool.get("mbd", {}), file.parent, file, environ)


def load_ecu_map(module_name: str) -> dict:
    """``ECUS`` of the ECU map module ``module_name`` (imported from ``sys.path``: the command line
    puts the project folder there). Every way it can be broken is a :class:`~mbd.errors.ModelError`
    naming the module: not found, failing to import, no ``ECUS``, an ``ECUS`` that is not a dict of
    ``codegen.ecu.ECU`` by its name -- never an empty map that would read as "no components"."""
    try:
        module: ModuleType | None = import_user_module(module_name, "ECU map module")
    except ModelError as e:
        if module_name in str(e):
            raise
        # an MbdError its own code raised (an ECU built wrong): it does not say which module
        raise ModelError(f"ECU map module {module_name!r} failed to import: {e}") from None
    except MbdError as e:
        raise ModelError(f"ECU map module {module_name!r} failed to import: {type(e).__name__}: {e}") from None
    assert module is not None     # (missing_ok is False)
    ecus = getattr(module, "ECUS", None)
    if ecus is None:
        raise ModelError(f"ECU map module {module_name!r} defines no ECUS")
    if not isinstance(ecus, dict):
        raise ModelError(f"ECU map module {module_name!r}: ECUS must be a dict of ECU name -> codegen.ecu.ECU, "
                         f"not {type(ecus).__name__}")
    for name, ecu in ecus.items():
        if not isinstance(ecu, ECU):
            raise ModelError(f"ECU map module {module_name!r}: ECUS[{name!r}] is {type(ecu).__name__}, "
                             "not a codegen.ecu.ECU")
        if ecu.name != name:
            raise ModelError(f"ECU map module {module_name!r}: ECUS[{name!r}] is the ECU named {ecu.name!r}")
    return ecus


def add_project_to_path(config: Config, path: list[str]) -> None:
    """Put the project folder first on ``path`` (``sys.path``), where its user modules are
    imported from, unless it is there already."""
    root = str(config.root)
    if root not in path and os.path.abspath(root) not in (os.path.abspath(p or ".") for p in path):
        path.insert(0, root)


__all__ = ["Config", "ConfigError", "DEFAULT_ECUS", "PYPROJECT", "add_project_to_path", "config_from_table", "find_pyproject",
           "load_config", "load_ecu_map"]
