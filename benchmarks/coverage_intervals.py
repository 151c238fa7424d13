"""Coverage of the headline figures over a matrix of virtual-lab scenarios (issue 30).

Do the summary's figures say only what the data determine, and do their 95 % intervals hold
the truth? Each scenario of ``coverage_scenarios.yaml`` (the 13 of ``robustness_scenarios.yaml``
and 13 more: healthy beams, notches on a node of mode 3, a 5 mm notch, two notches, a sharp soft
zone, double hits; at least two noise seeds per family) is recorded with ``acquire --sim
--config`` and analysed with ``analyze`` as a user runs them, and every route's /summary is
scored against the truth the session keeps in /truth.

The contract read (results.h5 /summary, ``<route>`` camera or accelerometer; a key that is
absent is *not stated*, a NaN is *not determined*): ``<route>_anomaly_detected``,
``<route>_anomaly_position_m`` with ``_ci_m`` ([low, high]), ``<route>_anomaly_compliance_m``
with ``_ci_m``, ``<route>_E_global`` with ``_ci`` (Pa), ``<route>_n_modes``, ``<route>_status``;
per element ``stages/update/<route>/height``, ``height_std``, ``height_resolution_m``.

Scoring (one choice a line; the constants below hold the numbers):

- truth position: the notch's centre (one notch), the centroid of ``E_ref/E(x) - 1`` (a soft
  zone); not scored with two notches (one position cannot be both) nor on a healthy beam;
- truth excess compliance ``C``: ``w ((h / (h - d))^3 - 1)`` per notch, summed over the notches,
  plus ``integral (E_ref / E(x) - 1) dx`` of a soft zone (h, E_ref: the healthy section); 0 on a
  healthy beam (there its error is in m, not relative);
- an interval *holds* the truth when ``low <= truth <= high``; coverage counts the (scenario,
  route, figure) cases with a stated interval (a figure without one is listed, not counted);
- half-width: of the position as a fraction of L, of E and of C relative to the truth (C held
  only for notches of >= 35 % height loss and >= 10 mm width);
- accuracy (notched scenarios, trusted routes): position within 1 % of L, C within 15 %; E within
  1 % and the updated model's frequencies within 0.1 % of the identified ones on every trusted
  route;
- detection: a notch of >= 35 % height loss and >= 5 mm width must be detected; any detection on
  a healthy beam is a false alarm; a soft zone or a shallower notch is reported, not held;
- a route is trusted when its ``_status`` is absent or starts with "ok"; an untrusted route must
  state no headline (NaN), nor may a route whose update diverged or hit its cap, nor one that
  rests on a double hit flagged by the trigger (issue 30, item 6); ``analyze`` must exit 3 exactly
  when no route is trusted;
- modes: where the record resolves 4 or more elastic modes (the truth's below 0.9 of the camera's
  Nyquist frequency and the lab's ``max_frequency``), 4 or more must be used;
- height band: ``height +- 2 height_std`` against the true height averaged over each element's
  resolution length (a window of ``height_resolution_m`` centred on the element, clipped to the
  beam; no shorter than the element), held at >= 90 % of the elements; beside it the same band
  against the true height at the element's centre (what the summary's band claimed before);
- resolution length: the median of ``height_resolution_m``, no longer than half the bending
  wavelength of the highest mode used, ``L / (n_modes + 0.5)`` (111 mm for four modes), else
  the band holds because it says little.

Prints a markdown table per route to stdout (per scenario: the figures, their errors, whether
the interval holds the truth, the criteria failed) and one JSON line at the end: coverage per
route and figure, detection and false-alarm rates, the default lab's height-band coverage, the
worst errors, seconds per scenario, the load average and the machine's cpus. The comparison run
beside the camera is the accelerometer route on the same recordings (its coverage, and the ratio
of the camera's to it), and for the height band the pointwise claim on the same band.

    python benchmarks/coverage_intervals.py                       # the whole matrix (26 scenarios)
    python benchmarks/coverage_intervals.py --fast                # the acceptance subset make test runs
    python benchmarks/coverage_intervals.py --only healthy --keep out/ --jobs 2
    python benchmarks/coverage_intervals.py --check               # validate the overlays only, run nothing
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import h5py
import numpy as np

if __name__ == "coverage":
    # Named coverage.py, this file would be what `import coverage` (numba does it, for the coverage.py
    # package's support) finds first from a script of benchmarks/: refuse, so that numba loads.
    raise ImportError("this is the coverage benchmark (benchmarks/coverage_intervals.py), not the coverage.py package")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # the helpers beside this script, also when a test loads it by its path
try:
    from _scenarios import (check_scenarios, element_edges, element_lengths, lab_of,  # noqa: E402, F401
                            mode_curvature_nodes, read_scenarios, record_and_analyse, select, true_compliance,
                            truth_notches, window_average)
finally:
    sys.path.remove(str(HERE))

SCENARIOS = HERE / "coverage_scenarios.yaml"
ROUTES = ("camera", "accelerometer")
FIGURES = ("position", "compliance", "E")

# Done when (issue 30), camera route.
POSITION_TOL = 0.01            # fraction of L
COMPLIANCE_TOL = 0.15          # relative
E_TOL = 0.01                   # relative
FREQUENCY_TOL = 0.001          # updated model against the identified frequencies
POSITION_HALF_TOL = 0.02       # interval half-width, fraction of L
COMPLIANCE_HALF_TOL = 0.35     # relative, for notches of >= DETECT_LOSS and >= COMPLIANCE_CLASS_WIDTH
E_HALF_TOL = 0.01              # relative
COVERAGE_TARGET = 0.90         # of (scenario, figure) cases
HEIGHT_COVERAGE_TARGET = 0.90  # of the elements
HEIGHT_BAND_SIGMAS = 2.0
DETECT_LOSS = 0.35             # height loss (depth / height) a notch must be detected from...
DETECT_WIDTH = 0.005           # ... at this width (m) or wider
COMPLIANCE_CLASS_WIDTH = 0.010
MIN_MODES = 4
NYQUIST_MARGIN = 0.9           # the camera resolves modes below this fraction of its Nyquist frequency
NEAR_NOTCH_M = 0.02            # the band's coverage near an anomaly: elements within this of a notch
_EPS = 1e-9


# -- the scenarios -------------------------------------------------------------------------------
def load_scenarios(path: Path = SCENARIOS) -> list[dict]:
    """The coverage matrix: each scenario with its ``family`` and tags (``acceptance`` for --fast).

    Parameters
    ----------
    path : Path
        The scenario file (default ``coverage_scenarios.yaml``).

    Returns
    -------
    list of dict
        Scenario mappings (name, tags, family, lab, analysis, node_of_mode).
    """
    import yaml

    data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    families = data.get("families") or {}
    acceptance = set(data.get("acceptance") or [])
    scenarios = []
    for s in read_scenarios(path):
        s = dict(s)
        s.setdefault("family", families.get(s["name"], s["name"]))
        tags = list(s.get("tags", []))
        if s["name"] in acceptance:
            tags.append("acceptance")
        s["tags"] = tags
        scenarios.append(s)
    unknown = acceptance - {s["name"] for s in scenarios}
    if unknown:
        raise ValueError(f"{path}: acceptance names unknown scenarios {sorted(unknown)}")
    return scenarios


# -- the truth -----------------------------------------------------------------------------------
def truth_figures(length: float, height: float, E: float, notches: Sequence[Mapping[str, float]],
                  element_centres: np.ndarray, element_E: np.ndarray | None = None) -> dict[str, Any]:
    """What a scenario's headline figures should say.

    Parameters
    ----------
    length, height : float
        The beam's length and healthy height, m.
    E : float
        The healthy modulus (the reference), Pa.
    notches : sequence of mapping
        The true notches (``position``, ``width``, ``depth``, m).
    element_centres : ndarray, shape (n,)
        The true beam's element centres, m.
    element_E : ndarray, shape (n,), optional
        The true per-element modulus (a soft zone), Pa; uniform `E` without it.

    Returns
    -------
    dict
        ``anomaly`` (bool), ``position`` (m, or None where it is not scored), ``compliance``
        (m), ``must_detect`` (a notch of >= `DETECT_LOSS` height loss and >= `DETECT_WIDTH`),
        ``compliance_class`` (every notch >= `DETECT_LOSS` and >= `COMPLIANCE_CLASS_WIDTH`: the
        C half-width is held), ``kind`` (healthy, notch, notches, soft_zone) and the inputs.
    """
    x = np.asarray(element_centres, float)
    soft = np.zeros_like(x)
    if element_E is not None:
        soft = E / np.asarray(element_E, float) - 1.0
        soft[np.abs(soft) < 1e-9] = 0.0
    soft_c = float(np.sum(soft * element_lengths(x))) if x.size else 0.0
    compliance = true_compliance(notches, height) + soft_c
    if notches and soft_c == 0.0:
        kind = "notch" if len(notches) == 1 else "notches"
    elif soft_c and not notches:
        kind = "soft_zone"
    elif not notches:
        kind = "healthy"
    else:
        kind = "mixed"
    position: float | None = None
    if kind == "notch":
        position = float(notches[0]["position"])
    elif kind == "soft_zone":
        position = float(np.sum(x * soft * element_lengths(x)) / soft_c)
    big = [n for n in notches if float(n["depth"]) / height >= DETECT_LOSS - _EPS]
    return {
        "kind": kind, "anomaly": kind != "healthy", "position": position, "compliance": compliance,
        "E": float(E), "length": float(length), "height": float(height),
        "notches": [{k: float(n[k]) for k in ("position", "width", "depth")} for n in notches],
        "must_detect": any(float(n["width"]) >= DETECT_WIDTH - _EPS for n in big),
        "compliance_class": bool(notches) and len(big) == len(notches)
        and all(float(n["width"]) >= COMPLIANCE_CLASS_WIDTH - _EPS for n in notches),
    }


def read_truth(session: Path) -> dict[str, Any]:
    """The truth of a recorded scenario (:func:`truth_figures`, plus what the record resolves).

    Parameters
    ----------
    session : Path
        A session recorded on the virtual lab (with /truth).

    Returns
    -------
    dict
        :func:`truth_figures`'s mapping plus ``element_centres`` / ``element_height`` (the true
        beam's, m), ``modes_resolved`` (elastic modes below `NYQUIST_MARGIN` of the camera's
        Nyquist frequency and the lab's ``max_frequency``), ``frequencies_hz`` and
        ``double_hit`` (the trigger flagged one).
    """
    with h5py.File(session, "r") as s:
        truth = s["truth"]
        beam = truth["beam"].attrs
        x = truth["element_centres"][()]
        out = truth_figures(float(beam["length"]), float(beam["height"]), float(truth.attrs["E_global"]),
                            truth_notches(truth), x, truth["element_E"][()] if "element_E" in truth else None)
        out["element_centres"] = x
        out["element_height"] = truth["element_height"][()]
        freqs = np.asarray(truth["frequencies_hz"][()], float)
        limit = float(truth.attrs.get("max_frequency", np.inf))
        if "camera" in s and "fps" in s["camera"].attrs:
            limit = min(limit, NYQUIST_MARGIN * float(s["camera"].attrs["fps"]) / 2)
        out["frequencies_hz"] = freqs
        out["modes_resolved"] = int(np.sum(freqs < limit))
        out["double_hit"] = bool("trigger" in s and s["trigger"].attrs.get("double_hit", False))
    return out


# -- what a route states -------------------------------------------------------------------------
def _lookup(summary: Mapping[str, Any], route: str, key: str) -> Any:
    """``summary[f"{route}_{key}"]`` (also spelt with the plural ``accelerometers``), None when absent."""
    for prefix in (route, route + "s"):
        if f"{prefix}_{key}" in summary:
            return summary[f"{prefix}_{key}"]
    return None


def _number(value: Any) -> float | None:
    """A stated scalar as a float (NaN kept: not determined), None when absent or not a number."""
    if value is None:
        return None
    try:
        return float(np.asarray(value, float).reshape(-1)[0]) if np.size(value) >= 1 else None
    except (TypeError, ValueError):
        return None


def _interval(value: Any) -> tuple[float, float] | None:
    """A stated [low, high] as two floats, None when absent or not two numbers."""
    if value is None:
        return None
    try:
        pair = np.asarray(value, float).reshape(-1)
    except (TypeError, ValueError):
        return None
    return (float(pair[0]), float(pair[1])) if pair.size == 2 else None


def _text(value: Any) -> str | None:
    if value is None:
        return None
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return str(value)


def stated(summary: Mapping[str, Any], route: str) -> dict[str, Any]:
    """What one route's /summary states (None: not stated; NaN: stated as not determined).

    Parameters
    ----------
    summary : mapping
        A results file's /summary (:func:`fullfield.read_summary`).
    route : str
        ``camera`` or ``accelerometer``.

    Returns
    -------
    dict
        ``detected`` (bool or None), ``position`` / ``compliance`` / ``E`` (float or None) with
        ``position_ci`` / ``compliance_ci`` / ``E_ci`` ((low, high) or None), ``n_modes``,
        ``status``, ``stop_reason``, ``frequency_error`` (the largest |model / measured - 1| of
        ``_model_frequency_errors``) and ``iterations``.
    """
    detected = _lookup(summary, route, "anomaly_detected")
    n_modes = _number(_lookup(summary, route, "n_modes"))
    freq = _lookup(summary, route, "model_frequency_errors")
    freq_arr = np.abs(np.asarray(freq, float).reshape(-1)) if freq is not None else np.array([])
    iterations = _number(_lookup(summary, route, "iterations"))
    return {
        "detected": None if detected is None else bool(np.asarray(detected).reshape(-1)[0]),
        "position": _number(_lookup(summary, route, "anomaly_position_m")),
        "position_ci": _interval(_lookup(summary, route, "anomaly_position_ci_m")),
        "compliance": _number(_lookup(summary, route, "anomaly_compliance_m")),
        "compliance_ci": _interval(_lookup(summary, route, "anomaly_compliance_ci_m")),
        "E": _number(_lookup(summary, route, "E_global")),
        "E_ci": _interval(_lookup(summary, route, "E_global_ci")),
        "n_modes": None if n_modes is None or not math.isfinite(n_modes) else int(n_modes),
        "status": _text(_lookup(summary, route, "status")),
        "stop_reason": _text(_lookup(summary, route, "stop_reason")),
        "frequency_error": float(np.max(freq_arr)) if freq_arr.size else None,
        "iterations": None if iterations is None or not math.isfinite(iterations) else int(iterations),
    }


def read_update(results: h5py.File, route: str) -> dict[str, np.ndarray] | None:
    """One route's per-element update (``stages/update/<route>/``): what the height band needs.

    Parameters
    ----------
    results : h5py.File
        An open ``results.h5``.
    route : str
        ``camera`` or ``accelerometer``.

    Returns
    -------
    dict or None
        ``element_centres``, ``height``, ``height_std``, ``height_resolution_m`` (each present
        only where stored); None without the route's group.
    """
    for name in (route, route + "s"):
        path = f"stages/update/{name}"
        if path in results and isinstance(results[path], h5py.Group):
            group = results[path]
            return {k: np.asarray(group[k][()], float) for k in
                    ("element_centres", "height", "height_std", "height_resolution_m") if k in group}
    return None


# -- scoring -------------------------------------------------------------------------------------
def resolved_span(length: float, n_modes: int) -> float:
    """The finest span `n_modes` free-free bending modes describe: half the highest one's wavelength.

    Parameters
    ----------
    length : float
        The beam's length, m.
    n_modes : int
        Elastic modes used (>= 1).

    Returns
    -------
    float
        ``length / (n_modes + 0.5)``, m (mode n's wavenumber is about ``(n + 0.5) pi / L``):
        111 mm for four modes on the 500 mm beam; a resolution length longer than this says
        less than the modes resolve.
    """
    return float(length) / (int(n_modes) + 0.5)


def trusted(status: str | None) -> bool:
    """Whether a route's ``_status`` lets its headline stand (absent: not stated, taken as trusted).

    Parameters
    ----------
    status : str or None
        The route's ``_status``.

    Returns
    -------
    bool
    """
    return status is None or status.strip().lower().startswith("ok")


def diverged(stop_reason: str | None) -> bool:
    """Whether an update's stop reason says it diverged or hit its iteration cap.

    Parameters
    ----------
    stop_reason : str or None
        The route's ``_stop_reason``.

    Returns
    -------
    bool
    """
    text = (stop_reason or "").lower()
    return any(word in text for word in ("rose", "diverg", "reached max_iterations", "iteration cap"))


def score_interval(value: float | None, interval: tuple[float, float] | None, truth: float,
                   scale: float | None) -> dict[str, Any]:
    """One figure against its truth: the error, whether the interval holds it, its half-width.

    Parameters
    ----------
    value : float or None
        The stated figure (None: not stated; NaN: not determined).
    interval : (float, float) or None
        Its stated 95 % interval.
    truth : float
        The true value.
    scale : float or None
        The error and half-width are divided by it (L for the position, the truth for C and E);
        None: absolute (a healthy beam's C, whose truth is 0).

    Returns
    -------
    dict
        ``state`` ("not stated", "not determined", "stated"); with a value ``error``; with an
        interval ``covered`` (bool; False also for a non-finite or reversed one) and
        ``half_width`` (same scale), else ``covered`` None.
    """
    if value is None:
        return {"state": "not stated", "covered": None}
    if not math.isfinite(value):
        return {"state": "not determined", "covered": None}
    div = scale if scale else 1.0
    out: dict[str, Any] = {"state": "stated", "value": value, "error": abs(value - truth) / div, "covered": None}
    if interval is not None:
        low, high = interval
        ok = math.isfinite(low) and math.isfinite(high) and low <= high
        out["interval"] = [low, high]
        out["covered"] = bool(ok and low <= truth <= high)
        out["half_width"] = (high - low) / 2 / div if ok else math.inf
    return out


def height_band(update: Mapping[str, np.ndarray] | None, truth: Mapping[str, Any]) -> dict[str, Any]:
    """How often the height band holds the resolution-averaged true height.

    Parameters
    ----------
    update : mapping or None
        :func:`read_update`'s arrays (``element_centres``, ``height``, ``height_std``,
        ``height_resolution_m``: one length per element, or one for all).
    truth : mapping
        :func:`read_truth`'s (``element_centres``, ``element_height``, ``length``, ``notches``).

    Returns
    -------
    dict
        ``state`` ("not stated" without a height and its std, else "stated"); ``coverage``
        (share of elements where ``|height - averaged truth| <= 2 height_std``),
        ``coverage_near`` (the elements within `NEAR_NOTCH_M` of a notch; None without one),
        ``coverage_pointwise`` (the same band against the true height at the element's centre),
        ``resolution_m`` (median resolution length; None when not stated) and
        ``resolution_stated``.
    """
    if not update or "height" not in update or "height_std" not in update or "element_centres" not in update:
        return {"state": "not stated"}
    x = np.asarray(update["element_centres"], float)
    h = np.asarray(update["height"], float)
    std = np.asarray(update["height_std"], float)
    own = element_lengths(x)
    stated_res = "height_resolution_m" in update and np.size(update["height_resolution_m"]) in (1, x.size)
    res = (np.broadcast_to(np.asarray(update["height_resolution_m"], float).reshape(-1), x.shape).copy()
           if stated_res else own.copy())
    res = np.where(np.isfinite(res) & (res > own), res, own)
    true_x = np.asarray(truth["element_centres"], float)
    true_h = np.asarray(truth["element_height"], float)
    averaged = window_average(true_x, true_h, x, res, float(truth["length"]))
    band = HEIGHT_BAND_SIGMAS * np.where(np.isfinite(std), std, 0.0)
    inside = np.abs(h - averaged) <= band
    pointwise = np.abs(h - np.interp(x, true_x, true_h)) <= band
    near = np.zeros(x.size, bool)
    for n in truth.get("notches", []):
        near |= np.abs(x - n["position"]) <= NEAR_NOTCH_M
    return {"state": "stated", "coverage": float(np.mean(inside)),
            "coverage_near": float(np.mean(inside[near])) if near.any() else None,
            "coverage_pointwise": float(np.mean(pointwise)),
            "resolution_m": float(np.median(res)) if stated_res else None, "resolution_stated": bool(stated_res)}


def score_route(truth: Mapping[str, Any], said: Mapping[str, Any],
                update: Mapping[str, np.ndarray] | None = None) -> dict[str, Any]:
    """One route of one scenario against the truth: every figure and the criteria it fails.

    Parameters
    ----------
    truth : mapping
        :func:`read_truth`'s (or :func:`truth_figures`', with ``modes_resolved`` and
        ``double_hit`` when known).
    said : mapping
        :func:`stated`'s.
    update : mapping, optional
        :func:`read_update`'s (for the height band).

    Returns
    -------
    dict
        ``trusted``, ``diverged``, ``status``, ``detected``, one :func:`score_interval` result
        per figure in `FIGURES` (the position only where the truth has one), ``n_modes``,
        ``modes_resolved``, ``frequency_error``, ``height`` (:func:`height_band`) and
        ``failed`` (the names of the criteria missed).
    """
    ok = trusted(said.get("status"))
    out: dict[str, Any] = {"trusted": ok, "diverged": diverged(said.get("stop_reason")),
                           "status": said.get("status"), "detected": said.get("detected"),
                           "n_modes": said.get("n_modes"), "modes_resolved": truth.get("modes_resolved"),
                           "frequency_error": said.get("frequency_error")}
    length = float(truth["length"])
    if truth.get("position") is not None:
        out["position"] = score_interval(said.get("position"), said.get("position_ci"), float(truth["position"]),
                                         length)
    compliance_scale = float(truth["compliance"]) if truth["compliance"] > 0 else None
    out["compliance"] = score_interval(said.get("compliance"), said.get("compliance_ci"), float(truth["compliance"]),
                                       compliance_scale)
    out["E"] = score_interval(said.get("E"), said.get("E_ci"), float(truth["E"]), float(truth["E"]))
    out["height"] = height_band(update, truth)
    failed: list[str] = []
    headline = [said.get(k) for k in ("position", "compliance", "E")]
    states_headline = any(v is not None and math.isfinite(v) for v in headline)
    if not ok or out["diverged"] or truth.get("double_hit"):
        if states_headline:
            failed.append("untrusted_route_states_headline" if not ok else
                          "diverged_route_states_headline" if out["diverged"] else "double_hit_route_states_headline")
        if ok:
            failed.append("status_hides_divergence" if out["diverged"] else "status_hides_double_hit")
    if ok:
        notched = truth["kind"] in ("notch", "notches")
        if notched and out.get("position", {}).get("error", 0.0) > POSITION_TOL:
            failed.append("position")
        if notched and out["compliance"].get("error", 0.0) > COMPLIANCE_TOL:
            failed.append("compliance")
        if out["E"].get("error", 0.0) > E_TOL:
            failed.append("E")
        if (out["frequency_error"] or 0.0) > FREQUENCY_TOL:
            failed.append("frequencies")
        for name in FIGURES:
            if out.get(name, {}).get("covered") is False:
                failed.append(f"{name}_interval_misses")
        if out.get("position", {}).get("half_width", 0.0) > POSITION_HALF_TOL:
            failed.append("position_interval_wide")
        if out["E"].get("half_width", 0.0) > E_HALF_TOL:
            failed.append("E_interval_wide")
        if truth.get("compliance_class") and out["compliance"].get("half_width", 0.0) > COMPLIANCE_HALF_TOL:
            failed.append("compliance_interval_wide")
        if truth.get("must_detect") and said.get("detected") is False:
            failed.append("missed")
        if not truth["anomaly"] and said.get("detected") is True:
            failed.append("false_alarm")
        resolved = truth.get("modes_resolved")
        if resolved is not None and resolved >= MIN_MODES and said.get("n_modes") is not None \
                and said["n_modes"] < MIN_MODES:
            failed.append("modes")
        if out["height"].get("state") == "stated" and out["height"]["coverage"] < HEIGHT_COVERAGE_TARGET:
            failed.append("height_band")
        modes = said.get("n_modes") or truth.get("modes_resolved")
        if modes and (out["height"].get("resolution_m") or 0.0) > resolved_span(length, modes):
            failed.append("resolution_too_long")
    out["failed"] = failed
    return out


def score_scenario(truth: Mapping[str, Any], summary: Mapping[str, Any] | None,
                   updates: Mapping[str, Mapping[str, np.ndarray] | None] | None = None,
                   returncode: int | None = 0) -> dict[str, Any]:
    """Every route of one scenario, and whether ``analyze``'s exit status says what the routes do.

    Parameters
    ----------
    truth : mapping
        :func:`read_truth`'s.
    summary : mapping or None
        The /summary (None: analyze wrote no results).
    updates : mapping, optional
        Route -> :func:`read_update`'s arrays.
    returncode : int or None
        analyze's exit status.

    Returns
    -------
    dict
        Route -> :func:`score_route`'s result (routes the summary does not name are left out),
        ``returncode``, and ``failed``: ``exit_3_with_a_trusted_route`` or
        ``exit_0_with_no_trusted_route`` where the exit status disagrees with the routes, and
        ``no_trusted_route_on_good_data`` for exit 3 on a recording not flagged as bad.
    """
    out: dict[str, Any] = {"returncode": returncode, "failed": []}
    routes = {}
    if summary is not None:
        for route in ROUTES:
            said = stated(summary, route)
            if all(said[k] is None for k in ("E", "position", "compliance", "status", "detected")):
                continue
            routes[route] = score_route(truth, said, (updates or {}).get(route))
    out.update(routes)
    any_trusted = any(r["trusted"] for r in routes.values())
    statuses_stated = any(r["status"] is not None for r in routes.values())
    if returncode == 3 and any_trusted:
        out["failed"].append("exit_3_with_a_trusted_route")
    if returncode == 0 and routes and statuses_stated and not any_trusted:
        out["failed"].append("exit_0_with_no_trusted_route")
    if returncode == 3 and not truth.get("double_hit"):
        out["failed"].append("no_trusted_route_on_good_data")
    return out


# -- over the matrix -----------------------------------------------------------------------------
def aggregate(results: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The matrix's figures per route: coverage, detection and false alarms, worst errors.

    Parameters
    ----------
    results : mapping
        Scenario name -> its result (``truth``: :func:`read_truth`'s summary fields; routes as
        :func:`score_scenario` gives them; ``error`` where it did not run).

    Returns
    -------
    dict
        Per route: ``coverage`` (share of (scenario, figure) cases with a stated interval that
        holds the truth) and per figure, ``intervals`` (how many were stated), ``not_stated``
        and ``not_determined`` counts, ``detection_rate`` (notches that must be detected, on
        trusted routes that state it), ``false_alarm_rate`` (healthy beams), ``height_coverage_median``,
        the worst errors over the notched scenarios, ``scenarios_failing`` and ``untrusted`` (routes
        whose status withheld the headline; their figures are not counted).
    """
    out: dict[str, Any] = {}
    for route in ROUTES:
        covered = total = 0
        per_figure: dict[str, list[int]] = {f: [0, 0] for f in FIGURES}
        not_stated = {f: 0 for f in FIGURES}
        not_determined = {f: 0 for f in FIGURES}
        no_interval = {f: 0 for f in FIGURES}
        hits = misses = alarms = healthy = 0
        worst: dict[str, float | None] = {"position": None, "compliance": None, "E": None, "frequency": None}
        heights, failing, untrusted = [], 0, 0
        for r in results.values():
            s = r.get(route)
            if not s:
                continue
            truth = r["truth"]
            failing += bool(s["failed"])
            if not s["trusted"]:
                untrusted += 1
                continue
            for f in FIGURES:
                fig = s.get(f)
                if fig is None:
                    continue
                if fig["state"] == "not stated":
                    not_stated[f] += 1
                elif fig["state"] == "not determined":
                    not_determined[f] += 1
                elif fig["covered"] is None:
                    no_interval[f] += 1
                else:
                    per_figure[f][1] += 1
                    per_figure[f][0] += int(fig["covered"])
                    total += 1
                    covered += int(fig["covered"])
                notched = truth["kind"] in ("notch", "notches")
                if fig["state"] == "stated" and (notched or f == "E"):
                    worst[f] = max(worst[f] or 0.0, fig["error"])
            if s.get("frequency_error") is not None:
                worst["frequency"] = max(worst["frequency"] or 0.0, s["frequency_error"])
            if truth.get("must_detect") and s["detected"] is not None:
                hits += int(s["detected"])
                misses += int(not s["detected"])
            if not truth["anomaly"] and s["detected"] is not None:
                healthy += 1
                alarms += int(s["detected"])
            if s["height"].get("state") == "stated":
                heights.append(s["height"]["coverage"])
        out[route] = {
            "coverage": round(covered / total, 3) if total else None, "intervals": total,
            "coverage_by_figure": {f: (round(c / n, 3) if n else None) for f, (c, n) in per_figure.items()},
            "not_stated": not_stated, "not_determined": not_determined, "no_interval": no_interval,
            "detection_rate": round(hits / (hits + misses), 3) if hits + misses else None,
            "detections_held": hits + misses,
            "false_alarm_rate": round(alarms / healthy, 3) if healthy else None, "healthy_stated": healthy,
            "height_coverage_median": round(float(np.median(heights)), 3) if heights else None,
            "worst_error": {k: (round(v, 5) if v is not None else None) for k, v in worst.items()},
            "scenarios_failing": failing, "untrusted": untrusted,
        }
    return out


def run_one(scenario: Mapping[str, Any], root: Path, keep: bool) -> dict[str, Any]:
    """Record, analyse and score one scenario in ``root/<name>`` (removed after unless `keep`).

    Parameters
    ----------
    scenario : mapping
        The scenario.
    root : Path
        The folder its own folder goes into.
    keep : bool
        Keep the session and results.

    Returns
    -------
    dict
        :func:`score_scenario`'s result with ``truth`` (its scalar figures), ``family``,
        ``acquire_s``, ``analyze_s``; ``error`` where acquire or analyze failed without results.
    """
    from fullfield import read_summary

    folder = root / scenario["name"]
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    try:
        rec = record_and_analyse(folder, dict(scenario))
        out: dict[str, Any] = {"family": scenario.get("family"), "acquire_s": rec.acquire_s,
                               "analyze_s": rec.analyze_s}
        if rec.session is None:
            out.update({"error": rec.error, "failed": ["error"]})
            return out
        truth = read_truth(rec.session)
        summary, updates = None, {}
        if rec.results is not None:
            summary = read_summary(rec.results)
            with h5py.File(rec.results, "r") as r:
                updates = {route: read_update(r, route) for route in ROUTES}
        scored = score_scenario(truth, summary, updates, rec.returncode)
        out.update(scored)
        out["truth"] = {k: v for k, v in truth.items() if not isinstance(v, np.ndarray)}
        if rec.error:
            out["error"] = rec.error
            if summary is None and rec.returncode != 3:
                out["failed"] = [*out["failed"], "error"]
        return out
    finally:
        if not keep:
            shutil.rmtree(folder, ignore_errors=True)


# -- the table -----------------------------------------------------------------------------------
def _fig(cell: Mapping[str, Any] | None, unit: float, digits: int, error_unit: str) -> str:
    if cell is None:
        return "n/a"
    if cell["state"] != "stated":
        return cell["state"]
    text = f"{cell['value'] * unit:.{digits}f}"
    if "interval" in cell:
        low, high = cell["interval"]
        text += f" [{low * unit:.{digits}f}, {high * unit:.{digits}f}]"
    scale = 100.0 if error_unit != "mm" else 1e3
    text += f"; err {cell['error'] * scale:.2f} {error_unit}"
    text += {True: "; holds", False: "; MISSES", None: "; no interval"}[cell["covered"]]
    return text


def _truth_cell(truth: Mapping[str, Any]) -> str:
    kind = truth["kind"]
    if kind == "healthy":
        return "healthy"
    c = f"C {truth['compliance'] * 1e3:.1f} mm"
    if kind == "soft_zone":
        return f"soft zone at {truth['position'] * 1e3:.0f} mm, {c}"
    parts = [f"{n['width'] * 1e3:.0f}x{n['depth'] * 1e3:.2g} mm at {n['position'] * 1e3:.0f}" for n in truth["notches"]]
    return f"{' + '.join(parts)}, {c}"


def markdown(results: Mapping[str, Mapping[str, Any]], route: str) -> str:
    """One route's table: a row per scenario.

    Parameters
    ----------
    results : mapping
        Scenario name -> :func:`run_one`'s result.
    route : str
        ``camera`` or ``accelerometer``.

    Returns
    -------
    str
        A markdown table (position in mm with its error in % of L, C in mm with its error in %
        (in mm on a healthy beam), E in GPa with its error in %, the interval and whether it
        holds the truth).
    """
    head = ("| scenario | truth | status | detected | position [mm] | compliance [mm] | E [GPa] | modes (resolved) "
            "| model f err [%] | height band holds (near notch; pointwise) | resolution [mm] | exit | fails |")
    lines = [f"**{route}**", "", head, "|" + "---|" * (head.count("|") - 1)]
    for name, r in results.items():
        if "truth" not in r:
            lines.append(f"| {name} | | | | | | | | | | | | error: {r.get('error')} |")
            continue
        s = r.get(route)
        fails = [*(s["failed"] if s else ["route absent"]), *r["failed"]]
        if s is None:
            lines.append(f"| {name} | {_truth_cell(r['truth'])} | | | | | | | | | | {r['returncode']} | "
                         f"{', '.join(fails)}{'; ' + r['error'] if r.get('error') else ''} |")
            continue
        compliance_unit = "%" if r["truth"]["compliance"] > 0 else "mm"
        h = s["height"]
        if h.get("state") == "stated":
            near = f"{h['coverage_near'] * 100:.0f} %" if h.get("coverage_near") is not None else "-"
            band = f"{h['coverage'] * 100:.0f} % ({near}; {h['coverage_pointwise'] * 100:.0f} %)"
            res = f"{h['resolution_m'] * 1e3:.1f}" if h.get("resolution_m") is not None else "not stated"
        else:
            band, res = "not stated", "not stated"
        status = s["status"] if s["status"] is not None else "not stated"
        detected = {True: "yes", False: "no", None: "not stated"}[s["detected"]]
        modes = f"{s['n_modes'] if s['n_modes'] is not None else 'not stated'} ({s['modes_resolved']})"
        freq = f"{s['frequency_error'] * 100:.3f}" if s["frequency_error"] is not None else "not stated"
        lines.append(
            f"| {name} | {_truth_cell(r['truth'])} | {status} | {detected} | {_fig(s.get('position'), 1e3, 1, '% L')} "
            f"| {_fig(s['compliance'], 1e3, 2, compliance_unit)} | {_fig(s['E'], 1e-9, 1, '%')} | {modes} | {freq} "
            f"| {band} | {res} | {r['returncode']} | {', '.join(fails) or 'none'} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    """Run the matrix (or a part of it) and print the tables and the JSON line.

    Parameters
    ----------
    argv : sequence of str, optional
        The command line (default: ``sys.argv[1:]``).
    """
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--only", help="comma-separated scenario names or tags (default: all)")
    parser.add_argument("--fast", action="store_true",
                        help="the acceptance subset make test runs: a notched beam, a healthy one, the node case, "
                             "the double hit")
    parser.add_argument("--keep", help="keep each scenario's session and results in this folder")
    parser.add_argument("--jobs", type=int, default=1, help="scenarios run at once (default 1)")
    parser.add_argument("--check", action="store_true", help="validate the scenarios' overlays only and exit")
    args = parser.parse_args(argv)
    scenarios = select(load_scenarios(), "acceptance" if args.fast else args.only)
    if args.fast and args.only:
        scenarios = select(scenarios, args.only)
    problems = check_scenarios(scenarios)
    if args.check or problems:
        for line in problems:
            print(line, file=sys.stderr)
        print(json.dumps({"benchmark": "coverage", "scenarios_checked": len(scenarios), "problems": problems}))
        if problems:
            sys.exit(1)
        return
    result: dict[str, Any] = {"benchmark": "coverage", "cpus": os.cpu_count(), "jobs": args.jobs,
                              "load_avg_1min": round(os.getloadavg()[0], 2)}
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="coverage-"))
    start = time.perf_counter()
    runs: dict[str, dict] = {}
    try:
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            futures = {s["name"]: pool.submit(run_one, s, root, bool(args.keep)) for s in scenarios}
            for name, future in futures.items():
                runs[name] = future.result()
                brief = {k: v for k, v in runs[name].items() if k != "truth"}
                print(f"{name}: {json.dumps(brief, default=str)}", file=sys.stderr, flush=True)
    finally:
        if not args.keep:
            shutil.rmtree(root, ignore_errors=True)
    for route in ROUTES:
        print(markdown(runs, route))
        print()
    agg = aggregate({k: v for k, v in runs.items() if "truth" in v})
    cam, acc = agg["camera"], agg["accelerometer"]
    default_band = runs.get("default", {}).get("camera", {}).get("height", {})
    result.update({
        "scenarios_run": len(runs),
        "scenarios_errored": sorted(k for k, v in runs.items() if "truth" not in v),
        "camera": cam, "accelerometer": acc,
        "camera_coverage_meets_target": (cam["coverage"] >= COVERAGE_TARGET) if cam["coverage"] is not None else None,
        "default_height_band": {k: default_band.get(k) for k in ("coverage", "coverage_near", "coverage_pointwise",
                                                                 "resolution_m")} if default_band else None,
        "default_camera_n_modes": runs.get("default", {}).get("camera", {}).get("n_modes"),
        # Beside the camera: the accelerometer route on the same recordings.
        "beside": {
            "what": "the accelerometer route on the same recordings (coverage of its stated intervals); the default "
                    "lab's height band against the element's pointwise true height",
            "coverage_camera_over_accelerometer": (round(cam["coverage"] / acc["coverage"], 3)
                                                   if cam["coverage"] is not None and acc["coverage"] else None),
            "default_height_band_resolution_over_pointwise": (
                round(default_band["coverage"] / default_band["coverage_pointwise"], 3)
                if default_band and default_band.get("coverage_pointwise") else None),
        },
        "seconds_per_scenario": {
            "acquire_median": float(np.median([r["acquire_s"] for r in runs.values()])) if runs else None,
            "analyze_median": float(np.median([r["analyze_s"] for r in runs.values()])) if runs else None,
            "wall_total": round(time.perf_counter() - start, 1),
        },
        "scenarios": {name: {"camera_failed": r.get("camera", {}).get("failed", ["absent"]),
                             "accelerometer_failed": r.get("accelerometer", {}).get("failed", ["absent"]),
                             "scenario_failed": r.get("failed", []), "exit": r.get("returncode")}
                      for name, r in runs.items()},
        "load_avg_1min_end": round(os.getloadavg()[0], 2),
    })
    print(json.dumps(result, default=str))


if __name__ == "__main__":
    main()
