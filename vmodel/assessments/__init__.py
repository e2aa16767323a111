"""Requirement assessments: the registry of assessment kinds, and the measures they compute.

* :mod:`vmodel.assessments.measures`: vectorized checks of a trace (or a loop) with a robustness
  margin -- ``assess_always``, ``assess_trigger_response``, ``step_metrics``, ``loop_margins``,
  ... (``docs/assessments.md`` defines each exactly). They know nothing of requirement files.
* :mod:`vmodel.assessments.base`: :class:`Assessment`, the base of one class per kind, and the
  registry (:func:`register`, :data:`REGISTRY`). A kind owns its field schema, its parsing, its
  check against the model, its evaluation into evidence, its summary and its plot.
* one module per kind (or per family of kinds): every module of this package other than
  ``base`` and ``measures`` is imported here, and registers its kinds when it is. Adding a kind
  is adding a module; nothing else lists the kinds.
"""
from __future__ import annotations

import importlib
import pkgutil

from vmodel.assessments.base import (REGISTRY, Assessment, BackToBack, EvaluationContext, ModelFacts, Problem,
                                     TraceAssessment, kinds, parse_assessment, register, spec)
from vmodel.assessments.measures import (MARGIN_METRICS, STEP_METRICS, LoopMargins, Outcome, StepMetrics,
                                         TriggerEvents, assess_always, assess_bound, assess_eventually,
                                         assess_margin, assess_step, assess_trigger_response, loop_margins,
                                         step_metrics, trigger_response_events)

__all__ = ["Outcome", "assess_always", "assess_eventually", "TriggerEvents", "trigger_response_events",
           "assess_trigger_response", "StepMetrics", "step_metrics", "assess_step", "STEP_METRICS",
           "LoopMargins", "loop_margins", "assess_margin", "MARGIN_METRICS", "assess_bound",
           "Assessment", "TraceAssessment", "register", "REGISTRY", "kinds", "parse_assessment", "spec",
           "ModelFacts", "Problem", "EvaluationContext", "BackToBack"]

_NOT_KINDS = {"base", "measures"}
for _module in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    if _module not in _NOT_KINDS and not _module.startswith("_"):
        importlib.import_module(f"{__name__}.{_module}")
