"""The fault suite: a lab's worst day, and nothing lost or mixed whatever happens.

Each fault is made for real where the machine allows it (processes killed with SIGKILL and
SIGINT at seeded random moments, a full disk on a small tmpfs mounted in a user namespace)
and injected where it does not (an `OSError` from the file system at every write in turn,
a read-only folder: the suite may run as root, whom permissions do not stop). After each
fault the output folder is checked as the next run would find it: nothing damaged under a
final name, every file of the results from one run, every stage finished before the fault
kept, and the next run finishing the work from there. `docs/reliability.md` lists the
promises and counts.
"""
from __future__ import annotations

import errno
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from fullfield.analysis.pipeline import read_summary
from fullfield.analysis.pipeline.cli import main as analyze_main
from fullfield.drivers.storage.fileset import published_files, tidy
from fullfield.drivers.session import read_session
from tests.conftest import FAST_ANALYSIS, REPO

pytestmark = pytest.mark.slow

#: A setting that changes every stage's cache key (so a run recomputes all of them).
CHANGED = ["--set", "dic.tolerance=0.005"]
SHORT_LAB = {"camera": {"duration": 0.2}, "daq": {"duration": 0.2}}


def check_results_set(out: Path) -> str | None:
    """Check `out` as the next run finds it (after it finishes a killed publication).

    Every published file is there and whole, results and report are of one run, the UFF
    files read and the kept stages open. Returns the run id of the set (None: no set yet).
    """
    tidy(out, ("figures",))
    assert not list(out.glob("**/*.part")) or all(_writer_alive(p) for p in out.glob("**/*.part"))
    names = published_files(out)
    if not names:
        assert not (out / "results.h5").exists() and not (out / "report.html").exists()
        return None
    missing = [name for name in names if not (out / name).is_file()]
    assert not missing, f"published but missing: {missing}"
    with h5py.File(out / "results.h5", "r") as h5:
        run_id = str(h5.attrs["run_id"])
        assert set(h5["stages"]) == {"dic", "frf", "ema", "update"} and "summary" in h5
    if "report.html" in names:
        assert f"content='{run_id}'" in (out / "report.html").read_text(), "report of another run"
    from fullfield.analysis.pipeline import read_uff

    for name in names:
        if name.endswith(".uff"):
            assert read_uff(out / name), name
    for cache in (out / ".cache").glob("*.h5"):
        with h5py.File(cache, "r") as h5:
            assert "key" in h5.attrs and "outputs" in h5
    return run_id


def _writer_alive(part: Path) -> bool:
    from fullfield.drivers.storage.atomic import process_running

    pid = part.name[:-len(".part")].rsplit(".", 2)[1]
    return pid.isdigit() and process_running(int(pid))


def _kept_stages(out: Path) -> set[str]:
    return {p.stem for p in (out / ".cache").glob("*.h5")}


def _analyze(session: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "fullfield.analysis.pipeline.cli", str(session), "--out", str(out), *FAST_ANALYSIS, *extra]


def _env() -> dict[str, str]:
    return dict(os.environ, OPENBLAS_NUM_THREADS="1")


def _run_until(command: list[str], delay: float, sig: int = signal.SIGKILL) -> subprocess.CompletedProcess:
    """Run `command`, send `sig` after `delay` s unless it ended; its exit code and output."""
    proc = subprocess.Popen(command, cwd=REPO, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=delay)
    except subprocess.TimeoutExpired:
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(command, proc.returncode, out, err)


def _stages_run(stdout: str) -> list[str]:
    line = next(line for line in stdout.splitlines() if line.startswith("stages run:"))
    return re.findall(r"(dic|frf|ema|update) [\d.]+ s", line)


@pytest.fixture(scope="module")
def lab_config(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "short.yaml"
    path.write_text(yaml.safe_dump(SHORT_LAB))
    return path


# -- analyze -------------------------------------------------------------------------
def test_analyze_killed_at_random_moments_never_mixes_runs_and_resumes(short_session, tmp_path):
    out = tmp_path / "res"
    started = time.perf_counter()
    done = subprocess.run(_analyze(short_session, out), cwd=REPO, env=_env(), capture_output=True, text=True,
                          timeout=600)
    whole_run = time.perf_counter() - started
    assert done.returncode == 0, done.stderr
    before = check_results_set(out)
    rng = np.random.default_rng(14)
    kills = 0
    # Moments spread over a whole run (start-up, each stage, the report, the publication);
    # --from dic: each killed run does all of it again. Runs of the same work here took 7.8 to
    # 11.5 s: a run that ends before its moment sets the length the later moments are drawn in.
    for fraction in sorted(rng.uniform(0.2, 1.05, size=3)):
        started = time.perf_counter()
        killed = _run_until(_analyze(short_session, out, *CHANGED, "--from", "dic"), float(fraction * whole_run))
        run_id = check_results_set(out)
        if killed.returncode == 0:
            whole_run = min(whole_run, time.perf_counter() - started)
            before = run_id  # it finished first: its set is the one now
            continue
        kills += 1
        if run_id != before:
            # Killed while publishing: the next run finished the publication, so the set is the
            # killed run's own, whole.
            with h5py.File(out / "results.h5", "r") as h5:
                assert "tolerance: 0.005" in str(h5.attrs["settings"])
    assert kills >= 2, "the kills came after the runs ended: the runs are faster than the delays drawn"
    kept = _kept_stages(out)
    finished = subprocess.run(_analyze(short_session, out, *CHANGED), cwd=REPO, env=_env(), capture_output=True,
                              text=True, timeout=600)
    assert finished.returncode == 0, finished.stderr
    assert not kept & set(_stages_run(finished.stdout)), "a stage kept before the kill ran again"
    check_results_set(out)
    assert not (out / ".cache").exists()   # published: the results hold every stage
    # The resumed run's answer is that of a run never interrupted.
    reference = tmp_path / "ref"
    assert analyze_main([str(short_session), "--out", str(reference), *FAST_ANALYSIS, *CHANGED]) == 0
    resumed, clean = read_summary(out / "results.h5"), read_summary(reference / "results.h5")
    np.testing.assert_allclose(resumed["frequencies_hz"], clean["frequencies_hz"], rtol=1e-12)
    assert resumed["camera_E_global"] == pytest.approx(clean["camera_E_global"], rel=1e-12)


def test_analyze_interrupted_says_so_in_one_line_and_keeps_the_previous_set(short_session, tmp_path):
    out = tmp_path / "res"
    assert analyze_main([str(short_session), "--out", str(out), *FAST_ANALYSIS]) == 0
    before = check_results_set(out)
    rng = np.random.default_rng(15)
    for delay in rng.uniform(3.0, 7.0, size=2):
        stopped = _run_until(_analyze(short_session, out, *CHANGED), float(delay), signal.SIGINT)
        assert stopped.returncode in (0, 130), stopped.stderr
        if stopped.returncode == 130:
            assert "Traceback" not in stopped.stderr
            assert stopped.stderr.strip().splitlines()[-1].startswith("analyze: interrupted; the results in the "
                                                                      "output folder are those of the run before")
            assert check_results_set(out) == before
        else:
            before = check_results_set(out)


def test_an_interrupt_a_library_turns_into_its_own_error_still_reads_as_interrupted(short_session, tmp_path,
                                                                                     monkeypatch, capsys):
    # pyuff's file refresh catches everything, Ctrl-C included, and raises its own Exception
    # (seen when the SIGINT above landed in the UFF export)
    import pyuff

    out = tmp_path / "res"
    assert analyze_main([str(short_session), "--out", str(out), *FAST_ANALYSIS]) == 0
    before = check_results_set(out)

    def interrupted_refresh(self, *args, **kwargs):
        try:
            raise KeyboardInterrupt
        except BaseException:
            raise Exception("Error refreshing UFF file: " + str(self._filename)) from None

    monkeypatch.setattr(pyuff.UFF, "write_sets", interrupted_refresh)
    capsys.readouterr()
    assert analyze_main([str(short_session), "--out", str(out), *FAST_ANALYSIS, *CHANGED]) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("analyze: interrupted;")
    assert check_results_set(out) == before


def test_a_ctrl_c_while_a_program_exits_leaves_its_status():
    # the interpreter's teardown puts back SIGINT's default action (a death by the signal, no
    # word said): the programs end through exit_with, which ignores Ctrl-C first
    code = ("import atexit, os, signal; from fullfield.drivers.program_exit import exit_with; "
            "atexit.register(lambda: print(signal.getsignal(signal.SIGINT) == signal.SIG_IGN)); "
            "atexit.register(lambda: os.kill(os.getpid(), signal.SIGINT)); exit_with(3)")
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=_env(), capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 3 and done.stdout.strip() == "True", done.stderr
    assert "KeyboardInterrupt" not in done.stderr
    scripts = (REPO / "pyproject.toml").read_text()
    assert 'acquire = "fullfield.acquire.cli:entry"' in scripts and 'analyze = "fullfield.analysis.pipeline.cli:entry"' in scripts


def _fail_writes_under(folder: Path, monkeypatch, at: int | None) -> list[str]:
    """Fill the disk of `folder` at its `at`-th file written: that one and every later one fail (None: count)."""
    real_fsync = os.fsync
    written: list[str] = []

    def fsync(fd: int) -> None:
        try:
            name = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            name = ""
        if name.startswith(str(folder)) and os.path.isfile(name):
            written.append(name)
            if at is not None and len(written) - 1 >= at:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    return written


def test_a_disk_that_fills_at_any_write_of_analyze_loses_nothing(short_session, tmp_path, monkeypatch, capsys):
    out = tmp_path / "res"
    assert analyze_main([str(short_session), "--out", str(out), *FAST_ANALYSIS]) == 0
    before = check_results_set(out)
    with monkeypatch.context() as patch:
        written = _fail_writes_under(out.resolve(), patch, None)
        assert analyze_main([str(short_session), "--out", str(out), *FAST_ANALYSIS, *CHANGED, "--from", "dic"]) == 0
    n_writes = len(written)            # 4 stages, results, 4 UFF, 8 figures, report, manifest, journal
    assert n_writes >= 18, written
    before = check_results_set(out)
    capsys.readouterr()
    other = ["--set", "dic.tolerance=0.004"]
    rng = np.random.default_rng(16)
    points = sorted({0, 1, n_writes - 1, *rng.choice(np.arange(2, n_writes - 1), size=1).tolist()})
    for at in points:
        with monkeypatch.context() as patch:
            _fail_writes_under(out.resolve(), patch, at)
            # --from dic: every stage runs, so the writes come in the order counted above.
            assert analyze_main([str(short_session), "--out", str(out), *FAST_ANALYSIS, *other, "--from", "dic"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "(No space left on device); free some space or write elsewhere" in err, err
        assert check_results_set(out) == before      # the previous set, whole
    assert _kept_stages(out) == {"dic", "frf", "ema", "update"}
    assert analyze_main([str(short_session), "--out", str(out), *FAST_ANALYSIS, *other]) == 0
    assert "stages run: none (all cached)" in capsys.readouterr().out
    assert check_results_set(out) != before


def test_a_failing_report_leaves_the_previous_set_and_the_rerun_goes_on(short_session, tmp_path, monkeypatch,
                                                                        capsys):
    from fullfield.analysis.errors import AnalysisError

    out = tmp_path / "res"
    assert analyze_main([str(short_session), "--out", str(out), *FAST_ANALYSIS]) == 0
    before = check_results_set(out)

    def broken(*args, **kwargs):
        raise AnalysisError("the figure of the shapes cannot be drawn")

    with monkeypatch.context() as patch:
        patch.setattr("fullfield.analysis.pipeline.report.build_report", broken)
        assert analyze_main([str(short_session), "--out", str(out), *FAST_ANALYSIS,
                             "--set", "updating.weighting=unitary"]) == 2
    assert "cannot be drawn" in capsys.readouterr().err
    assert check_results_set(out) == before and _kept_stages(out) == {"update"}
    assert analyze_main([str(short_session), "--out", str(out), *FAST_ANALYSIS, "--set", "updating.weighting=unitary",
                         "--set", "report.enabled=false"]) == 0
    assert "stages run: none (all cached)" in capsys.readouterr().out
    # A run without a report takes the previous run's report and figures away with its set.
    assert not (out / "report.html").exists() and not list((out / "figures").glob("*.png"))
    assert check_results_set(out) != before


def _namespace_available() -> str | None:
    """Why a small tmpfs cannot be mounted here (None: it can)."""
    if shutil.which("unshare") is None:
        return "no unshare command"
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"],
                           capture_output=True, text=True)
    return None if probe.returncode == 0 else f"cannot mount a tmpfs in a user namespace: {probe.stderr.strip()}"


NO_TMPFS = _namespace_available()


def _in_small_disk(folder: Path, size: str, script: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    """Run the shell `script` with `folder` a tmpfs of `size` (gone when the script ends)."""
    folder.mkdir(parents=True, exist_ok=True)
    return subprocess.run(["unshare", "-rm", "sh", "-c", f"mount -t tmpfs -o size={size} tmpfs {folder} && {script}"],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.skipif(NO_TMPFS is not None, reason=f"a real full disk needs a tmpfs: {NO_TMPFS}")
def test_analyze_on_a_small_disk_says_so_in_one_line_and_keeps_what_fitted(short_session, tmp_path):
    check = textwrap.dedent("""
        import json, sys
        from pathlib import Path
        sys.path.insert(0, {repo!r})
        from tests.test_faults import check_results_set, _kept_stages
        out = Path(sys.argv[1])
        print(json.dumps({{"run_id": check_results_set(out), "kept": sorted(_kept_stages(out))}}))
    """).format(repo=str(REPO))
    (tmp_path / "check.py").write_text(check)
    for size in ("1m", "12m"):
        disk = tmp_path / f"disk-{size}"
        command = " ".join(_analyze(short_session, disk / "res"))
        done = _in_small_disk(disk, size, f"{command}; echo rc=$? >&2; {sys.executable} {tmp_path / 'check.py'} "
                                          f"{disk / 'res'}", _env())
        err = done.stderr.strip().splitlines()
        assert err[-1] == "rc=2", done.stderr
        assert len(err) == 2 and "(No space left on device); free some space or write elsewhere" in err[0], err
        state = json.loads(done.stdout.strip().splitlines()[-1])
        assert state["run_id"] is None               # nothing published: the set did not fit
        if size == "12m":
            assert "dic" in state["kept"]             # what fitted is kept for the next run


# -- acquire ---------------------------------------------------------------------------
def _acquire(config: Path, out: Path) -> list[str]:
    # --overwrite: each run records over the one before, the case where a kill must never lose it
    return [sys.executable, "-m", "fullfield.acquire.cli", "--sim", "--config", str(config), "--out", str(out), "--quiet",
            "--overwrite"]


def _check_session_folder(folder: Path) -> list[Path]:
    """Every session file under a final name reads whole; returns them."""
    sessions = sorted(folder.glob("*.h5"))
    for path in sessions:
        with read_session(path) as s:
            assert s.daq is not None and s.trigger is not None
            if s.complete:
                assert s.video is not None and s.video.frames.shape[0] == 1600
                np.asarray(s.video.frames[-1])              # the last frame decodes
    for header in folder.glob("*.cihx"):
        from fullfield.drivers.formats.photron import open_video

        with open_video(header) as video:                   # a video under its name is whole
            np.asarray(video.frames[len(video.frames) - 1])
    return sessions


def test_acquire_killed_at_random_moments_leaves_only_whole_files(lab_config, tmp_path):
    folder = tmp_path / "lab"
    # the kills at random moments within a whole run's time, measured here (fixed delays of
    # 1-7 s missed a 4 s run on a fast machine)
    started = time.perf_counter()
    whole = subprocess.run(_acquire(lab_config, folder / "test.h5"), cwd=REPO, env=_env(), capture_output=True,
                           text=True, timeout=600)
    assert whole.returncode == 0, whole.stderr
    whole_run = time.perf_counter() - started
    rng = np.random.default_rng(17)
    kills = 0
    for delay in sorted(rng.uniform(0.15, 0.7, size=3) * whole_run):
        killed = _run_until(_acquire(lab_config, folder / "test.h5"), float(delay))
        kills += killed.returncode != 0
        _check_session_folder(folder)
    assert kills >= 2
    left = list(folder.glob(".*.part"))
    done = subprocess.run(_acquire(lab_config, folder / "test.h5"), cwd=REPO, env=_env(), capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    for part in left:                                       # the next run cleans up after the killed ones
        assert f"acquire: note: removed {part}, left by a run killed while writing it" in done.stderr
    assert not list(folder.glob(".*.part"))
    assert any(s.name.startswith("test") for s in _check_session_folder(folder))


def test_acquire_interrupted_saves_what_it_recorded(tmp_path):
    folder = tmp_path / "lab"
    # a recording long enough (about 11 s on a fast machine, 4 s of it at 0.2 s) that the
    # Ctrl-C lands while it works, past the imports
    config = tmp_path / "longer.yaml"
    config.write_text(yaml.safe_dump({"camera": {"duration": 0.6}, "daq": {"duration": 0.6}}))
    rng = np.random.default_rng(18)
    interrupted = 0
    for delay in rng.uniform(3.0, 7.0, size=2):
        stopped = _run_until(_acquire(config, folder / "test.h5"), float(delay), signal.SIGINT)
        assert stopped.returncode in (0, 130), stopped.stderr
        interrupted += stopped.returncode == 130
        assert "Traceback" not in stopped.stderr
        saved = re.search(r"is saved in (\S+), marked incomplete", stopped.stderr)
        if saved:
            with read_session(saved.group(1)) as s:
                assert not s.complete and s.daq is not None
        _check_session_folder(folder)
    assert interrupted >= 1, "every run ended before its Ctrl-C"


def test_a_disk_that_fills_during_acquire_keeps_the_trigger_and_daq_block(lab_config, tmp_path, monkeypatch):
    from fullfield.acquire import config as lab
    from fullfield.acquire.partial import AcquisitionAborted
    from fullfield.acquire.run import run_test

    rescue = tmp_path / "rescue"
    monkeypatch.setenv("FULLFIELD_RESCUE_DIR", str(rescue))
    folder = (tmp_path / "lab").resolve()
    config = lab.load(str(lab_config), sim=True)
    for at in (0, 2):   # the video (.mraw, then .cihx), or the session file once the video is written
        _fail_writes_under(folder, monkeypatch, at)
        with pytest.raises(AcquisitionAborted, match=r"No space left on device") as aborted:
            run_test(config, folder / "test.h5")
        monkeypatch.undo()
        monkeypatch.setenv("FULLFIELD_RESCUE_DIR", str(rescue))
        saved = aborted.value.saved
        assert saved is not None and saved.parent == rescue
        with read_session(saved, allow_external=True) as s:
            assert s.daq.data.shape == (3, int(0.2 * s.daq.sample_rate)) and s.trigger is not None
            assert (s.video is None) == (at == 0)
        saved.unlink()


@pytest.mark.skipif(NO_TMPFS is not None, reason=f"a real full disk needs a tmpfs: {NO_TMPFS}")
def test_acquire_on_a_full_disk_saves_the_recording_in_the_rescue_folder(lab_config, tmp_path):
    disk, rescue = tmp_path / "disk", tmp_path / "rescue"
    done = _in_small_disk(disk, "100k", " ".join(_acquire(lab_config, disk / "test.h5")),
                          dict(_env(), FULLFIELD_RESCUE_DIR=str(rescue)))
    assert done.returncode == 2
    err = done.stderr.strip()
    assert err.count("\n") == 0 and "test.mraw: cannot write the file (No space left on device)" in err, err
    assert f"the partial data (trigger, DAQ) is saved in {rescue / 'test.h5'}, marked incomplete" in err
    with read_session(rescue / "test.h5") as s:
        assert not s.complete and s.video is None and s.daq.data.shape[0] == 3


def test_a_read_only_folder_stops_acquire_and_analyze_before_any_work(short_session, lab_config, tmp_path,
                                                                      monkeypatch, capsys):
    from fullfield.acquire.cli import main as acquire_main

    def refuse(*args, **kwargs):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr("fullfield.drivers.storage.atomic.tempfile.mkstemp", refuse)
    started = time.perf_counter()
    assert acquire_main(["--sim", "--config", str(lab_config), "--out", str(tmp_path / "ro" / "t.h5"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "ro: cannot write into this folder (Read-only file system)" in err
    assert analyze_main([str(short_session), "--out", str(tmp_path / "ro2"), *FAST_ANALYSIS]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "ro2: cannot write into this folder (Read-only file system)" in err
    assert time.perf_counter() - started < 30      # refused at once: nothing armed, no stage run
    assert not (tmp_path / "ro").exists() and not (tmp_path / "ro2").exists()
