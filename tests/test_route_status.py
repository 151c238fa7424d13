"""A route that failed says so (issue 30, item 6): the rules, the summary, the exit status, the report."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from fullfield.analysis.pipeline import read_summary
from fullfield.analysis.pipeline.inputs import (OVERLOAD_MARGIN, RecordFlags, channel_ranges, load_session,
                                                overloaded_channels, record_flags)
from fullfield.analysis.pipeline.outputs import RouteUpdate
from fullfield.analysis.pipeline.route_status import (FREQUENCY_TOLERANCE, KEPT, RISE_TOLERANCE, STATUS_OK,
                                                      no_result_message, route_status, route_warning,
                                                      withhold_figures)
from fullfield.drivers.records import ChannelInfo, DaqRecord, TriggerEvent
from tests.conftest import FAST_ANALYSIS

MEASURED = np.array([298.0, 848.0, 1609.0, 2676.0])


def _route(stop_reason: str = "relative objective decrease 9.00e-04 < tolerance 0.001", *,
           updated: np.ndarray | None = None, mac: np.ndarray | None = None, **extra) -> RouteUpdate:
    """A route's update that converged on four modes, with what the test changes."""
    n = 20
    x = np.linspace(0.0125, 0.4875, n)
    model = np.concatenate([MEASURED * 1.0005, [4000.0, 5600.0]]) if updated is None else updated
    final = np.eye(4, 6) * 0.99 + 0.01 if mac is None else mac
    return RouteUpdate(element_centres=x, height=np.full(n, 0.015), E=np.full(n, 190e9), iterations=21,
                       stop_reason=stop_reason, cost_history=np.linspace(3.0, 1.0, 22),
                       frequencies_updated=model, frequencies_measured=MEASURED,
                       mac_matrix_initial=final, mac_matrix_final=final, mac_initial=final.max(axis=1),
                       mac_final=final.max(axis=1), fe_positions=x, fe_shapes=np.ones((4, n)), E_global=190e9,
                       height_std=np.full(n, 1e-4), **extra)


def test_a_converged_route_that_reproduces_its_frequencies_is_trusted():
    status = route_status(_route())
    assert status.trustworthy and status.status == STATUS_OK and status.reasons == ()
    # a rise of round-off size is how the cost rule ends a converged run
    assert route_status(_route(f"objective rose by {RISE_TOLERANCE / 10:.2e} (relative)")).trustworthy
    # the discrepancy rule's stop is a stop by the rule
    assert route_status(_route("cost 12.3 reached 1.5 x the noise's expected cost 9.1")).trustworthy


def test_a_diverged_update_is_not_trusted_and_says_by_how_much():
    status = route_status(_route("objective rose by 2.11e+04 (relative)"))
    assert not status.trustworthy
    assert status.status == "the update diverged (the objective rose by 2.1e+04 in its last iteration)"
    lost = route_status(_route("diverged at iteration 5: the measured mode 3 pairs with no model mode"))
    assert not lost.trustworthy and lost.status.startswith("the update diverged (diverged at iteration 5")


def test_the_iteration_cap_is_a_failure_unless_it_is_the_rule():
    capped = route_status(_route("reached max_iterations = 300"))
    assert not capped.trustworthy
    assert capped.status == "the update hit its iteration cap (300) before its stopping rule (cost) was met"
    assert route_status(_route("reached max_iterations = 300"), stop_rule="iterations").trustworthy


def test_the_localisation_pass_counts_too():
    status = route_status(_route(localisation_height=np.full(20, 0.015), localisation_iterations=150,
                                 localisation_stop_reason="reached max_iterations = 150", support=np.zeros(20, bool)))
    assert not status.trustworthy and "its localisation pass hit its iteration cap (150)" in status.status


def test_a_model_that_misses_the_measured_frequencies_is_not_trusted():
    off = np.concatenate([MEASURED * [1.0, 1.0, 1.0 + 2 * FREQUENCY_TOLERANCE, 1.0], [4000.0, 5600.0]])
    status = route_status(_route(updated=off))
    assert not status.trustworthy
    assert status.status == (f"the updated model misses the measured frequencies by up to "
                             f"{200 * FREQUENCY_TOLERANCE:.2g} % (more than the {100 * FREQUENCY_TOLERANCE:g} % tolerated)")
    assert route_status(_route(updated=off), frequency_tolerance=3 * FREQUENCY_TOLERANCE).trustworthy
    # two measured modes on one model mode: the pairing broke
    mac = np.eye(4, 6) * 0.99 + 0.01
    mac[3] = mac[2]
    assert "two measured modes pair with the same mode" in route_status(_route(mac=mac)).status
    bad = dataclasses.replace(_route(), height=np.full(20, np.nan))
    assert "not finite" in route_status(bad).status


def test_data_flagged_bad_make_a_route_untrusted_and_every_reason_is_said():
    double = RecordFlags(double_hit=True, hit_times=(0.0, 0.002))
    for name in ("camera", "accelerometer"):
        status = route_status(_route(), double, name=name)
        assert not status.trustworthy
        assert status.status == "the record holds a double hit (hits at 0.0, 2.0 ms from the trigger)"
    overloaded = route_status(_route(), RecordFlags(double_hit=False, overloaded=("acc1",)))
    assert overloaded.status == f"DAQ channel acc1 overloaded (within {100 * OVERLOAD_MARGIN:g} % of the input range)"
    roving = RecordFlags(double_hit=False, overloaded=(), roving_double_hits=(0.125,))
    assert route_status(_route(), roving, name="camera").trustworthy
    assert route_status(_route(), roving, name="accelerometer").status == "the roving hammer double-hit at 125 mm"
    # not known is not bad
    assert route_status(_route(), RecordFlags()).trustworthy
    both = route_status(_route("objective rose by 3.4e+04 (relative)"), double, name="accelerometer")
    assert both.reasons == ("the update diverged (the objective rose by 3.4e+04 in its last iteration)",
                            "the record holds a double hit (hits at 0.0, 2.0 ms from the trigger)")
    assert both.status == "; ".join(both.reasons)
    assert route_warning("accelerometer", both.status) == (
        f"The accelerometer route is not trusted: {both.status}. Its figures are not given.")


def test_an_untrusted_route_gives_no_figures_and_keeps_how_its_update_went():
    summary = {"frequencies_hz": np.array([298.0, 848.0]), "anomaly_width_m": 0.02,
               "camera_E_global": 190e9, "camera_anomaly_position_m": 0.25, "camera_anomaly_detected": True,
               "camera_anomaly_position_ci_m": np.array([0.24, 0.26]), "camera_ambiguous": False,
               "camera_anomaly_reason": "detected: ...", "camera_iterations": 7,
               "camera_stop_reason": "objective rose by 2.11e+04 (relative)", "camera_n_modes": 4,
               "camera_model_frequency_errors": np.array([1e-3, -2e-3]), "camera_position_error": 0.001,
               "accelerometer_E_global": 185e9}
    withhold_figures(summary, "camera", route_status(_route("objective rose by 2.11e+04 (relative)")))
    assert summary["camera_status"].startswith("the update diverged")
    assert np.isnan(summary["camera_E_global"]) and np.isnan(summary["camera_anomaly_position_m"])
    assert np.isnan(summary["camera_position_error"])
    assert summary["camera_anomaly_detected"] is False
    assert summary["camera_anomaly_position_ci_m"].shape == (2,)
    assert np.all(np.isnan(summary["camera_anomaly_position_ci_m"]))
    assert summary["camera_anomaly_reason"].startswith("not given")
    for kept in ("iterations", "n_modes", "model_frequency_errors"):
        assert kept in KEPT and np.all(np.isfinite(np.atleast_1d(summary[f"camera_{kept}"])))
    assert summary["camera_stop_reason"] == "objective rose by 2.11e+04 (relative)"
    # what is not the route's is left alone
    assert summary["accelerometer_E_global"] == 185e9 and summary["anomaly_width_m"] == 0.02
    withhold_figures(summary, "accelerometer", route_status(_route()))
    assert summary["accelerometer_status"] == "ok" and summary["accelerometer_E_global"] == 185e9


def test_no_result_only_when_every_route_that_ran_failed():
    assert no_result_message({"camera_status": "ok", "accelerometer_status": "diverged"},
                             ["camera", "accelerometer"]) is None
    assert no_result_message({}, ["camera", "accelerometer"]) is None
    message = no_result_message({"camera_status": "a", "accelerometer_status": "b"}, ["camera", "accelerometer"])
    assert message is not None and message.startswith("no route gave a trustworthy answer")
    assert "camera route: a / accelerometer route: b" in message
    # a route left out by updating.routes is not asked
    assert no_result_message({"camera_status": "a"}, ["camera", "accelerometer"]) is not None


def _daq(peak: float) -> DaqRecord:
    channels = (ChannelInfo("force", "force", "N", 2.25e-3, 0.1), ChannelInfo("acc1", "acceleration", "m/s^2", 5.1e-4, 0.1))
    data = np.zeros((2, 100))
    data[0, 10], data[1, 20] = 300.0, peak
    return DaqRecord(data, 51200.0, channels)


def test_an_overloaded_channel_is_found_from_the_ranges_the_session_config_states():
    sim = yaml.safe_dump({"daq": {"backend": "sim", "channels": [{"name": "force", "range": 5.0},
                                                                 {"name": "acc1", "range": 5.0}]}})
    ranges = channel_ranges(sim, _daq(0.0))
    assert ranges["force"] == pytest.approx((-5.0 / 2.25e-3, 5.0 / 2.25e-3))
    full = 5.0 / 5.1e-4
    assert overloaded_channels(_daq(0.5 * full), ranges) == ()
    assert overloaded_channels(_daq(-(1 - OVERLOAD_MARGIN / 2) * full), ranges) == ("acc1",)
    flags = record_flags(TriggerEvent(0.0, "sim", 5.0, False, (0.0,)), _daq(full), sim)
    assert flags == RecordFlags(double_hit=False, hit_times=(0.0,), overloaded=("acc1",))
    # NI-DAQmx: a range in the channel's unit, or +-5 V over the sensitivity when none is set
    ni = yaml.safe_dump({"daq": {"backend": "nidaq", "channels": [{"name": "force", "range": [-500, 500]},
                                                                  {"name": "acc1"}]}})
    assert channel_ranges(ni, _daq(0.0)) == {"force": (-500.0, 500.0), "acc1": pytest.approx((-full, full))}
    # a config that does not say (or does not read) leaves the overload not known
    assert record_flags(None, _daq(full), "").overloaded is None
    assert record_flags(None, _daq(full), "daq: [unclosed").double_hit is None
    assert channel_ranges("camera: {fps: 8000}", _daq(0.0)) == {}


# -- end to end: the double-hit preset ----------------------------------------------------------

@pytest.fixture(scope="module")
def double_hit_session(tmp_path_factory) -> Path:
    """A 0.2 s test on the virtual lab's double-hit preset (the hammer bounces back 2 ms later)."""
    from fullfield.acquire import config as lab_config
    from fullfield.acquire.run import run_test

    folder = tmp_path_factory.mktemp("double_hit")
    data = lab_config.merge(lab_config.load_yaml(lab_config.default_text()),
                            lab_config.load_yaml(lab_config.preset_text("double-hit")))
    data = lab_config.merge(data, {"camera": {"duration": 0.2}, "daq": {"duration": 0.2}})
    config = lab_config.parse(data, yaml.safe_dump(data, sort_keys=False), "<short double-hit lab>")
    run_test(config, folder / "session.h5")
    return folder / "session.h5"


@pytest.mark.slow
def test_the_session_says_what_its_records_are_worth(double_hit_session, short_session):
    with load_session(double_hit_session) as inputs:
        assert inputs.flags.double_hit is True and len(inputs.flags.hit_times) == 2
        assert inputs.flags.overloaded == ()
    with load_session(short_session) as inputs:
        assert inputs.flags == RecordFlags(double_hit=False, hit_times=inputs.flags.hit_times, overloaded=())


@pytest.mark.slow
def test_a_double_hit_gives_no_figures_exits_3_and_the_report_opens_with_why(double_hit_session, tmp_path, capsys):
    from fullfield.analysis.pipeline.campaign import run_campaign
    from fullfield.analysis.pipeline.analyze import SessionOptions
    from fullfield.analysis.pipeline.cli import main as analyze_main

    out = tmp_path / "res"
    assert analyze_main([str(double_hit_session), "--out", str(out), *FAST_ANALYSIS]) == 3
    printed = capsys.readouterr()
    # the summary table first, then the one error line naming each route's status
    assert "NOT TRUSTED, no figures given: the record holds a double hit" in printed.out
    assert f"wrote {out / 'results.h5'} and {out / 'report.html'}" in printed.out
    assert printed.err.count("\n") == 1
    assert printed.err.startswith("analyze: error: no route gave a trustworthy answer (camera route: ")
    summary = read_summary(out / "results.h5")
    for route in ("camera", "accelerometer"):
        assert "the record holds a double hit (hits at 0.0, 2.0 ms" in summary[f"{route}_status"]
        assert np.isnan(summary[f"{route}_E_global"]) and np.isnan(summary[f"{route}_anomaly_position_m"])
        assert summary[f"{route}_iterations"] > 0
    page = (out / "report.html").read_text()
    body = page[page.index("<body>"):]
    assert body.index("The camera route is not trusted: the record holds a double hit") < body.index(
        "<h2>Identified modes</h2>")
    assert "The accelerometer route is not trusted" in body and "analyze exited with status 3" in body
    assert (out / "figures" / "parameters.png").stat().st_size > 1000
    # a campaign reads what the run published, and draws no profile of a route not trusted
    options = SessionOptions(overrides=tuple(a for a in FAST_ANALYSIS if a.startswith("updating."))
                             + ("dic.step=16", "dic.rows=1", "report.enabled=false"))
    (row,) = run_campaign([double_hit_session], tmp_path / "campaign", options)
    assert row.status == 3 and row.error.startswith("no route gave a trustworthy answer")
    assert "double hit" in row.summary["camera_status"] and row.profiles == {}
