"""Memory that does not grow with the recording: the DIC's records written to disk as they come.

`track_columns(..., sink=)` hands each chunk's column means on; `ColumnRecords` writes the
deflection records to a scratch file; `DiskArray` reads them back by blocks (the FRF stage, the
stage cache, results.h5). The results equal the in-memory path's to the bit.
"""
from __future__ import annotations

import tracemalloc

import h5py
import numpy as np
import pytest

from fullfield.analysis.dic import grid_points, track_columns
from fullfield.analysis.pipeline.column_records import ColumnRecords
from fullfield.analysis.pipeline.inputs import load_session
from fullfield.analysis.pipeline.settings import parse_settings
from fullfield.analysis.pipeline.stages import run_dic, run_frf
from fullfield.analysis.pipeline.outputs import DicOutput, StageOutputs
from fullfield.drivers.storage.disk_array import DiskArray
from fullfield.drivers.session import read_tree, write_tree
from fullfield.sim.speckle import make_pattern, render


def _video(n_frames: int) -> np.ndarray:
    rng = np.random.default_rng(4)
    pattern = make_pattern(40, 620, rng=rng)
    still = render(pattern, (40, 620)).astype(np.float32)
    shifted = render(pattern, (40, 620), shift=(0.35, 0.0)).astype(np.float32)
    # a vibration between two exact images (linear in the shift to the DIC's resolution is not
    # needed here: both paths see the same frames)
    weights = 0.5 + 0.5 * np.sin(np.arange(n_frames) / 7.0)
    return (still[None] * (1 - weights[:, None, None]) + shifted[None] * weights[:, None, None]).astype(np.float32)


def _peak_bytes(run) -> int:
    tracemalloc.start()
    try:
        run()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_with_a_sink_the_tracking_s_memory_stays_flat_as_the_record_grows(tmp_path):
    points = grid_points((20, 30, 1, 560), 2, (11, 21), (40, 620))
    n_cols = len(np.unique(points[:, 1]))
    peaks = {}
    for n_frames in (150, 600):
        video = _video(n_frames)

        def in_memory():
            track_columns(video, points, (11, 21))

        def on_disk():
            records = ColumnRecords(tmp_path, n_cols, n_frames, lambda m: (m[:, :, 0], m[:, :, 1]))
            track_columns(video, points, (11, 21), sink=records)
            records.finish(np.ones(n_cols, bool))

        peaks[n_frames] = (_peak_bytes(in_memory), _peak_bytes(on_disk))
    grown_memory = peaks[600][0] - peaks[150][0]
    grown_disk = peaks[600][1] - peaks[150][1]
    assert grown_memory > 0.5 * 450 * n_cols * 32          # the sums: 32 B per column and frame
    assert grown_disk < 0.05 * grown_memory, peaks          # flat: a few chunks, whatever the length


def test_the_sink_gets_the_means_of_track_columns_to_the_bit(tmp_path):
    video = _video(90)
    points = grid_points((14, 30, 12, 560), (6, 8), (11, 21), (40, 620))
    whole = track_columns(video, points, (11, 21), chunk_frames=16)
    got = np.full_like(whole.displacement, np.inf)

    def sink(start, stop, means):
        got[:, start:stop] = means

    part = track_columns(video, points, (11, 21), chunk_frames=16, sink=sink)
    assert part.displacement is None
    assert np.array_equal(got, whole.displacement, equal_nan=True)
    assert part.reason == whole.reason and np.array_equal(part.valid, whole.valid)


@pytest.fixture(scope="module")
def in_memory(short_session):
    """The DIC and FRF stages of the short session with every record in memory (the reference)."""
    settings = parse_settings()
    with load_session(short_session) as inputs:
        dic_out = run_dic(inputs, settings, StageOutputs(), None)
        return dic_out, run_frf(inputs, settings, StageOutputs(dic=dic_out), None)


def test_the_dic_stage_on_disk_equals_the_one_in_memory_through_the_frf_stage(short_session, in_memory, tmp_path):
    here, frf_here = in_memory
    assert isinstance(here.displacement_m, np.ndarray)
    with load_session(short_session) as inputs:
        inputs.scratch = tmp_path / "scratch"
        assert isinstance(run_dic(inputs, parse_settings(overrides=["dic.step=64"]), StageOutputs(), None).displacement_m,
                          np.ndarray)                                        # small: in memory
        settings = parse_settings(overrides=["dic.memory_mb=0"])
        there = run_dic(inputs, settings, StageOutputs(), None)
        assert isinstance(there.displacement_m, DiskArray) and there.displacement_m.shape == here.displacement_m.shape
        for key in ("displacement_m", "horizontal_m"):
            assert np.array_equal(np.asarray(getattr(there, key)), getattr(here, key), equal_nan=True)
        # blocks of a few rows: the FRF of each block of locations, joined
        there.displacement_m.blocks = lambda bytes_per_block=0, _b=there.displacement_m.blocks: _b(40_000)
        frf_there = run_frf(inputs, settings, StageOutputs(dic=there), None)
        assert np.array_equal(frf_here.cam_frf, frf_there.cam_frf)
    # the stage cache and results.h5 copy the record a block at a time, and read it back lazily
    with h5py.File(tmp_path / "kept.h5", "w") as h5:
        write_tree(h5.create_group("outputs"), there.to_tree())
        assert h5["outputs/displacement_m"].compression == "lzf"
    with h5py.File(tmp_path / "kept.h5", "r") as h5:
        back = read_tree(h5["outputs"], lazy_bytes=1000)
    assert isinstance(back["displacement_m"], DiskArray)
    assert np.array_equal(np.asarray(back["displacement_m"]), here.displacement_m)
    assert not isinstance(back["time_s"], DiskArray)          # 1-D: read whole
    again = DicOutput.from_tree(back)                         # the stage's outputs again, record on disk
    assert isinstance(again.displacement_m, DiskArray) and again.point_layout == here.point_layout


def test_lost_columns_are_dropped_a_block_at_a_time(tmp_path):
    records = ColumnRecords(tmp_path, 5, 30, lambda m: (m[:, :, 0], m[:, :, 1]))
    means = np.arange(5 * 30 * 2, dtype=float).reshape(5, 30, 2)
    means[3, 7, 0] = np.nan
    records(0, 10, means[:, :10])
    records(10, 30, means[:, 10:])
    assert records.finite.tolist() == [True, True, True, False, True]
    deflection, axial = records.finish(records.finite)
    assert np.array_equal(np.asarray(deflection), means[[0, 1, 2, 4], :, 0])
    assert np.array_equal(deflection[1:3], means[[1, 2], :, 0])
    assert [rows for rows, _ in axial.blocks(30 * 8 * 2)] == [slice(0, 2), slice(2, 4)]


def test_a_failed_stage_leaves_no_scratch_file(short_session, tmp_path):
    # subsets on the black screen above the beam: nothing to track
    settings = parse_settings(overrides=["dic.step=16", "dic.roi=[8, 40, 4, 900]", "dic.subset=5",
                                         "dic.points=grid", "dic.memory_mb=0"])
    with load_session(short_session) as inputs:
        inputs.scratch = tmp_path
        with pytest.raises(Exception, match="DIC lost"):
            run_dic(inputs, settings, StageOutputs(), None)
    assert not list(tmp_path.glob("dic-records-*.h5"))


def test_analyze_with_its_records_on_disk_gives_the_in_memory_stages(short_session, in_memory, tmp_path):
    from fullfield.analysis.pipeline.cli import main
    from tests.conftest import FAST_ANALYSIS

    here, frf_here = in_memory
    assert main([str(short_session), "--out", str(tmp_path / "disk"), *FAST_ANALYSIS, "--set", "dic.memory_mb=0"]) == 0
    with h5py.File(tmp_path / "disk" / "results.h5", "r") as h5:
        for key in ("displacement_m", "horizontal_m"):
            assert np.array_equal(h5[f"stages/dic/{key}"][()], getattr(here, key), equal_nan=True)
        assert h5["stages/dic/displacement_m"].chunks is not None
        assert np.array_equal(h5["stages/frf/cam_frf"][()], frf_here.cam_frf)
    assert (tmp_path / "disk" / "report.html").is_file()
    assert not (tmp_path / "disk" / ".cache").exists()            # the scratch went with the cache
