"""The words of the V layer, defined once: verdicts, requirement levels and evidence modes.

Each is a :class:`enum.StrEnum`, so a member *is* its string: it compares equal to the text a
requirement file, a report or a test writes (``Verdict.PASS == "pass"``), formats as that text,
and needs no conversion at the edges. Everything else in ``vmodel`` imports these; nothing
spells them again.

The comparison kinds of back-to-back runs (``bit_exact``, ``tolerance``) are
:class:`sil.compare.ComparisonKind`: ``sil`` makes the comparisons, and a lower layer cannot
import this module. Its canonical spelling is ``bit_exact`` (an identifier, as every assessment
kind and metric is); "bit-exact" is only its display label (:attr:`ComparisonKind.label`).
"""
from __future__ import annotations

from enum import StrEnum

from mbd.ir import CompileMode

__all__ = ["Verdict", "PASS", "FAIL", "ERROR", "INCONCLUSIVE", "VERDICTS", "PRECEDENCE", "Level", "LEVELS", "Mode",
           "MODES", "RUN_MODES", "SIM_MODE"]


class Verdict(StrEnum):
    """The verdict of one piece of evidence. ``ERROR``: the check could not be evaluated (a SIL
    build failed, a loop function raised); it counts as a failure for the exit code.
    ``INCONCLUSIVE``: the evidence needs a tool that is not installed (the ECU's cross compiler for
    a ROM/RAM budget), which the detail names with its install command; neither a pass nor a
    failure of the requirement, but the V is not complete, so it is not a pass for the exit code
    either (``mbd verify`` exits 1)."""

    PASS = "pass"
    FAIL = "fail"
    ERROR = "error"
    INCONCLUSIVE = "inconclusive"


PASS, FAIL, ERROR, INCONCLUSIVE = Verdict.PASS, Verdict.FAIL, Verdict.ERROR, Verdict.INCONCLUSIVE
VERDICTS: tuple[Verdict, ...] = tuple(Verdict)
#: how the verdicts of a group (a requirement's evidence, a parent's children) combine: the first
#: of these present wins. An error hides what it could not evaluate, so it comes first; a failure
#: shown by some evidence is a failure whatever else could not be shown; an inconclusive piece
#: keeps the rest from being a pass.
PRECEDENCE: tuple[Verdict, ...] = (Verdict.ERROR, Verdict.FAIL, Verdict.INCONCLUSIVE, Verdict.PASS)


class Level(StrEnum):
    """Where a requirement sits on the V, from the top: a requirement refines one of its own
    level or above (system -> software -> unit)."""

    SYSTEM = "system"
    SOFTWARE = "software"
    UNIT = "unit"

    @property
    def depth(self) -> int:
        """0 for system, 1 for software, 2 for unit: a child's depth is >= its parent's."""
        return LEVELS.index(self)


#: top of the V first
LEVELS: tuple[Level, ...] = tuple(Level)


class Mode(StrEnum):
    """What a piece of evidence was produced on: a run of a scenario (the first three, the
    ``modes`` a requirement file may name), the model itself (a loop margin), the generated code
    (a code property), or the requirements that refine it (a decomposition)."""

    MIL_FLOAT = "mil-float"
    MIL_FIXED = "mil-fixed"
    SIL = "sil"
    MODEL = "model"
    CODE = "code"
    CHILDREN = "children"

    @property
    def label(self) -> str:
        """How a reader sees it in titles and plot legends: MIL-float, MIL-fixed, SIL; the others
        as they are spelled."""
        return _LABELS.get(self, self.value)

    @property
    def is_run(self) -> bool:
        """A mode a scenario is run in (and that a requirement file's ``modes`` may name)."""
        return self in RUN_MODES


_LABELS = {Mode.MIL_FLOAT: "MIL-float", Mode.MIL_FIXED: "MIL-fixed", Mode.SIL: "SIL"}

#: the modes a scenario runs in, in the order they run (and the default ``modes`` of a check)
RUN_MODES: tuple[Mode, ...] = (Mode.MIL_FLOAT, Mode.MIL_FIXED, Mode.SIL)
#: the name the requirement files and the report have always used for :data:`RUN_MODES`
MODES = RUN_MODES
#: the simulator's compile mode (``mbd.simulate.Simulator(mode=...)``) of each MIL mode
SIM_MODE: dict[Mode, CompileMode] = {Mode.MIL_FLOAT: CompileMode.FLOAT, Mode.MIL_FIXED: CompileMode.FIXED}
