"""Writing output folders whole: nothing is ever left half-written.

Every command that writes a folder of results (``mbd codegen``'s ``generated_c/<ecu>/``,
``mbd verify``'s ``build/report/``) writes it into a fresh sibling folder and renames that into
place, so a reader sees either the old folder or the new one, never a mixture.

The swap, for a target ``<parent>/<name>``:

1. write everything into ``<parent>/.<name>.new-<id>`` (``tempfile.mkdtemp``);
2. rename the old ``<name>`` (if any) to ``<parent>/.<name>.old-<id>``, the backup;
3. rename ``.<name>.new-<id>`` to ``<name>``;
4. delete the backup.

A Python exception anywhere in 1-3 puts the backup back and deletes the staging folder. A kill
(SIGKILL, power loss) cannot run that handler: between 2 and 3 there is no ``<name>`` at all.
:func:`recover` repairs that, and every :func:`staged_folder` calls it first, as do the commands
that only read such a folder (``codegen --check``, ``mbd verify``'s check of ``generated_c/``):

* ``<name>`` missing and a backup present: the swap was cut between 2 and 3: the backup is
  renamed back to ``<name>`` (the swap is rolled back; the new content is discarded, since a
  staging folder cannot be told complete from half-written). With several backups (only possible
  if a run's recovery was itself cut short) the most recently renamed one (``st_ctime``) wins;
* otherwise any backup is a leftover of a swap cut after 3, and is deleted;
* any staging folder ``.<name>.new-*`` is a leftover of a run cut during 1 or 2, and is deleted.

So at the next run the target holds either the complete old or the complete new folder, never
neither and never a mixture. A writer holds an exclusive ``flock`` on the parent folder from its recovery to the end of its
swap, so two writers of one parent take turns, and a reader's :func:`recover` (``codegen
--check``) leaves a swap in progress alone instead of taking its staging folder for a leftover
(where ``fcntl`` does not exist, as on Windows, there is no lock, and concurrent runs are not
supported).

Files and folders written this way get the permissions any ordinary ``open``/``mkdir`` would give
them (``0o666 & ~umask`` for a file, ``0o777 & ~umask`` for a folder: :func:`file_mode`,
:func:`folder_mode`), not the private ``0o600``/``0o700`` of ``tempfile``'s staging: a report or a
CSV that a colleague or a CI artifact upload cannot read is not a result. Single files are
written by :func:`atomic_write` (a temporary file in the same folder, renamed over the target).

Folders that commands write *into* file by file (``mbd sim``'s and ``mbd sil``'s output folders)
carry a marker file too (:func:`check_output_folder`, :func:`claim_output_folder`): a non-empty
folder without it is refused before any work, so ``--out ~`` never overwrites a user's files.
"""
from __future__ import annotations

import os
import re
import shutil
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

from mbd.errors import MbdError, OutputFolderError

try:
    import fcntl
except ImportError:      # Windows: no flock; _parent_lock then locks nothing
    fcntl = None  # type: ignore[assignment]


_UMASK_LOCK = threading.Lock()


def current_umask() -> int:
    """The process's umask, read without changing it where the system allows (Linux: the
    ``Umask:`` line of ``/proc/self/status``); elsewhere by setting and restoring it, under a lock
    (a thread creating a file in between would get the wrong mode otherwise only from another
    caller of this function)."""
    try:
        with open("/proc/self/status", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode ``open(path, "w")`` gives a new file: ``0o666 & ~umask``."""
    return 0o666 & ~current_umask()


def folder_mode() -> int:
    """The mode ``mkdir`` gives a new folder: ``0o777 & ~umask``."""
    return 0o777 & ~current_umask()


def _renamed(e: OSError, tmp: Path, target: Path) -> OSError:
    """``e`` with a file name inside the staging ``tmp`` replaced by the same name inside
    ``target``: an error names the user's path, never the staging file or folder."""
    def mapped(name: object) -> object:
        if isinstance(name, (str, os.PathLike)):
            text = os.fspath(name)
            if isinstance(text, str) and (text == str(tmp) or text.startswith(str(tmp) + os.sep)):
                return str(target) + text[len(str(tmp)):]
        return name
    if e.errno is None or (mapped(e.filename) == e.filename and mapped(e.filename2) == e.filename2):
        return e
    return type(e)(e.errno, e.strerror, mapped(e.filename), None, mapped(e.filename2))


def atomic_write(path: "str | os.PathLike[str]", write: Callable[[Path], object]) -> Path:
    """Write the file ``path`` whole or not at all: ``write(tmp)`` writes a temporary file in the
    same folder (created first, like ``mkdir -p``), which then gets the ordinary mode
    (:func:`file_mode`) and is renamed over ``path``. If anything fails, ``Ctrl-C`` included,
    the temporary file is removed and ``path`` is as it was; an ``OSError`` names ``path``,
    not the temporary file. Returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    tmp = Path(name)
    try:
        try:
            os.fchmod(fd, file_mode())   # mkstemp makes it 0600: the result is an ordinary file
        except (AttributeError, OSError):  # no fchmod (Windows): the mode is the system's default
            pass
        os.close(fd)
        fd = -1
        write(tmp)
        os.replace(tmp, path)
    except OSError as e:
        _discard(fd, tmp)
        raise _renamed(e, tmp, path) from None
    except BaseException:
        _discard(fd, tmp)
        raise
    return path


def _discard(fd: int, tmp: Path) -> None:
    """Close and remove a temporary file; failing to is not worth hiding the error that led here."""
    try:
        if fd >= 0:
            os.close(fd)
        os.unlink(tmp)
    except OSError:
        pass


def _leftovers(target: Path) -> tuple[list[Path], list[Path]]:
    """The backups (``.<name>.old-<id>``) and staging folders (``.<name>.new-<id>``) of ``target``
    in its parent folder. ``<id>`` is ``tempfile.mkdtemp``'s random suffix: matching it exactly
    keeps a target named ``a`` from claiming the backups of a target named ``a.old-x``."""
    parent = target.parent
    pattern = re.compile(rf"\.{re.escape(target.name)}\.(old|new)-[A-Za-z0-9_]+")
    backups, staging = [], []
    try:
        entries = list(parent.iterdir())
    except OSError:           # no parent folder (nothing to recover), or not readable
        return [], []
    for p in entries:
        m = pattern.fullmatch(p.name)
        if m and p.is_dir() and not p.is_symlink():
            (backups if m.group(1) == "old" else staging).append(p)
    return backups, staging


@contextmanager
def _parent_lock(target: Path, wait: bool) -> Iterator[bool]:
    """An exclusive ``flock`` on the folder that holds ``target`` (no lock file is left behind),
    held by a writer from its recovery to the end of its swap. Yields whether it was taken: with
    ``wait=False`` it is not when another process holds it, i.e. is writing a sibling right now.
    Where there is no ``fcntl`` (Windows) or the folder cannot be opened, nothing is locked."""
    if fcntl is None:
        yield True
        return
    try:
        fd = os.open(target.parent, os.O_RDONLY)
    except OSError:
        yield True
        return
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        yield True
    finally:
        os.close(fd)  # closing releases the lock


def recover(target: Path) -> str | None:
    """Finish the recovery of a swap of ``target`` that a kill cut short (the rules are in the
    module docstring): restore the backup when ``target`` is missing, delete leftover backups and
    staging folders. Returns a sentence saying what was restored, or None when nothing was
    (deleting leftovers alone is not reported). A writer at work in the same folder (it holds
    the folder's lock) is left alone: its staging folder and backup are not leftovers."""
    target = Path(target)
    with _parent_lock(target, wait=False) as free:
        return _recover(target) if free else None


def _recover(target: Path) -> str | None:
    backups, staging = _leftovers(target)
    restored = None
    if backups and not target.exists() and not target.is_symlink():
        newest = max(backups, key=lambda p: p.stat().st_ctime_ns)
        os.rename(newest, target)
        backups.remove(newest)
        restored = (f"{target}: restored the previous folder from {newest.name} (an earlier run was killed while "
                    "replacing it)")
    for p in backups + staging:
        shutil.rmtree(p, ignore_errors=True)
    return restored


def _obstacle(folder: Path) -> tuple[Path, str] | None:
    """Why files cannot be written into ``folder``: the nearest existing one of ``folder`` and its
    ancestors (the one ``mkdir -p`` would create the rest in) and what is wrong with it (``is not
    a folder``, ``is not writable``); None when nothing is."""
    probe = Path(folder).absolute()
    while not probe.exists() and not probe.is_symlink() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        return probe, "is not a folder"
    if not os.access(probe, os.W_OK | os.X_OK):
        return probe, "is not writable (permission denied)"
    return None


def check_creatable(folder: Path, error: type[MbdError] = OutputFolderError, what: str = "output folder") -> None:
    """Raise ``error`` naming ``folder`` unless files can be written into it: it is a writable
    folder, or it does not exist and its nearest existing ancestor is a writable folder (so
    ``mkdir -p`` would succeed). Called before a command starts its work, so that a long run
    does not end in "cannot write there"."""
    folder = Path(folder)
    if str(folder) == "":
        raise error(f"the {what} must be named (not empty)")
    found = _obstacle(folder)
    if found is not None:
        probe, why = found
        if probe == folder.absolute():
            raise error(f"{what} {folder}: {'exists and ' if why == 'is not a folder' else ''}{why}", file=str(folder))
        raise error(f"cannot create the {what} {folder}: {probe} {why}", file=str(folder))


def check_replaceable(target: Path, error: type[MbdError] = OutputFolderError, marker: str | None = None) -> None:
    """Raise ``error`` unless :func:`staged_folder` may replace ``target``: a missing or empty
    folder, or one holding ``marker`` (a folder this writer made), in a parent folder that exists
    or can be created and is writable (the staging folder and the backup are made there). Called
    up front by commands that run long before they write."""
    target = Path(target)
    if str(target) in ("", "."):
        raise error("the output folder must be named (not empty, not '.')")
    if target.exists() and not target.is_dir():
        raise error(f"{target} exists and is not a folder", file=str(target))
    if marker is not None and target.is_dir() and any(target.iterdir()) and not (target / marker).exists():
        raise error(f"{target} is a folder this tool did not write (it has no {marker}); refusing to replace it: "
                    "choose another output folder or empty this one", file=str(target))
    found = _obstacle(target.absolute().parent)
    if found is not None:
        raise error(f"cannot create the output folder {target}: {found[0]} {found[1]}", file=str(target))


def check_output_folder(folder: Path, marker: str, error: type[MbdError] = OutputFolderError,
                        what: str = "output folder") -> None:
    """Raise ``error`` naming ``folder`` unless a command may write its files into it: it can be
    created (:func:`check_creatable`: not a file, not under a file, not read-only), and it is
    missing, empty, or holds ``marker`` (a folder this command wrote before, see
    :func:`claim_output_folder`). Unlike :func:`staged_folder` the folder is not replaced whole:
    files are written into it one by one (each atomically) and others are left alone."""
    folder = Path(folder)
    check_creatable(folder, error, what)
    if folder.is_dir() and not (folder / marker).exists() and any(folder.iterdir()):
        raise error(f"{what} {folder} is a folder this tool did not write (it has no {marker}); refusing to "
                    "write into it: choose another output folder or empty this one", file=str(folder))


def claim_output_folder(folder: Path, marker: str, text: str) -> Path:
    """Create ``folder`` (like ``mkdir -p``) and its ``marker`` file (``text``, written
    atomically) if it has none, so that :func:`check_output_folder` accepts it next time.
    Returns ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / marker).exists():
        atomic_write(folder / marker, lambda tmp: tmp.write_text(text, encoding="utf-8"))
    return folder


@contextmanager
def staged_folder(target: Path, error: type[MbdError] = OutputFolderError, marker: str | None = None) -> Iterator[Path]:
    """A fresh folder next to ``target`` to write into; on a clean exit it replaces ``target`` by
    rename. Until then ``target`` is untouched; if anything fails it is left (or put back) as it
    was and the staging folder is removed. ``error`` is raised, naming ``target``, when ``target``
    is not a folder or its parent cannot be created or written. A swap that an earlier run left
    half done is recovered first (:func:`recover`).

    ``marker`` names a file that every folder this writer produces contains: an existing
    non-empty ``target`` without it is refused, so that ``--out ~`` or a mistyped path never
    deletes a folder the tool did not write."""
    target = Path(target)
    check_replaceable(target, error, marker)
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:  # named by the user's path, not by the staging folder's
        raise error(f"cannot write the output folder {target}: {e.strerror or e}", file=str(target)) from None
    with _parent_lock(target, wait=True):
        _recover(target)
        check_replaceable(target, error, marker)  # again: the recovery may have restored it
        with _swap(target, parent, error) as tmp:
            yield tmp


@contextmanager
def _swap(target: Path, parent: Path, error: type[MbdError]) -> Iterator[Path]:
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.new-", dir=parent))
    except OSError as e:
        raise error(f"cannot write the output folder {target}: {e.strerror or e}", file=str(target)) from None
    old = parent / f".{target.name}.old-{tmp.name.rsplit('-', 1)[-1]}"
    moved_old = False
    try:
        try:
            yield tmp
            os.chmod(tmp, folder_mode())  # mkdtemp makes it 0700; the output is an ordinary folder
            if target.exists():
                os.rename(target, old)
                moved_old = True
            os.rename(tmp, target)
        except OSError as e:   # named by the user's path, never by the staging folder's
            raise _renamed(e, tmp, target) from None
    except BaseException:
        if moved_old and not target.exists():
            os.rename(old, target)
            moved_old = False
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if moved_old:
        shutil.rmtree(old, ignore_errors=True)
