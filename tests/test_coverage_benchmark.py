"""The scoring of ``benchmarks/coverage_intervals.py`` (issue 30) on synthetic summaries, and its scenario matrix.

No recording and no analysis: the benchmark's own functions are run on made-up /summary
mappings (a healthy beam flagged, an interval that misses, a missing key, a NaN, a route that
failed and says so or not, the exit status) and on a height profile whose resolution-averaged
truth is known; the scenario file is checked against what the issue asks of the matrix.
"""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("coverage_benchmark", ROOT / "benchmarks" / "coverage_intervals.py")
cov = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cov)

L, H, E = 0.5, 0.015, 190e9
X = (np.arange(2000) + 0.5) * L / 2000


def _truth(notches=(), element_E=None, **extra):
    truth = cov.truth_figures(L, H, E, list(notches), X, element_E)
    heights = np.full(X.size, H)
    for n in notches:
        heights[np.abs(X - n["position"]) < n["width"] / 2] -= n["depth"]
    truth.update({"element_centres": X, "element_height": heights, "modes_resolved": 4, "double_hit": False})
    truth.update(extra)
    return truth


NOTCH = {"position": 0.25, "width": 0.020, "depth": 0.00525}   # 35 % of the height, 20 mm
C_NOTCH = 0.020 * ((0.015 / (0.015 - 0.00525)) ** 3 - 1)


def _summary(route="camera", **over):
    """A route's summary that gets everything right, with `over` replacing keys (None: drop it)."""
    s = {f"{route}_anomaly_detected": True, f"{route}_anomaly_position_m": 0.251,
         f"{route}_anomaly_position_ci_m": np.array([0.246, 0.256]),
         f"{route}_anomaly_compliance_m": C_NOTCH * 1.05,
         f"{route}_anomaly_compliance_ci_m": np.array([C_NOTCH * 0.9, C_NOTCH * 1.2]),
         f"{route}_E_global": E * 1.002, f"{route}_E_global_ci": np.array([E * 0.996, E * 1.008]),
         f"{route}_n_modes": 4, f"{route}_status": "ok",
         f"{route}_model_frequency_errors": np.array([2e-4, -5e-4, 1e-4, 3e-4]),
         f"{route}_stop_reason": "relative objective decrease 9e-04 < tolerance 0.001", f"{route}_iterations": 20}
    for key, value in over.items():
        if value is None:
            s.pop(f"{route}_{key}")
        else:
            s[f"{route}_{key}"] = value
    return s


def test_the_true_compliance_is_the_notch_formula_and_the_soft_zone_integral():
    truth = _truth([NOTCH])
    assert truth["kind"] == "notch" and truth["position"] == 0.25
    assert truth["compliance"] == pytest.approx(C_NOTCH)
    assert truth["must_detect"] and truth["compliance_class"]
    # Two notches: the sum, no single position; the shallow one keeps the pair out of the C class.
    two = _truth([NOTCH, {"position": 0.4, "width": 0.010, "depth": 0.003}])
    assert two["position"] is None and two["must_detect"] and not two["compliance_class"]
    assert two["compliance"] == pytest.approx(C_NOTCH + 0.010 * ((15 / 12) ** 3 - 1))
    # A soft zone halving E over 20 mm adds 20 mm of compliance, centred on it.
    e = np.where(np.abs(X - 0.3) < 0.01, E / 2, E)
    soft = _truth(element_E=e)
    assert soft["kind"] == "soft_zone" and soft["compliance"] == pytest.approx(0.020, rel=1e-6)
    assert soft["position"] == pytest.approx(0.3, abs=1e-6)
    healthy = _truth()
    assert healthy["kind"] == "healthy" and not healthy["anomaly"] and healthy["compliance"] == 0.0


def test_a_right_answer_passes_every_criterion():
    truth = _truth([NOTCH])
    scored = cov.score_scenario(truth, _summary())
    camera = scored["camera"]
    assert camera["failed"] == [], camera
    assert camera["position"]["covered"] and camera["position"]["error"] == pytest.approx(0.001 / L)
    assert camera["position"]["half_width"] == pytest.approx(0.005 / L)
    assert camera["compliance"]["covered"] and camera["E"]["covered"]
    assert "accelerometer" not in scored, "a route the summary does not name is left out"


def test_a_healthy_beam_flagged_is_a_false_alarm():
    truth = _truth()
    summary = _summary(anomaly_compliance_ci_m=np.array([0.001, 0.004]), anomaly_compliance_m=0.002)
    camera = cov.score_scenario(truth, summary)["camera"]
    assert "false_alarm" in camera["failed"]
    assert "position" not in camera, "no position is scored on a healthy beam"
    # The compliance truth is 0: its error is in m, and an interval above 0 misses it.
    assert camera["compliance"]["error"] == pytest.approx(0.002)
    assert camera["compliance"]["covered"] is False and "compliance_interval_misses" in camera["failed"]
    agg = cov.aggregate({"healthy": {"truth": truth, "camera": camera}})["camera"]
    assert agg["false_alarm_rate"] == 1.0 and agg["healthy_stated"] == 1


def test_an_interval_that_misses_the_truth_is_counted():
    truth = _truth([NOTCH])
    summary = _summary(anomaly_position_ci_m=np.array([0.2600, 0.2700]), anomaly_position_m=0.265)
    camera = cov.score_scenario(truth, summary)["camera"]
    assert camera["position"]["covered"] is False
    assert {"position", "position_interval_misses"} <= set(camera["failed"])
    agg = cov.aggregate({"a": {"truth": truth, "camera": camera}})["camera"]
    assert agg["coverage"] == pytest.approx(2 / 3, abs=1e-3) and agg["coverage_by_figure"]["position"] == 0.0
    # A reversed or non-finite interval holds nothing.
    assert cov.score_interval(0.25, (0.26, 0.24), 0.25, L)["covered"] is False
    assert cov.score_interval(0.25, (math.nan, 0.3), 0.25, L)["covered"] is False


def test_a_missing_key_is_not_stated_and_a_nan_is_not_determined():
    truth = _truth([NOTCH])
    summary = _summary(anomaly_detected=None, anomaly_position_ci_m=None, E_global_ci=None, n_modes=None,
                       status=None, anomaly_compliance_m=math.nan)
    camera = cov.score_scenario(truth, summary)["camera"]
    assert camera["detected"] is None and camera["status"] is None and camera["trusted"]
    assert camera["position"]["state"] == "stated" and camera["position"]["covered"] is None
    assert camera["compliance"]["state"] == "not determined"
    assert camera["E"]["covered"] is None
    assert camera["failed"] == [], camera
    agg = cov.aggregate({"a": {"truth": truth, "camera": camera}})["camera"]
    assert agg["coverage"] is None and agg["intervals"] == 0
    assert agg["not_determined"]["compliance"] == 1 and agg["no_interval"]["position"] == 1
    assert agg["detection_rate"] is None
    # A summary with none of the contract's keys (today's): still scored, nothing crashes.
    old = {"camera_E_global": E, "camera_anomaly_position_m": 0.25, "camera_stop_reason": "converged"}
    camera = cov.score_scenario(truth, old)["camera"]
    assert camera["position"]["covered"] is None and camera["height"] == {"state": "not stated"}
    table = cov.markdown({"a": {"truth": truth, "returncode": 0, "failed": [], "camera": camera}}, "camera")
    assert "not stated" in table and "| a |" in table


def test_a_missed_notch_and_too_few_modes_are_failures():
    truth = _truth([NOTCH])
    camera = cov.score_scenario(truth, _summary(anomaly_detected=False, n_modes=3))["camera"]
    assert {"missed", "modes"} <= set(camera["failed"])
    agg = cov.aggregate({"a": {"truth": truth, "camera": camera}})["camera"]
    assert agg["detection_rate"] == 0.0
    # Where the record resolves only three modes, three are enough.
    camera = cov.score_scenario(_truth([NOTCH], modes_resolved=3), _summary(n_modes=3))["camera"]
    assert "modes" not in camera["failed"]


def test_a_failed_route_must_say_so_and_state_no_headline():
    truth = _truth([NOTCH], double_hit=True)
    # Diverged, trusted, with a headline: both faults.
    diverged = _summary(stop_reason="objective rose by 2.11e+04")
    camera = cov.score_scenario(truth, diverged)["camera"]
    assert {"diverged_route_states_headline", "status_hides_divergence"} <= set(camera["failed"])
    # The route says why and gives NaN: right, and its figures are not held to the truth.
    withheld = _summary(status="double hit: the force has a second pulse 2 ms after the first",
                        anomaly_position_m=math.nan, anomaly_compliance_m=math.nan, E_global=math.nan)
    scored = cov.score_scenario(truth, withheld, returncode=3)
    assert scored["camera"]["failed"] == [] and not scored["camera"]["trusted"] and scored["failed"] == []
    # ... but not with exit 0, nor with a headline beside the warning.
    assert cov.score_scenario(truth, withheld, returncode=0)["failed"] == ["exit_0_with_no_trusted_route"]
    loud = _summary(status="diverged: objective rose")
    assert "untrusted_route_states_headline" in cov.score_scenario(truth, loud, returncode=3)["camera"]["failed"]
    # A trusted route that rests on a flagged double hit.
    assert "status_hides_double_hit" in cov.score_scenario(truth, _summary())["camera"]["failed"]
    # Exit 3 while a route is trusted.
    both = {**withheld, **_summary("accelerometer")}
    assert cov.score_scenario(truth, both, returncode=3)["failed"] == ["exit_3_with_a_trusted_route"]
    # Exit 3 on a recording nothing flagged as bad.
    assert cov.score_scenario(_truth([NOTCH]), withheld, returncode=3)["failed"] == ["no_trusted_route_on_good_data"]
    # The plural spelling of the route is read too.
    plural = {k.replace("camera_", "accelerometers_"): v for k, v in _summary().items()}
    assert cov.score_scenario(_truth([NOTCH]), plural)["accelerometer"]["failed"] == []


def test_the_height_band_is_held_to_the_resolution_averaged_truth():
    truth = _truth([NOTCH])
    x = (np.arange(999) + 0.5) * L / 999
    resolution = 0.060
    averaged = cov.window_average(X, truth["element_height"], x, resolution, L)
    # Averaged over 60 mm, a 20 mm notch 5.25 mm deep is a third of that deep at its centre.
    centre = np.argmin(np.abs(x - 0.25))
    assert averaged[centre] == pytest.approx(H - 0.00525 * 20 / 60, rel=1e-3)
    assert averaged[np.argmin(np.abs(x - 0.1))] == pytest.approx(H)
    update = {"element_centres": x, "height": averaged + 1e-5, "height_std": np.full(x.size, 1e-4),
              "height_resolution_m": np.array(resolution)}
    band = cov.height_band(update, truth)
    assert band["coverage"] == 1.0 and band["coverage_near"] == 1.0 and band["resolution_m"] == pytest.approx(0.06)
    assert band["coverage_pointwise"] < 0.99, "against the pointwise truth the same band misses at the notch"
    # Without a resolution the band is a claim about each element alone.
    del update["height_resolution_m"]
    band = cov.height_band(update, truth)
    assert not band["resolution_stated"] and band["coverage"] == pytest.approx(band["coverage_pointwise"], abs=0.01)
    camera = cov.score_route(truth, cov.stated(_summary(), "camera"), update)
    assert "height_band" in camera["failed"]


def test_the_matrix_holds_what_the_issue_asks():
    scenarios = cov.load_scenarios()
    names = [s["name"] for s in scenarios]
    assert len(scenarios) >= 24 and len(set(names)) == len(names)
    robustness = [s["name"] for s in cov.read_scenarios(ROOT / "benchmarks" / "robustness_scenarios.yaml")]
    assert len(robustness) == 13 and set(robustness) <= set(names)
    # Every overlay is a lab acquire accepts; the node cases lie on mode 3's curvature nodes.
    assert cov.check_scenarios(scenarios) == []
    labs = {s["name"]: cov.lab_of(s) for s in scenarios}
    families: dict[str, set[int]] = {}
    for s in scenarios:
        families.setdefault(s["family"], set()).add(labs[s["name"]].sim.seed)
    assert all(len(seeds) >= 2 for seeds in families.values()), families
    healthy = [s["name"] for s in scenarios if not labs[s["name"]].sim.notches and labs[s["name"]].sim.soft_zone is None]
    assert len(healthy) >= 4
    stiffness = {labs[n].sim.suspension.stiffness for n in healthy}
    assert min(stiffness) < 1e3 < max(stiffness), "foam and pendulum"
    assert len({labs[n].sim.hammer.position for n in healthy}) >= 2, "several hammer points"
    assert any(s.get("node_of_mode") == 3 for s in scenarios)
    assert any(len(labs[n].sim.notches) == 1 and labs[n].sim.notches[0].width == pytest.approx(0.005) for n in names)
    assert any(len(labs[n].sim.notches) == 2 for n in names)
    assert any(labs[n].sim.hammer.double_hit is not None for n in names)
    fast = cov.select(scenarios, "acceptance")
    assert len(fast) == 4
    kinds = {("double" if labs[s["name"]].sim.hammer.double_hit else "node" if s.get("node_of_mode")
              else "notched" if labs[s["name"]].sim.notches else "healthy") for s in fast}
    assert kinds == {"double", "node", "notched", "healthy"}


def test_no_benchmark_stands_in_for_a_package_numba_imports():
    # A script in benchmarks/ has that folder first on sys.path, where `import coverage` (numba
    # does it on import) would find a benchmark named coverage.py: numba must still load.
    import subprocess
    import sys

    assert not (ROOT / "benchmarks" / "coverage.py").exists() or "coverage benchmark" in (
        ROOT / "benchmarks" / "coverage.py").read_text(encoding="utf-8")
    code = "import sys; sys.path.insert(0, 'benchmarks'); import numba; print('ok')"
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    # Loading a benchmark by its path leaves sys.path as it was.
    before = list(sys.path)
    spec = importlib.util.spec_from_file_location("robustness_for_test", ROOT / "benchmarks" / "robustness.py")
    spec.loader.exec_module(importlib.util.module_from_spec(spec))
    assert sys.path == before


def test_a_resolution_longer_than_the_modes_resolve_is_a_failure():
    truth = _truth([NOTCH])
    x = (np.arange(999) + 0.5) * L / 999
    assert cov.resolved_span(L, 4) == pytest.approx(0.5 / 4.5)
    for resolution, fails in ((0.05, False), (0.2, True)):
        averaged = cov.window_average(X, truth["element_height"], x, resolution, L)
        update = {"element_centres": x, "height": averaged, "height_std": np.full(x.size, 1e-4),
                  "height_resolution_m": np.full(x.size, resolution)}
        camera = cov.score_route(truth, cov.stated(_summary(), "camera"), update)
        assert ("resolution_too_long" in camera["failed"]) is fails, camera["failed"]
        assert "height_band" not in camera["failed"]
