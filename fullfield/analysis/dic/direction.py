"""Directional (1-D) tracking: `TrackOptions.direction` as the kernels' mode, and the 1-D points' components.

A texture of edges or stripes fixes the motion across them only; a 1-D point solves for its
displacement ``s`` along one unit vector ``u`` (the kernels write ``s u``). `direction_mode`
turns what the caller gave into the kernels' mode and per-point vectors; `split_components`
turns the kernels' ``s u`` into ``s`` and the component(s) that ``u`` does not fix set to NaN
("not tracked").
"""
from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from fullfield.analysis.dic import kernel
from fullfield.analysis.errors import ArgumentError

__all__ = ["AXES", "DirectionSpec", "check_direction", "direction_mode", "direction_name", "split_components"]

#: Named directions of `TrackOptions.direction` (unit vectors ``(uy, ux)``).
AXES: dict[str, tuple[float, float]] = {"y": (1.0, 0.0), "x": (0.0, 1.0)}

#: What `TrackOptions.direction` holds once checked: None, a name, one ``(uy, ux)`` or one per point.
DirectionSpec = None | str | tuple[float, float] | tuple[tuple[float, float], ...]

_KINDS = "DIC direction must be None, 'auto', 'y', 'x' or a vector (uy, ux)"


def _vectors(direction: Any) -> np.ndarray:
    """`direction` (not None, not a name) as a float64 array, or the `ArgumentError` saying what it must be."""
    try:
        return np.array(direction, dtype=np.float64)
    except (TypeError, ValueError):
        raise ArgumentError(f"{_KINDS}, got {direction!r}") from None


def _check_norms(vec: np.ndarray) -> np.ndarray:
    """The norms of the rows of `vec` (n, 2), refusing a non-finite or zero one (naming its point)."""
    norm = np.hypot(vec[:, 0], vec[:, 1])
    if not np.all(np.isfinite(norm) & (norm > 0)):
        bad = int(np.flatnonzero(~(np.isfinite(norm) & (norm > 0)))[0])
        raise ArgumentError(f"DIC direction of point {bad} is {tuple(vec[bad])}: a direction needs a finite, "
                            f"non-zero (uy, ux)")
    return norm


def check_direction(direction: Any) -> DirectionSpec:
    """`TrackOptions.direction` checked for what it can be without the points, in a hashable form.

    Parameters
    ----------
    direction : None, "auto", "y", "x", (uy, ux) or array_like (n_points, 2)
        As for `TrackOptions.direction`.

    Returns
    -------
    None, str, (float, float) or tuple of (float, float)
        A name as it is; a vector as a tuple of floats, one per point as a tuple of them (the
        same float64 values: `direction_mode` reads them back to the bit), unnormalised.

    Raises
    ------
    ArgumentError
        For an unknown name, something that is not a vector or vectors ``(uy, ux)``, or a
        non-finite or zero vector.
    """
    if direction is None:
        return None
    if isinstance(direction, str):
        if direction == "auto" or direction in AXES:
            return direction
        raise ArgumentError(f"{_KINDS}, got {direction!r}")
    vec = _vectors(direction)
    if vec.shape == (2,):
        _check_norms(vec[None])
        return float(vec[0]), float(vec[1])
    if vec.ndim != 2 or vec.shape[1] != 2 or vec.shape[0] == 0:
        raise ArgumentError(f"DIC direction as vectors must be (uy, ux) or one per point (n_points, 2), "
                            f"got shape {vec.shape}")
    _check_norms(vec)
    return tuple((float(uy), float(ux)) for uy, ux in vec.tolist())


def direction_mode(direction: Any, n_points: int) -> tuple[int, np.ndarray]:
    """`TrackOptions.direction` as the kernel's mode and per-point unit vectors.

    Parameters
    ----------
    direction : None, "y", "x", "auto", (uy, ux) or array_like (n_points, 2)
        See `TrackOptions.direction`.
    n_points : int
        Points tracked.

    Returns
    -------
    mode : int
        ``kernel.TWO_D``, ``kernel.FIXED`` or ``kernel.AUTO``.
    udir : ndarray (n_points, 2), float64
        Unit vectors ``(uy, ux)`` (zeros unless FIXED).

    Raises
    ------
    ArgumentError
        As `check_direction`, and for vectors that are neither one nor one per point.
    """
    zeros = np.zeros((n_points, 2))
    if direction is None:
        return kernel.TWO_D, zeros
    if isinstance(direction, str):
        if direction == "auto":
            return kernel.AUTO, zeros
        if direction in AXES:
            return kernel.FIXED, np.tile(AXES[direction], (n_points, 1))
        raise ArgumentError(f"{_KINDS}, got {direction!r}")
    vec = _vectors(direction)
    if vec.shape == (2,):
        vec = np.tile(vec, (n_points, 1))
    if vec.shape != (n_points, 2):
        raise ArgumentError(f"DIC direction as vectors must be (uy, ux) or one per point ({n_points}, 2), "
                            f"got shape {vec.shape}")
    norm = _check_norms(vec)
    return kernel.FIXED, vec / norm[:, None]


def direction_name(u: np.ndarray) -> str:
    """A unit vector's name for messages: ``"y"`` or ``"x"`` along an image axis, else its components.

    Parameters
    ----------
    u : ndarray (2,), float64
        ``(uy, ux)``, of unit length.

    Returns
    -------
    str
        ``"y"``, ``"x"`` (either sign) or ``"(uy, ux)"`` to 3 significant digits.
    """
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
    ndarray (n_points, m), float64, or None
        ``s`` px of the 1-D points (NaN for 2-D points); None when there are none.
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
