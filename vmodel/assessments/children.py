"""``children``: a requirement verified by the requirements that refine it."""
from __future__ import annotations

from dataclasses import dataclass

from vmodel.assessments.base import Assessment, EvaluationContext, register
from vmodel.verdicts import Evidence, combine
from vmodel.vocabulary import FAIL, PASS, Mode


@register("children")
@dataclass(frozen=True, kw_only=True)
class Children(Assessment):
    """Passes when every requirement naming this one as ``parent`` has evidence and passes. Else
    the children's verdicts combine (:func:`vmodel.verdicts.combine`): an error among them makes it
    an error, else a failing or untested child a failure, else an inconclusive child makes it
    inconclusive (a missing tool, not a fault of the design). Measured: the children that pass."""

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
        # an untested child is a failure of the decomposition: nothing shows that part holds
        verdict = combine(FAIL if v is None else v for v in verdicts.values()) or PASS
        detail = (f"every refining requirement passes: {', '.join(verdicts)}" if not bad
                  else f"refining requirements that do not pass: {', '.join(bad)}")
        return [Evidence(rid, Mode.CHILDREN, verdict, self.kind, detail, None, float(len(children) - len(bad)),
                         "children", None)]
