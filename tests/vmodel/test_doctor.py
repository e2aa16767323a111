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


# ===================================================================== what doctor says against what happens
def test_what_doctor_says_gcc_disables_is_what_verify_and_sil_do_without_it(no_compiler_path, tmp_path):
    said = tool("gcc").disables
    # doctor's statement, piece by piece: sil and a verify that needs C exit 2; a MIL-only one runs
    assert "mbd sil" in said and "exit 2" in said and "no_float" in said and "--mode mil-float still runs" in said
    assert "inconclusive" not in said       # nothing becomes inconclusive: the run does not start
    cache = str(tmp_path / "cache")
    no_float = _mbd(["verify", "--requirement", "CC-SW-006", "--out", str(tmp_path / "r1"), "--build-cache", cache],
                    no_compiler_path)
    assert no_float.returncode == 2 and "needs gcc" in no_float.stderr, no_float.stdout + no_float.stderr
    mil = _mbd(["verify", "--requirement", "CC-SYS-001", "--mode", "mil-float", "--no-coverage", "-q",
                "--out", str(tmp_path / "r2"), "--build-cache", cache], no_compiler_path)
    assert mil.returncode == 0, mil.stdout + mil.stderr
    assert mil.stdout.strip().splitlines()[-1].startswith("mbd verify: PASS")


@pytest.mark.sil
@pytest.mark.tools("clang", "arm-none-eabi-gcc")
def test_gcc_missing_beside_another_host_compiler_makes_only_the_gcc_checks_inconclusive(tmp_path):
    from codegen.tools import GCC_BESIDE_OTHER_HOST_CC

    # this machine without gcc itself (clang and the cross compilers stay), SIL built by clang
    no_gcc = path_without(tmp_path / "bin", ("gcc", "gcc-*", "x86_64-linux-gnu-gcc*", "cc", "c89*", "c99*"))
    env_path = no_gcc
    doctor = subprocess.run([sys.executable, "-m", "vmodel.cli", "doctor", "-q"], cwd=ROOT, capture_output=True,
                            text=True, timeout=300, env={**os.environ, "PATH": env_path, "CC": "clang",
                                                         "PYTHONPATH": str(ROOT)})
    assert doctor.returncode == 1
    assert f"disables: {GCC_BESIDE_OTHER_HOST_CC}" in doctor.stdout and "host C compiler" not in doctor.stdout
    assert "no_float checks of mbd verify (inconclusive" in GCC_BESIDE_OTHER_HOST_CC
    r = subprocess.run([sys.executable, "-m", "vmodel.cli", "verify", "--requirement", "CC-SW-006", "-q",
                        "--out", str(tmp_path / "r"), "--build-cache", str(tmp_path / "cache")], cwd=ROOT,
                       capture_output=True, text=True, timeout=300,
                       env={**os.environ, "PATH": env_path, "CC": "clang", "PYTHONPATH": str(ROOT)})
    assert r.returncode == 1, r.stdout + r.stderr
    row = next(line for line in r.stdout.splitlines() if line.startswith("CC-SW-006"))
    assert row.split()[:4] == ["CC-SW-006", "code", "no_float", "INCONCLUSIVE"], row
    assert "gcc (preprocessing the source) not found" in r.stdout


# ===================================================================== -q and -v
def test_quiet_prints_only_what_is_missing_and_the_final_line():
    everything = DoctorReport(tuple(_present(t.name) for t in TOOLS), _present("gcc"), "'gcc' from sysconfig",
                              (("adas", "cortex_m4", _present("arm-none-eabi-gcc")),))
    assert render(everything, quiet=True) == "mbd doctor: every tool is present"
    tools = list(everything.tools)
    tools[5] = ToolStatus(tool("valgrind"), None, "not found")
    one = DoctorReport(tuple(tools), everything.host, everything.host_origin, everything.ecus)
    lines = render(one, quiet=True).splitlines()
    assert lines[0].split()[:3] == ["MISSING", "valgrind", "-"]
    assert lines[1].strip() == f"disables: {tool('valgrind').disables}"
    assert lines[2:] == ["missing: valgrind; to install everything missing:", "  sudo apt-get install -y valgrind",
                         "mbd doctor: MISSING (exit 1)"]


def test_verbose_adds_how_each_tool_was_found_and_its_version_text():
    st = ToolStatus(tool("clang"), "/usr/bin/clang", None, "clang 14", ("clang on PATH: /usr/bin/clang",),
                    "clang 14\nTarget: x86_64-pc-linux-gnu")
    report = DoctorReport((st,), _present("gcc"), "'gcc' from sysconfig", (("adas", "cortex_m4", None),),
                          measured_with=("",))
    normal, verbose = render(report).splitlines(), render(report, verbose=True).splitlines()
    extra = [line.strip() for line in verbose if line not in normal]
    assert extra == ["checked: clang on PATH: /usr/bin/clang", "version: clang 14",
                     "version: Target: x86_64-pc-linux-gnu"]


def test_doctor_q_and_v_on_the_command_line(no_compiler_path):
    quiet = _mbd(["doctor", "-q"], no_compiler_path)
    assert quiet.returncode == 1
    lines = quiet.stdout.splitlines()
    assert not any(line.split()[:1] == ["ok"] for line in lines), quiet.stdout    # nothing present is listed
    assert lines[-1] == "mbd doctor: MISSING (exit 1)"
    assert f"disables: {tool('clang').disables}" in quiet.stdout
    verbose = _mbd(["doctor", "-v"], no_compiler_path)
    assert verbose.returncode == 1
    assert "checked: clang on PATH: not found" in verbose.stdout
    assert len(verbose.stdout.splitlines()) > len(_mbd(["doctor"], no_compiler_path).stdout.splitlines())


@pytest.mark.sil           # doctor asks the cross compiler for its libc.a
@pytest.mark.tools("arm-none-eabi-gcc")
def test_doctor_v_shows_the_c_library_query_and_its_answer():
    r = _mbd(["doctor", "-v"], os.environ["PATH"])
    line = next(x.strip() for x in r.stdout.splitlines() if "-print-file-name=libc.a" in x and "arm-none-eabi" in x)
    assert line.startswith("checked: its C library: ") and " -mcpu=cortex-m4 -mthumb -print-file-name=libc.a -> " in line
    # the answer is the file the compiler would link: ask it here, independently
    compiler = line.removeprefix("checked: its C library: ").split()[0]
    asked = subprocess.run([compiler, "-mcpu=cortex-m4", "-mthumb", "-print-file-name=libc.a"], capture_output=True,
                           text=True).stdout.strip()
    assert line.endswith(f"-> {asked}") and Path(asked).is_file()
    assert "ROM/RAM measured with: arm-none-eabi-gcc " in r.stdout
