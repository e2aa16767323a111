"""``mbd doctor``: which system tools are installed, which are missing, what each missing one
disables, and the one command that installs them all.

The tools and how each is detected are :mod:`codegen.tools` (a cross compiler counts only with its
C library and its ``size``). Besides the registry's tools, the host C compiler that SIL builds run
is checked as ``sil.build`` picks it (``$CC``, else Python's own build compiler); and, when the
project's ECU map imports, each ECU is listed with the compiler its ROM/RAM is measured with.

Exit status: 0 when every tool is present, 1 when one is missing (the list says what it disables);
2 only for bad input, as every command.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass

from codegen.memory import toolchain_status
from codegen.tools import TOOLS, ToolStatus, host_compiler, host_compiler_command, install_command, status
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
    note = ""
    if ecu_map_module:
        try:
            for name, ecu in load_ecu_map(ecu_map_module).items():
                ecus.append((name, ecu.profile.name, toolchain_status(ecu.profile)[1]))
        except MbdError as e:       # doctor still answers for the tools
            note = f"the ECU map {ecu_map_module} does not load: {e}"
    return DoctorReport(tools, host_compiler(version=True), f"{command!r} from {origin}", tuple(ecus), note)


def _row(mark: str, name: str, where: str, version: str) -> str:
    return f"  {mark:<8} {name:<18} {where:<34} {version}".rstrip()


def render(report: DoctorReport) -> str:
    """The text ``mbd doctor`` prints (ASCII)."""
    lines = ["system tools (codegen.tools):"]
    for s in report.tools:
        lines.append(_row("ok" if s.present else "MISSING", s.tool.name, s.path or "-",
                          s.version if s.present else s.problem or ""))
        if not s.present:
            lines.append(f"{'':11}{'':18} disables: {s.tool.disables}")
    h = report.host
    lines.append(_row("ok" if h.present else "MISSING", "host C compiler", h.path or "-",
                      f"{h.version} [{report.host_origin}]" if h.present else h.problem or ""))
    if not h.present:
        lines.append(f"{'':11}{'':18} disables: {h.tool.disables}")
    if report.ecus or report.ecu_note:
        lines.append("ECUs of the project (ROM/RAM are measured on the compiler of their profile):")
        for name, profile, st in report.ecus:
            if st is None:
                lines.append(f"  {name} ({profile}): no compiler known for this profile: ROM/RAM inconclusive")
            else:
                state = "ok" if st.present else f"{st.problem}: ROM/RAM inconclusive, codegen prints size: n/a"
                lines.append(f"  {name} ({profile}): {st.tool.name}, {state}")
        if report.ecu_note:
            lines.append(f"  {report.ecu_note}")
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
    print(render(report))
    return 0 if report.ok else 1
