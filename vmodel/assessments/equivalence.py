"""``bit_exact`` and ``tolerance``: the back-to-back comparisons of MIL against SIL, as evidence."""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Iterator, Mapping

from sil.compare import ComparisonKind, tolerance_margin
from vmodel.assessments.base import (Assessment, BackToBack, EvaluationContext, ModelFacts, Problem, register,
                                     scenario_names, spec, unknown_scenario)
from vmodel.verdicts import Evidence
from vmodel.vocabulary import FAIL, PASS, Mode


@dataclass(frozen=True, kw_only=True)
class _Equivalence(Assessment):
    """A comparison of two implementations on ``scenarios`` (default, or ``all``: every scenario
    of the model; resolved against it, never empty after :meth:`resolved`)."""

    scenarios: tuple[str, ...] = spec(scenario_names, default=())

    @property
    def evidence_modes(self) -> tuple[Mode, ...]:
        return (Mode.SIL,)          # the SIL run is what is compared

    def _names(self, facts: ModelFacts) -> tuple[str, ...]:
        names = self.scenarios or ("all",)
        return tuple(facts.scenarios) if "all" in names else names

    def check(self, facts: ModelFacts) -> Iterator[Problem]:
        for s in self._names(facts):
            if s not in facts.scenarios:
                yield unknown_scenario(facts, s, "scenarios")

    def resolved(self, facts: ModelFacts) -> "_Equivalence":
        return replace(self, scenarios=self._names(facts))

    def evaluate(self, rid: str, ctx: EvaluationContext) -> list[Evidence]:
        out = []
        for name in self.scenarios:
            runs = ctx.runs(name)
            cmps = ctx.back_to_back(name)
            if Mode.SIL not in runs or cmps is None:
                why = ctx.no_sil_reason(name)
                if why is not None:
                    out.append(self.error_evidence(rid, Mode.SIL, why, name))
                continue
            out.append(self.compared(rid, name, runs, cmps))
        return out

    def compared(self, rid: str, scenario: str, runs: Mapping[str, Any], cmps: BackToBack) -> Evidence:
        raise NotImplementedError


# the kind is the comparison kind it reads: one spelling, sil.compare.ComparisonKind
@register(ComparisonKind.BIT_EXACT)
@dataclass(frozen=True, kw_only=True)
class BitExact(_Equivalence):
    """MIL-fixed against SIL, every stored value (``sil.compare.compare_bitexact``). Measured:
    the stored values that differ; margin: minus that."""

    def summary(self) -> str:
        return f"MIL-fixed == SIL bit for bit on {', '.join(self.scenarios)}"

    def compared(self, rid: str, scenario: str, runs: Mapping[str, Any], cmps: BackToBack) -> Evidence:
        c = cmps.bit_exact
        # how many stored values differ (0: bit for bit), by the comparison's own rule (a double
        # by its bit pattern, so identical NaNs do not count), and the first difference
        a = runs[Mode.MIL_FIXED]
        differ = sum(s.differing for s in c.signals)
        total = sum(len(a.stored[n]) for n in a.names)
        detail = (f"all {total} stored values of {', '.join(a.names)} equal" if c.ok else
                  f"{differ} of {total} stored values differ; first divergence: {c.first_divergence}")
        return Evidence(rid, Mode.SIL, PASS if c.ok else FAIL, self.kind, detail, scenario, float(differ), "values",
                        -float(differ), c.first_divergence.time if c.first_divergence else None)


@register(ComparisonKind.TOLERANCE)
@dataclass(frozen=True, kw_only=True)
class Tolerance(_Equivalence):
    """MIL-float against SIL within ``sil.compare``'s type-derived tolerance. Measured: the
    error where it is closest to its bound [LSB]; margin: the room left there [LSB]."""

    def summary(self) -> str:
        return f"MIL-float vs SIL within the type tolerance on {', '.join(self.scenarios)}"

    def compared(self, rid: str, scenario: str, runs: Mapping[str, Any], cmps: BackToBack) -> Evidence:
        c = cmps.tolerance
        m = tolerance_margin(runs[Mode.MIL_FLOAT], runs[Mode.SIL], cmps.tolerances)
        largest = max(c.signals, key=lambda s: s.max_error_lsb or 0.0)
        detail = (f"closest to the tolerance: {m.signal} at t = {m.time:g} s, |MIL-float - SIL| = "
                  f"{m.error / m.lsb:.4g} of {m.bound / m.lsb:.4g} LSB allowed; largest error "
                  f"{largest.name} {largest.max_error_lsb or 0:.1f} LSB"
                  + ("" if c.ok else f"; first violation: {c.first_divergence}"))
        return Evidence(rid, Mode.SIL, PASS if c.ok else FAIL, self.kind, detail, scenario, m.error / m.lsb, "LSB",
                        m.margin_lsb, m.time)
