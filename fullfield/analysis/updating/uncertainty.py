"""What the update's answer is worth: its covariance, its resolution, and the noise taken from the fit.

At the final iterate the regularised update minimises ``|b + a d|^2 + c d^T P d`` to first
order, ``a`` the weighted Jacobian, ``b`` the weighted residuals and ``P`` the priors'
curvature (the roughness prior's, without the step penalty, which does not change where the
iteration ends). Linearised there, the estimate is

    theta_hat - theta_ref = K a^T (a (theta_true - theta_ref) + e),    K = (a^T a + c P)^-1,

so that

- the **resolution matrix** ``R = K a^T a`` says what the estimate is of: ``E[theta_hat] =
  R theta_true`` (plus what the prior pins), each element's estimate a weighted average of the
  true profile around it; an element's **resolution length** is the width of that average,
  ``dx (sum_j R_ij)^2 / sum_j R_ij^2`` (the length a box of the same weights would have);
- the **covariance** is the sandwich ``K a^T S a K``, ``S`` the covariance of the weighted
  residuals ``e``.

``S`` is taken from the final residuals themselves, not from a guess: what is left after the
fit holds the measurement noise *and* the model's misfit (the subsets' averaging, shear,
the profile's detail the prior smooths away), which is correlated along the beam. Each
measured shape's residuals along its locations are one block, with its own variance and a
first-order autoregressive correlation (lag-one correlation estimated from the block, the
residuals sorted by location), so that a smooth misfit counts as the few independent values
it is; the eigenvalue residuals are one block of independent values. The variances are
scaled by ``n / (n - trace(hat))`` for the degrees of freedom the fit used.

A constraint the update holds at every step (the heights' median at the nominal section,
`analysis.updating.anomalies.nominal_section_scale`) is taken as its linear form, the mean of
the held elements' relative heights fixed: the estimate and its covariance live in the null
space of that constraint.

What this assumes: the model is linear in ``theta`` over the interval (good for the few-percent
spreads it gives; an interval of tens of percent is a warning that it is not), the residuals of
each block are stationary along the beam, and the misfit that the fit could absorb into the
parameters (bias of the data's own kind) is not seen in the residuals: the resolution length
says how far the estimate is smoothed, which is the bias that remains.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from fullfield.analysis.errors import ArgumentError

__all__ = ["Linearised", "ResidualBlock", "ar1_correlation", "linearised_uncertainty", "resolution_length"]


@dataclass(frozen=True)
class ResidualBlock:
    """A run of weighted residuals that share a noise model.

    Attributes
    ----------
    rows : slice
        Where the block sits in the residual vector.
    correlated : bool
        True for a shape's residuals along its locations (in order along the beam, an
        autoregressive correlation estimated), False for independent values (the eigenvalues).
    """

    rows: slice
    correlated: bool


@dataclass(frozen=True)
class Linearised:
    """The linearised covariance and resolution of an update's final estimate.

    Attributes
    ----------
    covariance : ndarray, shape (m, m)
        Covariance of ``theta`` (relative parameters, dimensionless).
    resolution : ndarray, shape (m, m)
        ``R``: ``E[theta_hat] = R theta_true``.
    block_std : ndarray, shape (n_blocks,)
        The standard deviation of each block's weighted residuals, degrees of freedom included.
    block_correlation : ndarray, shape (n_blocks,)
        The lag-one correlation used for each block (0 for independent blocks).
    dof_used : float
        ``trace(hat)``: the degrees of freedom the fit used.
    """

    covariance: np.ndarray
    resolution: np.ndarray
    block_std: np.ndarray
    block_correlation: np.ndarray
    dof_used: float

    @property
    def std(self) -> np.ndarray:
        """Standard deviation of each parameter, shape (m,)."""
        return np.sqrt(np.maximum(np.diag(self.covariance), 0.0))


def ar1_correlation(values: np.ndarray) -> float:
    """The lag-one autocorrelation of a sequence, clipped to [0, 0.99].

    Parameters
    ----------
    values : ndarray, shape (n,)
        The sequence (residuals along the beam).

    Returns
    -------
    float
        ``sum v_i v_(i+1) / sum v_i^2`` of the mean-free sequence; 0 for fewer than 3 values.
        Negative correlation (noise alternating in sign) is taken as none: it would only
        narrow the interval.
    """
    v = np.asarray(values, dtype=float)
    if v.size < 3:
        return 0.0
    v = v - v.mean()
    energy = float(v @ v)
    if energy <= 0.0:
        return 0.0
    return float(np.clip((v[:-1] @ v[1:]) / energy, 0.0, 0.99))


def _ar1_times(rho: float, block: np.ndarray) -> np.ndarray:
    """``T(rho) @ block`` for the AR(1) correlation matrix ``T_ij = rho^|i-j|``, via its tridiagonal inverse."""
    n = block.shape[0]
    if rho == 0.0 or n < 2:
        return block.copy()
    # T^-1 = tridiag(-rho, 1 + rho^2 (1 at both ends), -rho) / (1 - rho^2)
    diagonal = np.full(n, 1.0 + rho * rho)
    diagonal[[0, -1]] = 1.0
    bands = np.zeros((3, n))
    bands[0, 1:] = -rho
    bands[1] = diagonal
    bands[2, :-1] = -rho
    return sla.solve_banded((1, 1), bands / (1.0 - rho * rho), block)


def linearised_uncertainty(a: np.ndarray, b: np.ndarray, blocks: list[ResidualBlock], c: float,
                           prior: np.ndarray | None, constraint: np.ndarray | None = None) -> Linearised:
    """Covariance and resolution of the update's estimate, the noise taken from its residuals.

    Parameters
    ----------
    a : ndarray, shape (n, m)
        Weighted Jacobian at the final iterate.
    b : ndarray, shape (n,)
        Weighted residuals at the final iterate.
    blocks : list of ResidualBlock
        The residual vector's blocks (covering every row once).
    c : float
        Tikhonov weight of the last step.
    prior : ndarray, shape (m, m), or None
        The priors' curvature ``P`` (roughness, nominal), without the step penalty; None: the
        identity (plain Tikhonov).
    constraint : ndarray, shape (m,), optional
        A linear constraint ``g^T d = 0`` the update holds (its direction ``g``).

    Returns
    -------
    Linearised
        The covariance, the resolution matrix and the noise model used.

    Raises
    ------
    ArgumentError
        When the blocks do not cover the residuals once, or the shapes disagree.
    """
    n, m = a.shape
    if b.shape != (n,):
        raise ArgumentError(f"linearised_uncertainty: {b.shape} residuals for a Jacobian of {n} rows")
    covered = np.zeros(n, int)
    for block in blocks:
        covered[block.rows] += 1
    if not np.all(covered == 1):
        raise ArgumentError("linearised_uncertainty: the residual blocks must cover every residual once")
    basis = np.eye(m)
    if constraint is not None:
        g = np.asarray(constraint, float)
        if g.shape != (m,) or not np.any(g):
            raise ArgumentError(f"linearised_uncertainty: constraint of shape {g.shape} for {m} parameters")
        # An orthonormal basis of the null space of g^T: the directions the constraint leaves free.
        q, _ = np.linalg.qr(np.column_stack([g, np.eye(m)]))
        basis = q[:, 1:m]
    az = a @ basis
    curvature = np.eye(m) if prior is None else np.asarray(prior, float)
    hessian = az.T @ az
    regularised = hessian + c * (basis.T @ curvature @ basis)
    factor = sla.cho_factor(regularised, check_finite=False)
    k_az_t = sla.cho_solve(factor, az.T, check_finite=False)            # (m', n)
    dof = float(np.einsum("ij,ji->", az, k_az_t))                       # trace of the hat matrix
    inflate = n / max(n - dof, 1.0)
    stds, rhos = [], []
    # S a, block by block: a block's weighted residuals, scaled to their variance and correlation.
    s_az = np.empty_like(az)
    for block in blocks:
        r = b[block.rows]
        variance = float(np.mean(r * r)) * inflate if r.size else 0.0
        rho = ar1_correlation(r) if block.correlated else 0.0
        stds.append(np.sqrt(variance))
        rhos.append(rho)
        s_az[block.rows] = variance * _ar1_times(rho, az[block.rows])
    middle = az.T @ s_az
    k = sla.cho_solve(factor, np.eye(basis.shape[1]), check_finite=False)
    covariance = basis @ (k @ middle @ k) @ basis.T
    resolution = basis @ (k @ hessian) @ basis.T
    return Linearised(0.5 * (covariance + covariance.T), resolution, np.array(stds), np.array(rhos), dof)


def resolution_length(resolution: np.ndarray, spacing: np.ndarray | float) -> np.ndarray:
    """Each parameter's resolution length: the width of the average its estimate is of.

    Parameters
    ----------
    resolution : ndarray, shape (k, k)
        The rows of the resolution matrix of one kind of per-element parameter (the heights),
        restricted to that kind.
    spacing : float or ndarray, shape (k,)
        Element length(s), m.

    Returns
    -------
    ndarray, shape (k,)
        ``(sum_j R_ij dx_j)^2 / sum_j R_ij^2 dx_j``, m: for a box average over ``n`` equal
        elements, ``n dx``; at least one element's length. Negative side lobes count as their
        size (they spread the estimate too).
    """
    r = np.abs(np.asarray(resolution, float))
    dx = np.broadcast_to(np.asarray(spacing, float), (r.shape[1],))
    total = r @ dx
    square = (r * r) @ dx
    with np.errstate(invalid="ignore", divide="ignore"):
        length = np.where(square > 0, total * total / square, dx)
    return np.maximum(length, dx)
