"""The one whole ``mbd verify`` of the shipped requirements that the V-layer tests share.

``mbd verify --no-coverage`` runs once per session, through the command line's ``main`` (as a user
runs it, with the report and its plots written), from the repository root. The tests that need a
verified report of the shipped requirements (every requirement per mode, the back-to-back
comparisons, the traceability of the code, what the command prints and writes) read this one run.
The tests that verify an edited copy of the requirements (a failing bound, a failing child, an
untested requirement) need a run of their own.
"""
from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path

import pytest

import vmodel.commands
import vmodel.verify
from vmodel.cli import main
from vmodel.verdicts import VerifyReport

ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class VerifyRun:
    """One ``mbd verify`` run: its exit status, what it printed, where it wrote its report, and the
    :class:`~vmodel.verdicts.VerifyReport` the command rendered."""

    exit_code: int
    stdout: str
    stderr: str
    report_dir: Path
    report: VerifyReport


@pytest.fixture(scope="session")
def shipped_verify(tmp_path_factory: pytest.TempPathFactory) -> VerifyRun:
    """``mbd verify --no-coverage --out <tmp>`` of the shipped requirements, ECUs and generated C."""
    out = tmp_path_factory.mktemp("verify") / "report"
    reports: list[VerifyReport] = []
    real_verify = vmodel.verify.verify

    def recording_verify(*args, **kwargs) -> VerifyReport:
        report = real_verify(*args, **kwargs)
        reports.append(report)
        return report

    stdout, stderr = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(ROOT)                      # the command's defaults are relative to the checkout
        # the command line (vmodel.commands) imports verify from vmodel.verify when the command
        # runs; a module-level name of its own, if it has one, is replaced as well
        mp.setattr(vmodel.verify, "verify", recording_verify)
        mp.setattr(vmodel.commands, "verify", recording_verify, raising=False)
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            code = main(["verify", "--no-coverage", "--out", str(out)])
    assert len(reports) == 1, f"mbd verify ran verify() {len(reports)} times"
    return VerifyRun(code, stdout.getvalue(), stderr.getvalue(), out, reports[0])


@pytest.fixture(scope="session")
def verified_report(shipped_verify: VerifyRun) -> VerifyReport:
    """The report of the shared ``mbd verify`` run (every feature, every ECU, no coverage)."""
    return shipped_verify.report
