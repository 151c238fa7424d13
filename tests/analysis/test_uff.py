"""UFF export of FRFs (dataset 58) and mode shapes (dataset 55), read back with pyuff.

A run's export (`write_run_uff`) is read back with pyuff itself, the reader a modal engineer
uses, field by field: units (164), nodes (2411), FRFs (58) and shapes (55).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import pyuff

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.pipeline import read_uff, write_frf_uff, write_run_uff, write_shapes_uff
from fullfield.analysis.pipeline.outputs import DicOutput, EmaOutput, FrfOutput
from fullfield.analysis.pipeline.uff_export import HIT_NODE
from fullfield.drivers.storage.fileset import FileSet


def test_frfs_round_trip_through_dataset_58(tmp_path, rng):
    freq = np.arange(0.0, 2000.5, 0.5)
    frf = rng.standard_normal((3, freq.size)) + 1j * rng.standard_normal((3, freq.size))
    path = tmp_path / "frf.uff"
    write_frf_uff(path, frf, freq, kind="accelerance", response_nodes=[11, 12, 13], reference_node=11)
    sets = read_uff(path)
    assert [s["type"] for s in sets] == [58, 58, 58]
    for j, s in enumerate(sets):
        assert s["func_type"] == 4 and s["rsp_node"] == 11 + j and s["ref_node"] == 11
        assert s["ordinate_spec_data_type"] == 12 and s["orddenom_spec_data_type"] == 13
        assert np.allclose(s["x"], freq)
        assert np.allclose(s["data"], frf[j], rtol=1e-10, atol=1e-12)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_shapes_round_trip_through_dataset_55(tmp_path, rng):
    shapes = rng.standard_normal((4, 50))
    freqs = np.array([120.0, 331.0, 648.0, 1072.0])
    damp = np.array([0.0015, 0.003, 0.005, 0.008])
    path = tmp_path / "modes.uff"
    write_shapes_uff(path, shapes, freqs, damp, nodes=np.arange(101, 151), direction=2,
                     description="mass-normalised")
    sets = read_uff(path)
    assert [s["type"] for s in sets] == [55] * 4
    for r, s in enumerate(sets):
        assert s["analysis_type"] == 2 and s["mode_n"] == r + 1
        assert s["freq"] == pytest.approx(freqs[r]) and s["modal_damp_vis"] == pytest.approx(damp[r])
        assert np.array_equal(s["node_nums"], np.arange(101, 151))
        # Dataset 55 stores values as 13.5e: 6 significant digits.
        assert np.allclose(s["r2"], shapes[r], rtol=1e-5, atol=1e-6)
        assert np.allclose(s["r1"], 0) and np.allclose(s["r3"], 0)
        assert s["id1"].strip() == "mass-normalised"


def test_export_refuses_what_it_cannot_write(tmp_path):
    freq = np.array([0.0, 1.0, 3.0])
    with pytest.raises(ArgumentError, match="equally spaced"):
        write_frf_uff(tmp_path / "a.uff", np.ones((1, 3), complex), freq, kind="receptance")
    with pytest.raises(ArgumentError, match="NaN"):
        write_frf_uff(tmp_path / "a.uff", np.full((1, 3), np.nan, complex), np.arange(3.0), kind="receptance")
    with pytest.raises(ArgumentError, match="kind"):
        write_frf_uff(tmp_path / "a.uff", np.ones((1, 3), complex), np.arange(3.0), kind="compliance")
    with pytest.raises(ArgumentError, match="real normal modes"):
        write_shapes_uff(tmp_path / "b.uff", np.ones((1, 3), complex), np.array([1.0]))
    with pytest.raises(ArgumentError, match="node numbers"):
        write_shapes_uff(tmp_path / "b.uff", np.ones((1, 3)), np.array([1.0]), nodes=[1, 2])
    assert not any(tmp_path.iterdir())
    with pytest.raises(AnalysisError, match="cannot read"):
        (tmp_path / "bad.uff").write_text("not a uff file\n")
        read_uff(tmp_path / "bad.uff")


# --- A run's export: units, nodes, one numbering for every file ------------------------------------------
RUN_FILES = ("camera_frf.uff", "accelerometer_frf.uff", "camera_shapes.uff", "accelerometer_shapes.uff")
CAM_X = np.linspace(0.0189, 0.4811, 12)    # camera points along the beam, m
ACC_X = np.array([0.1, 0.3])               # the accelerometers, m


def _stage_outputs(rng, *, force_position=0.1, scaling="mass-normalised"):
    """Small synthetic outputs of the frf, ema and dic stages, with the keys the stages write."""
    freq = np.arange(10.0, 1000.1, 2.5)
    frf = {"freq": freq,
           "cam_frf": rng.standard_normal((CAM_X.size, freq.size)) + 1j * rng.standard_normal((CAM_X.size, freq.size)),
           "acc_frf": rng.standard_normal((ACC_X.size, freq.size)) + 1j * rng.standard_normal((ACC_X.size, freq.size)),
           "acc_positions": ACC_X, "acc_names": "acc1,acc2", "force_position": force_position}
    ema = {"camera_shapes": rng.uniform(-1, 1, (3, CAM_X.size)), "acc_shapes": rng.uniform(-5, 5, (3, ACC_X.size)),
           "acc_scaling": scaling, "frequencies_hz": np.array([212.0, 584.5, 1145.0]),
           "damping_ratio": np.array([0.002, 0.004, 0.006])}
    return frf, ema, {"positions_m": CAM_X}


def _typed(frf, ema, dic):
    """The stages' dataclasses of the small dict outputs; what the export does not read is empty."""
    def make(cls, given):
        filler = {f.name: (np.zeros(0) if f.type.startswith("np.") or f.type == "Record" else
                           "" if f.type == "str" else 0.0)
                  for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING and f.name not in given}
        return cls(**given, **filler)
    return make(FrfOutput, frf), make(EmaOutput, ema), make(DicOutput, dic)


def _export(tmp_path, frf, ema, dic):
    fs = FileSet(tmp_path)
    numbering = write_run_uff(fs, *_typed(frf, ema, dic))
    fs.publish()
    return numbering, {name: pyuff.UFF(str(tmp_path / name)).read_sets() for name in RUN_FILES}


def _geometry(sets) -> dict[int, tuple[float, float, float]]:
    (nodes,) = [s for s in sets if s["type"] == 2411]
    return {int(n): (x, y, z) for n, x, y, z in zip(nodes["node_nums"], nodes["x"], nodes["y"], nodes["z"])}


def test_run_export_reads_back_whole_with_pyuff(tmp_path, rng):
    frf, ema, dic = _stage_outputs(rng)
    numbering, files = _export(tmp_path, frf, ema, dic)
    cam_nodes, acc_nodes = list(range(10001, 10013)), [20001, 20002]
    assert numbering["camera"].tolist() == cam_nodes and numbering["accelerometer"].tolist() == acc_nodes
    assert numbering["hit"].tolist() == [20001]  # the hit at 100 mm is the accelerometer there: the driving point
    for name, sets in files.items():
        # Units first, then the nodes, then the data: each file reads whole by itself.
        data_type = 58 if name.endswith("frf.uff") else 55
        assert [s["type"] for s in sets] == [164, 2411] + [data_type] * (len(sets) - 2), name
        units = sets[0]
        assert units["units_code"] == 1 and units["units_description"] == "SI: Meter (newton)"
        assert (units["length"], units["force"], units["temp"], units["temp_offset"]) == (1.0, 1.0, 1.0, 0.0)
        nodes = sets[1]
        assert np.array_equal(nodes["def_cs"], np.zeros(len(nodes["node_nums"])))
        assert np.array_equal(nodes["disp_cs"], np.zeros(len(nodes["node_nums"])))

    cam = files["camera_frf.uff"]
    # Camera points on the face's centre line (y = z = 0) at their positions; the hit's node with them.
    assert _geometry(cam) == {**{n: (x, 0.0, 0.0) for n, x in zip(cam_nodes, CAM_X)}, 20001: (0.1, 0.0, 0.0)}
    for j, s in enumerate(cam[2:]):
        assert (s["rsp_node"], s["rsp_dir"], s["ref_node"], s["ref_dir"]) == (cam_nodes[j], 2, 20001, 2)
        assert (s["rsp_ent_name"], s["ref_ent_name"]) == ("camera", "hammer")
        assert s["ordinate_spec_data_type"] == 8 and s["ordinate_axis_units_lab"] == "m"
        assert "node 20001 +y, at accelerometer acc1" in s["id3"]
        np.testing.assert_allclose(s["x"], frf["freq"])
        np.testing.assert_allclose(s["data"], frf["cam_frf"][j], rtol=1e-10)  # ASCII: 12 digits
    assert len(cam) - 2 == CAM_X.size

    acc = files["accelerometer_frf.uff"]
    assert _geometry(acc) == {20001: (0.1, 0.0, 0.0), 20002: (0.3, 0.0, 0.0)}
    assert [(s["rsp_ent_name"], s["rsp_node"], s["ref_node"], s["ref_dir"]) for s in acc[2:]] == \
        [("acc1", 20001, 20001, 2), ("acc2", 20002, 20001, 2)]
    assert all(s["ordinate_spec_data_type"] == 12 for s in acc[2:])
    np.testing.assert_allclose([s["data"] for s in acc[2:]], frf["acc_frf"], rtol=1e-10)

    shapes = files["camera_shapes.uff"]
    assert _geometry(shapes) == {n: (x, 0.0, 0.0) for n, x in zip(cam_nodes, CAM_X)}
    for r, s in enumerate(shapes[2:]):
        assert np.array_equal(s["node_nums"], cam_nodes) and s["mode_n"] == r + 1
        assert s["modal_m"] == 0.0 and s["freq"] == pytest.approx(ema["frequencies_hz"][r])
        assert s["modal_damp_vis"] == pytest.approx(ema["damping_ratio"][r])
        assert "unit-max" in s["id1"] and s["id3"].startswith("unit-max: largest |phi| of each mode 1")
        np.testing.assert_allclose(s["r2"], ema["camera_shapes"][r], rtol=1e-5, atol=1e-6)
        assert np.all(s["r1"] == 0) and np.all(s["r3"] == 0)

    shapes = files["accelerometer_shapes.uff"]
    assert _geometry(shapes) == {20001: (0.1, 0.0, 0.0), 20002: (0.3, 0.0, 0.0)}
    assert len(shapes) - 2 == 3
    for r, s in enumerate(shapes[2:]):
        assert np.array_equal(s["node_nums"], acc_nodes)
        assert s["modal_m"] == 1.0  # unit modal mass, kg: the shapes are mass-normalised
        assert "mass-normalised" in s["id1"] and s["id3"] == "mass-normalised: phi in kg^-1/2, modal mass 1 kg"
        np.testing.assert_allclose(s["r2"], ema["acc_shapes"][r], rtol=1e-5)


def test_one_node_number_is_one_point_in_every_file_of_a_run(tmp_path, rng):
    frf, ema, dic = _stage_outputs(rng, force_position=0.25)
    numbering, files = _export(tmp_path, frf, ema, dic)
    seen: dict[int, tuple] = {}
    for name, sets in files.items():
        geometry = _geometry(sets)
        for node, xyz in geometry.items():
            assert seen.setdefault(node, xyz) == xyz, f"{name}: node {node} moved"
        # Every node a record names has its coordinates in the same file.
        named = {n for s in sets[2:] for n in ((s["rsp_node"], s["ref_node"]) if s["type"] == 58 else s["node_nums"])}
        assert named == set(geometry), name
    # Camera, accelerometer and hit numbers never collide, and the returned table is the files' union.
    assert len(seen) == CAM_X.size + ACC_X.size + 1
    assert {int(row[0]): tuple(row[1:]) for row in numbering["coordinates"]} == seen
    assert numbering["hit"].tolist() == [HIT_NODE] and seen[HIT_NODE] == (0.25, 0.0, 0.0)


def test_hit_away_from_the_accelerometers_is_its_own_node_with_unit_max_shapes(tmp_path, rng):
    frf, ema, dic = _stage_outputs(rng, force_position=0.25, scaling="unit-max")
    _, files = _export(tmp_path, frf, ema, dic)
    for name in ("camera_frf.uff", "accelerometer_frf.uff"):
        assert _geometry(files[name])[HIT_NODE] == (0.25, 0.0, 0.0)
        assert {(s["ref_node"], s["ref_dir"]) for s in files[name][2:]} == {(HIT_NODE, 2)}
        assert all("node 30001 +y, at x = 250.0 mm" in s["id3"] for s in files[name][2:])
    assert HIT_NODE not in _geometry(files["camera_shapes.uff"])
    for s in files["accelerometer_shapes.uff"][2:]:
        assert s["modal_m"] == 0.0 and "unit-max" in s["id1"] and s["id3"].startswith("unit-max")


def test_unknown_hit_position_names_the_reference_without_coordinates(tmp_path, rng):
    frf, ema, dic = _stage_outputs(rng, force_position=float("nan"), scaling="unit-max")
    numbering, files = _export(tmp_path, frf, ema, dic)
    assert numbering["hit"].tolist() == [HIT_NODE] and HIT_NODE not in numbering["coordinates"][:, 0]
    for name, sets in files.items():
        assert HIT_NODE not in _geometry(sets), name  # no node at a guessed place
        assert all("hit position unknown" in (s["id3"] + s["id4"]) for s in sets[2:]), name
    for name in ("camera_frf.uff", "accelerometer_frf.uff"):
        assert {s["ref_node"] for s in files[name][2:]} == {HIT_NODE}


@pytest.mark.parametrize("change, match", [
    (lambda f, e, d: d.update(positions_m=CAM_X[:-1]), "11 camera positions for 12 FRFs"),
    (lambda f, e, d: f.update(acc_names="acc1"), "1 accelerometer names for 2"),
    (lambda f, e, d: e.update(acc_scaling="unit-norm"), "scaling 'unit-norm' is unknown"),
    (lambda f, e, d: e.update(damping_ratio=e["damping_ratio"][:2]), "damping"),
    (lambda f, e, d: f.update(acc_positions=np.array([0.1, np.nan])), "NaN"),
    (lambda f, e, d: f["acc_frf"].__setitem__((1, 0), np.nan), "NaN"),
    (lambda f, e, d: e.update(camera_shapes=e["camera_shapes"][:, :5]), "shapes at 5 camera"),
])
def test_run_export_refuses_inconsistent_outputs_before_writing(tmp_path, rng, change, match):
    frf, ema, dic = _stage_outputs(rng)
    change(frf, ema, dic)
    with pytest.raises(ArgumentError, match=match):
        write_run_uff(FileSet(tmp_path), *_typed(frf, ema, dic))
    assert not any(tmp_path.iterdir())  # not one file begun


def test_geometry_records_come_first_and_cover_the_responses(tmp_path):
    freq = np.arange(1.0, 11.0)
    geometry = {7: (0.0, 0.0, 0.0), 8: (0.5, 0.0, 0.0)}
    path = tmp_path / "g.uff"
    write_frf_uff(path, np.ones((2, 10), complex), freq, kind="mobility", response_nodes=[7, 8], reference_node=9,
                  geometry=geometry, notes=["reference 9 has no coordinates"])
    sets = read_uff(path)
    assert [s["type"] for s in sets] == [164, 2411, 58, 58]
    assert np.array_equal(sets[1]["node_nums"], [7, 8]) and np.array_equal(sets[1]["x"], [0.0, 0.5])
    assert sets[2]["id3"] == "reference 9 has no coordinates" and sets[2]["ref_node"] == 9
    with pytest.raises(ArgumentError, match=r"nodes \[8\] have no coordinates"):
        write_shapes_uff(tmp_path / "s.uff", np.ones((1, 2)), np.array([5.0]), nodes=[7, 8], geometry={7: (0, 0, 0)})
    with pytest.raises(ArgumentError, match="room for 3"):
        write_shapes_uff(tmp_path / "s.uff", np.ones((1, 2)), np.array([5.0]), notes=["a", "b", "c", "d"])
    with pytest.raises(ArgumentError, match=r"\(x, y, z\)"):
        write_frf_uff(tmp_path / "s.uff", np.ones((1, 10), complex), freq, kind="receptance",
                      geometry={1: (0.0, 0.0)})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.uff"]
