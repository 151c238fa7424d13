"""Regularisation of the update step: the Tikhonov weight, the priors, the step and its spread.

Step (Eq. 11): ``theta <- theta + (S^T W S + c R)^-1 S^T W (z_m - z)``, with ``W`` the diagonal
data weights and ``c R`` the penalty on the *step*:

- ``"paper"`` (default): ``R = I``, ``c = ||w||_2 / sqrt(m)``, so that the Frobenius norms of
  ``W_tt = c I`` and ``W`` are equal;
- a float: ``R = I`` with that ``c``;
- ``"gcv"`` / ``"lcurve"``: ``c`` chosen at each iteration, on the linearised problem, by
  generalized cross-validation or by the corner (largest curvature) of the L-curve;
- ``"smooth"`` / ``"tv"``: a prior on theta itself along the beam, beside the step penalty
  ``step_damping * c I``: ``c s |D theta|^2`` (smoothness) or ``c s sum sqrt((D theta)^2 +
  eps^2)`` (total variation, by iteratively reweighted least squares; keeps sharp edges),
  ``D`` the first differences of each per-element parameter between neighbouring elements,
  ``c`` as for ``"paper"``, ``s = smoothness``, ``eps = tv_epsilon``. Unlike the step penalty
  these do not fade as the iteration proceeds.
- ``prior``: a weight, relative to ``c``, holding every per-element parameter near its
  initial value: ``c prior sum_e (theta_e - 1)^2`` (the global E is exempt).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from fullfield.analysis.updating.layout import ParameterLayout

__all__ = ["REGULARISATIONS", "Penalty", "parameter_std", "regularisation_weight", "solve_step"]

REGULARISATIONS = ("paper", "gcv", "lcurve", "smooth", "tv")


class Penalty:
    """The priors on ``theta`` beside the step penalty: roughness along the beam and nominal.

    Parameters
    ----------
    layout : ParameterLayout
        Where the parameters sit in ``theta``.
    regularisation : str or float
        The regularisation (``"smooth"`` and ``"tv"`` add a roughness prior).
    smoothness : float
        Weight ``s`` of the roughness prior, relative to ``c``.
    tv_epsilon : float
        Smoothing of the absolute value in ``"tv"``, in units of theta.
    step_damping : float
        With a roughness prior, the step penalty is ``step_damping * c I``.
    prior : float or ndarray, shape (n_elements,)
        Weight, relative to ``c``, of the prior holding per-element parameters near 1; an
        array weighs each element on its own (the same weight for every per-element kind).

    Attributes
    ----------
    matrix : ndarray, shape (m, m), or None
        ``R`` of the last :meth:`terms` (None: the identity), also what the final spread of
        the parameters uses.
    """

    def __init__(self, layout: ParameterLayout, regularisation: str | float, smoothness: float,
                 tv_epsilon: float, step_damping: float, prior: float | np.ndarray) -> None:
        self.size = layout.size
        self.regularisation = regularisation
        self.diff = layout.difference_operator() if regularisation in ("smooth", "tv") else None
        weights = np.asarray(prior, dtype=float)
        if weights.ndim == 0:
            self.mask = layout.per_element_mask() if prior > 0 else None
        else:
            # Per-element weights: the mask carries them and the scalar weight is 1.
            self.mask = layout.per_element_weights(weights) if np.any(weights > 0) else None
            prior = 1.0
        self.smoothness = smoothness
        self.tv_epsilon = tv_epsilon
        self.step_damping = step_damping
        self.prior = prior
        self.matrix: np.ndarray | None = None

    @property
    def active(self) -> bool:
        """Whether any prior on ``theta`` itself is on (roughness or nominal)."""
        return self.diff is not None or self.mask is not None

    def value(self, theta: np.ndarray, c: float) -> float:
        """Value of the priors on ``theta`` itself (0 without any).

        Parameters
        ----------
        theta : ndarray, shape (m,)
            Relative parameters.
        c : float
            Tikhonov weight.

        Returns
        -------
        float
            ``c s |D theta|^2`` (``"smooth"``) or ``c s sum (sqrt((D theta)^2 + eps^2) - eps)``
            (``"tv"``), plus ``c prior sum_e (theta_e - 1)^2`` over the per-element parameters.
        """
        value = 0.0
        if self.diff is not None:
            d_theta = self.diff @ theta
            if self.regularisation == "smooth":
                value += c * self.smoothness * float(d_theta @ d_theta)
            else:
                # Less its value at a flat profile (n eps): a constant would only dilute relative changes.
                eps = self.tv_epsilon
                value += c * self.smoothness * float(np.sum(np.sqrt(d_theta**2 + eps**2) - eps))
        if self.mask is not None:
            value += c * self.prior * float(np.sum(self.mask * (theta - 1.0) ** 2))
        return value

    def terms(self, theta: np.ndarray, c: float) -> tuple[np.ndarray | None, np.ndarray | None]:
        """``R`` and the priors' gradient ``g`` at `theta` for the Tikhonov weight `c`.

        Parameters
        ----------
        theta : ndarray, shape (m,)
            Current relative parameters.
        c : float
            Tikhonov weight of this step.

        Returns
        -------
        matrix : ndarray, shape (m, m), or None
            ``R`` (None: the identity, no prior).
        gradient : ndarray, shape (m,), or None
            The priors' gradient (None: no prior).
        """
        prior_grad = None
        roughness_matrix = None
        if self.diff is not None:
            # A prior on theta's roughness along the beam (not only on the step):
            # c s |D theta|^2 ("smooth") or c s sum sqrt((D theta)^2 + eps^2) ("tv", by
            # iteratively reweighted least squares, which keeps sharp edges).
            d_theta = self.diff @ theta
            omega = (np.ones_like(d_theta) if self.regularisation == "smooth"
                     else 1.0 / np.sqrt(d_theta**2 + self.tv_epsilon**2))
            roughness = self.smoothness * (self.diff.T @ (omega[:, None] * self.diff))
            roughness_matrix = self.step_damping * np.eye(self.size) + roughness
            self.matrix = roughness_matrix
            prior_grad = c * (roughness @ theta)
        if self.mask is not None:
            # Hold per-element parameters near their initial values (theta = 1). The base is
            # this step's own: the prior's curvature is the same at every iteration, as its pull.
            base = np.eye(self.size) if roughness_matrix is None else roughness_matrix
            self.matrix = base + self.prior * np.diag(self.mask)
            pull = c * self.prior * self.mask * (theta - 1.0)
            prior_grad = pull if prior_grad is None else prior_grad + pull
        return self.matrix, prior_grad


def regularisation_weight(regularisation: str | float, w: np.ndarray, a: np.ndarray, b: np.ndarray,
                          m: int) -> float:
    """The Tikhonov weight ``c`` of the step.

    Parameters
    ----------
    regularisation : {"paper", "gcv", "lcurve", "smooth", "tv"} or float
        ``"paper"`` (also the base of ``"smooth"`` and ``"tv"``): ``c = ||w||_2 / sqrt(m)``;
        a float: that ``c``; ``"gcv"`` / ``"lcurve"``: chosen on the linearised step problem
        by generalized cross-validation or by the L-curve's corner.
    w : ndarray, shape (n_residuals,)
        Data weights.
    a : ndarray, shape (n_residuals, m)
        Weighted Jacobian ``sqrt(w) S``.
    b : ndarray, shape (n_residuals,)
        Weighted residuals ``sqrt(w) z``.
    m : int
        Number of parameters.

    Returns
    -------
    float
    """
    paper = float(np.linalg.norm(w) / np.sqrt(m))
    if regularisation in ("paper", "smooth", "tv"):
        return paper
    if not isinstance(regularisation, str):
        return float(regularisation)
    # Data-driven: scan c on the linearised step problem min |b + a d|^2 + c |d|^2.
    sig2, beta2 = _spectrum(a, b)
    bb = float(b @ b)
    cs = paper * np.logspace(-6, 4, 61)
    n = len(b)
    resid_c, norm_c, trace_c = [], [], []
    for c in cs:
        f = 1.0 / (sig2 + c)
        resid_c.append(max(bb - np.sum((2.0 * f - sig2 * f * f) * beta2), 1e-300))
        norm_c.append(np.sum(sig2 * 0 + beta2 * f * f))
        trace_c.append(np.sum(sig2 * f))
    resid, norm, trace = map(np.array, (resid_c, norm_c, trace_c))
    if regularisation == "gcv":
        g = resid / np.maximum(n - trace, 1e-12) ** 2
        return float(cs[int(np.argmin(g))])
    # L-curve corner: largest curvature of (log residual, log solution norm) against log c.
    x, y = np.log(resid), np.log(np.maximum(norm, 1e-300))
    t = np.log(cs)
    dx, dy = np.gradient(x, t), np.gradient(y, t)
    ddx, ddy = np.gradient(dx, t), np.gradient(dy, t)
    kappa = (dx * ddy - dy * ddx) / np.maximum((dx * dx + dy * dy) ** 1.5, 1e-300)
    return float(cs[int(np.argmax(kappa[2:-2])) + 2])


def _spectrum(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squared singular values of a and squared components of a^T b along them."""
    if a.shape[1] <= a.shape[0]:
        s2, v = np.linalg.eigh(a.T @ a)
        beta = v.T @ (a.T @ b)
    else:
        s2, u = np.linalg.eigh(a @ a.T)
        s2 = np.maximum(s2, 0.0)
        beta = np.sqrt(s2) * (u.T @ b)
    return np.maximum(s2, 0.0), beta**2


def solve_step(a: np.ndarray, b: np.ndarray, c: float, smooth_op: np.ndarray | None,
               prior_grad: np.ndarray | None = None) -> np.ndarray:
    """The Gauss-Newton step: the minimiser of ``|b + a d|^2 + c d^T R d (+ g^T d)``.

    Parameters
    ----------
    a : ndarray, shape (n_residuals, m)
        Weighted Jacobian.
    b : ndarray, shape (n_residuals,)
        Weighted residuals.
    c : float
        Tikhonov weight.
    smooth_op : ndarray, shape (m, m), or None
        ``R``; None for the identity (then a dual ``n x n`` solve when ``m > n``).
    prior_grad : ndarray, shape (m,), optional
        Gradient ``g`` of the priors on ``theta`` itself (needs `smooth_op`).

    Returns
    -------
    ndarray, shape (m,)
    """
    n, m = a.shape
    if prior_grad is not None:
        assert smooth_op is not None, "solve_step: prior_grad needs smooth_op"
        h = a.T @ a + c * smooth_op
        return -_solve_positive(h, a.T @ b + prior_grad)
    if smooth_op is None and m > n:
        # Dual form: (a^T a + c I)^-1 a^T = a^T (a a^T + c I)^-1, an n x n system.
        g = a @ a.T
        g[np.diag_indices(n)] += c
        return -(a.T @ _solve_positive(g, b, overwrite=True))
    h = a.T @ a
    h += c * (np.eye(m) if smooth_op is None else smooth_op)
    return -_solve_positive(h, a.T @ b)


def _solve_positive(h: np.ndarray, rhs: np.ndarray, overwrite: bool = False) -> np.ndarray:
    # Cholesky without the condition estimate and symmetry checks of solve(assume_a="pos"):
    # half the time at a thousand parameters; a matrix that is not positive definite still raises.
    # `overwrite`: factor h in place (a 5000 x 5000 dual Gram matrix is 200 MB to copy).
    factor = sla.cho_factor(h, check_finite=False, overwrite_a=overwrite)
    return sla.cho_solve(factor, rhs, check_finite=False)


def parameter_std(a: np.ndarray, cost: float, c: float, smooth_op: np.ndarray | None) -> np.ndarray:
    """Standard deviations of theta: s^2 (a^T a + c R)^-1, s^2 = cost / (n - trace(hat)).

    With ``R = I`` and more parameters than residuals the inverse's diagonal comes from the
    n x n dual: ``(a^T a + c I)^-1 = (I - a^T G^-1 a) / c``, ``G = a a^T + c I = L L^T``; with
    ``Y = L^-1 a`` the diagonal is ``(1 - |Y_:j|^2) / c`` and ``trace(hat) = |Y|_F^2``.

    Parameters
    ----------
    a : ndarray, shape (n_residuals, m)
        Weighted Jacobian at the final iterate.
    cost : float
        Final weighted cost.
    c : float
        Tikhonov weight.
    smooth_op : ndarray, shape (m, m), or None
        ``R``; None for the identity.

    Returns
    -------
    ndarray, shape (m,)
    """
    n, m = a.shape
    if smooth_op is None and m > n:
        g = a @ a.T
        g[np.diag_indices(n)] += c
        low = sla.cholesky(g, lower=True)
        y = sla.solve_triangular(low, a, lower=True)
        col = np.einsum("ij,ij->j", y, y)
        diag = (1.0 - col) / c
        trace = float(col.sum())
    else:
        h = a.T @ a
        hr = h + c * (np.eye(m) if smooth_op is None else smooth_op)
        factor = sla.cho_factor(hr)
        inv = sla.cho_solve(factor, np.eye(m))
        diag = np.diag(inv)
        trace = float(np.sum(inv * h))
    s2 = cost / max(n - trace, 1.0)
    return np.sqrt(np.maximum(diag, 0.0) * s2)
