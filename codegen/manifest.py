"""The manifest of a generated ECU folder, ``<generated>/<ecu>/manifest.json``, as data.

One :class:`Manifest` is written by ``codegen.package`` (:meth:`Manifest.to_json`) and read by
every reader (``sil.build``, ``sil.harness``, traceability) through :meth:`Manifest.from_json`,
so no reader picks string keys out of a raw dict. The JSON text is ``json.dumps`` of
:meth:`Manifest.to_dict` with two-space indentation, sorted keys, ASCII only and no NaN, and a
final newline: the same manifest always gives the same bytes.

Shape (``manifest_version`` :data:`MANIFEST_VERSION`): the ECU, its description, the generator,
the target profile (``codegen.profiles.TargetProfile.as_dict``), the base rate, a model hash over
the ECU, its profile and its components' hashes; per component its name, model path, model hash,
files, rates (step function, period and offset in seconds and in base ticks), the members of its
input, output, state and calibration structs (:class:`FieldEntry`), the runtime helpers it calls,
whether it uses floating point and its requirement traces; the scheduler's rate groups; and the
sha256, size and line count of every file of the folder.

A number that JSON cannot hold (an infinite or NaN period or calibration value) is written as its
``repr`` string (``"inf"``), as the writer always did. :meth:`Manifest.from_json` checks the JSON
types of every field and raises :class:`ManifestError` naming the file and the field; it does not
judge the values (a state ``role`` other than ``state``/``held``, a stale version): the interface
check of ``sil.build`` reports those against the model and the built code.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from mbd.errors import CodegenError

MANIFEST = "manifest.json"
#: 2: every entry of a component's ``states`` has a ``role``
MANIFEST_VERSION = 2

#: a JSON number, or the repr of a non-finite float (``"inf"``), or nothing
Number = float | int | str | None


class ManifestError(CodegenError, ValueError):
    """A manifest that does not have the manifest's shape. ``file`` is the manifest read (None
    for one parsed from text), ``field`` the JSON path of the field at fault
    (``components[0].inputs[1].ctype``)."""

    def __init__(self, message: str, file: "str | Path | None" = None, field: str | None = None):
        where = ": ".join(str(x) for x in (file, field) if x)
        super().__init__(f"{where}: {message}" if where else message)
        self.file = Path(file) if file is not None else None
        self.field = field


class _Reader:
    """Typed access to one JSON object, with errors naming the file and the field's path."""

    def __init__(self, data: Any, file: Path | None, path: str):
        if not isinstance(data, dict):
            raise ManifestError(f"must be an object, not {type(data).__name__}", file, path or None)
        self.data, self.file, self.path = data, file, path

    def _at(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, kinds: tuple[type, ...], *, optional: bool = False, nullable: bool = False,
            default: Any = None) -> Any:
        if key not in self.data:
            if optional:
                return default
            raise ManifestError("missing", self.file, self._at(key))
        value = self.data[key]
        if value is None and nullable:
            return None
        # bool is an int to Python, never to the manifest
        if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
            want = " or ".join(k.__name__ for k in kinds) + (" or null" if nullable else "")
            raise ManifestError(f"must be {want}, not {type(value).__name__} {value!r}", self.file, self._at(key))
        return value

    def objects(self, key: str) -> list["_Reader"]:
        items = self.get(key, (list,))
        return [_Reader(x, self.file, f"{self._at(key)}[{i}]") for i, x in enumerate(items)]

    def strings(self, key: str) -> tuple[str, ...]:
        items = self.get(key, (list,))
        for i, x in enumerate(items):
            if not isinstance(x, str):
                raise ManifestError(f"must be a string, not {type(x).__name__}", self.file, f"{self._at(key)}[{i}]")
        return tuple(items)

    def number(self, key: str, *, optional: bool = False) -> Number:
        """A JSON number, or one of the texts the writer gives a non-finite value ('inf',
        '-inf', 'nan': JSON has no literal for them)."""
        value = self.get(key, (float, int, str), optional=optional, nullable=True)
        if isinstance(value, str) and value not in _NON_FINITE:
            raise ManifestError(f"must be a number (or one of {', '.join(_NON_FINITE)}), not {value!r}",
                                self.file, self._at(key))
        return value



#: how the writer spells a non-finite number (repr of the float)
_NON_FINITE = ("inf", "-inf", "nan")


@dataclass(frozen=True)
class FieldEntry:
    """One member of a component's interface, state or calibration struct."""

    #: the model's name (a port name, ``<block path>/<state>``, ``<block>/<parameter>``)
    name: str
    #: the struct member's C name
    c_name: str
    ctype: str
    #: the fixed-point type name (``sfix16_En8``), None when it has none
    type: str | None
    frac: int | None
    unit: str | None
    #: the C initializer (states and calibrations only)
    init: str | None = None
    #: the real value (calibrations only)
    value: Number = None
    #: ``"state"`` or ``"held"`` (states only; None when a manifest leaves it out)
    role: str | None = None

    def to_dict(self, *, init: bool = False, value: bool = False, role: bool = False) -> dict[str, Any]:
        """The JSON object; ``init``/``value``/``role`` say whether the section has that key."""
        d: dict[str, Any] = {"name": self.name, "c_name": self.c_name, "ctype": self.ctype, "type": self.type,
                             "frac": self.frac, "unit": self.unit}
        if init:
            d["init"] = self.init
        if value:
            d["value"] = self.value
        if role and self.role is not None:
            d["role"] = self.role
        return d

    @classmethod
    def _read(cls, r: _Reader) -> "FieldEntry":
        return cls(r.get("name", (str,)), r.get("c_name", (str,)), r.get("ctype", (str,)),
                   r.get("type", (str,), nullable=True), r.get("frac", (int,), nullable=True),
                   r.get("unit", (str,), nullable=True), r.get("init", (str,), optional=True, nullable=True),
                   r.number("value", optional=True), r.get("role", (str,), optional=True, nullable=True))


@dataclass(frozen=True)
class RateEntry:
    """One step function of a component: its period and offset in seconds and in base ticks."""

    function: str
    period: Number
    offset: Number
    period_ticks: int
    offset_ticks: int

    def to_dict(self) -> dict[str, Any]:
        return {"function": self.function, "period": self.period, "offset": self.offset,
                "period_ticks": self.period_ticks, "offset_ticks": self.offset_ticks}

    @classmethod
    def _read(cls, r: _Reader) -> "RateEntry":
        return cls(r.get("function", (str,)), r.number("period"), r.number("offset", optional=True),
                   r.get("period_ticks", (int,)), r.get("offset_ticks", (int,)))


@dataclass(frozen=True)
class ComponentManifest:
    """One component of the ECU: its files, rates, struct members and traces."""

    name: str
    model_path: str
    model_sha256: str
    files: tuple[str, ...]
    rates: tuple[RateEntry, ...]
    inputs: tuple[FieldEntry, ...]
    outputs: tuple[FieldEntry, ...]
    states: tuple[FieldEntry, ...]
    calibrations: tuple[FieldEntry, ...]
    helpers: tuple[str, ...] = ()
    uses_float: bool = False
    #: block path (or the component's path) -> requirement IDs
    requirements: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    #: the struct sections, as the JSON names them
    SECTIONS = ("inputs", "outputs", "states", "calibrations")

    def fields(self, section: str) -> tuple[FieldEntry, ...]:
        """The members of ``"inputs"``, ``"outputs"``, ``"states"`` or ``"calibrations"``."""
        if section not in self.SECTIONS:
            raise ManifestError(f"no struct section {section!r}; use {', '.join(self.SECTIONS)}",
                                None, f"components.{self.name}")
        return getattr(self, section)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name, "model_path": self.model_path, "model_sha256": self.model_sha256,
            "files": list(self.files),
            "rates": [r.to_dict() for r in self.rates],
            "inputs": [f.to_dict() for f in self.inputs],
            "outputs": [f.to_dict() for f in self.outputs],
            "states": [f.to_dict(init=True, role=True) for f in self.states],
            "calibrations": [f.to_dict(init=True, value=True) for f in self.calibrations],
            "helpers": list(self.helpers), "uses_float": self.uses_float,
            "requirements": {k: list(v) for k, v in self.requirements.items()},
        }

    @classmethod
    def _read(cls, r: _Reader) -> "ComponentManifest":
        reqs = _Reader(r.get("requirements", (dict,), optional=True, default={}), r.file, r._at("requirements"))
        return cls(
            r.get("name", (str,)), r.get("model_path", (str,)), r.get("model_sha256", (str,)), r.strings("files"),
            tuple(RateEntry._read(x) for x in r.objects("rates")),
            *(tuple(FieldEntry._read(x) for x in r.objects(s)) for s in cls.SECTIONS),
            helpers=r.strings("helpers") if r.has("helpers") else (),
            uses_float=r.get("uses_float", (bool,), optional=True, default=False),
            requirements={k: reqs.strings(k) for k in reqs.data})


@dataclass(frozen=True)
class ScheduleGroup:
    """One rate group of the ECU scheduler: when it runs and the step functions it calls, in order."""

    period: Number
    offset: Number
    period_ticks: int
    offset_ticks: int
    calls: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"period": self.period, "offset": self.offset, "period_ticks": self.period_ticks,
                "offset_ticks": self.offset_ticks, "calls": list(self.calls)}

    @classmethod
    def _read(cls, r: _Reader) -> "ScheduleGroup":
        return cls(r.number("period"), r.number("offset"), r.get("period_ticks", (int,)),
                   r.get("offset_ticks", (int,)), r.strings("calls"))


@dataclass(frozen=True)
class FileEntry:
    """A file of the ECU folder (the manifest itself excepted)."""

    sha256: str
    bytes: int
    lines: int

    def to_dict(self) -> dict[str, Any]:
        return {"sha256": self.sha256, "bytes": self.bytes, "lines": self.lines}

    @classmethod
    def _read(cls, r: _Reader) -> "FileEntry":
        return cls(r.get("sha256", (str,)), r.get("bytes", (int,)), r.get("lines", (int,)))


@dataclass(frozen=True)
class Manifest:
    """``manifest.json`` of one generated ECU folder (see the module docstring)."""

    manifest_version: int
    ecu: str
    description: str
    #: ``{"name": "mbd codegen", "version": ...}``
    generator: Mapping[str, str]
    #: ``codegen.profiles.TargetProfile.as_dict()``
    profile: Mapping[str, Any]
    base_rate: Number
    model_sha256: str
    components: tuple[ComponentManifest, ...]
    schedule: tuple[ScheduleGroup, ...]
    #: file name -> its hash, size and lines, every file of the folder but the manifest
    files: Mapping[str, FileEntry]

    def component(self, name: str) -> ComponentManifest | None:
        """The component named ``name``, or None."""
        return next((c for c in self.components if c.name == name), None)

    def to_dict(self) -> dict[str, Any]:
        return {
            "manifest_version": self.manifest_version, "ecu": self.ecu, "description": self.description,
            "generator": dict(self.generator), "profile": dict(self.profile), "base_rate": self.base_rate,
            "model_sha256": self.model_sha256,
            "components": [c.to_dict() for c in self.components],
            "schedule": [g.to_dict() for g in self.schedule],
            "files": {n: f.to_dict() for n, f in self.files.items()},
        }

    def to_json(self) -> str:
        """The text of ``manifest.json`` (deterministic; see the module docstring)."""
        return json.dumps(self.to_dict(), indent=2, sort_keys=True, ensure_ascii=True, allow_nan=False) + "\n"

    @classmethod
    def from_dict(cls, data: Any, file: "str | Path | None" = None) -> "Manifest":
        """The manifest of parsed JSON; :class:`ManifestError` naming ``file`` and the field if it
        does not have the manifest's shape."""
        where = Path(file) if file is not None else None
        r = _Reader(data, where, "")
        files = _Reader(r.get("files", (dict,)), where, "files")
        return cls(
            r.get("manifest_version", (int,)), r.get("ecu", (str,)), r.get("description", (str,)),
            dict(r.get("generator", (dict,))), dict(r.get("profile", (dict,))), r.number("base_rate"),
            r.get("model_sha256", (str,)),
            tuple(ComponentManifest._read(x) for x in r.objects("components")),
            tuple(ScheduleGroup._read(x) for x in r.objects("schedule")),
            {n: FileEntry._read(_Reader(v, where, f"files.{n}")) for n, v in files.data.items()})

    @classmethod
    def from_json(cls, text: str, file: "str | Path | None" = None) -> "Manifest":
        """Parse the text of a ``manifest.json`` (``file``: where it was read, for errors)."""
        try:
            data = json.loads(text)
        except ValueError as e:
            raise ManifestError(f"not valid JSON: {e}", file) from None
        return cls.from_dict(data, file)

    @classmethod
    def read(cls, ecu_dir: "str | Path") -> "Manifest":
        """``<ecu_dir>/manifest.json``; :class:`ManifestError` if it cannot be read or parsed."""
        path = Path(ecu_dir) / MANIFEST
        try:
            text = path.read_text(encoding="ascii")
        except (OSError, UnicodeDecodeError) as e:
            raise ManifestError(f"cannot be read: {e}", path) from None
        return cls.from_json(text, path)


__all__ = ["MANIFEST", "MANIFEST_VERSION", "ComponentManifest", "FieldEntry", "FileEntry", "Manifest",
           "ManifestError", "RateEntry", "ScheduleGroup"]
