"""Progress reports of a tracking run: ``progress(done, total)`` callbacks, in frames or in points.

A local run reports frames (after each chunk); a run on a cluster reports points (as blocks of
them finish, each through every frame). `track` hands its caller frames either way:
`points_as_frames` turns a report in points into one in frames.
"""
from __future__ import annotations

from collections.abc import Callable

__all__ = ["Progress", "points_as_frames"]

#: A progress callback: ``progress(done, total)``, called as work finishes (frames or points).
Progress = Callable[[int, int], None]


def points_as_frames(progress: Progress | None, n_frames: int) -> Progress | None:
    """A callback in points that reports to `progress` in frames: each point's share of them.

    Parameters
    ----------
    progress : callable(frames_done, n_frames) or None
        The caller's callback.
    n_frames : int
        Frames in the video.

    Returns
    -------
    callable(points_done, n_points) or None
        Calls ``progress(n_frames * points_done // n_points, n_frames)``; None for a
        `progress` None.
    """
    if progress is None:
        return None

    def by_points(done_points: int, n_points: int) -> None:
        progress(n_frames * done_points // max(n_points, 1), n_frames)
    return by_points
