"""Digital image correlation: displacements of subsets tracked through a video (paper Eq. 1).

Translation-only subsets are matched to a fixed reference frame by inverse-compositional
Gauss-Newton on the zero-normalised SSD (insensitive to uniform changes of brightness and
contrast), with a low-bias interpolant on prefiltered coefficients (septic B-spline by default)
and each frame started from a prediction extrapolated from the point's previous frames.
Frames are read in chunks, so any video length runs in bounded memory (a memory-mapped
``.mraw`` is never read whole); all cores are used (numba, parallel over points).

Subsets are square (an odd side) or rectangular (odd ``(height, width)``): a wide rectangle
such as 17 x 61 px keeps a large subset's pixel count, hence its low noise, on a face too
low for a large square (the noise std scales as 1 / sqrt(pixels)).

Conventions: points are ``(row, col)`` integer pixel centres (a subset's centre); displacements are
``(point, frame, 2)`` with the last axis ``(dy, dx)`` in px, positive where the image content
moves down / right; the reference frame is exactly zero.

Accuracy and speed (benchmarks/dic.py, exactly rendered 3.5 px speckle, 0.3 px motion): the
default septic B-spline gives about 4e-5 px RMS error and 0.02 % gain bias noise-free; one
Gauss-Newton step per frame usually suffices. Memory: the frames of one chunk (about 2 MB of
coefficients) plus the results, ``n_points * n_frames * 22`` bytes.

A NaN or inf pixel is replaced by the frame's mean before prefiltering (the prefilter
recurses along whole rows and columns, and would spread it over the frame), and every subset
within its reach gets status 6 (``non-finite data``) in that frame, never a number computed
from it. The reach is the subset, the taps, 4 px of motion and the distance beyond which the
prefilter carries less than 1e-7 of a pixel's value (26 px for the septic B-spline); a subset
found further than 4 px from its place is checked again where it was found. Where only points
along an image axis are tracked no frame is prefiltered and nothing spreads: the pixel stays,
and a subset that reads it is status 6 in that frame; the others are as they would be without
it.

A point (or a frame of it) that cannot be trusted is NaN with a status code and a reason;
it is never a silent wrong number. Status codes (``DicQuality.status``, names in ``STATUS``):

0 ``ok``; 1 ``no texture`` (intensity contrast below ``min_contrast``); 2 ``one-directional
texture`` (the Hessian's condition number above ``max_cond``: e.g. stripes, an edge);
3 ``not converged`` (``max_iter`` steps without a step below ``tol``); 4 ``low correlation``
(ZNCC below ``zncc_min``: lost, occluded, decorrelated); 5 ``left the image`` (the subset
moved off the frame); 6 ``non-finite data`` (NaN or inf pixels); 7 ``no texture along the
direction`` (1-D tracking along a direction the texture does not fix).

Directional (1-D) tracking (``direction=``): a texture of edges or stripes fixes the motion
across them only, and a 2-D solve there lets the free component wander and drag the other
with it. A 1-D point solves for the displacement along one unit vector ``u`` (the other
component is not an unknown: it is NaN, "not tracked"); ``"auto"`` makes each point 2-D where
its Hessian's condition is within ``auto_cond`` (10: speckle and natural textures) and 1-D
along the image axis its texture fixes where not (when the motion across that axis leaks into
the solution by at most ``max_leakage``). `DicQuality.direction` records which points are 1-D
and along what. A point 1-D along an image axis is tracked by `analysis.dic.axis_kernel`: the
current frame read at whole pixels, the reference interpolated along the axis (prefiltered
once), the same criterion with its exact Gauss-Newton step; a run whose every point is such
prefilters no frame. Oblique 1-D points and 2-D points go through `analysis.dic.kernel`.

Criterion (``criterion=``): ``"znssd"`` (default) absorbs a change of the subset's brightness
and contrast (illumination drift, flicker, a body turning in the light); ``"ssd"``, the plain
sum of squared differences that pyIDI's Lucas-Kanade methods minimise, reads such a change as
motion but has no offset and gain to estimate, so its noise is lower where a subset holds few
features (an edge): for a steady light (docs/offline.md gives the figures).
"""
from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from fullfield.analysis.dic import axis_kernel, kernel
from fullfield.analysis.dic.interpolation import (KERNELS, derivative_polynomials, n_taps, prefilter, prefilter_axis,
                                        reference_gradient, weight_polynomials)
from fullfield.analysis.dic.subsets import check_points, padded_width, subset_shape, subset_spec
from fullfield.analysis.errors import ArgumentError

__all__ = ["AXES", "CRITERIA", "STATUS", "DicQuality", "DicResult", "average_rows", "criterion_code", "direction_mode",
           "split_components", "to_metres", "track"]

#: Names of the per (point, frame) status codes.
STATUS: tuple[str, ...] = (
    "ok", "no texture", "one-directional texture", "not converged", "low correlation",
    "left the image", "non-finite data", "no texture along the direction",
)

#: `track`'s ``criterion`` names and the kernels' codes.
CRITERIA: dict[str, int] = {"znssd": kernel.ZNSSD, "ssd": kernel.SSD}

#: Named directions of `track`'s ``direction`` (unit vectors ``(uy, ux)``).
AXES: dict[str, tuple[float, float]] = {"y": (1.0, 0.0), "x": (0.0, 1.0)}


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
        ``"znssd"`` or ``"ssd"`` (`track`'s ``criterion``).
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


#: Motion in px that `_reach` allows for; a subset found further from its reference place is
#: checked again where it was found (`_flag_moved`).
_MOTION_PX = 4


def _reach(interpolant: str) -> int:
    """Distance in px beyond a subset's edge at which a pixel no longer affects it.

    The taps, `_MOTION_PX` of motion, and the prefilter's decay |z_max|^d below 1e-7 (float32's
    resolution of the coefficients).
    """
    k = n_taps(interpolant)
    z = max(abs(p) for p in KERNELS[interpolant][2])
    return k // 2 + _MOTION_PX + int(np.ceil(np.log(1e-7) / np.log(z)))


def _load_frames(src: np.ndarray, out: np.ndarray | None, as_is: bool) -> tuple[np.ndarray, bool | None]:
    """A chunk's frames (m, height, width) as the kernels read them, and whether all are finite.

    With `as_is` (the axis kernel alone reads them: it finds a non-finite pixel in the subsets
    it reads itself), frames of the native byte order and C order are returned as they are
    where it can read them so: integer frames (they hold no NaN), and float32 frames, not
    checked (None). Otherwise a float32 copy (`_clean` may write to it), converted and checked
    in one pass (`kernel.copy_frames`) into `out` when it holds m frames or more.
    """
    m = src.shape[0]
    numba_takes = src.ndim == 3 and src.dtype.kind in "iuf" and src.dtype.itemsize <= 8 and src.dtype.isnative
    if as_is and numba_takes and src.flags.c_contiguous:
        if src.dtype.kind in "iu" and src.dtype.itemsize <= 2:
            return src, True
        if src.dtype == np.float32:
            return src, None
    if not numba_takes:
        # anything numba cannot take as it is: numpy converts, then the check
        raw = np.array(src, dtype=np.float32, order="C")
        return raw, bool(np.isfinite(raw.sum()))
    raw = np.empty(src.shape, dtype=np.float32) if out is None or out.shape[0] < m else out[:m]
    return raw, bool(kernel.copy_frames(src, raw))


def _clean(raw: np.ndarray, pts: np.ndarray, half: tuple[int, int], reach: int,
           finite: bool | None = None) -> tuple[np.ndarray, dict]:
    """Where a point is within reach of a non-finite pixel, and those pixels replaced.

    Parameters
    ----------
    raw : float32 (m, H, W)
        Frames; their NaN / inf pixels become the frame's finite mean (0 if none), for the
        prefilter, which would spread them.
    pts : int64 (n, 2)
    half : (int, int)
        Subset half-height and half-width, px.
    reach : int
        Reach beyond the subset's edge, px.
    finite : bool, optional
        Already known: every pixel is finite (`_load_frames`); None: checked here.

    Returns
    -------
    tainted : ndarray (n_points, m), uint8
        1 where a point is within reach of a non-finite pixel in that frame.
    replaced : dict of int to ndarray (H + 1, W + 1), int64
        Per frame that had non-finite pixels, the summed-area table of where they were (for
        `_flag_moved`).
    """
    tainted = np.zeros((len(pts), raw.shape[0]), dtype=np.uint8)
    replaced: dict = {}
    # a NaN or inf anywhere makes the sum non-finite (so does an overflow, which the mask
    # below then clears): one pass without a mask for the usual clean chunk
    if finite if finite is not None else np.isfinite(raw.sum()):
        return tainted, replaced
    bad = ~np.isfinite(raw)
    if not bad.any():
        return tainted, replaced
    m, h, w = raw.shape
    for f in np.flatnonzero(bad.any(axis=(1, 2))):
        # summed-area table: bad pixels in each point's rectangle
        sat = np.zeros((h + 1, w + 1), dtype=np.int64)
        sat[1:, 1:] = np.cumsum(np.cumsum(bad[f], axis=0), axis=1)
        tainted[:, f] = _any_within(sat, pts, (half[0] + reach, half[1] + reach))
        good = raw[f][~bad[f]]
        raw[f][bad[f]] = good.mean() if good.size else 0.0
        replaced[int(f)] = sat
    return tainted, replaced


def _any_within(sat: np.ndarray, centres: np.ndarray, margin: tuple[int, int]) -> np.ndarray:
    """(n,) bool: a pixel counted by `sat` (summed-area table, (H + 1, W + 1)) lies within
    `margin` (rows, columns) px of each of `centres` (n, 2)."""
    h, w = sat.shape[0] - 1, sat.shape[1] - 1
    r0, r1 = np.clip(centres[:, 0] - margin[0], 0, h), np.clip(centres[:, 0] + margin[0] + 1, 0, h)
    c0, c1 = np.clip(centres[:, 1] - margin[1], 0, w), np.clip(centres[:, 1] + margin[1] + 1, 0, w)
    return sat[r1, c1] - sat[r0, c1] - sat[r1, c0] + sat[r0, c0] > 0


def _flag_moved(replaced: dict, pts: np.ndarray, half: tuple[int, int], reach: int, disp: np.ndarray,
                zncc: np.ndarray, status: np.ndarray) -> None:
    """A point found beyond `_MOTION_PX` of its place near a replaced pixel: ``non-finite data``, in place.

    `_clean`'s rectangles allow for `_MOTION_PX` of motion; here each point valid in a frame
    that had replaced pixels is checked where it was found, its reach less that allowance.

    Parameters
    ----------
    replaced : dict of int to ndarray (H + 1, W + 1), int64
        `_clean`'s summed-area tables, by the chunk's frame index.
    pts : int64 (n, 2)
    half : (int, int)
    reach : int
        `_reach` of the run (with the allowance).
    disp, zncc, status : ndarray (n, m, 2), (n, m), (n, m)
        The chunk's results, by the same frame index; flagged points become NaN.
    """
    margin = (half[0] + reach - _MOTION_PX, half[1] + reach - _MOTION_PX)
    for f, sat in replaced.items():
        # a 1-D point's other component is 0 (the axis kernel) or along its direction (the 2-D one)
        found = pts + np.round(np.nan_to_num(disp[:, f], nan=0.0)).astype(np.int64)
        near = (status[:, f] == 0) & _any_within(sat, found, margin)
        disp[near, f] = np.nan
        zncc[near, f] = np.nan
        status[near, f] = kernel.NON_FINITE


def _reference_data(ref: np.ndarray, pts: np.ndarray, shape: tuple[int, int], min_contrast: float,
                    max_cond: float, mode: int, udir: np.ndarray, max_leakage: float, auto_cond: float,
                    criterion: int):
    """Per point: normalised subset, zero-mean steepest-descent images, b, their means, refusal codes, quality.

    ``shape`` is the subset's ``(height, width)`` px; the arrays are (n, height, padded width);
    `mode` and `udir` are `direction_mode`'s, `criterion` a code of `CRITERIA`.
    """
    ref64 = np.ascontiguousarray(ref, dtype=np.float64)
    sh, sw = shape
    # the gradient only where the subsets are (a few edge points on a large frame need a
    # fraction of it); each value the same as the whole frame's
    window = (int(pts[:, 0].min()) - sh // 2, int(pts[:, 0].max()) + sh // 2 + 1,
              int(pts[:, 1].min()) - sw // 2, int(pts[:, 1].max()) + sw // 2 + 1)
    gy, gx = reference_gradient(ref64, window)
    fh, ay, ax, b, a_mean, inactive, cond, contrast, texture, noise_gain, direction, leakage = \
        kernel.reference_subsets(ref64, gy, gx, (window[0], window[2]), pts, int(sh), int(sw), padded_width(sw),
                                 float(min_contrast), float(max_cond), int(mode), udir, float(max_leakage),
                                 float(auto_cond), int(criterion))
    quality = dict(hessian_cond=cond, contrast=contrast, texture=texture, noise_gain=noise_gain,
                   direction=direction, leakage=leakage)
    return fh, ay, ax, b, a_mean, inactive, quality


def direction_mode(direction, n_points: int) -> tuple[int, np.ndarray]:
    """`track`'s ``direction`` as the kernel's mode and per-point unit vectors.

    Parameters
    ----------
    direction : None, "y", "x", "auto", (uy, ux) or array_like (n_points, 2)
        See `track`.
    n_points : int
        Points tracked.

    Returns
    -------
    mode : int
        ``kernel.TWO_D``, ``kernel.FIXED`` or ``kernel.AUTO``.
    udir : ndarray (n_points, 2), float64
        Unit vectors ``(uy, ux)`` (zeros unless FIXED).
    """
    zeros = np.zeros((n_points, 2))
    if direction is None:
        return kernel.TWO_D, zeros
    if isinstance(direction, str):
        if direction == "auto":
            return kernel.AUTO, zeros
        if direction in AXES:
            return kernel.FIXED, np.tile(AXES[direction], (n_points, 1))
        raise ArgumentError(f"DIC direction must be None, 'auto', 'y', 'x' or a vector (uy, ux), got {direction!r}")
    try:
        vec = np.array(direction, dtype=np.float64)
    except (TypeError, ValueError):
        raise ArgumentError(f"DIC direction must be None, 'auto', 'y', 'x' or a vector (uy, ux), "
                            f"got {direction!r}") from None
    if vec.shape == (2,):
        vec = np.tile(vec, (n_points, 1))
    if vec.shape != (n_points, 2):
        raise ArgumentError(f"DIC direction as vectors must be (uy, ux) or one per point ({n_points}, 2), "
                            f"got shape {vec.shape}")
    norm = np.hypot(vec[:, 0], vec[:, 1])
    if not np.all(np.isfinite(norm) & (norm > 0)):
        bad = int(np.flatnonzero(~(np.isfinite(norm) & (norm > 0)))[0])
        raise ArgumentError(f"DIC direction of point {bad} is {tuple(vec[bad])}: a direction needs a finite, "
                            f"non-zero (uy, ux)")
    return kernel.FIXED, vec / norm[:, None]


def criterion_code(criterion: Any) -> int:
    """`track`'s ``criterion`` (a name of `CRITERIA`) as the kernels' code.

    Parameters
    ----------
    criterion : str
        ``"znssd"`` or ``"ssd"``.

    Returns
    -------
    int
        ``kernel.ZNSSD`` or ``kernel.SSD``.

    Raises
    ------
    ArgumentError
        For any other value, naming the valid ones and the closest.
    """
    if isinstance(criterion, str) and criterion in CRITERIA:
        return CRITERIA[criterion]
    close = difflib.get_close_matches(str(criterion).lower(), list(CRITERIA), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ArgumentError(f"DIC criterion must be one of {', '.join(map(repr, CRITERIA))}, got {criterion!r}{hint}")


def _direction_name(u: np.ndarray) -> str:
    for name, axis in AXES.items():
        if abs(abs(u[0] * axis[0] + u[1] * axis[1]) - 1.0) < 1e-12:
            return name
    return f"({u[0]:.3g}, {u[1]:.3g})"


def split_components(disp: np.ndarray, direction: np.ndarray) -> np.ndarray | None:
    """The 1-D points' displacement along their direction, their untracked components set to NaN, in place.

    Parameters
    ----------
    disp : ndarray (n_points, m, 2), float64
        ``(dy, dx)`` px as the kernel solved them (a 1-D point's ``s u``); overwritten.
    direction : ndarray (n_points, 2)
        `DicQuality.direction` (NaN rows: 2-D points).

    Returns
    -------
    ndarray (n_points, m) or None
        ``s`` of the 1-D points (NaN for 2-D points); None when there are none.
    """
    if not np.isfinite(direction[:, 0]).any():
        return None
    along = np.empty(disp.shape[:2])
    # compiled: this runs on every chunk, and a dozen whole-array steps cost more than the work
    _split(disp, np.ascontiguousarray(direction, dtype=np.float64), along)
    return along


@numba.njit(cache=True)
def _split(disp, direction, along):
    for i in range(disp.shape[0]):
        uy = direction[i, 0]
        ux = direction[i, 1]
        row = along[i]
        if not math.isfinite(uy):                     # a 2-D point
            for f in range(disp.shape[1]):
                row[f] = np.nan
            continue
        for f in range(disp.shape[1]):
            row[f] = disp[i, f, 0] * uy + disp[i, f, 1] * ux
            # a component is known only where u is that axis; an oblique u leaves both unknown
            if ux != 0.0:
                disp[i, f, 0] = np.nan
            if uy != 0.0:
                disp[i, f, 1] = np.nan


_UNTRACKED = {"y": "dx", "x": "dy"}


def _one_d_note(name: str, cond: float, auto_cond: float | None) -> str:
    """What a 1-D point along `name` left out, and why it is 1-D (`auto_cond` None: its direction was given)."""
    why = "direction given" if auto_cond is None else f"Hessian condition {cond:.3g} > auto_cond {auto_cond:g}"
    return f"{_UNTRACKED.get(name, 'dy, dx')} not tracked (1-D along {name}: {why})"


def _reasons(counts: "StatusCounts", inactive: np.ndarray, quality: dict, thresholds: tuple,
             n_frames: int) -> list[str]:
    """One line per point: empty for a 2-D point valid in every frame, else why not (or what a 1-D point lacks)."""
    min_contrast, max_cond, zncc_min, max_leakage, auto_cond = thresholds
    out = []
    direction = quality["direction"]
    # plain Python values: a loop over numpy scalars costs more than the formatting
    refusals = inactive.tolist()
    conds = quality["hessian_cond"].tolist()
    one_d = np.isfinite(direction[:, 0]).tolist()
    directions = direction.tolist()
    n_bads = counts.counts[:, 1:].sum(axis=1).tolist()
    names: dict = {}
    for i in range(len(inactive)):
        refused = refusals[i]
        cond = conds[i]
        if refused == kernel.NO_TEXTURE:
            out.append(f"no texture: contrast {quality['contrast'][i]:.3g} < min_contrast {min_contrast:g}")
            continue
        if refused == kernel.ONE_DIRECTION:
            if np.isfinite(direction[i, 0]):
                out.append(f"one-directional texture oblique to the image axes: Hessian condition {cond:.3g} > "
                           f"max_cond {max_cond:g}, and tracked along {_direction_name(direction[i])} the motion "
                           f"across would leak in by {quality['leakage'][i]:.3g} > max_leakage {max_leakage:g}; "
                           f"give direction=(uy, ux) across the texture")
            else:
                out.append(f"one-directional texture: Hessian condition {cond:.3g} > max_cond {max_cond:g} "
                           f"(direction='auto' or 'y'/'x' tracks it along the direction it fixes)")
            continue
        if refused == kernel.NO_TEXTURE_ALONG:
            out.append(f"no texture along {_direction_name(direction[i])}: its Hessian there is more than "
                       f"max_cond {max_cond:g} times below the texture's best direction")
            continue
        if refused == kernel.NON_FINITE:
            out.append("non-finite data in the reference frame within the subset's reach")
            continue
        note = ""
        if one_d[i]:
            # one name per direction (most points share one or two)
            key = tuple(directions[i])
            if key not in names:
                names[key] = _direction_name(direction[i])
            note = _one_d_note(names[key], cond, auto_cond)
        n_bad = n_bads[i]
        if n_bad == 0:
            out.append(note)
            continue
        per_code = counts.counts[i]
        parts = ", ".join(f"{STATUS[c]} x{per_code[c]}" for c in np.flatnonzero(per_code))
        extra = f" (ZNCC threshold {zncc_min:g})" if per_code[kernel.LOW_CORRELATION] else ""
        out.append(f"invalid in {n_bad} of {n_frames} frames, first at frame {int(counts.first_invalid[i])}: "
                   f"{parts}{extra}" + (f"; {note}" if note else ""))
    return out


def track(
    frames,
    points,
    subset: int | tuple[int, int] = 31,
    reference: int = 0,
    *,
    interpolant: str = "bspline7",
    tol: float = 1e-2,
    max_iter: int = 20,
    zncc_min: float = 0.9,
    min_contrast: float = 0.01,
    max_cond: float = 100.0,
    direction: Any = None,
    max_leakage: float = 0.1,
    auto_cond: float = 10.0,
    criterion: str = "znssd",
    chunk_frames: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    scheduler: Any = None,
    block_points: int | None = None,
) -> DicResult:
    """Track subsets through a video against a fixed reference frame.

    Parameters
    ----------
    frames : array_like (n_frames, height, width)
        The video (a numpy array, a memory map, a Photron video's ``.frames``); read in chunks
        of ``chunk_frames`` frames by slicing.
    points : array_like (n_points, 2)
        Integer subset centres ``(row, col)`` px (e.g. from :func:`~analysis.dic.subsets.grid_points`). Points whose
        subset (plus the interpolant's taps) does not fit in the image are refused.
    subset : int or (height, width)
        Subset side in px (odd, >= 5), or a rectangle's rows and columns (odd, >= 3 each),
        e.g. ``(17, 61)``: about the pixels (so the noise) of a 32 px square, inside a face
        too low for one. Points are the rectangle's centre.
    reference : int
        Index of the reference frame; frames after it are tracked forwards from it, frames
        before it backwards.
    interpolant : {"bspline7", "bspline5", "omoms3", "bspline3"}
        Interpolant of the current frames (of the reference, along the axis, for points 1-D
        along an image axis; see :mod:`analysis.dic.interpolation`); septic B-spline by
        default (the least bias: on 3.5 px speckle 0.02 % gain bias, against 0.07 % quintic,
        0.3 % cubic OMOMS, 0.46 % cubic B-spline), the others are faster.
    tol : float
        Convergence: a Gauss-Newton step shorter than ``tol`` px ends the iteration. The
        convergence is quadratic, so the error left after the last step is of the order of
        ``tol**2`` px: 1e-2 gives results identical to 1e-3 within 1e-6 px, in fewer steps
        (1-D points too, edges included: their step is the exact one, see `analysis.dic.kernel`).
    max_iter : int
        Iteration cap per point and frame (then the status is ``not converged``).
    zncc_min : float
        Below this ZNCC a converged subset counts as lost (``low correlation``).
    min_contrast : float
        Reference subsets with intensity std / mean below this have ``no texture``.
    max_cond : float
        Reference subsets whose Hessian is worse conditioned have ``one-directional texture``
        (2-D), or are tracked 1-D (``"auto"``); along a given direction, a texture that fixes it
        ``max_cond`` times worse than its best direction has ``no texture along the direction``.
    direction : None, "auto", "y", "x", (uy, ux) or array_like (n_points, 2)
        None (default): 2-D, both components. ``"y"`` / ``"x"`` / a vector (one for all
        points or one per point, normalised here): 1-D Gauss-Newton along it (for a texture
        of edges or lines across it); a component it leaves out is NaN ("not tracked"), an
        oblique vector's value is in `DicResult.along`. ``"auto"``: per point, 2-D where the
        Hessian's condition is within `auto_cond`; else 1-D along the image axis (y or x) with
        the larger Hessian diagonal when its `leakage` is within `max_leakage`; else 2-D while
        the condition is within `max_cond`, and refused as ``one-directional texture`` beyond.
    max_leakage : float
        ``"auto"``'s limit on a 1-D point's leakage ``|u' H v| / (u' H u)``: the share of a
        motion across the axis that shows as motion along it (0.1: lines within about 6
        degrees of perpendicular to the axis).
    auto_cond : float
        ``"auto"``'s Hessian condition above which a subset is tracked along one axis where it
        can be (default 10). Measured: speckle subsets (virtual, four patterns, and the real
        Photron beam, 11 x 21 to 31 x 31 px) have conditions up to 2.1, a natural surface
        texture (the real ball recording's table) up to 6.3, edges 26 to 337; on the real
        falling ball, 2-D solves of its edges (conditions 26-38) scatter 0.35 px between
        points of the rigid ball, 1-D ones 0.03 px.
    criterion : {"znssd", "ssd"}
        What the Gauss-Newton steps minimise (see the module docstring): ``"znssd"`` (default),
        the zero-normalised SSD, blind to changes of the light; ``"ssd"``, the plain SSD, less
        noisy on edges under a steady light, biased by a changing one. The ZNCC of `quality`
        and ``zncc_min`` are the same for both.
    chunk_frames : int, optional
        Frames per chunk (default: about 2 MB of float32 coefficients, 4 to 64 frames; when
        every point is 1-D along an axis, about 4 MB of frames as read, 4 to 256).
    progress : callable(frames_done, n_frames), optional
        Called after each chunk (for a progress bar in the CLI layer); on a cluster, as blocks
        of points finish (their share of the points, in frames).
    scheduler : str or distributed.Client, optional
        Track on a Dask cluster (``tcp://HOST:8786`` or a client): the points split into
        blocks of `block_points`, one task each (`analysis.dic.distributed`); the result is
        the local one to the last bit. None (default): here, without Dask.
    block_points : int, optional
        Points per task on a cluster (default: one task per worker thread).

    Returns
    -------
    DicResult
        ``displacement`` (n_points, n_frames, 2) ``(dy, dx)`` px, NaN where not trusted, with
        the quality figures and a reason per point.
    """
    if not hasattr(frames, "shape"):
        frames = np.asarray(frames)  # e.g. a list of 2-D frames
    if scheduler is not None:
        from fullfield.analysis.dic.distributed import track_distributed

        n_all = int(frames.shape[0]) if len(getattr(frames, "shape", ())) == 3 else 0
        by_points = None
        if progress is not None:
            def by_points(done_points, n_points):
                progress(n_all * done_points // max(n_points, 1), n_all)
        return track_distributed(frames, points, subset, reference, scheduler=scheduler, block_points=block_points,
                                 progress=by_points, interpolant=interpolant, tol=tol, max_iter=max_iter,
                                 zncc_min=zncc_min, min_contrast=min_contrast, max_cond=max_cond,
                                 direction=direction, max_leakage=max_leakage, auto_cond=auto_cond,
                                 criterion=criterion, chunk_frames=chunk_frames)
    run = start_tracking(frames, points, subset, reference, interpolant=interpolant, tol=tol, max_iter=max_iter,
                         zncc_min=zncc_min, min_contrast=min_contrast, max_cond=max_cond, direction=direction,
                         max_leakage=max_leakage, auto_cond=auto_cond, criterion=criterion, chunk_frames=chunk_frames,
                         progress=progress)
    n, n_frames = len(run.points), run.n_frames
    disp = np.empty((n, n_frames, 2))
    along = np.empty((n, n_frames)) if np.isfinite(run.quality["direction"][:, 0]).any() else None
    zncc = np.empty((n, n_frames), dtype=np.float32)
    iters = np.zeros((n, n_frames), dtype=np.uint8)
    status = np.zeros((n, n_frames), dtype=np.uint8)
    for chunk in run.chunks:
        frames_of = slice(chunk.start, chunk.stop)
        disp[:, frames_of] = chunk.displacement
        if along is not None:
            along[:, frames_of] = chunk.along
        zncc[:, frames_of] = chunk.zncc
        iters[:, frames_of] = chunk.iterations
        status[:, frames_of] = chunk.status
    quality = DicQuality(zncc=zncc, iterations=iters, status=status, **run.quality)
    return DicResult(points=run.points, displacement=disp, quality=quality,
                     reason=run.reasons(status_counts(n, n_frames, status)),
                     subset=run.subset, reference=run.reference, interpolant=run.interpolant, along=along,
                     criterion=run.criterion)


@dataclass(frozen=True)
class TrackChunk:
    """The results of one chunk of frames, ``start .. stop - 1`` (ascending), for every point.

    Attributes
    ----------
    start, stop : int
        The chunk's frames.
    displacement : ndarray (n_points, stop - start, 2), float64
        ``(dy, dx)`` px, NaN where the status is not ``ok`` and where a 1-D point did not track.
    zncc : ndarray (n_points, stop - start), float32
    iterations, status : ndarray (n_points, stop - start), uint8
    along : ndarray (n_points, stop - start), float64, or None
        A 1-D point's displacement along its direction px (NaN for 2-D points); None when
        every point is 2-D.
    """

    start: int
    stop: int
    displacement: np.ndarray
    zncc: np.ndarray
    iterations: np.ndarray
    status: np.ndarray
    along: np.ndarray | None = None


@dataclass
class TrackingRun:
    """A tracking run set up from its reference frame: its points, their quality, its chunks.

    Attributes
    ----------
    points : ndarray (n_points, 2), int64
        The checked subset centres ``(row, col)`` px.
    n_frames : int
        Frames in the video.
    quality : dict of str to ndarray (n_points,) or (n_points, 2)
        ``hessian_cond``, ``contrast``, ``texture``, ``noise_gain``, ``direction``, ``leakage``
        (see `DicQuality`).
    chunks : iterator of TrackChunk
        The reference frame first, then the chunks forwards from it, then backwards; tracking
        happens as they are taken, each chunk's arrays new (the caller may keep them).
    subset, reference, interpolant, criterion
        As given to `start_tracking`.
    inactive : ndarray (n_points,), uint8
        0, or the code of the point's refusal at the reference frame.
    thresholds : (float, float, float, float, float or None)
        ``min_contrast``, ``max_cond``, ``zncc_min``, ``max_leakage``, ``auto_cond`` (None
        unless ``direction="auto"``), for the reasons.
    """

    points: np.ndarray
    n_frames: int
    quality: dict
    chunks: Any
    subset: int | tuple[int, int]
    reference: int
    interpolant: str
    inactive: np.ndarray
    thresholds: tuple[float, float, float, float, float | None]
    criterion: str

    def reasons(self, counts: "StatusCounts") -> list[str]:
        """One line per point from its status counts: empty for a 2-D point valid in every frame, else why not."""
        return _reasons(counts, self.inactive, self.quality, self.thresholds, self.n_frames)


@dataclass
class StatusCounts:
    """Per point: frames per status code, and the first invalid frame.

    Attributes
    ----------
    counts : ndarray (n_points, len(STATUS)), int64
    first_invalid : ndarray (n_points,), int64
        The first frame whose status is not ``ok`` (``n_frames`` when none).
    """

    counts: np.ndarray
    first_invalid: np.ndarray

    def add(self, start: int, status: np.ndarray) -> None:
        """Count a chunk's statuses (n_points, m) of frames ``start ..``."""
        if status.shape[0] != self.counts.shape[0] or (status.size and status.max() >= self.counts.shape[1]):
            raise ArgumentError(f"StatusCounts.add: statuses {status.shape} of codes < {self.counts.shape[1]} "
                                f"for {self.counts.shape[0]} points expected")
        _count(np.ascontiguousarray(status, dtype=np.uint8), int(start), self.counts, self.first_invalid)


@numba.njit(cache=True)
def _count(status, start, counts, first_invalid):
    """`StatusCounts.add`, compiled: one pass (a few whole-array steps cost more on small chunks)."""
    for i in range(status.shape[0]):
        row = status[i]
        for f in range(row.shape[0]):
            code = row[f]
            if code != 0:
                counts[i, code] += 1
                if start + f < first_invalid[i]:
                    first_invalid[i] = start + f


def status_counts(n_points: int, n_frames: int, status: np.ndarray | None = None) -> StatusCounts:
    """`StatusCounts` of `status` (n_points, n_frames), or empty ones to `add` chunks to.

    Parameters
    ----------
    n_points, n_frames : int
        Points and frames of the run.
    status : ndarray (n_points, n_frames), uint8, optional
        Every frame's status; None: nothing counted yet.
    """
    counts = StatusCounts(np.zeros((n_points, len(STATUS)), np.int64), np.full(n_points, n_frames, np.int64))
    if status is not None:
        counts.add(0, status)
    return counts


def start_tracking(frames, points, subset: int | tuple[int, int] = 31, reference: int = 0, *,
                   interpolant: str = "bspline7", tol: float = 1e-2, max_iter: int = 20, zncc_min: float = 0.9,
                   min_contrast: float = 0.01, max_cond: float = 100.0, direction: Any = None,
                   max_leakage: float = 0.1, auto_cond: float = 10.0, criterion: str = "znssd",
                   chunk_frames: int | None = None, progress: Callable[[int, int], None] | None = None) -> TrackingRun:
    """Check the inputs and set up from the reference frame; the frames are tracked as `chunks` is taken.

    For callers that reduce the results as they come (`analysis.dic.track_columns`) instead
    of holding every point and frame (`track`). The parameters are `track`'s; the checks happen
    here, before any frame but the reference is read.

    Returns
    -------
    TrackingRun
    """
    if not hasattr(frames, "shape"):
        frames = np.asarray(frames)  # e.g. a list of 2-D frames
    shape = getattr(frames, "shape", None)
    if shape is None or len(shape) != 3:
        raise ArgumentError(f"DIC frames must be array-like (n_frames, height, width), got shape {shape}")
    n_frames, h, w = (int(v) for v in shape)
    if n_frames < 1:
        raise ArgumentError("DIC frames: the video has no frames")
    if isinstance(reference, bool) or not isinstance(reference, (int, np.integer)) or not 0 <= reference < n_frames:
        raise ArgumentError(f"DIC reference must be a frame index in [0, {n_frames - 1}], got {reference!r}")
    wpoly = weight_polynomials(interpolant)
    K = KERNELS[interpolant][1]
    spec = subset_spec(subset)
    sh, sw = subset_shape(spec)
    if not (tol > 0 and np.isfinite(tol)):
        raise ArgumentError(f"DIC tol must be a positive number of px, got {tol!r}")
    if not (isinstance(max_iter, (int, np.integer)) and 1 <= max_iter <= 255):
        raise ArgumentError(f"DIC max_iter must be an integer in [1, 255], got {max_iter!r}")
    pts = check_points(points, subset, (h, w), interpolant)
    n = len(pts)
    mode, udir = direction_mode(direction, n)
    if not (max_leakage >= 0 and np.isfinite(max_leakage)):
        raise ArgumentError(f"DIC max_leakage must be a number >= 0, got {max_leakage!r}")
    if not auto_cond >= 1:
        raise ArgumentError(f"DIC auto_cond must be a condition number >= 1, got {auto_cond!r}")
    code = criterion_code(criterion)
    if not (chunk_frames is None or isinstance(chunk_frames, (int, np.integer)) and chunk_frames >= 1):
        raise ArgumentError(f"DIC chunk_frames must be an integer >= 1, got {chunk_frames!r}")

    half, reach = (sh // 2, sw // 2), _reach(interpolant)
    ref = np.array(np.asarray(frames[reference]), dtype=np.float32, order="C")
    ref_tainted = _clean(ref[None], pts, half, reach)[0][:, 0]
    fhat, ay, ax, b, a_mean, inactive, qual = _reference_data(ref, pts, (sh, sw), min_contrast, max_cond, mode,
                                                              udir, max_leakage, auto_cond, code)
    inactive[ref_tainted != 0] = kernel.NON_FINITE
    point_direction = qual["direction"]
    plan = _kernel_plan(ref, pts, half, inactive, point_direction, interpolant, wpoly)
    # the axis kernel alone reads a camera's integers and float32 frames as they are
    dtype = np.dtype(getattr(frames, "dtype", np.float32))
    as_is = not plan.prefilter and (dtype.kind in "iu" and dtype.itemsize <= 2 or dtype == np.float32)
    if chunk_frames is None:
        if plan.prefilter:
            # ~2 MB of coefficients: the chunk stays in cache between prefiltering and tracking
            # (bigger chunks measured slower), and >= 4 frames per launch
            chunk_frames = int(np.clip((2 << 20) // (4 * h * w), 4, 64))
        else:
            # no coefficients: ~4 MB of the pixels the kernel reads (frames in memory read as
            # they are: those within reach; copies: whole float32 frames), fewer launches (64
            # float32 frames of 72 x 1024 px measured a third slower than 8 to 28: the frames fall
            # out of cache; a launch wakes the threads, 0.1-0.3 ms after a pause). Frames read
            # from a file (a video's frames) come whole: there the whole frames count.
            if as_is and isinstance(frames, np.ndarray):
                # the rows and columns within the points' reach (a few edge points on a large
                # frame reach a small part of it)
                dr, dc = half[0] + reach, half[1] + reach
                rows = min(int(pts[:, 0].max()) + dr + 1, h) - max(int(pts[:, 0].min()) - dr, 0)
                cols = min(int(pts[:, 1].max()) + dc + 1, w) - max(int(pts[:, 1].min()) - dc, 0)
                chunk_bytes = dtype.itemsize * rows * cols
            else:
                chunk_bytes = (dtype.itemsize if as_is else 4) * h * w
            chunk_frames = int(np.clip((4 << 20) // chunk_bytes, 4, 256))
        # a multiple of the threads: the prefilter shares a chunk's frames among them
        threads = numba.get_num_threads()
        chunk_frames = -(-chunk_frames // threads) * threads

    def chunks():
        # the reference frame: zero motion, perfect correlation, refused points NaN with their code
        active = (inactive == 0)[:, None]
        zero = np.where(active[:, :, None], 0.0, np.full((1, 1, 2), np.nan))
        along0 = split_components(zero, point_direction)
        yield TrackChunk(reference, reference + 1, zero, np.where(active, 1.0, np.nan).astype(np.float32),
                         np.zeros((n, 1), np.uint8), inactive[:, None].copy(), along0)
        if plan.prefilter:
            coef = np.empty((int(chunk_frames), h, w), dtype=np.float32)
            work = (np.empty((int(chunk_frames), w, h)), np.empty((int(chunk_frames), h, w)))
        # each chunk's frames are handed on inside its TrackChunk only as results, so one buffer
        # serves all; none where the axis kernel reads the frames as they are
        frame_buffer = None if as_is else np.empty((int(chunk_frames), h, w), dtype=np.float32)
        done = 1
        if progress is not None:
            progress(done, n_frames)
        # forwards from the reference, then backwards from it; each pass restarts the predictor
        for direction, start, stop in ((1, reference + 1, n_frames), (-1, reference - 1, -1)):
            hist = np.zeros((n, kernel.HISTORY, 2))
            nhist = np.ones(n, dtype=np.int64)
            pos = start
            while pos != stop:
                end = min(pos + chunk_frames, stop) if direction > 0 else max(pos - chunk_frames, stop)
                lo, hi = (pos, end) if direction > 0 else (end + 1, pos + 1)
                m = hi - lo
                raw, finite = _load_frames(np.asarray(frames[lo:hi]), frame_buffer, as_is)
                if plan.prefilter:
                    tainted, replaced = _clean(raw, pts, half, reach, finite)
                else:
                    # no prefilter, so nothing spreads: the axis kernel reads each subset's own
                    # pixels only, and one that holds a non-finite pixel is NON_FINITE there
                    tainted, replaced = np.zeros((n, m), dtype=np.uint8), {}
                # the 1-D points along an axis read the frames at whole pixels: no prefilter for them
                c = prefilter(raw, interpolant, out=coef[:m], work=work) if plan.prefilter else raw
                local = np.arange(m, dtype=np.int64)
                if direction < 0:
                    local = local[::-1].copy()
                disp = np.empty((n, m, 2))
                zncc = np.empty((n, m), dtype=np.float32)
                iters = np.zeros((n, m), dtype=np.uint8)
                status = np.zeros((n, m), dtype=np.uint8)
                # small dynamic chunks (blocks of 16 points): a thread descheduled by other load on
                # the machine then delays its few points only, not half of the frame
                old = numba.set_parallel_chunksize(1)
                try:
                    if plan.prefilter:
                        # (the 2-D kernel also writes the refused points' NaN and codes)
                        kernel.track_chunk(raw, c, ref, local, local, pts, fhat, ay, ax, sw, b, a_mean, code,
                                           plan.inactive, tainted, wpoly, K, float(tol), int(max_iter),
                                           float(zncc_min), hist, nhist, disp, zncc, iters, status, 16)
                    elif plan.refused:
                        refused = plan.inactive != kernel.ELSEWHERE
                        refused &= plan.inactive != 0
                        disp[refused] = np.nan
                        zncc[refused] = np.nan
                        status[refused] = plan.inactive[refused, None]
                    if len(plan.on_axis):
                        axis_kernel.track_chunk_axis(raw, *plan.runs, ref, plan.means, local, local, pts,
                                                     plan.on_axis, plan.axis_of, int(sh), int(sw), tainted, wpoly,
                                                     plan.dpoly, float(tol), int(max_iter), float(zncc_min),
                                                     code, hist, nhist, disp, zncc, iters, status, 16)
                finally:
                    numba.set_parallel_chunksize(old)
                if replaced:
                    _flag_moved(replaced, pts, half, reach, disp, zncc, status)
                done += m
                if progress is not None:
                    progress(done, n_frames)
                along = split_components(disp, point_direction)
                yield TrackChunk(lo, hi, disp, zncc, iters, status, along)
                pos = end

    return TrackingRun(points=pts, n_frames=n_frames, quality=qual, chunks=chunks(), subset=spec,
                       reference=int(reference), interpolant=interpolant, inactive=inactive,
                       thresholds=(min_contrast, max_cond, zncc_min, max_leakage,
                                   auto_cond if mode == kernel.AUTO else None), criterion=criterion)


@dataclass(frozen=True)
class KernelPlan:
    """Which kernel tracks which point of a run.

    Attributes
    ----------
    inactive : ndarray (n_points,), uint8
        `kernel.track_chunk`'s codes: the refusals, and ``kernel.ELSEWHERE`` for the points
        of `on_axis`.
    on_axis : ndarray (s,), int64
        The active 1-D points along an image axis, tracked by `axis_kernel.track_chunk_axis`
        (the current frames at whole pixels, the reference interpolated).
    axis_of : ndarray (n_points,), int64
        0 (y) or 1 (x) for the points of `on_axis`, -1 elsewhere.
    runs : (ndarray, ndarray, ndarray)
        The strips, run sums and Gram matrices of the reference around each point of `on_axis`
        (`axis_kernel.reference_runs`).
    means : ndarray (n_points,), float32
        Each point's reference subset mean (0 for points not on an axis).
    dpoly : ndarray (K, D), float64
        The interpolant's derivative weights.
    prefilter : bool
        Some active point is tracked by the 2-D kernel (2-D, or 1-D oblique): the frames
        need their coefficients.
    refused : bool
        Some point is refused (its NaN and code are written in every chunk: by the 2-D kernel
        when it runs, else here).
    """

    inactive: np.ndarray
    on_axis: np.ndarray
    axis_of: np.ndarray
    runs: tuple[np.ndarray, np.ndarray, np.ndarray]
    means: np.ndarray
    dpoly: np.ndarray
    prefilter: bool
    refused: bool


def _kernel_plan(ref: np.ndarray, pts: np.ndarray, half: tuple[int, int], inactive: np.ndarray, direction: np.ndarray,
                 interpolant: str, wpoly: np.ndarray) -> KernelPlan:
    """Split a run's points between the 2-D kernel and the axis kernel (see `KernelPlan`); `wpoly` the tap weights."""
    active = inactive == 0
    # the same rule as `kernel.reference_subsets`, which leaves these points' 2-D images out
    axis_of = np.where(active, kernel.image_axes(direction), -1)
    on_axis = np.flatnonzero(axis_of >= 0).astype(np.int64)
    codes = inactive.copy()
    codes[on_axis] = kernel.ELSEWHERE
    # each axis's coefficients only across the span of its points' subsets
    coef, origins = [np.zeros((1, 1), dtype=np.float32)] * 2, [0, 0]
    for a in (0, 1):
        if np.any(axis_of == a):
            across = pts[axis_of == a, 1 - a]
            origins[a] = int(across.min()) - half[1 - a]
            coef[a] = prefilter_axis(ref, interpolant, a, (origins[a], int(across.max()) + half[1 - a] + 1))
    runs = axis_kernel.reference_runs(ref, coef[0], coef[1], origins, pts, on_axis, axis_of, 2 * half[0] + 1,
                                      2 * half[1] + 1, n_taps(interpolant))
    return KernelPlan(inactive=codes, on_axis=on_axis, axis_of=axis_of, runs=runs[:3], means=runs[3],
                      dpoly=derivative_polynomials(wpoly),
                      prefilter=bool(np.any(active & (axis_of < 0))), refused=bool(np.any(~active)))


def average_rows(result_or_disp, points=None) -> tuple[np.ndarray, np.ndarray]:
    """Average the points that share a column (the paper's rows of points -> one per column).

    Parameters
    ----------
    result_or_disp : DicResult or ndarray (n_points, n_frames, 2)
        Displacements ``(dy, dx)`` px.
    points : ndarray (n_points, 2), optional
        ``(row, col)`` of each point (taken from the result when omitted).

    Returns
    -------
    positions_px : ndarray (n_cols,)
        The distinct columns, ascending, px.
    displacement : ndarray (n_cols, n_frames, 2)
        Mean over the valid (non-NaN) points of each column, per frame; NaN only where every
        point of the column is NaN in that frame.
    """
    if isinstance(result_or_disp, DicResult):
        disp = result_or_disp.displacement
        points = result_or_disp.points if points is None else points
    else:
        disp = np.asarray(result_or_disp, dtype=np.float64)
    if points is None:
        raise ArgumentError("average_rows: give the points (n_points, 2) with a displacement array")
    pts = np.asarray(points)
    if disp.ndim != 3 or disp.shape[2] != 2 or pts.shape != (disp.shape[0], 2):
        raise ArgumentError(f"average_rows: displacement {disp.shape} must be (n_points, n_frames, 2) "
                            f"and points {pts.shape} (n_points, 2)")
    cols, inverse = np.unique(pts[:, 1], return_inverse=True)
    total = np.zeros((len(cols),) + disp.shape[1:])
    count = np.zeros_like(total)
    add_to_columns(total, count, inverse, disp)
    return cols.astype(np.float64), column_means(total, count)


def add_to_columns(total: np.ndarray, count: np.ndarray, column_of: np.ndarray, disp: np.ndarray) -> None:
    """Add each point's valid displacements to its column's sums, in the points' order, in place.

    Parameters
    ----------
    total, count : ndarray (n_cols, m, 2), float64
        Sums of the valid values, and how many there were (views of a longer record will do).
    column_of : ndarray (n_points,), int
        Each point's column index.
    disp : ndarray (n_points, m, 2)
        The points' displacements over the same m frames (NaN: not valid).
    """
    valid = np.isfinite(disp)
    np.add.at(total, column_of, np.where(valid, disp, 0.0))
    np.add.at(count, column_of, valid)


def column_means(total: np.ndarray, count: np.ndarray) -> np.ndarray:
    """``total / count`` where count > 0, NaN elsewhere (the sums of `add_to_columns`), in place.

    `total` becomes the means and is returned; `count` is overwritten (no second record-long
    array is made).
    """
    empty = count == 0
    np.maximum(count, 1.0, out=count)
    np.divide(total, count, out=total)
    total[empty] = np.nan
    return total


def to_metres(disp_px, mm_per_px) -> np.ndarray:
    """Convert displacements from px to metres with the camera's scale.

    Parameters
    ----------
    disp_px : array_like (..., 2)
        ``(dy, dx)`` px.
    mm_per_px : float or (2,)
        Scale in mm per px (one value, or ``(dy, dx)`` scales for non-square pixels).

    Returns
    -------
    ndarray (..., 2)
        ``(dy, dx)`` m.
    """
    scale = np.asarray(mm_per_px, dtype=np.float64)
    if scale.shape not in ((), (2,)) or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
        raise ArgumentError(f"to_metres: mm_per_px must be a positive number or (dy, dx) pair, got {mm_per_px!r}")
    return np.asarray(disp_px, dtype=np.float64) * (scale * 1e-3)
