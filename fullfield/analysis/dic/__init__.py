"""Digital image correlation: subset tracking through a video and the beam's face in the image.

The public API (``from analysis.dic import track``):

- :func:`track` follows subsets through the frames (translation-only inverse-compositional
  Gauss-Newton on ZNSSD, paper Eq. 1; in 2-D, or 1-D along a direction where the texture is
  edges or lines, ``direction=``) and returns a :class:`DicResult` whose every value is a
  number or NaN with a reason (:data:`STATUS`);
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

Modules: `tracking` (the driver), `subsets` (subset specs, borders, grids), `interpolation`
(B-spline/OMOMS kernels and prefilter), `kernel` (the numba Gauss-Newton kernels: 2-D and
1-D along a vector), `axis_kernel` (1-D along an image axis, against the interpolated
reference), `threads` (whether a parallel region pays for its launch), `beam_face`, `onset`,
`selection`, `distributed` (``track(..., scheduler=...)``: the points in blocks on Dask
workers; imported only then).
"""
from fullfield.analysis.dic.beam_face import Face, face_grid, find_face, subset_height_inside
from fullfield.analysis.dic.columns import ColumnTrack, columns_of, track_columns
from fullfield.analysis.dic.onset import motion_onset
from fullfield.analysis.dic.selection import TextureChoice, TextureMap, texture_map, texture_points
from fullfield.analysis.dic.subsets import grid_points
from fullfield.analysis.dic.tracking import CRITERIA, STATUS, DicQuality, DicResult, average_rows, to_metres, track

__all__ = ["CRITERIA", "STATUS", "ColumnTrack", "DicQuality", "DicResult", "Face", "TextureChoice", "TextureMap", "average_rows",
           "columns_of", "face_grid", "find_face", "grid_points", "motion_onset", "subset_height_inside",
           "texture_map", "texture_points", "to_metres", "track", "track_columns"]
