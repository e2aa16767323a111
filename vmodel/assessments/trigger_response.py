"""``trigger_response``: whenever a trigger becomes true, a response within a time, held."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Mapping

import numpy as np

from vmodel.assessments.base import TraceAssessment, condition, number, register, spec, unit_of, window
from vmodel.assessments.measures import Outcome, assess_trigger_response, trigger_response_events
from vmodel.expr import Expr
from vmodel.plots import Span
from vmodel.verdicts import Evidence


@register("trigger_response")
@dataclass(frozen=True, kw_only=True)
class TriggerResponse(TraceAssessment):
    """Whenever ``trigger`` becomes true (in ``window``), ``response`` becomes true within
    ``within`` s and stays true for ``hold`` s (:func:`~vmodel.assessments.assess_trigger_response`).
    The evidence measures the longest response delay [s]; its margin is in the response's unit."""

    trigger: Expr = spec(condition, required=True)
    response: Expr = spec(condition, required=True)
    within: float = spec(number(positive=True), required=True)
    hold: float = spec(number(nonnegative=True), default=0.0)
    window: tuple[float, float] | None = spec(window)
    signal_fields = ("trigger", "response")

    def summary(self) -> str:
        win = f" in [{self.window[0]:g}, {self.window[1]:g}] s" if self.window else ""
        hold = f" and hold {self.hold:g} s" if self.hold else ""
        return f"{self.scenario}: whenever {self.trigger} becomes true{win}, {self.response} within " \
               f"{self.within:g} s{hold}"

    def outcome(self, t: np.ndarray, env: Mapping[str, np.ndarray], units: Mapping[str, str]) -> Outcome:
        return assess_trigger_response(t, self.trigger, self.response, env, self.within, self.hold, self.window,
                                       unit=unit_of(self.response, units))

    def adjust(self, ev: Evidence) -> None:
        ev.measured_unit = "s"                    # the longest response delay

    #: the marked point is the trigger whose response came latest (the outcome's worst time)
    plot_marker_words: ClassVar[str | None] = "worst trigger"
    #: (the response's robustness over the whole trace is not what decides: its value after each
    #: trigger is, and the spans show that)
    plot_margin: ClassVar[bool] = False

    def plotted_condition(self) -> Expr:
        # (the trigger's own robustness is in its own units; the worst point marks its event)
        return self.response

    def plot_spans(self, t: np.ndarray, env: Mapping[str, np.ndarray], outcome: Outcome) -> list[Span]:
        """The worst trigger's response deadline, and when it was answered and held."""
        if outcome.worst_time is None:
            return []
        t0 = outcome.worst_time
        spans = [Span(t0, t0 + self.within, f"response due (worst trigger at {t0:g} s, within {self.within:g} s)",
                      "deadline")]
        events = trigger_response_events(t, self.trigger, self.response, env, self.within, self.hold, self.window)
        k = int(np.argmin(np.abs(events.times - t0)))
        if np.isfinite(events.delays[k]):
            start = t0 + float(events.delays[k])
            spans.append(Span(start, start + self.hold, f"answered at {start:g} s, held {self.hold:g} s", "hold"))
        return spans
