"""The tests' side of the tool registry (``codegen.tools``): skip for a missing tool with the
registry's reason, and a ``PATH`` without chosen tools for a child process that must not find them."""
from __future__ import annotations

import fnmatch
import os
from pathlib import Path

import pytest

from codegen.tools import status

#: what a C compiler is called on a Debian machine (gcc, cc, x86_64-linux-gnu-gcc-12, clang-14,
#: arm-none-eabi-gcc, avr-gcc, c89, c99): what :func:`path_without` leaves out for "no compiler"
COMPILER_PATTERNS = ("gcc", "gcc-*", "*-gcc", "*-gcc-*", "cc", "*-cc", "c89*", "c99*", "clang", "clang-*", "clang++*",
                     "g++*", "*-g++*", "c++")


def require(*names: str) -> None:
    """Skip the running test when a tool of ``codegen.tools.TOOLS`` is missing, naming it and
    its install command (as ``@pytest.mark.tools`` does at collection)."""
    for name in names:
        st = status(name)
        if not st.present:
            pytest.skip(st.reason)


def path_without(folder: Path, patterns: tuple[str, ...] = COMPILER_PATTERNS, path: str | None = None) -> str:
    """A ``PATH`` of one folder (created in ``folder``) holding a link to every command of ``path``
    (default: this process's ``PATH``) whose name matches none of ``patterns`` (fnmatch): the
    machine as it is, without those tools."""
    folder.mkdir(parents=True, exist_ok=True)
    for entry in (path if path is not None else os.environ.get("PATH", "")).split(os.pathsep):
        if not entry or not os.path.isdir(entry):
            continue
        for name in sorted(os.listdir(entry)):
            target = os.path.join(entry, name)
            link = folder / name
            if link.exists() or link.is_symlink() or any(fnmatch.fnmatchcase(name, p) for p in patterns):
                continue
            if os.path.isfile(target) and os.access(target, os.X_OK):
                link.symlink_to(target)
    return str(folder)
