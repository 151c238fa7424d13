"""A beam tilted in the image: its face and tilt, the grid along it, deflections along its normal.

Ground truth from the virtual lab's renderer (`sim.frames`): a beam point x along the axis, z
above it, sits at row ``axis - (x sin t + z cos t) / s`` and column ``left + (x cos t - z sin t) / s``
(s m/px, t the tilt, positive: right end higher); a deflection w moves the image by
``(-w cos t, -w sin t) / s`` px in (row, col), an axial motion u by ``(-u sin t, u cos t) / s``.
"""
from __future__ import annotations

import types
from dataclasses import astuple

import numpy as np
import pytest

from fullfield.analysis import dic
from fullfield.analysis.dic import Face, face_grid, find_face
from fullfield.analysis.pipeline.settings import AnalysisSettings
from fullfield.analysis.pipeline.outputs import StageOutputs
from fullfield.analysis.pipeline.stages import run_dic
from fullfield.sim.camera_model import SimCameraSettings, expose
from fullfield.sim.frames import FrameRenderer
from fullfield.sim.lab import VirtualLab

SCALE = SimCameraSettings().mm_per_px / 1000          # m per px
NOTCH = {"position": 0.2, "width": 0.010, "depth": 0.004, "sides": "top"}


def _lab(config=None) -> VirtualLab:
    lab = VirtualLab(config)
    lab.arm("camera")
    lab.fire(5.0)
    return lab


def _renderer(tilt: float, config=None, **camera) -> FrameRenderer:
    return FrameRenderer(_lab(config), SimCameraSettings(duration=0.05, tilt_deg=tilt, **camera))


def _noisy(r: FrameRenderer, images, seed: int) -> np.ndarray:
    """The camera's frames (shot and read noise, 12 bit) of noise-free `images`."""
    rng = np.random.default_rng(seed)
    return np.stack([expose(im, rng.standard_normal(r.shape), r.settings, np.empty(r.shape, np.uint16))
                     for im in images])


def _inputs(r: FrameRenderer, frames: np.ndarray):
    video = types.SimpleNamespace(frames=frames, mm_per_px=r.settings.mm_per_px, fps=r.settings.fps,
                                  trigger_frame=0)
    return types.SimpleNamespace(video=video)


def _still(r: FrameRenderer) -> np.ndarray:
    return r.image(np.zeros(r.lab.modes.n_modes))


def _beam_px(r: FrameRenderer, rows, cols):
    """(along, above) px of image points in the beam's frame: the renderer's mapping inverted."""
    t = r.tilt
    dr, dc = np.asarray(rows, float) - r.axis, np.asarray(cols, float) - r.left
    return dc * np.cos(t) - dr * np.sin(t), -dr * np.cos(t) - dc * np.sin(t)


def _old_find_face(frame):
    """`find_face` as it was before tilts were measured (the row and column means), for comparison."""
    def edges(profile):
        low = np.percentile(profile, 5)
        runs = np.flatnonzero(profile > 0.5 * (low + profile.max()))
        start, stop = runs[0], runs[-1]
        level = np.median(profile[start:stop + 1])
        coverage = np.clip((profile - low) / (level - low), 0.0, 1.0)
        first = start + 1.5 - coverage[max(start - 2, 0):start + 2].sum()
        last = stop - 1.5 + coverage[stop - 1:min(stop + 3, profile.size)].sum()
        return float(first), float(last)

    frame = np.asarray(frame, dtype=float)
    top, bottom = edges(frame.mean(axis=1))
    left, right = edges(frame[int(np.ceil(top)):int(np.floor(bottom))].mean(axis=0))
    return top, bottom, left, right


# -- the face ------------------------------------------------------------------------------------
def test_a_level_default_frame_gives_today_s_face_bit_for_bit():
    r = FrameRenderer(_lab(), SimCameraSettings(duration=0.02))
    frame = next(r.frames(r.lab.rng("camera")))                 # the default lab's first frame
    face = find_face(frame)
    assert face.tilt == 0.0 and face.tilt_deg == 0.0
    assert (face.top, face.bottom, face.left, face.right) == _old_find_face(frame)
    assert face.height == face.bottom - face.top and face.centre_row == 0.5 * (face.top + face.bottom)
    assert np.all(face.axis_row([0.0, 500.0, 1023.0]) == face.centre_row)
    # A face as high as the frame has no edges to follow: level, as before.
    crop = frame[int(face.top) + 2:int(face.bottom) - 1]
    assert find_face(crop).tilt == 0.0
    assert astuple(find_face(crop))[:4] == _old_find_face(crop)
    # (The fields and properties of before still construct and read the same.)
    old = Face(1.0, 30.0, 5.0, 900.0)
    assert old.tilt == 0.0 and old.height == 29.0 and old.centre_row == 15.5


def test_the_real_photron_beam_is_found_as_before(photron_dir):
    from fullfield.drivers.formats.photron.video import open_video

    with open_video(photron_dir / "beam.cihx") as video:
        frame = np.asarray(video.frames[0], dtype=float)
    face = find_face(frame)                    # its edges drop 0.7 px over the length: level
    assert face.tilt == 0.0 and astuple(face)[:4] == _old_find_face(frame)


@pytest.mark.parametrize("tilt, seed", [(1.0, 3), (-2.0, 4)])
def test_a_tilted_still_beam_s_face_is_found_with_its_tilt_and_edges(tilt, seed):
    r = _renderer(tilt)
    face = find_face(_noisy(r, [_still(r)], seed)[0])
    assert face.tilt_deg == pytest.approx(tilt, abs=0.02)
    assert face.tilt == pytest.approx(r.tilt, abs=np.radians(0.02))
    length, height = r.lab.config.beam.length / SCALE, r.lab.config.beam.height / SCALE
    top, bottom = r.edge_rows(np.zeros(r.lab.modes.n_modes))      # the true edges at every column
    cols = np.arange(int(r.left) + 20, int(r.left + length * np.cos(r.tilt)) - 20)
    assert np.max(np.abs(face.top_row(cols) - top[cols])) < 0.15
    assert np.max(np.abs(face.bottom_row(cols) - bottom[cols])) < 0.15
    # The ends where they cross the axis; the axis line through the left end's axis point.
    assert face.left == pytest.approx(r.left, abs=0.3)
    assert face.right == pytest.approx(r.left + length * np.cos(r.tilt), abs=0.3)
    assert float(face.axis_row(r.left)) == pytest.approx(r.axis, abs=0.1)
    # Heights: perpendicular to the axis, and along a column (1 / cos t longer).
    assert face.height == pytest.approx(height, abs=0.2)
    assert face.column_height == pytest.approx(height / np.cos(r.tilt), abs=0.2)
    assert face.centre_row == pytest.approx(float(face.axis_row(face.centre_col)), abs=1e-12)
    # The old horizontal band cannot hold it: the axis moves 17 (34) px along the beam.
    assert abs(float(face.axis_row(face.left) - face.axis_row(face.right))) > 0.5 * face.height


def test_a_notch_on_a_tilted_face_does_not_bend_the_fitted_edges():
    r = _renderer(-1.5, {"notch": NOTCH})
    face = find_face(_noisy(r, [_still(r)], 5)[0])
    assert face.tilt_deg == pytest.approx(-1.5, abs=0.02)
    top, bottom = r.edge_rows(np.zeros(r.lab.modes.n_modes))
    cols = np.arange(int(r.left) + 20, int(r.left) + 900)
    assert np.max(np.abs(face.bottom_row(cols) - bottom[cols])) < 0.15
    away = np.abs((cols - r.left) * SCALE / np.cos(r.tilt) - NOTCH["position"]) > 0.01    # off the notch
    assert np.max(np.abs(face.top_row(cols[away]) - top[cols[away]])) < 0.15


def test_a_face_barely_tilted_is_taken_as_level_unless_asked():
    r = _renderer(0.02)                   # its axis drops 0.34 px over the length: below LEVEL_DROP_PX
    frame = _noisy(r, [_still(r)], 6)[0]
    face = find_face(frame)
    assert face.tilt == 0.0 and (face.top, face.bottom, face.left, face.right) == _old_find_face(frame)
    measured = find_face(frame, level_drop_px=0.0)
    assert measured.tilt_deg == pytest.approx(0.02, abs=0.01)


# -- the grid ------------------------------------------------------------------------------------
@pytest.mark.parametrize("tilt", [1.0, -2.0])
def test_the_auto_grid_follows_a_tilted_face_and_keeps_every_subset_inside_it(tilt):
    r = _renderer(tilt)
    face = find_face(_still(r))
    s = AnalysisSettings().dic
    subset = (dic.subset_height_inside(face, s.edge_margin, s.subset_width), s.subset_width)
    points, roi = face_grid(face, subset, s.edge_margin, s.rows, s.step)
    hh, hw = subset[0] // 2, subset[1] // 2
    top, bottom = r.edge_rows(np.zeros(r.lab.modes.n_modes))
    length = r.lab.config.beam.length / SCALE
    clearance = []
    for row, col in points:
        cs = np.arange(col - hw, col + hw + 1)
        clearance += [np.min(row - hh - top[cs]), np.min(bottom[cs] - row - hh)]
        rows = np.arange(row - hh, row + hh + 1)
        along_first, _ = _beam_px(r, rows, np.full(rows.size, col - hw))
        along_last, _ = _beam_px(r, rows, np.full(rows.size, col + hw))
        clearance += [np.min(along_first) * np.cos(r.tilt), np.min(length - along_last) * np.cos(r.tilt)]
    assert min(clearance) >= s.edge_margin - 0.15              # the margins, to the face's precision
    # Each column's centres straddle its axis row, rounded to pixels; the rows change along the beam.
    cols = np.unique(points[:, 1])
    for c in cols[::20]:
        rows = points[points[:, 1] == c, 0]
        assert abs(rows.mean() - float(face.axis_row(c))) <= 0.5 + 1e-9
    assert np.ptp(points[:, 0]) > 15 * abs(tilt)
    assert roi[0] == points[:, 0].min() and roi[2] == np.ptp(points[:, 0]) + 1


# -- displacements -------------------------------------------------------------------------------
@pytest.mark.parametrize("tilt", [1.0, -2.0])
def test_rigid_motions_along_the_normal_and_the_axis_come_out_as_deflection_and_axial_motion(tilt):
    # Noise-free frames of the beam moved rigidly by w0 along its normal (+y, up) and by u0 along
    # its axis (+x, to the right end): content moves by (-w cos t, -w sin t) and (-u sin t, u cos t).
    r = _renderer(tilt)
    t = r.tilt
    w0, u0 = 0.8e-3, 0.8e-3
    q0 = np.zeros(r.lab.modes.n_modes)
    normal = (-w0 * np.cos(t) / SCALE, -w0 * np.sin(t) / SCALE)
    axial = (-u0 * np.sin(t) / SCALE, u0 * np.cos(t) / SCALE)
    frames = 4000.0 * np.stack([r.image(q0), r.image(q0, normal), r.image(q0, axial)])
    out = run_dic(_inputs(r, frames), AnalysisSettings(), StageOutputs(), None)
    assert out.tilt_deg == pytest.approx(tilt, abs=0.02)
    w, u = out.displacement_m, out.horizontal_m
    assert np.max(np.abs(w[:, 1] - w0)) < 0.5e-6 and np.max(np.abs(u[:, 1])) < 0.5e-6
    assert np.max(np.abs(w[:, 2])) < 0.5e-6 and np.max(np.abs(u[:, 2] - u0)) < 0.5e-6
    # The level formulas would be far off: -dy s = u0 sin t (14-28 um) for the axial motion.
    dy = -(w * np.cos(t) + u * np.sin(t))
    assert np.min(np.abs(-dy[:, 2])) > 0.9 * u0 * np.sin(abs(t))


@pytest.mark.parametrize("tilt", [1.0, -2.0])
def test_a_tilted_beam_s_recovered_deflection_is_the_true_one_along_its_normal(tilt):
    frames_at = np.r_[0, 85, 100, 130, 170, 250, 330]        # at rest (before the hit), then ringing

    def analysed(tilt_deg, seed):
        r = _renderer(tilt_deg)
        q = r.modal_coordinates()
        frames = _noisy(r, [r.image(q[:, k]) for k in frames_at], seed)
        out = run_dic(_inputs(r, frames), AnalysisSettings(), StageOutputs(), None)
        x = out.positions_m
        truth = r.lab.displacement(x, r.times[frames_at])
        return r, out, out.displacement_m - (truth - truth[:, :1]), truth

    r, out, error, truth = analysed(tilt, 7)
    assert out.tilt_deg == pytest.approx(tilt, abs=0.02)
    # One location per grid column, at the distance along the tilted axis of its points' mean row.
    points = out.points
    cols = np.unique(points[:, 1])
    assert out.positions_m.size == cols.size
    mean_rows = np.array([points[points[:, 1] == c, 0].mean() for c in cols])
    along, _ = _beam_px(r, mean_rows, cols)
    assert np.max(np.abs(out.positions_m / SCALE - along)) < 0.1
    if abs(tilt) >= 2:   # (c - left) s, the level formula, is 0.57 px short at the right end at 2 degrees
        assert np.max(np.abs((cols - out.left_edge_px) - along)) > 0.4
    # The deflection: as close to the truth as on the same beam level in the image (DIC noise).
    _, _, level_error, _ = analysed(0.0, 7)
    rms = np.sqrt(np.mean(error ** 2))
    assert rms < 1.5 * np.sqrt(np.mean(level_error ** 2)) and rms < 0.02 * np.sqrt(np.mean(truth ** 2))
    assert np.max(np.abs(out.displacement_m)) > 5e-4     # (a real motion: 1 px and more)


def test_the_level_default_beam_s_dic_stage_is_the_level_formulas():
    r = FrameRenderer(_lab(), SimCameraSettings(duration=0.02))
    q = r.modal_coordinates()
    frames = _noisy(r, [r.image(q[:, k]) for k in (0, 100, 130)], 8)
    settings = AnalysisSettings()
    out = run_dic(_inputs(r, frames), settings, StageOutputs(), None)
    assert out.tilt_deg == 0.0
    points = out.points
    rows = np.unique(points[:, 0])
    assert points.shape[0] == rows.size * np.unique(points[:, 1]).size     # the same rows in every column
    s = settings.dic
    result = dic.track(frames, points, tuple(out.subset), 0, tol=s.tolerance, max_iter=s.max_iterations)
    cols, averaged = dic.average_rows(result)
    metres = dic.to_metres(averaged, r.settings.mm_per_px)
    assert np.array_equal(out.displacement_m, -metres[:, :, 0])
    assert np.array_equal(out.horizontal_m, metres[:, :, 1])
    assert np.array_equal(out.positions_m, (cols - out.left_edge_px) * r.settings.mm_per_px / 1000.0)
