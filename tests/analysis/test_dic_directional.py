"""Directional (1-D) DIC and texture-picked points: edges and stripes, where a 2-D solve is ill-posed.

Ground truth: analytic stripes (an exactly known shift of a pixel-integrated profile), the
virtual lab's bare beam (``sim.speckle.texture: edges``; the renderer's edge motion), and the
real Photron recordings of tests/data/photron (a rigid ball: all its points move alike).
"""
from __future__ import annotations

import types

import numpy as np
import pytest
from scipy import ndimage
from scipy.special import erf

from fullfield.analysis import dic
from fullfield.analysis.dic import STATUS, texture_map, texture_points, track
from fullfield.analysis.errors import ArgumentError
from fullfield.analysis.pipeline.settings import parse_settings
from fullfield.analysis.pipeline.stages import run_dic
from fullfield.analysis.pipeline.outputs import StageOutputs
from fullfield.drivers.formats.photron import open_video
from fullfield.sim.camera_model import SimCameraSettings, expose
from fullfield.sim.frames import FrameRenderer
from fullfield.sim.lab import VirtualLab


def _ramp(u, sigma):
    """The integral of a step blurred by a Gaussian of `sigma` px."""
    z = u / sigma
    return u * 0.5 * (1 + erf(z / np.sqrt(2))) + sigma * np.exp(-z * z / 2) / np.sqrt(2 * np.pi)


def _stripes(dy: float, dx: float, shape=(48, 160), sigma=1.2) -> np.ndarray:
    """Two blurred horizontal edges (rows 15.3 and 32.6) shifted by (dy, dx): pixel-integrated, exact."""
    h, w = shape
    y = np.arange(h, dtype=float)[:, None] + np.zeros((1, w))
    band = sum(sign * (_ramp(y + 0.5 - row - dy, sigma) - _ramp(y - 0.5 - row - dy, sigma))
               for sign, row in ((1, 15.3), (-1, 32.6)))
    return (200.0 + 2500.0 * band).astype(np.float32)


MOTION = 0.8 * np.sin(np.linspace(0, 3 * np.pi, 16))
VIDEO = np.stack([_stripes(m, 0.3 * m) for m in MOTION])
POINTS = np.array([[r, c] for r in (15, 33) for c in range(30, 131, 20)])


def test_along_y_an_edge_moves_as_it_does_and_dx_is_not_tracked():
    res = track(VIDEO, POINTS, (11, 21), direction="y")
    assert np.max(np.abs(res.displacement[:, :, 0] - MOTION)) < 1e-3      # dx motion across the edges: invisible
    assert np.all(np.isnan(res.displacement[:, :, 1]))
    assert np.array_equal(res.along, res.displacement[:, :, 0])
    assert np.all(res.quality.status == 0) and res.valid.all()
    assert np.array_equal(res.quality.direction, np.tile([1.0, 0.0], (len(POINTS), 1)))
    assert np.all(res.quality.leakage < 1e-6)
    assert all(r.startswith("dx not tracked (1-D along y") for r in res.reason)
    # the step is the ZNSSD's exact one: quadratic convergence on edges too, about one step a frame
    assert np.mean(res.quality.iterations[:, 1:]) < 2.5


def test_two_d_refuses_an_edge_with_the_reason_and_auto_tracks_it_along_y():
    both = track(VIDEO, POINTS, (11, 21))
    assert np.all(both.quality.status == STATUS.index("one-directional texture"))
    assert all(r.startswith("one-directional texture: Hessian condition") for r in both.reason)
    auto = track(VIDEO, POINTS, (11, 21), direction="auto")
    assert auto.quality.one_directional.all()
    assert np.array_equal(auto.displacement, track(VIDEO, POINTS, (11, 21), direction="y").displacement,
                          equal_nan=True)
    across = track(VIDEO, POINTS, (11, 21), direction="x")
    assert np.all(across.quality.status == STATUS.index("no texture along the direction"))
    assert all(r.startswith("no texture along x") for r in across.reason)


def test_an_oblique_direction_gives_its_component_in_along_only():
    u = np.array([np.cos(0.1), np.sin(0.1)])
    res = track(VIDEO, POINTS, (11, 21), direction=tuple(2 * u))       # normalised here
    assert np.allclose(res.quality.direction, u)
    assert np.all(np.isnan(res.displacement))
    # a pure edge fixes d . n only (n = y): the 1-D value along u is dy / uy, leakage tan(0.1)
    assert np.max(np.abs(res.along - MOTION[None] / u[0])) < 2e-3
    assert np.allclose(res.quality.leakage, np.tan(0.1), rtol=1e-3)
    per_point = track(VIDEO, POINTS, (11, 21), direction=np.tile([1.0, 0.0], (len(POINTS), 1)))
    assert np.array_equal(per_point.displacement, track(VIDEO, POINTS, (11, 21), direction="y").displacement,
                          equal_nan=True)


def test_along_x_is_along_y_transposed():
    # the axis kernel lays a point along x out as one along y with rows and columns swapped
    # (the same sums, only the current subset's float32 sums run in another order)
    # rows added below so that the transposed points clear the 2-D kernel's wider right border
    video = np.pad(VIDEO, ((0, 0), (0, 16), (0, 0)), mode="edge")
    along_y = track(video, POINTS, (11, 21), direction="y")
    along_x = track(np.ascontiguousarray(video.transpose(0, 2, 1)), POINTS[:, ::-1], (21, 11), direction="x")
    assert np.max(np.abs(along_x.displacement[:, :, 1] - along_y.displacement[:, :, 0])) < 1e-6
    assert np.all(np.isnan(along_x.displacement[:, :, 0]))
    assert np.array_equal(along_x.quality.iterations, along_y.quality.iterations)


@pytest.mark.parametrize("interpolant", ["bspline3", "omoms3", "bspline5", "bspline7"])
def test_every_interpolant_tracks_an_edge_along_y_and_agrees_with_the_inverse_compositional_solve(interpolant):
    # along an axis: the current frame at whole pixels, the reference interpolated; along a
    # vector off the axis by 1e-9 rad: the 2-D kernel's inverse-compositional step on u
    res = track(VIDEO, POINTS, (11, 21), direction="y", interpolant=interpolant)
    assert res.valid.all()
    assert np.max(np.abs(res.displacement[:, :, 0] - MOTION)) < 2e-3
    near_y = track(VIDEO, POINTS, (11, 21), direction=(1.0, 1e-9), interpolant=interpolant)
    assert np.max(np.abs(near_y.along - res.displacement[:, :, 0])) < 2e-3


def test_a_still_frame_is_exactly_still_and_a_subset_leaving_the_frame_is_refused_with_its_reason():
    moves = np.r_[0.0, 0.0, 3.0, 2.4, 6.0, 9.5, 12.0, 2.0]
    video = np.stack([_stripes(m, 0.0) for m in moves])
    pts = np.array([[15, 40], [15, 80], [33, 60]])
    res = track(video, pts, (11, 21), direction="y")
    dy = res.displacement[:, :, 0]
    assert np.all(dy[:, 1] == 0.0)                      # the reference's pixels again: no motion, to the bit
    assert np.max(np.abs(dy[:2] - moves)) < 2e-3        # the top edge stays in the frame
    left = STATUS.index("left the image")
    # the bottom point's subset (rows 28-38) is still in the 48 px frame 9.5 px down (its
    # current pixels, rows 37-47, at 9 px and the reference interpolated), off it 12 px down
    assert abs(dy[2, 5] - 9.5) < 2e-3
    assert res.quality.status[2, 6] == left and np.isnan(dy[2, 6])
    assert "left the image" in res.reason[2]


def test_a_non_finite_pixel_spoils_only_the_subset_that_reads_it():
    # along an axis no frame is prefiltered, so nothing spreads: the subset of point 0 (rows
    # 10-20 moved by about 0.7 px, columns 20-40) holds the pixel, its neighbours within the
    # 2-D kernel's reach do not
    video = VIDEO.copy()
    video[5, 14, 30] = np.nan
    clean = track(VIDEO, POINTS, (11, 21), direction="y")
    for frames in (video, video.astype(">f4")):                # read as they are, and a copy
        res = track(frames, POINTS, (11, 21), direction="y")
        bad = res.quality.status == STATUS.index("non-finite data")
        assert np.array_equal(np.flatnonzero(bad.any(axis=1)), [0]) and np.array_equal(np.flatnonzero(bad[0]), [5])
        assert np.isnan(res.displacement[0, 5, 0]) and "non-finite data x1" in res.reason[0]
        assert np.array_equal(res.displacement[1:], clean.displacement[1:], equal_nan=True)
        # point 0's later frames start from another prediction (the gap restarts it): the same
        # motion within the convergence's error
        later = np.r_[0:5, 6:16]
        assert np.max(np.abs(res.displacement[0, later, 0] - clean.displacement[0, later, 0])) < 1e-4
    assert np.isnan(video[5, 14, 30]) and np.array_equal(video[6:], VIDEO[6:])   # the caller's frames untouched


def test_a_subset_that_moves_onto_a_non_finite_pixel_is_non_finite_not_a_number():
    # a subset that moves 42 px onto a NaN finds it there itself
    moves = 3.0 * np.arange(16)                          # 45 px down by the last frame
    video = np.stack([_stripes(m, 0.0, shape=(160, 160)) for m in moves])
    video[15, 62, 80] = np.nan                           # 42 px below the top subset's edge
    pts = np.array([[15, 30], [15, 80]])
    res = track(video, pts, (11, 21), direction="y")
    non_finite = STATUS.index("non-finite data")
    assert np.array_equal(res.quality.status[:, 15], [0, non_finite]) and np.isnan(res.displacement[1, 15, 0])
    assert res.quality.status[:, :15].max() == 0 and res.quality.status[0].max() == 0
    assert np.max(np.abs(res.displacement[:, :15, 0] - moves[:15])) < 2e-3
    assert abs(res.displacement[0, 15, 0] - 45.0) < 2e-3
    assert "non-finite data x1" in res.reason[1]


def test_an_8_bit_banded_texture_like_issue_18_s_recording_is_tracked_along_y_within_its_noise():
    # horizontal bands (12 blurred edges between random grey levels) in a 40 px high frame,
    # 8-bit with 1 grey level of noise: what the issue's recording is described as
    rng = np.random.default_rng(5)
    edges, levels = np.sort(rng.uniform(-5, 45, 12)), rng.uniform(40, 220, 13)
    motion = 0.4 * np.sin(np.linspace(0, 2 * np.pi, 20))
    y = np.arange(40, dtype=float)[:, None] + np.zeros((1, 200))
    frames = np.stack([levels[0] + sum((b - a) * (_ramp(y + 0.5 - e - m, 1.0) - _ramp(y - 0.5 - e - m, 1.0))
                                       for e, a, b in zip(edges, levels[:-1], levels[1:])) for m in motion])
    video = np.clip(np.round(frames + rng.normal(0.0, 1.0, frames.shape)), 0, 255).astype(np.uint8)
    pts = np.array([[20, c] for c in range(15, 181, 10)])
    res = track(video, pts, 11, direction="auto")
    assert res.quality.one_directional.all() and res.valid.all()
    assert np.all(res.quality.hessian_cond > 10)
    error = res.displacement[:, 1:, 0] - motion[1:]
    # both frames' noise (1 grey level and the rounding's) through the ZNSSD's noise gain
    # (measured 0.95 x)
    predicted = np.sqrt(2.0 * (1.0 + 1.0 / 12.0)) * np.median(res.quality.noise_gain)
    assert np.sqrt(np.mean(error ** 2)) < 1.3 * predicted
    assert np.abs(np.mean(error)) < 0.2 * predicted                       # no bias
    assert np.mean(track(video, pts, 11).valid) < 0.2                     # 2-D: refused or lost
    # the 8-bit frames are read as they are (no float copy), to the same bits
    as_float = track(video.astype(np.float32), pts, 11, direction="auto")
    assert np.array_equal(as_float.displacement, res.displacement, equal_nan=True)
    swapped = track(video.astype(">u2"), pts, 11, direction="auto")         # a big-endian file's words too
    assert np.array_equal(swapped.displacement, res.displacement, equal_nan=True)


@pytest.mark.parametrize("bad, words", [("z", "must be None, 'auto', 'y', 'x'"), ((0.0, 0.0), "non-zero"),
                                        ((1.0, 2.0, 3.0), "must be (uy, ux)"), ((np.nan, 1.0), "finite")])
def test_a_bad_direction_is_refused_before_any_frame(bad, words):
    with pytest.raises(ArgumentError, match=words.replace("(", r"\(").replace(")", r"\)")):
        track(VIDEO, POINTS, (11, 21), direction=bad)


def test_auto_changes_nothing_on_a_speckle_where_every_subset_is_2d(rng):
    from fullfield.sim.speckle import make_pattern, render
    pattern = make_pattern(60, 200, rng=rng)
    video = np.stack([render(pattern, (60, 200), shift=(0.2 * k, -0.1 * k)) for k in range(6)]).astype(np.float32)
    pts = dic.grid_points((22, 30, 16, 140), 8, 21, (60, 200))
    plain, auto = track(video, pts, 21), track(video, pts, 21, direction="auto")
    assert not auto.quality.one_directional.any() and auto.along is None
    assert np.array_equal(plain.displacement, auto.displacement) and plain.reason == auto.reason


@pytest.mark.parametrize("options, words", [({"direction": None, "edges_only": True}, "edges_only needs direction"),
                                             ({"direction": (1.0, 1.0), "edges_only": True}, "edges_only needs"),
                                             ({"auto_cond": 0.5}, "auto_cond must be"),
                                             ({"criterion": "zssd"}, "did you mean 'znssd'")])
def test_texture_points_refuses_what_auto_cannot_do(options, words):
    with pytest.raises(ArgumentError, match=words):
        texture_points(VIDEO[0], (10, 20, 30, 100), (11, 21), step=10, **options)


def _dark_disc(centre=(100.0, 110.0), radius=60.0, shape=(200, 220), level=600.0):
    """A dark disc (grey `level`) on a background brighter than a 12-bit camera's full scale (clipped at 4095)."""
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]]
    cover = np.zeros(shape)
    for dy in np.arange(-0.375, 0.5, 0.25):         # 4 x 4 samples per pixel
        for dx in np.arange(-0.375, 0.5, 0.25):
            cover += (yy + dy - centre[0]) ** 2 + (xx + dx - centre[1]) ** 2 <= radius ** 2
    image = 5200.0 - (5200.0 - level) * ndimage.gaussian_filter(cover / 16.0, 1.5)
    return np.minimum(np.round(image), 4095.0)


def test_edges_only_keeps_an_edge_in_the_subset_s_core_not_a_sliver_beside_saturated_rows():
    # below a dark disc on a saturated background the outline is oblique except near its
    # lowest point; further out, a subset set below the outline sees it in its top row only,
    # its core all at full scale: the interpolant's tails there look like a level edge
    subset = (11, 21)
    image = _dark_disc()
    picks = texture_points(image, (140, 60, 40, 100), subset, step=3, per_column=2, edges_only=True).points
    assert len(picks) >= 3
    full, core = texture_map(image, subset), texture_map(image, (5, 21))
    for r, c in picks:
        assert core.along("y")[r, c] >= 0.5 * full.along("y")[r, c]
        assert np.mean(image[r - 5:r + 6, c - 10:c + 11] >= 4095) < 0.5
    # each pick follows the disc's known motion (slivers below the outline erred 0.08 px)
    shifts = 0.37 * np.arange(9)
    frames = np.stack([_dark_disc(centre=(100.0 + d, 110.0)) for d in shifts]).astype(np.float32)
    dy = track(frames, picks, subset, direction="auto").displacement[:, :, 0]
    assert np.sqrt(np.mean((dy - shifts) ** 2, axis=1)).max() < 0.03


def test_a_disc_that_brightens_as_it_falls_past_a_clipped_background_is_followed_not_its_light():
    # the real ball's case: its grey level rises 12 % while it falls, the background stays
    # clipped. A criterion that is not zero-normalised (SSD) reads the light as motion: on these
    # picks pyIDI's SSD erred 0.018-0.025 px more when the disc brightened; the zero-normalised one
    # absorbs the change of offset and scale, all but its uneven share across the clipped edge
    subset = (11, 21)
    image = _dark_disc()
    picks = np.vstack([texture_points(image, region, subset, step=3, per_column=2, edges_only=True).points
                       for region in ((140, 60, 40, 100), (20, 60, 40, 100))])
    # the disc's top and bottom, each outline through its subset's centre row (there the
    # ZNSSD's gain loses nothing to the edge's correlation with the subset's deviations)
    assert set(picks[:, 0]) == {40, 160}
    shifts = 0.37 * np.arange(9)
    errors = {}
    for brightening in (0.0, 0.12):
        frames = np.stack([_dark_disc(centre=(100.0 + d, 110.0), level=600.0 * (1 + brightening * k / 8))
                           for k, d in enumerate(shifts)]).astype(np.float32)
        dy = track(frames, picks, subset, direction="auto").displacement[:, :, 0]
        errors[brightening] = np.sqrt(np.mean((dy - shifts) ** 2, axis=1))
    assert errors[0.12].max() < 0.03
    assert (errors[0.12] - errors[0.0]).max() < 0.008


def test_the_texture_map_s_hessian_is_the_tracker_s():
    # the plain SSD's noise gain is the Hessian's; the ZNSSD's is higher on these single edges
    # (a share of each edge's gradient goes into the subset's offset)
    tex = texture_map(VIDEO[0], (11, 21))
    h_y = tex.along("y")[POINTS[:, 0], POINTS[:, 1]]
    ssd = track(VIDEO, POINTS, (11, 21), direction="y", criterion="ssd")
    assert np.allclose(1.0 / np.sqrt(h_y), ssd.quality.noise_gain, rtol=1e-9)
    znssd = track(VIDEO, POINTS, (11, 21), direction="y")
    assert np.all(znssd.quality.noise_gain > 1.2 / np.sqrt(h_y))
    # and the map's noise figures are the tracker's, for both criteria, 1-D and 2-D
    for criterion, res in (("ssd", ssd), ("znssd", znssd)):
        strength = tex.noise_strength("y", criterion)[POINTS[:, 0], POINTS[:, 1]]
        assert np.allclose(1.0 / np.sqrt(strength), res.quality.noise_gain, rtol=1e-6)
    from fullfield.sim.speckle import make_pattern, render
    speckle = render(make_pattern(60, 120, rng=np.random.default_rng(3)), (60, 120))
    pts = dic.grid_points((20, 30, 20, 60), 10, 21, (60, 120))
    tex = texture_map(speckle, 21)
    for criterion in ("ssd", "znssd"):
        gain = track(speckle[None], pts, 21, criterion=criterion).quality.noise_gain
        assert np.allclose(1.0 / np.sqrt(tex.noise_strength(None, criterion)[pts[:, 0], pts[:, 1]]), gain, rtol=1e-6)


def _edge_beam(frames_at, bits=12, **camera):
    lab = VirtualLab({"speckle": {"texture": "edges"}})
    lab.arm("camera")
    lab.fire(5.0)
    r = FrameRenderer(lab, SimCameraSettings(duration=0.04, bits=bits, **camera), threads=1)
    q = r.modal_coordinates()
    rng = np.random.default_rng(11)
    images = [r.image(q[:, k]) * r.illumination()[k] for k in frames_at]
    frames = np.stack([expose(im, rng.standard_normal(r.shape), r.settings, np.empty(r.shape, np.uint16))
                       for im in images])
    truth = np.stack([r.column_shift(q[:, k], "top") for k in frames_at], axis=1)
    return r, frames, truth - truth[:, :1]


FRAMES_AT = np.r_[0, 85, 100, 115, 130, 170, 250]


def test_on_the_bare_beam_texture_points_sit_on_the_edges_and_track_its_motion_within_the_noise():
    r, frames, truth = _edge_beam(FRAMES_AT)
    face = dic.find_face(frames[0])
    subset = (11, 31)
    region = (int(face.top) - 8, int(face.left) + 22, int(face.bottom - face.top) + 16, 400)
    choice = texture_points(frames[0], region, subset, step=8, per_column=3)
    top, bottom = r.edge_rows(np.zeros(r.lab.modes.n_modes))
    rows = choice.points[:, 0]
    near = np.minimum(np.abs(rows - top[choice.points[:, 1]]), np.abs(rows - bottom[choice.points[:, 1]]))
    assert np.all(near <= 1.0)                                  # on an edge, not inside the bare face
    assert np.all(np.bincount(np.searchsorted(choice.stations, choice.points[:, 1])) == 2)  # one per edge
    res = track(frames, choice.points, subset, direction="auto")
    assert res.quality.one_directional.all() and res.valid.all()
    error = res.displacement[:, :, 0] - truth[choice.points[:, 1]]
    # the noise the tracker predicts: its noise gain times the camera's noise at the lit face
    s = r.settings
    sigma_dn = np.sqrt(0.85 * s.full_well + s.read_noise ** 2) * s.dn_per_electron
    predicted = np.median(res.quality.noise_gain) * sigma_dn
    assert np.sqrt(np.mean(error[:, 1:] ** 2)) < 1.5 * predicted
    assert np.sqrt(np.mean(truth ** 2)) > 100 * predicted          # a real motion
    two_d = track(frames, choice.points, subset)
    assert np.mean(two_d.valid) < 0.2
    assert any(r.startswith("one-directional texture") for r in two_d.reason)


def test_flicker_drift_and_an_8_bit_camera_are_absorbed_by_the_znssd():
    r, steady, truth = _edge_beam(FRAMES_AT, bits=8)
    _, lit, _ = _edge_beam(FRAMES_AT, bits=8, flicker=0.04, flicker_hz=100.0, illumination_drift=-1.0)
    pts = np.array([[21, c] for c in range(200, 800, 40)])
    a, b = track(steady, pts, (11, 31), direction="y"), track(lit, pts, (11, 31), direction="y")
    assert b.valid.all()
    scale = np.sqrt(np.mean((a.displacement[:, :, 0] - truth[pts[:, 1]]) ** 2))
    assert np.sqrt(np.mean((b.displacement[:, :, 0] - truth[pts[:, 1]]) ** 2)) < 1.5 * scale


def test_the_dic_stage_on_a_bare_beam_picks_edge_points_and_gets_the_deflection():
    r, frames, _ = _edge_beam(FRAMES_AT)
    video = types.SimpleNamespace(frames=frames, mm_per_px=r.settings.mm_per_px, fps=r.settings.fps, trigger_frame=0)
    out = run_dic(types.SimpleNamespace(video=video), parse_settings(overrides=["dic.step=16"]), StageOutputs(), None)
    assert out.point_layout == "texture"
    # along y on the long edges; 2-D where an end or a notch's wall adds vertical edges
    assert np.mean(np.isfinite(out.point_direction[:, 0])) > 0.8
    truth = r.lab.displacement(out.positions_m, r.times[FRAMES_AT])
    error = out.displacement_m - (truth - truth[:, :1])
    assert np.sqrt(np.mean(error ** 2)) < 0.01 * np.sqrt(np.mean(truth ** 2))
    # dic.criterion reaches the tracker: the plain SSD's own numbers, as close to the truth
    ssd = run_dic(types.SimpleNamespace(video=video), parse_settings(overrides=["dic.step=16", "dic.criterion=ssd"]),
                  StageOutputs(), None)
    assert not np.array_equal(ssd.displacement_m, out.displacement_m)
    assert np.sqrt(np.mean((ssd.displacement_m - (truth - truth[:, :1])) ** 2)) < 0.01 * np.sqrt(np.mean(truth ** 2))
    with pytest.raises(Exception, match="DIC lost"):
        run_dic(types.SimpleNamespace(video=video), parse_settings(overrides=["dic.step=16", "dic.points=grid"]),
                StageOutputs(), None)


def test_on_the_real_photron_ball_its_outline_is_tracked_along_y_and_auto_tracks_the_real_beam(photron_dir):
    ball = np.asarray(open_video(photron_dir / "ball_12bit.cihx").frames[:], dtype=np.float32)
    subset = (11, 21)
    # the ball's outline where it is near level, at its top and its bottom (rows 46 and 173 in
    # the first frame); not the subsets below its bottom whose rows are nearly all clipped at
    # 4095 but for a sliver of the outline (rows 177-178, 81-97 % saturated)
    edges = texture_points(ball[0], (44, 120, 136, 110), subset, step=3, per_column=2, edges_only=True).points
    assert len(edges) >= 8 and set(np.unique(edges[:, 0])) == {46, 173}
    auto = track(ball, edges, subset, direction="auto")
    assert auto.quality.one_directional.all() and auto.valid.all()
    assert np.array_equal(auto.displacement, track(ball, edges, subset, direction="y").displacement, equal_nan=True)
    dy = auto.displacement[:, :, 0]
    assert np.mean(dy[:, -1]) > 30                                 # the ball falls some 37 px
    top = edges[:, 0] == 46
    assert np.median(np.std(dy[top], axis=0)) < 0.02               # the top of a rigid ball moves as one
    # any texture: never a subset that auto would solve in 2-D on an ill-posed texture (the
    # steep parts of the outline, whose 2-D solves scatter 0.35 px)
    choice = texture_points(ball[0], (40, 120, 140, 110), subset, step=3, per_column=2)
    picked = track(ball[:2], choice.points, subset, direction="auto").quality
    assert np.all((picked.hessian_cond <= 10) | picked.one_directional)
    beam = np.asarray(open_video(photron_dir / "beam.cihx").frames[:], dtype=np.float32)
    face = dic.find_face(beam[0])
    # a column across the real beam's face and both edges: speckle in 2-D, the edges along y
    rows = np.arange(int(face.top), int(face.bottom) + 2, 2)
    pts = np.array([[r, c] for r in rows for c in range(100, 900, 50)])
    auto, plain = track(beam, pts, (7, 21), direction="auto"), track(beam, pts, (7, 21))
    two_d = ~auto.quality.one_directional
    assert np.mean(np.isfinite(auto.displacement[:, :, 0]).all(axis=1)) >= 0.95
    assert np.array_equal(auto.displacement[two_d], plain.displacement[two_d], equal_nan=True)


def test_motion_blur_over_the_exposure_is_measured_as_the_exposure_s_mean_motion():
    lab = VirtualLab({"speckle": {"texture": "edges"}})
    lab.arm("camera")
    lab.fire(5.0)
    s = SimCameraSettings(duration=0.04, exposure=1 / 8000, exposure_samples=16)
    r = FrameRenderer(lab, s, threads=1)
    at = np.r_[0, 88, 95, 102, 110]
    frames = np.stack([r.frame_at(int(k)) for k in at]) * 4000.0
    pts = np.array([[21, c] for c in range(150, 900, 50)])
    res = track(frames, pts, (11, 31), direction="y")
    offsets = r.exposure_offsets()
    q_mean = np.stack([lab.modal_coordinates(r.times[k] + offsets).mean(axis=1) for k in at], axis=1)
    blurred = np.stack([r.column_shift(q_mean[:, j], "top") for j in range(len(at))], axis=1)[pts[:, 1]]
    instant = np.stack([r.column_shift(r.modal_coordinates()[:, k], "top") for k in at], axis=1)[pts[:, 1]]
    dy = res.displacement[:, :, 0]
    err_mean = np.abs(dy - (blurred - blurred[:, :1])).max()
    err_instant = np.abs(dy - (instant - instant[:, :1])).max()
    # a window centred on the frame: the mean differs from the instant by the acceleration only
    assert err_mean < 1e-3 and err_instant > 3 * err_mean
