"""``mbd doctor`` and the preflight of ``mbd verify`` / ``mbd sil``, run as a user runs them: in a
child process whose ``PATH`` lacks the tools (``support.tools.path_without``)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from codegen.tools import TOOLS, ToolStatus, tool
from support.tools import path_without
from vmodel.doctor import DoctorReport, render

ROOT = Path(__file__).resolve().parents[2]


def _mbd(args: list[str], path: str, cwd: Path = ROOT, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "PATH": path, "PYTHONPATH": str(ROOT)}
    env.pop("CC", None)              # the compiler the child looks for is its own build's (sysconfig)
    return subprocess.run([sys.executable, "-m", "vmodel.cli", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope="module")
def no_compiler_path(tmp_path_factory: pytest.TempPathFactory) -> str:
    """This machine's commands without any C compiler (gcc, cc, clang, the cross compilers)."""
    return path_without(tmp_path_factory.mktemp("no-cc") / "bin")


def test_doctor_without_compilers_names_each_with_what_it_disables_and_one_install_command(no_compiler_path):
    r = _mbd(["doctor"], no_compiler_path)
    assert r.returncode == 1, r.stdout + r.stderr
    out = r.stdout
    for name in ("gcc", "clang", "arm-none-eabi-gcc", "avr-gcc"):
        row = next(line for line in out.splitlines() if line.split()[1:2] == [name])
        assert row.split()[0] == "MISSING" and "not found" in row, row
        assert f"disables: {tool(name).disables}" in out
    assert "host C compiler" in out and "sysconfig CC" in out
    # the ECU of the shipped map and what its missing compiler means
    assert "adas (cortex_m4): arm-none-eabi-gcc, not found: ROM/RAM inconclusive" in out
    install = out.splitlines()[-2].strip()
    assert install.startswith("sudo apt-get install -y ")
    packages = install.removeprefix("sudo apt-get install -y ").split(" && ")[0].split()
    for p in ("gcc", "clang", "gcc-arm-none-eabi", "libnewlib-arm-none-eabi", "gcc-avr", "avr-libc"):
        assert p in packages, install
    assert out.splitlines()[-1] == "mbd doctor: MISSING (exit 1)"
    assert "Traceback" not in r.stderr


def _present(name: str) -> ToolStatus:
    return ToolStatus(tool(name), f"/usr/bin/{name}", None, f"{name} 1.0")


def test_the_exit_status_says_whether_anything_is_missing():
    everything = DoctorReport(tuple(_present(t.name) for t in TOOLS), _present("gcc"), "'gcc' from sysconfig")
    assert everything.ok and render(everything).endswith("mbd doctor: every tool is present")
    tools = list(everything.tools)
    tools[5] = ToolStatus(tool("valgrind"), None, "not found")
    one = DoctorReport(tuple(tools), everything.host, everything.host_origin)
    assert not one.ok and [s.tool.name for s in one.missing] == ["valgrind"]
    text = render(one)
    assert "  sudo apt-get install -y valgrind\n" in text and f"disables: {tool('valgrind').disables}" in text


def test_verify_without_a_compiler_says_so_once_and_exits_2_before_any_work(no_compiler_path, tmp_path):
    out = tmp_path / "report"
    r = _mbd(["verify", "--out", str(out), "--build-cache", str(tmp_path / "cache")], no_compiler_path)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("mbd: error: mbd verify: needs gcc (") and lines[0].endswith(
        ": sudo apt-get install -y gcc"), lines[0]
    assert "not found" in lines[0]
    assert r.stdout == ""                   # no progress, no table: nothing ran
    assert not out.exists() and not (tmp_path / "cache").exists()


def test_sil_without_a_compiler_says_so_once_and_exits_2(no_compiler_path, tmp_path):
    r = _mbd(["sil", "models.cruise_control", "--scenario", "hill_4deg", "--out", str(tmp_path / "sil")],
             no_compiler_path)
    assert r.returncode == 2, r.stdout + r.stderr
    assert r.stderr.strip().splitlines() == [r.stderr.strip()]
    assert r.stderr.startswith("mbd: error: mbd sil: needs gcc (") and "sudo apt-get install -y gcc" in r.stderr
    assert r.stdout == "" and not (tmp_path / "sil").exists()
