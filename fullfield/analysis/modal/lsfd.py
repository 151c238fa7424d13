"""LSFD: modal constants and residuals at every location, with the poles held fixed (Eq. 4).

For each location j the receptance model is

    alpha_j(w) = sum_r [ A_rj / (i w - lambda_r) + conj(A_rj) / (i w - conj(lambda_r)) ]
                 - L_j / w^2 + U_j,

linear in the real unknowns Re A_rj, Im A_rj, L_j, U_j. For mobility or accelerance data
(p = 1, 2) the residual terms are multiplied by (i w)^p and the modal terms are fitted as
``R_rj / (i w - lambda_r) + c.c.`` with the residue ``R = lambda^p A`` of the measured quantity
(equal to ``(i w)^p A / (i w - lambda) + c.c.`` up to constants for normal modes, and exact
under an exponential window, which keeps R and shifts lambda); the constants are reported as
receptance ``A``, and the residuals keep their receptance meaning. The design matrix depends on the poles and the lines only: it is
built once (real and imaginary parts as separate rows), factored once (QR of the
column-equilibrated matrix) and applied to all locations at once as one matrix product.

Real normal modes (:func:`modal_shapes`): for a lightly, proportionally damped structure
``A_rj = phi_rj phi_rk / (2 i omega_dr)`` with ``k`` the driving point and ``phi`` mass-normalised,
so ``2 i omega_dr A_rj`` is real up to noise.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_triangular

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.modal.basis import partial_fraction_basis, pole_lambdas
from fullfield.analysis.modal.lines import FrfKind, fit_lines, kind_power

__all__ = ["LsfdResult", "ModeShapes", "lsfd", "modal_shapes", "model_frf"]


def model_frf(freq: np.ndarray, lambdas: np.ndarray, modal_constants: np.ndarray,
              lower: np.ndarray | None = None, upper: np.ndarray | None = None,
              kind: FrfKind = "receptance") -> np.ndarray:
    """FRFs of the modal model of Eq. 4.

    Parameters
    ----------
    freq : ndarray, shape (n_freq,)
        Hz (> 0 if ``lower`` is given).
    lambdas : ndarray, shape (n_modes,), complex
        Poles, rad/s, positive imaginary part.
    modal_constants : ndarray, shape (n_modes, n_loc), complex
        Receptance modal constants ``A_rj``.
    lower, upper : ndarray, shape (n_loc,), optional
        Receptance residuals ``L_j`` (term ``-L_j / w^2``) and ``U_j``.
    kind : {"receptance", "mobility", "accelerance"}
        Kind of the returned FRFs.

    Returns
    -------
    ndarray, shape (n_loc, n_freq), complex
    """
    freq = np.asarray(freq, dtype=float)
    lam = pole_lambdas(lambdas)
    a = np.asarray(modal_constants, dtype=complex)
    if a.ndim != 2 or a.shape[0] != lam.size:
        raise ArgumentError(f"modal_constants must be (n_modes={lam.size}, n_loc); got {a.shape}")
    iw = 2j * np.pi * freq
    out = (a.T @ (1.0 / (iw[None, :] - lam[:, None]))) + (np.conj(a).T @ (1.0 / (iw[None, :] - np.conj(lam)[:, None])))
    if lower is not None:
        out = out - np.asarray(lower, dtype=float)[:, None] / (2 * np.pi * freq[None, :]) ** 2
    if upper is not None:
        out = out + np.asarray(upper, dtype=float)[:, None]
    return out * iw[None, :] ** kind_power(kind, "output")


@dataclass(frozen=True)
class LsfdResult:
    """Modal constants and residuals from :func:`lsfd`.

    Attributes
    ----------
    modal_constants : ndarray, shape (n_modes, n_loc), complex
        Receptance modal constants ``A_rj`` of the structure (m/N * rad/s for displacement per
        force), with the exponential window's effect removed (see :func:`lsfd`).
    lower : ndarray, shape (n_loc,)
        Lower residual ``L_j`` (model term ``-L_j / w^2``), zeros if not fitted.
    upper : ndarray, shape (n_loc,)
        Upper residual ``U_j``, zeros if not fitted.
    lambdas : ndarray, shape (n_modes,), complex
        The poles held fixed, rad/s (as in the FRFs, i.e. including any window's damping).
    kind : str
        Kind of the fitted FRFs.
    freq : ndarray, shape (n_freq_used,)
        Lines used in the fit, Hz.
    residual_rms : ndarray, shape (n_loc,)
        RMS of the fit error at each location, in the FRF's unit.
    window_decay : float
        Decay rate (1/s) of the exponential window of the fitted FRFs.
    fitted_constants : ndarray, shape (n_modes, n_loc), complex
        Residues ``R`` of the fitted FRFs' own quantity (``lambda'^p A'``, with the poles as
        fitted), used by :meth:`reconstruct`.
    constant_std : ndarray, shape (n_modes, n_loc), or None
        Standard deviation of the real and of the imaginary part of each ``modal_constants``
        entry (their mean variance), from the least-squares covariance
        ``s_j^2 (D^T D)^-1`` with ``s_j^2`` the fit's residual variance at location ``j``: the
        noise of the FRFs, as white over the lines, carried into the constants.
    """

    modal_constants: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    lambdas: np.ndarray
    kind: FrfKind
    freq: np.ndarray
    residual_rms: np.ndarray = field(repr=False)
    window_decay: float = 0.0
    fitted_constants: np.ndarray | None = field(default=None, repr=False)
    constant_std: np.ndarray | None = field(default=None, repr=False)

    def reconstruct(self, freq: np.ndarray | None = None, kind: FrfKind | None = None) -> np.ndarray:
        """The fitted model's FRFs, shape (n_loc, n_freq), on ``freq`` (default: the fitted lines).

        Parameters
        ----------
        freq : ndarray, shape (n_freq,), optional
            Lines to evaluate the model on, Hz; default :attr:`freq`, the lines fitted.
        kind : {"receptance", "mobility", "accelerance"}, optional
            FRF kind of the result; default :attr:`kind`, the kind fitted (the poles are the
            fitted ones, so any exponential window's damping is in the result).

        Returns
        -------
        ndarray, shape (n_loc, n_freq), complex

        Raises
        ------
        ArgumentError
            On a result built without its fitted constants (not by :func:`lsfd`).
        """
        if self.fitted_constants is None:
            raise ArgumentError("LsfdResult.reconstruct needs the fitted constants; this result was built "
                                "without them (use the one lsfd returns)")
        f = self.freq if freq is None else np.asarray(freq, dtype=float)
        power = kind_power(self.kind, "fitted")
        d = partial_fraction_basis(f, self.lambdas, power, True, True)
        r = self.fitted_constants
        x = np.concatenate([np.stack([r.real, r.imag], axis=1).reshape(2 * r.shape[0], -1),
                            self.lower[None], self.upper[None]])
        h = (d @ x.astype(complex)).T
        out = kind if kind is not None else self.kind
        if out == self.kind:
            return h
        from fullfield.analysis.modal.frf import convert
        return convert(h, f, self.kind, out)


def lsfd(frf: np.ndarray, freq: np.ndarray, poles, *, kind: FrfKind = "receptance",
         residuals: bool = True, band: tuple[float, float] | None = None,
         window_decay: float | None = None) -> LsfdResult:
    """Least-squares frequency-domain fit of modal constants with fixed poles (Eq. 4).

    Parameters
    ----------
    frf : ndarray, shape (n_loc, n_freq), complex
        Measured FRFs (e.g. camera receptances, m/N).
    freq : ndarray, shape (n_freq,)
        Lines, Hz. The 0 Hz line is ignored (the residual term ``-L / w^2`` is undefined there).
    poles : Poles or ndarray, shape (n_modes,), complex
        Poles in rad/s with positive imaginary part, as they appear in these FRFs: when the FRFs
        were computed with an exponential window, the poles identified on FRFs with the same
        window (``Poles.lambdas``), not the corrected ones.
    kind : {"receptance", "mobility", "accelerance"}
        What the FRFs are; the model is multiplied by ``(i w)^p`` accordingly.
    residuals : bool
        Fit the lower and upper residuals (Eq. 4); without them out-of-band modes and
        rigid-body motion bias the modal constants.
    band : (float, float), optional
        Use only lines in this band, Hz.
    window_decay : float, optional
        Decay rate (1/s) of the exponential window the FRFs were computed with; default: that of
        ``poles`` (``Poles.window_decay``), else 0. The window leaves the time-domain residues of
        the measured quantity unchanged but shifts the poles by ``-sigma``, so for mobility and
        accelerance the fitted receptance constants ``A'`` are converted back by
        ``A = R / lambda^p`` with ``R`` the fitted residue (p = 1, 2), ``lambda = lambda' + sigma``.

    Returns
    -------
    LsfdResult
        ``modal_constants`` (n_modes, n_loc) complex, ``lower`` and ``upper`` (n_loc,).
    """
    power = kind_power(kind, "FRF")
    lam = pole_lambdas(poles)
    h, freq, keep = fit_lines(frf, freq, band)
    idx = np.flatnonzero(keep)
    n_unknown = 2 * lam.size + (2 if residuals else 0)
    if 2 * idx.size < n_unknown:
        raise ArgumentError(f"{idx.size} lines cannot determine {n_unknown} unknowns per location; "
                            "widen the band or use fewer poles")
    # A contiguous run of lines lets the complex data be read as interleaved reals without a copy.
    if idx.size and idx[-1] - idx[0] + 1 == idx.size:
        sl = slice(idx[0], idx[-1] + 1)
        hk = h[:, sl]
        f = freq[sl]
    else:
        hk = h[:, idx]
        f = freq[idx]
    hk = np.asarray(hk, dtype=np.complex128)
    if hk.strides[-1] != 16:
        hk = np.ascontiguousarray(hk)
    dc = partial_fraction_basis(f, lam, power, residuals, residuals)
    dr = np.empty((2 * f.size, n_unknown))
    dr[0::2] = dc.real
    dr[1::2] = dc.imag
    scale = np.linalg.norm(dr, axis=0)
    q, r = np.linalg.qr(dr / scale)
    diag = np.abs(np.diag(r))
    if diag.min() < 1e-10 * diag.max():
        raise AnalysisError("the LSFD design matrix is singular: two poles coincide or a pole lies far "
                            "outside the band; check the selected poles")
    hr = hk.view(np.float64)  # (n_loc, 2 n_freq): re, im, re, im, ...
    # Q^T B for all locations in one product; (n_unknown, 2F) @ (2F, n_loc) runs faster in BLAS
    # than the transposed order on this shape.
    qtb = np.ascontiguousarray(q.T) @ hr.T  # (n_unknown, n_loc)
    # Any NaN/inf in a location's FRF makes its column of the product non-finite: checking the
    # small product instead of the data saves a full pass over the data.
    finite = np.isfinite(qtb).all(axis=0)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        raise ArgumentError(f"FRFs at locations {bad[:10].tolist()} contain NaN/inf; drop or repair them")
    x = solve_triangular(r, qtb) / scale[:, None]  # (n_unknown, n_loc)
    nm = lam.size
    res = x[0:2 * nm:2] + 1j * x[1:2 * nm:2]  # residues of the fitted quantity
    n_loc = h.shape[0]
    lower = x[2 * nm] if residuals else np.zeros(n_loc)
    upper = x[2 * nm + 1] if residuals else np.zeros(n_loc)
    # ||b - D x||^2 = ||b||^2 - ||Q^T b||^2 for the least-squares solution.
    ss = np.einsum("ij,ij->i", hr, hr) - np.einsum("ij,ij->j", qtb, qtb)
    rms = np.sqrt(np.maximum(ss, 0.0) / f.size)
    # Covariance of the unknowns: s^2 (D^T D)^-1, D = Q R diag(scale); s^2 from the residual.
    r_inv = solve_triangular(r, np.eye(n_unknown))
    unit_var = np.sum(r_inv**2, axis=1) / scale**2                      # diag (D^T D)^-1
    dof = max(2 * f.size - n_unknown, 1)
    s2 = np.maximum(ss, 0.0) / dof                                       # (n_loc,)
    res_var = 0.5 * (unit_var[0:2 * nm:2] + unit_var[1:2 * nm:2])[:, None] * s2[None, :]
    sigma = float(getattr(poles, "window_decay", 0.0) if window_decay is None else window_decay)
    # Receptance constants of the structure: the window kept the residues R = lambda^p A of the
    # measured quantity and moved the poles to lambda' = lambda - sigma.
    a = res / ((lam + sigma) ** power)[:, None] if power else res
    a_std = np.sqrt(res_var) / (np.abs(lam + sigma) ** power)[:, None] if power else np.sqrt(res_var)
    return LsfdResult(a, lower, upper, lam, kind, f, rms, sigma, res, a_std)


@dataclass(frozen=True)
class ModeShapes:
    """Real normal-mode shapes.

    Attributes
    ----------
    shapes : ndarray, shape (n_modes, n_loc)
        Real shapes. "mass-normalised": ``phi`` in kg^-1/2 (for displacement per force);
        "unit-max": each shape divided by its largest magnitude (sign kept relative to the
        driving point, i.e. as ``phi_j * phi_k``).
    scaling : {"mass-normalised", "unit-max"}
    collinearity : ndarray, shape (n_modes,)
        ``|sum v^2| / sum |v|^2`` of the complex shapes ``v = 2 i omega_d A``: 1 for real
        (normal) modes, lower for complex ones or noisy data.
    driving_point : int or None
        Location index used for mass normalisation.
    std : ndarray, shape (n_modes, n_loc), or None
        Standard deviation of each shape value from the FRFs' noise (the constants'
        `LsfdResult.constant_std` carried through the rotation and the scaling; the scaling's
        own uncertainty is left out); None when the constants came without it.
    """

    shapes: np.ndarray
    scaling: str
    collinearity: np.ndarray
    driving_point: int | None
    std: np.ndarray | None = None


def modal_shapes(modal_constants, lambdas=None, *, driving_point: int | None = None,
                 scaling: str | None = None) -> ModeShapes:
    """Convert complex modal constants to real normal-mode shapes.

    Parameters
    ----------
    modal_constants : LsfdResult or ndarray, shape (n_modes, n_loc), complex
        Receptance modal constants (an :class:`LsfdResult` carries its poles).
    lambdas : ndarray, shape (n_modes,), complex, optional
        Poles, rad/s; needed when ``modal_constants`` is an array.
    driving_point : int, optional
        Index of the location where the force acted (the driving point; for a roving hammer
        with a fixed accelerometer: the hit location at the accelerometer, by reciprocity).
    scaling : {"mass-normalised", "unit-max"}, optional
        Default: "mass-normalised" when ``driving_point`` is given, else "unit-max".

    Returns
    -------
    ModeShapes
        ``shapes`` (n_modes, n_loc) real, with the scaling recorded.
    """
    a_std = None
    if isinstance(modal_constants, LsfdResult):
        lam = modal_constants.lambdas if lambdas is None else pole_lambdas(lambdas)
        a = modal_constants.modal_constants
        a_std = modal_constants.constant_std
    else:
        if lambdas is None:
            raise ArgumentError("modal_shapes needs the poles (lambdas) with an array of modal constants")
        lam = pole_lambdas(lambdas)
        a = np.asarray(modal_constants, dtype=complex)
    if a.ndim != 2 or a.shape[0] != lam.size:
        raise ArgumentError(f"modal constants must be (n_modes={lam.size}, n_loc); got {a.shape}")
    if scaling is None:
        scaling = "mass-normalised" if driving_point is not None else "unit-max"
    if scaling not in ("mass-normalised", "unit-max"):
        raise ArgumentError(f"scaling {scaling!r} is unknown; use 'mass-normalised' or 'unit-max'")
    v = 2j * lam.imag[:, None] * a  # phi_j phi_k, real up to noise and non-proportional damping
    s2 = np.sum(v * v, axis=1)
    power = np.sum(np.abs(v) ** 2, axis=1)
    if np.any(power == 0):
        raise AnalysisError(f"modes {np.flatnonzero(power == 0).tolist()} have zero modal constants everywhere")
    collinearity = np.abs(s2) / power
    # Rotate each shape onto its best real line; theta in (-pi/2, pi/2] keeps the sign of Re(v).
    theta = 0.5 * np.angle(s2)
    psi = np.real(v * np.exp(-1j * theta)[:, None])
    # One real component of a (std a_std) rotated onto the real line, times 2 omega_d.
    psi_std = None if a_std is None else 2.0 * np.abs(lam.imag)[:, None] * a_std
    if scaling == "unit-max":
        peak = np.max(np.abs(psi), axis=1, keepdims=True)
        return ModeShapes(psi / peak, "unit-max", collinearity, driving_point,
                          None if psi_std is None else psi_std / peak)
    if driving_point is None:
        raise ArgumentError("mass-normalised shapes need the driving point's location index")
    k = int(driving_point)
    if not 0 <= k < a.shape[1]:
        raise ArgumentError(f"driving_point {k} is outside the {a.shape[1]} locations")
    pk = psi[:, k]
    bad = np.flatnonzero(pk <= 0)
    if bad.size:
        raise AnalysisError(f"at the driving point (location {k}) phi_k^2 <= 0 for modes {bad.tolist()}: "
                            "the point is at a node of those modes or is not the driving point; "
                            "use scaling='unit-max'")
    return ModeShapes(psi / np.sqrt(pk)[:, None], "mass-normalised", collinearity, k,
                      None if psi_std is None else psi_std / np.sqrt(pk)[:, None])
