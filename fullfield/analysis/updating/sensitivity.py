"""Analytic sensitivities of beam eigenvalues and mode-shape deflections to element properties.

For a mass-normalised mode ``(lambda_r, phi_r)`` and an element property ``p_e`` (Young's
modulus or height of element ``e``), with the element derivative matrices ``dk_e``, ``dm_e``:

- eigenvalue: ``d lambda_r / d p_e = phi_e^T (dk_e - lambda_r dm_e) phi_e``
  (``phi_e`` the element's 4 DOFs of ``phi_r``), for all elements at once with ``einsum``;
- mode shape (Nelson's method, written in adjoint form): with ``G_r`` the pseudo-inverse of
  ``K - lambda_r M`` on the mass-orthogonal complement of ``phi_r`` (Nelson's particular
  solution, with the DOF of largest amplitude held, made mass-orthogonal to ``phi_r``),
  the deflection at a point ``x_j`` (``c_j`` its interpolation vector) changes by
  ``d w_r(x_j) / d p_e = -a_rj,e^T (dk_e - lambda_r dm_e) phi_e - (phi_e^T dm_e phi_e / 2) w_r(x_j)``
  with ``a_rj = G_r c_j``. One banded factorisation per mode and one block solve with a
  right-hand side per *measured location* give the derivatives for every parameter; only the
  deflections at the measured positions are ever formed.

Accuracy: eigenvalue derivatives are exact to round-off on any mesh (the element energies are
summed in deformation form, free of the cancellation of ``phi^T K phi``). The shape
derivatives use a banded factorisation of ``K - lambda M``, which inherits the Euler-Bernoulli
round-off of short elements: against finite differences they agree to ~1e-7 at 999 elements,
but only to ~1e-2 (mode 1, worst) at 10 000. Gauss-Newton still converges to the same
parameters there (the residuals themselves come from the accurate free-free solution); only
the convergence rate can suffer.

The element derivative matrices come from the complex step on the element matrices, which is
exact to round-off (no subtraction): every element depends on its own properties only, so one
complex evaluation with all elements perturbed gives every element's derivative at once.
Height changes both the stiffness (``I ~ h^3``, shear parameter) and the mass (``A ~ h``,
rotary inertia, and the attachments through the Timoshenko shape functions).
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import cast

import numpy as np
import scipy.sparse as sp
from scipy.linalg.lapack import dgbtrf as _gbtrf

from fullfield.analysis.fe import elements as el
from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.fe import Beam, Modes
from fullfield.analysis.updating.banded import contract_elements, solve_factored

__all__ = ["KINDS", "ElementDerivatives", "ModalSensitivity", "element_derivatives", "finite_difference_sensitivity", "modal_sensitivities", "modal_sensitivity"]

KINDS = ("E", "height")
_STEP = 1e-30


@dataclass(frozen=True)
class ElementDerivatives:
    """Derivatives of every element's matrices with respect to its own property.

    The beam's stiffness derivative is kept in deformation form,
    ``dk_e = B_e^T diag(da_e, db_e) B_e + dk_attached_e``, so that products with smooth shapes
    are free of the cancellation of the assembled matrix.

    Attributes
    ----------
    da, db : ndarray, shape (n_elements,)
        Derivatives of the deformation stiffnesses (:meth:`Beam.deformation_coefficients`).
    dk_attached : ndarray, shape (n_elements, 4, 4)
        Derivative of the springs' blocks (non-zero only for Timoshenko heights).
    dm : ndarray, shape (n_elements, 4, 4)
        Derivative of the mass blocks, point masses included.
    b : ndarray, shape (n_elements, 2, 4)
        Deformation operator.
    """

    da: np.ndarray
    db: np.ndarray
    dk_attached: np.ndarray
    dm: np.ndarray
    b: np.ndarray

    def stiffness(self) -> np.ndarray:
        """Full ``dk_e`` blocks.

        Returns
        -------
        ndarray, shape (n_elements, 4, 4)
            ``B_e^T diag(da_e, db_e) B_e + dk_attached_e`` of each element.
        """
        return (np.einsum("eai,ea,eaj->eij", self.b, np.stack([self.da, self.db], 1), self.b)
                + self.dk_attached)

    def apply(self, u_e: np.ndarray) -> np.ndarray:
        """``dk_e u_e`` for element vectors, shape (n_elements, 4) -> (n_elements, 4).

        Parameters
        ----------
        u_e : ndarray, shape (n_elements, 4)
            One DOF vector ``(w_a, theta_a, w_b, theta_b)`` per element (e.g. a mode's
            entries at each element's DOFs, ``shape[beam.element_dofs]``).

        Returns
        -------
        ndarray, shape (n_elements, 4)
            ``dk_e u_e`` of each element.
        """
        d = np.einsum("eai,ei->ea", self.b, u_e) * np.stack([self.da, self.db], 1)
        return np.einsum("eai,ea->ei", self.b, d) + np.einsum("eij,ej->ei", self.dk_attached, u_e)

    def energy(self, u_e: np.ndarray) -> np.ndarray:
        """``u_e^T dk_e u_e`` per element, shape (n_elements,).

        Parameters
        ----------
        u_e : ndarray, shape (n_elements, 4)
            One DOF vector ``(w_a, theta_a, w_b, theta_b)`` per element; evaluated in
            deformation form, without the cancellation of the assembled product.

        Returns
        -------
        ndarray, shape (n_elements,)
            ``u_e^T dk_e u_e`` of each element.
        """
        d = np.einsum("eai,ei->ea", self.b, u_e)
        return (self.da * d[:, 0] ** 2 + self.db * d[:, 1] ** 2
                + np.einsum("ei,eij,ej->e", u_e, self.dk_attached, u_e))


def element_derivatives(beam: Beam, kind: str) -> ElementDerivatives:
    """Derivatives of every element's stiffness and mass with respect to its own property.

    Parameters
    ----------
    beam : Beam
        The model, differentiated at its own properties.
    kind : {"E", "height"}
        Property each element's matrices are differentiated with respect to (its Young's
        modulus, Pa, or its section height, m), by the complex step.

    Returns
    -------
    ElementDerivatives
        Per Pa or per m.
    """
    if kind == "E":
        scale = _STEP * beam.E
        args = {"E": beam.E + 1j * scale}
    elif kind == "height":
        scale = _STEP * beam.height
        args = {"height": beam.height + 1j * scale}
    else:
        raise ArgumentError(f"sensitivity: parameter kind {kind!r} unknown; use one of {KINDS}")
    a, b = beam.deformation_coefficients(**args)
    _, m = beam.element_matrices(**args)
    if kind == "height" and (beam.point_masses or beam.springs):
        k_att = beam.attachment_matrices(height=args["height"])[0].imag / scale[:, None, None]
    else:
        k_att = np.zeros((beam.n_elements, 4, 4))
    return ElementDerivatives(da=a.imag / scale, db=b.imag / scale, dk_attached=k_att,
                              dm=m.imag / scale[:, None, None],
                              b=el.deformation_operator(beam.element_length))


@dataclass(frozen=True)
class ModalSensitivity:
    """Derivatives of the modes of a beam with respect to element properties.

    Attributes
    ----------
    eigenvalues : ndarray, shape (n_modes, n_elements)
        ``d lambda_r / d p_e``, (rad/s)^2 per unit of the property.
    deflections : ndarray, shape (n_modes, n_positions, n_elements)
        ``d w_r(x_j) / d p_e``, deflection of the mass-normalised shape per unit of the
        property.
    """

    eigenvalues: np.ndarray
    deflections: np.ndarray


def modal_sensitivity(beam: Beam, modes: Modes, positions: np.ndarray, kind: str,
                      mode_index=None) -> ModalSensitivity:
    """Analytic derivatives of eigenvalues and deflections at positions, for every element.

    Parameters
    ----------
    beam : Beam
        The model, differentiated at its own properties.
    modes : Modes
        The beam's mass-normalised modes (from ``beam.modes``).
    positions : ndarray, shape (n_positions,)
        m; where the deflection derivatives are wanted (need not be nodes).
    kind : {"E", "height"}
        Property of each element differentiated with respect to: Young's modulus (per Pa) or
        section height (per m).
    mode_index : array_like of int, optional
        Which of ``modes`` to differentiate (default all).

    Returns
    -------
    ModalSensitivity
    """
    return modal_sensitivities(beam, modes, positions, (kind,), mode_index)[kind]


def modal_sensitivities(beam: Beam, modes: Modes, positions: np.ndarray, kinds=KINDS,
                        mode_index=None, threads: int = 2) -> dict[str, ModalSensitivity]:
    """Analytic sensitivities for several property kinds, sharing one Nelson solve per mode.

    Parameters
    ----------
    beam : Beam
        The model, differentiated at its own properties.
    modes : Modes
        The beam's mass-normalised modes (from ``beam.modes``).
    positions : ndarray, shape (n_positions,)
        m; where the deflection derivatives are wanted (need not be nodes).
    kinds : sequence of {"E", "height"}
        Properties differentiated with respect to (per Pa, per m); one result each.
    mode_index : array_like of int, optional
        Which of ``modes`` to differentiate (default all).
    threads : int
        Modes solved concurrently (the banded solves release the interpreter lock).

    Returns
    -------
    dict of str to ModalSensitivity
    """
    idx = np.arange(len(modes)) if mode_index is None else np.asarray(mode_index, dtype=int)
    kinds = tuple(kinds)
    ders = {k: element_derivatives(beam, k) for k in kinds}
    dofs = beam.element_dofs
    held = beam.constrained_dofs
    kg, mg = beam.full_matrices()
    positions = np.asarray(positions, dtype=float)
    # Interpolation rows of the positions, zero at held DOFs (their shape values are zero).
    c_rows = beam.interpolation(positions).toarray()                  # (n_pos, n_dof)
    c_rows[:, held] = 0.0
    n_e = beam.n_elements
    interp = None
    if "height" in kinds and beam.theory == "timoshenko":
        step = _STEP * beam.height
        e_j, n_c = beam.shape_functions_at(positions, height=beam.height + 1j * step)
        interp = (e_j, n_c.imag / step[e_j][:, None])
    d_lam = {k: np.empty((len(idx), n_e)) for k in kinds}
    # Stored element-major (each element's row over the locations is written at once by the
    # kernel); exposed as (mode, location, element).
    d_w_t = {k: np.empty((len(idx), n_e, c_rows.shape[0])) for k in kinds}
    d_w = {k: v.transpose(0, 2, 1) for k, v in d_w_t.items()}
    rhs_rows = np.ascontiguousarray(c_rows.T)                          # (n_dof, n_pos)

    def one(out_r):
        out, r = out_r
        lam = modes.eigenvalues[r]
        phi = modes.shapes[r]
        pe = phi[dofs]                                                 # (n_e, 4)
        w_at = c_rows @ phi                                            # w_r(x_j)
        wvecs, qs = [], []
        for k in kinds:
            der = ders[k]
            # (dk - lam dm) phi_e and its energy, the stiffness part in deformation form.
            wvecs.append(der.apply(pe) - lam * np.einsum("eij,ej->ei", der.dm, pe))
            qs.append(np.einsum("ei,eij,ej->e", pe, der.dm, pe))
            d_lam[k][out] = der.energy(pe) - lam * qs[-1]
        outs = [d_w_t[k][out] for k in kinds]
        _nelson_contracted(kg, mg, held, lam, phi, c_rows, rhs_rows, wvecs, qs, outs)
        for k, o in zip(kinds, (d_w[k][out] for k in kinds)):
            if k == "height" and interp is not None:
                # Timoshenko: the deflection functions themselves depend on the height.
                e_j, dn = interp
                o[np.arange(len(e_j)), e_j] += np.einsum("jk,jk->j", dn, phi[dofs[e_j]])

    jobs = list(enumerate(idx))
    if threads > 1 and len(jobs) > 1:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            list(pool.map(one, jobs))
    else:
        for job in jobs:
            one(job)
    return {k: ModalSensitivity(eigenvalues=d_lam[k], deflections=d_w[k]) for k in kinds}


def _nelson_contracted(kg: sp.csr_matrix, mg: sp.csr_matrix, held: np.ndarray, lam: float,
                       phi: np.ndarray, c_rows: np.ndarray, rhs_rows: np.ndarray, wvecs: list,
                       qs: list, outs: list) -> None:
    """``-a_j^T w_e - (q_e / 2) w_r(x_j)`` for every location j and element e, ``a_j = G_r c_j``.

    ``G_r c`` solves ``(K - lam M) a = P^T c`` (``P^T c = c - M phi (phi^T c)``) on the free
    DOFs, with ``a`` mass-orthogonal to ``phi``. Nelson's method: ``K - lam M`` is singular
    along ``phi`` only; holding the DOF where ``phi`` is largest makes it regular and keeps it
    banded, and a right-hand side orthogonal to ``phi`` lies in its range. Support DOFs are
    held the same way (identity rows and columns), so the solve runs in the global DOF
    numbering and element DOFs are plain strided slices. The two rank-one projections are
    applied after the contraction with the element vectors, so nothing of size
    (DOF x location) is formed beyond the one block solve (`analysis.updating.banded`).

    Parameters
    ----------
    kg, mg : sparse, shape (n_dof, n_dof)
        Global stiffness and mass, supports not applied.
    held : ndarray of int
        DOFs held by the supports.
    lam : float
        Eigenvalue of ``phi``.
    phi : ndarray, shape (n_dof,)
        Mass-normalised mode, zero at held DOFs.
    c_rows : ndarray, shape (n_pos, n_dof)
        Interpolation vectors of the positions (rows), zero at held DOFs.
    rhs_rows : ndarray, shape (n_dof, n_pos)
        The same, transposed and C-ordered (the solve's right-hand sides).
    wvecs : list of ndarray, shape (n_e, 4)
        ``(dk_e - lam dm_e) phi_e`` of every element, one array per property kind.
    qs : list of ndarray, shape (n_e,)
        ``phi_e^T dm_e phi_e`` of every element, one per property kind (the normalisation's
        derivative).
    outs : list of ndarray, shape (n_e, n_pos)
        Written with the result (element-major), one per entry of ``wvecs``.
    """
    n = kg.shape[0]
    n_e = wvecs[0].shape[0]
    a = (kg - lam * mg).tocsr()
    hold = int(np.argmax(np.abs(phi)))
    # LAPACK gbtrf storage: ab[kl + ku + i - j, j] = a[i, j] with kl = ku = 3.
    ab = np.zeros((10, n), order="F")
    for k in range(-3, 4):
        d = a.diagonal(k)
        if k >= 0:
            ab[6 - k, k:] = d
        else:
            ab[6 - k, :n + k] = d
    # Rows and columns of the held DOFs replaced by the identity (zero unknowns there).
    for dof in np.append(held, hold):
        ab[:, dof] = 0.0
        for j in range(max(0, dof - 3), min(n, dof + 4)):
            ab[6 + dof - j, j] = 0.0
        ab[6, dof] = 1.0
    lu, piv, info = _gbtrf(ab, 3, 3)
    if info != 0:
        raise AnalysisError("sensitivity: Nelson's matrix is singular; the mode is repeated "
                            "or the model is degenerate")
    mphi = mg @ phi
    mphi[held] = 0.0
    n_pos = c_rows.shape[0]
    # Right-hand sides along the rows' contiguous axis: each elimination step sweeps them all.
    sol = np.empty((n, n_pos + 1))
    sol[:, :n_pos] = rhs_rows
    sol[:, n_pos] = mphi
    sol[hold, :] = 0.0
    solve_factored(np.ascontiguousarray(lu), piv.astype(np.int64), 3, 3, sol)
    z = sol[:, n_pos].copy()
    w = c_rows @ phi                   # phi^T c_j
    g = mphi @ sol[:, :n_pos] - (mphi @ z) * w
    for wvec, q, out in zip(wvecs, qs, outs):
        # sum() of arrays is an array (typeshed's sum says "or the start value 0").
        bz = cast(np.ndarray, sum(z[k:k + 2 * n_e:2] * wvec[:, k] for k in range(4)))
        bphi = cast(np.ndarray, sum(phi[k:k + 2 * n_e:2] * wvec[:, k] for k in range(4)))
        # a = X - z w^T - phi ((M phi)^T X - (M phi . z) w)^T, contracted with the w_e.
        contract_elements(sol, n_pos, np.ascontiguousarray(wvec), w, bz, g, bphi, 0.5 * q, out)


def finite_difference_sensitivity(beam: Beam, positions: np.ndarray, kind: str, n_modes: int,
                                  elements=None, relative_step: float = 1e-6,
                                  central: bool = True) -> ModalSensitivity:
    """Derivatives by re-solving the model with each element's property perturbed.

    The reference the analytic sensitivities are checked against, and what the paper used.
    Each perturbed mode is matched to the unperturbed one by index and sign (mass-weighted
    dot product), which holds for steps too small to reorder the modes.

    Parameters
    ----------
    beam : Beam
        The model, differentiated at its own properties.
    positions : ndarray, shape (n_positions,)
        m; where the deflection derivatives are wanted (need not be nodes).
    kind : {"E", "height"}
        Property of each element differentiated with respect to: Young's modulus (per Pa) or
        section height (per m).
    n_modes : int
        Lowest elastic modes differentiated.
    elements : array_like of int, optional
        Elements to perturb (default all); other columns are left NaN.
    relative_step : float
        Step as a fraction of the property.
    central : bool
        Central differences (two solutions per element) or forward (one, as in the paper).

    Returns
    -------
    ModalSensitivity
    """
    if kind not in KINDS:
        raise ArgumentError(f"sensitivity: parameter kind {kind!r} unknown; use one of {KINDS}")
    positions = np.asarray(positions, dtype=float)
    elements = np.arange(beam.n_elements) if elements is None else np.asarray(elements)
    base = beam.modes(n_modes)
    m_full = beam.full_matrices()[1]
    base_w = beam.deflection_at(base, positions)
    d_lam = np.full((n_modes, beam.n_elements), np.nan)
    d_w = np.full((n_modes, len(positions), beam.n_elements), np.nan)
    values = getattr(beam, kind)

    def solve(e, sign):
        v = values.copy()
        v[e] += sign * relative_step * values[e]
        b = beam.with_parameters(**{kind: v})
        md = b.modes(n_modes)
        s = np.sign(np.einsum("ij,ij->i", md.shapes, (m_full @ base.shapes.T).T))
        return md.eigenvalues, b.deflection_at(md, positions) * s[:, None]

    for e in elements:
        h = relative_step * values[e]
        lp, wp = solve(e, +1.0)
        if central:
            lm, wm = solve(e, -1.0)
            d_lam[:, e] = (lp - lm) / (2 * h)
            d_w[:, :, e] = (wp - wm) / (2 * h)
        else:
            d_lam[:, e] = (lp - base.eigenvalues) / h
            d_w[:, :, e] = (wp - base_w) / h
    return ModalSensitivity(eigenvalues=d_lam, deflections=d_w)
