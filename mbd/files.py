"""Writing output folders whole: nothing is ever left half-written.

Every command that writes a folder of results (``mbd codegen``'s ``generated_c/<ecu>/``,
``mbd verify``'s ``build/report/``) writes it into a fresh sibling folder and renames that into
place, so a reader sees either the old folder or the new one, never a mixture.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from mbd.errors import MbdError


def check_replaceable(target: Path, error: type[MbdError] = MbdError, marker: str | None = None) -> None:
    """Raise ``error`` unless :func:`staged_folder` may replace ``target``: a missing or empty
    folder, or one holding ``marker`` (a folder this writer made). Called up front by commands
    that run long before they write."""
    target = Path(target)
    if str(target) in ("", "."):
        raise error("the output folder must be named (not empty, not '.')")
    if target.exists() and not target.is_dir():
        raise error(f"{target} exists and is not a folder")
    if marker is not None and target.is_dir() and any(target.iterdir()) and not (target / marker).exists():
        raise error(f"{target} is a folder this tool did not write (it has no {marker}); refusing to replace it: "
                    "choose another output folder or empty this one")


@contextmanager
def staged_folder(target: Path, error: type[MbdError] = MbdError, marker: str | None = None) -> Iterator[Path]:
    """A fresh folder next to ``target`` to write into; on a clean exit it replaces ``target`` by
    rename. Until then ``target`` is untouched; if anything fails it is left (or put back) as it
    was and the staging folder is removed. ``error`` is raised when ``target`` is not a folder.

    ``marker`` names a file that every folder this writer produces contains: an existing
    non-empty ``target`` without it is refused, so that ``--out ~`` or a mistyped path never
    deletes a folder the tool did not write."""
    target = Path(target)
    check_replaceable(target, error, marker)
    parent = target.parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.new-", dir=parent))
    old = parent / f".{target.name}.old-{tmp.name.rsplit('-', 1)[-1]}"
    moved_old = False
    try:
        yield tmp
        os.chmod(tmp, 0o755)  # mkdtemp makes it private; the output is an ordinary folder
        if target.exists():
            os.rename(target, old)
            moved_old = True
        os.rename(tmp, target)
    except BaseException:
        if moved_old and not target.exists():
            os.rename(old, target)
            moved_old = False
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if moved_old:
        shutil.rmtree(old, ignore_errors=True)
