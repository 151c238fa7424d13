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
points and 31 x 31 subsets, in the same process right after ours and on the same threads:
its compiled kernel (numba, parallel over points; the default since pyIDI 1.4) on every frame
after a warm-up call, and its NumPy path on the first ``--pyidi-numpy-frames`` frames (it runs
about two thousand subset-frames a second). Each figure is the whole ``get_displacements`` call (its reference interpolation
included, as ours includes our reference precomputation), with its errors, and our throughput
as a multiple of it. ``first_call_s``: a fresh interpreter's first ``track`` call (the
compiled kernels loaded from numba's cache on disk) against its second.

``directional``: texture of edges only, where a 2-D solve is ill-posed. ``edge_beam``: the
virtual lab's bare beam (``sim.speckle.texture: edges``, no speckle: its top and bottom edges
are the only features; 12-bit camera noise, the lens's blur before the pixels), 11 x 31 px
subsets on the edges chosen by ``texture_points``; the true motion of each edge is the
renderer's. ``edge_beam_flicker``: the same beam lit by a light that flickers (4 % at 100 Hz)
and dims (the camera's ``flicker`` and ``illumination_drift``), with both tools' errors
against the truth: where the light changes, a criterion that is not zero-normalised (pyIDI's
SSD) moves with it. ``bands_8bit``: the recording issue 18 was written on, as far as it is
described (its file is not here): 640 x 40 px, 8-bit, 75 frames, a texture of horizontal bands
(14 blurred edges at random rows and levels, exactly pixel-integrated, so the truth is exact),
a decaying vertical vibration of 0.4 px, camera noise of 1 grey level, 58 points in a row with
11 x 11 px subsets; both tools' errors against the truth. ``real_ball``: the real Photron
recording tests/data/photron/ball_12bit (a dark ball falling about 37 px through 15 frames in
front of a white background clipped at the camera's full scale, 4095), 11 x 21 px subsets
picked by ``texture_points(..., edges_only=True)`` from the ball's top to its bottom: its
outline where it is within about 6 degrees of level (elsewhere its edges are oblique and the
ball's inner reflections do not move with it), rows 46 and 173; no truth, so the figures are
the agreement with pyIDI and each tool's residual from free fall (``free_fall_residual_px``:
the rms of each point's displacement less its least-squares quadratic in time).
``falling_disc``: the real ball's analogue with a known truth: a dark disc (radius 63 px, its
outline blurred by sigma 1.5 px, 4 x 4 samples a pixel) on a background above full scale
(clipped at 4095), falling 36.4 px through 15 frames while it brightens by ``brightening``
(0.12, about as the real ball does), noise of 5 grey levels, 12-bit; the same subsets and
selection as ``real_ball``; both tools' errors against the truth. ``falling_disc_steady``:
the same disc in a steady light. Each case:
ours with ``direction="auto"`` (and ``"y"``), the fraction of points tracked in every frame
and of point-frames, the 2-D solve's refusals, and pyIDI's ``DirectionalLucasKanade``
(``dij=(1, 0)``, the same points and subset size, compiled kernel, warmed up) in the same
process and on the same threads: its throughput, our speed-up (best of
``--directional-repeat`` runs each, both timed alternately), the rms difference and
correlation of the vertical displacements (and each one's error where the truth is known).
``ssd``: ours on the same points with ``criterion="ssd"`` (the plain SSD, pyIDI's criterion,
for a steady light): its agreement with pyIDI, its error or its residual from free fall.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import time

import numba
import numpy as np

from fullfield.analysis.dic import grid_points, track
from fullfield.sim.speckle import make_pattern, render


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
    ap.add_argument("--directional-repeat", type=int, default=10,
                    help="runs of each tool per directional case (a few ms each), timed alternately")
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
           "noise_sigma": args.noise, "threads": numba.get_num_threads(), "cpus": os.cpu_count(),
           # chosen at the first parallel launch (ours, above), so pyIDI's request for a
           # fork-safe layer at its import comes too late to change it
           "threading_layer": numba.threading_layer()}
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
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    t0, c0 = time.perf_counter(), time.process_time()
    track(clean, pts, interpolant=args.interpolant)
    out["noise_free"]["subset_frames_per_s_1_thread"] = n_sf / (time.perf_counter() - t0)
    # subset-frames per CPU-second of that single-thread run: what one core delivers when it
    # is not shared (still inflated by other jobs' cache and memory traffic)
    out["noise_free"]["subset_frames_per_cpu_s"] = n_sf / (time.process_time() - c0)
    # both tools on every thread again (pyIDI's compiled kernel is parallel over points too)
    numba.set_num_threads(threads)
    out["pyidi"] = pyidi_comparison(clean, pts, true, args.pyidi_numpy_frames, out["noise_free"]["subset_frames_per_s"])
    out["directional"] = directional_cases(args.directional_repeat)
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


def edge_beam_video(n_frames: int = 200, **camera):
    """The virtual lab's bare beam (edges only): frames (n, 72, 1024) float32, the renderer, the modal coordinates.

    `camera`: further `SimCameraSettings` (flicker, drift).
    """
    from fullfield.sim.camera_model import SimCameraSettings
    from fullfield.sim.frames import FrameRenderer
    from fullfield.sim.lab import VirtualLab

    lab = VirtualLab({"speckle": {"texture": "edges"}})
    lab.arm("camera")
    lab.fire(5.0)
    renderer = FrameRenderer(lab, SimCameraSettings(duration=0.05, **camera))
    start = renderer.settings.trigger_frame
    frames = [f for k, f in zip(range(start + n_frames), renderer.frames(np.random.default_rng(5)))][start:]
    return np.stack(frames).astype(np.float32), renderer, renderer.modal_coordinates()[:, start:start + n_frames]


def banded_video(n_frames: int = 75, shape: tuple[int, int] = (40, 640), seed: int = 7):
    """Horizontal bands moving vertically: frames (n, h, w) uint8 and the true motion (n,) px.

    14 edges at random rows (some beyond the frame) between random grey levels, each a blurred
    step (sigma 1 px) integrated exactly over the pixels, so any sub-pixel shift is exact; a 2 %
    sinusoidal shading along x; Gaussian noise of 1 grey level; rounded to 8 bits.
    """
    from scipy.special import erf

    rng = np.random.default_rng(seed)
    h, w = shape
    edges = np.sort(rng.uniform(-10, h + 10, 14))
    levels = rng.uniform(40, 220, 15)
    t = np.arange(n_frames)
    motion = 0.4 * np.sin(2 * np.pi * t / 30) * np.exp(-t / 60)
    y = np.arange(h, dtype=float)[:, None]

    def ramp(u):   # the integral of the blurred step
        return u * 0.5 * (1 + erf(u / np.sqrt(2))) + np.exp(-u * u / 2) / np.sqrt(2 * np.pi)

    shade = 1 + 0.02 * np.sin(2 * np.pi * np.arange(w) / 97.0)
    frames = []
    for m in motion:
        column = levels[0] + sum((b - a) * (ramp(y + 0.5 - e - m) - ramp(y - 0.5 - e - m))
                                 for e, a, b in zip(edges, levels[:-1], levels[1:]))
        frames.append(column * shade[None])
    video = np.stack(frames) + rng.normal(0.0, 1.0, (n_frames, h, w))
    return np.clip(np.round(video), 0, 255).astype(np.uint8), motion


def falling_disc_video(brightening: float, n_frames: int = 15, shape: tuple[int, int] = (384, 384),
                       seed: int = 11):
    """A dark disc falling in front of a clipped background: frames (n, h, w) float32, fall (n,) px.

    The disc (radius 63 px, centre (110, 175) px in frame 0, grey level 600 there) falls
    1.2 t + 0.1 t^2 px at frame t and its grey level grows linearly to (1 + `brightening`)
    times 600 at the last frame; the background, 5200, is clipped at 4095. Its cover of each
    pixel is sampled 4 x 4 times, then blurred by a Gaussian of sigma 1.5 px (the lens);
    Gaussian noise of 5 grey levels; rounded.
    """
    from scipy.ndimage import gaussian_filter

    rng = np.random.default_rng(seed)
    t = np.arange(n_frames)
    fall = 1.2 * t + 0.1 * t ** 2
    levels = 600.0 * (1 + brightening * t / (n_frames - 1))
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]]
    frames = []
    for d, level in zip(fall, levels):
        cover = np.zeros(shape)
        for sy in np.arange(-0.375, 0.5, 0.25):
            for sx in np.arange(-0.375, 0.5, 0.25):
                cover += (yy + sy - 110.0 - d) ** 2 + (xx + sx - 175.0) ** 2 <= 63.0 ** 2
        image = 5200.0 - (5200.0 - level) * gaussian_filter(cover / 16.0, 1.5)
        frames.append(np.clip(np.round(image + rng.normal(0.0, 5.0, shape)), 0, 4095))
    return np.stack(frames).astype(np.float32), fall


def directional_cases(repeat: int) -> dict:
    """Ours ("auto") against pyIDI's DirectionalLucasKanade on edge-textured videos (see the docstring)."""
    from fullfield.analysis.dic import find_face, texture_points
    from fullfield.drivers.formats.photron import open_video

    out = {}
    frames, renderer, q = edge_beam_video()
    face = find_face(frames[0])
    subset = (11, 31)
    region = (int(face.top) - 8, int(face.left) + 22, int(face.bottom - face.top) + 16, int(face.right - face.left) - 44)
    pts = texture_points(frames[0], region, subset, step=4, per_column=2).points
    truth = np.stack([renderer.column_shift(q[:, k], "top") for k in range(q.shape[1])], axis=1)[pts[:, 1]]
    out["edge_beam"] = directional_case(frames, pts, subset, repeat, truth - truth[:, :1])
    lit, renderer, q = edge_beam_video(flicker=0.04, flicker_hz=100.0, illumination_drift=-1.0)
    truth = np.stack([renderer.column_shift(q[:, k], "top") for k in range(q.shape[1])], axis=1)[pts[:, 1]]
    out["edge_beam_flicker"] = directional_case(lit, pts, subset, repeat, truth - truth[:, :1])
    out["edge_beam_flicker"]["light"] = {"flicker": 0.04, "flicker_hz": 100.0, "illumination_drift": -1.0}
    bands, motion = banded_video()
    pts = np.array([[20, c] for c in np.linspace(20, 619, 58).astype(int)])
    out["bands_8bit"] = directional_case(bands, pts, (11, 11), repeat, np.tile(motion, (len(pts), 1)))
    video = open_video(os.path.join(os.path.dirname(__file__), "..", "tests", "data", "photron", "ball_12bit.cihx"))
    ball = np.asarray(video.frames[:], dtype=np.float32)
    video.close()
    subset = (11, 21)
    pts = texture_points(ball[0], (44, 120, 136, 110), subset, step=3, per_column=2, edges_only=True).points
    out["real_ball"] = directional_case(ball, pts, subset, repeat, None, free_fall=True)
    for name, brightening in (("falling_disc", 0.12), ("falling_disc_steady", 0.0)):
        disc, fall = falling_disc_video(brightening)
        pts = texture_points(disc[0], (44, 120, 136, 110), subset, step=3, per_column=2, edges_only=True).points
        out[name] = directional_case(disc, pts, subset, repeat, np.tile(fall, (len(pts), 1)), free_fall=True)
        out[name]["brightening"] = brightening
    out["target"] = {"speedup": 20, "rms_difference_px": 0.01, "correlation": 0.99, "tracked_fraction": 0.95}
    return out


def directional_case(video: np.ndarray, pts: np.ndarray, subset: tuple[int, int], repeat: int,
                     truth: np.ndarray | None, free_fall: bool = False) -> dict:
    """One directional case: ours (auto, y, 2-D) and pyIDI's directional LK on the same points.

    `free_fall`: the video shows a body falling freely (no truth): each tool's rms residual
    from a least-squares quadratic in time per point, a truth-free figure of its error (what a
    quadratic absorbs, a gain error say, it does not show).
    """
    import contextlib
    import io
    import tempfile

    try:
        import pyidi
    except ImportError:
        pyidi = None
    n_sf = len(pts) * (len(video) - 1)
    track(video[:4], pts, subset, direction="auto")
    tmp = tempfile.TemporaryDirectory()
    if pyidi is not None:
        reader = pyidi.VideoReader(np.asarray(video, dtype=np.float32), root=tmp.name)

        def run_pyidi(frames):
            # a fresh method per run: its rigid-body-motion array keeps the first run's length
            method = pyidi.DirectionalLucasKanade(reader)
            method.set_points(np.asarray(pts, dtype=float))
            method.configure(roi_size=subset, dij=(1, 0), show_pbar=False, verbose=0, processes=1,
                             frame_range=(0, frames), use_compiled_kernel=True)
            with contextlib.redirect_stdout(io.StringIO()):
                return method.get_displacements(autosave=False)

        run_pyidi(4)                                  # compile its kernel
    rates, their_rates = [], []
    for _ in range(repeat):
        # alternately, so that both see the same load on a shared machine
        t0 = time.perf_counter()
        auto = track(video, pts, subset, direction="auto")
        rates.append(n_sf / (time.perf_counter() - t0))
        if pyidi is not None:
            t0 = time.perf_counter()
            theirs = run_pyidi(len(video))
            their_rates.append(n_sf / (time.perf_counter() - t0))
    tmp.cleanup()
    along_y = track(video, pts, subset, direction="y")
    both = track(video, pts, subset)
    ssd_dy = track(video, pts, subset, direction="auto", criterion="ssd").displacement[:, :, 0]
    dy = auto.displacement[:, :, 0]
    result = {"image": list(video.shape[1:]), "n_points": int(len(pts)), "n_frames": int(len(video)),
              "subset": list(subset), "subset_frames_per_s": max(rates),
              "subset_frames_per_s_all_runs": [round(r) for r in rates],
              "tracked_fraction": float(np.mean(np.isfinite(dy).all(axis=1))),
              "tracked_point_frames": float(np.mean(np.isfinite(dy))),
              "one_directional_fraction": float(np.mean(auto.quality.one_directional)),
              "two_d_tracked_fraction": float(np.mean(np.isfinite(both.displacement[:, :, 0]).all(axis=1))),
              # each kind of reason once (its counts and frame numbers as N)
              "two_d_refusals": sorted({re.sub(r"\d+", "N", r.split(":")[0]) for r in both.reason if r}),
              "y_vs_auto_max_px": float(np.nanmax(np.abs(along_y.displacement[:, :, 0] - dy))),
              # a rigid body's points move alike: the spread across points, median over frames
              "spread_across_points_px": {"auto": float(np.nanmedian(np.nanstd(dy, axis=0))),
                                          "y": float(np.nanmedian(np.nanstd(along_y.displacement[:, :, 0], axis=0)))}}
    # the same points with the plain SSD (criterion="ssd"), pyIDI's criterion
    result["ssd"] = {"tracked_fraction": float(np.mean(np.isfinite(ssd_dy).all(axis=1)))}
    if truth is not None:
        result["rms_error_px"] = float(np.sqrt(np.nanmean((dy - truth) ** 2)))
        result["motion_rms_px"] = float(np.sqrt(np.mean(truth ** 2)))
        result["ssd"]["rms_error_px"] = float(np.sqrt(np.nanmean((ssd_dy - truth) ** 2)))
    if free_fall:
        result["free_fall_residual_px"] = free_fall_residual(dy)
        result["ssd"]["free_fall_residual_px"] = free_fall_residual(ssd_dy)
    if pyidi is None:
        result["pyidi"] = {"skipped": "pyidi is not installed (pip install .[compare])"}
        return result
    their_dy = theirs[:, :, 0]
    both_ok = np.isfinite(dy) & np.isfinite(their_dy)
    y_dy = along_y.displacement[:, :, 0]
    y_ok = np.isfinite(y_dy) & np.isfinite(their_dy)
    result["pyidi"] = {"version": pyidi.__version__, "subset_frames_per_s": max(their_rates),
                       "subset_frames_per_s_all_runs": [round(r) for r in their_rates],
                       "ours_speedup": max(rates) / max(their_rates),
                       "tracked_fraction": float(np.mean(np.isfinite(their_dy).all(axis=1))),
                       "spread_across_points_px": float(np.nanmedian(np.nanstd(their_dy, axis=0))),
                       "rms_difference_px": float(np.sqrt(np.mean((dy[both_ok] - their_dy[both_ok]) ** 2))),
                       "correlation": float(np.corrcoef(dy[both_ok], their_dy[both_ok])[0, 1]),
                       "y_rms_difference_px": float(np.sqrt(np.mean((y_dy[y_ok] - their_dy[y_ok]) ** 2))),
                       "y_correlation": float(np.corrcoef(y_dy[y_ok], their_dy[y_ok])[0, 1])}
    ssd_ok = np.isfinite(ssd_dy) & np.isfinite(their_dy)
    result["ssd"]["rms_difference_from_pyidi_px"] = float(np.sqrt(np.mean((ssd_dy[ssd_ok] - their_dy[ssd_ok]) ** 2)))
    result["ssd"]["correlation_with_pyidi"] = float(np.corrcoef(ssd_dy[ssd_ok], their_dy[ssd_ok])[0, 1])
    if truth is not None:
        result["pyidi"]["rms_error_px"] = float(np.sqrt(np.nanmean((their_dy - truth) ** 2)))
    if free_fall:
        result["pyidi"]["free_fall_residual_px"] = free_fall_residual(their_dy)
    return result


def free_fall_residual(dy: np.ndarray) -> float:
    """RMS residual, px, of each point's displacement (n, frames) from its least-squares quadratic in time."""
    basis = np.vander(np.arange(dy.shape[1], dtype=float), 3)
    residuals = []
    for row in dy:
        ok = np.isfinite(row)
        coef = np.linalg.lstsq(basis[ok], row[ok], rcond=None)[0]
        residuals.append(row[ok] - basis[ok] @ coef)
    return float(np.sqrt(np.mean(np.concatenate(residuals) ** 2)))


def first_call() -> dict:
    """Seconds of a fresh interpreter's first and second ``track`` calls on a small video."""
    import subprocess
    import sys

    code = ("import time, numpy as np; t0 = time.perf_counter(); from fullfield.analysis.dic import track, grid_points; "
            "v = np.random.default_rng(0).random((6, 72, 200)).astype(np.float32); "
            "p = grid_points((20, 20, 29, 150), 8, 31, (72, 200), 'bspline7'); t1 = time.perf_counter(); "
            "track(v, p); t2 = time.perf_counter(); track(v, p); t3 = time.perf_counter(); "
            "print(t1 - t0, t2 - t1, t3 - t2)")
    done = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    imports, first, second = (float(v) for v in done.stdout.split())
    return {"import": round(imports, 3), "first": round(first, 3), "second": round(second, 4)}


if __name__ == "__main__":
    main()
