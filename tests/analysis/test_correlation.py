"""MAC, modal scale factor and MAC pairing on beam shapes with known answers."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.updating import auto_mac, mac, msf, pair_modes
from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.fe import Beam


@pytest.fixture(scope="module")
def shapes():
    b = Beam(length=0.5, n_elements=100, E=180e9, height=0.015, width=0.01, density=7400.0, theory="euler")
    x = np.linspace(0, 0.5, 200)
    return b.deflection_at(b.modes(6), x)


def test_mac_of_scaled_copies_is_one_and_of_orthogonal_vectors_zero(rng):
    a = rng.standard_normal((3, 50))
    m = mac(a, np.array([-2.5, 7.0, 1e-3])[:, None] * a)
    np.testing.assert_allclose(np.diag(m), 1.0, rtol=1e-12)
    e = np.eye(4)
    np.testing.assert_allclose(mac(e, e), np.eye(4))
    # Complex shapes: a complex factor leaves MAC at 1.
    c = a + 1j * rng.standard_normal((3, 50))
    np.testing.assert_allclose(np.diag(mac(c, (0.3 - 2j) * c)), 1.0, rtol=1e-12)


def test_auto_mac_full_field_is_diagonal_and_few_points_alias(shapes):
    full = auto_mac(shapes)
    assert np.abs(full - np.eye(6)).max() < 0.1
    sparse = auto_mac(shapes[:, [10, 100, 190]])          # 3 points cannot tell 6 modes apart
    off = sparse[~np.eye(6, dtype=bool)]
    assert off.max() > 0.5


def test_msf_scales_measured_onto_numerical_and_fixes_sign(shapes, rng):
    scale = np.array([-3.0, 0.5, 2.0, -0.01, 10.0, 1.0])
    measured = shapes / scale[:, None]
    s = msf(measured, shapes)
    np.testing.assert_allclose(s, scale, rtol=1e-12)
    np.testing.assert_allclose(s[:, None] * measured, shapes, atol=1e-12)
    # With noise, the MSF is the least-squares scale: the residual is orthogonal to measured.
    noisy = measured + 0.01 * rng.standard_normal(measured.shape)
    s = msf(noisy, shapes)
    np.testing.assert_allclose(np.sum((shapes - s[:, None] * noisy) * noisy, axis=1), 0,
                               atol=1e-10)
    # The direction matters: msf(numerical, measured) scales the other way.
    np.testing.assert_allclose(msf(shapes, measured), 1 / scale, rtol=1e-12)


def test_pair_modes_finds_the_partner_not_the_order(shapes, rng):
    order = np.array([3, 0, 4, 1])
    measured = -2.0 * shapes[order] + 0.02 * rng.standard_normal((4, shapes.shape[1]))
    mi, ni = pair_modes(measured, shapes, threshold=0.9)
    np.testing.assert_array_equal(mi, np.arange(4))
    np.testing.assert_array_equal(ni, order)


def test_pair_modes_names_the_mode_that_pairs_with_nothing(shapes, rng):
    measured = shapes[[0, 1, 2]].copy()
    measured[1] = rng.standard_normal(shapes.shape[1])       # noise, like nothing in the model
    with pytest.raises(AnalysisError, match="measured mode 1 pairs with no numerical mode"):
        pair_modes(measured, shapes, threshold=0.8)
    with pytest.raises(AnalysisError, match="bending 2 pairs"):
        pair_modes(measured, shapes, labels=["bending 1", "bending 2", "bending 3"])
    with pytest.raises(AnalysisError, match="only 2 numerical"):
        pair_modes(shapes[:3], shapes[:2])


def test_bad_shapes_are_refused(shapes):
    with pytest.raises(ArgumentError, match="locations"):
        mac(shapes, shapes[:, :10])
    bad = shapes.copy()
    bad[0, 3] = np.nan
    with pytest.raises(ArgumentError, match="NaN"):
        mac(bad, shapes)
    with pytest.raises(AnalysisError, match="zero"):
        msf(np.zeros((1, 200)), shapes[:1])
    with pytest.raises(ArgumentError, match="paired"):
        msf(shapes[:2], shapes[:3])
    with pytest.raises(ArgumentError, match="threshold"):
        pair_modes(shapes, shapes, threshold=1.5)
