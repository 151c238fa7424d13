"""The stages' outputs and their stored form: a dataclass goes to HDF5 and comes back equal."""
from __future__ import annotations

import dataclasses

import h5py
import numpy as np
import pytest

from fullfield.analysis.pipeline.outputs import (STAGE_NAMES, DicOutput, EmaOutput, FrfOutput, OutputsMismatch,
                                                 RouteUpdate, StageOutputs, UpdateOutput, needed, output_from_tree)
from fullfield.analysis.errors import AnalysisError
from fullfield.drivers.session import read_tree, write_tree


def _route(rng, n=12, *, localised=False):
    x = np.linspace(0.01, 0.49, n)
    extra = dict(localisation_height=np.full(n, 0.019), localisation_iterations=4,
                 localisation_stop_reason="cost", support=x > 0.2) if localised else {}
    return RouteUpdate(element_centres=x, height=rng.uniform(0.018, 0.02, n), E=np.full(n, 190e9), iterations=3,
                       stop_reason="relative cost change below tolerance", cost_history=np.array([3.0, 2.0, 1.0, 0.9]),
                       frequencies_updated=np.array([300.0, 850.0, 1600.0]), frequencies_measured=np.array([301.0, 849.0]),
                       mac_matrix_initial=rng.uniform(0, 1, (2, 3)), mac_matrix_final=rng.uniform(0, 1, (2, 3)),
                       mac_initial=np.array([0.9, 0.8]), mac_final=np.array([0.99, 0.98]), fe_positions=x,
                       fe_shapes=rng.standard_normal((2, n)), E_global=190e9, height_std=np.full(n, 1e-4), **extra)


def _round_trip(tmp_path, output):
    with h5py.File(tmp_path / "t.h5", "w") as h5:
        write_tree(h5.create_group("outputs"), output.to_tree())
    with h5py.File(tmp_path / "t.h5", "r") as h5:
        return read_tree(h5["outputs"])


def test_an_update_with_its_routes_comes_back_from_hdf5_equal(tmp_path, rng):
    update = UpdateOutput(accelerometer_positions=np.array([0.1, 0.3]), modes_used=np.array([1, 2]),
                          suspension_modes=np.array([0]), fe_initial_frequencies=np.array([290.0, 840.0, 1590.0]),
                          modes_reason="2 elastic modes paired", camera=_route(rng, localised=True), accelerometer=_route(rng))
    tree = _round_trip(tmp_path, update)
    assert set(tree) == {"accelerometer_positions", "modes_used", "suspension_modes", "fe_initial_frequencies",
                         "modes_reason", "camera", "accelerometer"}
    # what a route does not have is not written at all (not a "null"), as before the dataclasses
    assert "E_global_std" not in tree["camera"] and "localisation_height" not in tree["accelerometer"]
    again = UpdateOutput.from_tree(tree)
    assert list(again.routes) == ["camera", "accelerometer"]
    for name, route in update.routes.items():
        back = again.routes[name]
        for field in dataclasses.fields(RouteUpdate):
            mine, theirs = getattr(route, field.name), getattr(back, field.name)
            if mine is None:
                assert theirs is None, field.name
            else:
                assert np.array_equal(np.asarray(mine), np.asarray(theirs)), (name, field.name)


def test_absent_parts_stay_absent_and_a_plain_none_is_stored(tmp_path, rng):
    frf = FrfOutput(freq=np.arange(5.0), cam_frf=np.ones((3, 5), complex), acc_frf=np.ones((2, 5), complex),
                    acc_names="a1,a2", acc_positions=np.array([0.1, 0.2]), force_position=float("nan"),
                    window_decay=0.0, duration_s=1.0, start_s=-0.01, band_hz=np.array([0.0, 4.0]),
                    band_reason="frf.band_hz as set")
    tree = frf.to_tree()
    assert not any(name.startswith("roving") for name in tree)
    back = FrfOutput.from_tree(_round_trip(tmp_path, frf))
    assert back.roving_frf is None and back.accelerometer_names == ["a1", "a2"] and np.isnan(back.force_position)
    assert np.array_equal(back.cam_frf, frf.cam_frf)
    n = 4
    dic = DicOutput(points=np.zeros((n, 2), int), subset=np.array([31]), roi=np.array([0, 0, 10, 10]),
                    face=np.array([1.0, 9.0, 0.0, 10.0]), tilt_deg=0.0, left_edge_px=0.0, first_frame=np.zeros((10, 10)),
                    positions_m=np.arange(n) / 10, displacement_m=np.zeros((n, 7)), horizontal_m=np.zeros((n, 7)),
                    lost_locations_m=np.zeros(0), time_s=np.arange(7) / 1e4, fps=1e4, trigger_frame=0,
                    zncc_min=np.ones(n), noise_gain=np.ones(n), n_invalid_points=0, point_direction=None,
                    point_layout="grid")
    tree = _round_trip(tmp_path, dic)
    assert "point_direction" in tree and tree["point_direction"] is None  # a value of None, kept as one
    assert DicOutput.from_tree(tree).point_direction is None


def test_a_stored_tree_that_does_not_make_the_outputs_is_refused_by_name():
    with pytest.raises(OutputsMismatch, match="lack .*freq"):
        FrfOutput.from_tree({"cam_frf": np.ones((1, 2))})
    with pytest.raises(OutputsMismatch, match="camera as a value"):
        UpdateOutput.from_tree({"accelerometer_positions": [], "modes_used": [], "suspension_modes": [],
                                "fe_initial_frequencies": [], "modes_reason": "", "camera": 3.0})
    assert isinstance(OutputsMismatch("x"), AnalysisError)
    with pytest.raises(OutputsMismatch):
        output_from_tree("ema", {})


def test_stage_outputs_fill_in_order_and_say_what_is_missing(rng):
    done = StageOutputs()
    assert done.trees() == {}
    with pytest.raises(AnalysisError, match="the ema stage's outputs are needed"):
        needed(done.ema, "ema")
    update = UpdateOutput(accelerometer_positions=np.zeros(1), modes_used=np.zeros(1, int),
                          suspension_modes=np.zeros(0, int), fe_initial_frequencies=np.zeros(1), modes_reason="",
                          camera=_route(rng))
    later = done.with_stage("update", update)
    assert done.update is None and later.update is update            # frozen: a new one each time
    assert list(later.trees()) == ["update"] and set(StageOutputs.TYPES) == set(STAGE_NAMES)
    assert needed(later.update, "update") is update
    with pytest.raises(dataclasses.FrozenInstanceError):
        later.update.camera = None  # type: ignore[misc]
    assert EmaOutput.stage == "ema" and RouteUpdate.stage == "update"
