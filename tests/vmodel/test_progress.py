"""Progress of long commands (``vmodel/progress.py``): plain lines off a terminal, a bar on one,
a line when a stage runs long, and nothing when quiet."""
from __future__ import annotations

import io
import os
import pty
import re
import subprocess
import sys
import time
from pathlib import Path

from vmodel.progress import Progress, is_terminal

ROOT = Path(__file__).resolve().parents[2]
STAMP = r"\[\s*\d+\.\d s\] "


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_off_a_terminal_each_finished_step_is_one_stamped_line():
    out = io.StringIO()
    with Progress(3, stream=out) as p:
        assert not p.tty
        p.start("first")
        p.done("first: done")
        p.done("second: done", important=True)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2
    assert re.fullmatch(STAMP + "first: done", lines[0]) and re.fullmatch(STAMP + "second: done", lines[1])


def test_a_long_stage_is_reported_with_the_count_and_the_time_left():
    out = io.StringIO()
    with Progress(4, stream=out, quiet_after=0.3) as p:
        p.start("first")
        time.sleep(0.1)
        p.done("first: done")
        p.start("a long stage")
        time.sleep(1.5)
    still = [line for line in out.getvalue().splitlines() if "still:" in line]
    assert still, out.getvalue()
    # one step of four done: three left at the rate so far
    assert re.fullmatch(STAMP + r"still: a long stage \(1 of 4 steps, about [\d.]+ (s|min) left\)", still[0]), still
    assert 1 <= len(still) <= 5          # after 0.3 s of silence, not on every 0.5 s tick of 1.5 s


def test_lines_go_to_a_sink_when_one_is_given():
    got: list[str] = []
    with Progress(sink=got.append, tty=True) as p:    # a sink is plain lines whatever the stream
        assert not p.tty
        p.done("one")
    assert len(got) == 1 and got[0].endswith("] one")


def test_a_terminal_gets_a_bar_with_the_stage_and_the_count():
    term = FakeTerminal()
    assert is_terminal(term)
    with Progress(4, stream=term) as p:
        assert p.tty
        p.start("hill_4deg: SIL")
        p.done("hill_4deg: SIL run")
        p.done("CC-SYS-001: FAIL", important=True)
        time.sleep(0.7)                                   # redrawn while a stage runs
        drawn = term.getvalue()
    assert "hill_4deg: SIL" in drawn and "2/4" in drawn
    assert "hill_4deg: SIL run" not in drawn             # an ordinary step only moves the bar
    assert re.search(STAMP + "CC-SYS-001: FAIL", drawn)  # what matters is printed above it


def test_a_dumb_terminal_gets_plain_lines(monkeypatch):
    monkeypatch.setenv("TERM", "dumb")
    assert not is_terminal(FakeTerminal())


def test_disabled_progress_writes_nothing():
    out, term = io.StringIO(), FakeTerminal()
    for stream in (out, term):
        with Progress(2, stream=stream, enabled=False, quiet_after=0.1) as p:
            p.start("x")
            p.done("x done")
            p.note("a note")
            time.sleep(0.3)
    assert out.getvalue() == "" and term.getvalue() == ""


def test_verify_draws_a_bar_on_a_real_terminal(tmp_path):
    """``mbd verify`` with its stderr on a pseudo-terminal draws the bar (carriage returns, the
    stage), and its plain lines are not printed there. A MIL-only selection: no compiler runs."""
    leader, follower = pty.openpty()
    env = dict(os.environ, TERM="xterm", COLUMNS="100")
    proc = subprocess.Popen([sys.executable, "-m", "vmodel.cli", "verify", "--requirement", "CC-SW-002",
                             "--out", str(tmp_path / "report"), "--run-cache", str(tmp_path / "runs")],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=follower, env=env)
    os.close(follower)
    chunks = []
    while True:
        try:
            data = os.read(leader, 4096)
        except OSError:          # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    stdout, _ = proc.communicate(timeout=300)
    os.close(leader)
    drawn = b"".join(chunks).decode("utf-8", "replace")
    assert proc.returncode == 0, drawn + stdout.decode()
    assert "\r" in drawn and "CC-SW-002: evaluating" in drawn and "/" in drawn
    assert not re.search(STAMP + "cruise_control/set_speed_step: MIL-float", drawn)
    assert "mbd verify: PASS" in stdout.decode()


def test_verify_prints_plain_lines_off_a_terminal_and_nothing_with_quiet(tmp_path):
    args = [sys.executable, "-m", "vmodel.cli", "verify", "--requirement", "CC-SW-002", "--out",
            str(tmp_path / "report"), "--run-cache", str(tmp_path / "runs")]
    loud = subprocess.run(args, cwd=ROOT, capture_output=True, text=True)
    assert loud.returncode == 0, loud.stderr
    assert re.search(STAMP + "cruise_control/set_speed_step: MIL-float 100 s simulated", loud.stderr)
    assert re.search(STAMP + "CC-SW-002: PASS", loud.stderr)
    quiet = subprocess.run(args + ["--quiet"], cwd=ROOT, capture_output=True, text=True)
    assert quiet.returncode == 0 and quiet.stderr == ""


def test_verify_ends_the_progress_it_made_for_a_function(tmp_path, monkeypatch):
    """A library caller passing a function gets lines while verify runs, and none after it."""
    import threading

    from vmodel.selection import Selection
    from vmodel.verify import Options, verify

    monkeypatch.chdir(ROOT)
    lines: list[str] = []
    before = {t.name for t in threading.enumerate()}
    verify(Options(report_dir=None, plots=False, ecu_map="models.ecus", progress=lines.append,
                   selection=Selection(requirements=("CC-SW-002",)), run_cache_dir=tmp_path))
    assert any("CC-SW-002: PASS" in line for line in lines)
    assert "mbd-progress" not in {t.name for t in threading.enumerate()} - before
