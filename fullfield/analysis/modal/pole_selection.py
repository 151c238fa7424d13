"""Automatic selection of physical poles from LSCF stability data (no GUI, no guesses needed).

A physical mode reappears at nearly the same frequency, damping and shape at every order once
the order is high enough to hold it; a mathematical (noise) pole wanders. The selection:

1. candidates: physical poles (decaying, inside the band, away from the band edges, damping
   below ``max_damping``) that are stable in frequency, damping and shape;
2. clustering across orders: candidates sorted by frequency, a new cluster wherever the gap to
   the previous candidate exceeds ``cluster_tol`` (relative);
3. a cluster is a mode when it holds poles of at least ``min_fraction`` of the orders from its
   first appearance up (and at least ``min_count`` orders);
4. each mode's pole is the median (real and imaginary part separately) over its cluster, one
   pole per order (the one nearest the cluster's median frequency).

With ``approx_frequencies`` the user overrides step 3: for each given frequency the nearest
cluster is taken (within ``approx_tol``), whatever its size.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.modal.lscf import StabilityData, pole_frequency_damping

__all__ = ["Poles", "select_poles"]


@dataclass(frozen=True)
class Poles:
    """Selected poles.

    Attributes
    ----------
    lambdas : ndarray, shape (n_modes,), complex
        Poles as they appear in the FRFs they came from, rad/s (including an exponential
        window's damping): the ones to hold fixed in :func:`analysis.modal.lsfd` on FRFs
        computed with the same window.
    window_decay : float
        The window's decay rate, 1/s (0 if none).
    support : ndarray, shape (n_modes,), int
        Number of model orders at which each pole was found stable.
    frequency_spread : ndarray, shape (n_modes,)
        Relative spread (interquartile range / median) of the natural frequency in the cluster.
    lambda_std : ndarray, shape (n_modes,), complex, or None
        Standard deviation of each pole's real part (decay rate) and imaginary part (damped
        frequency), rad/s, as ``std_real + 1j * std_imag``; from the fit's covariance when
        the poles were refined (`analysis.modal.refine_poles`), None otherwise.
    """

    lambdas: np.ndarray
    window_decay: float
    support: np.ndarray
    frequency_spread: np.ndarray
    lambda_std: np.ndarray | None = None

    @property
    def physical_lambdas(self) -> np.ndarray:
        """The structure's poles, rad/s, shape (n_modes,): the window's damping removed."""
        return self.lambdas + self.window_decay

    @property
    def frequencies(self) -> np.ndarray:
        """Natural frequencies, Hz, shape (n_modes,)."""
        return pole_frequency_damping(self.physical_lambdas)[0]

    @property
    def damping(self) -> np.ndarray:
        """Damping ratios (fraction of critical), shape (n_modes,)."""
        return pole_frequency_damping(self.physical_lambdas)[1]

    @property
    def damping_std(self) -> np.ndarray:
        """Standard deviation of the damping ratios, shape (n_modes,); NaN when not known.

        To first order ``zeta = -Re(lambda) / |lambda|``; the decay rate's deviation
        dominates for light damping, so ``std(zeta) ~ std(Re lambda) / |lambda|``.
        """
        if self.lambda_std is None:
            return np.full(self.lambdas.shape, np.nan)
        return np.abs(np.real(self.lambda_std)) / np.abs(self.physical_lambdas)

    @property
    def frequency_std(self) -> np.ndarray:
        """Standard deviation of the natural frequencies, Hz, shape (n_modes,); NaN when not known."""
        if self.lambda_std is None:
            return np.full(self.lambdas.shape, np.nan)
        return np.abs(np.imag(self.lambda_std)) / (2 * np.pi)

    def __len__(self) -> int:
        return int(self.lambdas.size)


def _clusters(freq: np.ndarray, tol: float) -> list[np.ndarray]:
    """Groups of indices into ``freq`` (sorted internally) with relative gaps <= tol."""
    if freq.size == 0:
        return []
    idx = np.argsort(freq)
    fs = freq[idx]
    cuts = np.flatnonzero(np.diff(fs) > tol * fs[1:]) + 1
    return np.split(idx, cuts)


def _cluster_pole(members: np.ndarray, sd: StabilityData) -> tuple[complex, int, float]:
    """Median pole of a cluster, with one pole per order."""
    f = sd.frequency[members]
    med = np.median(f)
    picks = []
    for m in np.unique(sd.order[members]):
        at = members[sd.order[members] == m]
        picks.append(at[np.argmin(np.abs(sd.frequency[at] - med))])
    chosen = np.asarray(picks)
    lam = sd.lambdas[chosen]
    pole = complex(np.median(lam.real), np.median(lam.imag))
    fc = sd.frequency[chosen]
    q75, q25 = np.percentile(fc, [75, 25])
    return pole, chosen.size, float((q75 - q25) / np.median(fc))


def select_poles(stability: StabilityData, approx_frequencies: Sequence[float] | None = None, *,
                 criteria: str = "shape", cluster_tol: float = 0.005, min_fraction: float = 0.5,
                 min_count: int = 4, max_damping: float = 0.1, edge: float = 0.01,
                 approx_tol: float = 0.05) -> Poles:
    """Pick the physical poles from a stabilization chart, automatically.

    Parameters
    ----------
    stability : StabilityData
        From :func:`analysis.modal.lscf`.
    approx_frequencies : sequence of float, optional
        Approximate natural frequencies, Hz, to override the automatic choice: one pole per
        frequency, the nearest stable cluster within ``approx_tol`` (relative).
    criteria : {"frequency", "damping", "shape"}
        Which stability a candidate must have ("shape" implies damping and frequency).
    cluster_tol : float
        Relative frequency gap that separates clusters.
    min_fraction : float
        Fraction of the orders (from the cluster's first order up) a cluster must span.
    min_count : int
        Fewest orders a cluster must span.
    max_damping : float
        Candidates with larger damping ratio are discarded.
    edge : float
        Candidates within this fraction of the band width from either band edge are discarded
        (out-of-band modes leave stable poles there).
    approx_tol : float
        Relative tolerance for matching ``approx_frequencies``.

    Returns
    -------
    Poles
        Sorted by frequency; ``frequencies`` (n_modes,) Hz, ``damping`` (n_modes,),
        ``lambdas`` (n_modes,) complex rad/s.
    """
    flags = {"frequency": stability.stable_freq, "damping": stability.stable_damping,
             "shape": stability.stable_shape}
    if criteria not in flags:
        raise ArgumentError(f"criteria {criteria!r} is unknown; use one of {sorted(flags)}")
    lo, hi = stability.band
    margin = edge * (hi - lo)
    fn, zeta = stability.frequency, stability.damping
    inside = stability.physical & (fn > lo + margin) & (fn < hi - margin) & (zeta < max_damping)
    cand = np.flatnonzero(inside & flags[criteria])
    groups = [cand[g] for g in _clusters(fn[cand], cluster_tol)]
    poles, support, spread = [], [], []
    if approx_frequencies is None:
        for g in groups:
            first = stability.order[g].min()
            n_possible = np.count_nonzero(stability.orders >= first)
            n_have = np.unique(stability.order[g]).size
            if n_have >= max(min_count, min_fraction * n_possible):
                p, c, s = _cluster_pole(g, stability)
                poles.append(p)
                support.append(c)
                spread.append(s)
        if not poles:
            raise AnalysisError("no pole is stable over enough model orders: raise max_order in lscf, "
                                "check the FRFs (band, noise), or pass approx_frequencies")
    else:
        if not groups:
            raise AnalysisError(f"no stable pole in the chart to match {list(approx_frequencies)} Hz; "
                                "raise max_order in lscf or relax the criteria")
        centres = np.array([np.median(fn[g]) for g in groups])
        taken: dict[int, float] = {}
        for fa in approx_frequencies:
            k = int(np.argmin(np.abs(centres - fa)))
            if k in taken:
                raise AnalysisError(f"{taken[k]} Hz and {fa} Hz both match the pole at {centres[k]:.6g} Hz; "
                                    "give one approximate frequency per mode")
            taken[k] = fa
            if abs(centres[k] - fa) > approx_tol * fa:
                raise AnalysisError(f"no stable pole within {100 * approx_tol:g} % of {fa} Hz (nearest "
                                    f"{centres[k]:.6g} Hz); check the frequency or relax the criteria")
            p, c, s = _cluster_pole(groups[k], stability)
            poles.append(p)
            support.append(c)
            spread.append(s)
    lam = np.asarray(poles, dtype=complex)
    order = np.argsort(lam.imag)
    return Poles(lam[order], stability.window_decay, np.asarray(support)[order], np.asarray(spread)[order])
