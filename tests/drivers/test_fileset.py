"""A run's files published as one set: all or nothing visible, a kill mid-way finished by the next run."""
from __future__ import annotations

import errno
import json
import os
import subprocess
from pathlib import Path

import pytest

from fullfield.drivers.errors import StorageError
from fullfield.drivers.storage.fileset import MANIFEST, FileSet, published_files, recover, tidy


def _dead_pid() -> int:
    done = subprocess.Popen(["true"])
    done.wait()
    return done.pid


def _visible(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()
                  and not p.name.startswith("."))


def test_nothing_is_visible_until_published_and_the_old_set_is_replaced_whole(tmp_path):
    first = FileSet(tmp_path)
    first.write_text("results.txt", "run 1")
    first.write_text("figures/a.png", "a1")
    first.write_text("figures/b.png", "b1")
    assert _visible(tmp_path) == []                     # written, not yet published
    first.publish()
    (tmp_path / "notes.txt").write_text("the user's")    # not ours: never touched
    assert published_files(tmp_path) == ["results.txt", "figures/a.png", "figures/b.png"]
    second = FileSet(tmp_path)
    second.write_text("results.txt", "run 2")
    second.write_text("figures/a.png", "a2")
    assert (tmp_path / "results.txt").read_text() == "run 1"
    second.publish()
    # b.png belonged to run 1 only: gone with it, so no figure of another run is left beside run 2's.
    assert _visible(tmp_path) == ["figures/a.png", "notes.txt", "results.txt"]
    assert (tmp_path / "results.txt").read_text() == "run 2" and (tmp_path / "figures/a.png").read_text() == "a2"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == [MANIFEST]


def test_a_run_that_fails_before_publishing_leaves_the_previous_set(tmp_path):
    with FileSet(tmp_path) as first:
        first.write_text("results.txt", "run 1")
        first.publish()
    with pytest.raises(RuntimeError):
        with FileSet(tmp_path) as second:
            second.write_text("results.txt", "run 2")
            raise RuntimeError("the report failed")
    assert (tmp_path / "results.txt").read_text() == "run 1"
    assert sorted(p.name for p in tmp_path.iterdir()) == [MANIFEST, "results.txt"]   # no temporary left


def test_a_publication_killed_half_way_is_finished_by_the_next_run(tmp_path):
    old = FileSet(tmp_path)
    old.write_text("results.txt", "run 1")
    old.write_text("report.html", "report 1")
    old.write_text("figures/only-in-1.png", "x")
    old.publish()
    # What a run killed after its second rename leaves: a journal of a dead process, one file placed.
    pid = _dead_pid()
    staged = {}
    for name, text in (("results.txt", "run 2"), ("report.html", "report 2"), (MANIFEST, json.dumps(
            {"files": ["results.txt", "report.html"]}))):
        tmp = tmp_path / f".{name}.{pid}.abc.part"
        tmp.write_text(text)
        staged[name] = tmp.name
    journal = {"place": [[staged["results.txt"], "results.txt"], [staged["report.html"], "report.html"],
                         [staged[MANIFEST], MANIFEST]], "remove": ["figures/only-in-1.png"]}
    (tmp_path / f".publish.{pid}.json").write_text(json.dumps(journal))
    os.replace(tmp_path / staged["results.txt"], tmp_path / "results.txt")
    assert (tmp_path / "report.html").read_text() == "report 1"          # mixed, until ...
    notes = tidy(tmp_path, ("figures",))
    assert notes == [f"finished publishing the results a killed run left half placed (.publish.{pid}.json)"]
    assert (tmp_path / "results.txt").read_text() == "run 2" and (tmp_path / "report.html").read_text() == "report 2"
    assert not (tmp_path / "figures" / "only-in-1.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == [MANIFEST, "report.html", "results.txt"]
    assert published_files(tmp_path) == ["results.txt", "report.html"]


def test_a_live_runs_journal_and_files_are_left_alone(tmp_path):
    (tmp_path / f".publish.{os.getpid()}.json").write_text(json.dumps({"place": [], "remove": ["x"]}))
    (tmp_path / "x").write_text("kept")
    assert recover(tmp_path) == [] and (tmp_path / "x").exists()


def test_a_manifest_cannot_make_a_publication_remove_files_outside_the_folder(tmp_path):
    outside = tmp_path / "precious.txt"
    outside.write_text("keep")
    out = tmp_path / "out"
    out.mkdir()
    (out / MANIFEST).write_text(json.dumps({"files": ["../precious.txt", str(outside), "ok.txt"]}))
    assert published_files(out) == ["ok.txt"]
    FileSet(out).publish()
    assert outside.read_text() == "keep"
    with pytest.raises(Exception, match="must be named inside"):
        FileSet(out).write_text("../escape.txt", "x")


def test_a_full_disk_while_writing_a_file_of_the_set_is_one_line_and_leaves_the_old_set(tmp_path):
    first = FileSet(tmp_path)
    first.write_text("results.txt", "run 1")
    first.publish()
    second = FileSet(tmp_path)
    with pytest.raises(StorageError, match=r"report.html: cannot write the file \(No space left on device\)"):
        with second.file("report.html") as tmp:
            tmp.write_text("half")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    second.discard()
    assert sorted(p.name for p in tmp_path.iterdir()) == [MANIFEST, "results.txt"]


def test_a_folder_given_relative_to_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    outputs = FileSet("out")
    outputs.write_text("figures/a.png", "a")
    outputs.write_text("results.txt", "r")
    assert outputs.publish() == [Path("out/figures/a.png"), Path("out/results.txt")]
    assert _visible(tmp_path / "out") == ["figures/a.png", "results.txt"]
    assert not list((tmp_path / "out").glob("**/*.part"))
