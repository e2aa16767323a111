"""What ``mbd verify`` found: plain data, filled by ``vmodel.verify`` and rendered by ``vmodel.report``.

A :class:`VerifyReport` holds, per feature (one ``requirements/<feature>.yaml``), every
requirement with its place in the V (level, parent), what it traces to (block paths, and the
generated C functions at file:line), and one :class:`Evidence` per mode it is verified in; per
scenario the back-to-back comparisons and the MIL vs SIL overlay plot; per generated component its
code metrics.

Verdicts are :class:`~vmodel.vocabulary.Verdict`: ``"pass"``, ``"fail"`` or ``"error"`` (the
check could not be evaluated, e.g. a SIL build failed: it counts as a failure for the exit code).
A requirement with no evidence is *untested*.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from sil.compare import ComparisonKind
# re-exported: the report and the tests take the vocabulary from here as well
from vmodel.vocabulary import ERROR, FAIL, LEVELS, MODES, PASS, VERDICTS, Level, Mode, Verdict

__all__ = ["PASS", "FAIL", "ERROR", "VERDICTS", "LEVELS", "MODES", "Verdict", "Level", "Mode", "Evidence",
           "CodeLocation", "RequirementRecord", "ComparisonSummary", "ScenarioRun", "ComponentMetrics",
           "FeatureReport", "VerifyReport"]


@dataclass
class Evidence:
    """One check of one requirement in one mode.

    ``margin`` is the robustness: how far from violation, in ``unit`` (positive: satisfied with
    that much room; negative: violated by that much). ``worst_time`` is the time of the worst
    point in the scenario [s], when the check is over a trace. ``plot`` is a PNG (bytes) of the
    evidence, or None."""

    req_id: str
    mode: str                         # a Mode: a run mode, or "model" / "code" / "children"
    verdict: str                      # a Verdict
    kind: str                         # the assessment kind (vmodel.assessments.kinds()): always, step, ...
    detail: str                       # one line a reviewer reads: "max |v - v_ref| = 0.62 m/s < 1 m/s"
    scenario: str | None = None
    measured: float | None = None
    unit: str = ""
    margin: float | None = None
    worst_time: float | None = None
    plot: bytes | None = None
    #: the unit of ``measured`` when it differs from the margin's (a trigger-response measures
    #: its response delay in s; its margin is in the response signal's unit)
    measured_unit: str | None = None

    @property
    def measured_with_unit(self) -> str:
        return self.unit if self.measured_unit is None else self.measured_unit

    @property
    def passed(self) -> bool:
        return self.verdict == PASS


@dataclass(frozen=True)
class CodeLocation:
    """Where a block's code is in the generated C."""

    block: str                        # block path inside the component, e.g. "cruise_ctrl/pi"
    file: str                         # path relative to the project root, e.g. "generated_c/adas/cruise_ctrl.c"
    line: int
    function: str                     # e.g. "cruise_ctrl_step_10ms"


@dataclass
class RequirementRecord:
    id: str
    text: str
    level: str                        # a Level
    parent: str | None
    rationale: str
    traces: tuple[str, ...]           # block paths, relative to the scenario diagram's root
    verified_by: str                  # a one-line summary of the verification, e.g. "hill_4deg: always[5, 40] abs(v - v_ref) < 1"
    source: str = ""                  # "requirements/cruise_control.yaml:12"
    code: list[CodeLocation] = field(default_factory=list)
    evidence: list[Evidence] = field(default_factory=list)

    @property
    def untested(self) -> bool:
        return not self.evidence

    @property
    def verdict(self) -> str | None:
        """ERROR if any evidence is an error, else FAIL if any fails, else PASS; None if untested."""
        if not self.evidence:
            return None
        verdicts = {e.verdict for e in self.evidence}
        return ERROR if ERROR in verdicts else FAIL if FAIL in verdicts else PASS


@dataclass
class ComparisonSummary:
    """One back-to-back comparison of one scenario (``sil.compare``)."""

    kind: str                         # a sil.compare.ComparisonKind: "bit_exact" or "tolerance"
    reference: str                    # "MIL-fixed"
    candidate: str                    # "SIL"
    ok: bool
    table: str                        # the comparison's own text table

    @property
    def label(self) -> str:
        """The kind as the report prints it (:attr:`ComparisonKind.label`: "bit-exact"); a kind
        that is not a ComparisonKind as it is written."""
        return ComparisonKind(self.kind).label if self.kind in tuple(ComparisonKind) else str(self.kind)


@dataclass
class ScenarioRun:
    name: str
    description: str
    t_end: float
    modes: tuple[str, ...]            # the modes that ran
    comparisons: list[ComparisonSummary] = field(default_factory=list)
    overlay: bytes | None = None      # PNG: MIL-float, MIL-fixed and SIL traces on top of each other
    error: str | None = None          # why a mode could not run


@dataclass
class ComponentMetrics:
    ecu: str
    component: str
    profile: str
    c_file: str                       # relative to the project root
    lines: int                        # lines of the component's .c and .h
    rom: int | None                   # bytes on the ECU's target compiler (text + rodata + data)
    ram: int | None                   # bytes (state, inputs, outputs, calibrations, statics, deepest stack frame)
    compiler: str = ""
    statements_pct: float | None = None
    branches_pct: float | None = None
    functions: tuple[str, ...] = ()
    #: gcovr's output (coverage.html with annotated sources), copied into the report as
    #: ``coverage/<component>/``; a scratch folder the caller removes after writing the report
    coverage_dir: str | None = None


@dataclass
class FeatureReport:
    name: str                         # "cruise_control"
    model: str                        # "models.cruise_control"
    source: str                       # "requirements/cruise_control.yaml"
    title: str
    requirements: list[RequirementRecord] = field(default_factory=list)
    scenarios: list[ScenarioRun] = field(default_factory=list)

    @property
    def untested(self) -> list[RequirementRecord]:
        return [r for r in self.requirements if r.untested]


@dataclass
class VerifyReport:
    features: list[FeatureReport] = field(default_factory=list)
    components: list[ComponentMetrics] = field(default_factory=list)
    #: per ECU, the differences of ``codegen --check`` (empty: up to date)
    codegen: dict[str, list[str]] = field(default_factory=dict)
    #: wall-clock seconds per stage ("MIL", "codegen", "SIL build", ...) and "total"
    timings: dict[str, float] = field(default_factory=dict)
    started: str = ""                 # ISO 8601 time of the run
    tool_version: str = ""
    #: what went wrong outside the checks (a coverage build that failed): shown, not a verdict
    notes: list[str] = field(default_factory=list)
    #: a partial run (``mbd verify --requirement/--scenario/--mode``): the filter and what it
    #: covers; empty for the full V
    selection: str = ""
    #: how many MIL and SIL runs came from the run cache (``vmodel.runcache``); empty without it
    run_cache: str = ""

    @property
    def evidence(self) -> list[Evidence]:
        return [e for f in self.features for r in f.requirements for e in r.evidence]

    @property
    def untested(self) -> list[RequirementRecord]:
        return [r for f in self.features for r in f.untested]

    @property
    def ok(self) -> bool:
        """Everything passed: every piece of evidence, every comparison, generated code current,
        and no requirement left untested (a requirement nothing checked has not passed)."""
        return (all(e.passed for e in self.evidence) and not self.untested
                and all(c.ok for f in self.features for s in f.scenarios for c in s.comparisons)
                and not any(s.error for f in self.features for s in f.scenarios)
                and not any(self.codegen.values()))
