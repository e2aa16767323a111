"""``step``: one step-response metric of a signal against bounds."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterator, Mapping

import numpy as np

from mbd.errors import RequirementError
from vmodel.assessments.base import (ModelFacts, Problem, TraceAssessment, bound_text, choice, fractions, number,
                                     register, spec, text)
from vmodel.assessments.measures import STEP_METRICS, Outcome, assess_step
from vmodel.plots import Bound, Deadline, Marker, Series, TracePlot


@register("step")
@dataclass(frozen=True, kw_only=True)
class Step(TraceAssessment):
    """A :data:`~vmodel.assessments.STEP_METRICS` metric of ``signal`` for a step at ``at`` s,
    against ``min``/``max`` (:func:`~vmodel.assessments.assess_step`). With ``reference`` the step
    goes to the reference's final value, not to wherever the response happens to end."""

    signal: str = spec(text, required=True)
    at: float = spec(number(nonnegative=True), required=True)
    metric: str = spec(choice(tuple(STEP_METRICS), "step metric"), required=True)
    minimum: float | None = spec(number(), key="min")
    maximum: float | None = spec(number(), key="max")
    reference: str | None = spec(text)
    band: float = spec(number(positive=True), default=0.02)
    rise: tuple[float, float] = spec(fractions, default=(0.1, 0.9))
    signal_fields = ("signal", "reference")

    def validate(self, problem: Callable[..., RequirementError]) -> None:
        if self.minimum is None and self.maximum is None:
            raise problem(f"a {self.kind!r} assessment needs a bound: 'min' or 'max'", "max", at_field=False)
        if self.band >= 1:
            raise problem(f"the settling band is a fraction of the step, below 1, got {self.band!r}", "band")
        if self.metric == "steady_state_error" and not self.reference:
            raise problem("steady_state_error needs 'reference', the signal whose final value is the target",
                          "reference", at_field=False)

    def check(self, facts: ModelFacts) -> Iterator[Problem]:
        yield from super().check(facts)
        if self.scenario in facts.scenarios:
            t_end = facts.scenarios[self.scenario].t_end
            if self.at >= t_end:
                yield Problem(f"{self.at:g} s is not inside the scenario ({t_end:g} s, and a step needs a "
                              "response after it)", "at")

    def summary(self) -> str:
        return f"{self.scenario}: step of {self.signal} at {self.at:g} s: {self.metric} " \
               f"{bound_text(self.minimum, self.maximum)}"

    def outcome(self, t: np.ndarray, env: Mapping[str, np.ndarray], units: Mapping[str, str]) -> Outcome:
        # with a reference, the step goes to its final value (the set speed), not to wherever the
        # response happens to end: a response settling off target must fail
        reference = float(env[self.reference][-1]) if self.reference else None
        return assess_step(t, env[self.signal], self.at, self.metric, minimum=self.minimum, maximum=self.maximum,
                           reference=reference, unit=units.get(self.signal) or "", settling_band=self.band,
                           rise_limits=self.rise, **({"y_final": reference} if reference is not None else {}))

    def plot(self, rid: str, mode: str, t: np.ndarray, env: Mapping[str, np.ndarray], units: Mapping[str, str],
             outcome: Outcome) -> TracePlot:
        """The signal and its reference, with what the metric is measured against: the settling
        band and the settling deadline (``at + max``), the overshoot or undershoot limit, the
        rise deadline, the steady-state band; the metric's point marked (the peak, the settling
        instant, the end of the rise)."""
        t = np.asarray(t, dtype=np.float64)
        y = np.asarray(env[self.signal], dtype=np.float64)
        unit = units.get(self.signal) or ""
        series = [Series(self.signal, t, y)]
        if self.reference:
            series.append(Series(self.reference, t, np.asarray(env[self.reference], dtype=np.float64), "reference"))
        before = t <= self.at
        y0 = float(y[before][-1]) if before.any() else float(y[0])
        target = float(env[self.reference][-1]) if self.reference else float(y[-1])
        step = abs(target - y0)
        up = 1.0 if target >= y0 else -1.0
        bounds: list[Bound] = []
        deadlines: list[Deadline] = []
        band = None
        what = STEP_METRICS[self.metric][0]
        if self.metric == "settling_time":
            band = (target - self.band * step, target + self.band * step, f"settling band ±{self.band:.0%} of the step")
        elif self.metric == "steady_state_error" and self.maximum is not None:
            band = (target - self.maximum, target + self.maximum, f"|steady-state error| ≤ {self.maximum:g}")
        elif self.metric == "overshoot" and self.maximum is not None:
            bounds.append(Bound(target + up * self.maximum / 100.0 * step, f"overshoot limit {self.maximum:g} %"))
        elif self.metric == "undershoot" and self.maximum is not None:
            bounds.append(Bound(y0 - up * self.maximum / 100.0 * step, f"undershoot limit {self.maximum:g} %"))
        elif self.metric == "peak":
            bounds += [Bound(b, f"peak {side} {b:g}") for side, b in (("≥", self.minimum), ("≤", self.maximum))
                       if b is not None]
        if self.metric in ("settling_time", "rise_time", "peak_time"):
            for side, limit in (("at least", self.minimum), ("at most", self.maximum)):
                if limit is not None:
                    deadlines.append(Deadline(self.at + limit, f"{what} {side} {limit:g} s (t = {self.at + limit:g} s)"))
        deadlines.append(Deadline(self.at, f"step at {self.at:g} s"))
        marker = None
        if outcome.worst_time is not None and math.isfinite(outcome.worst_time):
            k = int(np.argmin(np.abs(t - outcome.worst_time)))
            measured = "" if outcome.measured is None else f" {outcome.measured:.4g}" + \
                (f" {outcome.unit}" if outcome.unit else "")
            marker = Marker(float(t[k]), float(y[k]), f"{what}{measured} (t = {t[k]:.4g} s)",
                            "measured" if outcome.passed else "violation")
        return TracePlot(self.plot_title(rid, mode), series, passed=outcome.passed, unit=unit, bounds=bounds,
                         band=band, marker=marker, deadlines=deadlines,
                         zoom=self._zoom(t, y, target, bounds, band, marker, deadlines))

    def _zoom(self, t: np.ndarray, y: np.ndarray, target: float, bounds: list[Bound],
              band: tuple[float, float, str] | None, marker: Marker | None,
              deadlines: list[Deadline]) -> tuple[float, float, float, float] | None:
        """A close-up around the final value after the step, when what decides (the overshoot
        limit, the band) is too close to it to be seen at the scale of the step: within 3 % of
        the plot's height. It spans from the step to three times as long as the latest of the
        marked point and the deadlines took (or to the end of the trace)."""
        after = t >= self.at
        if not after.any() or not np.isfinite(y[after]).all():
            return None
        near = [b.value for b in bounds] + (list(band[:2]) if band else [])
        if not near:
            return None
        full = float(np.ptp(np.concatenate([y[np.isfinite(y)], near]))) or 1.0
        spread = max(abs(v - target) for v in near + [float(np.max(y[after])), float(np.min(y[after]))]
                     if abs(v - target) < 0.2 * full)
        if not spread or spread > 0.03 * full:
            return None
        times = [d.t for d in deadlines if d.t > self.at] + ([marker.t] if marker is not None else [])
        t1 = min(float(t[-1]), self.at + 3.0 * (max(times) - self.at)) if times and max(times) > self.at \
            else float(t[-1])
        return float(self.at), t1, target - 2.2 * spread, target + 2.2 * spread
