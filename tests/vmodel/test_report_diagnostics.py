"""The MIL-fixed diagnostics of each scenario in the report of ``mbd verify`` (HTML and Markdown):
a hand-built report with known diagnostics, rendered, and read back."""
from __future__ import annotations

from mbd.diagnostics import DiagnosticKind, FixedPointDiagnostic
from vmodel.report import write_report
from vmodel.verdicts import FeatureReport, ScenarioRun, VerifyReport

SAT = FixedPointDiagnostic(DiagnosticKind.SATURATION, "cruise_unit/cruise_ctrl/error", "output y", "sfix16_En8",
                           279, 8.71, 147.0, "convert")
LOSS = FixedPointDiagnostic(DiagnosticKind.PRECISION_LOSS, "cruise_unit/cruise_ctrl/pi", "kp", "ufix8_En4", 1,
                            None, 0.125, "param", 0.1, 0.25)


def _report() -> VerifyReport:
    f = FeatureReport("cruise_control", "models.cruise_control", "requirements/cruise_control.yaml", "Cruise")
    f.scenarios = [ScenarioRun("ctrl_extremes", "the sensor's whole range", 40.0, ("mil-float", "mil-fixed"),
                               diagnostics=[SAT, LOSS]),
                   ScenarioRun("hill_4deg", "a hill", 40.0, ("mil-float", "mil-fixed"))]
    return VerifyReport(features=[f])


def test_each_scenario_lists_its_mil_fixed_diagnostics(tmp_path):
    files = write_report(_report(), tmp_path / "report", root=tmp_path)
    html = files.index_html.read_text()
    box = html[html.index("<h4>ctrl_extremes"):html.index("<h4>hill_4deg")]
    assert "MIL-fixed diagnostics" in box
    for text in ("cruise_unit/cruise_ctrl/error", "sfix16_En8", "279", "147", "cruise_unit/cruise_ctrl/pi",
                 "relative error 0.25"):
        assert text in box, text
    # a scenario without any says so
    assert "no saturation, wrap, division by zero or precision loss" in html[html.index("<h4>hill_4deg"):]
    md = files.report_md.read_text()
    assert f"- MIL-fixed saturation: {SAT.message}" in md.replace("\\", "")
    assert "MIL-fixed precision loss" in md
