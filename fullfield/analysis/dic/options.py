"""What a tracking run is asked: `TrackOptions`, and the checks of `track`'s other arguments.

Every check here runs before any frame but the reference is read (most before any frame at
all), and refuses with an `ArgumentError` (also a `ValueError`) that names the option, the
value and, for a name, the closest valid one. `TrackOptions` checks itself when it is made (a
`dataclasses.replace` of it too), so an options object that exists is a valid one; what needs
the video or the points (the frames' shape, the reference index, a direction per point) is
checked by `check_frames`, `check_reference` and `analysis.dic.direction.direction_mode` when
they are known.
"""
from __future__ import annotations

import dataclasses
import difflib
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from fullfield.analysis.dic import kernel
from fullfield.analysis.dic.direction import DirectionSpec, check_direction
from fullfield.analysis.dic.interpolation import KERNELS
from fullfield.analysis.errors import ArgumentError

__all__ = ["CRITERIA", "TrackOptions", "check_frames", "check_reference", "criterion_code", "resolve_options"]

#: `TrackOptions.criterion`'s names and the kernels' codes.
CRITERIA: dict[str, int] = {"znssd": kernel.ZNSSD, "ssd": kernel.SSD}


def _hint(value: Any, names: list[str]) -> str:
    """`` (did you mean 'NAME'?)`` for the name of `names` closest to `value`, or nothing."""
    close = difflib.get_close_matches(str(value).lower(), names, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def criterion_code(criterion: Any) -> int:
    """`TrackOptions.criterion` (a name of `CRITERIA`) as the kernels' code.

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
    raise ArgumentError(f"DIC criterion must be one of {', '.join(map(repr, CRITERIA))}, got {criterion!r}"
                        f"{_hint(criterion, list(CRITERIA))}")


def _number(name: str, value: Any) -> None:
    """Refuse a threshold that is not a real number (a string, None, an array) before the kernels see it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ArgumentError(f"DIC {name} must be a number, got {value!r}")


@dataclass(frozen=True)
class TrackOptions:
    """How `track` (and `track_columns`, `track_distributed`) tracks: the solver, its thresholds, its chunks.

    Checked when made (`dataclasses.replace` too): a wrong value raises an `ArgumentError`
    naming it before any frame is read. ``TrackOptions()`` is the default of every call.

    Attributes
    ----------
    interpolant : {"bspline7", "bspline5", "omoms3", "bspline3"}
        Interpolant of the current frames (of the reference, along the axis, for points 1-D
        along an image axis; see :mod:`analysis.dic.interpolation`). Default ``"bspline7"``,
        the septic B-spline: the least bias (on 3.5 px speckle 0.02 % gain bias, against
        0.07 % quintic, 0.3 % cubic OMOMS, 0.46 % cubic B-spline); the others are faster.
    tol : float, px
        Convergence: a Gauss-Newton step shorter than ``tol`` px ends the iteration. The
        convergence is quadratic, so the error left after the last step is of the order of
        ``tol**2`` px: the default 1e-2 gives results identical to 1e-3 within 1e-6 px, in
        fewer steps (1-D points too, edges included: their step is the exact one, see
        `analysis.dic.kernel`). > 0.
    max_iter : int, steps
        Iteration cap per point and frame, 1 to 255 (then the status is ``not converged``).
        Default 20.
    zncc_min : float, dimensionless
        Below this ZNCC a converged subset counts as lost (``low correlation``). Default 0.9.
    min_contrast : float, dimensionless
        Reference subsets with intensity std / mean below this have ``no texture``. Default
        0.01.
    max_cond : float, dimensionless
        Reference subsets whose Hessian's condition number is larger have ``one-directional
        texture`` (2-D), or are tracked 1-D (``"auto"``); along a given direction, a texture
        that fixes it ``max_cond`` times worse than its best direction has ``no texture along
        the direction``. Default 100.
    direction : None, "auto", "y", "x", (uy, ux) or array_like (n_points, 2)
        None (default): 2-D, both components. ``"y"`` / ``"x"`` / a vector (one for all
        points or one per point, normalised when tracking): 1-D Gauss-Newton along it (for a
        texture of edges or lines across it); a component it leaves out is NaN ("not
        tracked"), an oblique vector's value is in `DicResult.along`. ``"auto"``: per point,
        2-D where the Hessian's condition is within `auto_cond`; else 1-D along the image axis
        (y or x) with the larger Hessian diagonal when its leakage is within `max_leakage`;
        else 2-D while the condition is within `max_cond`, and refused as ``one-directional
        texture`` beyond. Vectors are held as tuples of floats (the same values).
    max_leakage : float, dimensionless
        ``"auto"``'s limit on a 1-D point's leakage ``|u' H v| / (u' H u)``: the share of a
        motion across the axis that shows as motion along it. Default 0.1 (lines within about
        6 degrees of perpendicular to the axis); >= 0.
    auto_cond : float, dimensionless
        ``"auto"``'s Hessian condition above which a subset is tracked along one axis where it
        can be; >= 1, default 10. Measured: speckle subsets (virtual, four patterns, and the
        real Photron beam, 11 x 21 to 31 x 31 px) have conditions up to 2.1, a natural surface
        texture (the real ball recording's table) up to 6.3, edges 26 to 337; on the real
        falling ball, 2-D solves of its edges (conditions 26-38) scatter 0.35 px between
        points of the rigid ball, 1-D ones 0.03 px.
    criterion : {"znssd", "ssd"}
        What the Gauss-Newton steps minimise (see `analysis.dic.tracking`): ``"znssd"``
        (default), the zero-normalised SSD, blind to changes of the light; ``"ssd"``, the plain
        SSD, less noisy on edges under a steady light, biased by a changing one. The ZNCC of
        `DicQuality` and `zncc_min` are the same for both.
    chunk_frames : int or None, frames
        Frames read and tracked at a time (>= 1). None (default): about 2 MB of float32
        coefficients, 4 to 64 frames; when every point is 1-D along an axis, about 4 MB of
        frames as read, 4 to 256 (a multiple of numba's threads either way). The results do
        not depend on it.
    """

    interpolant: str = "bspline7"
    tol: float = 1e-2
    max_iter: int = 20
    zncc_min: float = 0.9
    min_contrast: float = 0.01
    max_cond: float = 100.0
    direction: DirectionSpec = None
    max_leakage: float = 0.1
    auto_cond: float = 10.0
    criterion: str = "znssd"
    chunk_frames: int | None = None

    def __post_init__(self) -> None:
        # the checks `track` made of its arguments, in the same words; here so that no run
        # starts with options that a later chunk would refuse
        if not isinstance(self.interpolant, str) or self.interpolant not in KERNELS:
            raise ArgumentError(f"unknown interpolant {self.interpolant!r}; choose one of {sorted(KERNELS)}"
                                f"{_hint(self.interpolant, sorted(KERNELS))}")
        _number("tol", self.tol)
        if not (self.tol > 0 and np.isfinite(self.tol)):
            raise ArgumentError(f"DIC tol must be a positive number of px, got {self.tol!r}")
        if not (isinstance(self.max_iter, (int, np.integer)) and 1 <= self.max_iter <= 255):
            raise ArgumentError(f"DIC max_iter must be an integer in [1, 255], got {self.max_iter!r}")
        for name in ("zncc_min", "min_contrast", "max_cond", "max_leakage", "auto_cond"):
            _number(name, getattr(self, name))
        # a vector (or one per point) held as tuples: the options stay comparable and hashable
        object.__setattr__(self, "direction", check_direction(self.direction))
        if not (self.max_leakage >= 0 and np.isfinite(self.max_leakage)):
            raise ArgumentError(f"DIC max_leakage must be a number >= 0, got {self.max_leakage!r}")
        if not self.auto_cond >= 1:
            raise ArgumentError(f"DIC auto_cond must be a condition number >= 1, got {self.auto_cond!r}")
        criterion_code(self.criterion)
        if not (self.chunk_frames is None
                or isinstance(self.chunk_frames, (int, np.integer)) and self.chunk_frames >= 1):
            raise ArgumentError(f"DIC chunk_frames must be an integer >= 1, got {self.chunk_frames!r}")

    @property
    def auto(self) -> bool:
        """`direction` is ``"auto"``: each point 2-D or 1-D by its texture."""
        return isinstance(self.direction, str) and self.direction == "auto"


#: The names `resolve_options` takes as overrides.
_FIELDS = tuple(f.name for f in dataclasses.fields(TrackOptions))


def resolve_options(options: TrackOptions | None, overrides: Mapping[str, Any]) -> TrackOptions:
    """The options of a call: `options` (the defaults for None) with some fields given by name.

    The tracking calls take their options as one `TrackOptions`; a field may also be given
    as a keyword (``track(frames, points, direction="y")``), applied over `options`.

    Parameters
    ----------
    options : TrackOptions or None
        The call's options; None: ``TrackOptions()``.
    overrides : mapping of str to any
        Fields of `TrackOptions` by name (empty: `options` as it is).

    Returns
    -------
    TrackOptions
        Checked (see `TrackOptions`).

    Raises
    ------
    ArgumentError
        For `options` that is not a `TrackOptions`, a name that is not one of its fields
        (naming the closest), or a value it refuses.
    """
    if options is None:
        options = TrackOptions()
    elif not isinstance(options, TrackOptions):
        raise ArgumentError(f"DIC options must be a TrackOptions (or None for the defaults), "
                            f"got {type(options).__name__}")
    if not overrides:
        return options
    unknown = [name for name in overrides if name not in _FIELDS]
    if unknown:
        raise ArgumentError(f"DIC option {unknown[0]!r} is not one of TrackOptions' fields "
                            f"({', '.join(_FIELDS)}){_hint(unknown[0], list(_FIELDS))}")
    return dataclasses.replace(options, **overrides)


def check_frames(frames: Any) -> tuple[Any, tuple[int, int, int]]:
    """The video as something with a shape, and its ``(n_frames, height, width)``.

    Parameters
    ----------
    frames : array_like (n_frames, height, width)
        A numpy array, a memory map, a Photron video's ``.frames``, or anything ``np.asarray``
        makes one of (a list of 2-D frames).

    Returns
    -------
    frames : array_like (n_frames, height, width)
        `frames` itself where it has a shape (nothing is read), else ``np.asarray(frames)``.
    shape : (int, int, int)
        ``(n_frames, height, width)``, frames and px.

    Raises
    ------
    ArgumentError
        For anything without three dimensions, or no frames.
    """
    if not hasattr(frames, "shape"):
        frames = np.asarray(frames)  # e.g. a list of 2-D frames
    shape = getattr(frames, "shape", None)
    if shape is None or len(shape) != 3:
        raise ArgumentError(f"DIC frames must be array-like (n_frames, height, width), got shape {shape}")
    n_frames, h, w = (int(v) for v in shape)
    if n_frames < 1:
        raise ArgumentError("DIC frames: the video has no frames")
    return frames, (n_frames, h, w)


def check_reference(reference: Any, n_frames: int) -> int:
    """The reference frame's index, checked against the video's length.

    Parameters
    ----------
    reference : int
        The index given.
    n_frames : int
        Frames in the video.

    Returns
    -------
    int
        `reference` as a Python int.

    Raises
    ------
    ArgumentError
        For anything but an integer in ``[0, n_frames - 1]`` (a bool too).
    """
    if isinstance(reference, bool) or not isinstance(reference, (int, np.integer)) or not 0 <= reference < n_frames:
        raise ArgumentError(f"DIC reference must be a frame index in [0, {n_frames - 1}], got {reference!r}")
    return int(reference)
