"""A campaign of three simulated sessions (notches at three places): each analysed, one table."""
from __future__ import annotations

import csv
import shutil

import numpy as np
import pytest
import yaml

from fullfield.analysis.pipeline.campaign import expand_sessions
from fullfield.analysis.pipeline.cli import main as analyze_main
from fullfield.analysis.pipeline.results_file import read_summary
from fullfield.analysis.errors import ArgumentError
from tests.conftest import FAST_ANALYSIS, analyze_fails

QUICK = [*FAST_ANALYSIS, "--set", "dic.step=16", "--set", "dic.rows=1", "--set", "report.enabled=false"]


def _record(folder, notch_position: float):
    from fullfield.acquire import config as lab_config
    from fullfield.acquire.run import run_test

    folder.mkdir()
    data = lab_config.merge(lab_config.load_yaml(lab_config.default_text()),
                            {"camera": {"duration": 0.2}, "daq": {"duration": 0.2},
                             "sim": {"notch": {"position": notch_position}}})
    run_test(lab_config.parse(data, yaml.safe_dump(data, sort_keys=False), "<campaign lab>"), folder / "session.h5")
    return folder / "session.h5"


@pytest.fixture(scope="module")
def sessions(short_session, tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign")
    default = root / "default"
    default.mkdir()
    for f in short_session.parent.iterdir():
        if f.name.startswith("session."):
            shutil.copy(f, default / f.name)
    return [default / "session.h5", _record(root / "offcentre", 0.35), _record(root / "near_end", 0.12)]


def test_three_sessions_give_one_row_each_with_their_errors_against_the_truth(sessions, tmp_path, capsys):
    out = tmp_path / "out"
    assert analyze_main([str(s) for s in sessions] + ["--out", str(out), *QUICK]) == 0
    said = capsys.readouterr().out
    assert "campaign: 3 sessions" in said and said.count(": done") == 3
    with open(out / "campaign.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["session"] for r in rows] == [str(s) for s in sessions]
    assert all(r["status"] == "ok" for r in rows)
    # Each row is its own session's summary (folders named after the sessions, clashes numbered).
    for row, folder, notch in zip(rows, ("session", "session-2", "session-3"), (0.25, 0.35, 0.12)):
        summary = read_summary(out / folder / "results.h5")
        assert float(row["f1 (Hz)"]) == pytest.approx(summary["frequencies_hz"][0], rel=1e-5)
        assert float(row["camera anomaly at (m)"]) == pytest.approx(summary["camera_anomaly_position_m"], rel=1e-3)
        assert abs(float(row["camera anomaly at (m)"]) - notch) < 0.03               # found where it is
        assert float(row["camera position error (% of L)"]) < 6.0
        assert 0 < float(row["camera E error (%)"]) < 5.0
    page = (out / "campaign.html").read_text()
    assert page.count("<tr>") == 4 and "campaign_profile" in page
    assert (out / "campaign_profile.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_failing_session_is_a_row_with_its_error_and_the_others_go_on(sessions, tmp_path, capsys):
    broken = tmp_path / "broken.h5"
    broken.write_bytes(b"not an HDF5 file")
    out = tmp_path / "out"
    assert analyze_main([str(sessions[0]), str(broken), "--out", str(out), *QUICK]) == 0
    with open(out / "campaign.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows[0]["status"] == "ok" and rows[1]["status"].startswith("failed (2)")
    assert "broken.h5" in rows[1]["status"] and rows[1]["f1 (Hz)"] == ""
    assert "1 of 2 sessions failed" in capsys.readouterr().err


def test_campaign_input_mistakes_are_said_before_any_session_runs(sessions, tmp_path, capsys):
    with pytest.raises(ArgumentError, match="no session file matches"):
        expand_sessions([str(tmp_path / "*.h5")])
    assert "--daq" in analyze_fails([str(sessions[0]), str(sessions[1]), "--out", str(tmp_path / "o"),
                                     "--daq", "x.tdms"], capsys)
    assert "did you mean 'n_modes'" in analyze_fails([str(sessions[0]), str(sessions[1]), "--out", str(tmp_path / "o"),
                                                "--set", "updating.n_modez=3"], capsys)
    assert not (tmp_path / "o" / "campaign.csv").exists()
    assert np.size(expand_sessions([str(sessions[0]), str(sessions[0])])) == 1     # each session once
