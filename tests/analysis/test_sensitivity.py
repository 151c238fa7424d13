"""Analytic eigenvalue and mode-shape sensitivities against finite differences."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.errors import ArgumentError
from fullfield.analysis.fe import Beam, PointMass
from fullfield.analysis.updating.sensitivity import (element_derivatives, finite_difference_sensitivity,
                                  modal_sensitivity)


def rough_beam(rng, theory, n=40, supports="free-free"):
    return Beam(length=0.5, n_elements=n, E=rng.uniform(150e9, 200e9, n),
                height=rng.uniform(0.012, 0.018, n), width=0.010, density=7400.0, theory=theory,
                point_masses=(PointMass(0.1234, 0.004), PointMass(0.3, 0.004)), supports=supports)


@pytest.mark.parametrize("theory", ["euler", "timoshenko"])
@pytest.mark.parametrize("kind", ["E", "height"])
def test_analytic_matches_finite_differences(rng, theory, kind):
    b = rough_beam(rng, theory)
    x = np.sort(rng.uniform(0, 0.5, 37))                 # off-node camera points
    an = modal_sensitivity(b, b.modes(5), x, kind)
    fd = finite_difference_sensitivity(b, x, kind, 5, relative_step=1e-5)
    scale_l = np.abs(fd.eigenvalues).max(axis=1, keepdims=True)
    scale_w = np.abs(fd.deflections).max(axis=(1, 2), keepdims=True)
    assert np.abs(an.eigenvalues - fd.eigenvalues).max() < 1e-5 * scale_l.min()
    assert np.all(np.abs(an.deflections - fd.deflections) < 1e-5 * scale_w)


def test_supported_beam_sensitivities_match_finite_differences(rng):
    # Shift-invert solutions of a cantilever are less exact than the free-free flexibility,
    # so the differences need a larger step (truncation ~1e-6 at 1e-3).
    b = rough_beam(rng, "euler", supports="clamped-free")
    x = np.linspace(0, 0.5, 21)
    an = modal_sensitivity(b, b.modes(4), x, "E")
    fd = finite_difference_sensitivity(b, x, "E", 4, relative_step=1e-3)
    scale_w = np.abs(fd.deflections).max(axis=(1, 2), keepdims=True)
    assert np.all(np.abs(an.deflections - fd.deflections) < 2e-5 * scale_w)
    np.testing.assert_allclose(an.eigenvalues, fd.eigenvalues, rtol=1e-5,
                               atol=1e-5 * np.abs(fd.eigenvalues).max())


def test_sensitivities_at_999_elements_match_for_sampled_elements(rng):
    b = Beam(length=0.5, n_elements=999, E=180e9, height=0.015, width=0.01, density=7400.0, theory="euler")
    x = np.linspace(0, 0.5, 1000)
    an = modal_sensitivity(b, b.modes(5), x, "E")
    elements = [3, 250, 505, 731]
    fd = finite_difference_sensitivity(b, x, "E", 5, elements=elements, relative_step=1e-4)
    scale = np.abs(an.deflections).max(axis=(1, 2), keepdims=True)
    assert np.all(np.abs(an.deflections[:, :, elements] - fd.deflections[:, :, elements])
                  < 1e-5 * scale)
    np.testing.assert_allclose(an.eigenvalues[:, elements], fd.eigenvalues[:, elements],
                               rtol=1e-5, atol=1e-5 * np.abs(an.eigenvalues).max())
    # Eigenvalue sensitivities sum to lambda / E (K is linear in E, M does not depend on it).
    # Exact to ~1e-12 only because the energies are summed in deformation form.
    np.testing.assert_allclose(an.eigenvalues.sum(axis=1) * 180e9, b.modes(5).eigenvalues,
                               rtol=1e-11)


def test_element_derivatives_are_exact():
    b = Beam(length=0.5, n_elements=5, E=180e9, height=0.015, width=0.01, density=7400.0,
             theory="timoshenko", point_masses=(PointMass(0.13, 0.01),))
    d = element_derivatives(b, "E")
    np.testing.assert_allclose(d.stiffness(), b.element_matrices()[0] / 180e9, rtol=1e-14,
                               atol=1e-14 * np.abs(d.stiffness()).max())
    assert np.all(d.dm == 0)
    d = element_derivatives(b, "height")
    dk, dm = d.stiffness(), d.dm
    h = 1e-7
    kp, mp = b.element_matrices(height=b.height + h)
    km, mm = b.element_matrices(height=b.height - h)
    np.testing.assert_allclose(dk, (kp - km) / (2 * h), rtol=1e-6, atol=1e-6 * np.abs(dk).max())
    np.testing.assert_allclose(dm, (mp - mm) / (2 * h), rtol=1e-6, atol=1e-6 * np.abs(dm).max())
    with pytest.raises(ArgumentError, match="kind"):
        element_derivatives(b, "density")
