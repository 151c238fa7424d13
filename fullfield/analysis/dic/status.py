"""Why a point is not trusted: its status codes counted over the frames, and one line per point.

`StatusCounts` tallies the codes chunk by chunk (`track_columns` never holds every frame's),
and `point_reasons` turns the tallies and the reference's refusals into `DicResult.reason`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from fullfield.analysis.dic import kernel
from fullfield.analysis.dic.direction import direction_name
from fullfield.analysis.dic.options import TrackOptions
from fullfield.analysis.dic.results import STATUS
from fullfield.analysis.errors import ArgumentError

__all__ = ["StatusCounts", "point_reasons", "status_counts"]

#: The component a 1-D point along an image axis leaves out.
_UNTRACKED = {"y": "dx", "x": "dy"}


@dataclass
class StatusCounts:
    """Per point: frames per status code, and the first invalid frame.

    Attributes
    ----------
    counts : ndarray (n_points, len(STATUS)), int64
        Frames of each status code (column 0, ``ok``, is not counted: it stays 0).
    first_invalid : ndarray (n_points,), int64
        The first frame whose status is not ``ok`` (``n_frames`` when none).
    """

    counts: np.ndarray
    first_invalid: np.ndarray

    def add(self, start: int, status: np.ndarray) -> None:
        """Count a chunk's statuses, in place.

        Parameters
        ----------
        start : int
            The chunk's first frame.
        status : ndarray (n_points, m), uint8
            The codes of frames ``start .. start + m - 1``.

        Raises
        ------
        ArgumentError
            For statuses of another number of points, or a code beyond `STATUS`.
        """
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

    Returns
    -------
    StatusCounts
        Of `status`, or zero counts and ``first_invalid`` = `n_frames`.
    """
    counts = StatusCounts(np.zeros((n_points, len(STATUS)), np.int64), np.full(n_points, n_frames, np.int64))
    if status is not None:
        counts.add(0, status)
    return counts


def _one_d_note(name: str, cond: float, auto_cond: float | None) -> str:
    """What a 1-D point along `name` left out, and why it is 1-D (`auto_cond` None: its direction was given)."""
    why = "direction given" if auto_cond is None else f"Hessian condition {cond:.3g} > auto_cond {auto_cond:g}"
    return f"{_UNTRACKED.get(name, 'dy, dx')} not tracked (1-D along {name}: {why})"


def point_reasons(counts: StatusCounts, inactive: np.ndarray, quality: dict, options: TrackOptions,
                  n_frames: int) -> list[str]:
    """One line per point: empty for a 2-D point valid in every frame, else why not (or what a 1-D point lacks).

    Parameters
    ----------
    counts : StatusCounts
        The run's statuses over every frame.
    inactive : ndarray (n_points,), uint8
        0, or the code of the point's refusal at the reference frame.
    quality : dict of str to ndarray
        The per-point figures of `DicQuality` (``hessian_cond``, ``contrast``, ``direction``,
        ``leakage``, ...).
    options : TrackOptions
        The run's options (the thresholds the lines quote).
    n_frames : int
        Frames in the run.

    Returns
    -------
    list of str, length n_points
        `DicResult.reason`.
    """
    min_contrast, max_cond, zncc_min, max_leakage = (options.min_contrast, options.max_cond, options.zncc_min,
                                                     options.max_leakage)
    # a 1-D point says why it is 1-D: its texture (auto) or the caller's direction
    auto_cond = options.auto_cond if options.auto else None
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
                           f"max_cond {max_cond:g}, and tracked along {direction_name(direction[i])} the motion "
                           f"across would leak in by {quality['leakage'][i]:.3g} > max_leakage {max_leakage:g}; "
                           f"give direction=(uy, ux) across the texture")
            else:
                out.append(f"one-directional texture: Hessian condition {cond:.3g} > max_cond {max_cond:g} "
                           f"(direction='auto' or 'y'/'x' tracks it along the direction it fixes)")
            continue
        if refused == kernel.NO_TEXTURE_ALONG:
            out.append(f"no texture along {direction_name(direction[i])}: its Hessian there is more than "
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
                names[key] = direction_name(direction[i])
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
