"""Benchmark of DIC beyond one process: local against Dask workers, task costs, memory, a projection.

Prints one JSON line. The recording: a 12-bit Photron video (``.cihx`` + ``.mraw``) of the
default 1024 x 72 px beam face, a speckle pattern moving by a known sub-pixel motion, written to
a temporary folder that the workers read by path (as they would read shared storage).

- ``throughput``: subset-frames per second of `analysis.dic.track` on ``--frames`` frames and the
  benchmark's 31 x 31 grid (step 4 px, 1 968 points): here (numba on every core), and on a
  ``distributed.LocalCluster`` of 1 worker with 2 threads and of 2 workers with 1 thread each
  (one block of points per worker thread); each result is checked equal to the local one.
- ``task_costs``: from tracking 1 and 1 000 points on that cluster of 2 workers: the fixed cost of a
  task (scheduling, opening the video; s), the cost of each frame a task reads and prefilters
  (s per frame), and the tracking cost (s per subset-frame per worker thread).
- ``peak_memory``: peak resident memory (MiB, the kernel's VmHWM) of a fresh process tracking
  984 points (rows 4 px and columns 8 px apart, 8 rows) on videos of 2 000, 8 000 and 32 000
  frames, with `track` (every point's record), with `track_columns` (each column's sums), and
  ``on_disk``: `track_columns` handing each chunk's means to the DIC stage's scratch file
  (`analysis.pipeline.column_records.ColumnRecords`, as ``analyze`` runs on one machine), then
  the record copied into a results file and read back by blocks (`drivers.storage.disk_array`), as the
  stage cache, ``results.h5`` and the FRF stage take it; and the bytes per point-frame beyond
  the 2 000-frame run (0 for memory that does not grow with the recording).
- ``projection``: the paper's recording, 100 000 frames and 7 352 subsets, on 1, 8 and 64 workers
  of one thread each, from the measured costs: one task per worker, each reading every frame:
  ``task + frames * per_frame + points / workers * frames * per_subset_frame`` (network and
  storage bandwidth beyond this machine's not included).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fullfield.analysis.dic import grid_points, track
from fullfield.drivers.formats.photron import open_video, save_video
from fullfield.sim.speckle import make_pattern, render

H, W = 72, 1024


def write_video(folder: Path, n_frames: int, name: str) -> Path:
    """A 12-bit recording of `n_frames` frames moving sub-pixel (the pattern cycles every 50 frames)."""
    pattern = make_pattern(H, W, rng=np.random.default_rng(2026))
    t = np.arange(50)
    shifts = np.stack([0.3 * np.sin(2 * np.pi * t / 50), 0.1 * np.cos(2 * np.pi * t / 50)], axis=1)
    cycle = np.stack([np.round(render(pattern, (H, W), shift=s) * 4000) for s in shifts]).astype(np.uint16)

    def frames():
        for k in range(n_frames):
            yield cycle[k % 50]
    return save_video(folder / f"{name}.cihx", frames(), fps=8000.0, bits=12)


def _cluster(workers: int, threads: int):
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=workers, threads_per_worker=threads, processes=True,
                           dashboard_address=None, silence_logs=40)
    return cluster, Client(cluster)


def throughput(path: Path, points: np.ndarray, repeat: int) -> dict:
    """Subset-frames per second here and on 1 x 2 and 2 x 1 Dask workers; the results checked equal."""
    out = {}
    with open_video(path) as video:
        n_sf = len(points) * video.shape[0]
        track(video.frames[:8], points)
        best, local = 0.0, None
        for _ in range(repeat):
            t0 = time.perf_counter()
            local = track(video.frames, points)
            best = max(best, n_sf / (time.perf_counter() - t0))
        out["local"] = round(best)
        for workers, threads in ((1, 2), (2, 1)):
            cluster, client = _cluster(workers, threads)
            try:
                track(video.frames[:8], points, scheduler=client)             # workers load the kernels
                best, same = 0.0, True
                for _ in range(repeat):
                    t0 = time.perf_counter()
                    remote = track(video.frames, points, scheduler=client)
                    best = max(best, n_sf / (time.perf_counter() - t0))
                    same = same and np.array_equal(remote.displacement, local.displacement, equal_nan=True)
                out[f"dask_{workers}x{threads}"] = round(best)
                out[f"dask_{workers}x{threads}_equal_to_local"] = bool(same)
            finally:
                client.close()
                cluster.close()
    out["dask_2x1_over_local"] = round(out["dask_2x1"] / out["local"], 3)
    return out


def task_costs(path: Path, points: np.ndarray) -> dict:
    """Fixed cost per task, per frame read, and per subset-frame, on 2 workers of 1 thread."""
    cluster, client = _cluster(2, 1)
    try:
        with open_video(path) as video:
            n_frames = video.shape[0]
            short = video.frames
            track(short[:8], points[:2], scheduler=client, block_points=1)
            timings = {}
            for n_points, frames in ((1, 8), (1, n_frames), (1000, n_frames)):
                sub = short if frames == n_frames else short[:frames]
                t0 = time.perf_counter()
                track(sub, points[:n_points], scheduler=client, block_points=n_points)
                timings[(n_points, frames)] = time.perf_counter() - t0
    finally:
        client.close()
        cluster.close()
    per_frame = (timings[(1, n_frames)] - timings[(1, 8)]) / (n_frames - 8)
    task = timings[(1, 8)] - 8 * per_frame
    per_sf = (timings[(1000, n_frames)] - timings[(1, n_frames)]) / (999 * n_frames)
    return {"task_s": round(task, 4), "per_frame_s": float(f"{per_frame:.3g}"),
            "per_subset_frame_s": float(f"{per_sf:.3g}"), "frames": n_frames}


def peak_memory(folder: Path, lengths: list[int]) -> dict:
    """Peak RSS (MiB) of fresh processes tracking 984 points on videos of each length.

    ``track``: every point's record (the `DicResult`); ``track_columns``: each column's sums only,
    as ``analyze`` tracks on one machine.
    """
    # VmHWM, not getrusage's ru_maxrss: Linux carries the latter over from the forking parent
    code = ("import re, sys, h5py, numpy as np; from pathlib import Path; "
            "from fullfield.analysis.dic import grid_points, track, track_columns; "
            "from fullfield.analysis.pipeline.column_records import ColumnRecords; from fullfield.drivers.session import write_tree; "
            "from fullfield.drivers.formats.photron import open_video; v = open_video(sys.argv[1]); "
            "p = grid_points((20, 20, 29, 982), (4, 8), 31, (72, 1024), 'bspline7'); mode = sys.argv[2]; "
            "n_cols = len(np.unique(p[:, 1])); n = v.frames.shape[0]; "
            "sink = ColumnRecords(Path(sys.argv[1]).parent, n_cols, n, lambda m: (m[:, :, 0], m[:, :, 1])) "
            "if mode == 'on_disk' else None; "
            "r = track(v.frames, p) if mode == 'track' else track_columns(v.frames, p, sink=sink); "
            "records = sink.finish(np.ones(n_cols, bool)) if sink else None; "
            "h5 = h5py.File(Path(sys.argv[1]).with_suffix('.out.h5'), 'w') if sink else None; "
            "records and write_tree(h5, {'deflection': records[0], 'axial': records[1]}); "
            "records and [np.nanstd(b, axis=1) for _, b in records[0].blocks()]; "
            "print(len(p), len(r.columns) if hasattr(r, 'columns') else 0, "
            "re.search(r'VmHWM:\\s+(\\d+)', open('/proc/self/status').read()).group(1))")
    modes = ("track", "track_columns", "on_disk")
    out: dict = {mode: {} for mode in modes}
    for n in lengths:
        path = write_video(folder, n, f"memory_{n}")
        for mode in modes:
            done = subprocess.run([sys.executable, "-c", code, str(path), mode], check=True, capture_output=True,
                                  text=True)
            n_points, n_cols, kib = (int(v) for v in done.stdout.split())
            out[mode][str(n)] = round(kib / 1024, 1)
            if n_cols:
                out["columns"] = n_cols
        for f in (path, path.with_suffix(".mraw"), path.with_suffix(".out.h5"), *folder.glob("dic-records-*.h5")):
            f.unlink(missing_ok=True)
    first, last = lengths[0], lengths[-1]
    out["points"] = n_points
    for mode in modes:
        out[f"{mode}_bytes_per_point_frame_beyond_first"] = round(
            (out[mode][str(last)] - out[mode][str(first)]) * 2**20 / (n_points * (last - first)), 1)
    return out


def projection(costs: dict, frames: int = 100_000, points: int = 7352) -> dict:
    """Hours of the paper's recording on 1, 8 and 64 one-thread workers, from the measured costs."""
    out = {}
    for workers in (1, 8, 64):
        seconds = costs["task_s"] + frames * costs["per_frame_s"] + points / workers * frames * costs["per_subset_frame_s"]
        out[f"{workers}_workers_h"] = round(seconds / 3600, 3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--memory-lengths", default="2000,8000,32000")
    args = ap.parse_args()
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = write_video(folder, args.frames, "speckle")
        points = grid_points((20, 20, 29, W - 42), 4, 31, (H, W), "bspline7")
        result = {"benchmark": "scale", "cpus": os.cpu_count(), "frames": args.frames, "points": int(len(points)),
                  "throughput_subset_frames_per_s": throughput(path, points, args.repeat)}
        costs = task_costs(path, points)
        result["task_costs"] = costs
        result["peak_memory_mib"] = peak_memory(folder, [int(v) for v in args.memory_lengths.split(",")])
        result["projection_paper_100k_frames_7352_points"] = projection(costs)
    result["load_average_1min"] = round(load_start, 2)
    result["load_average_1min_end"] = round(os.getloadavg()[0], 2)
    result["max_rss_mib_this_process"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
