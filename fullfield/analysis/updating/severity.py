"""Whether there is an anomaly, where, and how much bending compliance it adds, with intervals.

What a few modes seen through the camera's subsets determine of a local anomaly is not its
depth and width apart but the bending compliance it adds (docs/accuracy.md): the excess
compliance

    C = integral (EI_ref / EI(x) - 1) dx,

the length of healthy beam whose bending compliance the anomaly adds, ``EI_ref`` the healthy
section's. This module reads it, its position and whether it is there at all off an updated
stiffness profile and the profile's covariance (`analysis.updating.uncertainty`); the figures'
standard deviations come from the covariance by the first-order (delta) method.

- **Where, and how much.** The anomaly's region is the run of positive excess compliance
  (smoothed over `SMOOTH_ELEMENTS`) around its largest value: the estimate spreads a short
  anomaly over its dip, so the region holds what the update made of it. Its position is the
  centroid of the excess compliance over the region, and its compliance the integral there.
- **Detection.** The region is where the profile's largest dip is, so on a healthy beam it
  finds the largest wiggle: a plain bound on its compliance would flag noise far more often
  than 2.5 %. The test is on the largest dip itself: the same statistic (the region's
  compliance, found the same way) is computed for `NULL_DRAWS` profiles drawn from the
  profile's own covariance around a healthy beam, and the anomaly is *detected* when its
  compliance is above the draws' 95th percentile (and above zero at its lower 95 % bound), a
  test of false-alarm rate 5 % where the covariance is right; the rate measured on healthy
  virtual labs is in docs/accuracy.md. The draws use a fixed seed: the same profile gives the
  same answer. The same integral over the whole span the modes determine (``span``: the free
  ends left out), where noise and wiggles cancel, is kept beside it (``span_compliance_m``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fullfield.analysis.errors import ArgumentError

__all__ = ["DETECTION_Z", "NULL_DRAWS", "NULL_QUANTILE", "SMOOTH_ELEMENTS", "AnomalyFigures", "anomaly_figures", "relative_stiffness"]

#: The detection test and the intervals are two-sided 95 % normal bounds.
DETECTION_Z = 1.96
#: Elements of the moving average that finds the anomaly's region (noise of single elements
#: does not split it).
SMOOTH_ELEMENTS = 5
#: Healthy profiles drawn from the covariance for the detection's threshold, and their quantile.
NULL_DRAWS = 400
NULL_QUANTILE = 0.95


@dataclass(frozen=True)
class AnomalyFigures:
    """The figures of one route's anomaly, each with its standard deviation.

    Attributes
    ----------
    detected : bool
        Whether the region's excess compliance is above zero at its lower 95 % bound.
    span_compliance_m, span_compliance_std_m : float
        Excess compliance over the whole determined span and its standard deviation, m.
    position_m, position_std_m : float
        Centroid of the excess compliance over the anomaly's region and its standard
        deviation, m from the left end; NaN when no anomaly is detected.
    compliance_m, compliance_std_m : float
        Excess compliance over the region and its standard deviation, m.
    region_m : tuple of float
        The region (first, last element centre), m.
    reason : str
        The test's outcome in words (what was compared with what).
    """

    detected: bool
    span_compliance_m: float
    span_compliance_std_m: float
    position_m: float
    position_std_m: float
    compliance_m: float
    compliance_std_m: float
    region_m: tuple[float, float]
    reason: str


def relative_stiffness(heights: np.ndarray, height_cov: np.ndarray, nominal_height: float,
                       moduli: np.ndarray | None = None, reference_modulus: float | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Each element's bending stiffness relative to the healthy section, and its covariance.

    Parameters
    ----------
    heights : ndarray, shape (k,)
        Updated heights, m.
    height_cov : ndarray, shape (k, k)
        Their covariance, m^2.
    nominal_height : float
        The healthy section's height, m.
    moduli : ndarray, shape (k,), optional
        Per-element moduli, Pa, when they differ along the beam (their spread then counts as
        stiffness; their covariance is not included).
    reference_modulus : float, optional
        The healthy modulus, Pa (with `moduli`).

    Returns
    -------
    stiffness : ndarray, shape (k,)
        ``EI / EI_ref = (E / E_ref) (h / h_ref)^3``.
    covariance : ndarray, shape (k, k)
        Its covariance from the heights' (first order).
    """
    h = np.asarray(heights, float)
    if not nominal_height > 0:
        raise ArgumentError(f"relative_stiffness: nominal height must be > 0 m, got {nominal_height!r}")
    ratio = h / nominal_height
    factor = np.ones_like(h) if moduli is None else np.asarray(moduli, float) / float(reference_modulus or 1.0)
    stiffness = factor * ratio ** 3
    gradient = factor * 3.0 * ratio ** 2 / nominal_height
    return stiffness, gradient[:, None] * np.asarray(height_cov, float) * gradient[None, :]


def anomaly_figures(centres: np.ndarray, lengths: np.ndarray, stiffness: np.ndarray, covariance: np.ndarray,
                    span: np.ndarray) -> AnomalyFigures:
    """Detection, position and excess compliance of the anomaly in a stiffness profile.

    Parameters
    ----------
    centres : ndarray, shape (k,)
        Element centres, m, increasing.
    lengths : ndarray, shape (k,)
        Element lengths, m.
    stiffness : ndarray, shape (k,)
        Relative bending stiffness ``EI / EI_ref`` of each element (`relative_stiffness`).
    covariance : ndarray, shape (k, k)
        Its covariance.
    span : ndarray of bool, shape (k,)
        The elements the data determine (the free ends left out).

    Returns
    -------
    AnomalyFigures
        The figures, NaN where not determined (with the reason).

    Raises
    ------
    ArgumentError
        On arrays of different lengths, a span with no element, or a stiffness that is not
        positive.
    """
    x = np.asarray(centres, float)
    dx = np.asarray(lengths, float)
    k = np.asarray(stiffness, float)
    inside = np.asarray(span, bool)
    cov = np.asarray(covariance, float)
    n = x.size
    if not (dx.shape == k.shape == inside.shape == (n,)) or cov.shape != (n, n):
        raise ArgumentError("anomaly_figures: centres, lengths, stiffness and span need one value per element and "
                            f"the covariance {n} x {n}")
    if not inside.any():
        raise ArgumentError("anomaly_figures: the span holds no element")
    if np.any(k <= 0) or not np.all(np.isfinite(k)):
        raise ArgumentError("anomaly_figures: the stiffness profile must be positive and finite")
    excess = 1.0 / k - 1.0                       # per unit length
    d_excess = -1.0 / k ** 2                     # d excess / d stiffness

    def integral(mask: np.ndarray) -> tuple[float, float]:
        gradient = np.where(mask, d_excess * dx, 0.0)
        return float(np.sum(np.where(mask, excess * dx, 0.0))), float(np.sqrt(max(gradient @ cov @ gradient, 0.0)))

    span_c, span_sd = integral(inside)
    # The region: the run of positive excess compliance (smoothed over SMOOTH_ELEMENTS) around its
    # largest value.
    first, last, peak = _dip_run(excess, inside)
    region = np.zeros(n, bool)
    region[first: last + 1] = True
    compliance, compliance_sd = integral(region)
    threshold = _null_threshold(cov, dx, inside)
    detected = bool(compliance > threshold and compliance - DETECTION_Z * compliance_sd > 0.0)
    bounds = (float(x[region].min()), float(x[region].max()))
    if detected and compliance > 0:
        weights = np.where(region, excess * dx, 0.0)
        position = float(np.sum(weights * x) / compliance)
        gradient = np.where(region, (x - position) * d_excess * dx / compliance, 0.0)
        position_sd = float(np.sqrt(max(gradient @ cov @ gradient, 0.0)))
        reason = (f"detected: the excess compliance {1e3 * compliance:.2f} +- {1e3 * DETECTION_Z * compliance_sd:.2f} "
                  f"mm (95 %) between {1e3 * bounds[0]:.0f} and {1e3 * bounds[1]:.0f} mm is above what the largest "
                  f"dip of a healthy beam with this profile's noise reaches ({1e3 * threshold:.2f} mm, 95 %)")
    else:
        position = position_sd = float("nan")
        reason = (f"no anomaly detected: the excess compliance of the largest dip, {1e3 * compliance:.2f} +- "
                  f"{1e3 * DETECTION_Z * compliance_sd:.2f} mm (95 %), is within what the largest dip of a healthy "
                  f"beam with this profile's noise reaches ({1e3 * threshold:.2f} mm, 95 %)")
    return AnomalyFigures(detected, span_c, span_sd, position, position_sd, compliance, compliance_sd, bounds, reason)


def _largest_dip_compliance(excess: np.ndarray, dx: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """The region statistic of `anomaly_figures` for each row of `excess` (draws, k): its compliance."""
    out = np.empty(excess.shape[0])
    for i, row in enumerate(excess):
        first, last, _ = _dip_run(row, inside)
        out[i] = float(np.sum((row * dx)[first: last + 1]))
    return out


def _dip_run(excess: np.ndarray, inside: np.ndarray) -> tuple[int, int, int]:
    """(first, last, peak) element of the run of positive smoothed excess around its largest value."""
    smoothed = np.convolve(excess, np.ones(SMOOTH_ELEMENTS) / SMOOTH_ELEMENTS, mode="same")
    peak = int(np.argmax(np.where(inside, smoothed, -np.inf)))
    first = last = peak
    while first > 0 and inside[first - 1] and smoothed[first - 1] > 0:
        first -= 1
    while last < excess.size - 1 and inside[last + 1] and smoothed[last + 1] > 0:
        last += 1
    return first, last, peak


def _null_threshold(cov: np.ndarray, dx: np.ndarray, inside: np.ndarray) -> float:
    """`NULL_QUANTILE` of the largest dip's compliance over healthy profiles with covariance `cov`."""
    values, vectors = np.linalg.eigh(0.5 * (cov + cov.T))
    root = vectors * np.sqrt(np.clip(values, 0.0, None))
    rng = np.random.default_rng(20261225)
    stiffness = 1.0 + rng.standard_normal((NULL_DRAWS, cov.shape[0])) @ root.T
    stiffness = np.clip(stiffness, 1e-6, None)
    return float(np.quantile(_largest_dip_compliance(1.0 / stiffness - 1.0, dx, inside), NULL_QUANTILE))
