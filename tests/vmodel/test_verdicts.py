"""The V-model regression: every requirement of ``requirements/*.yaml`` as pytest tests,
parametrized by requirement ID and mode.

Each feature is verified once per session (``vmodel.verify.verify`` without the report, plots and
coverage: the same runs, comparisons and assessments as ``mbd verify``); each test then asserts
that its requirement's evidence in its mode passes, and shows the evidence when it does not.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from vmodel.requirements import discover, load_requirements
from vmodel.verify import Options, verify

ROOT = Path(__file__).resolve().parents[2]
REQUIREMENTS = ROOT / "requirements"


def _cases():
    for path in discover(REQUIREMENTS):
        rs = load_requirements(path)
        for r in rs:
            modes = dict.fromkeys(m for v in r.verified_by for m in v.evidence_modes)
            # a requirement nothing verifies is a test too, and it fails: untested is not passed
            for mode in modes or ("untested",):
                yield pytest.param(rs.feature, r.id, mode, id=f"{r.id}[{mode}]")


_reports: dict[str, object] = {}


def _verified(feature: str):
    if feature not in _reports:
        _reports[feature] = verify(Options(features=(feature,), requirements_dir=REQUIREMENTS,
                                           generated_dir=ROOT / "generated_c", report_dir=None,
                                           coverage=False, plots=False))
    return _reports[feature]


@pytest.mark.parametrize("feature, req_id, mode", list(_cases()))
def test_requirement(feature, req_id, mode):
    report = _verified(feature)
    (rec,) = [r for f in report.features for r in f.requirements if r.id == req_id]
    assert not rec.untested, f"{req_id}: untested: nothing verifies it ({rec.source})"
    evidence = [e for e in rec.evidence if e.mode == mode]
    assert evidence, f"{req_id}: nothing was checked in mode {mode}"
    bad = [e for e in evidence if not e.passed]
    assert not bad, "\n".join(f"{req_id} [{mode}] {e.scenario or ''}: {e.verdict.upper()}: {e.detail}" for e in bad)


@pytest.mark.parametrize("feature", sorted({p.stem for p in discover(REQUIREMENTS)}))
def test_back_to_back_and_generated_code(feature):
    """The checks of the V that are not a requirement's: the comparisons of every scenario, and
    generated code that matches the model and the requirement traces."""
    report = _verified(feature)
    (f,) = report.features
    for sc in f.scenarios:
        assert sc.error is None, sc.error
        for c in sc.comparisons:
            assert c.ok, f"{sc.name}:\n{c.table}"
    assert not any(report.codegen.values()), report.codegen
