"""DIC on a Dask cluster (two worker processes of a LocalCluster) against the local run."""
from __future__ import annotations

import os
import signal

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")  # in the test extras: skipped only outside `make test`

from fullfield.analysis.dic import TrackOptions, grid_points, track  # noqa: E402
from fullfield.analysis.dic.distributed import point_blocks  # noqa: E402
from fullfield.analysis.errors import ArgumentError  # noqa: E402
from fullfield.drivers.formats.photron import open_video, save_video  # noqa: E402
from fullfield.sim.speckle import make_pattern, render  # noqa: E402


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A 12-bit Photron recording of a speckle pattern moving by known sub-pixel shifts, and points on it."""
    h, w, n = 72, 260, 40
    pattern = make_pattern(h, w, rng=np.random.default_rng(4))
    t = np.arange(n)
    shifts = np.stack([0.4 * np.sin(t / 4.0), 0.15 * np.cos(t / 6.0)], axis=1)
    frames = np.stack([render(pattern, (h, w), shift=s) for s in shifts])
    path = save_video(tmp_path_factory.mktemp("video") / "speckle.cihx",
                      np.round(frames * 4000).astype(np.uint16), fps=5000.0, bits=12)
    points = grid_points((20, 20, 29, w - 42), 4, 31, (h, w), "bspline7")
    return path, points, shifts


def _cluster():
    return distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                    silence_logs=40)


def _close(a, b, tol) -> bool:
    """NaN in the same places, and the values within `tol` of each other."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    nan = np.isnan(a)
    return np.array_equal(nan, np.isnan(b)) and bool(np.all(np.abs(a[~nan] - b[~nan]) <= tol))


def _same(a, b) -> None:
    """The same result: the same codes, reasons and iterations, the values to their last bits.

    A numba kernel compiled afresh in one process and loaded from numba's cache in another can
    round differently (measured: 4e-16 px on a quarter of the values of a 1-D run, when this
    process had compiled the axis kernel and the workers loaded it): the two sides do not always
    run the same machine code, so the values are compared to 1e-12 px, not to the bit.
    """
    assert np.array_equal(a.points, b.points)
    assert _close(a.displacement, b.displacement, 1e-12)
    assert _close(a.quality.zncc, b.quality.zncc, 1e-6)               # float32
    assert _close(a.quality.noise_gain, b.quality.noise_gain, 1e-12 * np.nanmax(b.quality.noise_gain))
    for name in ("iterations", "status"):
        assert np.array_equal(getattr(a.quality, name), getattr(b.quality, name))
    assert a.reason == b.reason


def test_two_workers_reading_the_recording_by_path_give_the_local_result(recording):
    path, points, shifts = recording
    with open_video(path) as video:
        local = track(video.frames, points)
        moved = shifts - shifts[0]                          # relative to the reference frame 0
        assert np.sqrt(np.nanmean((local.displacement - moved[None]) ** 2)) < 2e-3   # it did track
        done = []
        with _cluster() as cluster, distributed.Client(cluster) as client:
            remote = track(video.frames, points, scheduler=client, block_points=37,
                           progress=lambda d, n: done.append((d, n)))
            # an array in memory is scattered to the workers, and the same array again by the next call
            in_memory = np.asarray(video.frames[:6])
            twice = [track(in_memory, points[:50], scheduler=client) for _ in range(2)]
            # one options object for all; a direction per point goes to each block with its points
            per_point = TrackOptions(direction=np.tile([2.0, 0.0], (50, 1)), chunk_frames=2)
            by_blocks = track(in_memory, points[:50], 31, 0, per_point, scheduler=client, block_points=7)
            # 1-D along y: the axis kernel, reading the 12-bit words of the file as they are
            along_y = track(video.frames, points, scheduler=client, block_points=37, direction="y")
            ssd = track(video.frames, points, scheduler=client, block_points=37, criterion="ssd")
        local_y = track(video.frames, points, direction="y")
        local_ssd = track(video.frames, points, criterion="ssd")
    _same(remote, local)
    _same(along_y, local_y)
    _same(ssd, local_ssd)
    assert ssd.criterion == "ssd" and remote.criterion == "znssd"
    # the words read from the file as they are, and the same frames as floats
    with open_video(path) as video:
        as_float = track(np.asarray(video.frames[:], dtype=np.float32), points, direction="y")
    _same(as_float, local_y)
    assert done[-1] == (40, 40) and len(done) == len(point_blocks(len(points), 37))
    for result in twice:
        assert _close(result.displacement, local.displacement[:50, :6], 1e-12)
    _same(by_blocks, track(in_memory, points[:50], 31, 0, per_point))
    _same(by_blocks, track(in_memory, points[:50], 31, 0, direction="y"))


def test_a_worker_killed_mid_run_changes_nothing(recording):
    path, points, _ = recording
    with open_video(path) as video:
        local = track(video.frames, points)
        with _cluster() as cluster, distributed.Client(cluster) as client:
            pids = client.run(os.getpid)
            killed = []

            def kill_one(done, total):
                # at the first finished block: SIGKILL one worker's process; its blocks are run
                # again elsewhere (its nanny starts a new worker)
                if not killed:
                    pid = next(iter(pids.values()))
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)

            remote = track(video.frames, points, scheduler=client, block_points=8, progress=kill_one)
            assert killed and killed[0] not in client.run(os.getpid).values()
    _same(remote, local)


def test_bad_cluster_settings_are_refused_before_any_work(recording):
    path, points, _ = recording
    with open_video(path) as video:
        with pytest.raises(ArgumentError, match="scheduler must be an address"):
            track(video.frames, points, scheduler=8786)
        with pytest.raises(ArgumentError, match="subset"):
            track(video.frames, [[1, 1]], scheduler="tcp://127.0.0.1:1")     # the points first
        with pytest.raises(ArgumentError, match="did you mean 'ssd'"):
            track(video.frames, points, scheduler="tcp://127.0.0.1:1", criterion="SSD")   # then the criterion
    with pytest.raises(ArgumentError, match="block_points"):
        point_blocks(10, 0)


def test_analyze_s_dic_stage_on_the_cluster_equals_the_local_one(short_session):
    # dic.scheduler (analyze --scheduler) through the stage: the same outputs (to the last
    # bits: see `_same`)
    from fullfield.analysis.pipeline import load_session, parse_settings
    from fullfield.analysis.pipeline.settings import section_dict
    from fullfield.analysis.pipeline.stages import run_dic
    from fullfield.analysis.pipeline.outputs import StageOutputs

    inputs = load_session(short_session)
    coarse = ["dic.step=16", "dic.rows=1"]                    # fewer points: the same path, sooner
    local = run_dic(inputs, parse_settings(overrides=coarse), StageOutputs(), None)
    with _cluster() as cluster:
        settings = parse_settings(overrides=coarse + [f"dic.scheduler={cluster.scheduler_address}"])
        assert "scheduler" in section_dict(settings, "dic")
        remote = run_dic(inputs, settings, StageOutputs(), None)
    assert np.array_equal(local.points, remote.points)
    for name in ("positions_m", "displacement_m", "horizontal_m", "zncc_min"):
        assert _close(getattr(local, name), getattr(remote, name), 1e-12 * np.nanmax(np.abs(getattr(local, name)))), name
    with pytest.raises(Exception, match="scheduler address"):
        parse_settings(overrides=["dic.scheduler=localhost"])
