"""Elastic modes of a beam: the free-free flexibility operator, or shift-invert when supported.

A free-free beam (the default, and the one of both experiments of the paper) is solved with its
*flexibility operator* on the elastic subspace: for loads orthogonal to the rigid-body modes the
static deflection follows from cumulative sums of the loads (shear force, bending moment,
curvature, rotation, deflection), which for these elements gives the exact finite-element
solution. The rigid-body modes are removed by projection, mass-orthogonally, on both sides, and
the lowest elastic modes are the largest eigenvalues of the symmetric operator
``U F U^T`` (``M = U^T U``). No stiffness matrix is factorised, so there is none of the round-off
of a shift-invert of ``K - sigma M`` that grows as ``n^4`` for Euler-Bernoulli elements
(METHOD.md Sec. 7): ``lambda_1`` stays accurate at 10 000 elements.

A supported or spring-mounted beam has no rigid-body modes; it is solved by shift-invert about
zero of the assembled sparse matrices, refined by two block inverse iterations and a
Rayleigh-Ritz step. That path factorises ``K`` and so carries its round-off (eigenvalues to
about 1e-9 relative at a few hundred elements, worse on fine meshes); the free-free path does
not.

The functions take a beam model (`BeamModel`: what they read of an `analysis.fe.Beam`, its
public properties and matrices) and use nothing else; `Beam.modes`, `Beam.rigid_body_modes` and
`Beam.flexibility` call them and cache what they return. This module imports nothing of
`analysis.fe.beam`: `BeamModel` is the structural type a `Beam` satisfies.
"""
from __future__ import annotations

from typing import Protocol

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fullfield.analysis.errors import AnalysisError
import fullfield.analysis.fe.elements as el

__all__ = ["BeamModel", "flexibility", "free_free_modes", "rigid_body_modes", "supported_modes"]


class BeamModel(Protocol):
    """What the eigen-solvers read of a beam model: an `analysis.fe.Beam` is one.

    The properties and matrices below, as `analysis.fe.Beam` defines them; nothing else of a
    beam is used here.
    """

    @property
    def length(self) -> float:
        """Length of the beam, m."""

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""

    @property
    def n_dof(self) -> int:
        """Number of DOFs, two per node."""

    @property
    def node_positions(self) -> np.ndarray:
        """Node positions from the left end, m, shape (n_nodes,)."""

    @property
    def element_length(self) -> np.ndarray:
        """Element lengths, m, shape (n_elements,)."""

    @property
    def free_dofs(self) -> np.ndarray:
        """DOFs not held by the supports, ascending."""

    @property
    def E(self) -> np.ndarray:  # noqa: N802 (the modulus, as Beam names it)
        """Young's modulus per element, Pa."""

    @property
    def height(self) -> np.ndarray:
        """Section height in the bending plane per element, m."""

    @property
    def width(self) -> np.ndarray:
        """Section width per element, m."""

    @property
    def theory(self) -> str:
        """``"timoshenko"`` or ``"euler"``."""

    @property
    def poisson(self) -> float:
        """Poisson's ratio (Timoshenko only)."""

    @property
    def shear_coefficient(self) -> float:
        """Shear coefficient (Timoshenko only)."""

    def stiffness_matrix(self) -> sp.csr_matrix:
        """Global stiffness on the free DOFs.

        Returns
        -------
        scipy.sparse.csr_matrix, shape (n_free, n_free)
        """

    def mass_matrix(self) -> sp.csr_matrix:
        """Global consistent mass on the free DOFs.

        Returns
        -------
        scipy.sparse.csr_matrix, shape (n_free, n_free)
        """

    def full_matrices(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """Global stiffness and mass on all DOFs (supports not applied).

        Returns
        -------
        stiffness, mass : scipy.sparse.csr_matrix, shape (n_dof, n_dof)
        """

    def rigid_body_modes(self) -> np.ndarray:
        """Mass-orthonormal rigid-body modes of a free-free beam (cached).

        Returns
        -------
        ndarray, shape (n_dof, 2)
        """

    def flexibility(self, loads: np.ndarray) -> np.ndarray:
        """Apply the free-free flexibility operator on the elastic subspace.

        Parameters
        ----------
        loads : ndarray, shape (n_dof,) or (n_dof, k)
            Nodal forces (N) and moments (N m).

        Returns
        -------
        ndarray, same shape as ``loads``
            Deflections (m) and rotations (rad).
        """


def rigid_body_modes(beam: BeamModel) -> np.ndarray:
    """Mass-orthonormal rigid-body modes (translation, rotation about midspan) of a free beam.

    Parameters
    ----------
    beam : BeamModel
        The model (its consistent mass matrix on all DOFs).

    Returns
    -------
    ndarray, shape (n_dof, 2)
        ``R`` with ``R^T M R = I``.
    """
    x = beam.node_positions
    r: np.ndarray = np.zeros((beam.n_dof, 2))
    r[0::2, 0] = 1.0
    r[0::2, 1] = x - 0.5 * beam.length
    r[1::2, 1] = 1.0
    m = beam.full_matrices()[1]
    # Mass-orthonormalise (Gram-Schmidt in the M inner product, twice for accuracy).
    for _ in range(2):
        g = r.T @ (m @ r)
        c = np.linalg.cholesky(g)
        r = np.linalg.solve(c, r.T).T
    return r


def flexibility(beam: BeamModel, loads: np.ndarray, rigid: np.ndarray, mass_rigid: np.ndarray) -> np.ndarray:
    """Apply the free-free flexibility operator on the elastic subspace.

    ``u = P G P^T f`` with ``P = I - R R^T M`` the mass-orthogonal projector off the
    rigid-body modes ``R`` and ``G`` the static solution by cumulative sums: the
    pseudo-inverse of ``K`` that is symmetric and maps into the elastic subspace
    (``K u = P^T f``).

    Parameters
    ----------
    beam : BeamModel
        A free-free beam without springs.
    loads : ndarray, shape (n_dof,) or (n_dof, k)
        Nodal forces (N) and moments (N m).
    rigid : ndarray, shape (n_dof, 2)
        Its mass-orthonormal rigid-body modes ``R`` (:func:`rigid_body_modes`).
    mass_rigid : ndarray, shape (n_dof, 2)
        ``M R``.

    Returns
    -------
    ndarray, same shape as ``loads``
        Deflections (m) and rotations (rad).
    """
    f = np.asarray(loads, dtype=float)
    vec = f.ndim == 1
    if vec:
        f = f[:, None]
    f = f - mass_rigid @ (rigid.T @ f)
    L = beam.element_length[:, None]
    _, inertia = el.section_properties(beam.height, beam.width)
    ei = (beam.E * inertia)[:, None]
    force, moment = f[0::2], f[1::2]
    shear = np.cumsum(force, axis=0)[:-1]                  # sum of forces left of element e
    vl = shear * L
    m_left = np.zeros_like(shear)
    np.cumsum(vl[:-1], axis=0, out=m_left[1:])
    m_left -= np.cumsum(moment[:-1], axis=0)              # bending moment EI w'' at node e+
    k_a = m_left / ei
    k_b = (m_left + vl) / ei
    theta = np.zeros((beam.n_nodes, f.shape[1]))
    np.cumsum(0.5 * L * (k_a + k_b), axis=0, out=theta[1:])
    dw = theta[:-1] * L + L**2 * (2.0 * k_a + k_b) / 6.0
    if beam.theory == "timoshenko":
        area, _ = el.section_properties(beam.height, beam.width)
        g_mod = beam.E / (2.0 * (1.0 + beam.poisson))
        dw -= vl / (beam.shear_coefficient * g_mod * area)[:, None]
    w = np.zeros_like(theta)
    np.cumsum(dw, axis=0, out=w[1:])
    u = np.empty_like(f)
    u[0::2] = w
    u[1::2] = theta
    u -= rigid @ (mass_rigid.T @ u)
    return u[:, 0] if vec else u


def free_free_modes(beam: BeamModel, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The `n` lowest elastic modes of a free-free beam, from its flexibility operator.

    Parameters
    ----------
    beam : BeamModel
        A free-free beam without springs.
    n : int
        Number of modes.

    Returns
    -------
    eigenvalues : ndarray, shape (n,)
        ``omega^2``, (rad/s)^2, ascending.
    shapes : ndarray, shape (n, n_dof)
        Mass-normalised, mass-orthogonal to the rigid-body modes.

    Raises
    ------
    AnalysisError
        When the operator is not positive (not a proper free-free beam).
    """
    m = beam.full_matrices()[1]
    ab = np.zeros((4, beam.n_dof))
    for k in range(4):
        ab[3 - k, k:] = m.diagonal(k)
    u_chol = sla.cholesky_banded(ab, lower=False)           # M = U^T U

    def u_mul(y):       # U y
        out = u_chol[3][:, None] * y
        for k in range(1, 4):
            out[:-k] += u_chol[3 - k, k:][:, None] * y[k:]
        return out

    def ut_mul(y):      # U^T y
        out = u_chol[3][:, None] * y
        for k in range(1, 4):
            out[k:] += u_chol[3 - k, k:][:, None] * y[:-k]
        return out

    def matmat(y):
        y = np.asarray(y).reshape(beam.n_dof, -1)
        return u_mul(beam.flexibility(ut_mul(y)))

    op = spla.LinearOperator((beam.n_dof, beam.n_dof), matvec=matmat, matmat=matmat,
                             rmatvec=matmat, dtype=float)
    ncv = min(beam.n_dof - 1, max(2 * n + 8, 24))
    v0 = np.random.default_rng(0).standard_normal(beam.n_dof)   # fixed start: repeatable
    theta, y = spla.eigsh(op, k=n, which="LA", ncv=ncv, tol=0.0, v0=v0)
    order = np.argsort(theta)[::-1]
    theta, y = theta[order], y[:, order]
    if np.any(theta <= 0):
        raise AnalysisError("Beam.modes: the flexibility operator has non-positive "
                            "eigenvalues; the model is not a proper free-free beam")
    shapes = sla.solve_banded((0, 3), u_chol, y)
    # Re-project: keeps the shapes exactly mass-orthogonal to the rigid-body modes.
    r = beam.rigid_body_modes()
    shapes -= r @ (r.T @ (m @ shapes))
    shapes /= np.sqrt(np.einsum("ij,ij->j", shapes, m @ shapes))
    return 1.0 / theta, shapes.T


def supported_modes(beam: BeamModel, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The `n` lowest modes of a supported (or spring-mounted) beam, by shift-invert about zero.

    Parameters
    ----------
    beam : BeamModel
        A beam with no rigid-body mechanism.
    n : int
        Number of modes.

    Returns
    -------
    eigenvalues : ndarray, shape (n,)
        ``omega^2``, (rad/s)^2, ascending.
    shapes : ndarray, shape (n, n_dof)
        Mass-normalised; zero at the held DOFs.
    """
    k, m = beam.stiffness_matrix().tocsc(), beam.mass_matrix().tocsc()
    lu = spla.splu(k)
    op = spla.LinearOperator(k.shape, matvec=lu.solve, dtype=float)
    p = min(n + 3, k.shape[0] - 2)
    _, v = spla.eigsh(k, k=p, M=m, sigma=0.0, which="LM", OPinv=op)
    # ARPACK's Ritz values are only good to ~1e-9 here; block inverse iterations on a
    # slightly larger subspace and a Rayleigh-Ritz make them accurate to round-off.
    for _ in range(2):
        v = lu.solve(np.asarray(m @ v))
        v, _ = np.linalg.qr(v)
    lam, y = sla.eigh(v.T @ (k @ v), v.T @ (m @ v))
    lam, v = lam[:n], v @ y[:, :n]
    v /= np.sqrt(np.einsum("ij,ij->j", v, m @ v))
    shapes = np.zeros((n, beam.n_dof))
    shapes[:, beam.free_dofs] = v.T
    return lam, shapes
