"""A campaign's rough edges: session names that clash or hide, half-published folders, formula cells.

Fast tests call the campaign's folder naming and `write_campaign` with made-up rows; one slow
test runs a real campaign of two sessions whose names clash with the campaign's own files.
"""
from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from fullfield.analysis.pipeline import campaign
from fullfield.analysis.pipeline.campaign import PUBLISHED, CampaignRow, run_campaign, write_campaign
from fullfield.analysis.pipeline.cli import main as analyze_main
from fullfield.drivers.errors import FormatError, StorageError
from fullfield.drivers.storage.fileset import MANIFEST, FileSet, published_files, recover, tidy
from tests.conftest import FAST_ANALYSIS, REPO, analyze_fails

QUICK = [*FAST_ANALYSIS, "--set", "dic.step=16", "--set", "dic.rows=1", "--set", "report.enabled=false"]


def _dead_pid() -> int:
    done = subprocess.Popen(["true"])
    done.wait()
    return done.pid


def _key(name: str) -> str:
    return name.casefold()


def _row(session: str, folder: Path, **summary) -> CampaignRow:
    x = np.linspace(0.0, 1.0, 20)
    return CampaignRow(session, str(folder), 0, summary={"frequencies_hz": [12.5, 80.25], **summary},
                       profiles={"camera": (x, 0.01 - 1e-3 * x)})


def _half_published(out: Path, pid: int, names: dict[str, str]) -> Path:
    """What an old run whose first rename failed leaves: a journal of a dead process, nothing placed."""
    place = []
    for name, text in names.items():
        tmp = out / f".{name}.{pid}.abc.part"
        tmp.write_text(text)
        place.append([tmp.name, name])
    manifest = out / f".{MANIFEST}.{pid}.abc.part"
    manifest.write_text(json.dumps({"files": list(names)}))
    place.append([manifest.name, MANIFEST])
    journal = out / f".publish.{pid}.json"
    journal.write_text(json.dumps({"place": place, "remove": []}))
    return journal


def _parts(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.glob(".*.part"))


# -- session folders -------------------------------------------------------------------
def test_session_folders_never_take_a_campaign_file_nor_hide_and_stay_distinct(tmp_path):
    stems = ["campaign.csv", "Campaign.HTML", "campaign_profile.png", ".fileset.json", ".cache", ".", "_cache",
             "session", "session-2", "SESSION", "session", "campaign.csv.", "CAMPAIGN.CSV"]
    folders = campaign._folders([Path(f"d{i}") / f"{stem}.h5" for i, stem in enumerate(stems)], tmp_path)
    names = [f.name for f in folders]
    assert names == ["campaign.csv-session", "Campaign.HTML-session", "campaign_profile.png-session",
                     "_fileset.json", "_cache", "_", "_cache-2", "session", "session-2", "SESSION-3", "session-4",
                     "campaign.csv.-session", "CAMPAIGN.CSV-session-2"]
    assert all(f.parent == tmp_path for f in folders)
    # Distinct as a case-insensitive file system sees them, none hidden, none a campaign file.
    assert len({_key(n).rstrip(". ") for n in names}) == len(names)
    assert not any(n.startswith(".") for n in names)
    assert not {_key(n) for n in names} & {_key(n) for n in (*PUBLISHED, MANIFEST)}
    assert [f.name for f in campaign._folders([Path("a/x.h5"), Path("b/x.h5")], tmp_path)] == ["x", "x-2"]


def test_sessions_named_as_campaign_files_get_their_own_folders_and_the_campaign_publishes(tmp_path):
    out = tmp_path / "out"
    sessions = [Path("a/campaign.csv.h5"), Path("b/campaign.html.h5"), Path("c/.cache.h5")]
    folders = campaign._folders(sessions, out)
    for folder in folders:               # as each session's analyze leaves it
        folder.mkdir(parents=True)
        (folder / "results.h5").write_text("r")
    rows = [_row(str(s), f) for s, f in zip(sessions, folders)]
    assert write_campaign(out, rows) == ["campaign.csv", "campaign.html", "campaign_profile.png"]
    assert all((out / name).is_file() for name in PUBLISHED)
    assert published_files(out) == list(PUBLISHED)
    assert not list(out.glob(".publish.*.json")) and not _parts(out)
    with open(out / "campaign.csv", newline="") as f:
        assert [r["session"] for r in csv.DictReader(f)] == [str(s) for s in sessions]


# -- a folder an old run left half published ----------------------------------------------
def test_an_old_clash_folder_is_said_in_one_line_and_the_next_run_recovers_once_it_is_moved(tmp_path,
                                                                                             monkeypatch):
    out = tmp_path / "out"
    (out / "campaign.csv").mkdir(parents=True)                        # an older version's session folder
    (out / "campaign.csv" / "results.h5").write_text("old session")
    pid = _dead_pid()
    journal = _half_published(out, pid, {"campaign.csv": "old table", "campaign.html": "old page",
                                         "campaign_profile.png": "old figure"})
    parts = _parts(out)
    for attempt in (lambda: tidy(out), lambda: recover(out)):
        with pytest.raises(StorageError) as raised:
            attempt()
        message = str(raised.value)
        assert message.count("\n") == 0 and message.startswith(f"{out / 'campaign.csv'}: a folder is in the way")
        assert "move or rename that folder" in message and journal.name in message
        assert "the next run finishes it" not in message
    assert journal.exists() and _parts(out) == parts                  # nothing changed, nothing lost

    # A campaign says so before any session runs, and a publication into the folder does too.
    ran = []
    monkeypatch.setattr(campaign, "analyze_one", lambda *task: ran.append(task) or (0, ""))
    with pytest.raises(StorageError, match="a folder is in the way"):
        run_campaign([Path("s/campaign.csv.h5")], out)
    assert ran == []
    rows = [_row("s/campaign.csv.h5", out / "campaign.csv-session")]
    with pytest.raises(StorageError, match="a folder is in the way"):
        write_campaign(out, rows)
    assert journal.exists() and _parts(out) == parts                  # the new set's files discarded

    # Moved (where the campaign now puts that session): the old publication is finished first,
    # then the new set replaces it whole.
    (out / "campaign.csv").rename(out / "campaign.csv-session")
    notes = []
    monkeypatch.setattr(campaign, "analyze_one", lambda *task: (2, "not analysed here"))
    rows = run_campaign([Path("s/campaign.csv.h5")], out, note=notes.append)
    assert notes == [f"finished publishing the results a killed run left half placed ({journal.name})"]
    assert rows[0].folder == str(out / "campaign.csv-session")
    assert (out / "campaign.csv").read_text() == "old table"          # the old set, whole, until ...
    assert write_campaign(out, rows) == ["campaign.csv", "campaign.html"]
    assert "not analysed here" in (out / "campaign.csv").read_text()
    assert not (out / "campaign_profile.png").exists()                # the old set's only: removed with it
    assert published_files(out) == ["campaign.csv", "campaign.html"]
    assert not list(out.glob(".publish.*.json")) and not _parts(out)
    assert (out / "campaign.csv-session" / "results.h5").read_text() == "old session"


def test_the_command_says_the_folder_in_the_way_in_one_line(tmp_path, capsys):
    sessions = [tmp_path / "campaign.csv.h5", tmp_path / "b.h5"]
    for s in sessions:
        s.write_bytes(b"never opened: the campaign stops first")
    out = tmp_path / "out"
    (out / "campaign.csv").mkdir(parents=True)
    err = analyze_fails([str(s) for s in sessions] + ["--out", str(out), *QUICK], capsys)
    assert f"{out / 'campaign.csv'}: a folder is in the way of the file campaign.csv" in err
    assert not (out / "campaign.csv-session").exists() and not list(out.glob(".publish.*"))


def test_a_publication_never_writes_a_journal_it_cannot_finish(tmp_path):
    with FileSet(tmp_path) as first:
        first.write_text("results.txt", "run 1")
        first.publish()
    (tmp_path / "report.html").mkdir()
    with pytest.raises(StorageError, match=r"report.html: a folder is in the way of the file report.html this run "
                                           r"publishes; move or rename that folder, then run again \(nothing was"):
        with FileSet(tmp_path) as second:
            second.write_text("results.txt", "run 2")
            second.write_text("report.html", "report 2")
            second.publish()
    assert (tmp_path / "results.txt").read_text() == "run 1"
    assert sorted(p.name for p in tmp_path.iterdir()) == [MANIFEST, "report.html", "results.txt"]


def test_a_folder_made_during_the_renames_is_said_and_finished_once_moved(tmp_path, monkeypatch):
    from fullfield.drivers.storage import fileset

    monkeypatch.setattr(fileset, "check_places", lambda folder, names: None)   # as if made just after the check
    (tmp_path / "b.txt").mkdir()
    outputs = FileSet(tmp_path)
    outputs.write_text("a.txt", "a")
    outputs.write_text("b.txt", "b")
    with pytest.raises(StorageError) as raised:
        outputs.publish()
    assert "a folder is in the way of b.txt" in str(raised.value) and "move or rename" in str(raised.value)
    monkeypatch.undo()
    journal = next(tmp_path.glob(".publish.*.json"))
    dead = journal.with_name(f".publish.{_dead_pid()}.json")          # this process's journal, as after it ended
    journal.rename(dead)
    (tmp_path / "b.txt").rmdir()
    assert tidy(tmp_path) == [f"finished publishing the results a killed run left half placed ({dead.name})"]
    assert (tmp_path / "b.txt").read_text() == "b" and published_files(tmp_path) == ["a.txt", "b.txt"]


def test_a_journal_whose_files_are_gone_is_removed(tmp_path):
    out = tmp_path
    with FileSet(out) as first:
        first.write_text("old.txt", "old")
        first.publish()
    # Its files removed unplaced: the journal goes, and so does nothing else.
    gone = _half_published(out, _dead_pid(), {"new.txt": "new"})
    for part in out.glob(".*.part"):
        part.unlink()
    gone_json = json.loads(gone.read_text())
    gone.write_text(json.dumps({**gone_json, "remove": ["old.txt"]}))
    assert tidy(out) == [f"removed {gone.name}, the journal of a publication whose files are gone"]
    assert (out / "old.txt").read_text() == "old" and not gone.exists()
    # All placed, killed before its removals and its journal's removal: both done now.
    (out / "new.txt").write_text("new")
    (out / MANIFEST).write_text(json.dumps({"files": ["new.txt"]}))
    done = out / f".publish.{_dead_pid()}.json"
    done.write_text(json.dumps({"place": [[".new.txt.1.x.part", "new.txt"], [".m.1.x.part", MANIFEST]],
                                "remove": ["old.txt"]}))
    assert recover(out) == [done]
    assert not (out / "old.txt").exists() and not done.exists() and (out / "new.txt").read_text() == "new"


def test_an_unreadable_or_escaping_journal_stops_in_one_line_and_is_kept(tmp_path):
    outside = tmp_path / "precious.txt"
    outside.write_text("keep")
    out = tmp_path / "out"
    out.mkdir()
    (out / ".x.part").write_text("x")
    for text in ("{not json", json.dumps({"place": [[".x.part", "../precious.txt"]], "remove": []})):
        journal = out / f".publish.{_dead_pid()}.json"
        journal.write_text(text)
        with pytest.raises(FormatError, match="cannot be read") as raised:
            tidy(out)
        assert str(raised.value).count("\n") == 0 and "remove the journal" in str(raised.value)
        assert journal.exists() and outside.read_text() == "keep" and (out / ".x.part").exists()
        journal.unlink()


def test_a_folder_named_as_a_file_to_remove_is_left_alone(tmp_path):
    with FileSet(tmp_path) as first:
        first.write_text("a.txt", "a")
        first.write_text("b.txt", "b")
        first.publish()
    (tmp_path / "b.txt").unlink()
    (tmp_path / "b.txt").mkdir()                                      # not ours any more
    with FileSet(tmp_path) as second:
        second.write_text("a.txt", "a2")
        second.publish()
    assert (tmp_path / "b.txt").is_dir() and published_files(tmp_path) == ["a.txt"]


# -- the table's cells ------------------------------------------------------------------
def test_formula_like_text_is_quoted_and_numbers_are_not(tmp_path):
    names = ["=1+1.h5", "+SUM(A1).h5", "-2+3.h5", "@cmd.h5", "\tTAB.h5", "\rCR.h5", "plain.h5"]
    rows = [_row(n, tmp_path / f"s{i}", camera_anomaly_position_m=-0.5, camera_E_global=-7.1e10,
                 camera_anomaly_depth_m=-2e-7) for i, n in enumerate(names)]
    rows.append(CampaignRow("bad.h5", str(tmp_path / "bad"), 2, error="=HYPERLINK(\"x\")"))
    write_campaign(tmp_path, rows)
    with open(tmp_path / "campaign.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [r["session"] for r in table] == ["'" + n for n in names[:-1]] + ["plain.h5", "bad.h5"]
    assert table[-1]["status"] == 'failed (2): =HYPERLINK("x")'     # does not start with a formula character
    for r in table[:-1]:
        assert r["camera anomaly at (m)"] == "-0.5" and r["camera E (GPa)"] == "-71"
        assert r["camera depth (mm)"] == "-0.0002" and r["f1 (Hz)"] == "12.5"
        assert float(r["camera anomaly at (m)"]) == -0.5
    assert "<td>=1+1.h5</td>" in (tmp_path / "campaign.html").read_text()   # the page is not a spreadsheet
    for text, safe in (("-0.5", "-0.5"), ("+3", "+3"), ("-1e-05", "-1e-05"), ("-.5", "-.5"), ("", ""),
                       ("-inf", "'-inf"), ("-1_000", "'-1_000"), ("-", "'-"), ("- 1", "'- 1"), ("=", "'=")):
        assert campaign._csv_cell(text) == safe, text


def test_names_that_look_like_mathtext_or_hidden_labels_still_draw(tmp_path):
    rows = [_row("$\\frac$.h5", tmp_path / "a"), _row("_hidden.h5", tmp_path / "b")]
    png = campaign._profile_png(rows)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_writing_a_campaign_keeps_the_users_backend_and_pyplot_unloaded():
    script = textwrap.dedent("""
        import sys, tempfile
        from pathlib import Path
        import numpy as np
        import matplotlib
        matplotlib.use("svg")
        from fullfield.analysis.pipeline.campaign import CampaignRow, write_campaign
        x = np.linspace(0, 1, 5)
        out = Path(tempfile.mkdtemp())
        files = write_campaign(out, [CampaignRow("s.h5", str(out / "s"), 0, profiles={"camera": (x, x)})])
        assert "campaign_profile.png" in files
        print(matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
    """)
    proc = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["svg", "False"]


# -- end to end -------------------------------------------------------------------------
@pytest.mark.slow
def test_a_campaign_of_sessions_named_as_its_own_files(short_session, tmp_path, capsys):
    here = tmp_path / "sessions"
    here.mkdir()
    for f in short_session.parent.iterdir():
        if f.name.startswith("session."):
            shutil.copy(f, here / f.name)           # the video the session links, under its name
    sessions = [here / "campaign.csv.h5", here / ".cache.h5"]
    for s in sessions:
        shutil.copy(here / "session.h5", s)
    out = tmp_path / "out"
    assert analyze_main([str(s) for s in sessions] + ["--out", str(out), *QUICK]) == 0
    assert capsys.readouterr().out.count(": done") == 2
    assert (out / "campaign.csv-session" / "results.h5").is_file() and (out / "_cache" / "results.h5").is_file()
    with open(out / "campaign.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["ok", "ok"] and rows[0]["f1 (Hz)"] == rows[1]["f1 (Hz)"]
    assert published_files(out) == list(PUBLISHED)
    assert not list(out.glob(".publish.*.json")) and not _parts(out)


def test_several_journals_left_by_failed_runs_end_with_the_newest_set_whole(tmp_path):
    out = tmp_path
    first, second = sorted({str(_dead_pid()), str(_dead_pid())})
    # The older journal's name sorts last: their times decide the order, not their names.
    older = _half_published(out, int(second), {"campaign.csv": "table 1", "campaign_profile.png": "figure 1"})
    newer = _half_published(out, int(first), {"campaign.csv": "table 2"})
    os.utime(older, (1_000_000, 1_000_000))
    os.utime(newer, (2_000_000, 2_000_000))
    assert recover(out) == [older, newer]
    assert (out / "campaign.csv").read_text() == "table 2" and published_files(out) == ["campaign.csv"]
    assert not (out / "campaign_profile.png").exists()      # the older set's only: gone with it
    assert not _parts(out) and not list(out.glob(".publish.*"))


def test_a_campaign_on_a_cluster_reports_each_session_as_it_ends(tmp_path):
    # Each session a task, gathered through the watched gather (a cluster whose workers all leave
    # stops it; tests/analysis/test_scheduler_address.py); here both fail at once, as rows.
    distributed = pytest.importorskip("distributed")
    sessions = [tmp_path / "a.h5", tmp_path / "b.h5"]
    for path in sessions:
        path.write_bytes(b"not HDF5")
    ended = []
    with distributed.LocalCluster(n_workers=1, processes=False, protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        rows = run_campaign(sessions, tmp_path / "out", scheduler=cluster.scheduler_address, report=ended.append)
    assert [r.session for r in rows] == [str(p) for p in sessions]
    assert all(r.status == 2 and str(tmp_path) in r.error for r in rows), [r.error for r in rows]
    assert sorted(r.session for r in ended) == sorted(r.session for r in rows)
