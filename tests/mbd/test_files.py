"""mbd.files: the output-folder swap and its recovery (module docstring), including a writer at
work in the same folder, which a reader's recovery must leave alone (found by review)."""
from __future__ import annotations

from pathlib import Path

import pytest

from mbd import files
from mbd.errors import OutputFolderError


def _folder(path: Path, text: str) -> Path:
    path.mkdir(parents=True)
    (path / "a.txt").write_text(text)
    return path


def test_a_swap_replaces_the_folder_whole(tmp_path):
    target = _folder(tmp_path / "out", "old")
    with files.staged_folder(target) as tmp:
        (tmp / "a.txt").write_text("new")
        assert (target / "a.txt").read_text() == "old"      # untouched until the swap
    assert (target / "a.txt").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging folder, no backup


def test_a_failure_inside_leaves_the_old_folder(tmp_path):
    target = _folder(tmp_path / "out", "old")
    with pytest.raises(RuntimeError):
        with files.staged_folder(target) as tmp:
            (tmp / "a.txt").write_text("half")
            raise RuntimeError("the writer failed")
    assert (target / "a.txt").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_kill_between_the_renames_is_rolled_back_by_the_next_recovery(tmp_path):
    target = tmp_path / "out"
    _folder(tmp_path / ".out.old-abc123", "old")            # step 2 done, step 3 not: no target
    _folder(tmp_path / ".out.new-abc123", "new, maybe half")
    note = files.recover(target)
    assert note and "restored the previous folder" in note
    assert (target / "a.txt").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_recovery_leaves_a_writer_at_work_alone(tmp_path):
    target = _folder(tmp_path / "out", "old")
    staging = _folder(tmp_path / ".out.new-xyz789", "being written")
    with files._parent_lock(target, wait=True) as held:     # a writer between its steps 1 and 3
        assert held
        assert files.recover(target) is None                 # e.g. `mbd codegen --check` meanwhile
        assert staging.is_dir() and (staging / "a.txt").read_text() == "being written"
    # with no writer, the same folder is a leftover of a killed run
    assert files.recover(target) is None and not staging.exists()
    assert (target / "a.txt").read_text() == "old"


def test_a_target_under_a_file_is_refused_naming_the_users_path(tmp_path):
    (tmp_path / "afile").write_text("")
    with pytest.raises(OutputFolderError, match="afile"):
        with files.staged_folder(tmp_path / "afile" / "out"):
            pass


# ------------------------------------------------------------------ permissions, single files, markers
import contextlib  # noqa: E402
import errno  # noqa: E402
import os  # noqa: E402
import stat  # noqa: E402


@contextlib.contextmanager
def _umask(mask: int):
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077, 0o002])
def test_the_umask_is_read_as_the_system_applies_it(tmp_path, mask):
    with _umask(mask):
        assert files.current_umask() == mask
        # what an ordinary open() and mkdir() give, the reference the writers must match
        (tmp_path / "plain").write_text("x")
        (tmp_path / "plain_dir").mkdir()
        assert files.file_mode() == _mode(tmp_path / "plain") == 0o666 & ~mask
        assert files.folder_mode() == _mode(tmp_path / "plain_dir") == 0o777 & ~mask


@pytest.mark.parametrize("mask", [0o022, 0o027])
def test_an_atomic_file_and_a_staged_folder_get_the_ordinary_permissions(tmp_path, mask):
    """mkstemp and mkdtemp make 0600 and 0700: a file written through them must be chmod-ed to
    what open() would have made (it was not: every CSV, PNG and baseline was 0600)."""
    with _umask(mask):
        path = files.atomic_write(tmp_path / "sub" / "a.csv", lambda tmp: tmp.write_text("1,2\n"))
        with files.staged_folder(tmp_path / "report") as tmp:
            (tmp / "index.html").write_text("<p>")
    assert path.read_text() == "1,2\n"
    assert _mode(path) == 0o666 & ~mask
    assert _mode(tmp_path / "report") == 0o777 & ~mask
    assert _mode(tmp_path / "report" / "index.html") == 0o666 & ~mask
    assert sorted(p.name for p in (tmp_path / "sub").iterdir()) == ["a.csv"]   # no temporary file left


def test_an_atomic_write_that_fails_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "a.csv"
    target.write_text("old")

    def half(tmp: Path) -> None:
        tmp.write_text("half")
        raise KeyboardInterrupt       # Ctrl-C in the middle of the write

    with pytest.raises(KeyboardInterrupt):
        files.atomic_write(target, half)
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv"]


def test_an_error_names_the_users_path_not_the_temporary_file(tmp_path):
    target = tmp_path / "a.csv"

    def full(tmp: Path) -> None:      # what a full disk raises: the OS names the file written
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))

    with pytest.raises(OSError) as info:
        files.atomic_write(target, full)
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(target)
    assert list(tmp_path.iterdir()) == []


def test_an_error_inside_a_staged_folder_names_the_target_not_the_staging_folder(tmp_path):
    target = tmp_path / "report"
    with pytest.raises(FileNotFoundError) as info:
        with files.staged_folder(target) as tmp:
            (tmp / "img" / "a.png").write_bytes(b"")      # a real error: no img/ folder in the staging one
    assert info.value.filename == str(target / "img" / "a.png")
    assert ".new-" not in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_an_output_folder_needs_its_marker_once_it_holds_anything(tmp_path):
    marker = ".mbd-sim"
    files.check_output_folder(tmp_path / "new", marker)        # missing: fine
    (tmp_path / "empty").mkdir()
    files.check_output_folder(tmp_path / "empty", marker)      # empty: fine
    home = tmp_path / "home"
    home.mkdir()
    (home / "thesis.tex").write_text("years of work")
    with pytest.raises(OutputFolderError, match=rf"output folder {home} is a folder this tool did not write "
                       rf"\(it has no \.mbd-sim\); refusing to write into it"):
        files.check_output_folder(home, marker)
    claimed = files.claim_output_folder(tmp_path / "out" / "sim", marker, "written by a test\n")
    assert (claimed / marker).read_text() == "written by a test\n"
    (claimed / "hill.csv").write_text("t\n")
    files.check_output_folder(claimed, marker)                 # its own folder, with files: fine
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputFolderError, match="exists and is not a folder"):
        files.check_output_folder(tmp_path / "file", marker)


def test_a_read_only_output_folder_is_refused(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root may write into a read-only folder")
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    with pytest.raises(OutputFolderError, match=f"output folder {ro}: is not writable"):
        files.check_output_folder(ro, ".mbd-sim")
