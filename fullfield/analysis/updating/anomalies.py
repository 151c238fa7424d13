"""Where an updated profile says the structure departs from its nominal model: the anomalies' support.

An update of every element's parameter (the localisation) smears an anomaly over the length the
data resolve and leaves small undulations elsewhere, where the noise was fitted. The support
is the set of elements whose smoothed reduction below the profile's median stands out: above a
fraction of the deepest reduction and above a multiple of the profile's own scatter (a robust
standard deviation of the reduction over the searched span). Each region found is padded on
both sides, since the smeared dip is narrower at its threshold than the anomaly's influence.

A second update can then hold the elements outside the support at their nominal values and
free those inside (the quantification): the data no longer spread over the whole beam, and the
trade-off between a global modulus and the heights everywhere (the bending modes determine
``E h^2``) is settled by the nominal geometry away from the anomalies.

Without that second update the same trade-off is settled by :func:`nominal_section_scale`: the
bending modes of a beam determine ``E h^2`` (its stiffness per mass), so an update of the heights
and a global modulus is free to lift every height by a factor ``s`` and lower the modulus by
``s^2`` (only point masses and shear tell them apart); the nominal section, measured with
calipers, is the healthy beam's, so the heights are divided by the factor that brings their
median to nominal and the modulus multiplied by its square.
"""
from __future__ import annotations

import numpy as np

from fullfield.analysis.errors import ArgumentError

__all__ = ["anomaly_support", "moving_average", "nominal_section_scale"]


def moving_average(values: np.ndarray, width: int) -> np.ndarray:
    """A centred moving average over `width` elements, the ends padded with their edge values.

    Parameters
    ----------
    values : ndarray, shape (n,)
        A per-element profile.
    width : int
        Elements averaged (1 or less: the profile as it is).

    Returns
    -------
    ndarray, shape (n,)
        The averaged profile.
    """
    values = np.asarray(values, dtype=float)
    width = max(1, int(width))
    padded = np.pad(values, (width // 2, width - 1 - width // 2), mode="edge")
    return np.convolve(padded, np.ones(width) / width, mode="valid")


def anomaly_support(positions: np.ndarray, values: np.ndarray, *, span: tuple[float, float] | None = None,
                    fraction: float = 0.3, noise_factor: float = 4.0, pad: float = 0.01,
                    smooth: int = 5) -> np.ndarray:
    """Elements where `values` drop significantly below their median: the anomalies' support.

    Parameters
    ----------
    positions : ndarray, shape (n,)
        Element centres, m, ascending.
    values : ndarray, shape (n,)
        An updated per-element parameter (heights in m, or moduli); reductions are anomalies.
    span : (float, float), optional
        Only positions inside it may belong to the support, m (default: all).
    fraction : float
        A region's smoothed reduction must exceed this fraction of the deepest one, in (0, 1].
    noise_factor : float
        ... and this many robust standard deviations of the reduction over the span.
    pad : float
        Length added on each side of every region found, m.
    smooth : int
        Width of the moving average applied before thresholding, elements.

    Returns
    -------
    ndarray of bool, shape (n,)
        True inside the support; all False when nothing stands out.

    Raises
    ------
    ArgumentError
        On arrays of different lengths, or a fraction outside (0, 1].
    """
    x = np.asarray(positions, dtype=float)
    v = np.asarray(values, dtype=float)
    if x.shape != v.shape or x.ndim != 1:
        raise ArgumentError(f"anomaly_support: positions {x.shape} and values {v.shape} must be equal 1-D arrays")
    if not 0 < fraction <= 1:
        raise ArgumentError(f"anomaly_support: fraction must lie in (0, 1], got {fraction!r}")
    inside = np.ones(x.size, bool) if span is None else (x >= span[0]) & (x <= span[1])
    reduction = np.median(v[inside]) - moving_average(v, smooth)
    # The profile's scatter: a robust std of the reduction over the span (the dips themselves are
    # few elements and do not move the median absolute deviation much).
    scatter = 1.4826 * np.median(np.abs(reduction[inside] - np.median(reduction[inside])))
    deepest = float(np.max(np.where(inside, reduction, -np.inf)))
    if deepest <= 0:
        return np.zeros(x.size, bool)
    core = inside & (reduction > max(fraction * deepest, noise_factor * scatter))
    support = np.zeros(x.size, bool)
    for centre in x[core]:
        support |= np.abs(x - centre) <= pad
    return support & inside


def nominal_section_scale(heights: np.ndarray, nominal_height: float, inside: np.ndarray | None = None) -> float:
    """How much an updated height profile's median exceeds the nominal height, as a factor.

    Parameters
    ----------
    heights : ndarray, shape (n,)
        Updated per-element heights, m.
    nominal_height : float
        The beam's nominal (healthy) height, m, > 0.
    inside : ndarray of bool, shape (n,), optional
        Elements whose heights the data determine (default: all); the free ends, where no
        mode bends the beam, are better left out.

    Returns
    -------
    float
        ``s = median(heights[inside]) / nominal_height``; heights ``h / s`` with moduli
        ``E s^2`` bend the low modes as ``h`` and ``E`` do.

    Raises
    ------
    ArgumentError
        On a nominal height that is not positive, a mask of another length, or no element
        inside.
    """
    h = np.asarray(heights, dtype=float)
    if not (np.isfinite(nominal_height) and nominal_height > 0):
        raise ArgumentError(f"nominal_section_scale: nominal height must be > 0 m, got {nominal_height!r}")
    mask = np.ones(h.shape, bool) if inside is None else np.asarray(inside, bool)
    if mask.shape != h.shape or not mask.any():
        raise ArgumentError(f"nominal_section_scale: mask of shape {mask.shape} selects no element of heights "
                            f"{h.shape}")
    return float(np.median(h[mask])) / float(nominal_height)
