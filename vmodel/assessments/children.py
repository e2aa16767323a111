"""``children``: a requirement verified by the requirements that refine it."""
from __future__ import annotations

from dataclasses import dataclass

from vmodel.assessments.base import Assessment, EvaluationContext, register
from vmodel.verdicts import Evidence
from vmodel.vocabulary import ERROR, FAIL, PASS, Mode


@register("children")
@dataclass(frozen=True, kw_only=True)
class Children(Assessment):
    """Passes when every requirement naming this one as ``parent`` has evidence and passes; an
    error among them makes it an error. Measured: the children that pass."""

    shorthand = True
    needs_children = True

    @property
    def evidence_modes(self) -> tuple[Mode, ...]:
        return (Mode.CHILDREN,)

    def summary(self) -> str:
        return "every requirement that refines it"

    def evaluate(self, rid: str, ctx: EvaluationContext) -> list[Evidence]:
        children = [c for c in ctx.records() if c.parent == rid]
        verdicts = {c.id: c.verdict for c in children}
        bad = [f"{i} {(v or 'untested').upper()}" for i, v in verdicts.items() if v != PASS]
        verdict = PASS if not bad else (ERROR if any(v == ERROR for v in verdicts.values()) else FAIL)
        detail = (f"every refining requirement passes: {', '.join(verdicts)}" if not bad
                  else f"refining requirements that do not pass: {', '.join(bad)}")
        return [Evidence(rid, Mode.CHILDREN, verdict, self.kind, detail, None, float(len(children) - len(bad)),
                         "children", None)]
