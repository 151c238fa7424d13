"""LSCF: poles from FRFs by a common-denominator rational fit in z = exp(i w dt) (Eq. 2).

Each location's FRF is modelled as ``N_j(z) / D(z)`` with polynomials of order n in
``z = exp(i w dt)``, ``dt = 1 / (2 f_max)`` (so the band maps onto the upper half of the unit
circle), real coefficients. The linearised error ``N_j - H_j D`` is minimised in least squares;
the numerator coefficients are eliminated, leaving the reduced normal equations
``M = sum_j (T_j - S_j^T R^-1 S_j)`` for the denominator, solved with its highest coefficient
fixed to 1. The roots of ``D`` are ``z_r = exp(lambda_r dt)``.

The matrices for the highest order hold those of every lower order as leading blocks, so they
are formed once and every order costs only a small solve and a polynomial root.

Stability between consecutive orders (the stabilization chart): a pole is stable in frequency
when the nearest pole of the previous order is within ``tol_freq`` (relative), in damping when
also the damping ratios agree within ``tol_damping`` (relative), and in shape when also the
MAC of their residue vectors over the locations (an LSFD fit with that order's poles) reaches
``mac_min``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.modal.basis import partial_fraction_basis
from fullfield.analysis.modal.lines import FrfKind, fit_lines, kind_power

__all__ = ["StabilityData", "lscf", "pole_frequency_damping"]


def pole_frequency_damping(lambdas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequency (Hz) and damping ratio of poles ``-zeta w + i w sqrt(1 - zeta^2)``.

    Parameters
    ----------
    lambdas : ndarray, shape (n,), complex, rad/s

    Returns
    -------
    freq : ndarray, shape (n,)
        Natural frequency ``|lambda| / 2 pi``, Hz.
    damping : ndarray, shape (n,)
        ``-Re(lambda) / |lambda|``.
    """
    lam = np.asarray(lambdas, dtype=complex)
    w = np.abs(lam)
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = np.where(w > 0, -lam.real / w, 0.0)
    return w / (2 * np.pi), zeta


@dataclass(frozen=True)
class StabilityData:
    """Poles of every model order, with their stability flags (a stabilization chart).

    One entry per pole with positive imaginary part, all orders concatenated.

    Attributes
    ----------
    orders : ndarray, shape (n_orders,), int
        The model orders computed.
    order : ndarray, shape (n_poles,), int
        Model order of each pole.
    lambdas : ndarray, shape (n_poles,), complex
        Poles as identified, rad/s (in the FRFs' terms: with any window's damping).
    frequency : ndarray, shape (n_poles,)
        Natural frequency, Hz, after removing the window's damping.
    damping : ndarray, shape (n_poles,)
        Damping ratio after removing the window's damping.
    physical : ndarray, shape (n_poles,), bool
        Decaying (after correction) and inside the band.
    stable_freq, stable_damping, stable_shape : ndarray, shape (n_poles,), bool
        Stability with respect to the previous order (cumulative: shape implies damping implies
        frequency).
    residues : ndarray, shape (n_poles, n_loc), complex
        Receptance modal constants of each pole at each location from an LSFD fit with that
        order's physical poles (zeros for non-physical poles).
    band : (float, float)
        Frequencies fitted, Hz.
    window_decay : float
        Exponential window decay rate (1/s) that was removed from ``frequency`` and ``damping``.
    kind : str
        Kind of the FRFs fitted.
    tol_freq, tol_damping, mac_min : float
        The stability criteria used.
    """

    orders: np.ndarray
    order: np.ndarray
    lambdas: np.ndarray
    frequency: np.ndarray
    damping: np.ndarray
    physical: np.ndarray
    stable_freq: np.ndarray
    stable_damping: np.ndarray
    stable_shape: np.ndarray
    residues: np.ndarray
    band: tuple[float, float]
    window_decay: float
    kind: FrfKind
    tol_freq: float
    tol_damping: float
    mac_min: float

    def at_order(self, n: int) -> np.ndarray:
        """Indices (into the per-pole arrays) of the poles of model order ``n``.

        Parameters
        ----------
        n : int
            Model order, one of :attr:`orders` (any other gives no indices).

        Returns
        -------
        ndarray, shape (n_poles_at_n,), int
            Increasing indices of the poles with ``order == n``.
        """
        return np.flatnonzero(self.order == n)


def _mac_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    num = np.abs(np.sum(np.conj(a) * b, axis=-1)) ** 2
    den = np.sum(np.abs(a) ** 2, axis=-1) * np.sum(np.abs(b) ** 2, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, num / den, 0.0)


def _residues(h: np.ndarray, f: np.ndarray, lam: np.ndarray, power: int) -> np.ndarray:
    """LSFD modal constants (n_modes, n_loc) for the stability check (least squares, robust)."""
    d = partial_fraction_basis(f, lam, power, True, True)
    dr = np.concatenate([d.real, d.imag])
    br = np.concatenate([h.real.T, h.imag.T])
    scale = np.linalg.norm(dr, axis=0)
    scale[scale == 0] = 1.0
    # Pivoted QR (gelsy) copes with the near-duplicate poles of high orders and is fast.
    x = scipy.linalg.lstsq(dr / scale, br, lapack_driver="gelsy", check_finite=False)[0] / scale[:, None]
    return (x[0:2 * lam.size:2] + 1j * x[1:2 * lam.size:2])


def lscf(frf: np.ndarray, freq: np.ndarray, max_order: int = 60, *, min_order: int = 2, step: int = 2,
         band: tuple[float, float] | None = None, kind: FrfKind = "accelerance", window_decay: float = 0.0,
         tol_freq: float = 0.01, tol_damping: float = 0.05, mac_min: float = 0.98) -> StabilityData:
    """Least-squares complex frequency (LSCF) poles over increasing model orders.

    Parameters
    ----------
    frf : ndarray, shape (n_loc, n_freq), complex
        FRFs (e.g. the accelerometers' accelerances). Each location is normalised by its RMS,
        so every location weighs the same.
    freq : ndarray, shape (n_freq,)
        Lines, Hz, equally spaced. The 0 Hz line is ignored.
    max_order : int
        Highest polynomial order (up to ``max_order / 2`` modes).
    min_order, step : int
        Orders ``min_order, min_order + step, ..., max_order``.
    band : (float, float), optional
        Fit only these lines, Hz.
    kind : {"accelerance", "mobility", "receptance"}
        What the FRFs are (used for the residues of the shape-stability check).
    window_decay : float
        Decay rate (1/s) of the exponential window the FRFs were computed with; removed from
        the reported frequency and damping.
    tol_freq, tol_damping, mac_min : float
        Stability criteria (relative frequency change, relative damping change, residue MAC).

    Returns
    -------
    StabilityData
    """
    power = kind_power(kind, "FRF")
    h, freq, keep = fit_lines(frf, freq, band)
    f = freq[keep]
    h = np.asarray(h[:, keep], dtype=complex)
    if not np.all(np.isfinite(h)):
        raise ArgumentError("FRFs contain NaN/inf inside the band; repair them or narrow the band")
    if min_order < 1 or step < 1 or max_order < min_order:
        raise ArgumentError(f"orders must satisfy 1 <= min_order <= max_order, step >= 1; got "
                            f"{min_order}, {max_order}, {step}")
    if f.size < max_order + 2:
        raise ArgumentError(f"{f.size} lines are too few for model order {max_order}; lower max_order")
    rms = np.sqrt(np.mean(np.abs(h) ** 2, axis=1))
    if np.any(rms == 0):
        raise AnalysisError(f"FRFs at locations {np.flatnonzero(rms == 0).tolist()} are zero")
    hn = h / rms[:, None]
    f_max = f.max()
    dt = 1.0 / (2.0 * f_max)
    n = max_order
    # R, S_j, T_j are Toeplitz: entry (r, s) depends on s - r only, through the sums
    # c[k] = sum_f w_f exp(i w_f dt k), k = -n..n. One matrix product gives them all.
    k = np.arange(-n, n + 1)
    basis = np.exp(1j * 2 * np.pi * f[:, None] * dt * k[None, :])  # (F, 2n+1)
    weights = np.vstack([np.ones(f.size), hn, np.abs(hn) ** 2])  # (1 + 2 n_loc, F)
    c = (weights.astype(complex) @ basis).real  # (1 + 2 n_loc, 2n+1)
    lag = np.arange(n + 1)[None, :] - np.arange(n + 1)[:, None] + n  # index of s - r
    n_loc = h.shape[0]
    r_full = c[0][lag]
    s_full = -c[1:1 + n_loc][:, lag]
    t_full = c[1 + n_loc:][:, lag]

    orders = np.arange(min_order, max_order + 1, step)
    rec: dict[str, list[np.ndarray]] = {k: [] for k in ("order", "lam", "phys", "res")}
    lo, hi = float(f.min()), float(f_max)
    for m in orders:
        r = r_full[:m + 1, :m + 1]
        s = s_full[:, :m + 1, :m + 1]
        x = np.linalg.solve(r, s.transpose(1, 0, 2).reshape(m + 1, -1)).reshape(m + 1, n_loc, m + 1)
        mm = t_full[:, :m + 1, :m + 1].sum(axis=0) - np.einsum("jri,rjk->ik", s, x)
        try:
            alpha = np.linalg.solve(mm[:m, :m], -mm[:m, m])
        except np.linalg.LinAlgError:
            alpha = np.linalg.lstsq(mm[:m, :m], -mm[:m, m], rcond=None)[0]
        coeffs = np.concatenate([alpha, [1.0]])
        # A singular order (e.g. pure noise) gives no poles rather than NaN ones.
        z = np.roots(coeffs[::-1]) if np.all(np.isfinite(coeffs)) else np.zeros(0, complex)
        z = z[np.isfinite(z) & (z != 0)]
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            lam = np.log(z) / dt
        lam = lam[np.isfinite(lam)]
        lam = lam[lam.imag > 0]
        lam = lam[np.argsort(lam.imag)]
        fn, zeta = pole_frequency_damping(lam + window_decay)
        phys = (lam.real + window_decay < 0) & (fn >= lo) & (fn <= hi)
        res = np.zeros((lam.size, h.shape[0]), complex)
        if np.any(phys) and 2 * f.size > 2 * np.count_nonzero(phys) + 2:
            res[phys] = _residues(h, f, lam[phys], power)
        rec["order"].append(np.full(lam.size, m))
        rec["lam"].append(lam)
        rec["phys"].append(phys)
        rec["res"].append(res)

    order = np.concatenate(rec["order"]).astype(int)
    lam = np.concatenate(rec["lam"])
    phys = np.concatenate(rec["phys"])
    res = np.concatenate(rec["res"]) if lam.size else np.zeros((0, h.shape[0]), complex)
    fn, zeta = pole_frequency_damping(lam + window_decay)
    sf = np.zeros(lam.size, bool)
    sd = np.zeros(lam.size, bool)
    ss = np.zeros(lam.size, bool)
    for prev, cur in zip(orders[:-1], orders[1:]):
        ic = np.flatnonzero((order == cur) & phys)
        ip = np.flatnonzero((order == prev) & phys)
        if ic.size == 0 or ip.size == 0:
            continue
        near = ip[np.argmin(np.abs(fn[ic][:, None] - fn[ip][None, :]), axis=1)]
        okf = np.abs(fn[ic] - fn[near]) <= tol_freq * fn[ic]
        with np.errstate(divide="ignore", invalid="ignore"):
            okd = okf & (np.abs(zeta[ic] - zeta[near]) <= tol_damping * np.abs(zeta[ic]))
        oks = okd & (_mac_rows(res[ic], res[near]) >= mac_min)
        sf[ic], sd[ic], ss[ic] = okf, okd, oks
    return StabilityData(orders, order, lam, fn, zeta, phys, sf, sd, ss, res, (lo, hi), float(window_decay),
                         kind, tol_freq, tol_damping, mac_min)
