"""V-model requirements as data: ``requirements/<feature>.yaml``, loaded and validated.

A requirement file names its feature, the model module whose scenarios verify it, and the
requirements::

    feature: cruise_control
    title: Cruise control
    model: models.cruise_control
    requirements:
      - id: CC-SYS-001
        level: system                  # system | software | unit
        parent: null                   # the requirement this one refines (the V's decomposition)
        text: On a 4 degree hill the speed stays within 1 m/s of the set speed.
        rationale: Why the bound is what it is.
        traces: [vehicle, cruise_ctrl] # block paths below the scenario diagram's root
        verified_by:                   # one verification, a list of them, or "children"
          scenario: hill_4deg
          modes: [mil-float, mil-fixed, sil]
          assessment: always
          expr: abs(v - v_ref) < 1.0
          window: [0, 40]

The assessments (``docs/requirements.md`` lists every field):

* on a scenario's traces, in each of ``modes`` (default: all three):
  ``always`` / ``eventually`` (``expr``, optional ``window``), ``trigger_response`` (``trigger``,
  ``response``, ``within``, optional ``hold`` and ``window``), ``step`` (``signal``, ``at``,
  ``metric``, ``min``/``max``, optional ``reference``, ``band``, ``rise``);
* on the model: ``margin`` (``loop`` from the model's ``LOOPS``, ``scenario`` and ``at``, the time of
  the operating point in its MIL-float run; ``metric``, ``min``/``max``);
* equivalence of implementations: ``bit_exact`` (MIL-fixed against SIL) and ``tolerance``
  (MIL-float against SIL, within the type-derived tolerance), over ``scenarios`` (default all);
* code properties: ``no_float`` and ``rom`` / ``ram`` (``component``, ``max`` in bytes);
* decomposition: ``children`` (or ``verified_by: children``): it passes when every requirement
  naming it as ``parent`` has evidence and passes.

Files are read with ``yaml.safe_load``; the line of every field comes from composing the same
text (``yaml.compose``), so each :class:`~mbd.errors.RequirementError` names the file, the line,
the requirement ID and the field. Expressions are parsed by :mod:`vmodel.expr` into a whitelisted
tree; they are never evaluated as Python.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import ModuleType
from typing import Any, Iterator, Mapping

import yaml

from mbd.errors import ExpressionError, MbdError, RequirementError

LEVELS = ("system", "software", "unit")
MODES = ("mil-float", "mil-fixed", "sil")
SCENARIO_ASSESSMENTS = ("always", "eventually", "trigger_response", "step")
MODEL_ASSESSMENTS = ("margin",)
EQUIVALENCE_ASSESSMENTS = ("bit_exact", "tolerance")
CODE_ASSESSMENTS = ("no_float", "rom", "ram")
#: verified by the requirements that refine it: it passes when every child has evidence and passes
DECOMPOSITION_ASSESSMENTS = ("children",)
ASSESSMENTS = (SCENARIO_ASSESSMENTS + MODEL_ASSESSMENTS + EQUIVALENCE_ASSESSMENTS + CODE_ASSESSMENTS
               + DECOMPOSITION_ASSESSMENTS)
STEP_METRICS = ("rise_time", "settling_time", "overshoot", "undershoot", "peak", "peak_time",
                "steady_state_error")
MARGIN_METRICS = ("gain_margin", "phase_margin", "bandwidth")
#: an ID becomes part of C comments and file names of the report: a conservative alphabet
#: (used with fullmatch: ``$`` would accept a trailing newline)
ID_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_.-]*")
#: the largest magnitude of a number in a requirement (a bound, a time): beyond it a number is a typo
MAX_NUMBER = 1e12
#: the deepest nesting of lists and mappings in a requirement file; the format needs 6 (the file,
#: ``requirements``, a requirement, ``verified_by``, a verification, its ``window``)
MAX_NESTING = 32

_COMMON = {"assessment", "description"}
_FIELDS: dict[str, tuple[set[str], set[str]]] = {
    # assessment: (required fields, optional fields) besides _COMMON
    "always": ({"scenario", "expr"}, {"modes", "window"}),
    "eventually": ({"scenario", "expr"}, {"modes", "window"}),
    "trigger_response": ({"scenario", "trigger", "response", "within"}, {"modes", "hold", "window"}),
    "step": ({"scenario", "signal", "at", "metric"}, {"modes", "min", "max", "reference", "band", "rise"}),
    "margin": ({"scenario", "loop", "at", "metric"}, {"min", "max"}),
    "bit_exact": (set(), {"scenarios"}),
    "tolerance": (set(), {"scenarios"}),
    "no_float": ({"component"}, set()),
    "rom": ({"component", "max"}, set()),
    "ram": ({"component", "max"}, set()),
    "children": (set(), set()),
}
_REQUIREMENT_FIELDS = {"id", "text", "level", "parent", "rationale", "traces", "verified_by"}
_FILE_FIELDS = {"feature", "title", "model", "requirements"}


@dataclass(frozen=True)
class Verification:
    """One way a requirement is verified. Fields that the assessment does not use are None."""

    assessment: str
    line: int
    scenario: str | None = None
    scenarios: tuple[str, ...] = ()          # equivalence: the scenarios compared (resolved: never empty)
    modes: tuple[str, ...] = ()              # scenario assessments: the modes it runs in
    expr: Any = None                         # vmodel.expr.Expr
    trigger: Any = None
    response: Any = None
    within: float | None = None
    hold: float = 0.0
    window: tuple[float, float] | None = None
    signal: str | None = None
    at: float | None = None
    metric: str | None = None
    minimum: float | None = None
    maximum: float | None = None
    reference: str | None = None
    band: float = 0.02
    rise: tuple[float, float] = (0.1, 0.9)
    loop: str | None = None
    component: str | None = None
    description: str = ""
    #: the line of each field as written, for errors found later (against the model)
    field_lines: Mapping[str, int] = field(default_factory=dict, compare=False, hash=False)

    def line_of(self, name: str) -> int:
        return self.field_lines.get(name, self.line)

    @property
    def evidence_modes(self) -> tuple[str, ...]:
        """The modes of the evidence this verification produces: its ``modes`` for a scenario
        assessment, ``sil`` for an equivalence (the SIL run is what is compared), ``model`` for a
        margin and ``code`` for a code property."""
        if self.assessment in SCENARIO_ASSESSMENTS:
            return self.modes
        if self.assessment in EQUIVALENCE_ASSESSMENTS:
            return ("sil",)
        if self.assessment in DECOMPOSITION_ASSESSMENTS:
            return ("children",)
        return ("model",) if self.assessment in MODEL_ASSESSMENTS else ("code",)

    @property
    def signals(self) -> frozenset[str]:
        """The trace signals the assessment reads."""
        names: set[str] = set()
        for e in (self.expr, self.trigger, self.response):
            if e is not None:
                names |= set(e.names)
        names |= {n for n in (self.signal, self.reference) if n}
        return frozenset(names)

    def summary(self) -> str:
        """One line: what is checked, e.g. ``hill_4deg: always in [0, 40] s: abs(v - v_ref) < 1.0``."""
        def bound() -> str:
            parts = []
            if self.minimum is not None:
                parts.append(f">= {self.minimum:g}")
            if self.maximum is not None:
                parts.append(f"<= {self.maximum:g}")
            return " and ".join(parts)

        win = f" in [{self.window[0]:g}, {self.window[1]:g}] s" if self.window else ""
        a = self.assessment
        if a in ("always", "eventually"):
            return f"{self.scenario}: {a}{win}: {self.expr}"
        if a == "trigger_response":
            hold = f" and hold {self.hold:g} s" if self.hold else ""
            return f"{self.scenario}: whenever {self.trigger} becomes true{win}, {self.response} within " \
                   f"{self.within:g} s{hold}"
        if a == "step":
            return f"{self.scenario}: step of {self.signal} at {self.at:g} s: {self.metric} {bound()}"
        if a == "margin":
            return f"{self.scenario} at {self.at:g} s: loop {self.loop}: {self.metric} {bound()}"
        if a == "bit_exact":
            return f"MIL-fixed == SIL bit for bit on {', '.join(self.scenarios)}"
        if a == "tolerance":
            return f"MIL-float vs SIL within the type tolerance on {', '.join(self.scenarios)}"
        if a == "no_float":
            return f"no floating point in the C of {self.component}"
        if a == "children":
            return "every requirement that refines it"
        return f"{a.upper()} of {self.component} <= {self.maximum:g} B"


@dataclass(frozen=True)
class Requirement:
    id: str
    text: str
    level: str
    parent: str | None
    rationale: str
    traces: tuple[str, ...]
    verified_by: tuple[Verification, ...]
    file: str
    line: int
    field_lines: Mapping[str, int] = field(default_factory=dict, compare=False, hash=False)

    @property
    def source(self) -> str:
        return f"{self.file}:{self.line}"


@dataclass
class RequirementSet:
    """The requirements of one feature (one file)."""

    feature: str
    title: str
    model: str
    file: str
    requirements: list[Requirement] = field(default_factory=list)
    model_line: int | None = None

    def __iter__(self) -> Iterator[Requirement]:
        return iter(self.requirements)

    def by_id(self) -> dict[str, Requirement]:
        return {r.id: r for r in self.requirements}


# ===================================================================== YAML with line numbers
class _Lines:
    """Line numbers of a composed YAML document, addressed by the path of keys/indices."""

    def __init__(self, node: yaml.Node | None):
        self.node = node

    def line(self, *path: str | int) -> int | None:
        node, line = self.node, None
        if node is None:
            return None
        line = node.start_mark.line + 1
        for key in path:
            child = None
            if isinstance(node, yaml.MappingNode):
                for k, v in node.value:
                    if isinstance(k, yaml.ScalarNode) and k.value == key:
                        line, child = k.start_mark.line + 1, v
                        break
            elif isinstance(node, yaml.SequenceNode) and isinstance(key, int) and 0 <= key < len(node.value):
                child = node.value[key]
                line = child.start_mark.line + 1
            if child is None:
                return line
            node = child
        return line


class _Context:
    """Raises errors that name the file, the line, the requirement and the field."""

    def __init__(self, file: str, lines: _Lines):
        self.file, self.lines = file, lines

    def error(self, message: str, path: tuple, req_id: str | None = None, field: str | None = None) -> RequirementError:
        return RequirementError(message, self.file, self.lines.line(*path), req_id, field)


def _display(path: Path) -> str:
    try:
        return path.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return str(path)


def load_requirements(path: str | Path) -> RequirementSet:
    """Read and validate the structure of one requirement file (not yet against its model:
    :func:`check_against_model` does that).

    Lists and mappings may nest at most :data:`MAX_NESTING` deep; that is checked on the YAML
    event stream, without recursion, before anything is composed or constructed (PyYAML's
    composer and this module's checks recurse once per level)."""
    path = Path(path)
    name = _display(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise RequirementError(f"cannot read: {e.strerror or e}", name) from None
    except UnicodeDecodeError as e:
        raise RequirementError(f"not UTF-8 text: {e}", name) from None
    _refuse_deep_nesting(text, name)
    try:
        return _load_text(text, name)
    except RecursionError:
        # a backstop: the nesting is bounded above, but no recursive walk may end in a traceback
        raise RequirementError("nested too deeply to read", name) from None


def _refuse_deep_nesting(text: str, file: str) -> None:
    """Raise a RequirementError at the line of the first list or mapping nested deeper than
    :data:`MAX_NESTING`. PyYAML's parser is a state machine with an explicit stack: its event
    stream is read here without recursion."""
    depth = 0
    try:
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                depth += 1
                if depth > MAX_NESTING:
                    raise RequirementError(f"lists and mappings nested deeper than {MAX_NESTING} levels (a "
                                           f"requirement file needs 6)", file, event.start_mark.line + 1)
            elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                depth -= 1
    except yaml.YAMLError as e:
        raise _yaml_error(e, file) from None


def _load_text(text: str, name: str) -> RequirementSet:
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as e:
        raise _yaml_error(e, name) from None
    lines = _Lines(node)
    ctx = _Context(name, lines)
    # before constructing anything: an alias can make the document recursive or exponentially
    # large, and a merge key can hide a bound behind another
    _refuse_aliases_and_merges(ctx, node)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:  # e.g. a !!python/object tag, which safe_load refuses to construct
        raise _yaml_error(e, name) from None
    _refuse_duplicate_keys(ctx, lines.node, (), data)
    if not isinstance(data, dict):
        raise ctx.error("the file must be a mapping with 'feature', 'model' and 'requirements'", ())
    for key in data:
        if key not in _FILE_FIELDS:
            raise ctx.error(f"unknown field {key!r}; the fields are {', '.join(sorted(_FILE_FIELDS))}", (key,),
                            field=str(key))
    feature = _string(ctx, data, "feature", (), None, required=True)
    if not ID_PATTERN.fullmatch(feature):
        raise ctx.error(f"feature name {feature!r} must be an identifier", ("feature",), field="feature")
    model = _string(ctx, data, "model", (), None, required=True)
    title = _string(ctx, data, "title", (), None) or feature
    reqs = data.get("requirements")
    if not isinstance(reqs, list) or not reqs:
        raise ctx.error("'requirements' must be a non-empty list", ("requirements",), field="requirements")
    out = RequirementSet(feature, title, model, name, model_line=lines.line("model"))
    seen: dict[str, int] = {}
    for i, entry in enumerate(reqs):
        r = _requirement(ctx, entry, ("requirements", i))
        if r.id in seen:
            raise ctx.error(f"duplicate ID (first defined on line {seen[r.id]})", ("requirements", i, "id"),
                            r.id, "id")
        seen[r.id] = r.line
        out.requirements.append(r)
    _check_parents(ctx, out)
    return out


def _yaml_error(e: yaml.YAMLError, file: str) -> RequirementError:
    mark = getattr(e, "problem_mark", None)
    problem = getattr(e, "problem", None) or str(e)
    return RequirementError(f"not valid YAML: {problem}", file, mark.line + 1 if mark else None)


def _refuse_aliases_and_merges(ctx: _Context, root: yaml.Node | None) -> None:
    """Requirement files are plain data: anchors/aliases (``&a``, ``*a``) and merge keys (``<<``)
    are refused. A composed alias is the very node it refers to, so a node met twice is one."""
    seen: set[int] = set()
    stack = [root] if root is not None else []
    while stack:
        node = stack.pop()
        if id(node) in seen:
            raise RequirementError("YAML anchors and aliases are not allowed in requirement files (write the "
                                   "value out)", ctx.file, node.start_mark.line + 1)
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                if k.tag == "tag:yaml.org,2002:merge":
                    raise RequirementError("YAML merge keys (<<) are not allowed in requirement files", ctx.file,
                                           k.start_mark.line + 1)
                stack += [k, v]
        elif isinstance(node, yaml.SequenceNode):
            stack += list(node.value)


def _refuse_duplicate_keys(ctx: _Context, node: yaml.Node | None, path: tuple, data: Any) -> None:
    """YAML lets a mapping repeat a key and keeps the last value: two ``max:`` lines would
    silently drop one bound. Refuse it, naming both lines."""
    if isinstance(node, yaml.MappingNode):
        seen: dict[str, int] = {}
        for k, v in node.value:
            key = k.value if isinstance(k, yaml.ScalarNode) else None
            if key is not None and key in seen:
                req = None
                if len(path) >= 2 and path[0] == "requirements" and isinstance(data, dict):
                    entries = data.get("requirements")
                    if isinstance(entries, list) and path[1] < len(entries) and isinstance(entries[path[1]], dict):
                        req = entries[path[1]].get("id")
                field = ".".join(str(p) for p in path[2:] if not isinstance(p, int)) if path[:1] == ("requirements",) \
                    else ".".join(str(p) for p in path if not isinstance(p, int))
                field = f"{field}.{key}" if field else key
                raise RequirementError(f"duplicate key {key!r} (first on line {seen[key]}); YAML would keep only "
                                       "the last", ctx.file, k.start_mark.line + 1, req if isinstance(req, str) else None,
                                       field)
            if key is not None:
                seen[key] = k.start_mark.line + 1
            _refuse_duplicate_keys(ctx, v, path + (key,), data)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _refuse_duplicate_keys(ctx, item, path + (i,), data)


def _string(ctx: _Context, m: Mapping, key: str, path: tuple, req_id: str | None, *,
            required: bool = False) -> str | None:
    if key not in m or m[key] is None:
        if required:
            raise ctx.error(f"missing field {key!r}", path, req_id, key)
        return None
    v = m[key]
    if not isinstance(v, str) or not v.strip():
        raise ctx.error(f"must be a non-empty string, got {_kind(v)}", path + (key,), req_id, key)
    return v.strip()


def _kind(v: Any) -> str:
    return {bool: "a boolean", int: "a number", float: "a number", list: "a list", dict: "a mapping",
            type(None): "nothing"}.get(type(v), type(v).__name__) + (f" ({v!r})" if not isinstance(v, (list, dict)) else "")


def _number(ctx: _Context, v: Any, path: tuple, req_id: str, name: str, *, positive: bool = False,
            nonnegative: bool = False) -> float:
    if isinstance(v, str):
        try:
            float(v)
        except ValueError:
            pass
        else:  # YAML 1.1 reads 1e9 (no point) as text
            raise ctx.error(f"must be a number, got the text {v!r}: YAML needs a decimal point in an exponent "
                            f"(write {float(v)!r})", path, req_id, name)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ctx.error(f"must be a finite number, got {_kind(v)}", path, req_id, name)
    try:
        v = float(v)
    except OverflowError:  # an integer of hundreds of digits
        v = math.inf
    if not math.isfinite(v) or abs(v) > MAX_NUMBER:
        raise ctx.error(f"must be a finite number of at most {MAX_NUMBER:g} in magnitude", path, req_id, name)
    if positive and v <= 0:
        raise ctx.error(f"must be positive, got {v!r}", path, req_id, name)
    if nonnegative and v < 0:
        raise ctx.error(f"must not be negative, got {v!r}", path, req_id, name)
    return float(v)


def _requirement(ctx: _Context, entry: Any, path: tuple) -> Requirement:
    if not isinstance(entry, dict):
        raise ctx.error(f"a requirement must be a mapping, got {_kind(entry)}", path)
    rid = entry.get("id")
    if not isinstance(rid, str) or not ID_PATTERN.fullmatch(rid):
        raise ctx.error(f"missing or malformed 'id' ({rid!r}): a letter, then letters, digits, '_', '.', '-'",
                        path + ("id",) if "id" in entry else path, field="id")
    for key in entry:
        if key not in _REQUIREMENT_FIELDS:
            raise ctx.error(f"unknown field; the fields are {', '.join(sorted(_REQUIREMENT_FIELDS))}",
                            path + (key,), rid, str(key))
    text = _string(ctx, entry, "text", path, rid, required=True)
    rationale = _string(ctx, entry, "rationale", path, rid, required=True)
    level = entry.get("level")
    if level not in LEVELS:
        raise ctx.error(f"must be one of {', '.join(LEVELS)}, got {_kind(level)}",
                        path + ("level",) if "level" in entry else path, rid, "level")
    parent = entry.get("parent")
    if parent is not None and (not isinstance(parent, str) or not parent.strip()):
        raise ctx.error(f"must be a requirement ID, got {_kind(parent)}", path + ("parent",), rid, "parent")
    traces = entry.get("traces", [])
    if isinstance(traces, str):
        traces = [traces]
    if not isinstance(traces, list) or not all(isinstance(t, str) and t.strip() for t in traces):
        raise ctx.error("must be a list of block paths", path + ("traces",), rid, "traces")
    vb = entry.get("verified_by")
    if vb is None:
        raise ctx.error("missing field 'verified_by' (a requirement nothing verifies cannot pass; list it "
                        "with verified_by: [] to report it as untested)", path, rid, "verified_by")
    if vb == "children":  # the shorthand of {assessment: children}
        vb = {"assessment": "children"}
    items = vb if isinstance(vb, list) else [vb]
    vpath = path + ("verified_by",)
    verifications = tuple(_verification(ctx, v, vpath + ((i,) if isinstance(vb, list) else ()), rid)
                          for i, v in enumerate(items))
    return Requirement(rid, text, level, parent.strip() if parent else None, rationale,
                       tuple(t.strip().strip("/") for t in traces), verifications, ctx.file,
                       ctx.lines.line(*path) or 0, {str(k): ctx.lines.line(*path, k) or 0 for k in entry})


def _verification(ctx: _Context, v: Any, path: tuple, rid: str) -> Verification:
    if not isinstance(v, dict):
        raise ctx.error(f"must be a mapping, got {_kind(v)}", path, rid, "verified_by")
    kind = v.get("assessment")
    if kind not in ASSESSMENTS:
        raise ctx.error(f"unknown assessment {kind!r}; the assessments are {', '.join(ASSESSMENTS)}",
                        path + ("assessment",) if "assessment" in v else path, rid, "verified_by.assessment")
    required, optional = _FIELDS[kind]
    for key in v:
        if key not in required | optional | _COMMON:
            raise ctx.error(f"not a field of a {kind!r} assessment (its fields: "
                            f"{', '.join(sorted(required | optional | _COMMON))})", path + (key,), rid,
                            f"verified_by.{key}")
    for key in sorted(required):
        if key not in v or v[key] is None:
            raise ctx.error(f"a {kind!r} assessment needs {key!r}", path, rid, f"verified_by.{key}")

    def f(name: str) -> tuple:
        return path + (name,)

    def fname(name: str) -> str:
        return f"verified_by.{name}"

    kw: dict[str, Any] = {"assessment": kind, "line": ctx.lines.line(*path) or 0,
                          "field_lines": {str(k): ctx.lines.line(*path, k) or 0 for k in v}}
    if "description" in v:
        kw["description"] = _string(ctx, v, "description", path, rid) or ""
    for key in ("scenario", "signal", "reference", "loop", "component", "metric"):
        if key in v:
            kw[key] = _string(ctx, v, key, path, rid)
    if kind in SCENARIO_ASSESSMENTS:
        modes = v.get("modes", list(MODES))
        if isinstance(modes, str):
            modes = [modes]
        if not isinstance(modes, list) or not modes or any(m not in MODES for m in modes):
            raise ctx.error(f"must be a non-empty list of {', '.join(MODES)}, got {modes!r}", f("modes"), rid,
                            fname("modes"))
        kw["modes"] = tuple(dict.fromkeys(modes))
    if "scenarios" in v:
        sc = v["scenarios"]
        if isinstance(sc, str):
            sc = [sc]
        if not isinstance(sc, list) or not sc or not all(isinstance(s, str) for s in sc):
            raise ctx.error("must be a list of scenario names (or 'all')", f("scenarios"), rid, fname("scenarios"))
        kw["scenarios"] = tuple(sc)
    for key in ("expr", "trigger", "response"):
        if key in v:
            kw[key] = _expression(ctx, v[key], f(key), rid, fname(key))
    if "window" in v:
        w = v["window"]
        if not isinstance(w, list) or len(w) != 2:
            raise ctx.error(f"must be [t0, t1] in seconds, got {_kind(w)}", f("window"), rid, fname("window"))
        t0, t1 = (_number(ctx, x, f("window"), rid, fname("window"), nonnegative=True) for x in w)
        if t1 < t0:
            raise ctx.error(f"[t0, t1] needs t0 <= t1, got {w!r}", f("window"), rid, fname("window"))
        kw["window"] = (t0, t1)
    for key, attr, pos in (("within", "within", True), ("hold", "hold", False), ("at", "at", False),
                           ("band", "band", True)):
        if key in v:
            kw[attr] = _number(ctx, v[key], f(key), rid, fname(key), positive=pos, nonnegative=not pos)
    for key, attr in (("min", "minimum"), ("max", "maximum")):
        if key in v:
            kw[attr] = _number(ctx, v[key], f(key), rid, fname(key))
    if "rise" in v:
        r = v["rise"]
        if not isinstance(r, list) or len(r) != 2:
            raise ctx.error("must be [low, high], fractions of the step", f("rise"), rid, fname("rise"))
        lo, hi = (_number(ctx, x, f("rise"), rid, fname("rise")) for x in r)
        if not 0 <= lo < hi <= 1:
            raise ctx.error(f"needs 0 <= low < high <= 1, got {r!r}", f("rise"), rid, fname("rise"))
        kw["rise"] = (lo, hi)
    if kind in ("step", "margin") and kw.get("minimum") is None and kw.get("maximum") is None:
        raise ctx.error(f"a {kind!r} assessment needs a bound: 'min' or 'max'", path, rid, fname("max"))
    if kw.get("band", 0.02) >= 1:
        raise ctx.error(f"the settling band is a fraction of the step, below 1, got {kw['band']!r}", f("band"), rid,
                        fname("band"))
    if kind == "step" and kw["metric"] == "steady_state_error" and not kw.get("reference"):
        raise ctx.error("steady_state_error needs 'reference', the signal whose final value is the target", path,
                        rid, fname("reference"))
    if kind == "step" and kw["metric"] not in STEP_METRICS:
        raise ctx.error(f"unknown step metric {kw['metric']!r}; the metrics are {', '.join(STEP_METRICS)}",
                        f("metric"), rid, fname("metric"))
    if kind == "margin" and kw["metric"] not in MARGIN_METRICS:
        raise ctx.error(f"unknown margin metric {kw['metric']!r}; the metrics are {', '.join(MARGIN_METRICS)}",
                        f("metric"), rid, fname("metric"))
    if kind in ("rom", "ram"):
        _number(ctx, v["max"], f("max"), rid, fname("max"), positive=True)
    for key in ("expr", "trigger", "response"):
        e = kw.get(key)
        if e is not None and not e.is_predicate:
            raise ctx.error(f"{str(e)!r} is not a condition (a comparison, and/or/not)", f(key), rid, fname(key))
        if e is not None and not e.names:
            # "1 < 2" holds whatever the system does: it would pass and verify nothing
            raise ctx.error(f"{str(e)!r} reads no signal, so it says nothing about the system", f(key), rid,
                            fname(key))
    return Verification(**kw)


def _expression(ctx: _Context, text: Any, path: tuple, rid: str, name: str):
    from vmodel.expr import parse_expression

    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise ctx.error(f"must be an expression string, got {_kind(text)}", path, rid, name)
    try:
        return parse_expression(str(text))
    except ExpressionError as e:
        raise ctx.error(str(e), path, rid, name) from None


def _check_parents(ctx: _Context, rs: RequirementSet) -> None:
    ids = rs.by_id()
    index = {r.id: i for i, r in enumerate(rs.requirements)}
    parents = {r.parent for r in rs.requirements}
    for r in rs.requirements:
        if any(v.assessment == "children" for v in r.verified_by) and r.id not in parents:
            raise ctx.error("verified by its children, but no requirement names it as parent",
                            ("requirements", index[r.id], "verified_by"), r.id, "verified_by")
    for r in rs.requirements:
        if r.parent is None:
            continue
        path = ("requirements", index[r.id], "parent")
        if r.parent not in ids:
            raise ctx.error(f"the parent {r.parent!r} does not exist", path, r.id, "parent")
        if LEVELS.index(ids[r.parent].level) > LEVELS.index(r.level):
            raise ctx.error(f"a {r.level} requirement cannot refine the {ids[r.parent].level} requirement "
                            f"{r.parent} (the V decomposes system -> software -> unit)", path, r.id, "parent")
    # each chain of parents is followed once (a chain thousands long must not cost its square):
    # the first requirement, in file order, whose chain runs into a cycle is the one named
    done: set[str] = set()
    for r in rs.requirements:
        chain: list[str] = []
        on_chain: set[str] = set()
        cur: str | None = r.id
        while cur is not None and cur not in done:
            if cur in on_chain:
                loop = chain[chain.index(cur):] + [cur]
                raise ctx.error(f"a cycle of parents: {' -> '.join(loop)}",
                                ("requirements", index[r.id], "parent"), r.id, "parent")
            chain.append(cur)
            on_chain.add(cur)
            cur = ids[cur].parent
        done.update(chain)


# ===================================================================== against the model
@dataclass(frozen=True)
class ModelFacts:
    """What a requirement file may refer to, read from its model module and the ECU map."""

    scenarios: Mapping[str, Any]              # name -> mbd.scenario.Scenario
    signals: Mapping[str, frozenset[str]]     # scenario -> logged signal names
    blocks: frozenset[str]                    # block paths below the root (of the first scenario)
    loops: frozenset[str]                     # LOOPS of the model module
    components: frozenset[str]                # component names of the ECU map


def check_against_model(rs: RequirementSet, facts: ModelFacts) -> RequirementSet:
    """Every scenario, signal, loop, component and traced block a requirement names exists.
    Equivalence verifications without ``scenarios`` (or with ``all``) get every scenario."""
    fixed: list[Requirement] = []
    for r in rs.requirements:
        def err(message: str, line: int, name: str) -> RequirementError:
            return RequirementError(message, rs.file, line, r.id, name)

        for t in r.traces:
            if t not in facts.blocks:
                near = sorted(b for b in facts.blocks if b.split("/")[-1] == t.split("/")[-1])
                hint = f"; did you mean {', '.join(near)}?" if near else ""
                raise err(f"no block {t!r} in the model {rs.model}{hint}", r.field_lines.get("traces", r.line),
                          "traces")
        vs = []
        for v in r.verified_by:
            if v.scenario is not None and v.scenario not in facts.scenarios:
                raise err(f"unknown scenario {v.scenario!r}; {rs.model} has {', '.join(facts.scenarios)}",
                          v.line_of("scenario"), "verified_by.scenario")
            if v.assessment in EQUIVALENCE_ASSESSMENTS:
                names = v.scenarios or ("all",)
                if "all" in names:
                    names = tuple(facts.scenarios)
                for s in names:
                    if s not in facts.scenarios:
                        raise err(f"unknown scenario {s!r}; {rs.model} has {', '.join(facts.scenarios)}",
                                  v.line_of("scenarios"), "verified_by.scenarios")
                v = replace(v, scenarios=names)
            if v.assessment in SCENARIO_ASSESSMENTS:
                known = facts.signals[v.scenario]
                for s in sorted(v.signals):
                    if s not in known:
                        raise err(f"unknown signal {s!r} in scenario {v.scenario}; the logged signals are "
                                  f"{', '.join(sorted(known))}", v.line_of(_field_naming(v, s)),
                                  f"verified_by.{_field_naming(v, s)}")
            if v.assessment == "margin" and v.loop not in facts.loops:
                raise err(f"unknown loop {v.loop!r}; {rs.model} defines "
                          f"{', '.join(sorted(facts.loops)) or 'no LOOPS'}", v.line_of("loop"), "verified_by.loop")
            if v.component is not None and v.component not in facts.components:
                raise err(f"no ECU runs a component {v.component!r}; the components are "
                          f"{', '.join(sorted(facts.components))}", v.line_of("component"), "verified_by.component")
            if v.window is not None and v.scenario is not None and v.window[1] > facts.scenarios[v.scenario].t_end:
                raise err(f"the window ends at {v.window[1]:g} s, after the scenario's end "
                          f"({facts.scenarios[v.scenario].t_end:g} s)", v.line_of("window"), "verified_by.window")
            if v.at is not None and v.scenario is not None and (
                    v.at >= facts.scenarios[v.scenario].t_end if v.assessment == "step"
                    else v.at > facts.scenarios[v.scenario].t_end):
                raise err(f"{v.at:g} s is not inside the scenario ({facts.scenarios[v.scenario].t_end:g} s"
                          + (", and a step needs a response after it)" if v.assessment == "step" else ")"),
                          v.line_of("at"), "verified_by.at")
            vs.append(v)
        fixed.append(replace(r, verified_by=tuple(vs)))
    return RequirementSet(rs.feature, rs.title, rs.model, rs.file, fixed, rs.model_line)


def _field_naming(v: Verification, signal: str) -> str:
    """The field of ``v`` whose expression or name mentions ``signal`` (for the error's line)."""
    for name in ("expr", "trigger", "response"):
        e = getattr(v, name)
        if e is not None and signal in e.names:
            return name
    return "reference" if v.reference == signal else "signal"


def model_facts(module: ModuleType, ecus: Mapping | None = None) -> ModelFacts:
    """Scenarios, logged signals, block paths and loops of a model module; components of the ECU
    map ``ecus`` (ECU name -> ``codegen.ecu.ECU``; None: no ECU, so no component). Builds each
    scenario's diagram (no simulation)."""
    from mbd.compiler import compile_model
    from mbd.scenario import build_scenario, call_user_code, loops_of, scenarios_of

    scenarios = scenarios_of(module)
    signals: dict[str, frozenset[str]] = {}
    blocks: set[str] = set()
    for name, sc in scenarios.items():
        d = build_scenario(module, sc)
        signals[name] = frozenset(s.name for s in compile_model(d, "float").signals)
        blocks |= set(_block_paths(d, ""))
    # without an ECU map no requirement may name a component
    components = frozenset(call_user_code(e.build, f"ECU {name!r}: building a component").name
                           for name, ecu in (ecus or {}).items() for e in ecu.components)
    return ModelFacts(scenarios, signals, frozenset(blocks), frozenset(loops_of(module)), components)


def _block_paths(d, prefix: str) -> Iterator[str]:
    from mbd.diagram import Diagram

    for name, child in d.children.items():
        path = f"{prefix}{name}"
        yield path
        if isinstance(child, Diagram):
            yield from _block_paths(child, path + "/")


def discover(folder: str | Path = "requirements") -> list[Path]:
    """The requirement files of a folder, sorted by name."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RequirementError(f"no requirements folder {_display(folder)}")
    return sorted(folder.glob("*.yaml")) + sorted(folder.glob("*.yml"))


def load_feature(path: str | Path, ecus: Mapping | None = None) -> RequirementSet:
    """Load one requirement file and check it against its model module and the ECU map ``ecus``
    (:func:`model_facts`)."""
    from mbd.scenario import load_model_module

    rs = load_requirements(path)
    try:
        module = load_model_module(rs.model)
    except MbdError as e:
        raise RequirementError(str(e), rs.file, rs.model_line, None, "model") from None
    return check_against_model(rs, model_facts(module, ecus))


def component_traces(sets: list[RequirementSet], component_paths: Mapping[str, str] | None = None
                     ) -> dict[str, tuple[str, ...]]:
    """Block path (as the C backend sees it: starting at the component's name) -> requirement IDs,
    for the traceability comments of the generated C. ``component_paths`` maps an instance path in
    the scenario diagram to its component's name when they differ."""
    out: dict[str, set[str]] = {}
    component_paths = dict(component_paths or {})
    for rs in sets:
        for r in rs.requirements:
            for t in r.traces:
                path = t
                for inst, comp in component_paths.items():
                    if t == inst or t.startswith(inst + "/"):
                        path = comp + t[len(inst):]
                out.setdefault(path, set()).add(r.id)
    return {k: tuple(sorted(v)) for k, v in sorted(out.items())}


def component_instances_of(diagram) -> dict[str, str]:
    """Instance path (below the diagram's root) -> component name, of every component in it."""
    return {path: comp.name for path, comp in diagram.components().items()}


def component_instances(module: ModuleType) -> dict[str, str]:
    """Instance path (below a scenario diagram's root) -> component name, over every scenario."""
    from mbd.scenario import build_scenario, scenarios_of

    found: dict[str, str] = {}
    for sc in scenarios_of(module).values():
        found.update(component_instances_of(build_scenario(module, sc)))
    return found


def load_traces(folder: str | Path = "requirements") -> dict[str, tuple[str, ...]]:
    """The traceability map the C backend prints: block path inside a component -> the IDs of
    every requirement (of every file in ``folder``) that traces to it. An empty map when the folder
    does not exist."""
    from mbd.scenario import load_model_module

    if not Path(folder).is_dir():
        return {}
    sets = [load_requirements(p) for p in discover(folder)]
    instances: dict[str, str] = {}
    for rs in sets:
        try:
            instances.update(component_instances(load_model_module(rs.model)))
        except MbdError as e:
            raise RequirementError(str(e), rs.file, rs.model_line, None, "model") from None
    check_unique_ids(sets)
    return component_traces(sets, instances)


def check_unique_ids(sets: list[RequirementSet]) -> None:
    """A requirement ID names one requirement across every feature: the generated C and the
    report print IDs without their feature."""
    seen: dict[str, Requirement] = {}
    for rs in sets:
        for r in rs.requirements:
            if r.id in seen and seen[r.id].file != r.file:
                raise RequirementError(f"duplicate ID: also defined at {seen[r.id].source}", r.file, r.line, r.id,
                                       "id")
            seen.setdefault(r.id, r)
