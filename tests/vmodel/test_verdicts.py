"""The V-model regression: every requirement of ``requirements/*.yaml`` as pytest tests,
parametrized by requirement ID and mode.

The requirements are verified once per session (the ``verified_report`` fixture of
tests/vmodel/conftest.py: ``mbd verify --no-coverage``, shared with tests/vmodel/test_verify.py);
each test then asserts that its requirement's evidence in its mode passes, and shows the evidence
when it does not.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from vmodel.requirements import discover, load_requirements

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


def _feature(report, name: str):
    (feature,) = [f for f in report.features if f.name == name]
    return feature


@pytest.mark.sil
@pytest.mark.parametrize("feature, req_id, mode", list(_cases()))
def test_requirement(verified_report, feature, req_id, mode):
    (rec,) = [r for r in _feature(verified_report, feature).requirements if r.id == req_id]
    assert not rec.untested, f"{req_id}: untested: nothing verifies it ({rec.source})"
    evidence = [e for e in rec.evidence if e.mode == mode]
    assert evidence, f"{req_id}: nothing was checked in mode {mode}"
    bad = [e for e in evidence if not e.passed]
    assert not bad, "\n".join(f"{req_id} [{mode}] {e.scenario or ''}: {e.verdict.upper()}: {e.detail}" for e in bad)


@pytest.mark.sil
@pytest.mark.parametrize("feature", sorted({p.stem for p in discover(REQUIREMENTS)}))
def test_back_to_back_and_generated_code(verified_report, feature):
    """The checks of the V that are not a requirement's: the comparisons of every scenario, and
    generated code that matches the model and the requirement traces."""
    report = verified_report
    f = _feature(report, feature)
    for sc in f.scenarios:
        assert sc.error is None, sc.error
        for c in sc.comparisons:
            assert c.ok, f"{sc.name}:\n{c.table}"
    assert not any(report.codegen.values()), report.codegen
