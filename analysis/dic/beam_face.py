"""Where the beam's bright, speckled face lies in a frame (dark background around it).

The face is found from the row and column means of the reference frame: the
threshold halfway between the background and the face levels splits them,
and each edge is placed to sub-pixel precision by the area-coverage of the
pixels across it (exact for a pixel-integrated step edge).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.errors import AnalysisError, ArgumentError

__all__ = ["Face", "find_face"]


@dataclass(frozen=True)
class Face:
    """Edges of the face in px; pixel ``k`` is centred on ``k`` and covers ``[k - 0.5, k + 0.5]``.

    Attributes
    ----------
    top, bottom : float
        Upper and lower edges, px along the rows (``top < bottom``; an edge at 9.5 lies between
        rows 9 and 10).
    left, right : float
        Left and right edges, px along the columns (``left < right``).
    """

    top: float
    bottom: float
    left: float
    right: float

    @property
    def height(self) -> float:
        return self.bottom - self.top

    @property
    def centre_row(self) -> float:
        return 0.5 * (self.top + self.bottom)


def find_face(frame: np.ndarray) -> Face:
    """Locate the bright face of the beam in `frame`.

    Parameters
    ----------
    frame : ndarray, shape (height, width)
        Intensities (any scale); the face must be brighter than the background.

    Returns
    -------
    Face
        Top, bottom, left and right edges, px (an edge at 9.5 lies between pixels 9 and 10).

    Raises
    ------
    ArgumentError
        When `frame` is not 2-D.
    AnalysisError
        When no face stands out from the background.
    """
    frame = np.asarray(frame, dtype=float)
    if frame.ndim != 2:
        raise ArgumentError(f"find_face: a frame must be (height, width), got shape {frame.shape}")
    dark = np.percentile(frame, 5)
    bright = np.percentile(frame, 95)
    if not bright > dark * 1.5 + 1e-12:
        raise AnalysisError("the beam's face does not stand out from the background in the reference frame "
                            "(no bright region on a dark background); set dic.roi by hand")
    rows = frame.mean(axis=1)
    top, bottom = _edges(rows, "rows")
    cols = frame[int(np.ceil(top)):int(np.floor(bottom))].mean(axis=0)
    left, right = _edges(cols, "columns")
    return Face(top, bottom, left, right)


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
