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
