"""UFF export of FRFs (dataset 58) and mode shapes (dataset 55), read back with pyuff."""
from __future__ import annotations

import numpy as np
import pytest

from analysis.errors import AnalysisError, ArgumentError
from analysis.pipeline import read_uff, write_frf_uff, write_shapes_uff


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
