"""Digital image correlation: subset tracking through a video and the beam's face in the image.

The public API (``from analysis.dic import track``):

- :func:`track` follows subsets through the frames (translation-only inverse-compositional
  Gauss-Newton on ZNSSD, paper Eq. 1; in 2-D, or 1-D along a direction where the texture is
  edges or lines) and returns a :class:`DicResult` whose every value is a number or NaN with a
  reason (:data:`STATUS`); how it tracks is one :class:`TrackOptions` (interpolant, tolerance,
  thresholds, ``direction``, ``criterion``, chunk size), whose fields may also be given by name
  (``track(frames, points, direction="y")``);
- :func:`grid_points` lays a grid of subset centres over a region of interest
  ``(row0, col0, height, width)`` px;
- :func:`track_columns` tracks and averages each column's points chunk by chunk (the same
  means as :func:`track` then :func:`average_rows`, in a fraction of the memory);
- :func:`average_rows` averages the points at the same column (the same position along the
  beam), :func:`to_metres` converts px to m;
- :func:`find_face` finds the bright face of a beam on a dark background, and its tilt;
  :func:`face_grid` lays subset centres along it (following a tilted face's axis) and
  :func:`subset_height_inside` sizes subsets to stay inside it;
- :func:`motion_onset`: the first frame in which the scene moves (a hit's onset in a video);
- :func:`texture_points` picks, at stations along the structure, the subsets whose texture
  gives the least noisy displacement along a direction (edges, natural texture: the grid's
  alternative), from :func:`texture_map`.

Modules, each one concept; within the package imports point one way only (no module imports
one that imports it back, lazily or not). The tracking driver: `tracking` (`track`: here, or
on a cluster), `distributed` (the points in blocks on Dask workers), `records` (every point's
record), `columns` (each column's sums), `local` (`start_tracking`: the chunks, the threads),
`progress`, `plan` (each point's reference data and kernel, the chunk size), `frame_data`
(a chunk's frames and their non-finite pixels), `status` (status counts and reasons),
`options` (`TrackOptions` and the argument checks), `direction` (the direction modes),
`results` (`DicResult`, `DicQuality`, `STATUS`). Below them: `subsets` (subset specs,
borders, grids), `interpolation` (B-spline/OMOMS kernels and prefilter), `kernel` (the numba
Gauss-Newton kernels: 2-D and 1-D along a vector), `axis_kernel` (1-D along an image axis,
against the interpolated reference), `threads` (whether a parallel region pays for its
launch). Beside them: `beam_face`, `onset`, `selection`.
"""
from fullfield.analysis.dic.beam_face import Face, face_grid, find_face, subset_height_inside
from fullfield.analysis.dic.columns import ColumnTrack, average_rows, columns_of, track_columns
from fullfield.analysis.dic.onset import motion_onset
from fullfield.analysis.dic.options import CRITERIA, TrackOptions
from fullfield.analysis.dic.results import STATUS, DicQuality, DicResult, to_metres
from fullfield.analysis.dic.selection import TextureChoice, TextureMap, texture_map, texture_points
from fullfield.analysis.dic.subsets import grid_points
from fullfield.analysis.dic.tracking import track

__all__ = ["CRITERIA", "STATUS", "ColumnTrack", "DicQuality", "DicResult", "Face", "TextureChoice", "TextureMap",
           "TrackOptions", "average_rows", "columns_of", "face_grid", "find_face", "grid_points", "motion_onset",
           "subset_height_inside", "texture_map", "texture_points", "to_metres", "track", "track_columns"]
