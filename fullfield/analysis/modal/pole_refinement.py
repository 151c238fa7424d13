"""Refinement of selected poles by nonlinear least squares on the FRFs (variable projection).

LSCF linearises the fit (it minimises ``N - H D`` instead of ``N / D - H``), which biases the
damping of lightly damped modes when the data are noisy. Here the poles are refined to minimise
the output error of a modal model, with the linear unknowns (residues and residual terms)
projected out: for given poles they are a least-squares solution, so only the poles' real and
imaginary parts are iterated (from the LSCF values).

Two models:

- ``"local"`` (default): each pole on its own, on the lines within a few half-power bandwidths
  of it, with a complex constant and a complex slope per location standing for everything
  else (other modes, residuals, smooth distortions). Robust to what the global model lacks:
  modes above the band, suspension modes, a transducer's roll-off.
- ``"global"``: all selected poles together over the whole band with the lower and upper
  residuals of Eq. 4 (``sum_j || H_j - D(lambda) c_j ||^2``). For white noise on FRFs that the
  model describes exactly this is the maximum-likelihood estimate, the most accurate; but
  content the model lacks (an out-of-band mode close to the band edge) biases every pole.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.modal.basis import partial_fraction_basis, pole_lambdas
from fullfield.analysis.modal.lines import FrfKind, kind_power
from fullfield.analysis.modal.pole_selection import Poles

__all__ = ["refine_poles"]


def refine_poles(poles: Poles, frf: np.ndarray, freq: np.ndarray, *, kind: FrfKind = "accelerance",
                 method: str = "local", residuals: bool = True, band: tuple[float, float] | None = None,
                 bandwidths: float = 10.0, min_lines: int = 15, max_iterations: int = 50) -> Poles:
    """Refine poles by minimising the output error of the modal model on the FRFs.

    Parameters
    ----------
    poles : Poles
        Starting poles (e.g. from :func:`analysis.modal.select_poles`), as in the FRFs.
    frf : ndarray, shape (n_loc, n_freq), complex
        The FRFs the poles came from (e.g. the accelerometers'); each location is normalised by
        its RMS so that every location weighs the same.
    freq : ndarray, shape (n_freq,)
        Lines, Hz. The 0 Hz line is ignored.
    kind : {"accelerance", "mobility", "receptance"}
        What the FRFs are.
    method : {"local", "global"}
        Each pole on the lines around it, or all poles over the whole band (module docstring).
    residuals : bool
        "global": include the lower and upper residuals of Eq. 4 in the model.
    band : (float, float), optional
        Use only lines in this band, Hz.
    bandwidths : float
        "local": half-width of each pole's band, in half-power bandwidths ``2 zeta f`` of the
        pole as in the FRFs (a window's damping included).
    min_lines : int
        "local": the band's half-width is at least this many lines.
    max_iterations : int
        Limit on the solver's iterations (each costs about 2 n_modes + 1 LSFD fits).

    Returns
    -------
    Poles
        Same modes, refined ``lambdas`` (rad/s, as in the FRFs), same ``window_decay``, and
        ``lambda_std`` from the fit's covariance (so ``damping_std`` and ``frequency_std``).
    """
    power = kind_power(kind, "FRF")
    lam0 = pole_lambdas(poles)
    freq = np.asarray(freq, dtype=float)
    h = np.atleast_2d(np.asarray(frf, dtype=complex))
    if h.shape[-1] != freq.size:
        raise ArgumentError(f"frf must be (n_loc, n_freq={freq.size}); got {np.shape(frf)}")
    keep = freq > 0
    if band is not None:
        keep &= (freq >= band[0]) & (freq <= band[1])
    f = freq[keep]
    h = h[:, keep]
    if not np.all(np.isfinite(h)):
        raise ArgumentError("FRFs contain NaN/inf inside the band; repair them or narrow the band")
    if method == "local":
        fits = [_refine_local(lam0, r, h, f, bandwidths, min_lines, max_iterations) for r in range(lam0.size)]
        lam = np.array([fit[0] for fit in fits])
        std = np.array([fit[1] for fit in fits])
    elif method == "global":
        lam, std = _refine_global(lam0, h, f, power, residuals, max_iterations)
    else:
        raise ArgumentError(f"refinement method {method!r} is unknown; use 'local' or 'global'")
    if np.any(np.abs(lam.imag / lam0.imag - 1) > 0.05):
        raise AnalysisError("pole refinement moved a pole by more than 5 % in frequency: the start was "
                            "not a physical pole of these FRFs; check the selection")
    order = np.argsort(lam.imag)
    return Poles(lam[order], poles.window_decay, poles.support[order], poles.frequency_spread[order],
                 lambda_std=std[order])


def _parameter_std(sol) -> np.ndarray:
    """Standard deviations of a least-squares solution's parameters, from J^T J and the residual.

    The residual's lines are treated as independent with one variance, estimated from the
    fit itself; correlated noise between lines (a window spreads it) makes this an estimate.
    """
    jac = np.asarray(sol.jac, float)
    dof = max(jac.shape[0] - jac.shape[1], 1)
    variance = float(np.sum(sol.fun ** 2)) / dof
    try:
        covariance = np.linalg.pinv(jac.T @ jac) * variance
    except np.linalg.LinAlgError:
        return np.full(jac.shape[1], np.nan)
    return np.sqrt(np.clip(np.diag(covariance), 0.0, None))


def _normalised(h: np.ndarray) -> np.ndarray:
    """Real-stacked data (2 n_freq, n_loc), every location scaled to unit RMS."""
    rms = np.sqrt(np.mean(np.abs(h) ** 2, axis=1, keepdims=True))
    if np.any(rms == 0):
        raise AnalysisError("an FRF is zero on the lines used for refinement")
    h = h / rms
    return np.concatenate([h.real.T, h.imag.T])


def _projection_residual(d: np.ndarray, b: np.ndarray) -> np.ndarray:
    dr = np.concatenate([d.real, d.imag])
    q, _ = np.linalg.qr(dr / np.linalg.norm(dr, axis=0))
    return (b - q @ (q.T @ b)).ravel()


def _refine_local(lam0: np.ndarray, r: int, h: np.ndarray, f: np.ndarray, bandwidths: float,
                  min_lines: int, max_iterations: int) -> tuple[complex, complex]:
    lam_r = lam0[r]
    fr = lam_r.imag / (2 * np.pi)
    df = np.min(np.diff(f)) if f.size > 1 else 1.0
    half = max(bandwidths * (-lam_r.real / np.pi), min_lines * df)
    sel = np.abs(f - fr) <= half
    if np.count_nonzero(sel) < 8:
        raise AnalysisError(f"too few lines around {fr:.6g} Hz to refine its pole; use method='global'")
    fs = f[sel]
    b = _normalised(h[:, sel])
    s = 2j * np.pi * fs
    # Other selected poles inside this band are kept fixed in the model.
    others = np.delete(lam0, r)
    others = others[np.abs(others.imag / (2 * np.pi) - fr) <= half]
    columns = [np.ones_like(s), 1j * np.ones_like(s), s - 2j * np.pi * fr, 1j * (s - 2j * np.pi * fr)]
    for lo in others:
        p, q = 1 / (s - lo), 1 / (s - np.conj(lo))
        columns += [p + q, 1j * (p - q)]
    fixed = np.stack(columns, axis=1)
    x0 = np.array([-lam_r.real, lam_r.imag])
    scale = np.abs(x0)

    def residual(u):
        lam = -u[0] * scale[0] + 1j * u[1] * scale[1]
        p, q = 1 / (s - lam), 1 / (s - np.conj(lam))
        return _projection_residual(np.concatenate([np.stack([p + q, 1j * (p - q)], axis=1), fixed], axis=1), b)

    sol = least_squares(residual, np.ones(2), bounds=([0.0, 0.5], [np.inf, 2.0]), method="trf",
                        x_scale="jac", max_nfev=max_iterations * 3)
    if not sol.success:
        raise AnalysisError(f"pole refinement at {fr:.6g} Hz did not converge ({sol.message}); use the LSCF poles")
    std = _parameter_std(sol) * scale
    return complex(-sol.x[0] * scale[0] + 1j * sol.x[1] * scale[1]), complex(std[0], std[1])


def _refine_global(lam0: np.ndarray, h: np.ndarray, f: np.ndarray, power: int, residuals: bool,
                   max_iterations: int) -> tuple[np.ndarray, np.ndarray]:
    b = _normalised(h)  # (2 F, n_loc)
    nm = lam0.size
    # Unknowns: decay rates and damped frequencies, scaled by their starting values.
    x0 = np.concatenate([-lam0.real, lam0.imag])
    scale = np.abs(x0)
    scale[:nm] = np.maximum(scale[:nm], 1e-3 * lam0.imag)

    def residual(u):
        x = u * scale
        lam = -x[:nm] + 1j * x[nm:]
        return _projection_residual(partial_fraction_basis(f, lam, power, residuals, residuals), b)

    lo = np.concatenate([np.zeros(nm), 0.5 * np.ones(nm)])
    sol = least_squares(residual, np.ones(2 * nm), bounds=(lo, np.inf), method="trf", x_scale="jac",
                        max_nfev=max_iterations * (2 * nm + 1))
    if not sol.success:
        raise AnalysisError(f"pole refinement did not converge ({sol.message}); use the LSCF poles")
    x = sol.x * scale
    std = _parameter_std(sol) * scale
    return -x[:nm] + 1j * x[nm:], std[:nm] + 1j * std[nm:]
