"""Benchmark of the virtual lab's camera: frames rendered per second, and `acquire --sim` wall time.

Prints one JSON line. Rendering: the default virtual lab and camera (1024 x 72 px, the
default speckle, about 1700 speckles), each frame exact for the beam's displacement at its
instant (per-speckle modal displacement, pixel-integrated speckles, exact edges and notch),
with shot and read noise and 12-bit quantization, as `SimCamera` streams it to the codec;
file writing is not included. Figure: frames per second over `--frames` frames after a
warm-up frame (numba compilation excluded), best of `--repeat` runs (all runs printed:
the machine is shared with other jobs). Then the whole ``acquire --sim --out FILE --quiet``
(3200 frames, written as a 12-bit .mraw) is timed once as a subprocess: wall seconds,
interpreter start and imports included.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba

from sim.camera_model import SimCameraSettings
from sim.frames import FrameRenderer
from sim.lab import VirtualLab


def render_rate(n_frames: int) -> tuple[float, int]:
    """Frames per second of `FrameRenderer.frames`, and the number of speckles."""
    lab = VirtualLab()
    lab.arm("camera")
    lab.fire(5.0)
    renderer = FrameRenderer(lab, SimCameraSettings(duration=(n_frames + 1) / 8000.0, pretrigger=0.0))
    frames = renderer.frames(lab.rng("camera"))
    next(frames)  # warm-up: compiles or loads the numba kernels
    start = time.perf_counter()
    count = sum(1 for _ in frames)
    return count / (time.perf_counter() - start), renderer.pattern.n


def acquire_wall_time() -> float:
    """Seconds of the whole ``acquire --sim`` run, as a user starts it."""
    exe = Path(sys.executable).with_name("acquire")
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        subprocess.run([str(exe), "--sim", "--out", str(Path(tmp) / "test.h5"), "--quiet"],
                       check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - start


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=400)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--skip-acquire", action="store_true")
    args = p.parse_args()
    runs = []
    for _ in range(args.repeat):
        rate, n_speckles = render_rate(args.frames)
        runs.append(round(rate, 1))
    wall = None if args.skip_acquire else round(acquire_wall_time(), 2)
    print(json.dumps({
        "benchmark": "sim_render",
        "frame_shape": [72, 1024],
        "n_speckles": n_speckles,
        "frames_per_s": max(runs),
        "frames_per_s_runs": runs,
        "target_frames_per_s": 200,
        "acquire_sim_wall_s": wall,
        "acquire_sim_frames": SimCameraSettings().n_frames,
        "render_threads": 1,
        "numba_threads_available": numba.config.NUMBA_NUM_THREADS,
        "load_average_1min": round(os.getloadavg()[0], 2),
    }))


if __name__ == "__main__":
    main()
