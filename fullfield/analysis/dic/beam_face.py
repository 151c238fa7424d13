"""Where the beam's bright, speckled face lies in a frame (dark background around it), and its tilt.

Edges are placed to sub-pixel precision by the area-coverage of the pixels
across them: along a profile across an edge, the pixels' coverage (their
intensity between the background's and the face's level, as a fraction)
sums to how far the face reaches into them, which is exact for a
pixel-integrated step edge, also blurred (the blur keeps the sum), and also
for a profile that is the mean of several parallel profiles (the sum is then
the mean of their edge positions).

A level face is found from the row and column means of the frame: the
threshold halfway between the background and the face levels splits them.
A tilted face (the camera not quite square to the beam) is found edge by
edge:

1. the face's ends, roughly, from the means of whole columns (each column
   of the face holds the same lit height whatever the tilt);
2. the top and bottom edges in every column between them (column blocks of
   `BLOCK` px, their mean profile), then one straight line through each,
   both with the same slope (the face's edges are parallel), fitted robustly
   (least squares, refitted without the points farther than 3.5 robust
   standard deviations, until none changes: notches, dust and speckles on
   an edge drop out). The slope is the tilt: ``tan(tilt)`` rows up per
   column;
3. when the axis drops by less than ``level_drop_px`` over the face's length
   (or the edges cannot be followed), the face is level: the tilt is exactly 0 and the edges are those of the
   row and column means (the same numbers as before tilts were measured);
4. otherwise the ends, precisely, each from the mean along the columns of
   the rows around the axis at that end (the rows' spread corrected for the
   end's slant, perpendicular to the axis). An end's column is where it
   crosses the axis line.

Conventions: pixel ``k`` is centred on ``k`` and covers ``[k - 0.5, k + 0.5]``;
rows grow downwards; the tilt ``t`` is in radians, positive when the right
end is higher (the rows of the axis decrease along the beam), as
``camera.tilt_deg`` of the virtual lab (`sim.frames`).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from fullfield.analysis.errors import AnalysisError, ArgumentError

__all__ = ["BLOCK", "LEVEL_DROP_PX", "Face", "face_grid", "find_face", "subset_height_inside"]

#: A face whose axis drops by less than this over its length, px, is taken as level (`find_face`).
LEVEL_DROP_PX = 1.0
#: Columns per block whose mean profile gives one point of each long edge (tilted faces).
BLOCK = 4
# Columns left out next to each rough end before the edges' fit (the ends' slant and blur).
_END_PAD = 12
# Robust fit: residuals beyond this many robust standard deviations are dropped.
_REJECT = 3.5
# Robust standard deviation below which nothing is dropped, px (a perfect synthetic edge).
_MIN_SCALE = 0.02


@dataclass(frozen=True)
class Face:
    """Edges and tilt of the face in px; pixel ``k`` is centred on ``k`` and covers ``[k - 0.5, k + 0.5]``.

    Attributes
    ----------
    top, bottom : float
        Upper and lower edges, px along the rows (``top < bottom``; an edge at 9.5 lies between
        rows 9 and 10). A tilted face's edges are lines (`top_row`, `bottom_row`); these are
        their rows at the face's middle column `centre_col`.
    left, right : float
        Left and right ends, px along the columns (``left < right``). A tilted face's ends are
        perpendicular to its axis (slanted in the image); these are the columns where they
        cross the axis line (`axis_row`), so that the left end's point on the axis is
        ``(axis_row(left), left)``.
    tilt : float
        The face's angle in the image, rad, positive when its right end is higher (the rows of
        its axis decrease to the right): its edges rise ``tan(tilt)`` rows per column. 0 for a
        level face (exactly 0 when `find_face` took it as level).
    """

    top: float
    bottom: float
    left: float
    right: float
    tilt: float = 0.0

    @property
    def height(self) -> float:
        """The face's height perpendicular to its axis, px (``bottom - top`` when level)."""
        return (self.bottom - self.top) * math.cos(self.tilt)

    @property
    def centre_row(self) -> float:
        """Row of the axis (mid way between the edges) at the middle column `centre_col`, px."""
        return 0.5 * (self.top + self.bottom)

    @property
    def centre_col(self) -> float:
        """The face's middle column, ``(left + right) / 2``, px."""
        return 0.5 * (self.left + self.right)

    @property
    def tilt_deg(self) -> float:
        """`tilt` in degrees."""
        return math.degrees(self.tilt)

    @property
    def column_height(self) -> float:
        """The face's extent along one column, ``height / cos(tilt)`` = ``bottom - top``, px."""
        return self.bottom - self.top

    def axis_row(self, cols) -> np.ndarray:
        """Row of the face's axis line at columns `cols`, px.

        Parameters
        ----------
        cols : float or array_like
            Columns, px (any; the line goes on past the ends).

        Returns
        -------
        numpy.ndarray
            ``centre_row - tan(tilt) (cols - centre_col)``, the shape of `cols`.
        """
        cols = np.asarray(cols, dtype=float)
        return self.centre_row - math.tan(self.tilt) * (cols - self.centre_col)

    def top_row(self, cols) -> np.ndarray:
        """Row of the top edge at columns `cols`, px.

        Parameters
        ----------
        cols : float or array_like
            Columns, px.

        Returns
        -------
        numpy.ndarray
            ``axis_row(cols) - column_height / 2``.
        """
        return self.axis_row(cols) - 0.5 * self.column_height

    def bottom_row(self, cols) -> np.ndarray:
        """Row of the bottom edge at columns `cols`, px.

        Parameters
        ----------
        cols : float or array_like
            Columns, px.

        Returns
        -------
        numpy.ndarray
            ``axis_row(cols) + column_height / 2``.
        """
        return self.axis_row(cols) + 0.5 * self.column_height


def find_face(frame: np.ndarray, level_drop_px: float = LEVEL_DROP_PX) -> Face:
    """Locate the bright face of the beam in `frame`, and measure its tilt.

    Parameters
    ----------
    frame : ndarray, shape (height, width)
        Intensities (any scale); the face must be brighter than the background.
    level_drop_px : float
        A face whose axis drops (or rises) by less than this over its length, px, is level:
        its tilt is 0 exactly and its edges are those of the frame's row and column means.
        (One pixel over a face 970 px long is 0.06 degree: it moves a subset by at most half
        a pixel from the axis and turns a displacement by 1e-3 rad, changing the deflection by
        5e-7 of itself plus 1e-3 of the axial motion.) 0: a tilt is always measured.

    Returns
    -------
    Face
        Edges, px (an edge at 9.5 lies between pixels 9 and 10), and the tilt, rad (positive:
        right end higher); see `Face` for where a tilted face's edges are given.

    Raises
    ------
    ArgumentError
        When `frame` is not 2-D.
    AnalysisError
        When no face stands out from the background.

    Notes
    -----
    Where the long edges cannot be followed along the columns (a face reaching the frame's
    top or bottom, or shorter than 8 blocks of `BLOCK` columns), no tilt is measured: the face
    is taken as level, from the row and column means, as before tilts were measured.
    """
    frame = np.asarray(frame, dtype=float)
    if frame.ndim != 2:
        raise ArgumentError(f"find_face: a frame must be (height, width), got shape {frame.shape}")
    dark = np.percentile(frame, 5)
    bright = np.percentile(frame, 95)
    if not bright > dark * 1.5 + 1e-12:
        raise AnalysisError("the beam's face does not stand out from the background in the reference frame "
                            "(no bright region on a dark background); set dic.roi by hand")
    # 1. The ends, roughly: every column of the face holds its whole lit height, tilted or not.
    # 2. The long edges along the columns: their common slope.
    try:
        rough_left, rough_right = _edges(frame.mean(axis=0), "columns")
        slope, (top_line, bottom_line), ref = _fit_edges(frame, rough_left, rough_right)
    except AnalysisError:
        slope = None            # edges that cannot be followed (a face as high as the frame): as before
    if slope is None or abs(slope) * (rough_right - rough_left) < level_drop_px:
        # 3. Level: the row and column means.
        rows = frame.mean(axis=1)
        top, bottom = _edges(rows, "rows")
        cols = frame[int(np.ceil(top)):int(np.floor(bottom))].mean(axis=0)
        left, right = _edges(cols, "columns")
        return Face(top, bottom, left, right)
    # 4. Tilted: the ends along the axis line. Rows up per column: tan t = -slope.
    tan_t = -slope
    axis_at = 0.5 * (top_line + bottom_line)                        # the axis's row at column `ref`

    def axis_row(c):
        return axis_at - tan_t * (c - ref)

    column_height = bottom_line - top_line
    left = _end(frame, rough_left, axis_row, tan_t, column_height, "left")
    right = _end(frame, rough_right, axis_row, tan_t, column_height, "right")
    centre = 0.5 * (left + right)
    mid = float(axis_row(centre))
    return Face(mid - 0.5 * column_height, mid + 0.5 * column_height, left, right, math.atan(tan_t))


def _edges(profile: np.ndarray, what: str) -> tuple[float, float]:
    """Sub-pixel edges of the bright run of a 1-D mean profile."""
    low = np.percentile(profile, 5)
    inside = profile > 0.5 * (low + profile.max())
    runs = np.flatnonzero(inside)
    if runs.size < 3:
        raise AnalysisError(f"find_face: no bright run along the {what}; set dic.roi by hand")
    start, stop = runs[0], runs[-1]
    level = np.median(profile[start:stop + 1])
    coverage = np.clip((profile - low) / (level - low), 0.0, 1.0)
    # The coverage of the pixels around each edge sums to how far the face reaches into them.
    lo = max(start - 2, 0)
    first = start + 1.5 - coverage[lo:start + 2].sum()
    hi = min(stop + 3, profile.size)
    last = stop - 1.5 + coverage[stop - 1:hi].sum()
    return float(first), float(last)


def _column_edges(profiles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`_edges` of every column of `profiles` (n_rows, n_cols) at once; NaN where a column has no bright run."""
    n_rows, n_cols = profiles.shape
    low = np.percentile(profiles, 5, axis=0)
    inside = profiles > 0.5 * (low + profiles.max(axis=0))
    index = np.arange(n_rows)[:, None]
    found = inside.sum(axis=0) >= 3
    start = np.where(inside, index, n_rows).min(axis=0)
    stop = np.where(inside, index, -1).max(axis=0)
    run = (index >= start) & (index <= stop)
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)          # columns without a run: all NaN
        level = np.nanmedian(np.where(run & found, profiles, np.nan), axis=0)
        coverage = np.clip((profiles - low) / (level - low), 0.0, 1.0)
    coverage = np.where(np.isfinite(coverage), coverage, 0.0)
    first_window = (index >= start - 2) & (index <= start + 1)
    last_window = (index >= stop - 1) & (index <= stop + 2)
    first = start + 1.5 - np.where(first_window, coverage, 0.0).sum(axis=0)
    last = stop - 1.5 + np.where(last_window, coverage, 0.0).sum(axis=0)
    # A run that touches the frame's border has no edge there.
    found &= (start >= 2) & (stop <= n_rows - 3)
    return np.where(found, first, np.nan), np.where(found, last, np.nan)


def _fit_edges(frame: np.ndarray, left: float, right: float) -> tuple[float, tuple[float, float], float]:
    """Common slope (rows per column) and rows at column `ref` of the top and bottom edges' lines."""
    first_col = int(np.ceil(left)) + _END_PAD
    n_blocks = (int(np.floor(right)) - _END_PAD - first_col + 1) // BLOCK
    if n_blocks < 8:
        raise AnalysisError(f"find_face: the face ({right - left:.0f} px long) is too short to follow its edges "
                            "along the columns; set dic.roi by hand")
    span = frame[:, first_col:first_col + n_blocks * BLOCK]
    profiles = span.reshape(frame.shape[0], n_blocks, BLOCK).mean(axis=2)
    cols = first_col + BLOCK * np.arange(n_blocks) + 0.5 * (BLOCK - 1)     # the blocks' centre columns
    top, bottom = _column_edges(profiles)
    ref = 0.5 * (cols[0] + cols[-1])
    x = np.concatenate([cols, cols]) - ref
    y = np.concatenate([top, bottom])
    which = np.repeat([0, 1], n_blocks)
    keep = np.isfinite(y)
    if np.count_nonzero(keep[:n_blocks]) < 4 or np.count_nonzero(keep[n_blocks:]) < 4:
        raise AnalysisError("find_face: the face's top and bottom edges cannot be followed along the columns; "
                            "set dic.roi by hand")
    design = np.stack([which == 0, which == 1, x], axis=1).astype(float)
    finite = keep.copy()
    for _ in range(20):
        coef = np.linalg.lstsq(design[keep], y[keep], rcond=None)[0]
        residual = np.where(finite, y - design @ coef, np.inf)
        scale = max(1.4826 * np.median(np.abs(residual[keep])), _MIN_SCALE)
        new = finite & (np.abs(residual) <= _REJECT * scale)
        if np.count_nonzero(new[:n_blocks]) < 4 or np.count_nonzero(new[n_blocks:]) < 4 or np.array_equal(new, keep):
            break
        keep = new
    return float(coef[2]), (float(coef[0]), float(coef[1])), float(ref)


def _end(frame: np.ndarray, rough: float, axis_row, tan_t: float, column_height: float, side: str) -> float:
    """Column where the face's `side` end (perpendicular to the axis) crosses the axis line."""
    h, w = frame.shape
    # The rows around the axis at this end, far enough inside the face over the columns used.
    reach = 40
    half = 0.5 * column_height - 3.0 - abs(tan_t) * reach
    if half < 1.0:
        raise AnalysisError(f"find_face: the tilted face is too low ({column_height:.0f} px a column) to place its "
                            f"{side} end; set dic.roi by hand")
    centre = float(axis_row(rough))
    rows = np.arange(int(np.ceil(centre - half)), int(np.floor(centre + half)) + 1)
    rows = rows[(rows >= 0) & (rows < h)]
    if rows.size < 2:
        raise AnalysisError(f"find_face: the face's {side} end lies outside the frame; set dic.roi by hand")
    if side == "left":
        c0, c1 = max(int(np.floor(rough)) - 10, 0), min(int(np.ceil(rough)) + reach, w)
    else:
        c0, c1 = max(int(np.floor(rough)) - reach, 0), min(int(np.ceil(rough)) + 11, w)
    first, last = _edges(frame[rows, c0:c1].mean(axis=0), "columns")
    mean_col = c0 + (first if side == "left" else last)
    # The end's column in row r is end + tan t (r - axis_row(end)) (perpendicular to the axis): its
    # mean over the rows is mean_col; axis_row(end) = axis_row(0) - tan t end, so solve for end.
    rbar = float(rows.mean())
    a0 = float(axis_row(0.0))
    return (mean_col - tan_t * (rbar - a0)) / (1.0 + tan_t * tan_t)


def subset_height_inside(face: Face, edge_margin: int, subset_width: int, largest: int = 31) -> int:
    """Largest odd subset height, at most `largest` px, that fits inside the face with the margins.

    Parameters
    ----------
    face : Face
        The face (`find_face`).
    edge_margin : int
        Motion allowance kept between a subset and the face's edges, px, above and below.
    subset_width : int
        The subset's columns, px: across them a tilted face's edges move by
        ``tan|tilt|`` rows per column, which the height leaves room for.
    largest : int
        The tallest subset wanted, px.

    Returns
    -------
    int
        ``floor(column_height - 2 tan|tilt| (subset_width // 2)) - 2 edge_margin``, made odd and
        at most `largest` (for a level face: ``floor(height) - 2 edge_margin``). A subset that
        high, centred on a row of the axis line rounded to a pixel, stays inside the face with
        the margins in every one of its columns.

    Raises
    ------
    AnalysisError
        When that leaves less than 9 px.
    """
    slant = 2.0 * abs(math.tan(face.tilt)) * (int(subset_width) // 2)
    room = int(np.floor(face.column_height - slant)) - 2 * int(edge_margin)
    side = min(int(largest), room if room % 2 else room - 1)
    if side < 9:
        raise AnalysisError(f"the beam's face is only {face.height:.0f} px high"
                            f"{f' (tilted {face.tilt_deg:.2f} deg)' if face.tilt else ''}: too low for subsets "
                            "that stay inside it; set dic.subset (and dic.roi) by hand")
    return side


def face_grid(face: Face, subset, edge_margin: int, rows: int, step: int) -> tuple[np.ndarray, list[int]]:
    """Subset centres along the face: columns `step` px apart, up to `rows` rows across it in each.

    Parameters
    ----------
    face : Face
        The face (`find_face`); a tilted face's grid follows its axis line.
    subset : int or (int, int)
        Subset side, or its ``(height, width)``, px.
    edge_margin : int
        Motion allowance kept between every subset and the face's edges and ends, px.
    rows : int
        Rows of centres in each column, evenly spread over the band of rows whose subsets stay
        inside the face with the margins (fewer where rounding merges them; one, on the axis,
        when the face leaves no band).
    step : int
        Spacing of the columns, px.

    Returns
    -------
    points : numpy.ndarray, shape (n_points, 2), int
        ``(row, col)`` centres, sorted by row then column. In column ``c`` the rows are those of
        the axis line ``face.axis_row(c)`` plus the band's offsets, each rounded to a pixel (and
        kept in the band), so that every subset keeps `edge_margin` px from the edges (in all its
        columns: across them a tilted edge moves by ``tan|tilt|`` rows per column) and from the
        ends (perpendicular to the axis: slanted by ``tan|tilt|`` columns per row).
    roi : list of int
        ``[row0, col0, height, width]`` px, the rectangle holding the centres.

    Raises
    ------
    AnalysisError
        When the face is shorter than a subset with its margins.
    """
    # np.ndim, not np.isscalar: the latter's stubs narrow to any NumPy scalar or str/bytes
    half_h, half_w = (subset // 2, subset // 2) if np.ndim(subset) == 0 else (subset[0] // 2, subset[1] // 2)
    margin = int(edge_margin)
    if face.tilt == 0.0:
        # Level: the same rows in every column.
        low, high = face.top + half_h + margin, face.bottom - half_h - margin
        if high < low:
            low = high = face.centre_row
        band = np.unique(np.round(np.linspace(low, high, max(1, rows)))).astype(int)
        first_col = int(np.ceil(face.left + half_w + margin))
        last_col = int(np.floor(face.right - half_w - margin))
    else:
        tan_t = abs(math.tan(face.tilt))
        reach = face.column_height / 2 - half_h - margin - tan_t * half_w     # centres' band: axis +- reach
        first_col = int(np.ceil(face.left + half_w + margin + tan_t * face.column_height / 2))
        last_col = int(np.floor(face.right - half_w - margin - tan_t * face.column_height / 2))
    if last_col <= first_col:
        raise AnalysisError(f"the beam's face ({face.right - face.left:.0f} px long) is shorter than a "
                            f"{subset} px subset; lower dic.subset")
    cols = np.arange(first_col, last_col + 1, step)
    if face.tilt == 0.0:
        points = np.stack(np.meshgrid(band, cols, indexing="ij"), -1).reshape(-1, 2)
    else:
        axis = face.axis_row(cols)
        offsets = np.linspace(-reach, reach, max(1, rows)) if reach > 0 else np.zeros(1)
        centres = np.round(axis[None, :] + offsets[:, None])
        if reach >= 0.5:
            centres = np.clip(centres, np.ceil(axis - reach), np.floor(axis + reach))
        points = np.unique(np.stack([centres.astype(int), np.broadcast_to(cols, centres.shape)], -1).reshape(-1, 2),
                           axis=0)
    r0, r1 = int(points[:, 0].min()), int(points[:, 0].max())
    return points, [r0, first_col, r1 - r0 + 1, last_col - first_col + 1]
