"""``results.h5`` describes itself: units, long names and dimension scales that xarray reads as coordinates.

One real run on the short virtual-lab session (``analyze`` through `analysis.pipeline.cli.main`),
its `write_results` call captured so that what was written can be compared with what is read
back; then a few synthetic trees for the cases a run does not meet (unknown outputs, clashes).
"""
from __future__ import annotations

import json
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
import xarray as xr

from fullfield.analysis.pipeline import analyze, cli
from fullfield.analysis.pipeline.results_file import (
    DIMENSION_ROLE, RESULTS_SCHEMA, ROLE_ATTRIBUTE, UNITS_OF, read_cached_stages, read_stage, read_summary,
    write_results,
)
from fullfield.analysis.pipeline.results_schema import (
    DIMENSIONS, GROUP_FIELDS, SUMMARY_FIELDS, field_for, summary_field, undescribed,
)
from fullfield.drivers.errors import ArgumentError
from fullfield.drivers.storage.fileset import MANIFEST, published_files
from fullfield.drivers.session import write_tree
from tests.conftest import FAST_ANALYSIS, REPO

pytestmark = pytest.mark.slow

DOCS = REPO / "docs" / "results.md"


@pytest.fixture(scope="module")
def run(short_session, tmp_path_factory) -> dict[str, Any]:
    """One ``analyze`` run: its output folder and the arguments it gave `write_results`."""
    captured: dict[str, Any] = {}
    real = analyze.write_results

    def capture(path, stages, summary, attrs):
        captured.update(stages=dict(stages), summary=dict(summary), attrs=dict(attrs))
        real(path, stages, summary, attrs)

    out = tmp_path_factory.mktemp("schema") / "res"
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(analyze, "write_results", capture)
        assert cli.main([str(short_session), "--out", str(out), *FAST_ANALYSIS]) == 0
    assert captured, "analyze did not write its results through write_results"
    return {"out": out, "path": out / "results.h5", **captured}


def _open(path: Path, group: str):
    """The group as xarray reads it; a warning (phony dimensions, decoding) fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return xr.open_dataset(path, engine="h5netcdf", group=group).load()


def _groups(h5: h5py.File) -> list[tuple[str, h5py.Group]]:
    """(path below /stages, group) of every stage group and route subgroup."""
    out = []
    h5["stages"].visititems(lambda name, obj: out.append((name, obj)) if isinstance(obj, h5py.Group) else None)
    return out


def _tree_at(stages: Mapping[str, tuple[str, Mapping]], path: str) -> Mapping[str, Any]:
    stage, *rest = path.split("/")
    tree = stages[stage][1]
    for part in rest:
        tree = tree[part]
    return tree


def assert_same_tree(read: Mapping[str, Any], written: Mapping[str, Any], where: str = "") -> None:
    """`read` holds the keys of `written` and no other, each with the same value (and array dtype)."""
    assert set(read) == set(written), f"{where}: keys differ: {sorted(set(read) ^ set(written))}"
    for key, value in written.items():
        got = read[key]
        if isinstance(value, Mapping):
            assert_same_tree(got, value, f"{where}/{key}")
        elif isinstance(value, np.ndarray):
            assert isinstance(got, np.ndarray) and got.dtype == value.dtype, f"{where}/{key}: {got!r}"
            np.testing.assert_array_equal(got, value, err_msg=f"{where}/{key}")
        elif isinstance(value, float) and np.isnan(value):
            assert np.isnan(got), f"{where}/{key}"
        else:
            assert got == value, f"{where}/{key}: {got!r} != {value!r}"


# -- the real run -------------------------------------------------------------------------
def test_every_output_of_a_run_is_described(run):
    # A new output fails here until results_schema.GROUP_FIELDS (and docs/results.md) describe it.
    outputs = {name: tree for name, (_, tree) in run["stages"].items()}
    missing = undescribed(outputs, run["summary"])
    assert not missing, "describe in results_schema.py and docs/results.md: " + ", ".join(missing)


def test_every_dataset_has_units_long_name_and_named_axes(run):
    with h5py.File(run["path"], "r") as h5:
        assert h5.attrs["schema_version"] == RESULTS_SCHEMA
        for path, group in _groups(h5):
            tree = _tree_at(run["stages"], path)
            for name, item in group.items():
                if not isinstance(item, h5py.Dataset):
                    continue
                if item.attrs.get(ROLE_ATTRIBUTE) == DIMENSION_ROLE:
                    assert name in DIMENSIONS and item.is_scale and "long_name" in item.attrs, f"{path}/{name}"
                    continue
                field = field_for(path, name)
                assert field is not None, f"{path}/{name} is not described"
                assert item.attrs["units"] == field.units_in(tree), f"{path}/{name}"
                assert item.attrs["long_name"] == field.long_name
                # Every axis carries the scale of its dimension, of its length.
                for axis, dim in enumerate(field.dims):
                    scales = list(item.dims[axis].items())
                    assert len(scales) == 1, f"{path}/{name} axis {axis}: {scales}"
                    label, scale = scales[0]
                    assert scale.name == f"{group.name}/{dim}" and scale.shape[0] == item.shape[axis]
            # The scalar attributes' units: one JSON mapping per group.
            units_of = json.loads(group.attrs[UNITS_OF]) if UNITS_OF in group.attrs else {}
            for key, value in tree.items():
                field = field_for(path, key)
                if not isinstance(value, (Mapping, np.ndarray)) and field.units_in(tree) is not None:
                    assert units_of[key] == field.units_in(tree), f"{path}/{key}"


def test_read_stage_gives_back_the_outputs_written(run):
    path = run["path"]
    cached = read_cached_stages(path)
    assert set(cached) == set(run["stages"])
    for name, (key, outputs) in run["stages"].items():
        assert_same_tree(read_stage(path, name, key), outputs, name)
        assert cached[name][0] == key
        assert_same_tree(cached[name][1], outputs, name)
    assert_same_tree(read_summary(path), {k: v for k, v in _summary_as_stored(run["summary"]).items()}, "summary")


def _summary_as_stored(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The summary as `read_summary` gives it: attributes come back as arrays and plain scalars."""
    out = {}
    for key, value in summary.items():
        if isinstance(value, (list, tuple, np.ndarray)):
            out[key] = np.asarray(value)
        elif isinstance(value, np.generic):
            out[key] = value.item()
        else:
            out[key] = value
    return out


def test_summary_units_cover_its_figures(run):
    with h5py.File(run["path"], "r") as h5:
        units_of = json.loads(h5["summary"].attrs[UNITS_OF])
    for key in run["summary"]:
        field = summary_field(key)
        assert units_of.get(key) == field.units, key
    assert units_of["frequencies_hz"] == "Hz" and units_of["camera_E_global"] == "Pa"
    assert UNITS_OF not in read_summary(run["path"])


def test_xarray_reads_named_coordinates(run):
    path, stages = run["path"], run["stages"]
    dic, frf, ema, update = (stages[name][1] for name in ("dic", "frf", "ema", "update"))

    d = _open(path, "stages/dic")
    assert d["displacement_m"].dims == ("location", "frame")
    np.testing.assert_array_equal(d["location"], dic["positions_m"])
    np.testing.assert_array_equal(d["frame"], np.arange(dic["time_s"].size))
    assert d["location"].attrs["units"] == "m" and d["time_s"].attrs["units"] == "s"
    assert d["time_s"].dtype == np.float64          # "s" is not decoded as a timedelta
    assert list(d["image_axis"].values) == ["row", "column"]
    assert d.attrs["key"] == stages["dic"][0]

    f = _open(path, "stages/frf")
    assert f["cam_frf"].dims == ("location", "frequency") and f["acc_frf"].dims == ("accelerometer", "frequency")
    np.testing.assert_array_equal(f["frequency"], frf["freq"])
    np.testing.assert_array_equal(f["location"], dic["positions_m"])
    np.testing.assert_array_equal(f["accelerometer"], frf["acc_positions"])
    assert f["frequency"].attrs["units"] == "Hz" and f["cam_frf"].attrs["units"] == "m/N"
    # Complex data come back complex, value for value.
    assert np.iscomplexobj(f["cam_frf"].values)
    np.testing.assert_array_equal(f["cam_frf"].values, frf["cam_frf"])
    assert f["cam_frf"].sel(frequency=300.0, method="nearest").shape == (dic["positions_m"].size,)

    e = _open(path, "stages/ema")
    assert e["camera_shapes"].dims == ("mode", "location")
    np.testing.assert_array_equal(e["mode"], np.arange(ema["frequencies_hz"].size))
    np.testing.assert_array_equal(e["location"], dic["positions_m"])
    np.testing.assert_array_equal(e["lambdas"].values, ema["lambdas"])
    assert e["lambdas"].attrs["units"] == "rad/s"

    u = _open(path, "stages/update")
    np.testing.assert_array_equal(u["mode"], update["modes_used"])
    for route in ("camera", "accelerometer"):
        r = _open(path, f"stages/update/{route}")
        tree = update[route]
        assert r["height"].dims == ("element",) and r["height"].attrs["units"] == "m"
        assert r["E"].attrs["units"] == "Pa" and r["cost_history"].dims == ("iteration",)
        np.testing.assert_array_equal(r["element"], tree["element_centres"])
        np.testing.assert_array_equal(r["iteration"], np.arange(tree["cost_history"].size))
        np.testing.assert_array_equal(r["mode"], update["modes_used"])
        np.testing.assert_array_equal(r["fe_location"], tree["fe_positions"])
        assert r["mac_matrix_final"].dims == ("mode", "fe_mode")
        assert json.loads(r.attrs[UNITS_OF])["E_global"] == "Pa"


def test_the_whole_file_opens_as_a_datatree(run):
    # Parent and child groups share dimension names (update and its routes: mode, fe_mode):
    # a datatree checks that they agree.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tree = xr.open_datatree(run["path"], engine="h5netcdf")
    assert {"/stages/frf", "/stages/update/camera", "/summary"} <= set(tree.groups)
    assert tree["summary"].attrs["camera_E_global"] == run["summary"]["camera_E_global"]
    assert tree.attrs["run_id"] == run["attrs"]["run_id"]


def test_docs_describe_every_output_and_file(run):
    text = DOCS.read_text()
    for group, fields in GROUP_FIELDS.items():
        for key in fields:
            assert f"| `{key}` |" in text, f"docs/results.md has no table row for {group}/{key}"
    for key in SUMMARY_FIELDS:
        assert f"| `{key}` |" in text, f"docs/results.md has no table row for the summary's {key}"
    for dim in DIMENSIONS:
        assert f"`{dim}`" in text, f"docs/results.md does not describe the dimension {dim}"
    published = published_files(run["out"])
    assert "results.h5" in published and "report.html" in published
    for name in [*published, MANIFEST, ".cache/<stage>.h5", "run_id", "fullfield-run-id", UNITS_OF, ROLE_ATTRIBUTE]:
        assert name in text, f"docs/results.md does not mention {name}"
    assert 'engine="h5netcdf"' in text


# -- synthetic trees: what a run does not meet --------------------------------------------
def _frf_tree(n_loc: int = 5, n_freq: int = 7) -> dict[str, Any]:
    rng = np.random.default_rng(3)
    return {
        "freq": np.linspace(0.0, 60.0, n_freq),
        "cam_frf": rng.normal(size=(n_loc, n_freq)) + 1j * rng.normal(size=(n_loc, n_freq)),
        "acc_frf": rng.normal(size=(2, n_freq)) + 1j * rng.normal(size=(2, n_freq)),
        "acc_positions": np.array([0.1, 0.3]),
        "acc_names": "acc1,acc2",
        "force_position": 0.1,
        "duration_s": 0.4,
    }


def test_unknown_outputs_are_written_without_units_and_read_back(tmp_path):
    path = tmp_path / "results.h5"
    frf = {**_frf_tree(), "new_output": np.arange(6.0), "new_scalar": 2.5}
    ema = {"frequencies_hz": np.array([10.0, 20.0]), "acc_scaling": "unit-max", "acc_shapes": np.ones((2, 2)),
           "nested": {"deep": np.arange(3)}}
    stages = {"dic": ("k0", {"positions_m": np.linspace(0.0, 0.4, 5)}), "frf": ("k1", frf), "ema": ("k2", ema)}
    write_results(path, stages, {"frequencies_hz": [10.0, 20.0], "future_figure": 1.0}, {"run_id": "x"})
    for name, (key, tree) in stages.items():
        assert_same_tree(read_stage(path, name, key), tree, name)
    with h5py.File(path, "r") as h5:
        new = h5["stages/frf/new_output"]
        assert "units" not in new.attrs and "long_name" not in new.attrs and not any(len(d) for d in new.dims)
        assert "new_scalar" not in json.loads(h5["stages/frf"].attrs[UNITS_OF])
        assert h5["stages/ema/acc_shapes"].attrs["units"] == "1"          # unit-max shapes
        assert "future_figure" not in json.loads(h5["summary"].attrs[UNITS_OF])
    # xarray reads the undescribed dataset with a phony dimension, the rest with named ones.
    f = xr.open_dataset(path, engine="h5netcdf", group="stages/frf", phony_dims="access")
    assert f["cam_frf"].dims == ("location", "frequency") and f["new_output"].dims[0].startswith("phony_dim")
    assert undescribed({n: t for n, (_, t) in stages.items()}, {"future_figure": 1.0}) == [
        "ema/nested", "frf/new_output", "frf/new_scalar", "summary/future_figure"]


def test_axes_that_disagree_get_no_scales_rather_than_wrong_ones(tmp_path):
    path = tmp_path / "results.h5"
    frf = _frf_tree(n_loc=5)
    # The camera locations of DIC disagree with the FRFs' rows (4 vs 5): cam_frf keeps no scale.
    stages = {"dic": ("k0", {"positions_m": np.linspace(0.0, 0.4, 4)}), "frf": ("k1", frf)}
    write_results(path, stages, {}, {})
    with h5py.File(path, "r") as h5:
        assert not any(len(d) for d in h5["stages/frf/cam_frf"].dims)
        assert "location" not in h5["stages/frf"]
        assert h5["stages/frf/acc_frf"].dims[1].keys() == ["frequency"]
    f = xr.open_dataset(path, engine="h5netcdf", group="stages/frf", phony_dims="access")
    np.testing.assert_array_equal(f["frequency"], frf["freq"])
    assert_same_tree(read_stage(path, "frf", "k1"), frf, "frf")


def test_a_dimension_named_like_an_output_is_left_out(tmp_path):
    path = tmp_path / "results.h5"
    frf = {**_frf_tree(), "frequency": np.arange(3.0)}   # an output that takes the dimension's name
    write_results(path, {"frf": ("k1", frf)}, {}, {})
    assert_same_tree(read_stage(path, "frf", "k1"), frf, "frf")
    with h5py.File(path, "r") as h5:
        assert h5["stages/frf/frequency"].attrs.get(ROLE_ATTRIBUTE) is None     # the output, untouched
        assert not any(len(d) for d in h5["stages/frf/freq"].dims)


def test_shape_units_follow_their_scaling(tmp_path):
    path = tmp_path / "results.h5"
    ema = {"frequencies_hz": np.array([10.0]), "acc_shapes": np.ones((1, 2)), "acc_scaling": "mass-normalised",
           "roving_shapes": np.ones((1, 3)), "roving_scaling": "something else"}
    write_results(path, {"ema": ("k", ema)}, {}, {})
    with h5py.File(path, "r") as h5:
        assert h5["stages/ema/acc_shapes"].attrs["units"] == "kg^-1/2"
        assert "units" not in h5["stages/ema/roving_shapes"].attrs        # an unknown scaling: no units
        assert h5["stages/ema/roving_shapes"].attrs["long_name"]


@pytest.mark.parametrize("tree, name", [({"x": np.ones(2), "units_of": "{}"}, "units_of"),
                                        ({"key": "mine"}, "key"),
                                        ({"camera": {"units_of": 1.0}}, "units_of")])
def test_reserved_names_are_refused(tmp_path, tree, name):
    with pytest.raises(ArgumentError, match=f"'{name}' is reserved"):
        write_results(tmp_path / "results.h5", {"update": ("k", tree)}, {}, {})
    assert not (tmp_path / "results.h5").exists()


def test_a_file_of_schema_1_0_still_reads(tmp_path):
    # Written as before units and scales: the stage cache of an earlier run keeps working.
    path = tmp_path / "results.h5"
    frf = _frf_tree()
    with h5py.File(path, "w") as h5:
        h5.attrs["schema_version"] = "1.0"
        stage = h5.create_group("stages/frf")
        stage.attrs["key"] = "k1"
        write_tree(stage, frf)
        h5.create_group("summary").attrs["frequencies_hz"] = np.array([1.0])
    assert_same_tree(read_stage(path, "frf", "k1"), frf, "frf")
    np.testing.assert_array_equal(read_summary(path)["frequencies_hz"], [1.0])
