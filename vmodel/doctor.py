"""``mbd doctor``: which system tools are installed, which are missing, what each missing one
disables, and the one command that installs them all.

The tools and how each is detected are :mod:`codegen.tools` (a cross compiler counts only with its
C library and its ``size``). Besides the registry's tools, the host C compiler that SIL builds run
is checked as ``sil.build`` picks it (``$CC``, else Python's own build compiler); and, when the
project's ECU map imports, each ECU is listed with the compiler its ROM/RAM is measured with.

Exit status: 0 when every tool is present, 1 when one is missing (the list says what it disables);
2 only for bad input, as every command.

``-q`` prints only what is missing (each tool with what it disables, the ECUs it leaves without a
ROM/RAM figure, the install command) and the final line: nothing but the final line when every
tool is present. ``-v`` adds, under each tool, how it was detected (each ``PATH`` look-up, the
``-print-file-name=libc.a`` query of a cross compiler with its answer), its whole version text,
and per ECU the compiler command its ROM/RAM is measured with. It all goes to stdout: doctor's
output is its result, not progress.
"""
from __future__ import annotations

import argparse
import shlex
from dataclasses import dataclass

from codegen.memory import toolchain_status
from codegen.tools import (GCC_BESIDE_OTHER_HOST_CC, HOST_COMPILER, TOOLS, ToolStatus, host_compiler,
                           host_compiler_command, install_command, status)
from mbd.errors import MbdError
from vmodel.config import load_ecu_map

__all__ = ["DoctorReport", "examine", "render", "cmd_doctor"]


@dataclass(frozen=True)
class DoctorReport:
    """What :func:`examine` found: every tool's status, the host compiler's, and per ECU of the
    project (when its map imports) the profile and the status of its compiler (None: no known one)."""

    tools: tuple[ToolStatus, ...]
    host: ToolStatus
    host_origin: str
    ecus: tuple[tuple[str, str, ToolStatus | None], ...] = ()
    ecu_note: str = ""
    #: per ECU of :attr:`ecus` (same order), the commands its ROM/RAM is measured with ("" when none)
    measured_with: tuple[str, ...] = ()

    @property
    def missing(self) -> list[ToolStatus]:
        """The missing tools, the host compiler counted as gcc (which installs it)."""
        missing = [s for s in self.tools if not s.present]
        if not self.host.present and all(s.tool is not self.host.tool for s in missing):
            missing.insert(0, self.host)
        return missing

    @property
    def ok(self) -> bool:
        return not self.missing


def examine(ecu_map_module: str | None = None) -> DoctorReport:
    """Check every tool (with its version) and, when ``ecu_map_module`` is given and imports, the
    compiler of each ECU's profile."""
    tools = tuple(status(t, version=True) for t in TOOLS)
    command, origin = host_compiler_command()
    ecus: list[tuple[str, str, ToolStatus | None]] = []
    measured: list[str] = []
    note = ""
    if ecu_map_module:
        try:
            for name, ecu in load_ecu_map(ecu_map_module).items():
                tc, st = toolchain_status(ecu.profile)
                ecus.append((name, ecu.profile.name, st))
                measured.append("" if tc is None else f"{shlex.join([tc.cc, *tc.flags])} -c <component>.c, then {tc.size} of its object")
        except MbdError as e:       # doctor still answers for the tools
            note = f"the ECU map {ecu_map_module} does not load: {e}"
    return DoctorReport(tools, host_compiler(version=True), f"{command!r} from {origin}", tuple(ecus), note,
                        tuple(measured))


def _row(mark: str, name: str, where: str, version: str) -> str:
    return f"  {mark:<8} {name:<18} {where:<34} {version}".rstrip()


#: where the lines under a row start (below its name column)
_UNDER = " " * 11


def _disables(report: DoctorReport, st: ToolStatus) -> str:
    """What the missing ``st`` disables on this machine: the registry's text, except for gcc
    missing beside another host compiler (``$CC=clang``), which still builds and runs SIL."""
    if st.tool is HOST_COMPILER and st is not report.host and report.host.present:
        return GCC_BESIDE_OTHER_HOST_CC
    gcc_row = next((t for t in report.tools if t.tool is HOST_COMPILER), None)
    if st is report.host and gcc_row is not None and not gcc_row.present:
        return f"as {HOST_COMPILER.name} above (its package installs it)"
    return st.tool.disables


def _tool_lines(report: DoctorReport, st: ToolStatus, name: str, version: str, verbose: bool) -> list[str]:
    lines = [_row("ok" if st.present else "MISSING", name, st.path or "-", version if st.present else st.problem or "")]
    if not st.present:
        lines.append(f"{_UNDER}{'':18} disables: {_disables(report, st)}")
    if verbose:
        lines += [f"{_UNDER}{'':18} checked: {probe}" for probe in st.probes]
        lines += [f"{_UNDER}{'':18} version: {text}" for text in st.version_text.splitlines()]
    return lines


def render(report: DoctorReport, *, quiet: bool = False, verbose: bool = False) -> str:
    """The text ``mbd doctor`` prints (ASCII). ``quiet``: only what is missing and the final
    line; ``verbose``: also how each tool was detected, its whole version text and each ECU's
    measuring command (see the module docstring)."""
    lines = [] if quiet else ["system tools (codegen.tools):"]
    for s in report.tools:
        if not (quiet and s.present):
            lines += _tool_lines(report, s, s.tool.name, s.version, verbose)
    h = report.host
    if not (quiet and h.present):
        lines += _tool_lines(report, h, "host C compiler", f"{h.version} [{report.host_origin}]", verbose)
    ecu_lines = []
    for k, (name, profile, st) in enumerate(report.ecus):
        if st is None:
            ecu_lines.append(f"  {name} ({profile}): no compiler known for this profile: ROM/RAM inconclusive")
        elif not (quiet and st.present):
            state = "ok" if st.present else f"{st.problem}: ROM/RAM inconclusive, codegen prints size: n/a"
            ecu_lines.append(f"  {name} ({profile}): {st.tool.name}, {state}")
        else:
            continue
        if verbose and k < len(report.measured_with) and report.measured_with[k]:
            ecu_lines.append(f"      ROM/RAM measured with: {report.measured_with[k]}")
    if report.ecu_note:
        ecu_lines.append(f"  {report.ecu_note}")
    if ecu_lines:
        lines.append("ECUs of the project (ROM/RAM are measured on the compiler of their profile):")
        lines += ecu_lines
    missing = report.missing
    if missing:
        lines.append(f"missing: {', '.join(s.tool.name for s in missing)}; to install everything missing:")
        lines.append(f"  {install_command([s.tool for s in missing])}")
        lines.append("mbd doctor: MISSING (exit 1)")
    else:
        lines.append("mbd doctor: every tool is present")
    return "\n".join(lines)


def cmd_doctor(args: argparse.Namespace) -> int:
    """``mbd doctor``: print :func:`render` of :func:`examine`; 0 when nothing is missing, else 1."""
    report = examine(args.config.ecus)
    print(render(report, quiet=bool(getattr(args, "quiet", False)), verbose=bool(getattr(args, "verbose", False))))
    return 0 if report.ok else 1
