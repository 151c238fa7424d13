"""Benchmark of the hybrid EMA: automatic LSCF poles from 3 accelerometer FRFs, LSFD shapes
from 1000 camera FRFs x 2000 lines at 3 % noise. Prints one JSON line.

Data: a free-free beam-like structure (0.5 m, 2.9 kg, hit at 0.1 m), 5 bending modes in the
band (120-1601 Hz, damping 0.15-1 %), one above it (2237 Hz), rigid-body modes, lines every
1 Hz up to 2 kHz. Accelerometers (0.1, 0.3, 0.45 m): accelerance, complex Gaussian noise of
1 % of each FRF's RMS. Camera: receptance with its rigid-body content, noise std 3 % of the
RMS of the elastic receptance over all points and lines. Times: best of several repeats
(wall clock, this machine's BLAS threads, other jobs running).
"""
from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from fullfield.analysis.modal import lscf, lsfd, modal_shapes, refine_poles, select_poles  # noqa: E402
from tests.analysis.ema_synth import synth  # noqa: E402


def best_time(fn, repeats):
    times = []
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, min(times), float(np.median(times))


def mac_min(shapes, truth):
    m = (np.sum(shapes * truth, axis=1) ** 2) / (np.sum(shapes ** 2, axis=1) * np.sum(truth ** 2, axis=1))
    return float(m.min())


def main():
    t = synth(np.random.default_rng(20261213), n_cam=1000, acc_noise=0.01, cam_noise=0.03)
    n_true = 5

    def auto():
        return select_poles(lscf(t.acc, t.freq, 60, kind="accelerance"))

    poles, t_auto, t_auto_med = best_time(auto, 3)
    found = len(poles) == n_true
    fe = np.abs(poles.frequencies / t.fn[:n_true] - 1) if found else np.array([np.nan])
    de = np.abs(poles.damping / t.zeta[:n_true] - 1) if found else np.array([np.nan])
    refined, t_ref, _ = best_time(lambda: refine_poles(poles, t.acc, t.freq, kind="accelerance"), 3)
    rfe = np.abs(refined.frequencies / t.fn[:n_true] - 1) if found else np.array([np.nan])
    rde = np.abs(refined.damping / t.zeta[:n_true] - 1) if found else np.array([np.nan])
    glob, t_glob, _ = best_time(lambda: refine_poles(poles, t.acc, t.freq, kind="accelerance",
                                                     method="global"), 3)
    gfe = np.abs(glob.frequencies / t.fn[:n_true] - 1) if found else np.array([np.nan])
    gde = np.abs(glob.damping / t.zeta[:n_true] - 1) if found else np.array([np.nan])

    def hybrid(p):
        return modal_shapes(lsfd(t.cam, t.freq, p, kind="receptance"))

    lsfd(t.cam, t.freq, poles, kind="receptance")  # warm-up (imports, page faults)
    fit, t_lsfd, t_lsfd_med = best_time(lambda: lsfd(t.cam, t.freq, poles, kind="receptance"), 9)
    shapes, t_hyb, _ = best_time(lambda: hybrid(poles), 9)
    mac_lscf = mac_min(shapes.shapes, t.phi_cam[:n_true]) if found else float("nan")
    mac_ref = mac_min(hybrid(refined).shapes, t.phi_cam[:n_true]) if found else float("nan")
    mac_true = mac_min(hybrid(t.lambdas[:n_true]).shapes, t.phi_cam[:n_true])

    # Plain LSCF on camera receptances (every 50th point), for comparison with the hybrid route.
    try:
        cam_poles = select_poles(lscf(t.cam[::50], t.freq, 60, kind="receptance"))
        cam_found = len(cam_poles)
        match = [np.min(np.abs(cam_poles.frequencies / f - 1)) < 0.005 for f in t.fn[:n_true]]
        cam_modes = int(np.sum(match))
    except Exception:  # noqa: BLE001 - any failure is the figure reported
        cam_found, cam_modes = 0, 0

    print(json.dumps({
        "benchmark": "ema",
        "cpu_count": os.cpu_count(),
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "default"),
        "auto_lscf_modes_found": len(poles),
        "auto_lscf_modes_true_in_band": n_true,
        "auto_lscf_max_freq_error_pct": round(100 * float(fe.max()), 5),
        "auto_lscf_max_damping_error_pct": round(100 * float(de.max()), 3),
        "auto_lscf_time_s": round(t_auto, 4),
        "auto_lscf_time_median_s": round(t_auto_med, 4),
        "local_refined_max_freq_error_pct": round(100 * float(rfe.max()), 5),
        "local_refined_max_damping_error_pct": round(100 * float(rde.max()), 3),
        "local_refine_time_s": round(t_ref, 4),
        "global_refined_max_freq_error_pct": round(100 * float(gfe.max()), 5),
        "global_refined_max_damping_error_pct": round(100 * float(gde.max()), 3),
        "global_refine_time_s": round(t_glob, 4),
        "lsfd_locations": int(t.cam.shape[0]),
        "lsfd_lines": int(fit.freq.size),
        "lsfd_time_s": round(t_lsfd, 4),
        "lsfd_time_median_s": round(t_lsfd_med, 4),
        "lsfd_plus_real_modes_time_s": round(t_hyb, 4),
        "lsfd_min_mac_lscf_poles": round(mac_lscf, 6),
        "lsfd_min_mac_local_refined_poles": round(mac_ref, 6),
        "lsfd_min_mac_true_poles": round(mac_true, 6),
        "camera_only_lscf_modes_found": cam_found,
        "camera_only_lscf_modes_matching": cam_modes,
    }))


if __name__ == "__main__":
    main()
