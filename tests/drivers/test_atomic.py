"""Atomic writes: permissions as a plain open gives them, OSErrors in the error family."""
from __future__ import annotations

import errno
import os
import stat

import pytest

from fullfield.drivers.storage.atomic import atomic_path, check_writable, remove_stale_parts, write_text_atomic
from fullfield.drivers.errors import FullfieldError, StorageError


def test_written_files_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "shared.txt", "x")
        assert stat.S_IMODE((tmp_path / "shared.txt").stat().st_mode) == 0o644
        os.umask(0o077)
        write_text_atomic(tmp_path / "private.txt", "x")
        assert stat.S_IMODE((tmp_path / "private.txt").stat().st_mode) == 0o600
    finally:
        os.umask(old)


def test_a_read_only_folder_is_one_line_naming_it(tmp_path, monkeypatch):
    # The file system's refusal, injected (the suite may run as root, whom chmod does not stop).
    def refuse(*args, **kwargs):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr("fullfield.drivers.storage.atomic.tempfile.mkstemp", refuse)
    with pytest.raises(StorageError, match=r"ro: cannot write into this folder \(Read-only file system\); the file "
                                           r"system is read-only"):
        check_writable(tmp_path / "ro")
    with pytest.raises(StorageError, match=r"x.txt: cannot create the file"):
        write_text_atomic(tmp_path / "x.txt", "x")


def test_an_os_error_while_writing_becomes_a_storage_error_and_leaves_nothing(tmp_path):
    target = tmp_path / "results.h5"
    target.write_text("old")
    with pytest.raises(StorageError, match=r"results.h5: cannot write the file \(No space left on device\); free some"):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert target.read_text() == "old"                      # the old file untouched
    assert [p.name for p in tmp_path.iterdir()] == ["results.h5"]   # no .part left
    err = StorageError.of(OSError(errno.EROFS, "Read-only file system"), tmp_path, "write")
    assert isinstance(err, OSError) and isinstance(err, FullfieldError) and err.errno == errno.EROFS


def test_check_writable_leaves_nothing_behind(tmp_path):
    assert check_writable(tmp_path / "a" / "b") == tmp_path / "a" / "b"
    assert list(tmp_path.iterdir()) == []                   # not made: only checked where it would be
    (tmp_path / "file").write_text("x")
    with pytest.raises(StorageError, match=r"file/res: cannot write into this folder \(Not a directory\)"):
        check_writable(tmp_path / "file" / "res")


def test_parts_left_by_killed_writers_are_removed_and_live_ones_kept(tmp_path):
    import subprocess

    dead = subprocess.Popen(["true"])
    dead.wait()
    stale = tmp_path / f".session.h5.{dead.pid}.abc123.part"
    stale.write_bytes(b"x" * 100)
    live = tmp_path / f".session.h5.{os.getpid()}.def456.part"
    live.write_bytes(b"y")
    foreign = tmp_path / ".notes.part"                        # not ours: left alone
    foreign.write_bytes(b"z")
    assert remove_stale_parts(tmp_path) == [stale]
    assert not stale.exists() and live.exists() and foreign.exists()
    assert remove_stale_parts(tmp_path / "missing") == []
    # The writer names its temporary file so.
    with atomic_path(tmp_path / "out.txt") as tmp:
        assert tmp.name.startswith(f".out.txt.{os.getpid()}.") and tmp.name.endswith(".part")
        tmp.write_text("done")


def test_the_next_analyze_into_the_folder_removes_what_a_killed_run_left(tmp_path, capsys):
    import subprocess

    from fullfield.analysis.pipeline.cli import main as analyze_main

    dead = subprocess.Popen(["true"])
    dead.wait()
    out = tmp_path / "res"
    (out / "figures").mkdir(parents=True)
    stale = out / "figures" / f".mac.png.{dead.pid}.x1y2z3.part"
    stale.write_bytes(b"half a figure")
    assert analyze_main([str(tmp_path / "missing.h5"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"analyze: note: removed {stale}, left by a run killed while writing it" in err
    assert not stale.exists()
