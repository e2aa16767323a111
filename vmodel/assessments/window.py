"""``always`` and ``eventually``: a condition over a window of a scenario's trace."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Mapping

import numpy as np

from vmodel.assessments.base import TraceAssessment, condition, register, spec, unit_of, window
from vmodel.assessments.measures import Outcome, assess_always, assess_eventually
from vmodel.expr import Expr


@dataclass(frozen=True, kw_only=True)
class _WindowAssessment(TraceAssessment):
    expr: Expr = spec(condition, required=True)
    window: tuple[float, float] | None = spec(window)
    signal_fields = ("expr",)

    def summary(self) -> str:
        win = f" in [{self.window[0]:g}, {self.window[1]:g}] s" if self.window else ""
        return f"{self.scenario}: {self.kind}{win}: {self.expr}"

    def plotted_condition(self) -> Expr:
        return self.expr


@register("always")
@dataclass(frozen=True, kw_only=True)
class Always(_WindowAssessment):
    """``expr`` holds at every sample of the window (:func:`~vmodel.assessments.assess_always`)."""

    def outcome(self, t: np.ndarray, env: Mapping[str, np.ndarray], units: Mapping[str, str]) -> Outcome:
        return assess_always(t, self.expr, env, self.window, unit=unit_of(self.expr, units))


@register("eventually")
@dataclass(frozen=True, kw_only=True)
class Eventually(_WindowAssessment):
    """``expr`` holds at some sample of the window (:func:`~vmodel.assessments.assess_eventually`)."""

    plot_decides: ClassVar[str] = "max"      # the plot marks the best sample, the one that decides

    def outcome(self, t: np.ndarray, env: Mapping[str, np.ndarray], units: Mapping[str, str]) -> Outcome:
        return assess_eventually(t, self.expr, env, self.window, unit=unit_of(self.expr, units))
