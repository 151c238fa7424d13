"""Points chosen by their texture: where a subset's displacement is least noisy.

A printed speckle pattern makes every subset trackable, and a grid over it will do. A
structure filmed as it is has its features where they happen to be: its edges, a stripe, the
grain of its surface. `texture_points` scores every candidate centre by the noise gain of
its subset (the displacement's standard deviation per unit of pixel noise along the wanted
direction ``u``, the figure `track` reports as ``noise_gain`` with the same criterion: ``1 /
sqrt(u' H u)`` for the plain SSD, ``H`` the subset's Hessian of intensity gradients; for the
ZNSSD, of ``H`` less the gradients' share that the subset's offset and gain take, which
favours an edge through the subset's centre row) and keeps, at each station
along the structure, the best subsets that do not share pixels. Candidates are ranked by the
noise gain of their subset's core (its middle half of the rows): an edge anywhere in a subset
gives it the same gain, and the core puts it near the middle, where the subset keeps it as it
moves.

A column's points are averaged with equal weights, so a further point joins its column only
while it lowers the noise of the mean: with gains ``g_1 <= ... <= g_k`` the mean's noise is
``sqrt(sum g_i^2) / k``, which the k-th point lowers only if ``g_k^2 < ((k / (k - 1))^2 - 1)
sum_{i<k} g_i^2`` (a second point: ``g_2 < sqrt(3) g_1``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fullfield.analysis.dic.direction import AXES
from fullfield.analysis.dic.interpolation import reference_gradient
from fullfield.analysis.dic.options import criterion_code
from fullfield.analysis.dic.subsets import subset_border, subset_shape
from fullfield.analysis.errors import ArgumentError

__all__ = ["TextureMap", "TextureChoice", "texture_map", "texture_points"]


@dataclass(frozen=True)
class TextureMap:
    """Texture figures of the subset centred at every pixel of an image.

    Attributes
    ----------
    hyy, hyx, hxx : ndarray (height, width), float64
        The subset's Hessian ``sum(g g')`` of intensity gradients, (intensity / px)^2; NaN
        where the subset does not fit in the image.
    contrast : ndarray (height, width), float64
        The subset's intensity standard deviation over its mean (as `DicQuality.contrast`).
    subset : (int, int)
        Subset ``(height, width)`` px.
    sy, sx : ndarray (height, width), float64
        The subset's sums of the gradients, intensity / px.
    ty, tx : ndarray (height, width), float64
        Their sums with the subset's intensity deviations from its mean, intensity^2 / px.
    ss : ndarray (height, width), float64
        The subset's sum of squared deviations, intensity^2.
    """

    hyy: np.ndarray
    hyx: np.ndarray
    hxx: np.ndarray
    contrast: np.ndarray
    subset: tuple[int, int]
    sy: np.ndarray
    sx: np.ndarray
    ty: np.ndarray
    tx: np.ndarray
    ss: np.ndarray

    def along(self, direction) -> np.ndarray:
        """``u' H u`` at every centre, (intensity / px)^2: how well the texture fixes direction ``u``.

        Parameters
        ----------
        direction : "y", "x" or (uy, ux)
            The direction ``u`` (a vector is normalised).

        Returns
        -------
        ndarray (height, width), float64
            ``u' H u``, (intensity / px)^2; NaN where the subset does not fit.
        """
        return _along(direction, self.hyy, self.hyx, self.hxx)

    def largest(self) -> np.ndarray:
        """The Hessian's largest eigenvalue at every centre, (intensity / px)^2.

        Returns
        -------
        ndarray (height, width), float64
            The eigenvalue; NaN where the subset does not fit.
        """
        return _eigenvalues(self.hyy, self.hyx, self.hxx)[1]

    def smallest(self) -> np.ndarray:
        """The Hessian's smallest eigenvalue at every centre (the 2-D noise gain's), (intensity / px)^2.

        Returns
        -------
        ndarray (height, width), float64
            The eigenvalue; NaN where the subset does not fit.
        """
        return _eigenvalues(self.hyy, self.hyx, self.hxx)[0]

    def noise_strength(self, direction, criterion: str = "znssd") -> np.ndarray:
        """``1 / noise_gain**2`` of `track` with `criterion` at every centre, (intensity / px)^2.

        The plain SSD's is the Hessian's (`along`, or `smallest` for `direction` None); the
        ZNSSD's is that of the Hessian less the gradients' share that its offset and gain take
        (see `analysis.dic.kernel`): ``H - s s' / N - t t' / ss``.

        Parameters
        ----------
        direction : "y", "x", (uy, ux) or None
            Along ``u``; None: the weakest direction (2-D).
        criterion : {"znssd", "ssd"}
            The criterion whose noise is meant (`TrackOptions.criterion`).

        Returns
        -------
        ndarray (height, width), float64
            ``1 / noise_gain**2``, (intensity / px)^2; NaN where the subset does not fit.
        """
        criterion_code(criterion)
        if criterion == "ssd":
            return self.smallest() if direction is None else self.along(direction)
        n = self.subset[0] * self.subset[1]
        with np.errstate(divide="ignore", invalid="ignore"):
            over = np.where(self.ss > 0, 1.0 / self.ss, 0.0)
        nyy = self.hyy - self.sy * self.sy / n - self.ty * self.ty * over
        nyx = self.hyx - self.sy * self.sx / n - self.ty * self.tx * over
        nxx = self.hxx - self.sx * self.sx / n - self.tx * self.tx * over
        if direction is not None:
            return np.maximum(_along(direction, nyy, nyx, nxx), 0.0)
        return _eigenvalues(nyy, nyx, nxx)[0]


@dataclass(frozen=True)
class TextureChoice:
    """Points picked by `texture_points`.

    Attributes
    ----------
    points : ndarray (n_points, 2), int64
        Subset centres ``(row, col)`` px, by column then row.
    noise_gain : ndarray (n_points,), px per intensity unit
        Each point's noise gain for the criterion asked for, along the direction (or in the
        weakest direction, 2-D).
    stations : ndarray (n_stations,), int64
        The columns searched; a station without a trackable subset has no point.
    """

    points: np.ndarray
    noise_gain: np.ndarray
    stations: np.ndarray


def _along(direction, yy: np.ndarray, yx: np.ndarray, xx: np.ndarray) -> np.ndarray:
    """``u' M u`` at every centre for the symmetric 2 x 2 maps ``M = [[yy, yx], [yx, xx]]``."""
    uy, ux = _unit(direction)
    return uy * uy * yy + 2.0 * uy * ux * yx + ux * ux * xx


def _eigenvalues(yy: np.ndarray, yx: np.ndarray, xx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The smallest (clipped at 0) and largest eigenvalues of the symmetric 2 x 2 maps ``[[yy, yx], [yx, xx]]``."""
    half_sum = (yy + xx) / 2
    disc = np.sqrt(((yy - xx) / 2) ** 2 + yx ** 2)
    return np.maximum(half_sum - disc, 0.0), half_sum + disc


def _unit(direction) -> tuple[float, float]:
    if isinstance(direction, str):
        if direction not in AXES:
            raise ArgumentError(f"texture direction must be 'y', 'x', None (2-D) or (uy, ux), got {direction!r}")
        return AXES[direction]
    vec = np.asarray(direction, dtype=np.float64)
    norm = float(np.hypot(*vec)) if vec.shape == (2,) else 0.0
    if not (np.isfinite(norm) and norm > 0):
        raise ArgumentError(f"texture direction must be 'y', 'x', None (2-D) or a non-zero (uy, ux), got {direction!r}")
    return float(vec[0] / norm), float(vec[1] / norm)


def _box_sums(values: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Sum over the subset centred at every pixel (NaN where it does not fit)."""
    sh, sw = shape
    h, w = values.shape
    sat = np.zeros((h + 1, w + 1))
    sat[1:, 1:] = np.cumsum(np.cumsum(values, axis=0), axis=1)
    out = np.full((h, w), np.nan)
    rh, rw = sh // 2, sw // 2
    if h < sh or w < sw:
        return out
    out[rh:h - rh, rw:w - rw] = (sat[sh:, sw:] - sat[:h - sh + 1, sw:] - sat[sh:, :w - sw + 1]
                                 + sat[:h - sh + 1, :w - sw + 1])
    return out


def _auto_choice(tex: TextureMap, u: tuple[float, float], max_leakage: float,
                 auto_cond: float) -> tuple[np.ndarray, np.ndarray]:
    """Where ``track(..., direction="auto")`` goes 2-D, and where 1-D along the axis `u` (bool (height, width) each).

    Auto's choice (`analysis.dic.kernel.reference_subsets`): 2-D within `auto_cond`, else 1-D
    along the axis of the larger Hessian diagonal where its leakage is within `max_leakage`.
    """
    two_d = tex.smallest() * auto_cond >= tex.largest()
    along_y = tex.hyy >= tex.hxx
    on_axis = {(1.0, 0.0): along_y, (0.0, 1.0): ~along_y}.get((abs(u[0]), abs(u[1])), np.zeros_like(along_y))
    with np.errstate(divide="ignore", invalid="ignore"):
        leakage = np.abs(tex.hyx) / np.where(along_y, tex.hyy, tex.hxx)
    return two_d, on_axis & (leakage <= max_leakage) & ~two_d


def texture_map(frame, subset) -> TextureMap:
    """Texture figures of the subset centred at every pixel of a frame.

    Parameters
    ----------
    frame : array_like (height, width)
        The reference frame, grey levels.
    subset : int or (height, width)
        Subset side, or its rows and columns, px (odd).

    Returns
    -------
    TextureMap
    """
    image = np.asarray(frame, dtype=np.float64)
    if image.ndim != 2 or not np.all(np.isfinite(image)):
        raise ArgumentError(f"texture_map: the frame must be a finite 2-D image, got shape {image.shape}")
    shape = subset_shape(subset)
    gy, gx = reference_gradient(image)
    n = shape[0] * shape[1]
    total = _box_sums(image, shape)
    mean = total / n
    # the subset's variance from its sums; a clip at 0 keeps round-off out of the square root
    var = np.maximum(_box_sums(image * image, shape) / n - mean * mean, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        contrast = np.where(mean != 0, np.sqrt(var) / np.abs(mean), np.inf)
    sy, sx = _box_sums(gy, shape), _box_sums(gx, shape)
    # sum(g (I - mean)) = sum(g I) - mean sum(g)
    ty, tx = _box_sums(gy * image, shape) - mean * sy, _box_sums(gx * image, shape) - mean * sx
    return TextureMap(_box_sums(gy * gy, shape), _box_sums(gy * gx, shape), _box_sums(gx * gx, shape),
                      contrast, shape, sy, sx, ty, tx, var * n)


def texture_points(frame, region, subset, *, step: int, per_column: int = 2, direction="y",
                   min_contrast: float = 0.01, max_cond: float = 100.0, max_leakage: float = 0.1,
                   auto_cond: float = 10.0, edges_only: bool = False, interpolant: str = "bspline7",
                   criterion: str = "znssd") -> TextureChoice:
    """The best-textured subsets at stations along the structure (the grid's alternative).

    At every ``step``-th column of `region`, the candidate centres are its rows; those that
    ``track(..., direction="auto")`` solves well for `direction` (contrast ``>= min_contrast``,
    and either a Hessian condition within `auto_cond`, solved in 2-D, or a texture auto tracks
    1-D along `direction` itself: its larger Hessian diagonal that axis, leakage within
    `max_leakage`) are taken in order of their core's noise gain along `direction`, skipping
    any that shares rows with one already taken, while each lowers the noise of the column's
    mean, up to `per_column`. Left out: the subsets auto would solve in 2-D on an ill-posed
    texture (a condition above `auto_cond`, oblique edges whose leakage bars 1-D): on the
    real falling ball such solves scatter 0.35 px between points of the rigid ball, against
    0.03 px along y. With ``direction=None`` a condition within `max_cond` is enough.
    ``edges_only`` keeps only the 1-D candidates: the structure's edges, not a texture
    elsewhere in the region (a background, a reflection that does not move with it); and
    only those whose core holds at least half the subset's ``u' H u`` (an edge in the core
    holds nearly all of it: a subset beside rows clipped at the camera's full scale that sees
    the edge in its first row only holds a few per cent in its core, yet looks like an edge).

    Parameters
    ----------
    frame : array_like (height, width)
        The reference frame, grey levels.
    region : (row0, col0, height, width)
        Where the centres may lie, px (clipped to where the subset and the interpolant's taps
        fit in the image).
    subset : int or (height, width)
        Subset side, or rows and columns, px (odd).
    step : int
        Columns between stations, px (>= 1).
    per_column : int
        Most points kept per station (>= 1).
    direction : "y", "x", (uy, ux) or None
        The displacement component wanted (its noise gain ranks the candidates); None: both
        (the Hessian's smallest eigenvalue, and a condition within `max_cond`).
    min_contrast, max_cond, max_leakage, auto_cond : float
        As for `track`.
    edges_only : bool
        Only candidates that auto tracks 1-D along `direction` (an axis; not with None), with
        the edge in their core.
    interpolant : str
        The interpolant `track` will use (its taps need a border).
    criterion : {"znssd", "ssd"}
        The criterion `track` will use: its noise gain ranks the candidates (the ZNSSD's is
        higher where much of an edge's gradient goes into the subset's offset and gain).

    Returns
    -------
    TextureChoice
    """
    image = np.asarray(frame, dtype=np.float64)
    try:
        row0, col0, height, width = (int(v) for v in region)
    except (TypeError, ValueError):
        raise ArgumentError(f"texture_points: region must be (row0, col0, height, width) px, got {region!r}") from None
    if not (isinstance(step, (int, np.integer)) and step >= 1):
        raise ArgumentError(f"texture_points: step must be an integer >= 1 px, got {step!r}")
    if not (isinstance(per_column, (int, np.integer)) and per_column >= 1):
        raise ArgumentError(f"texture_points: per_column must be an integer >= 1, got {per_column!r}")
    if edges_only and (direction is None or 0.0 not in _unit(direction)):
        raise ArgumentError(f"texture_points: edges_only needs direction 'y' or 'x' (auto tracks edges along an "
                            f"image axis), got {direction!r}")
    if not auto_cond >= 1:
        raise ArgumentError(f"texture_points: auto_cond must be a condition number >= 1, got {auto_cond!r}")
    criterion_code(criterion)
    tex = texture_map(image, subset)
    sh, sw = tex.subset
    core = texture_map(image, (max(3, (sh // 2) | 1), sw))
    h, w = image.shape
    top, bottom, left, right = subset_border(subset, interpolant)
    r_lo, r_hi = max(row0, top), min(row0 + height - 1, h - 1 - bottom)
    c_lo, c_hi = max(col0, left), min(col0 + width - 1, w - 1 - right)
    if r_lo > r_hi or c_lo > c_hi:
        raise ArgumentError(f"texture_points: no centre of region {tuple(region)} leaves room for a "
                            f"{tex.subset[0]} x {tex.subset[1]} px subset in the {h} x {w} px image")
    if direction is None:
        strength = tex.smallest()
        usable = strength * max_cond >= tex.largest()
    else:
        uy, ux = _unit(direction)
        strength = tex.along((uy, ux))
        well_posed, edge = _auto_choice(tex, (uy, ux), max_leakage, auto_cond)
        usable = well_posed | edge
        if edges_only:
            # an edge only at the subset's border slides out of it as it moves: the core must
            # hold it, most of the subset's gradient energy along u (an edge in the core holds
            # nearly all of it; a core of saturated or flat pixels next to an edge holds only
            # the interpolant's tails, a few per cent, and still looks one-directional)
            usable = edge & _auto_choice(core, (uy, ux), max_leakage, auto_cond)[1]
            usable &= core.along((uy, ux)) >= 0.5 * strength
    noise = tex.noise_strength(direction, criterion)
    usable &= (tex.contrast >= min_contrast) & (strength > 0) & (noise > 0)
    core_noise = core.noise_strength(direction, criterion)
    with np.errstate(divide="ignore", invalid="ignore"):
        gain = np.where(usable, 1.0 / np.sqrt(noise), np.inf)
        rank = np.where(usable & (core_noise > 0), 1.0 / np.sqrt(core_noise), np.inf)
    stations = np.arange(c_lo, c_hi + 1, step, dtype=np.int64)
    rows = np.arange(r_lo, r_hi + 1)
    picked, gains = [], []
    for col in stations:
        g = gain[r_lo:r_hi + 1, col]
        taken: list[int] = []
        squares = 0.0
        for k in np.argsort(rank[r_lo:r_hi + 1, col], kind="stable"):
            if not np.isfinite(g[k]) or len(taken) == per_column:
                break
            row = int(rows[k])
            if any(abs(row - t) < sh for t in taken):
                continue
            n = len(taken) + 1
            # the mean of n equally weighted points: noise sqrt(sum g^2) / n
            if taken and np.sqrt(squares + g[k] ** 2) / n >= np.sqrt(squares) / (n - 1):
                continue
            taken.append(row)
            squares += float(g[k]) ** 2
            picked.append((row, int(col)))
            gains.append(float(g[k]))
    points = np.asarray(picked, dtype=np.int64).reshape(-1, 2)
    order = np.lexsort((points[:, 0], points[:, 1]))
    return TextureChoice(points[order], np.asarray(gains)[order], stations)
