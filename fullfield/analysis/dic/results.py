"""What `track` returns: every point's displacements, their quality figures and status codes.

A point (or a frame of it) that cannot be trusted is NaN with a status code and a reason; it
is never a silent wrong number. The codes (``DicQuality.status``) are named in `STATUS`, and
what each means is in `analysis.dic.tracking`'s docstring. `to_metres` converts the px of a
result to m with the camera's scale.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from fullfield.analysis.errors import ArgumentError

__all__ = ["STATUS", "DicQuality", "DicResult", "to_metres"]

#: Names of the per (point, frame) status codes (the kernels' codes, `analysis.dic.kernel`).
STATUS: tuple[str, ...] = (
    "ok", "no texture", "one-directional texture", "not converged", "low correlation",
    "left the image", "non-finite data", "no texture along the direction",
)


@dataclass(frozen=True)
class DicQuality:
    """Quality figures of a DIC result.

    Attributes
    ----------
    zncc : ndarray (n_points, n_frames), float32
        Zero-normalised cross-correlation of each subset with its reference (1 is perfect).
    iterations : ndarray (n_points, n_frames), uint8
        Gauss-Newton steps taken (0 for the reference frame and refused points).
    status : ndarray (n_points, n_frames), uint8
        Status codes (see :data:`STATUS`); 0 where the displacement is valid.
    hessian_cond : ndarray (n_points,)
        Condition number of the reference subset's 2 x 2 Hessian (1 = isotropic texture).
    contrast : ndarray (n_points,)
        Standard deviation of the reference subset's intensity over its mean.
    texture : ndarray (n_points,), 1/px
        RMS intensity gradient in the subset's weakest direction over the intensity's standard
        deviation.
    noise_gain : ndarray (n_points,), px per intensity unit
        The displacement standard deviation per unit of independent pixel noise (multiply by
        the camera's noise to predict the noise floor), in the subset's noisiest direction;
        for a 1-D point, along its direction. The plain SSD's is ``1 / sqrt(smallest Hessian
        eigenvalue)`` (``1 / sqrt(u' H u)`` along ``u``); the ZNSSD's is the same of the
        Hessian less the gradients' share that goes into the subset's offset and gain (about
        the same on speckle, 1.2-1.4 x on a single edge).
    direction : ndarray (n_points, 2), float64
        The unit vector ``(uy, ux)`` a 1-D point was tracked along; NaN for a 2-D point.
    leakage : ndarray (n_points,), float64
        A 1-D point's ``|u' H v| / (u' H u)`` (``v`` perpendicular to ``u``, ``H`` the
        reference subset's Hessian): a motion ``m`` across ``u`` shows as ``leakage * m`` along
        it (0 for a texture of lines perpendicular to ``u``); NaN for a 2-D point.
    """

    zncc: np.ndarray
    iterations: np.ndarray
    status: np.ndarray
    hessian_cond: np.ndarray
    contrast: np.ndarray
    texture: np.ndarray
    noise_gain: np.ndarray
    direction: np.ndarray
    leakage: np.ndarray

    @property
    def one_directional(self) -> np.ndarray:
        """(n_points,) bool: the point was tracked along one direction."""
        return np.isfinite(self.direction[:, 0])


@dataclass(frozen=True)
class DicResult:
    """Displacements of tracked points.

    Attributes
    ----------
    points : ndarray (n_points, 2), int64
        Subset centres ``(row, col)`` px in the reference frame.
    displacement : ndarray (n_points, n_frames, 2), float64
        ``(dy, dx)`` px, positive down / right; exactly 0 in the reference frame; NaN where
        the status is not ``ok`` (a refused point is NaN in every frame, the reference too).
        A 1-D point along an image axis has that component only (the other NaN: not
        tracked); one along an oblique vector has neither (its value is in `along`).
    quality : DicQuality
        Per point and per (point, frame) figures.
    reason : list of str, length n_points
        Empty for a point valid in every frame, else why (and in how many frames) it is not.
    subset : int or (int, int)
        Subset side in px as given to :func:`track`, or ``(height, width)`` px for a rectangle.
    reference : int
        Index of the reference frame (all zeros).
    interpolant : str
        Interpolant used.
    criterion : str
        ``"znssd"`` or ``"ssd"`` (`TrackOptions.criterion`).
    along : ndarray (n_points, n_frames), float64, or None
        A 1-D point's displacement along ``quality.direction`` px (NaN for 2-D points and
        where the status is not ``ok``); None when every point was tracked 2-D.
    """

    points: np.ndarray
    displacement: np.ndarray
    quality: DicQuality
    reason: list[str] = field(default_factory=list)
    subset: int | tuple[int, int] = 31
    reference: int = 0
    interpolant: str = "bspline7"
    along: np.ndarray | None = None
    criterion: str = "znssd"

    @property
    def valid(self) -> np.ndarray:
        """(n_points,) bool: the point is valid in every frame."""
        return np.all(self.quality.status == 0, axis=1)


def to_metres(disp_px: ArrayLike, mm_per_px: float | ArrayLike) -> np.ndarray:
    """Convert displacements from px to metres with the camera's scale.

    Parameters
    ----------
    disp_px : array_like (..., 2)
        ``(dy, dx)`` px.
    mm_per_px : float or (2,)
        Scale in mm per px (one value, or ``(dy, dx)`` scales for non-square pixels).

    Returns
    -------
    ndarray (..., 2), float64
        ``(dy, dx)`` m.

    Raises
    ------
    ArgumentError
        For a scale that is not one positive number or a positive ``(dy, dx)`` pair.
    """
    scale = np.asarray(mm_per_px, dtype=np.float64)
    if scale.shape not in ((), (2,)) or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
        raise ArgumentError(f"to_metres: mm_per_px must be a positive number or (dy, dx) pair, got {mm_per_px!r}")
    return np.asarray(disp_px, dtype=np.float64) * (scale * 1e-3)
