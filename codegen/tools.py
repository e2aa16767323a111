"""The system tools the toolchain runs, in one registry: what each is for, its Debian package, how
its presence is detected, and what is lost without it.

``mbd doctor`` prints this registry against the machine; ``mbd verify`` and ``mbd sil`` refuse to
start without the host C compiler (:func:`require_host_compiler`, a
:class:`~mbd.errors.ToolMissingError`, exit 2); a ROM/RAM requirement whose ECU compiler is missing
is *inconclusive*, naming the tool (:func:`codegen.memory.ecu_toolchain`); ``tests/conftest.py``
skips the tests that need a missing tool with the reason given here.

Detection is what a run would need, not only a name on ``PATH``: a cross compiler counts only
with its C library (``-print-file-name=libc.a`` names an existing file: newlib for
``arm-none-eabi-gcc``, avr-libc for ``avr-gcc``) and its ``size``. The host C compiler is the one
``sil.build`` builds with: ``$CC``, else the compiler Python was built with (``sysconfig`` ``CC``,
``x86_64-linux-gnu-gcc`` on Debian, which the ``gcc`` package provides).

It lives in ``codegen``, the lowest package that runs a compiler, so that ``codegen``, ``sil`` and
``vmodel`` (and the tests) read one table.
"""
from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sysconfig
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from mbd.errors import ToolMissingError

__all__ = ["Tool", "ToolStatus", "TOOLS", "HOST_COMPILER", "tool", "status", "host_compiler",
           "require_host_compiler", "install_command", "missing_error", "REASON_PREFIX",
           "GCC_BESIDE_OTHER_HOST_CC"]

#: how an apt line starts; one command installs every missing Debian package
APT = "sudo apt-get install -y"


@dataclass(frozen=True)
class Tool:
    """One system tool.

    ``name`` is the command run; ``packages`` the Debian packages that provide it (the compiler and
    its C library together); ``needs`` further commands the tool is useless without (its
    ``size``, its ``nm``); ``libc`` the arguments of a ``-print-file-name=libc.a`` query that must
    name an existing file (a cross compiler without its C library cannot build the generated C);
    ``pip`` the Python package when the tool is one (``gcovr``: installed with ``mbd``, Debian has it
    too); ``purpose`` what it does here and ``disables`` what is lost without it."""

    name: str
    packages: tuple[str, ...]
    purpose: str
    disables: str
    needs: tuple[str, ...] = ()
    libc: tuple[str, ...] | None = None
    pip: str | None = None

    @property
    def install(self) -> str:
        """The command that installs it: ``sudo apt-get install -y gcc-arm-none-eabi ...`` (and
        ``pip install gcovr`` for a Python tool)."""
        return install_command([self])


TOOLS: tuple[Tool, ...] = (
    Tool("gcc", ("gcc",), "the host C compiler: SIL builds (cffi), gcov coverage, gcc -E of the no_float "
         "check, the host_x86_64 profile",
         "mbd sil, and mbd verify of anything that needs C: a SIL run, a code check (no_float, ROM/RAM), coverage, "
         "the full V (they exit 2, naming gcc; a MIL-only selection such as --mode mil-float still runs); "
         "ROM/RAM of host_x86_64 ECUs in mbd codegen (n/a); every test marked sil (skipped)", needs=("size", "nm")),
    Tool("clang", ("clang",), "second host compiler: the generated C is built warning-free with it too",
         "the clang warning-free and clang SIL tests (skipped)"),
    Tool("cppcheck", ("cppcheck",), "static analysis of the generated C",
         "the cppcheck tests of the generated C and the runtime header (skipped)"),
    Tool("arm-none-eabi-gcc", ("gcc-arm-none-eabi", "libnewlib-arm-none-eabi"),
         "the compiler of the cortex_m4 ECUs (adas): their ROM/RAM and the soft-float check of their object",
         "ROM/RAM of cortex_m4 ECUs in mbd codegen (n/a) and mbd verify (inconclusive), the no_float object "
         "check of those ECUs (inconclusive), the ARM cross-compile tests (skipped)",
         needs=("arm-none-eabi-size", "arm-none-eabi-nm"), libc=("-mcpu=cortex-m4", "-mthumb")),
    Tool("avr-gcc", ("gcc-avr", "avr-libc"),
         "the compiler of the 16-bit-int ECUs (ecm16): their ROM/RAM and the 16-bit int build of the C",
         "ROM/RAM of ecm16 ECUs (n/a / inconclusive), the AVR 16-bit int tests (skipped)",
         needs=("avr-size", "avr-nm"), libc=("-mmcu=atmega2560",)),
    Tool("valgrind", ("valgrind",), "instruction counts (cachegrind) of benchmarks/codegen_efficiency.py",
         "benchmarks/codegen_efficiency.py and the tests that count instructions (skipped)"),
    Tool("gcovr", ("gcovr",), "statement and branch coverage of the generated C (reads the gcov build)",
         "the coverage figures of mbd verify and mbd sil --build coverage (a note says so), the coverage tests",
         pip="gcovr"),
)

#: what is lost without ``gcc`` when ``$CC`` names another host compiler (clang): SIL builds and
#: runs with that one, and only the checks that run ``gcc`` itself are lost
GCC_BESIDE_OTHER_HOST_CC = ("the no_float checks of mbd verify (inconclusive: they preprocess the source with gcc -E), "
                            "ROM/RAM of host_x86_64 ECUs (n/a / inconclusive), every test marked sil (skipped: the tests build "
                            "with gcc)")

_BY_NAME = {t.name: t for t in TOOLS}

#: what names the host compiler when it is not one of :data:`TOOLS` (``$CC=cc``, sysconfig's
#: ``x86_64-linux-gnu-gcc``): it is installed as gcc
HOST_COMPILER = _BY_NAME["gcc"]

#: the start of every skip reason and missing-tool message (``tests/conftest.py`` matches it)
REASON_PREFIX = "needs"


def tool(name: str) -> Tool:
    """The registered tool ``name``; a KeyError naming the known ones otherwise."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"no tool {name!r} in codegen.tools.TOOLS; known: {', '.join(_BY_NAME)}") from None


@dataclass(frozen=True)
class ToolStatus:
    """A tool as found on this machine: ``path`` when present; ``problem`` says what is missing
    (the command, its ``size``, its C library) when not; ``version`` the first line of
    ``--version`` and ``version_text`` its first paragraph (only when asked for, it starts a
    process); ``probes`` how it was detected, one line per look-up or query with its answer
    (``mbd doctor -v`` prints them)."""

    tool: Tool
    path: str | None
    problem: str | None
    version: str = ""
    probes: tuple[str, ...] = ()
    version_text: str = ""

    @property
    def present(self) -> bool:
        return self.problem is None

    @property
    def reason(self) -> str:
        """``needs arm-none-eabi-gcc (not found): sudo apt-get install -y gcc-arm-none-eabi
        libnewlib-arm-none-eabi``: a skip reason and the tail of every missing-tool message."""
        return f"{REASON_PREFIX} {self.tool.name} ({self.problem}): {self.tool.install}"


def install_command(tools: "list[Tool] | tuple[Tool, ...]") -> str:
    """One command line that installs ``tools``: the Debian packages of those without a pip
    package in one ``apt-get``, then ``pip install`` of the others."""
    apt = [p for t in tools if t.pip is None for p in t.packages]
    pip = [t.pip for t in tools if t.pip is not None]
    parts = ([f"{APT} {' '.join(dict.fromkeys(apt))}"] if apt else []) + \
        ([f"pip install {' '.join(dict.fromkeys(pip))}"] if pip else [])
    return " && ".join(parts)


def _which(command: str) -> str | None:
    return shutil.which(command)


def _version_text(argv: list[str]) -> str:
    """The first paragraph of ``argv --version``, up to its first blank or ``Copyright`` line
    (the version and the target, not the licence); empty when it cannot be run."""
    try:
        r = subprocess.run([*argv, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return ""
    kept = []
    for line in (r.stdout or r.stderr).strip().splitlines():
        if not line.strip() or line.startswith("Copyright"):
            break
        kept.append(line.rstrip())
    return "\n".join(kept)


def _libc_probe(compiler: str, args: tuple[str, ...]) -> tuple[str | None, str]:
    """Whether the compiler finds its ``libc.a`` (gcc prints the bare name back when it does
    not): the problem (None when found) and the query with its answer, for ``mbd doctor -v``."""
    query = shlex.join([compiler, *args, "-print-file-name=libc.a"])
    try:
        r = subprocess.run([compiler, *args, "-print-file-name=libc.a"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError) as e:
        return f"{compiler} cannot be run: {e}", f"{query}: cannot be run: {e}"
    found = r.stdout.strip()
    answer = f"{query} -> {found or '(nothing)'}" + (f" (exit {r.returncode})" if r.returncode else "")
    if r.returncode != 0 or not os.path.isabs(found) or not Path(found).is_file():
        return "found, but without its C library (libc.a)", answer + " (no such file)"
    return None, answer


def status(name: "str | Tool", *, version: bool = False,
           which: Callable[[str], str | None] | None = None) -> ToolStatus:
    """Whether the tool ``name`` is usable here (see the module docstring for what is checked).
    ``version``: also read its ``--version``. ``which`` replaces :func:`shutil.which` (tests)."""
    t = tool(name) if isinstance(name, str) else name
    find = which or _which
    path = find(t.name)
    probes = [f"{t.name} on PATH: {path or 'not found'}"]
    if path is None:
        return ToolStatus(t, None, "not found", probes=tuple(probes))
    for extra in t.needs:
        found = find(extra)
        probes.append(f"{extra} on PATH: {found or 'not found'}")
        if found is None:
            return ToolStatus(t, path, f"found, but {extra} is not", probes=tuple(probes))
    if t.libc is not None:
        problem, answer = _libc_probe(path, t.libc)
        probes.append(f"its C library: {answer}")
        if problem is not None:
            return ToolStatus(t, path, problem, probes=tuple(probes))
    text = _version_text([path]) if version else ""
    return ToolStatus(t, path, None, (text.splitlines() or [""])[0], tuple(probes), text)


def host_compiler_command() -> tuple[str, str]:
    """The host compiler command ``sil.build`` runs and where it comes from: ``$CC``, else
    Python's build configuration (``sysconfig`` ``CC``), as ``sil.build.find_compiler`` reads them."""
    env_cc = os.environ.get("CC")
    if env_cc is not None:
        return env_cc, "$CC"
    return sysconfig.get_config_var("CC") or "cc", "Python's build configuration (sysconfig CC)"


def host_compiler(*, version: bool = False) -> ToolStatus:
    """The host C compiler SIL builds with (:func:`host_compiler_command`), as a :class:`ToolStatus`
    of :data:`HOST_COMPILER` (whose package installs it); ``problem`` names the command and where
    it comes from."""
    command, origin = host_compiler_command()
    try:
        argv = shlex.split(command)
    except ValueError:
        argv = []
    probes = [f"the command: {command!r}, from {origin}"]
    if not argv:
        return ToolStatus(HOST_COMPILER, None, f"the compiler command {command!r} from {origin} is empty",
                          probes=tuple(probes))
    path = shutil.which(argv[0])
    probes.append(f"{argv[0]} on PATH: {path or 'not found'}")
    if path is None:
        return ToolStatus(HOST_COMPILER, None, f"{argv[0]!r}, from {origin}, not found", probes=tuple(probes))
    text = _version_text([path, *argv[1:]]) if version else ""
    return ToolStatus(HOST_COMPILER, path, None, (text.splitlines() or [""])[0], tuple(probes), text)


def missing_error(st: ToolStatus, what: str) -> ToolMissingError:
    """The error for a missing tool: ``<what> needs <tool> (<problem>): <install command>``."""
    return ToolMissingError(f"{what} {st.reason}", tool=st.tool.name, install=st.tool.install)


def require_host_compiler(what: str) -> None:
    """The preflight of ``mbd verify`` and ``mbd sil``: a :class:`ToolMissingError` (exit 2, one
    message) when the host C compiler is missing, before any work. ``what`` names the command."""
    st = host_compiler()
    if not st.present:
        raise missing_error(st, f"{what}:")
