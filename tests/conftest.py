"""What every test shares: the check that a test which runs a C compiler is marked ``sil``, and
the skip of a test whose system tools are missing.

Missing tools (README "Prerequisites", ``mbd doctor``): a ``sil`` test needs the host C compiler
(the one ``sil.build`` runs: ``$CC``, else Python's build compiler) and ``gcc``; a test marked
``@pytest.mark.tools("clang", ...)`` needs those tools of ``codegen.tools.TOOLS`` too. When one is
missing the test is skipped at collection, before any fixture is built, with the reason naming the
tool and the command that installs it (``needs arm-none-eabi-gcc (not found): sudo apt-get
install -y gcc-arm-none-eabi libnewlib-arm-none-eabi``), so that a machine without gcc gets a
suite of skips rather than failures and errors. A test that picks its tool at run time calls
``support.tools.require(name)``, which skips with the same reason.

The tiers (README, "Tests"): ``pytest`` runs everything but ``slow`` (the gate CI runs);
``pytest -m "not sil and not slow"`` is the fast tier, with no C compiler; ``pytest -m slow`` the
long campaigns. For the fast tier to mean something, ``sil`` must be on every test that compiles
C, and this file enforces it: while a test without the marker runs (its setup, call and teardown,
session fixtures set up for it included), every C compiler on ``PATH`` is shadowed by a recording
shim, so a compiler started by cffi, ``sil.build``, ``subprocess`` or a child process (``mbd
verify`` in a subprocess) is seen, and the test fails naming the commands. The compiler that
``$CC`` names (``sil.build`` honours it) and the one Python was built with (``sysconfig``'s
``CC``, e.g. ``x86_64-linux-gnu-gcc``) are shadowed too: while a guarded test runs, ``$CC`` names
the shim. Another compiler named by an absolute path bypasses the shim; nothing in the toolchain
does that. The shims run the real compiler, so the test behaves as it would without them. A
build served from a warm persistent cache (``build/sil-cache``) runs no compiler and so is not
seen: the check is complete on a fresh checkout, which is what CI runs.

A session fixture that compiles is charged to the first test that asks for it; in the fast tier
that is a test without ``sil``, so the check is complete there.
"""
from __future__ import annotations

import os
import shutil
import stat
import sysconfig
import tempfile
from pathlib import Path

import pytest

from codegen.tools import ToolStatus, host_compiler, status

#: the C compilers the toolchain and the tests run by name
_NAMED = ("gcc", "cc", "clang", "avr-gcc", "arm-none-eabi-gcc")


def _compilers() -> tuple[str, ...]:
    """The names above, plus the one ``$CC`` and Python's own build (``sysconfig``) name."""
    extra = [(os.environ.get("CC") or "").split()[:1], (sysconfig.get_config_var("CC") or "").split()[:1]]
    return tuple(dict.fromkeys([*_NAMED, *(os.path.basename(e[0]) for e in extra if e)]))


COMPILERS = _compilers()
#: the environment variable the shims append their command lines to
LOG_VARIABLE = "MBD_TEST_COMPILER_LOG"

_SHIM = """#!/bin/sh
# recording shim of tests/conftest.py: note the command, then run the real compiler
printf '%s\\n' "{name} $*" >> "${{{log}:-/dev/null}}"
exec {real} "$@"
"""

_state = pytest.StashKey[dict]()


def _install_shims(folder: Path) -> dict[str, str]:
    """A shim per compiler found on ``PATH`` (none for one that is missing, so that a test's
    ``shutil.which`` still tells what is installed): ``{name: real path}``."""
    folder.mkdir(parents=True, exist_ok=True)
    found = {}
    for name in COMPILERS:
        real = shutil.which(name)
        if real is None:
            continue
        shim = folder / name
        shim.write_text(_SHIM.format(name=name, log=LOG_VARIABLE, real=real))
        shim.chmod(shim.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
        found[name] = real
    return found


#: the registry tools every ``sil`` test needs besides the host compiler (they run ``gcc`` by name)
SIL_TOOLS = ("gcc",)
_tools = pytest.StashKey[dict]()


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "tools(*names): needs these system tools (codegen.tools.TOOLS names: clang, "
                            "cppcheck, arm-none-eabi-gcc, avr-gcc, valgrind, gcovr); skipped naming the missing one")
    config.stash[_tools] = {}
    folder = Path(tempfile.mkdtemp(prefix="mbd-compiler-shims-"))
    config.stash[_state] = {"folder": folder, "log": folder / "invocations.log",
                            "compilers": _install_shims(folder / "bin")}


def pytest_unconfigure(config: pytest.Config) -> None:
    state = config.stash.get(_state, None)
    if state is not None:
        shutil.rmtree(state["folder"], ignore_errors=True)


def _status(config: pytest.Config, name: str) -> ToolStatus:
    """The tool's status, found once per session (on the real PATH: collection is before any shim)."""
    found = config.stash[_tools]
    if name not in found:
        found[name] = host_compiler() if name == "host C compiler" else status(name)
    return found[name]


def missing_tools_reason(config: pytest.Config, item: pytest.Item) -> str | None:
    """Why ``item`` cannot run here (its missing tools, each with its install command), or None."""
    needed = []
    if item.get_closest_marker("sil") is not None:
        needed += ["host C compiler", *SIL_TOOLS]
    for mark in item.iter_markers("tools"):
        needed += list(mark.args)
    reasons: dict[str, str] = {}            # by tool: the host compiler is gcc's, said once
    for name in dict.fromkeys(needed):
        st = _status(config, name)
        if not st.present and st.tool.name not in reasons:
            reasons[st.tool.name] = st.reason
    return "; ".join(reasons.values()) or None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        reason = missing_tools_reason(config, item)
        if reason is not None:
            item.add_marker(pytest.mark.skip(reason=reason))


def _guarded(item: pytest.Item) -> bool:
    return item.get_closest_marker("sil") is None


def _log_size(log: Path) -> int:
    try:
        return log.stat().st_size
    except FileNotFoundError:
        return 0


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_setup(item: pytest.Item):
    state = item.config.stash[_state]
    if _guarded(item) and state["compilers"]:
        item.stash[_state] = {"path": os.environ.get("PATH", ""), "log": os.environ.get(LOG_VARIABLE),
                              "cc": os.environ.get("CC"), "start": _log_size(state["log"])}
        os.environ["PATH"] = f"{state['folder'] / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}"
        os.environ[LOG_VARIABLE] = str(state["log"])
        cc = (os.environ.get("CC") or "").split()
        if cc and os.path.basename(cc[0]) in state["compilers"]:
            os.environ["CC"] = " ".join([str(state["folder"] / "bin" / os.path.basename(cc[0])), *cc[1:]])
    yield


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None):
    yield
    saved = item.stash.get(_state, None)
    if saved is not None:
        os.environ["PATH"] = saved["path"]
        if saved["cc"] is None:
            os.environ.pop("CC", None)
        else:
            os.environ["CC"] = saved["cc"]
        if saved["log"] is None:
            os.environ.pop(LOG_VARIABLE, None)
        else:
            os.environ[LOG_VARIABLE] = saved["log"]


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    outcome = yield
    saved = item.stash.get(_state, None)
    if saved is None or saved.get("reported"):
        return
    log = item.config.stash[_state]["log"]
    if _log_size(log) <= saved["start"]:
        return
    with open(log, "rb") as f:
        f.seek(saved["start"])
        commands = f.read().decode(errors="replace").splitlines()
    saved["reported"] = True
    report = outcome.get_result()
    shown = "\n".join(f"  {c[:300]}" for c in commands[:5])
    more = f"\n  ... {len(commands) - 5} more" if len(commands) > 5 else ""
    report.outcome = "failed"
    report.longrepr = (f"{item.nodeid} ran a C compiler ({len(commands)} command(s), in its {call.when}) but "
                       f"is not marked `sil` (tests/conftest.py):\n{shown}{more}\n"
                       "mark it @pytest.mark.sil (or its module: pytestmark = pytest.mark.sil)")
