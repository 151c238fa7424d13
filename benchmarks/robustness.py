"""Robustness of the whole chain over a matrix of virtual-lab scenarios (issue 12's acceptance).

Each scenario is a lab-config overlay on the default virtual lab (``robustness_scenarios.yaml``
beside this script): suspension on or off, the hammer at a sensor or away from it, notches of
several widths and places, two notches, a smooth soft zone, realistic DAQ noise, camera
settings. Every scenario is recorded with ``acquire --sim`` and analysed with ``analyze`` as a
user runs them (subprocesses); its figures are compared with the truth the session keeps.

Prints one JSON line: per scenario the camera route's notch position error (fraction of the
length), depth error, E error, the updated model's largest frequency error against the measured
frequencies, whether a rule (not the iteration cap) stopped it, the largest spurious dip (height
reduction far from every true notch, as a fraction of the true depth) and the height rms error
there; the notch's excess compliance error (what the low modes determine, beside the depth) and
the depth it gives with the true width (what a user who states the width gets); the
accelerometer route's figures beside them (the peer the camera must beat on depth); which
acceptance criteria failed; the worst of each figure over the matrix, and the median ratio of
the camera's depth error to the accelerometers'.

    python benchmarks/robustness.py                 # the whole matrix
    python benchmarks/robustness.py --only fast     # the scenarios tagged fast
    python benchmarks/robustness.py --only default,notch5_pendulum_at_sensor --keep out/
    python benchmarks/robustness.py --previous      # beside it, the update as it was before issue 12
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from fullfield.analysis.pipeline.summary import SECOND_DIP_SEPARATION, SMOOTH_ELEMENTS, depth_from_compliance, excess_compliance
from fullfield.analysis.updating import moving_average

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # the helpers beside this script, also when a test loads it by its path
try:
    from _scenarios import acquire_session, analyse, last_line, read_scenarios, select, truth_notches  # noqa: E402
finally:
    sys.path.remove(str(HERE))

SCENARIOS = HERE / "robustness_scenarios.yaml"

# Acceptance (issue 12), camera route, in every scenario.
POSITION_TOL = 0.02            # fraction of the length
DEPTH_TOL_WIDE = 0.20          # notches >= 10 mm wide
DEPTH_TOL_NARROW = 0.35        # 5 mm notches
E_TOL = 0.03
FREQUENCY_TOL = 0.002          # updated model against the measured frequencies
SPURIOUS_FRACTION = 1.0 / 3.0  # of the true notch depth, farther than 3 widths from a notch
HEIGHT_RMS_TOL = 0.03          # elsewhere, relative to the nominal height
HEALTHY_DIP_M = 0.001          # no anomaly: no dip deeper than a third of the 3 mm notches

# The update's defaults before issue 12 (the paper's step penalty alone, shapes with their rigid
# motion, the paper's eigenvalue weights, the heights free to trade with E): --previous runs them
# beside the current ones on the same recordings.
PREVIOUS = ["updating.regularisation=paper", "updating.eigenvalue_weight=1.0", "updating.rigid_free=false",
            "updating.nominal_section=false", "updating.max_iterations=100"]


def load_scenarios() -> list[dict]:
    """The scenario matrix: name, tags, lab-config overlay, analysis overrides."""
    return read_scenarios(SCENARIOS)


def run_scenario(folder: Path, scenario: dict, previous: bool = False) -> dict:
    """Acquire and analyse one scenario in `folder`; return its figures.

    With `previous`, the update is run again with the `PREVIOUS` defaults (``--from update``
    on a copy of the results) and its figures go under ``"previous"``.
    """
    start = time.perf_counter()
    session = acquire_session(folder, scenario.get("lab"))
    acquired = time.perf_counter()
    proc = analyse(session, folder / "res", scenario.get("analysis") or [])
    done = time.perf_counter()
    out = {"acquire_s": round(acquired - start, 1), "analyze_s": round(done - acquired, 1)}
    if proc.returncode != 0:
        out["error"] = last_line(proc.stderr)
        return out
    out.update(figures(session, folder / "res" / "results.h5"))
    if previous:
        shutil.copytree(folder / "res", folder / "res_previous")
        proc = analyse(session, folder / "res_previous", [*(scenario.get("analysis") or []), *PREVIOUS],
                       extra=["--from", "update"])
        out["previous"] = ({"error": last_line(proc.stderr)} if proc.returncode
                           else figures(session, folder / "res_previous" / "results.h5"))
        out["previous"]["failed"] = failures(scenario, out["previous"])
    return out


#: The true notches of a session (kept under its old name; the function lives in ``_scenarios``).
_truth_notches = truth_notches


def figures(session_path: Path, results_path: Path) -> dict:
    """Every figure of one analysed scenario, from its session (the truth) and its results."""
    with h5py.File(session_path, "r") as s, h5py.File(results_path, "r") as r:
        truth = s["truth"]
        notches = _truth_notches(truth)
        true_x = truth["element_centres"][()]
        true_h = truth["element_height"][()]
        true_e = float(truth.attrs["E_global"])
        length = float(truth["beam"].attrs["length"])
        nominal_h = float(truth["beam"].attrs["height"])
        summary = dict(r["summary"].attrs)
        out: dict = {}
        for route in ("camera", "accelerometer"):
            if f"stages/update/{route}" not in r:
                continue
            g = r[f"stages/update/{route}"]
            x = g["element_centres"][()]
            h = g["height"][()]
            route_out = {
                "E_error": round(abs(float(g.attrs.get("E_global", summary.get(f"{route}_E_global", np.nan)))
                                     - true_e) / true_e, 4),
                "iterations": int(summary[f"{route}_iterations"]),
                "stopped_by_rule": not str(summary[f"{route}_stop_reason"]).startswith("reached max_iterations"),
                # The updated model's paired frequencies against the measured ones (the summary's).
                "frequency_error": round(float(np.max(np.abs(summary[f"{route}_model_frequency_errors"]))), 5),
            }
            if not notches:
                route_out.update(_healthy_figures(x, h, true_x, true_h, nominal_h, length))
            else:
                route_out.update(_notch_figures(x, h, notches, true_x, true_h, nominal_h, length))
                if "localisation_height" in g:
                    # The localisation's own profile (before the anomalies were quantified alone).
                    first = _notch_figures(x, g["localisation_height"][()], notches, true_x, true_h, nominal_h, length)
                    route_out.update({f"localisation_{k}": v for k, v in first.items()})
            out[route] = route_out
        return out


def _healthy_figures(x: np.ndarray, h: np.ndarray, true_x: np.ndarray, true_h: np.ndarray, nominal_h: float,
                     length: float) -> dict:
    """Without a notch: the deepest (smoothed) dip anywhere off the free ends, and the height rms error."""
    smooth = moving_average(h, SMOOTH_ELEMENTS)
    span = (x > 0.05 * length) & (x < 0.95 * length)
    dip = float(np.median(h) - np.min(smooth[span]))
    rms = float(np.sqrt(np.mean(((h - np.interp(x, true_x, true_h)) / nominal_h) ** 2)))
    return {"largest_dip_m": round(dip, 6), "height_rms_far": round(rms, 4)}


def _notch_figures(x: np.ndarray, h: np.ndarray, notches: list[dict], true_x: np.ndarray, true_h: np.ndarray,
                   nominal_h: float, length: float) -> dict:
    """Position and depth of each true notch as found, and the dips far from every notch."""
    baseline = float(np.median(h))
    truth_on_model = np.interp(x, true_x, true_h)
    far = np.ones(x.size, bool)
    position_errors, depth_errors, compliance_errors, width_depth_errors = [], [], [], []
    # Dips are read off a moving average, as the summary's.
    smooth = moving_average(h, SMOOTH_ELEMENTS)
    window = SECOND_DIP_SEPARATION * length
    for n in notches:
        centre, width, depth = float(n["position"]), float(n["width"]), float(n["depth"])
        near = np.abs(x - centre) <= max(1.5 * width, 0.01)
        far &= np.abs(x - centre) > 3 * width
        # The deepest smoothed dip near this notch.
        i = np.flatnonzero(near)[np.argmin(smooth[near])]
        position_errors.append(abs(float(x[i]) - centre) / length)
        depth_errors.append(abs((baseline - float(smooth[i])) - depth) / depth)
        # The severity the low modes determine: the excess compliance around the dip found.
        found = excess_compliance(x, h, float(x[i]), window, baseline)
        true = excess_compliance(true_x, true_h, centre, window, nominal_h)
        compliance_errors.append(abs(found - true) / true)
        # The depth a user who knows the width would be given (updating.anomaly_width_m).
        width_depth_errors.append(abs(depth_from_compliance(found, width, baseline) - depth) / depth)
    min_depth = min(float(n["depth"]) for n in notches)
    reduction = baseline - h
    spurious = float(np.max(reduction[far])) / min_depth if far.any() else 0.0
    rms = float(np.sqrt(np.mean(((h - truth_on_model)[far] / nominal_h) ** 2))) if far.any() else 0.0
    return {"position_error": round(max(position_errors), 4), "depth_error": round(max(depth_errors), 4),
            "compliance_error": round(max(compliance_errors), 4),
            "depth_given_width_error": round(max(width_depth_errors), 4), "spurious_dip": round(spurious, 3),
            "height_rms_far": round(rms, 4)}


def failures(scenario: dict, result: dict) -> list[str]:
    """The acceptance criteria the camera route misses in one scenario."""
    if "error" in result:
        return ["error"]
    cam, acc = result.get("camera", {}), result.get("accelerometer", {})
    narrow = scenario.get("narrowest_notch_mm", 20) < 10
    failed = []
    score = scenario.get("score", "notches")
    if score == "healthy":
        if cam.get("largest_dip_m", 1.0) > HEALTHY_DIP_M:
            failed.append("false_dip")
        if cam.get("height_rms_far", 1.0) > HEIGHT_RMS_TOL:
            failed.append("height_rms")
    if score == "notches" and "position_error" in cam:
        if cam["position_error"] > POSITION_TOL:
            failed.append("position")
        if cam["depth_error"] > (DEPTH_TOL_NARROW if narrow else DEPTH_TOL_WIDE):
            failed.append("depth")
        if cam["spurious_dip"] > SPURIOUS_FRACTION:
            failed.append("spurious_dip")
        if cam["height_rms_far"] > HEIGHT_RMS_TOL:
            failed.append("height_rms")
        if "depth_error" in acc and not cam["depth_error"] < acc["depth_error"]:
            failed.append("camera_not_better_on_depth")
    if cam.get("E_error", 1.0) > E_TOL:
        failed.append("E")
    if cam.get("frequency_error", 1.0) > FREQUENCY_TOL:
        failed.append("frequencies")
    if not cam.get("stopped_by_rule", False):
        failed.append("iteration_cap")
    return failed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", help="comma-separated scenario names or tags (default: all)")
    parser.add_argument("--keep", help="keep each scenario's session and results in this folder")
    parser.add_argument("--previous", action="store_true",
                        help="also run the update with the defaults before issue 12, beside the current ones")
    args = parser.parse_args()
    scenarios = load_scenarios()
    scenarios = select(scenarios, args.only)
    result: dict = {"benchmark": "robustness", "cpus": os.cpu_count(),
                    "load_avg_1min": round(os.getloadavg()[0], 2), "scenarios": {}}
    tmp = tempfile.mkdtemp()
    try:
        for scenario in scenarios:
            folder = Path(args.keep or tmp) / scenario["name"]
            if folder.exists():
                shutil.rmtree(folder)
            folder.mkdir(parents=True)
            figures_ = run_scenario(folder, scenario, previous=args.previous)
            figures_["failed"] = failures(scenario, figures_)
            result["scenarios"][scenario["name"]] = figures_
            print(f"{scenario['name']}: {json.dumps(figures_)}", file=sys.stderr, flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    runs = [r for r in result["scenarios"].values() if "error" not in r]
    worst: dict = {}
    for key in ("position_error", "depth_error", "compliance_error", "depth_given_width_error", "E_error",
                "frequency_error", "spurious_dip", "height_rms_far"):
        values = [r["camera"][key] for r in runs if key in r.get("camera", {})]
        worst[key] = max(values) if values else None
    worst["stopped_by_rule"] = all(r["camera"]["stopped_by_rule"] for r in runs) if runs else None
    result["worst_camera"] = worst
    # The peer beside it: the two fixed accelerometers on the same recordings (the camera must
    # beat them on depth), and with --previous the update before issue 12.
    ratios = [r["camera"]["depth_error"] / r["accelerometer"]["depth_error"] for r in runs
              if r.get("accelerometer", {}).get("depth_error")]
    result["depth_error_camera_over_accelerometer_median"] = round(float(np.median(ratios)), 3) if ratios else None
    result["scenarios_passing"] = sum(1 for r in result["scenarios"].values() if not r["failed"])
    if args.previous:
        result["scenarios_passing_previous"] = sum(1 for r in result["scenarios"].values()
                                                   if not r.get("previous", {}).get("failed", ["?"]))
    result["scenarios_run"] = len(result["scenarios"])
    result["load_avg_1min_end"] = round(os.getloadavg()[0], 2)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
