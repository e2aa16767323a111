"""The report of ``mbd verify``: a hand-built VerifyReport rendered to HTML, Markdown, JUnit XML
and the terminal table, checked against counts computed from the report data itself."""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import mbd.files
from vmodel import report as report_mod
from mbd.errors import MbdError
from vmodel.plots import (Bound, Marker, OverlayPlot, PlotSpec, Series, Span, TracePlot, envelope,
                          render_svg, MAX_PLOT_POINTS)
from vmodel.report import ReportFiles, _fmt, render_verdict_table, write_report
from vmodel.verdicts import (ERROR, FAIL, PASS, CodeLocation, ComparisonSummary, ComponentMetrics,
                          Evidence, FeatureReport, RequirementRecord, ScenarioRun, VerifyReport)

SCRIPT = "<script>alert('x')</script>"
SVG = "{http://www.w3.org/2000/svg}"


@pytest.fixture(scope="module")
def plots() -> dict[str, PlotSpec]:
    t = np.linspace(0.0, 10.0, 201)
    v = 1.0 - np.exp(-t)
    overlay = OverlayPlot("hill_4deg", {"MIL-float": (t, {"v": v, "u": 0.5 * v}),
                                        "MIL-fixed": (t, {"v": v, "u": 0.5 * v}),
                                        "SIL": (t, {"v": v, "u": 0.5 * v})},
                          ["v", "u"], units={"v": "m/s"})
    passed = TracePlot("CC-SYS-001 [sil]", [Series("v", t, v)], passed=True, unit="m/s",
                       bounds=[Bound(1.2, "bound: v < 1.2")], marker=Marker(2.0, float(v[40]), "tightest", "tightest"),
                       spans=[Span(2.0, 8.0, "window [2, 8] s", "window")], margin=Series("margin", t, 1.2 - v, "margin"))
    failed = TracePlot("CC-SW-001 [mil-fixed]", [Series("v", t, v), Series("v_ref", t, np.ones_like(t), "reference")],
                       passed=False, unit="m/s", bounds=[Bound(0.5, "bound: v < 0.5")],
                       marker=Marker(5.0, float(v[100]), "worst violation", "violation"))
    return {"overlay": overlay, "passed": passed, "failed": failed}


#: the project files the hand-built report cites, by name: number of lines
PROJECT_FILES = {"generated_c/adas/cruise_ctrl.c": 80, "generated_c/chassis/lane_ctrl.c": 40,
                 "requirements/cruise_control.yaml": 40, "requirements/lane_keep.yaml": 12,
                 "models/cruise_control.py": 130}


def make_project(root: Path) -> Path:
    for name, lines in PROJECT_FILES.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text("".join(f"/* line {n} <&> */\n" if name.endswith(".c") else f"# line {n}\n"
                                         for n in range(1, lines + 1)))
    return root


def _loc(function: str, line: int) -> CodeLocation:
    return CodeLocation("cruise_ctrl/pi", "generated_c/adas/cruise_ctrl.c", line, function)


def make_report(plots: dict[str, bytes]) -> VerifyReport:
    """Two features; requirements on three levels with parents; pass, fail, error and untested;
    comparisons that match and differ; a scenario that could not run; a stale ECU."""
    cruise = FeatureReport("cruise_control", "models.cruise_control", "requirements/cruise_control.yaml",
                           "Cruise control", block_sources={"cruise_ctrl": "models/cruise_control.py:127",
                                                            "cruise_ctrl/pi": "models/cruise_control.py:110"})
    cruise.requirements = [
        RequirementRecord("CC-SYS-001", "The vehicle holds the set speed within 1 m/s on a 4 degree hill.",
                          "system", None, "comfort", ("cruise_ctrl",), "hill_4deg: always[2, 8] abs(v - v_ref) < 1",
                          "requirements/cruise_control.yaml:3",
                          code=[_loc("cruise_ctrl_step_10ms", 41)],
                          evidence=[Evidence("CC-SYS-001", "mil-float", PASS, "always", "max |v - v_ref| = 0.62 m/s < 1 m/s",
                                             "hill_4deg", 0.62, "m/s", 0.38, 2.0, plots["passed"]),
                                    Evidence("CC-SYS-001", "sil", PASS, "always", "max |v - v_ref| = 0.62 m/s < 1 m/s",
                                             "hill_4deg", 0.62, "m/s", 0.38, 2.0, plots["passed"])]),
        RequirementRecord("CC-SW-001", "The PI controller output saturates at the actuator limits.",
                          "software", "CC-SYS-001", "", ("cruise_ctrl/pi", "cruise_ctrl/sat"),
                          "step_50: always u <= 1", "requirements/cruise_control.yaml:14",
                          code=[_loc("cruise_ctrl_step_10ms", 57), _loc("cruise_ctrl_init", 12)],
                          evidence=[Evidence("CC-SW-001", "mil-fixed", FAIL, "always", "max u = 1.2 > 1",
                                             "step_50", 1.2, "", -0.2, 0.0, plots["failed"]),
                                    Evidence("CC-SW-001", "sil", PASS, "always", "max u = 0.98 <= 1",
                                             "step_50", 0.98, "", 0.02, 3.5)]),
        RequirementRecord("CC-UNIT-001", "The integrator is reset when the driver brakes.",
                          "unit", "CC-SW-001", "", ("cruise_ctrl/pi/integrator",),
                          "brake: whenever brake within 0.02 s integrator == 0",
                          "requirements/cruise_control.yaml:25", code=[_loc("cruise_ctrl_step_10ms", 63)],
                          # ANSI colour codes from a compiler: not representable in XML 1.0
                          evidence=[Evidence("CC-UNIT-001", "sil", ERROR, "trigger_response",
                                             "SIL build failed: \x1b[31merror\x1b[0m: cc exited 1", "brake")]),
        RequirementRecord("CC-UNIT-002", f"Anti-windup {SCRIPT} & <b>clamps</b> | the integrator.",
                          "unit", "CC-SW-001", "", ("cruise_ctrl/pi/anti_windup",), "windup: always i <= 10",
                          "requirements/cruise_control.yaml:33", code=[_loc("cruise_ctrl_step_10ms", 70)]),
    ]
    cruise.scenarios = [
        ScenarioRun("hill_4deg", "4 degree hill at 25 m/s", 40.0, ("mil-float", "mil-fixed", "sil"),
                    [ComparisonSummary("bit-exact", "MIL-fixed", "SIL", True, "signal  max|diff|\nu       0\n"),
                     ComparisonSummary("tolerance", "MIL-float", "MIL-fixed", False,
                                       "signal  max|diff|  tol\nv       0.2 > 0.1 <!--\n")],
                    overlay=plots["overlay"]),
    ]
    lane = FeatureReport("lane_keep", "models.lane_keep", "requirements/lane_keep.yaml", "Lane keeping")
    lane.requirements = [
        RequirementRecord("LK-SYS-001", "The generated code is equivalent to the model.", "system", None, "",
                          ("lane_ctrl",), "equivalence", "requirements/lane_keep.yaml:2",
                          code=[CodeLocation("lane_ctrl", "generated_c/chassis/lane_ctrl.c", 20, "lane_ctrl_step_5ms")],
                          evidence=[Evidence("LK-SYS-001", "code", PASS, "equivalence", "bit-exact over 3 scenarios",
                                             margin=float("inf"))]),
        RequirementRecord("LK-SW-001", "The steering request is limited to 3 Nm.", "software", "LK-SYS-001", "",
                          ("lane_ctrl/limit",), "curve: always abs(torque) <= 3", "requirements/lane_keep.yaml:9",
                          code=[CodeLocation("lane_ctrl/limit", "generated_c/chassis/lane_ctrl.c", 33, "lane_ctrl_step_5ms")]),
    ]
    lane.scenarios = [ScenarioRun("curve", "constant curvature", 20.0, ("mil-float",), error="SIL build failed")]
    return VerifyReport(
        features=[cruise, lane],
        components=[ComponentMetrics("adas", "cruise_ctrl", "arm_cortex_m4", "generated_c/adas/cruise_ctrl.c",
                                     412, 1234, 96, "arm-none-eabi-gcc 12.2", 91.5, 83.3,
                                     ("cruise_ctrl_init", "cruise_ctrl_step_10ms")),
                    ComponentMetrics("chassis", "lane_ctrl", "host", "generated_c/chassis/lane_ctrl.c",
                                     250, None, None)],
        codegen={"adas": [], "chassis": ["lane_ctrl.c: differs at line 20"]},
        timings={"MIL": 1.25, "codegen": 0.4, "SIL build": 3.1234, "total": 4.9},
        started="2024-05-01T10:00:00+00:00", tool_version="0.1.0")


@pytest.fixture
def report(plots) -> VerifyReport:
    return make_report(plots)


@pytest.fixture
def files(report, tmp_path) -> ReportFiles:
    return write_report(report, tmp_path / "report", root=make_project(tmp_path))


def _section(html: str, section_id: str) -> str:
    """The content of ``<section id="...">`` up to its first ``</section>`` (the report's
    matrix, untested and V-model sections contain no nested sections)."""
    match = re.search(rf'<section id="{re.escape(section_id)}"[^>]*>(.*?)</section>', html, re.S)
    assert match, f"no section {section_id}"
    return match.group(1)


def _expected_counts(report: VerifyReport) -> dict[str, int]:
    """The JUnit totals from the report data: one case per evidence, untested requirement,
    comparison, scenario that could not run and checked ECU."""
    evidence = report.evidence
    untested = [r for f in report.features for r in f.requirements if r.untested]
    comparisons = [c for f in report.features for s in f.scenarios for c in s.comparisons]
    broken = [s for f in report.features for s in f.scenarios if s.error]
    return {
        "tests": len(evidence) + len(untested) + len(comparisons) + len(broken) + len(report.codegen),
        "failures": (sum(e.verdict == FAIL for e in evidence) + sum(not c.ok for c in comparisons)
                     + sum(bool(d) for d in report.codegen.values())),
        "errors": sum(e.verdict == ERROR for e in evidence) + len(broken),
        "skipped": len(untested),
    }


# --------------------------------------------------------------------------------------------


def test_files_exist(files, tmp_path):
    assert files.out_dir == (tmp_path / "report").absolute()
    for path in (files.index_html, files.report_md, files.junit_xml):
        assert path.is_file() and path.parent == files.out_dir
    assert files.images.is_dir()
    # two evidence plots and the overlay; the SIL pass of CC-SW-001 has no plot
    assert len(list(files.images.glob("*.svg"))) == 4
    assert sorted(p.name for p in files.out_dir.iterdir()) == [".mbd-report", "img", "index.html", "junit.xml",
                                                              "report.md", "src"]
    # every cited project file has its page
    pages = sorted(p.relative_to(files.out_dir / "src").as_posix() for p in (files.out_dir / "src").rglob("*.html"))
    assert pages == sorted(f"{name}.html" for name in PROJECT_FILES)


def test_html_is_self_contained(files):
    html = files.index_html.read_text(encoding="utf-8")
    assert 'src="http' not in html and "src='http" not in html
    assert not re.search(r'(src|href)="(https?:)?//', html)
    assert "<link" not in html and "@import" not in html
    assert not re.search(r"url\((?!#)", html)  # only the plots' own clip paths, in the page
    assert "<script" not in html.lower()  # no scripts at all, and the user's one is escaped
    assert "<img" not in html
    # each plot once, inline, as an SVG document that parses
    svgs = re.findall(r"<svg .*?</svg>", html, re.S)
    assert len(svgs) == 4
    for svg in svgs:
        assert ET.fromstring(svg).tag == f"{SVG}svg"


def test_user_text_is_escaped(files):
    html = files.index_html.read_text(encoding="utf-8")
    assert SCRIPT not in html and "<b>clamps</b>" not in html
    assert "&lt;script&gt;" in html and "&lt;b&gt;clamps&lt;/b&gt;" in html
    assert "&lt;!--" in html  # from a comparison table: a raw one would hide the rest of the page
    assert "\x1b" not in html  # the compiler's colour codes of the error detail
    md = files.report_md.read_text(encoding="utf-8")
    assert SCRIPT not in md and "<b>" not in md and "&lt;script&gt;" in md
    assert "\x1b" not in md
    # the "|" of the requirement text must not split the Markdown table row
    row = next(line for line in md.splitlines() if line.startswith("| **CC-UNIT-002**") and "Anti-windup" in line)
    assert row.count(" | ") == row.replace("\\|", "").count(" | ")


def test_header(files, report):
    html = files.index_html.read_text(encoding="utf-8")
    assert 'class="verdict-big fail">FAIL<' in html
    assert report.started in html and "tool version 0.1.0" in html
    for stage in ("MIL", "codegen", "SIL build", "total"):
        assert f"<td>{stage}</td>" in html
    assert "3.123 s" in html  # 4 significant digits
    md = files.report_md.read_text(encoding="utf-8")
    assert md.startswith("# Verification report: FAIL\n")


def test_traceability_matrix_has_every_requirement_with_its_code(files, report):
    html = files.index_html.read_text(encoding="utf-8")
    matrices = re.findall(r'<section id="[^"]*-matrix" class="matrix">(.*?)</section>', html, re.S)
    assert len(matrices) == len(report.features)
    md = files.report_md.read_text(encoding="utf-8")
    for feature, matrix in zip(report.features, matrices):
        for req in feature.requirements:
            assert f"<strong>{req.id}</strong>" in matrix
            for loc in req.code:
                assert f"{loc.file}:{loc.line}" in matrix
                assert f"{loc.function}()" in matrix
                # with a root, file:line links to the line of the report's copy of the file
                assert f'href="src/{loc.file}.html#L{loc.line}"' in matrix
                assert f"](src/{loc.file}.html#L{loc.line})" in md
            for block in req.traces:
                assert f"<code>{block}</code>" in matrix
                if block in feature.block_sources:
                    file, line = feature.block_sources[block].split(":")
                    assert f'<a href="src/{file}.html#L{line}" title="defined at {file}:{line}"><code>{block}</code>' \
                        in matrix
            for ev in req.evidence:
                assert f"{ev.mode}" in matrix
    # the details and plots are in the detail section, not the matrix
    assert "<svg" not in matrices[0]
    details = "".join(re.findall(r'<section id="[^"]*-detail">(.*?)</section>\s*</section>', html, re.S))
    for req in report.evidence:
        assert req.detail.split("\x1b")[0].replace("<", "&lt;").replace(">", "&gt;") in details
    assert details.count("<svg") == 3


def test_v_model_follows_parent_links(files, report):
    html = files.index_html.read_text(encoding="utf-8")
    anchor = re.search(r'<section class="feature" id="([^"]+)">', html).group(1)
    v = _section(html, f"{anchor}-v")
    rows = re.findall(r'<tr class="depth-(\d)">(.*?)</tr>', v, re.S)
    ids = [re.search(r"<strong>([^<]+)</strong>", body).group(1) for _, body in rows]
    assert ids == ["CC-SYS-001", "CC-SW-001", "CC-UNIT-001", "CC-UNIT-002"]
    assert [int(d) for d, _ in rows] == [0, 1, 2, 2]
    levels = [re.search(r'<td class="level-col">(\w+)</td>', body).group(1) for _, body in rows]
    assert levels == ["system", "software", "unit", "unit"]
    # the software requirement shows its own verdict and, below it, the error of a unit one
    assert 'below:</span> <span class="badge error">ERROR</span>' in rows[1][1]
    assert '<span class="badge untested">UNTESTED</span>' in rows[3][1]
    md = files.report_md.read_text(encoding="utf-8")
    assert "\n    - **CC-UNIT-001** (unit): **ERROR**" in md


def test_v_model_orders_children_under_parents_given_in_any_order():
    req = lambda i, parent: RequirementRecord(i, i, "unit", parent, "", (), "")  # noqa: E731
    order = report_mod._v_tree([req("c", "b"), req("a", None), req("b", "a"), req("x", "elsewhere")],
                               others={})
    assert [(r.id, depth) for r, depth, _ in order] == [("a", 0), ("b", 1), ("c", 2), ("x", 0)]
    assert order[-1][2] == ["parent elsewhere not found"]
    twins = report_mod._v_tree([req("d", None), req("d", None)], others={})
    assert len(twins) == 2  # a duplicated ID is shown twice, not hidden
    cycle = report_mod._v_tree([req("p", "q"), req("q", "p")], others={})
    assert [r.id for r, _, _ in cycle] == ["p", "q"]
    assert "cycle" in cycle[0][2][0]


def test_untested_list(files, report, tmp_path):
    html = files.index_html.read_text(encoding="utf-8")
    untested = _section(html, "untested")
    assert "CC-UNIT-002" in untested and "LK-SW-001" in untested
    assert "CC-SYS-001" not in untested
    md = files.report_md.read_text(encoding="utf-8")
    md_untested = md.split("## Untested requirements")[1].split("## Generated code")[0]
    assert "**CC-UNIT-002**" in md_untested and "**LK-SW-001**" in md_untested

    for feature in report.features:
        feature.requirements = [r for r in feature.requirements if not r.untested]
    complete = write_report(report, tmp_path / "complete")
    assert "None" in _section(complete.index_html.read_text(encoding="utf-8"), "untested")
    assert "None: every requirement" in complete.report_md.read_text(encoding="utf-8")


def test_summary_table_is_requirement_by_mode(files):
    html = files.index_html.read_text(encoding="utf-8")
    anchor = re.search(r'<section class="feature" id="([^"]+)">', html).group(1)
    summary = _section(html, f"{anchor}-summary")
    assert re.findall(r"<th>([^<]+)</th>", summary) == ["Requirement", "Level", "mil-float", "mil-fixed", "sil"]
    row = re.search(r"CC-SW-001.*?</tr>", summary, re.S).group(0)
    assert "1.2" in row and "margin -0.2" in row and "@ 0 s" in row and "margin +0.02" in row


def test_back_to_back_and_metrics_and_codegen(files):
    html = files.index_html.read_text(encoding="utf-8")
    assert "signal  max|diff|\nu       0\n" in html  # the comparison's own table, preformatted
    assert ">MATCH<" in html and ">DIFFERS<" in html
    assert "Could not run:</strong> SIL build failed" in html
    metrics = _section(html, "metrics")
    assert "1,234 B" in metrics and "91.5 %" in metrics and "arm-none-eabi-gcc 12.2" in metrics
    assert "<code>cruise_ctrl_step_10ms</code>" in metrics
    codegen = _section(html, "codegen")
    assert ">UP TO DATE<" in codegen and ">STALE<" in codegen and "lane_ctrl.c: differs at line 20" in codegen
    md = files.report_md.read_text(encoding="utf-8")
    assert "```text\nsignal  max|diff|\nu       0\n```" in md


def test_markdown_images_exist(files):
    md = files.report_md.read_text(encoding="utf-8")
    refs = re.findall(r"!\[[^\n]*?\]\(([^)\s]+)\)", md) + re.findall(r"\[plot\]\(([^)\s]+)\)", md)
    assert len(set(refs)) == 4
    for ref in refs:
        assert not ref.startswith(("http:", "https:", "/"))
        assert (files.report_md.parent / ref).is_file(), ref


def test_markdown_tables_are_rectangular(files):
    """Every row of a GitHub table has as many cells as its header, or GitHub drops or merges them."""
    md = files.report_md.read_text(encoding="utf-8")
    cells = lambda line: len(re.split(r"(?<!\\)\|", line)) - 2  # noqa: E731
    table: list[str] = []
    for line in md.splitlines() + [""]:
        if line.startswith("|"):
            table.append(line)
            continue
        if table:
            assert len({cells(row) for row in table}) == 1, table
            assert re.fullmatch(r"\|( -+:? \|)+", table[1]) or table[1] == "| --- | --- |"
        table = []


def test_junit_counts_match_the_report(files, report):
    tree = ET.parse(files.junit_xml)  # parses back, control characters and all
    root = tree.getroot()
    expected = _expected_counts(report)
    assert {k: int(root.get(k)) for k in expected} == expected
    # and the attributes agree with the elements
    assert len(root.findall(".//testcase")) == expected["tests"]
    assert len(root.findall(".//testcase/failure")) == expected["failures"]
    assert len(root.findall(".//testcase/error")) == expected["errors"]
    assert len(root.findall(".//testcase/skipped")) == expected["skipped"]
    suites = {s.get("name"): s for s in root.findall("testsuite")}
    assert set(suites) == {"cruise_control", "lane_keep", "codegen"}
    for name, suite in suites.items():
        assert int(suite.get("tests")) == len(suite.findall("testcase"))
        assert int(suite.get("failures")) == len(suite.findall("testcase/failure"))
    cases = {(c.get("classname"), c.get("name")): c for c in root.iter("testcase")}
    assert cases[("cruise_control", "CC-SW-001 [mil-fixed] always step_50")].find("failure").get("message") == "max u = 1.2 > 1"
    assert cases[("cruise_control", "CC-UNIT-001 [sil] trigger_response brake")].find("error") is not None
    assert cases[("cruise_control", "CC-UNIT-002 [untested]")].find("skipped") is not None
    assert cases[("codegen", "chassis up to date")].find("failure") is not None
    assert cases[("codegen", "adas up to date")].find("failure") is None
    assert cases[("lane_keep.scenarios", "curve [run]")].find("error").get("message") == "SIL build failed"
    assert SCRIPT in cases[("cruise_control", "CC-UNIT-002 [untested]")].find("skipped").text


def test_output_is_deterministic(report, tmp_path):
    a = write_report(report, tmp_path / "a")
    b = write_report(report, tmp_path / "b")
    for name in ("index.html", "report.md", "junit.xml"):
        assert (a.out_dir / name).read_bytes() == (b.out_dir / name).read_bytes()
    assert [p.name for p in sorted(a.images.iterdir())] == [p.name for p in sorted(b.images.iterdir())]


def test_existing_folder_is_replaced_entirely(report, tmp_path):
    out = tmp_path / "report"
    (out / "img").mkdir(parents=True)
    (out / report_mod.REPORT_MARKER).write_text("an earlier report")
    (out / "stale.txt").write_text("from last week")
    (out / "img" / "old.png").write_bytes(b"old")
    files = write_report(report, out)
    assert not (out / "stale.txt").exists() and not (out / "img" / "old.png").exists()
    assert files.index_html.is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]  # no staging or old folder left


def test_failure_mid_render_keeps_previous_report(report, tmp_path, monkeypatch):
    out = tmp_path / "report"
    first = write_report(report, out)
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}

    def broken(view):
        raise RuntimeError("template exploded")

    monkeypatch.setattr(report_mod, "_render_markdown", broken)
    report.features[0].title = "Changed"
    with pytest.raises(RuntimeError, match="template exploded"):
        write_report(report, out)
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before and first.index_html.is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_failure_while_swapping_restores_previous_report(report, tmp_path, monkeypatch):
    out = tmp_path / "report"
    write_report(report, out)
    before = (out / "index.html").read_bytes()
    real_rename = mbd.files.os.rename
    calls = []

    def rename(src, dst):
        calls.append((src, dst))
        if len(calls) == 2:  # the first moves the old report aside, the second would install the new
            raise OSError("disk full")
        real_rename(src, dst)

    monkeypatch.setattr(mbd.files.os, "rename", rename)
    with pytest.raises(OSError, match="disk full"):
        write_report(report, out)
    assert (out / "index.html").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_out_dir_that_is_a_file_is_refused(report, tmp_path):
    (tmp_path / "report").write_text("not a folder")
    with pytest.raises(MbdError, match="not a folder"):
        write_report(report, tmp_path / "report")


def test_verdict_table(report):
    text = render_verdict_table(report)
    text.encode("ascii")  # survives any terminal
    lines = text.splitlines()
    for feature in report.features:
        for req in feature.requirements:
            assert any(line.startswith(req.id + " ") for line in lines), req.id
    row = next(line for line in lines if line.startswith("CC-SW-001") and "mil-fixed" in line)
    assert row.split() == ["CC-SW-001", "mil-fixed", "always", "FAIL", "1.2", "-0.2", "step_50"]
    lk = next(line for line in lines if line.startswith("LK-SYS-001"))
    assert lk.split()[:2] == ["LK-SYS-001", "code"] and lk.split()[3:] == ["PASS", "-", "+inf", "-"]
    assert next(line for line in lines if line.startswith("CC-UNIT-002")).split()[3] == "UNTESTED"

    totals = next(line for line in lines if re.match(r"\d+ checks?:", line))
    m = re.fullmatch(r"(\d+) checks?: (\d+) pass, (\d+) fail, (\d+) error; (\d+) untested requirements?", totals)
    evidence = report.evidence
    assert [int(g) for g in m.groups()] == [
        len(evidence), sum(e.verdict == PASS for e in evidence), sum(e.verdict == FAIL for e in evidence),
        sum(e.verdict == ERROR for e in evidence), sum(len(f.untested) for f in report.features)]
    assert totals == "6 checks: 4 pass, 1 fail, 1 error; 2 untested requirements"
    assert "back-to-back: 2 comparisons, 1 differ; generated code: 2 ECUs checked, 1 stale" in lines
    assert lines[-1] == "verdict: FAIL"
    assert any("STALE" in line and "chassis" in line for line in lines)


def _passing_feature() -> FeatureReport:
    req = RequirementRecord("R-1", "r", "system", None, "", (), "s",
                            evidence=[Evidence("R-1", "sil", PASS, "always", "ok", "s", 1.0, "m", 0.5)])
    return FeatureReport("f", "m", "s", "F", [req])


def _not_passed_block(text: str) -> list[str]:
    """The lines from ``not passed:`` up to the verdict line (which is the last)."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("not passed:"))
    assert lines[-1].startswith("verdict: ")
    return lines[start:-1]


def test_a_differing_comparison_alone_is_listed_as_not_passed():
    """Every check passes, but a back-to-back comparison differs: the run fails, and the final
    block says why (it must never end FAIL with nothing listed)."""
    feature = _passing_feature()
    feature.scenarios = [ScenarioRun("s", "d", 1.0, ("mil-float", "mil-fixed", "sil"),
                                     [ComparisonSummary("bit_exact", "MIL-fixed", "SIL", True, ""),
                                      ComparisonSummary("tolerance", "MIL-float", "SIL", False, "")])]
    report = VerifyReport([feature])
    assert not report.ok
    block = _not_passed_block(render_verdict_table(report))
    assert block[0] == "not passed: 1 differing comparison:"
    assert [row.split() for row in block[1:]] == [["DIFFERS", "f/s:", "SIL", "vs", "MIL-float", "(tolerance)"]]
    assert render_verdict_table(report).splitlines()[-1] == "verdict: FAIL"


def test_every_reason_of_a_failure_is_in_the_final_block():
    """A failing check, an untested requirement, a differing comparison, a scenario that could
    not run and stale generated code: each one is a reason the run did not pass, and each is in
    the final block."""
    feature = _passing_feature()
    feature.requirements[0].evidence.append(Evidence("R-1", "mil-float", FAIL, "always", "too far", "s", 2.0, "m", -1.0))
    feature.requirements.append(RequirementRecord("R-2", "r", "system", None, "", (), "s"))
    feature.scenarios = [ScenarioRun("s", "d", 1.0, ("mil-float", "mil-fixed", "sil"),
                                     [ComparisonSummary("bit_exact", "MIL-fixed", "SIL", False, "")]),
                         ScenarioRun("t", "d", 1.0, ("mil-float",), error="SIL: the build failed")]
    report = VerifyReport([feature], codegen={"adas": ["x.c: differs at line 3"], "chassis": []})
    block = _not_passed_block(render_verdict_table(report))
    assert block[0] == ("not passed: 2 requirements (2 checks), 1 differing comparison, 1 scenario that could not "
                        "run, 1 ECU with stale generated code:")
    rows = [row.split() for row in block[1:]]
    assert rows[0][:5] == ["FAIL", "R-1", "mil-float", "s", "always"]
    assert rows[1][:2] == ["UNTESTED", "R-2"]
    assert rows[2] == ["DIFFERS", "f/s:", "SIL", "vs", "MIL-fixed", "(bit-exact)"]
    assert rows[3][:2] == ["ERROR", "f/t:"] and "the build failed" in block[4]
    assert rows[4][:2] == ["STALE", "adas:"] and "chassis" not in " ".join(block)
    assert len(rows) == 5


def test_a_passing_run_has_no_not_passed_block():
    text = render_verdict_table(VerifyReport([_passing_feature()]))
    assert "not passed" not in text and text.splitlines()[-1] == "verdict: PASS"


def test_verdict_table_singular_and_pass():
    req = RequirementRecord("R-1", "r", "system", None, "", (), "s",
                            evidence=[Evidence("R-1", "sil", PASS, "always", "ok", "s", 1.0, "m", 0.5)])
    text = render_verdict_table(VerifyReport([FeatureReport("f", "m", "s", "F", [req])]))
    assert "1 check: 1 pass, 0 fail, 0 error; 0 untested requirements" in text.splitlines()
    assert text.splitlines()[-1] == "verdict: PASS"


@pytest.mark.parametrize("value, unit, kwargs, expected", [
    (0.6234567, "m/s", {}, "0.6235 m/s"),
    (0.62, "m/s", {}, "0.62 m/s"),
    (1.0, "", {}, "1"),
    (12345.678, "", {}, "12346"),
    (-3.14159, "rad", {}, "-3.142 rad"),
    (0.001234, "", {}, "0.001234"),
    (1.5e7, "N", {}, "1.5e7 N"),
    (1.23456e-5, "s", {}, "1.235e-5 s"),
    (0.0, "", {"signed": True}, "0"),
    (-0.00001, "", {}, "-1e-5"),
    (0.38, "m/s", {"signed": True}, "+0.38 m/s"),
    (-0.2, "", {"signed": True}, "-0.2"),
    (float("inf"), "", {}, "∞"),
    (float("inf"), "m", {"signed": True}, "+∞ m"),
    (float("-inf"), "", {}, "-∞"),
    (float("nan"), "m", {}, "—"),
    (None, "m", {}, "—"),
    (float("inf"), "", {"ascii": True}, "inf"),
    (None, "", {"ascii": True}, "-"),
    (np.float64(2.5), "", {}, "2.5"),
    (7, "", {}, "7"),
])
def test_fmt(value, unit, kwargs, expected):
    assert _fmt(value, unit, **kwargs) == expected


def _paths(svg: str) -> list[ET.Element]:
    """The drawn lines of an SVG plot (polylines are paths with a stroke and no fill)."""
    return [e for e in ET.fromstring(svg).iter(f"{SVG}path") if e.get("fill") == "none"]


def test_plots_are_svg_documents_960_px_wide(plots):
    for name, spec in plots.items():
        root = ET.fromstring(render_svg(spec, name))
        assert root.tag == f"{SVG}svg" and root.get("width") == "960", name
    # the overlay has two signals: one axis each, so it is taller than a single-axis plot
    heights = {name: float(ET.fromstring(render_svg(spec)).get("height")) for name, spec in plots.items()}
    assert heights["overlay"] > heights["passed"]


def test_evidence_plot_marks_the_worst_point_by_verdict(plots):
    green, red = "#2ca02c", "#d62728"          # matplotlib's tab:green and tab:red
    marks = lambda svg: [c.get("stroke") for c in ET.fromstring(svg).iter(f"{SVG}circle")  # noqa: E731
                         if c.get("fill") == "none" and c.get("r") == "7"]
    assert marks(render_svg(plots["passed"])) == [green]
    assert marks(render_svg(plots["failed"])) == [red]


def test_overlay_keeps_identical_runs_visible():
    """Three identical runs: the pale wide first one under the later ones, the last one dashed,
    so where they agree every one of them remains visible."""
    t = np.linspace(0, 1, 50)
    runs = {name: (t, {"y": t.copy()}) for name in ("MIL-float", "MIL-fixed", "SIL")}
    lines = [p for p in _paths(render_svg(OverlayPlot("identical", runs, ["y"])))
             if p.get("stroke") in ("#1f77b4", "#ff7f0e", "#2ca02c") and p.get("d", "").count(" ") > 40]
    assert [p.get("stroke") for p in lines] == ["#1f77b4", "#ff7f0e", "#2ca02c"]   # drawn in run order
    widths = [float(p.get("stroke-width")) for p in lines]
    assert widths[0] > widths[1] and float(lines[0].get("stroke-opacity")) < 1
    assert lines[2].get("stroke-dasharray")


def test_overlay_needs_a_signal():
    with pytest.raises(ValueError):
        render_svg(OverlayPlot("nothing", {}, []))


def test_the_plot_envelope_keeps_every_extreme():
    """Long traces are thinned for drawing; each bucket keeps its minimum and maximum, so a
    one-sample spike and the global extremes survive, and short traces are drawn as they are."""
    t = np.arange(100_001) * 1e-3
    y = np.sin(t)
    y[31_337], y[77_777] = 5.0, -7.0
    tt, yy = envelope(t, y)
    assert len(yy) <= MAX_PLOT_POINTS + 2 and np.all(np.diff(tt) > 0)
    assert yy.max() == 5.0 and yy.min() == -7.0 and tt[np.argmax(yy)] == t[31_337]
    assert tt[0] == t[0] and tt[-1] == t[-1]
    # every peak and trough of the sine (a local extreme of 1000 samples either side) is kept
    for k in range(1, 32):
        at = int(round((k - 0.5) * np.pi * 1000))
        if abs(at - 31_337) > 2000 and abs(at - 77_777) > 2000:
            window = y[at - 1000:at + 1000]
            assert (window.max() if y[at] > 0 else window.min()) in yy
    short = np.arange(10.0)
    assert envelope(short, short)[1] is short


def test_a_folder_the_report_did_not_write_is_never_replaced(report, tmp_path):
    """--out pointing at someone's folder: refused, and the folder keeps its files."""
    victim = tmp_path / "thesis"
    victim.mkdir()
    (victim / "chapter1.tex").write_text("precious")
    with pytest.raises(MbdError, match="did not write"):
        write_report(report, victim)
    assert (victim / "chapter1.tex").read_text() == "precious"
    # an empty folder, or an earlier report, is replaced
    empty = tmp_path / "empty"
    empty.mkdir()
    write_report(report, empty)
    files = write_report(report, empty)
    assert (files.out_dir / report_mod.REPORT_MARKER).is_file()


def test_coverage_details_are_copied_into_the_report_and_linked(report, tmp_path):
    import dataclasses

    cov = tmp_path / "scratch" / "cruise_ctrl"
    cov.mkdir(parents=True)
    (cov / "coverage.html").write_text("<html>gcovr</html>")
    with_cov = dataclasses.replace(report, components=[dataclasses.replace(report.components[0], coverage_dir=str(cov))],
                                   notes=["coverage run of curve failed: no compiler"])
    files = write_report(with_cov, tmp_path / "out")
    copied = files.out_dir / "coverage" / report.components[0].component / "coverage.html"
    assert copied.read_text() == "<html>gcovr</html>"
    link = f'coverage/{report.components[0].component}/coverage.html'
    assert f'href="{link}"' in files.index_html.read_text() and f"]({link})" in files.report_md.read_text()
    assert "coverage run of curve failed" in files.index_html.read_text()


# ------------------------------------------------------------------------ regression: hostile data
def test_v_tree_of_a_chain_longer_than_the_recursion_limit():
    req = lambda i, parent: RequirementRecord(i, i, "unit", parent, "", (), "")  # noqa: E731
    n = 5000
    order = report_mod._v_tree([req(f"r{i}", f"r{i - 1}" if i else None) for i in range(n)], others={})
    assert [(r.id, depth) for r, depth, _ in order] == [(f"r{i}", i) for i in range(n)]


@pytest.mark.parametrize("y", [
    np.array([0.0, 1.0, np.inf, np.inf, 2.0, 3.0]),
    np.array([0.0, np.nan, 1.0, -np.inf, 0.0, 0.0]),
    np.full(6, np.inf),
    np.array([0.0, 1e308, -1e308, 0.0, 0.0, 0.0]),    # finite, but the width of the range overflows
], ids=["inf", "nan-and-minus-inf", "all-inf", "overflowing-range"])
def test_report_plots_of_non_finite_data_are_drawn(y):
    t = np.arange(6) * 0.5
    for spec in (OverlayPlot("overlay", {"MIL-float": (t, {"v": y}), "SIL": (t, {"v": y})}, ["v"], units={"v": "m/s"}),
                 TracePlot("evidence", [Series("margin", t, y)], passed=False, bounds=[Bound(0.0, "0")],
                           marker=Marker(1.0, float(y[2]), "worst", "violation"),
                           spans=[Span(0.0, 2.0, "window", "window")], margin=Series("m", t, y, "margin"))):
        svg = render_svg(spec)
        root = ET.fromstring(svg)
        assert root.get("width") == "960"
        coordinates = [float(x) for p in root.iter(f"{SVG}path") for x in re.findall(r"-?[\d.]+(?:e-?\d+)?",
                                                                                     p.get("d", ""))]
        assert all(np.isfinite(coordinates)) and max(map(abs, coordinates), default=0) < 1e5
        if not np.isfinite(y).all():
            assert any("not drawn" in text for text in (e.text or "" for e in root.iter(f"{SVG}text")))


_KILLED_SWAP = """
import os, sys
from pathlib import Path
import mbd.files
real, calls = os.rename, []
def rename(src, dst):
    calls.append(src)
    if len(calls) == {kill_at}:
        os._exit(9)               # a kill: no except clause, no finally runs
    real(src, dst)
mbd.files.os.rename = rename
with mbd.files.staged_folder(Path(sys.argv[1]), marker="MARK") as tmp:
    (tmp / "MARK").write_text("")
    (tmp / "content").write_text("new")
"""


def _kill_swap(target, kill_at: int) -> None:
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, "-c", _KILLED_SWAP.format(kill_at=kill_at), str(target)],
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(root)})
    assert r.returncode == 9, r.stderr


def _write_old(target) -> None:
    with mbd.files.staged_folder(target, marker="MARK") as tmp:
        (tmp / "MARK").write_text("")
        (tmp / "content").write_text("old")
        (tmp / "only-old").write_text("")


def test_a_kill_between_the_two_renames_is_rolled_back_by_the_next_run(tmp_path):
    """A kill after the old folder was moved aside and before the new one was moved in used to
    leave no folder at all, and nothing ever put it back."""
    target = tmp_path / "out"
    _write_old(target)
    _kill_swap(target, kill_at=2)
    assert not target.exists()                       # what the kill leaves
    assert mbd.files.recover(target).startswith(f"{target}: restored the previous folder from .out.old-")
    assert sorted(p.name for p in target.iterdir()) == ["MARK", "content", "only-old"]
    assert (target / "content").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]    # no staging folder left either


def test_the_next_staged_folder_recovers_first_and_then_replaces(tmp_path):
    target = tmp_path / "out"
    _write_old(target)
    _kill_swap(target, kill_at=2)
    with mbd.files.staged_folder(target, marker="MARK") as tmp:   # recover() runs first
        (tmp / "MARK").write_text("")
        (tmp / "content").write_text("newer")
    assert sorted(p.name for p in target.iterdir()) == ["MARK", "content"]
    assert (target / "content").read_text() == "newer"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


@pytest.mark.parametrize("kill_at", [1, 3])
def test_a_kill_before_or_after_the_swap_leaves_one_whole_folder(tmp_path, kill_at, monkeypatch):
    """Killed before the first rename: the old folder stays, the staging folder is a leftover;
    killed after the second (made to happen by killing at the backup's deletion): the new folder
    is in place, the backup a leftover. Either way the next run removes the leftover."""
    target = tmp_path / "out"
    _write_old(target)
    if kill_at == 3:   # there is no third rename: kill in the rmtree of the backup instead
        script = _KILLED_SWAP.replace("mbd.files.os.rename = rename",
                                      "mbd.files.shutil.rmtree = lambda *a, **k: os._exit(9)")
        import os
        import subprocess
        import sys
        from pathlib import Path
        root = Path(__file__).resolve().parents[2]
        r = subprocess.run([sys.executable, "-c", script.format(kill_at=0), str(target)], capture_output=True,
                           text=True, env={**os.environ, "PYTHONPATH": str(root)})
        assert r.returncode == 9, r.stderr
        expected = "new"
    else:
        _kill_swap(target, kill_at=1)
        expected = "old"
    assert (target / "content").read_text() == expected
    assert len(list(tmp_path.iterdir())) == 2                 # the folder and one leftover
    assert mbd.files.recover(target) is None                 # nothing to restore, the leftover goes
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert (target / "content").read_text() == expected


def test_recovery_ignores_the_leftovers_of_other_folders(tmp_path):
    (tmp_path / ".out.old-abc12345").mkdir()          # a backup of 'out', not of 'o'
    (tmp_path / ".o.old-x.old-abc12345").mkdir()      # a backup of 'o.old-x', not of 'o'
    assert mbd.files.recover(tmp_path / "o") is None
    assert sorted(p.name for p in tmp_path.iterdir()) == [".o.old-x.old-abc12345", ".out.old-abc12345"]


def test_a_report_folder_that_cannot_be_created_is_named_as_given(report, tmp_path):
    """The error used to name the internal staging folder (.report.new-...)."""
    (tmp_path / "file").write_text("not a folder")
    target = tmp_path / "file" / "report"
    with pytest.raises(MbdError) as info:
        write_report(report, target)
    assert str(info.value) == f"cannot create the output folder {target}: {tmp_path / 'file'} is not a folder"


# ------------------------------------------------------------------------ what needs attention first
def test_failing_and_inconclusive_requirements_come_first(files, report):
    """fail, error, inconclusive, untested, pass (verdicts compared as strings: "inconclusive" is
    a check whose evidence needs a missing tool); within a verdict, in V-model order."""
    assert [report_mod.verdict_rank(v) for v in ("fail", "error", "inconclusive", None, "pass")] == [0, 1, 2, 3, 4]
    assert report_mod.verdict_rank("something new") == report_mod.verdict_rank("error")
    html = files.index_html.read_text(encoding="utf-8")
    anchor = re.search(r'<section class="feature" id="([^"]+)">', html).group(1)
    summary = _section(html, f"{anchor}-summary")
    # CC-SW-001 fails, CC-UNIT-001 errs, CC-UNIT-002 is untested, CC-SYS-001 passes
    assert re.findall(r"<strong>([A-Z]+-[A-Z]+-\d+)</strong>", summary) == \
        ["CC-SW-001", "CC-UNIT-001", "CC-UNIT-002", "CC-SYS-001"]
    # the V-model outline keeps its tree
    v = _section(html, f"{anchor}-v")
    assert re.findall(r"<strong>([A-Z]+-[A-Z]+-\d+)</strong>", v) == ["CC-SYS-001", "CC-SW-001", "CC-UNIT-001",
                                                                       "CC-UNIT-002"]
    # within a requirement, its failing check before its passing one, and opened
    detail = html.split('Evidence in detail', 1)[1]
    sw = detail[detail.index("CC-SW-001"):]
    assert sw.index("badge fail") < sw.index("badge pass") and '" open>' in sw.split("</section>")[0]
    attention = html.split('id="attention"', 1)[1].split("</section>", 1)[0]
    assert "CC-SW-001" in attention and "CC-UNIT-001" in attention and "CC-SYS-001" not in attention
    md = files.report_md.read_text(encoding="utf-8")
    rows = [line.split("**")[1].replace("\\", "") for line in md.split("### Summary verdicts", 1)[1]
            .split("###", 1)[0].splitlines() if line.startswith("| **")]
    assert rows == ["CC-SW-001", "CC-UNIT-001", "CC-UNIT-002", "CC-SYS-001"]


def test_an_inconclusive_requirement_comes_before_untested_and_passed(report, tmp_path):
    import dataclasses

    class Inconclusive(RequirementRecord):
        """A record whose evidence combines to "inconclusive" (as the prerequisites check makes it)."""

        @property
        def verdict(self) -> str | None:
            return "inconclusive" if any(e.verdict == "inconclusive" for e in self.evidence) else super().verdict

    (cruise, _) = report.features
    rom = Inconclusive("CC-SW-009", "ROM within budget on the ECU's compiler.", "software", "CC-SYS-001", "", (),
                       "rom", evidence=[Evidence("CC-SW-009", "code", "inconclusive", "rom",
                                                 "needs arm-none-eabi-gcc, which is not installed")])
    cruise.requirements.insert(0, rom)
    files = write_report(dataclasses.replace(report), tmp_path / "out")
    html = files.index_html.read_text(encoding="utf-8")
    anchor = re.search(r'<section class="feature" id="([^"]+)">', html).group(1)
    order = re.findall(r"<strong>([A-Z]+-[A-Z]+-\d+)</strong>", _section(html, f"{anchor}-summary"))
    assert order == ["CC-SW-001", "CC-UNIT-001", "CC-SW-009", "CC-UNIT-002", "CC-SYS-001"]
