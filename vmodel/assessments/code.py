"""``no_float``, ``rom`` and ``ram``: properties of a component's generated C."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

from mbd.errors import MbdError
from vmodel.assessments.base import (Assessment, EvaluationContext, ModelFacts, Problem, number, register, spec,
                                     text)
from vmodel.assessments.measures import assess_bound
from vmodel.verdicts import Evidence
from vmodel.vocabulary import FAIL, PASS, Mode


@dataclass(frozen=True, kw_only=True)
class _CodeProperty(Assessment):
    """A property of the generated C of ``component`` (a component an ECU of the map runs)."""

    component: str = spec(text, required=True)

    @property
    def evidence_modes(self) -> tuple[Mode, ...]:
        return (Mode.CODE,)

    def check(self, facts: ModelFacts) -> Iterator[Problem]:
        if self.component not in facts.components:
            yield Problem(f"no ECU runs a component {self.component!r}; the components are "
                          f"{', '.join(sorted(facts.components))}", "component")

    def evaluate(self, rid: str, ctx: EvaluationContext) -> list[Evidence]:
        ecu_dir = ctx.component_dir(self.component)
        if ecu_dir is None:
            return []  # its ECU is not selected
        try:
            return self.measured(rid, ctx, ecu_dir)
        except MbdError as e:
            return [self.error_evidence(rid, Mode.CODE, str(e))]

    def measured(self, rid: str, ctx: EvaluationContext, ecu_dir) -> list[Evidence]:
        raise NotImplementedError


@register("no_float")
@dataclass(frozen=True, kw_only=True)
class NoFloat(_CodeProperty):
    """No float or double type or constant in the component's preprocessed C, and no call of the
    soft-float runtime in its object on the ECU's compiler. Measured: the uses found."""

    def summary(self) -> str:
        return f"no floating point in the C of {self.component}"

    def measured(self, rid: str, ctx: EvaluationContext, ecu_dir) -> list[Evidence]:
        found = ctx.floating_point(self.component)
        c_file = ctx.relative(ecu_dir / f"{self.component}.c")
        detail = f"no float or double type, constant or soft-float call in {c_file}" if not found else \
            f"floating point in {c_file}: {', '.join(found[:5])}"
        return [Evidence(rid, Mode.CODE, PASS if not found else FAIL, self.kind, detail, None, float(len(found)),
                         "uses", -float(len(found)))]


@dataclass(frozen=True, kw_only=True)
class _MemoryBudget(_CodeProperty):
    """The component's memory on its ECU's compiler, at most ``max`` bytes."""

    maximum: float = spec(number(positive=True), required=True, key="max")

    def summary(self) -> str:
        return f"{self.kind.upper()} of {self.component} <= {self.maximum:g} B"

    def measured(self, rid: str, ctx: EvaluationContext, ecu_dir) -> list[Evidence]:
        mem = ctx.memory(self.component)
        if mem is None:
            return [self.error_evidence(rid, Mode.CODE, f"{self.component}: no compiler to measure its size")]
        o = assess_bound(float(getattr(mem, self.kind)), maximum=self.maximum, unit="B",
                         what=f"{self.kind.upper()} of {self.component} ({mem.compiler})")
        return [self.evidence_from(rid, Mode.CODE, o, None)]


@register("rom")
@dataclass(frozen=True, kw_only=True)
class Rom(_MemoryBudget):
    """text + rodata + data of the component's object (``codegen.inspect``)."""


@register("ram")
@dataclass(frozen=True, kw_only=True)
class Ram(_MemoryBudget):
    """State, inputs, outputs, calibrations, statics and the deepest stack frame (``codegen.inspect``)."""
