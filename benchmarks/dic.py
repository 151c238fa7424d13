"""Benchmark of analysis.dic.track: accuracy and throughput on an exactly rendered speckle video.

Prints one JSON line. The video: 1024 x 72 px, the default speckle of sim.speckle (3.5 px
FWHM on a 6 px jittered grid), rendered exactly (pixel-integrated erf blobs) while the whole
pattern translates by a known two-component motion of about 0.3 px amplitude (sinusoids of
50, 17 and 70 frames' period: a vibration sampled well above its frequencies, as in the
paper's 100 kfps video). A uniform translation is used so that every subset's true
displacement is exact (a strained field would add the translation-only model's own error).
Noise: Gaussian camera noise (sigma as printed, intensities in [0, 1]) and 12-bit quantisation.

Figures: RMS error (px, both components, every point and frame), gain bias (least-squares
slope of identified against true displacement minus 1, both components together), and
throughput in subset-frames per second of the whole ``track`` call (reference precomputation,
prefiltering and tracking; numba compilation excluded by a warm-up call), best of ``--repeat``
timed runs (the machine is shared: the other runs, one single-thread run and the load
average are printed too).

``rect_17x61``: the same videos tracked with 17 x 61 px (rows x columns) subsets, the shape
that fits the beam's 29 px high face with about the pixel count of the 31 px square, on the
same face rows and grid step; the same figures, plus ``pixel_frames_per_s`` (subset-frames
per second times the subset's pixels) and, noise-free, its ratio to the 31 px square's
(throughput per pixel) from square runs timed alternately with the rectangle's.
``square_17x17_noisy``: the noisy video with 17 x 17 px subsets at the same centres, the
largest square that fits that face: the noise a rectangle removes.

``pyidi``: pyIDI's Lucas-Kanade (``pip install .[compare]``) on the same noise-free video,
points and 31 x 31 subsets, in the same process right after ours: its compiled kernel (numba,
parallel over points; the default since pyIDI 1.4) on every frame after a warm-up call, and its
NumPy path on the first ``--pyidi-numpy-frames`` frames (it runs about a thousand subset-frames
a second). Each figure is the whole ``get_displacements`` call (its reference interpolation
included, as ours includes our reference precomputation), with its errors, and our throughput
as a multiple of it. ``first_call_s``: a fresh interpreter's first ``track`` call (the
compiled kernels loaded from numba's cache on disk) against its second.
"""
from __future__ import annotations

import argparse
import json
import os
import time

import numba
import numpy as np

from analysis.dic import grid_points, track
from sim.speckle import make_pattern, render


def motion(n_frames: int) -> np.ndarray:
    """True (dy, dx) px per frame, shape (n_frames, 2); frame 0 is the reference (zero)."""
    t = np.arange(n_frames)
    dy = 0.3 * np.sin(2 * np.pi * t / 50.0) + 0.03 * np.sin(2 * np.pi * t / 17.0)
    dx = 0.1 * np.sin(2 * np.pi * t / 70.0)
    return np.stack([dy, dx], axis=1)


def figures(disp: np.ndarray, true: np.ndarray) -> dict:
    err = disp - true[None]
    x = np.broadcast_to(true[None], disp.shape).ravel()
    y = disp.ravel()
    ok = np.isfinite(y)
    slope = float(np.dot(x[ok], y[ok]) / np.dot(x[ok], x[ok]))
    return {
        "rms_error_px": float(np.sqrt(np.nanmean(err**2))),
        "max_error_px": float(np.nanmax(np.abs(err))),
        "gain_bias_pct": 100.0 * (slope - 1.0),
        "valid_fraction": float(np.mean(ok)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=400)
    ap.add_argument("--step", type=int, default=4, help="grid step of the points, px")
    ap.add_argument("--noise", type=float, default=0.005, help="camera noise sigma (intensity 0..1)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--interpolant", default="bspline7")
    ap.add_argument("--pyidi-numpy-frames", type=int, default=12,
                    help="frames given to pyIDI's NumPy path (about 20 s for 12)")
    args = ap.parse_args()

    h, w = 72, 1024
    rng = np.random.default_rng(2026)
    pattern = make_pattern(h, w, rng=rng)
    true = motion(args.frames)
    clean = np.stack([render(pattern, (h, w), shift=s) for s in true]).astype(np.float32)
    noisy = clean + rng.normal(0.0, args.noise, clean.shape).astype(np.float32)
    noisy = (np.round(np.clip(noisy, 0.0, 1.0) * 4095.0) / 4095.0).astype(np.float32)
    pts = grid_points((20, 20, 29, w - 42), args.step, 31, (h, w), args.interpolant)
    n_sf = len(pts) * args.frames

    track(clean[:8], pts, interpolant=args.interpolant)  # compile (or load the cache)
    out = {"benchmark": "dic", "image": [h, w], "n_points": int(len(pts)), "n_frames": args.frames,
           "subset": 31, "interpolant": args.interpolant, "speckle_size_px": 3.5,
           "motion": "uniform translation, dy 0.3 px @ 50 fr + 0.03 px @ 17 fr, dx 0.1 px @ 70 fr",
           "noise_sigma": args.noise, "threads": numba.get_num_threads(), "cpus": os.cpu_count()}
    for name, video in (("noise_free", clean), ("noisy", noisy)):
        rates = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            res = track(video, pts, interpolant=args.interpolant)
            rates.append(n_sf / (time.perf_counter() - t0))
        f = figures(res.displacement, true)
        f["subset_frames_per_s"] = max(rates)
        f["subset_frames_per_s_all_runs"] = [round(r) for r in rates]
        f["mean_iterations"] = float(np.mean(res.quality.iterations[:, 1:]))
        out[name] = f
    # rectangular subsets on the same face rows (centres 20..48), columns as far out as allowed
    rect = (17, 61)
    rpts = grid_points((20, 34, 29, w - 34 - 38), args.step, rect, (h, w), args.interpolant)
    rn_sf = len(rpts) * args.frames
    track(clean[:8], rpts, rect, interpolant=args.interpolant)
    rout = {"subset": list(rect), "n_points": int(len(rpts))}
    for name, video in (("noise_free", clean), ("noisy", noisy)):
        rates, square = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            res = track(video, rpts, rect, interpolant=args.interpolant)
            rates.append(rn_sf / (time.perf_counter() - t0))
            if name == "noise_free":
                # the 31 px square again, right after: the load of the shared machine drifts,
                # so the per-pixel comparison uses runs made side by side
                t0 = time.perf_counter()
                track(video, pts, interpolant=args.interpolant)
                square.append(n_sf / (time.perf_counter() - t0))
        f = figures(res.displacement, true)
        f["subset_frames_per_s"] = max(rates)
        f["subset_frames_per_s_all_runs"] = [round(r) for r in rates]
        f["pixel_frames_per_s"] = max(rates) * rect[0] * rect[1]
        if square:
            f["square_31_subset_frames_per_s_alongside"] = [round(r) for r in square]
            f["pixel_rate_vs_31x31"] = f["pixel_frames_per_s"] / (max(square) * 31 * 31)
        f["mean_iterations"] = float(np.mean(res.quality.iterations[:, 1:]))
        rout[name] = f
    out["rect_17x61"] = rout
    res = track(noisy, rpts, 17, interpolant=args.interpolant)
    out["square_17x17_noisy"] = {k: v for k, v in figures(res.displacement, true).items()
                                 if k in ("rms_error_px", "gain_bias_pct", "valid_fraction")}
    # per-core speed, for reading the figures above on a machine shared with other work
    numba.set_num_threads(1)
    t0, c0 = time.perf_counter(), time.process_time()
    track(clean, pts, interpolant=args.interpolant)
    out["noise_free"]["subset_frames_per_s_1_thread"] = n_sf / (time.perf_counter() - t0)
    # subset-frames per CPU-second of that single-thread run: what one core delivers when it
    # is not shared (still inflated by other jobs' cache and memory traffic)
    out["noise_free"]["subset_frames_per_cpu_s"] = n_sf / (time.process_time() - c0)
    out["pyidi"] = pyidi_comparison(clean, pts, true, args.pyidi_numpy_frames, out["noise_free"]["subset_frames_per_s"])
    out["first_call_s"] = first_call()
    out["load_average_1min"] = os.getloadavg()[0]
    print(json.dumps(out))


def pyidi_comparison(video: np.ndarray, pts: np.ndarray, true: np.ndarray, numpy_frames: int,
                     ours: float) -> dict:
    """pyIDI's Lucas-Kanade on the same video and points: throughput, errors, our speed-up."""
    try:
        import pyidi
    except ImportError:
        return {"skipped": "pyidi is not installed (pip install .[compare])"}
    import contextlib
    import io
    import tempfile

    result = {"version": pyidi.__version__}
    with tempfile.TemporaryDirectory() as tmp:
        reader = pyidi.VideoReader(video, root=tmp)
        for name, compiled, frames in (("compiled", True, len(video)), ("numpy", False, numpy_frames)):
            lk = pyidi.LucasKanade(reader)
            lk.set_points(np.asarray(pts, dtype=float))

            def configure(frame_range):
                # every option in each call: configure() resets those it is not given to its defaults
                lk.configure(roi_size=(31, 31), show_pbar=False, verbose=0, processes=1,
                             use_compiled_kernel=compiled, frame_range=frame_range)

            with contextlib.redirect_stdout(io.StringIO()):
                if compiled:
                    configure((0, 8))
                    lk.get_displacements(autosave=False)           # compile its kernel
                configure((0, frames))
                t0 = time.perf_counter()
                disp = lk.get_displacements(autosave=False)
                seconds = time.perf_counter() - t0
            rate = len(pts) * (frames - 1) / seconds             # its frame 0 is the reference
            f = figures(disp[:, 1:frames], true[1:frames])
            result[name] = {"frames": frames, "subset_frames_per_s": rate, "rms_error_px": f["rms_error_px"],
                            "gain_bias_pct": f["gain_bias_pct"], "valid_fraction": f["valid_fraction"],
                            "ours_speedup": ours / rate}
    result["target_speedup"] = 50
    return result


def first_call() -> dict:
    """Seconds of a fresh interpreter's first and second ``track`` calls on a small video."""
    import subprocess
    import sys

    code = ("import time, numpy as np; t0 = time.perf_counter(); from analysis.dic import track, grid_points; "
            "v = np.random.default_rng(0).random((6, 72, 200)).astype(np.float32); "
            "p = grid_points((20, 20, 29, 150), 8, 31, (72, 200), 'bspline7'); t1 = time.perf_counter(); "
            "track(v, p); t2 = time.perf_counter(); track(v, p); t3 = time.perf_counter(); "
            "print(t1 - t0, t2 - t1, t3 - t2)")
    done = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    imports, first, second = (float(v) for v in done.stdout.split())
    return {"import": round(imports, 3), "first": round(first, 3), "second": round(second, 4)}


if __name__ == "__main__":
    main()
