"""``margin``: a frequency-domain margin of a loop of the model, linearized at an operating point."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Iterator

import numpy as np

from mbd.errors import MbdError, RequirementError
from mbd.scenario import loops_of, operating_point, raised
from vmodel.assessments.base import (Assessment, EvaluationContext, ModelFacts, Problem, bound_text, choice,
                                     number, register, spec, text, unknown_scenario)
from vmodel.assessments.measures import MARGIN_METRICS, assess_margin, loop_margins
from vmodel.plots import LoopPlot
from vmodel.verdicts import Evidence
from vmodel.vocabulary import Mode


@register("margin")
@dataclass(frozen=True, kw_only=True)
class Margin(Assessment):
    """A :data:`~vmodel.assessments.MARGIN_METRICS` metric of the model's loop ``loop`` (its
    ``LOOPS``), built at the values of every logged signal at ``at`` s of the MIL-float run of
    ``scenario``, against ``min``/``max`` (:func:`~vmodel.assessments.assess_margin`)."""

    scenario: str = spec(text, required=True)
    loop: str = spec(text, required=True)
    at: float = spec(number(nonnegative=True), required=True)
    metric: str = spec(choice(tuple(MARGIN_METRICS), "margin metric"), required=True)
    minimum: float | None = spec(number(), key="min")
    maximum: float | None = spec(number(), key="max")

    @property
    def evidence_modes(self) -> tuple[Mode, ...]:
        return (Mode.MODEL,)

    def validate(self, problem: Callable[..., RequirementError]) -> None:
        if self.minimum is None and self.maximum is None:
            raise problem(f"a {self.kind!r} assessment needs a bound: 'min' or 'max'", "max", at_field=False)

    def check(self, facts: ModelFacts) -> Iterator[Problem]:
        if self.scenario not in facts.scenarios:
            yield unknown_scenario(facts, self.scenario, "scenario")
        if self.loop not in facts.loops:
            yield Problem(f"unknown loop {self.loop!r}; {facts.model} defines "
                          f"{', '.join(sorted(facts.loops)) or 'no LOOPS'}", "loop")
        if self.scenario in facts.scenarios and self.at > facts.scenarios[self.scenario].t_end:
            yield Problem(f"{self.at:g} s is not inside the scenario ({facts.scenarios[self.scenario].t_end:g} s)",
                          "at")

    def summary(self) -> str:
        return f"{self.scenario} at {self.at:g} s: loop {self.loop}: {self.metric} " \
               f"{bound_text(self.minimum, self.maximum)}"

    def evaluate(self, rid: str, ctx: EvaluationContext) -> list[Evidence]:
        result = ctx.runs(self.scenario)[Mode.MIL_FLOAT]
        # one rule for the point, the one mbd.scenario's loop one-liners use
        t_op, op = operating_point(result, self.at)
        try:
            loop = loops_of(ctx.model)[self.loop].build(op)
            o = assess_margin(loop, self.metric, minimum=self.minimum, maximum=self.maximum)
        except MbdError as e:
            return [self.error_evidence(rid, Mode.MODEL, str(e), self.scenario)]
        except KeyboardInterrupt:
            raise
        except BaseException as e:  # the model's own loop function failed (or called sys.exit)
            return [self.error_evidence(rid, Mode.MODEL, f"loop {self.loop!r}: {raised(e)}", self.scenario)]
        # the operating point names the evidence: one loop is checked at several
        ev = self.evidence_from(rid, Mode.MODEL, o, f"{self.scenario} at {self.at:g} s")
        point = ", ".join(f"{n} = {x:.4g}" for n, x in op.items())
        ev.detail = f"{ev.detail} (linearized at t = {t_op:g} s of MIL-float: {point})"
        if ctx.plots and self.metric in ("gain_margin", "phase_margin", "bandwidth"):
            ev.plot = self.loop_plot(rid, loop, o.passed, f"{self.scenario} at {t_op:g} s")
        return [ev]

    def loop_plot(self, rid: str, loop: Any, passed: bool, where: str) -> LoopPlot:
        """The Bode and Nyquist plot of ``loop`` (:class:`vmodel.plots.LoopPlot`): its frequency
        response from python-control (``control.frequency_response``) on a grid from two decades
        below the lowest crossover to the Nyquist frequency of a discrete loop (two decades above
        the highest crossover of a continuous one), and its margins (:func:`loop_margins`)."""
        import control  # lazy: see vmodel.assessments.measures

        lm = loop_margins(loop)
        crossings = [w for w in (lm.gain_crossover, lm.phase_crossover) if math.isfinite(w) and w > 0]
        low = min(crossings, default=1.0) / 100.0
        dt = float(loop.dt) if loop.isdtime() and loop.dt not in (True, None) else None
        high = math.pi / dt if dt else max(crossings, default=1.0) * 100.0
        omega = np.logspace(math.log10(min(low, high / 1e3)), math.log10(high), 800)
        response = np.asarray(control.frequency_response(loop, omega).complex, dtype=complex).reshape(-1)
        bound = self.minimum if self.minimum is not None else self.maximum
        return LoopPlot(f"{rid} [model] {where}: loop {self.loop}, {self.metric.replace('_', ' ')}", omega, response,
                        lm.gain_margin_db, lm.phase_margin_deg, lm.gain_crossover, lm.phase_crossover,
                        self.metric, passed, limit=bound, dt=dt)
