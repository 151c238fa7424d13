"""Refinement of selected poles by nonlinear least squares on the FRFs (variable projection).

LSCF linearises the fit (it minimises ``N - H D`` instead of ``N / D - H``), which biases the
damping of lightly damped modes when the data are noisy. Here the poles are refined to
minimise the true output error of the modal model of Eq. 4 over all locations,

    sum_j || H_j - D(lambda) c_j ||^2,

with the linear unknowns ``c_j`` (modal constants and residuals) projected out: for given
poles they are the LSFD solution, so only the poles' real and imaginary parts are iterated
(Gauss-Newton / Levenberg-Marquardt from the LSCF values). For white noise on the FRFs this
is the maximum-likelihood estimate of the poles.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from analysis.errors import AnalysisError
from analysis.frf import FrfKind, _check_kind
from analysis.lsfd import _basis, _lambdas_of
from analysis.pole_selection import Poles

__all__ = ["refine_poles"]


def refine_poles(poles: Poles, frf: np.ndarray, freq: np.ndarray, *, kind: FrfKind = "accelerance",
                 residuals: bool = True, band: tuple[float, float] | None = None,
                 max_iterations: int = 50) -> Poles:
    """Refine poles by minimising the output error of the modal model on the FRFs.

    Parameters
    ----------
    poles : Poles
        Starting poles (e.g. from :func:`analysis.pole_selection.select_poles`), as in the FRFs.
    frf : ndarray, shape (n_loc, n_freq), complex
        The FRFs the poles came from (e.g. the accelerometers'); each location is normalised by
        its RMS so that every location weighs the same.
    freq : ndarray, shape (n_freq,)
        Lines, Hz. The 0 Hz line is ignored.
    kind : {"accelerance", "mobility", "receptance"}
        What the FRFs are.
    residuals : bool
        Include the lower and upper residuals of Eq. 4 in the model.
    band : (float, float), optional
        Use only lines in this band, Hz.
    max_iterations : int
        Limit on the solver's iterations (each costs about 2 n_modes + 1 LSFD fits).

    Returns
    -------
    Poles
        Same modes, refined ``lambdas`` (rad/s, as in the FRFs), same ``window_decay``.
    """
    power = _check_kind(kind, "FRF")
    lam0 = _lambdas_of(poles)
    freq = np.asarray(freq, dtype=float)
    h = np.atleast_2d(np.asarray(frf, dtype=complex))
    if h.shape[-1] != freq.size:
        raise AnalysisError(f"frf must be (n_loc, n_freq={freq.size}); got {np.shape(frf)}")
    keep = freq > 0
    if band is not None:
        keep &= (freq >= band[0]) & (freq <= band[1])
    f = freq[keep]
    h = h[:, keep]
    if not np.all(np.isfinite(h)):
        raise AnalysisError("FRFs contain NaN/inf inside the band; repair them or narrow the band")
    h = h / np.sqrt(np.mean(np.abs(h) ** 2, axis=1, keepdims=True))
    b = np.concatenate([h.real.T, h.imag.T])  # (2 F, n_loc)
    nm = lam0.size
    # Unknowns: decay rates and damped frequencies, scaled by their starting values.
    x0 = np.concatenate([-lam0.real, lam0.imag])
    scale = np.abs(x0)
    scale[:nm] = np.maximum(scale[:nm], 1e-3 * lam0.imag)

    def residual(u):
        x = u * scale
        lam = -x[:nm] + 1j * x[nm:]
        d = _basis(f, lam, power, residuals, residuals)
        dr = np.concatenate([d.real, d.imag])
        q, _ = np.linalg.qr(dr / np.linalg.norm(dr, axis=0))
        return (b - q @ (q.T @ b)).ravel()

    lo = np.concatenate([np.zeros(nm), 0.5 * np.ones(nm)])
    sol = least_squares(residual, np.ones(2 * nm), bounds=(lo, np.inf), method="trf", x_scale="jac",
                        max_nfev=max_iterations * (2 * nm + 1))
    if not sol.success:
        raise AnalysisError(f"pole refinement did not converge ({sol.message}); use the LSCF poles")
    x = sol.x * scale
    lam = -x[:nm] + 1j * x[nm:]
    if np.any(np.abs(lam.imag / lam0.imag - 1) > 0.05):
        raise AnalysisError("pole refinement moved a pole by more than 5 % in frequency: the start was "
                            "not a physical pole of these FRFs; check the selection")
    order = np.argsort(lam.imag)
    return Poles(lam[order], poles.window_decay, poles.support[order], poles.frequency_spread[order])
