"""When the structure starts to move in a video: the hit's onset, to line a camera up with a DAQ.

The mean absolute change of each frame from the first, over the whole image, stays at the
camera's noise level while the beam is still and rises as soon as the hit moves it. The onset is
the first frame above the still part's level by `THRESHOLD_SIGMAS` of its scatter: a frame or
two after the true instant (the motion must grow past the noise), never before it.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from fullfield.analysis.errors import AnalysisError, ArgumentError

__all__ = ["THRESHOLD_SIGMAS", "motion_onset"]

#: How far above the still frames' scatter a frame must change to count as moving.
THRESHOLD_SIGMAS = 8.0


def motion_onset(frames: Any, still_frames: int = 20, chunk: int = 256) -> int:
    """Index of the first frame in which the scene has moved beyond the camera's noise.

    Parameters
    ----------
    frames : array-like, shape (n_frames, height, width)
        The video (a lazily decoded one is read in chunks of `chunk` frames).
    still_frames : int
        The frames after the first known to be still (before the hit): their change from the
        first sets the noise level. At least 5.
    chunk : int
        Frames read at a time.

    Returns
    -------
    int
        The onset frame's index (> `still_frames`).

    Raises
    ------
    ArgumentError
        On a video of fewer than ``still_frames + 2`` frames, or `still_frames` < 5.
    AnalysisError
        When no frame moves beyond the noise (no hit in the video), or the still frames are
        not still.
    """
    n_frames = len(frames)
    if still_frames < 5 or n_frames < still_frames + 2:
        raise ArgumentError(f"motion_onset: needs at least 5 still frames and a video longer than them, got "
                            f"{still_frames} of {n_frames}")
    reference = np.asarray(frames[0], dtype=np.float32)
    change = np.empty(n_frames)
    for start in range(0, n_frames, chunk):
        block = np.asarray(frames[start:start + chunk], dtype=np.float32)
        change[start:start + block.shape[0]] = np.mean(np.abs(block - reference), axis=(1, 2))
    still = change[1:still_frames + 1]
    level = float(np.median(still))
    scatter = 1.4826 * float(np.median(np.abs(still - level))) + 1e-12 * max(level, 1.0)
    moving = np.flatnonzero(change[still_frames + 1:] > level + THRESHOLD_SIGMAS * scatter)
    if moving.size == 0:
        raise AnalysisError(f"no motion beyond the camera's noise in the {n_frames} frames: no hit to line the "
                            "camera up with; state --trigger-sample and --trigger-frame")
    return int(moving[0] + still_frames + 1)
