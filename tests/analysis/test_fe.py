"""FE beam: frequencies against closed-form beam theory, conditioning, attachments, shapes."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

from fullfield.analysis.errors import ArgumentError
from fullfield.analysis.fe import Beam, Modes, PointMass, Spring

E, RHO, LENGTH, H, B = 180e9, 7400.0, 0.5, 0.015, 0.010
AREA, INERTIA = B * H, B * H**3 / 12


def beam(n=100, **kw) -> Beam:
    args = dict(length=LENGTH, n_elements=n, E=E, height=H, width=B, density=RHO, theory="euler")
    args.update(kw)
    return Beam(**args)


def roots(f, guesses):
    return np.array([brentq(f, g - 0.3, g + 0.3, xtol=1e-15) for g in guesses])


def euler_eigenvalues(beta_l):
    return (beta_l / LENGTH) ** 4 * E * INERTIA / (RHO * AREA)


FREE_FREE = roots(lambda x: np.cos(x) * np.cosh(x) - 1.0, (np.arange(1, 6) + 0.5) * np.pi)
CANTILEVER = roots(lambda x: np.cos(x) * np.cosh(x) + 1.0, [1.875, 4.694, 7.855, 10.996, 14.137])


def test_free_free_euler_matches_beam_theory():
    modes = beam(200).modes(5)
    assert isinstance(modes, Modes)
    np.testing.assert_allclose(modes.eigenvalues, euler_eigenvalues(FREE_FREE), rtol=1e-7)
    np.testing.assert_allclose(modes.frequencies, np.sqrt(modes.eigenvalues) / (2 * np.pi))


def test_lambda1_at_10000_elements_is_mesh_converged():
    # The discretisation error at 10 000 elements is ~1e-15: what remains is round-off, which a
    # shift-invert of K - sigma M would make ~1e-3 or a failure (METHOD.md Sec. 7).
    modes = beam(10_000).modes(3)
    np.testing.assert_allclose(modes.eigenvalues, euler_eigenvalues(FREE_FREE[:3]), rtol=1e-11)


@pytest.mark.parametrize("supports, beta_l", [
    ("pinned", np.arange(1, 6) * np.pi),
    ("clamped-free", CANTILEVER),
    ("free-clamped", CANTILEVER),
    ("clamped", roots(lambda x: np.cos(x) * np.cosh(x) - 1.0, (np.arange(1, 6) + 0.5) * np.pi)),
])
def test_supported_euler_matches_beam_theory(supports, beta_l):
    modes = beam(200, supports=supports).modes(5)
    np.testing.assert_allclose(modes.eigenvalues, euler_eigenvalues(beta_l), rtol=2e-7)
    held = beam(200, supports=supports).constrained_dofs
    assert np.all(modes.shapes[:, held] == 0)


def timoshenko_pinned(h, n_modes):
    """Closed-form eigenvalues of a simply supported Timoshenko beam with rotary inertia."""
    nu, kappa = 0.3, 5 / 6
    area, inertia, g = B * h, B * h**3 / 12, E / (2 * (1 + nu))
    out = []
    for k in np.arange(1, n_modes + 1) * np.pi / LENGTH:
        kga = kappa * g * area
        c2 = RHO * area * RHO * inertia
        c1 = -(RHO * area * (E * inertia * k**2 + kga) + kga * k**2 * RHO * inertia)
        c0 = kga * k**2 * (E * inertia * k**2 + kga) - (kga * k) ** 2
        out.append(np.min(np.roots([c2, c1, c0])))
    return np.array(out)


def test_timoshenko_pinned_converges_to_closed_form():
    # A deep beam (h / L = 0.1): shear and rotary inertia lower mode 5 by ~44 %.
    exact = timoshenko_pinned(0.05, 5)
    errors = []
    for n in (100, 200):
        lam = beam(n, height=0.05, theory="timoshenko", supports="pinned").modes(5).eigenvalues
        errors.append(np.abs(lam / exact - 1))
    assert errors[1].max() < 2e-4
    # Second-order convergence (constant shear strain per element), clearly converging.
    np.testing.assert_allclose(errors[0] / errors[1], 4.0, rtol=0.05)


def test_timoshenko_free_free_matches_dense_solution_with_point_mass():
    b = beam(40, height=0.05, theory="timoshenko", point_masses=(PointMass(0.1234, 0.004),))
    k, m = (a.toarray() for a in b.full_matrices())
    dense = sla.eigh(k, m, eigvals_only=True)
    assert abs(dense[:2]).max() < 1e-6 * dense[2]          # two rigid-body modes
    np.testing.assert_allclose(b.modes(5).eigenvalues, dense[2:7], rtol=1e-10)


@pytest.mark.parametrize("theory", ["euler", "timoshenko"])
def test_modes_are_mass_normalised_and_free_of_rigid_body_motion(theory):
    b = beam(150, theory=theory, point_masses=(PointMass(0.07, 0.004), PointMass(0.3, 0.004)))
    modes = b.modes(6)
    k, m = b.full_matrices()
    s = modes.shapes.T
    np.testing.assert_allclose(s.T @ (m @ s), np.eye(6), atol=1e-12)
    r = b.rigid_body_modes()
    assert np.abs(r.T @ (m @ s)).max() < 1e-12
    np.testing.assert_allclose(r.T @ (m @ r), np.eye(2), atol=1e-12)
    resid = k @ s - (m @ s) * modes.eigenvalues
    assert np.abs(resid).max() < 1e-7 * np.abs((m @ s) * modes.eigenvalues).max()


def test_flexibility_inverts_stiffness_on_elastic_subspace(rng):
    for theory in ("euler", "timoshenko"):
        b = beam(30, theory=theory, height=rng.uniform(0.01, 0.02, 30),
                 E=rng.uniform(150e9, 200e9, 30), point_masses=(PointMass(0.2, 0.01),))
        k, m = (a.toarray() for a in b.full_matrices())
        f = rng.standard_normal((b.n_dof, 3))
        u = b.flexibility(f)
        r = b.rigid_body_modes()
        np.testing.assert_allclose(k @ u, f - m @ r @ (r.T @ f), atol=1e-9 * np.abs(f).max())
        assert np.abs(r.T @ m @ u).max() < 1e-12 * np.abs(u).max()
        g = b.flexibility(np.eye(b.n_dof))
        np.testing.assert_allclose(g, g.T, atol=1e-12 * np.abs(g).max())


def test_point_mass_adds_its_mass_anywhere():
    b0 = beam(20)
    b1 = beam(20, point_masses=(PointMass(0.1234, 0.05),))     # inside element 4
    m0, m1 = b0.full_matrices()[1], b1.full_matrices()[1]
    t = np.zeros(b0.n_dof)
    t[0::2] = 1.0                                               # rigid translation
    assert t @ (m1 @ t) - t @ (m0 @ t) == pytest.approx(0.05, rel=1e-12)
    assert b1.total_mass == pytest.approx(RHO * AREA * LENGTH + 0.05)
    # A mass between nodes converges to the same frequencies as a mass on a node there.
    on_node = beam(1000, point_masses=(PointMass(0.125, 0.05),)).modes(4).eigenvalues
    between = beam(999, point_masses=(PointMass(0.125, 0.05),)).modes(4).eigenvalues
    np.testing.assert_allclose(between, on_node, rtol=1e-6)
    assert np.all(on_node < beam(1000).modes(4).eigenvalues)


def test_stiff_springs_reproduce_pinned_supports():
    springs = (Spring(0.0, stiffness=1e13), Spring(LENGTH, stiffness=1e13))
    lam = beam(100, springs=springs).modes(3).eigenvalues
    np.testing.assert_allclose(lam, beam(100, supports="pinned").modes(3).eigenvalues, rtol=1e-6)
    rot = beam(100, supports="pinned-free", springs=(Spring(0.0, rotational_stiffness=1e12),))
    np.testing.assert_allclose(rot.modes(2).eigenvalues, euler_eigenvalues(CANTILEVER[:2]),
                               rtol=1e-5)


def test_deflection_at_any_position_follows_shape_functions():
    b = beam(10)
    modes = b.modes(3)
    np.testing.assert_allclose(b.deflection_at(modes, b.node_positions), modes.deflection,
                               atol=1e-14)
    # A cubic w(x) with its slope at the nodes is reproduced exactly between nodes.
    x = b.node_positions
    c = np.array([0.3, -1.0, 2.0, 5.0])
    w = np.polyval(c, x)
    dof = np.empty(b.n_dof)
    dof[0::2], dof[1::2] = w, np.polyval(np.polyder(c), x)
    xq = np.linspace(0, LENGTH, 77)
    np.testing.assert_allclose(b.deflection_at(dof[None], xq)[0], np.polyval(c, xq), atol=1e-13)
    # A fine mesh's shapes at off-node points agree with a coarser one's.
    fine = beam(1000).modes(3)
    coarse_at = b.deflection_at(modes, xq)
    fine_at = beam(1000).deflection_at(fine, xq)
    np.testing.assert_allclose(coarse_at, fine_at, atol=2e-3 * np.abs(fine_at).max())


def test_per_element_arrays_and_with_parameters():
    e = np.full(50, E)
    e[20:25] = E / 5
    b = beam(50, E=e)
    assert b.E.shape == (50,)
    c = b.with_parameters(E=E)
    assert np.all(c.E == E) and np.all(b.E[20:25] == E / 5)
    assert np.all(c.modes(2).eigenvalues > b.modes(2).eigenvalues)
    np.testing.assert_allclose(c.modes(3).eigenvalues, beam(50).modes(3).eigenvalues)


@pytest.mark.parametrize("kwargs, words", [
    (dict(E=-1.0), "E of element 0"),
    (dict(height=np.ones(3)), "shape (10,)"),
    (dict(density=np.nan), "density"),
    (dict(supports="hinged"), "supports"),
    (dict(supports="pinned-free"), "mechanism"),
    (dict(theory="rayleigh"), "theory"),
    (dict(point_masses=(PointMass(0.6, 0.01),)), "outside the beam"),
    (dict(springs=(Spring(0.123, rotational_stiffness=1.0),)), "not at a node"),
    (dict(n_elements=0), "n_elements"),
])
def test_bad_input_is_refused_with_a_clear_error(kwargs, words):
    with pytest.raises(ArgumentError, match=words.replace("(", r"\(").replace(")", r"\)")):
        beam(10, **kwargs)


def test_bad_requests_are_refused():
    b = beam(10)
    with pytest.raises(ArgumentError, match="modes"):
        b.modes(40)
    with pytest.raises(ArgumentError, match="outside"):
        b.deflection_at(b.modes(2), [0.1, 0.7])
    with pytest.raises(ArgumentError, match="unknown"):
        b.with_parameters(youngs=1.0)
    with pytest.raises(ArgumentError, match="flexibility"):
        beam(10, supports="pinned").flexibility(np.zeros(22))
