"""Benchmark of the virtual lab's camera: frames rendered per second, and `acquire --sim` wall time.

Prints one JSON line. Rendering: the default virtual lab and camera (1024 x 72 px, the
default speckle, about 1700 speckles), each frame exact for the beam's displacement at its
instant (per-speckle modal displacement, pixel-integrated speckles, exact edges and notch),
with shot and read noise and 12-bit quantization, as `SimCamera` streams it to the codec;
file writing is not included. Figure: frames per second over `--frames` frames after a
warm-up frame (numba compilation excluded), best of `--repeat` runs (all runs printed:
the machine is shared with other jobs), with the default number of frames rendered at
once (`sim.frames.default_render_threads`) and with one at a time.

Beside it, in the same process: the same frames by `sim.plain_render` (the formulas in
plain numpy and scipy), their rate and the ratio, and whether the two agree (the largest
difference in DN over the frames compared); and the time of one frame's parts on one
thread (noise draws, speckles, face, blur, sensor). Then the whole
``acquire --sim --out FILE --quiet`` (3200 frames, written as a 12-bit .mraw) is timed once
as a subprocess: wall seconds, interpreter start and imports included.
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
import numpy as np

from fullfield.sim.camera_model import SimCameraSettings, expose
from fullfield.sim.frames import FrameRenderer, default_render_threads
from fullfield.sim.lab import VirtualLab
from fullfield.sim.plain_render import plain_frame
from fullfield.sim.speckle import render_density


def _renderer(n_frames: int, threads: int | None = None) -> FrameRenderer:
    lab = VirtualLab()
    lab.arm("camera")
    lab.fire(5.0)
    return FrameRenderer(lab, SimCameraSettings(duration=(n_frames + 1) / 8000.0, pretrigger=0.0),
                         threads=threads)


def render_rate(n_frames: int, threads: int | None) -> tuple[float, int]:
    """Frames per second of `FrameRenderer.frames`, and the number of speckles."""
    renderer = _renderer(n_frames, threads)
    frames = renderer.frames(renderer.lab.rng("camera"))
    next(frames)  # warm-up: compiles or loads the numba kernels
    start = time.perf_counter()
    count = sum(1 for _ in frames)
    return count / (time.perf_counter() - start), renderer.pattern.n


def plain_comparison(n_frames: int) -> dict:
    """The first `n_frames` frames by `sim.plain_render` and by the renderer: rate and agreement."""
    renderer = _renderer(n_frames)
    fast = list(renderer.frames(renderer.lab.rng("camera")))
    rng = _renderer(n_frames).lab.rng("camera")         # the same noise stream again
    q = renderer.modal_coordinates()
    start = time.perf_counter()
    plain = [plain_frame(renderer, q[:, k], rng.standard_normal(renderer.shape)) for k in range(len(fast))]
    rate = len(plain) / (time.perf_counter() - start)
    diff = np.abs(np.stack(fast).astype(np.int64) - np.stack(plain))
    return {"plain_numpy_frames_per_s": round(rate, 1), "frames_compared": len(fast),
            "max_dn_difference": int(diff.max()), "pixels_differing": int(np.count_nonzero(diff))}


def breakdown(repeat: int = 200) -> dict:
    """Milliseconds of one frame's parts on one thread, mean over `repeat` frames."""
    renderer = _renderer(repeat, threads=1)
    q = renderer.modal_coordinates()
    rng = np.random.default_rng(0)
    image = renderer.image(q[:, 1])
    normal = rng.standard_normal(renderer.shape)
    out = np.empty(renderer.shape, np.uint16)
    parts = {
        "noise_draws": lambda k: rng.standard_normal(renderer.shape),
        "speckles": lambda k: render_density(renderer.pattern, renderer.shape,
                                             shift=renderer.speckle_shift(q[:, k]), parallel=False),
        "whole_image": lambda k: renderer._image(q[:, k], (0.0, 0.0), parallel=False),
        "sensor": lambda k: expose(image, normal, renderer.settings, out),
    }
    ms = {}
    for name, part in parts.items():
        part(0)
        start = time.perf_counter()
        for k in range(repeat):
            part(k)
        ms[name] = round((time.perf_counter() - start) / repeat * 1e3, 3)
    ms["face_blur_vignetting"] = round(ms.pop("whole_image") - ms["speckles"], 3)
    return ms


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
    p.add_argument("--plain-frames", type=int, default=40, help="frames compared with the plain numpy renderer")
    p.add_argument("--skip-acquire", action="store_true")
    args = p.parse_args()
    load_start = round(os.getloadavg()[0], 2)
    runs, single = [], []
    for _ in range(args.repeat):
        rate, n_speckles = render_rate(args.frames, None)
        runs.append(round(rate, 1))
        single.append(round(render_rate(args.frames, 1)[0], 1))
    plain = plain_comparison(args.plain_frames)
    parts = breakdown()
    wall = None if args.skip_acquire else round(acquire_wall_time(), 2)
    print(json.dumps({
        "benchmark": "sim_render",
        "frame_shape": [72, 1024],
        "n_speckles": n_speckles,
        "frames_per_s": max(runs),
        "frames_per_s_runs": runs,
        "target_frames_per_s": 600,
        "render_threads": default_render_threads(),
        "frames_per_s_one_thread": max(single),
        "frames_per_s_one_thread_runs": single,
        **plain,
        "speedup_vs_plain_numpy": round(max(runs) / plain["plain_numpy_frames_per_s"], 1),
        "ms_per_frame_one_thread": parts,
        "acquire_sim_wall_s": wall,
        "acquire_sim_frames": SimCameraSettings().n_frames,
        "numba_threads_available": numba.config.NUMBA_NUM_THREADS,
        "load_average_1min": load_start,
        "load_average_1min_end": round(os.getloadavg()[0], 2),
    }))


if __name__ == "__main__":
    main()
