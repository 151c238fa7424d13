"""The stages of ``analyze``: each turns records and earlier outputs into its outputs.

Every stage is ``run_<name>(inputs, settings, done, progress) -> <Name>Output`` where
``done`` (`analysis.pipeline.outputs.StageOutputs`) holds the earlier stages' outputs (as
`analysis.pipeline.run` passes them) and the returned frozen dataclass
(`analysis.pipeline.outputs`) holds only arrays, scalars, text and nested outputs, so that it
can be cached in ``results.h5`` and read back unchanged.

Conventions at the stage boundaries: positions along the beam in m from its
left end as the camera sees it; deflections in m, positive up (image rows grow
downwards, so ``w = -dy * mm_per_px / 1000``); frequencies in Hz.
"""
from __future__ import annotations

import dataclasses

from collections.abc import Callable
from typing import Any, cast

import numpy as np
from scipy.optimize import linear_sum_assignment

from fullfield.analysis import dic, modal
from fullfield.analysis.dic.subsets import subset_shape
from fullfield.analysis.errors import AnalysisError
from fullfield.analysis.fe import beam_from_spec
from fullfield.analysis.updating import MeasuredModes, mac, update
from fullfield.analysis.pipeline.column_records import ColumnRecords
from fullfield.analysis.pipeline.inputs import Inputs
from fullfield.analysis.pipeline.outputs import (DicOutput, EmaOutput, FrfOutput, RouteUpdate, StageOutputs,
                                                 UpdateOutput, needed)
from fullfield.analysis.pipeline.settings import AnalysisSettings
from fullfield.analysis.pipeline.summary import END_MARGIN
from fullfield.drivers.storage.disk_array import row_blocks
from fullfield.analysis.updating.anomalies import anomaly_support
from fullfield.analysis.updating.severity import anomaly_figures, relative_stiffness
from fullfield.analysis.updating.uncertainty import resolution_length
from fullfield.drivers.errors import FormatError
from fullfield.drivers.limits import check_fits_memory

__all__ = ["RIGID_MAC", "paired_modes", "run_dic", "run_ema", "run_frf", "run_update"]

Progress = Callable[[str, int, int], None] | None
#: Measured modes whose shape is this close (MAC) to a rigid-body motion are suspension modes.
RIGID_MAC = 0.9


def run_dic(inputs: Inputs, settings: AnalysisSettings, done: StageOutputs, progress: Progress) -> DicOutput:
    """Track a grid of subsets on the beam's face; average each column; convert to m.

    The face and its tilt t (rad, positive: right end higher) come from
    `analysis.dic.find_face` on the reference frame. With ``dic.roi: auto`` the
    subset centres follow the face's axis line (`analysis.dic.face_grid`). A
    deflection w (up, along the beam's normal) and an axial motion u (along the
    beam, +x to the right end) move the image by ``(-w cos t - u sin t,
    -w sin t + u cos t) / scale`` px in (row, col), so from DIC's (dy, dx)
    ``w = -(dy cos t + dx sin t) * scale`` and ``u = (dx cos t - dy sin t) * scale``
    (``w = -dy * scale``, ``u = dx * scale`` when level). A point at (row, col)
    lies ``x = ((col - left) cos t - (row - axis_row(left)) sin t) * scale``
    along the beam from its left end (the left end's point on the axis at
    column ``left``), ``(col - left) / cos t * scale`` on the axis; a column's
    location is that of its points' mean row.

    Records longer than ``dic.memory_mb`` (16 B per location and frame) are written to
    ``inputs.scratch`` as the tracking goes, and ``displacement_m`` / ``horizontal_m`` are then
    `drivers.storage.disk_array.DiskArray` records read back by blocks; the values are the same.

    Parameters
    ----------
    inputs : Inputs
        The records analysed (`analysis.pipeline.inputs.Inputs`): its video (frames,
        ``mm_per_px``, ``fps``, ``trigger_frame``) and its ``scratch`` folder (None, or absent:
        every record in memory).
    settings : AnalysisSettings
        Every stage's settings; this stage reads ``settings.dic``.
    done : StageOutputs
        Outputs of the stages before (as `analysis.pipeline.run` passes them); not used (DIC
        is the first stage).
    progress : callable or None
        ``progress(stage, done, total)``, called with stage ``"dic"`` after each chunk, in
        subset-frames (points tracked x frames); None: no reports.

    Returns
    -------
    DicOutput
        The tracked columns' positions and motion (m), the subsets and their quality.
    """
    s = settings.dic
    video = inputs.video
    if video.mm_per_px is None:
        raise AnalysisError("the video has no image scale (mm/px): set it in the session, or analyze the video "
                            "offline with --scale or --scale-from-length")
    reference = np.asarray(video.frames[s.reference], dtype=float)
    face = dic.find_face(reference)
    left = face.left if s.beam_left_px == "auto" else float(s.beam_left_px)
    if s.subset == "auto":
        subset: int | tuple[int, int] = (dic.subset_height_inside(face, s.edge_margin, s.subset_width),
                                         s.subset_width)
    elif isinstance(s.subset, int):
        subset = int(s.subset)
    else:
        # [height, width] as the settings give it; `dic.subset_shape` refuses any other length
        subset = cast("tuple[int, int]", tuple(int(v) for v in s.subset))
    if s.roi == "auto":
        # Subset centres whose pixels and taps stay inside the face (as far as the face allows).
        points, roi = dic.face_grid(face, subset, s.edge_margin, s.rows, s.step)
    else:
        roi = [int(v) for v in s.roi]
        points = dic.grid_points(roi, (max(1, roi[2] // max(s.rows, 1)), s.step), subset, reference.shape)
    layout = "grid"
    if s.points == "texture" or (s.points == "auto" and _untextured(reference, points, subset)):
        points, roi = _texture_points(reference, face, subset, s)
        layout = "texture"
    n_frames = video.frames.shape[0]
    n_points = len(points)
    # In subset-frames (points x frames): the unit DIC throughput is quoted in.
    report = (lambda d, t: progress("dic", d * n_points, t * n_points)) if progress else None
    options = dic.TrackOptions(tol=s.tolerance, max_iter=s.max_iterations, chunk_frames=s.chunk_frames,
                               direction=s.direction, criterion=s.criterion)
    motion = _beam_motion(face.tilt, video.mm_per_px)
    scratch = getattr(inputs, "scratch", None)
    n_cols = len(np.unique(points[:, 1]))
    records = None
    if s.scheduler is None:
        # Each column's sums only, chunk by chunk: not every point's record (`analysis.dic.columns`);
        # a record longer than dic.memory_mb goes to the scratch folder as it comes (flat memory).
        if scratch is not None and 16 * n_cols * n_frames > s.memory_mb * 2 ** 20:
            records = ColumnRecords(scratch, n_cols, n_frames, motion)
        try:
            result = dic.track_columns(video.frames, points, subset, s.reference, options, progress=report,
                                       sink=records)
        except BaseException:
            if records is not None:
                records.discard()
            raise
    else:
        result = dic.columns_of(dic.track(video.frames, points, subset, s.reference, options, progress=report,
                                          scheduler=s.scheduler))
    columns = result.columns
    if face.tilt == 0.0:
        positions = (columns - left) * video.mm_per_px / 1000.0
    else:
        # Each column at its points' mean row, along the tilted axis (see above).
        ct, st = np.cos(face.tilt), np.sin(face.tilt)
        along_px = (columns - left) * ct - (result.mean_row - float(face.axis_row(left))) * st
        positions = along_px * video.mm_per_px / 1000.0
    if records is None:
        deflection, axial = motion(result.displacement)
        keep = np.all(np.isfinite(deflection), axis=1)
    else:
        keep = records.finite
    if keep.sum() < max(10, 0.5 * keep.size):
        if records is not None:
            records.discard()
        raise AnalysisError(f"DIC lost {int((~keep).sum())} of {keep.size} locations; check the video's "
                            f"focus and light, or the region of interest (dic.roi)")
    if records is None:
        deflection, axial = deflection[keep], axial[keep]
    else:
        deflection, axial = records.finish(keep)
    time = (np.arange(n_frames) - video.trigger_frame) / video.fps
    return DicOutput(
        points=result.points,
        subset=np.atleast_1d(subset),
        roi=np.asarray(roi),
        face=np.asarray([face.top, face.bottom, face.left, face.right]),
        tilt_deg=float(face.tilt_deg),
        left_edge_px=left,
        first_frame=np.asarray(video.frames[s.reference]),
        positions_m=positions[keep],
        displacement_m=deflection,
        horizontal_m=axial,
        lost_locations_m=positions[~keep],
        time_s=time,
        fps=float(video.fps),
        trigger_frame=int(video.trigger_frame),
        zncc_min=result.zncc_min,
        noise_gain=result.noise_gain,
        n_invalid_points=int((~result.valid).sum()),
        point_direction=result.direction,
        point_layout=layout,
    )


def _beam_motion(tilt: float, mm_per_px: float):
    """``motion(means_px) -> (deflection, axial)`` m of column means (n_cols, m, 2) ``(dy, dx)`` px.

    See `run_dic` for the formulas; the same for any block of frames.
    """
    def motion(means_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        metres = dic.to_metres(means_px, mm_per_px)
        if tilt == 0.0:
            return -metres[:, :, 0], metres[:, :, 1]
        ct, st = np.cos(tilt), np.sin(tilt)
        # Where only subsets tracked along y saw a column (no dx): across an edge along the
        # axis, the y motion s is (d . normal) / cos t, which this gives exactly with dx = 0.
        dx = np.where(np.isfinite(metres[:, :, 1]), metres[:, :, 1], 0.0)
        return -(metres[:, :, 0] * ct + dx * st), metres[:, :, 1] * ct - metres[:, :, 0] * st
    return motion


#: A grid whose subsets mostly have less contrast than this is not on a speckle pattern or a
#: surface texture (noise alone gives about 0.01); ``dic.points: auto`` then picks by texture.
GRID_CONTRAST = 0.05


def _untextured(reference: np.ndarray, points: np.ndarray, subset) -> bool:
    """Most of the grid's subsets have too little contrast to track (`GRID_CONTRAST`)."""
    contrast = dic.texture_map(reference, subset).contrast[points[:, 0], points[:, 1]]
    return bool(np.mean(contrast >= GRID_CONTRAST) < 0.5)


def _texture_points(reference: np.ndarray, face: Any, subset, s: Any) -> tuple[np.ndarray, list[int]]:
    """`analysis.dic.texture_points` over the face and its edges: ``s.rows`` per station, ``s.step`` apart."""
    half_h, half_w = (side // 2 for side in subset_shape(subset))
    if s.roi == "auto":
        margin = s.edge_margin
        # subsets straddling the edges too: their centres up to a subset's half height outside
        rows = np.concatenate([face.top_row(np.array([face.left, face.right])),
                               face.bottom_row(np.array([face.left, face.right]))])
        row0 = int(np.floor(rows.min())) - half_h
        row1 = int(np.ceil(rows.max())) + half_h
        col0 = int(np.ceil(face.left)) + half_w + margin
        col1 = int(np.floor(face.right)) - half_w - margin
        roi = [max(row0, 0), max(col0, 0), max(row1 - row0 + 1, 1), max(col1 - col0 + 1, 1)]
    else:
        roi = [int(v) for v in s.roi]
    wanted = None if s.direction is None else "y"
    choice = dic.texture_points(reference, roi, subset, step=s.step, per_column=s.rows, direction=wanted,
                                criterion=s.criterion)
    if len(choice.points) == 0:
        raise AnalysisError(f"DIC found no subset with texture to track in {roi} (row0, col0, height, width) px; "
                            f"check the video's focus and light, or give dic.roi")
    return choice.points, roi


def run_frf(inputs: Inputs, settings: AnalysisSettings, done: StageOutputs, progress: Progress) -> FrfOutput:
    """Accelerometer accelerances and camera receptances on the same lines of the band.

    Parameters
    ----------
    inputs : Inputs
        The records analysed (`analysis.pipeline.inputs.Inputs`): its DAQ record (force and
        accelerometer channels) and any roving hits.
    settings : AnalysisSettings
        Every stage's settings; this stage reads ``settings.frf``.
    done : StageOutputs
        Outputs of the stages before (as `analysis.pipeline.run` passes them); reads
        ``done.dic``.
    progress : callable or None
        ``progress(stage, done, total)`` callback; this stage does not call it.

    Returns
    -------
    FrfOutput
        The camera receptances and accelerometer accelerances on the same frequency lines.
    """
    s = settings.frf
    daq = inputs.daq
    force_rows = daq.of_kind("force")
    if s.force_channel != "auto":
        force_rows = [i for i, c in enumerate(daq.channels) if c.name == s.force_channel]
    if not force_rows:
        names = ", ".join(c.name for c in daq.channels)
        raise AnalysisError(f"no force channel{'' if s.force_channel == 'auto' else f' named {s.force_channel!r}'}"
                            f" in the DAQ record (channels: {names}); set frf.force_channel")
    acc_rows = daq.of_kind("acceleration")
    if not acc_rows:
        raise AnalysisError("the DAQ record has no acceleration channel: the poles come from the accelerometers")
    force = daq.data[force_rows[0]]
    d = needed(done.dic, "dic")
    band, band_reason = _frf_band(force, daq, d, s)
    cam = _by_blocks(d.displacement_m, lambda rows: modal.h1(
        force, rows, daq.sample_rate, response_rate=d.fps, trigger_index=daq.trigger_index,
        response_trigger_index=d.trigger_frame, band=band, force_window=_force_window(s), exp_decay=_decay(s),
        kind="receptance"))
    acc = modal.h1(force, daq.data[acc_rows], daq.sample_rate, trigger_index=daq.trigger_index, band=band,
                 start=cam.start, duration=cam.duration, force_window=_force_window(s), exp_decay=_decay(s),
                 kind="accelerance")
    positions = [daq.channels[i].position for i in acc_rows]
    if any(p is None for p in positions):
        raise AnalysisError("every accelerometer channel needs its position along the beam (ChannelInfo.position)")
    roving: dict[str, Any] = {}
    if inputs.roving_hits is not None:
        roving = _roving_frfs(inputs, s, band, cam.duration)
        if not np.allclose(roving["roving_freq"], cam.freq):
            raise AnalysisError("the roving test's frequency lines differ from the camera test's: record both "
                                "with the same DAQ duration and sample rate")
    return FrfOutput(
        freq=cam.freq,
        cam_frf=cam.frf,
        acc_frf=acc.frf,
        acc_names=",".join(daq.channels[i].name for i in acc_rows),
        acc_positions=np.asarray(positions, float),
        force_position=float(daq.channels[force_rows[0]].position or np.nan),
        window_decay=float(cam.window_decay),
        duration_s=float(cam.duration),
        start_s=float(cam.start),
        band_hz=np.asarray(band, float),
        band_reason=band_reason,
        **roving,
    )


def _frf_band(force: np.ndarray, daq: Any, d: DicOutput, s: Any) -> tuple[tuple[float, float], str]:
    """The FRFs' band ``(low, high)`` Hz and why: ``frf.band_hz`` as set, or the band the record resolves.

    With ``"auto"``, `analysis.modal.usable_band` of the force over the window the FRFs are
    estimated on (the longest the DAQ and the video share, `analysis.modal.common_window`, as
    `analysis.modal.h1` takes it by default), with the FRFs' force and exponential windows.
    """
    if s.band_hz != "auto":
        return (float(s.band_hz[0]), float(s.band_hz[1])), "frf.band_hz as set"
    n_frames = int(np.asarray(d.time_s).size)
    start, duration = modal.common_window([(daq.sample_rate, int(np.shape(force)[-1]), daq.trigger_index),
                                           (d.fps, n_frames, d.trigger_frame)])
    found = modal.usable_band(np.asarray(force), daq.sample_rate, response_rate=d.fps,
                              trigger_index=daq.trigger_index, start=start, duration=duration,
                              force_window=_force_window(s), exp_decay=_decay(s))
    return (found.low_hz, found.high_hz), found.reason


def _by_blocks(records: Any, estimate: Callable[[np.ndarray], Any]) -> Any:
    """`estimate` of a (rows, samples) record a block of rows at a time, the blocks' FRFs joined.

    A `drivers.storage.disk_array.DiskArray` is read a block at a time (its rows' FRFs are
    independent), an array in one go.
    """
    parts = [estimate(block) for _, block in row_blocks(records)]
    if len(parts) == 1:
        return parts[0]
    coherence = None if parts[0].coherence is None else np.concatenate([p.coherence for p in parts])
    return dataclasses.replace(parts[0], frf=np.concatenate([p.frf for p in parts]), coherence=coherence)


def _roving_frfs(inputs: Inputs, s: Any, band: tuple[float, float], duration: float) -> dict[str, Any]:
    """`FrfOutput`'s ``roving_*``: FRFs from each roving hit's force to the first hit's accelerometer."""
    hits = inputs.roving_hits or []
    first = hits[0]
    acc_rows = first.of_kind("acceleration")
    force_rows = first.of_kind("force")
    if not acc_rows or not force_rows:
        raise AnalysisError("the roving test needs a force and an acceleration channel in every hit")
    # The accelerometer the roving FRFs are read at: the first one (any fixed one will do).
    sensor = first.channels[acc_rows[0]]
    if sensor.position is None:
        raise AnalysisError(f"the roving test's accelerometer {sensor.name!r} needs its position along the beam")
    frfs = []
    for k, hit in enumerate(hits):
        try:
            force, response = hit.channel(first.channels[force_rows[0]].name), hit.channel(sensor.name)
        except FormatError as exc:  # a hit without the first hit's channels
            raise AnalysisError(f"roving hit {k}: {exc}") from exc
        est = modal.h1(force, response[None], hit.sample_rate, trigger_index=hit.trigger_index, band=band,
                     duration=duration, force_window=_force_window(s), exp_decay=_decay(s), kind="accelerance")
        frfs.append(est.frf[0])
    return {"roving_frf": np.asarray(frfs), "roving_freq": est.freq,
            "roving_positions": np.asarray(inputs.roving_positions, float),
            "roving_sensor_position": float(sensor.position)}


def run_ema(inputs: Inputs, settings: AnalysisSettings, done: StageOutputs, progress: Progress) -> EmaOutput:
    """LSCF poles from the accelerometers; LSFD shapes, with those poles, from camera and accelerometers.

    Parameters
    ----------
    inputs : Inputs
        The records analysed (`analysis.pipeline.inputs.Inputs`); not used (everything
        comes from the FRF stage).
    settings : AnalysisSettings
        Every stage's settings; this stage reads ``settings.ema``.
    done : StageOutputs
        Outputs of the stages before (as `analysis.pipeline.run` passes them); reads
        ``done.frf``.
    progress : callable or None
        ``progress(stage, done, total)`` callback; this stage does not call it.

    Returns
    -------
    EmaOutput
        The poles, the camera and accelerometer shapes, and the stabilisation chart.
    """
    s = settings.ema
    f = needed(done.frf, "frf")
    freq = np.asarray(f.freq)
    band = (max(s.min_frequency_hz, float(freq[1])), float(freq[-1]))
    n_lines = int(np.count_nonzero((freq >= band[0]) & (freq <= band[1])))
    # A narrow band holds few lines: cap the order there rather than refuse to look.
    max_order = min(s.max_order, n_lines - 2)
    if max_order < 4:
        raise AnalysisError(f"the band {band[0]:.0f}-{band[1]:.0f} Hz holds only {n_lines} frequency lines: "
                            "widen frf.band_hz or record longer")
    stability = modal.lscf(np.asarray(f.acc_frf), freq, max_order=max_order, band=band, kind="accelerance",
                           window_decay=f.window_decay)
    try:
        poles = modal.select_poles(stability, approx_frequencies=s.approx_frequencies_hz)
    except AnalysisError as exc:
        poles, reason = None, str(exc)
    if poles is None or len(poles) == 0:
        raise AnalysisError(f"no stable poles between {band[0]:.0f} and {band[1]:.0f} Hz in the accelerometer "
                            "FRFs: widen frf.band_hz, raise ema.max_order, or give ema.approx_frequencies_hz"
                            + ("" if poles is not None else f" (pole selection: {reason})"))
    lscf_poles, refinement = poles, "none"
    if s.refine_poles != "none":
        try:
            poles = modal.refine_poles(poles, np.asarray(f.acc_frf), freq, kind="accelerance",
                                       method=s.refine_poles, band=band)
            refinement = s.refine_poles
        except AnalysisError as exc:
            # The LSCF poles stay usable; the reason is kept with the results.
            refinement = f"failed, LSCF poles kept: {exc}"
    fit_band = (max(band[0], s.lsfd_start_fraction * float(np.min(poles.frequencies))), band[1])
    cam = modal.lsfd(np.asarray(f.cam_frf), freq, poles, kind="receptance", residuals=s.residuals,
                     band=fit_band, window_decay=f.window_decay)
    acc = modal.lsfd(np.asarray(f.acc_frf), freq, poles, kind="accelerance", residuals=s.residuals,
                     band=fit_band, window_decay=f.window_decay)
    acc_positions = np.asarray(f.acc_positions)
    driving = np.flatnonzero(np.isclose(acc_positions, f.force_position, atol=1e-3))
    acc_shapes = modal.modal_shapes(acc, driving_point=int(driving[0]) if driving.size else None)
    cam_shapes = modal.modal_shapes(cam)
    roving_shapes = roving_scaling = None
    if f.roving_frf is not None and f.roving_positions is not None and f.roving_sensor_position is not None:
        fit = modal.lsfd(np.asarray(f.roving_frf), freq, poles, kind="accelerance", residuals=s.residuals,
                         band=fit_band, window_decay=f.window_decay)
        hit_at = np.flatnonzero(np.isclose(f.roving_positions, f.roving_sensor_position, atol=1e-3))
        roving = modal.modal_shapes(fit, driving_point=int(hit_at[0]) if hit_at.size else None)
        roving_shapes, roving_scaling = roving.shapes, roving.scaling
    return EmaOutput(
        frequencies_hz=poles.frequencies,
        lsfd_band_hz=np.asarray(fit_band),
        damping_ratio=poles.damping,
        damping_std=poles.damping_std,
        frequency_std_hz=poles.frequency_std,
        lscf_frequencies_hz=lscf_poles.frequencies,
        lscf_damping_ratio=lscf_poles.damping,
        pole_refinement=refinement,
        lambdas=poles.lambdas,
        support=poles.support,
        camera_shapes=cam_shapes.shapes,
        camera_shape_std=cam_shapes.std,
        camera_collinearity=cam_shapes.collinearity,
        camera_fit_rms=cam.residual_rms,
        acc_shapes=acc_shapes.shapes,
        acc_scaling=acc_shapes.scaling,
        stab_freq=stability.frequency,
        stab_order=stability.order,
        stab_stable=np.asarray(stability.stable_shape, bool),
        stab_stable_freq=np.asarray(stability.stable_freq, bool),
        stab_stable_damping=np.asarray(stability.stable_damping, bool),
        stab_physical=np.asarray(stability.physical, bool),
        roving_shapes=roving_shapes,
        roving_scaling=roving_scaling,
    )


def run_update(inputs: Inputs, settings: AnalysisSettings, done: StageOutputs, progress: Progress) -> UpdateOutput:
    """Update the nominal model to the camera's and (separately) the accelerometers' modes.

    Parameters
    ----------
    inputs : Inputs
        The records analysed (`analysis.pipeline.inputs.Inputs`): its nominal structure and
        the video's ``mm_per_px`` (for the subset's length along the beam).
    settings : AnalysisSettings
        Every stage's settings; this stage reads ``settings.updating``.
    done : StageOutputs
        Outputs of the stages before (as `analysis.pipeline.run` passes them); reads
        ``done.dic``, ``done.frf`` and ``done.ema``.
    progress : callable or None
        ``progress(stage, done, total)``, called with stage ``"update"`` after every
        iteration: ``done`` counts the iterations against ``total``, the budget of every
        update run (``max_iterations`` per run, two runs per route with ``refine``); a run
        that stops early jumps to its budget's end. None: no reports.

    Returns
    -------
    UpdateOutput
        The modes used, and each route's updated elements (`RouteUpdate`).
    """
    s = settings.updating
    e, d, f = needed(done.ema, "ema"), needed(done.dic, "dic"), needed(done.frf, "frf")
    n_parameters = ((s.n_elements or inputs.structure.n_elements) * sum(p in ("E", "height") for p in s.parameters)
                    + sum(p == "E_global" for p in s.parameters))
    # The update's normal equations, their factor and the resolution products are dense
    # (parameters x parameters); about eight of them live at once.
    check_fits_memory(8 * 8.0 * n_parameters ** 2, f"the update of {n_parameters} parameters",
                      "lower updating.n_elements (or the model's n_elements)", error=AnalysisError)
    beam = beam_from_spec(inputs.structure, n_elements=s.n_elements, theory=s.theory)
    freqs = np.asarray(e.frequencies_hz)
    cam_x = np.asarray(d.positions_m)
    cam_shapes = np.atleast_2d(e.camera_shapes)
    elastic = _elastic_modes(cam_shapes, cam_x)
    subset = np.atleast_1d(d.subset)
    scale = inputs.video.mm_per_px
    if scale is None:  # the DIC stage refuses such a video; its outputs may come from the cache
        raise AnalysisError("the video has no image scale (mm/px): the subset's length along the beam is unknown")
    window = float(subset[-1]) * scale / 1000.0 if s.model_subset_window else 0.0
    # Rigid motion leaks into the shapes of a beam on soft supports; a model held at its ends has
    # none to leave out, and its shapes compared whole keep a wrong support from pairing.
    rigid_free = s.rigid_free and beam.supports == "free-free"
    n_suspension = freqs.size - elastic.size
    if s.n_modes == "auto":
        probe = MeasuredModes(freqs[elastic], cam_shapes[elastic], cam_x, label="camera", window=window,
                              rigid_free=rigid_free) if elastic.size else None
        use, modes_reason = _auto_modes(beam, probe, elastic, s.mac_threshold, n_suspension)
    else:
        if elastic.size < s.n_modes:
            raise AnalysisError(f"only {elastic.size} elastic modes identified in the band (need updating.n_modes = "
                                f"{s.n_modes}): widen frf.band_hz or lower updating.n_modes")
        use = elastic[: s.n_modes]
        modes_reason = (f"the lowest {s.n_modes} elastic mode{'s' * (s.n_modes != 1)} (updating.n_modes = "
                        f"{s.n_modes}; {_suspension_words(n_suspension)})")
    camera = MeasuredModes(freqs[use], cam_shapes[use], cam_x, label="camera", weighting=s.weighting,
                           eigenvalue_weight=s.eigenvalue_weight, window=window, rigid_free=rigid_free,
                           mode_weights=_noise_mode_weights(e, use) if s.mode_weighting == "noise" else None)
    if s.stop == "discrepancy":
        # The shapes' noise from the LSFD fit (the FRFs' residual carried into the constants);
        # from the shapes' roughness for results cached before it was stored.
        std = (np.atleast_2d(e.camera_shape_std)[use] if e.camera_shape_std is not None
               else camera.estimated_noise())
        camera = dataclasses.replace(camera, noise_std=std)
    sets = {
        "camera": camera,
        "accelerometer": MeasuredModes(freqs[use], np.atleast_2d(e.acc_shapes)[use], np.asarray(f.acc_positions),
                                       label="accelerometer", weighting=s.accelerometer_weighting,
                                       eigenvalue_weight=s.eigenvalue_weight),
    }
    if e.roving_shapes is not None:
        # The paper's accelerometer route: shapes at the roving hammer's hit positions.
        sets["accelerometer"] = MeasuredModes(
            freqs[use], np.atleast_2d(e.roving_shapes)[use], np.asarray(f.roving_positions),
            label="accelerometer", weighting=s.accelerometer_weighting, eigenvalue_weight=s.eigenvalue_weight)
    initial = beam.modes(use.size + 4)
    routes: dict[str, RouteUpdate] = {}
    centres = 0.5 * (beam.node_positions[1:] + beam.node_positions[:-1])
    span = (END_MARGIN * beam.length, (1.0 - END_MARGIN) * beam.length)
    # The nominal section: the heights' median off the free ends, where the modes determine the
    # heights, held at nominal (E h^2 is what the bending modes determine).
    hold = ((centres >= span[0]) & (centres <= span[1])
            if s.nominal_section and {"height", "E_global"} <= set(s.parameters) else None)
    # One tick per iteration against the iteration budget (the cap of every update run); a
    # run that stops early jumps to its budget's end.
    budget = s.max_iterations * (2 if s.refine == "anomalies" else 1)
    ticks = {"done": 0}

    def tick(iteration: int, cost: float) -> None:
        if progress:
            progress("update", ticks["done"] + iteration, budget * len(s.routes))

    for number, route in enumerate(s.routes):
        ticks["done"] = number * budget
        tick(0, np.nan)
        measured = sets[route]
        stop = s.stop if measured.noise_std is not None or s.stop != "discrepancy" else "cost"
        common: dict[str, Any] = dict(parameters=tuple(s.parameters), normalisation=s.normalisation,
                      max_iterations=s.max_iterations, mac_threshold=s.mac_threshold, stop=stop,
                      tolerance=s.tolerance, discrepancy_factor=s.discrepancy_factor, hold_median=hold)
        result = update(beam, measured, regularisation=s.regularisation, prior=s.prior, smoothness=s.smoothness,
                        on_iteration=tick, **common)
        localisation = None
        if s.refine == "anomalies" and "height" in result.parameters:
            # Localise, then quantify: hold the elements outside the located anomalies at their
            # nominal values and update again from the nominal model.
            support = anomaly_support(centres, result.parameters["height"], span=span,
                                      fraction=s.refine_fraction, noise_factor=s.refine_significance,
                                      pad=s.refine_pad_m)
            localisation = (result, support)
            ticks["done"] = number * budget + s.max_iterations
            result = update(beam, measured, regularisation="paper", prior=np.where(support, 0.0, s.refine_hold),
                            on_iteration=tick, **common)
        routes[route] = _route_outputs(beam, result, measured, sets["camera"], initial)
        if localisation is not None:
            first, support = localisation
            routes[route] = dataclasses.replace(
                routes[route], localisation_height=np.asarray(first.parameters["height"], float),
                localisation_iterations=int(first.iterations), localisation_stop_reason=first.stop_reason,
                support=support)
    if progress:
        progress("update", budget * len(s.routes), budget * len(s.routes))
    return UpdateOutput(
        accelerometer_positions=sets["accelerometer"].positions,
        modes_used=use,
        suspension_modes=np.setdiff1d(np.arange(freqs.size), elastic),
        fe_initial_frequencies=initial.frequencies,
        modes_reason=modes_reason,
        **routes,
    )


def paired_modes(beam: Any, measured: MeasuredModes, threshold: float) -> tuple[np.ndarray, list[str]]:
    """The measured modes that pair one to one with a mode of `beam` at a MAC of `threshold` or more.

    ``updating.n_modes: auto``'s rule. The measured shapes are compared as the update compares
    them (`MeasuredModes.compared_shapes` against `MeasuredModes.model_view` of the model's
    deflections: averaged over the set's window, rigid-body lines left out where the set is
    ``rigid_free``) with the model's lowest ``len(measured) + 4`` modes; the one-to-one
    assignment of largest total MAC (the Hungarian algorithm, as `analysis.updating.pair_modes`
    makes it) is formed, and every pair that reaches `threshold` is kept. A measured mode
    left out pairs with no model mode (a spurious pole, a shape that is mostly noise, a second
    pole on one model mode).

    Parameters
    ----------
    beam : Beam
        The nominal model (`analysis.fe.Beam`).
    measured : MeasuredModes
        The measured modes (the camera's elastic ones), their window and ``rigid_free``.
    threshold : float
        Smallest MAC of a pair, in (0, 1] (``updating.mac_threshold``).

    Returns
    -------
    kept : ndarray of int
        Indices into `measured` of the modes that pair, ascending.
    left_out : list of str
        Each mode left out, in words: its frequency and its best MAC.
    """
    modes = beam.modes(len(measured) + 4)
    model = measured.model_view(beam.deflection_at(modes, measured.sample_positions(beam.length)), 1)
    matrix = mac(measured.compared_shapes, model)
    rows, cols = linear_sum_assignment(-matrix)
    kept = np.sort(rows[matrix[rows, cols] >= threshold]).astype(int)
    left_out = [f"{measured.frequencies[r]:.0f} Hz (best MAC {matrix[r].max():.2f})"
                for r in range(len(measured)) if r not in set(kept.tolist())]
    return kept, left_out


def _auto_modes(beam: Any, probe: MeasuredModes | None, elastic: np.ndarray, threshold: float,
                n_suspension: int) -> tuple[np.ndarray, str]:
    """``updating.n_modes: auto``: the elastic modes that `paired_modes` keeps, and why, in words.

    Refused (`AnalysisError`) where the lowest elastic mode pairs with none, or fewer than half of
    them pair: the model is then not the structure measured.
    """
    if probe is None:
        raise AnalysisError(f"no elastic mode identified in the band ({_suspension_words(n_suspension)}): widen "
                            "frf.band_hz or check the accelerometers' FRFs")
    kept, left = paired_modes(beam, probe, threshold)
    if kept.size == 0 or kept[0] != 0 or 2 * kept.size < elastic.size:
        # The lowest mode is the one a record resolves best: where it, or most of the modes, pair with
        # none, the model is not the structure measured, and the modes that happen to pair would
        # update it to something else.
        raise AnalysisError(f"the nominal model does not pair with the measured modes: {kept.size} of "
                            f"{elastic.size} elastic modes pair with a mode of the model at MAC >= {threshold:g}"
                            f"{'' if kept.size and kept[0] == 0 else ', the lowest not'} (pairing with none: "
                            f"{', '.join(left)}): check the model (the structure's supports, its size) or lower "
                            "updating.mac_threshold")
    n = kept.size
    words = f"{n} elastic mode{'s' * (n != 1)} paired by MAC >= {threshold:g} with the nominal model"
    if left:
        words += f"; {len(left)} of {elastic.size} left out, pairing with none: {', '.join(left)}"
    return elastic[kept], f"{words} ({_suspension_words(n_suspension)})"


def _suspension_words(n: int) -> str:
    """How many suspension modes were left out, in words."""
    return "no suspension mode" if n == 0 else f"{n} suspension mode{'s' * (n != 1)} left out"


def _route_outputs(beam: Any, result: Any, measured: MeasuredModes, camera: MeasuredModes,
                   initial: Any) -> RouteUpdate:
    """One route's `RouteUpdate` from its `analysis.updating.update` result."""
    updated = result.beam
    n = len(measured)
    final = updated.modes(initial.frequencies.size)
    fine = np.linspace(0.0, beam.length, 400)
    mac0 = mac(camera.shapes, beam.deflection_at(initial, camera.positions))
    mac1 = mac(camera.shapes, updated.deflection_at(final, camera.positions))
    paired = np.argmax(mac1, axis=1)
    moduli = np.asarray(updated.E, float) * np.ones(beam.n_elements)
    if "E_global" in result.parameters:
        e_global = float(np.asarray(result.parameters["E_global"]).ravel()[0])
        e_global_std: float | None = float(np.asarray(result.std["E_global"]).ravel()[0])
    else:
        e_global, e_global_std = float(np.mean(moduli)), None
    return RouteUpdate(
        element_centres=0.5 * (beam.node_positions[1:] + beam.node_positions[:-1]),
        height=np.asarray(updated.height, float) * np.ones(beam.n_elements),
        E=moduli,
        iterations=int(result.iterations),
        stop_reason=result.stop_reason,
        cost_history=result.history.cost,
        frequencies_updated=final.frequencies,
        frequencies_measured=measured.frequencies,
        mac_matrix_initial=mac0,
        mac_matrix_final=mac1,
        mac_initial=mac0.max(axis=1),
        mac_final=mac1.max(axis=1),
        fe_positions=fine,
        fe_shapes=updated.deflection_at(final, fine)[paired[:n]],
        E_global=e_global,
        E_global_std=e_global_std,
        height_std=np.asarray(result.std["height"]) if "height" in result.std else None,
        E_std=np.asarray(result.std["E"]) if "E" in result.std else None,
        **_severity(beam, result),
    )


def _severity(beam: Any, result: Any) -> dict[str, Any]:
    """`RouteUpdate`'s resolution and anomaly fields from the update's linearised uncertainty.

    The heights' covariance and resolution are the relative parameters' (`result.uncertainty`)
    in metres; the anomaly's figures are read off the relative bending stiffness
    ``(h / h_nominal)^3`` inside the span the modes determine (`END_MARGIN` off each free end).
    Nothing when the heights were not updated or no uncertainty was computed.
    """
    lin = result.uncertainty
    if lin is None or "height" not in result.layout.slices:
        return {}
    rows = result.layout.slices["height"]
    h0 = np.asarray(beam.height, float) * np.ones(beam.n_elements)
    lengths = np.diff(beam.node_positions)
    centres = 0.5 * (beam.node_positions[1:] + beam.node_positions[:-1])
    resolution = resolution_length(lin.resolution[rows, rows], lengths)
    height_cov = h0[:, None] * lin.covariance[rows, rows] * h0[None, :]
    nominal = float(np.median(h0))
    stiffness, stiffness_cov = relative_stiffness(np.asarray(result.parameters["height"], float), height_cov, nominal)
    span = (centres >= END_MARGIN * beam.length) & (centres <= (1.0 - END_MARGIN) * beam.length)
    figures = anomaly_figures(centres, lengths, stiffness, stiffness_cov, span)
    return dict(height_resolution_m=resolution, anomaly_detected=figures.detected,
                anomaly_position_m=figures.position_m, anomaly_position_std_m=figures.position_std_m,
                anomaly_compliance_m=figures.compliance_m, anomaly_compliance_std_m=figures.compliance_std_m,
                span_compliance_m=figures.span_compliance_m, span_compliance_std_m=figures.span_compliance_std_m,
                anomaly_region_m=np.asarray(figures.region_m), anomaly_reason=figures.reason)


def _noise_mode_weights(ema: EmaOutput, use: np.ndarray) -> np.ndarray | None:
    """Each used camera shape's weight factor: its noise variance's reciprocal, the least noisy's 1.

    The noise is the LSFD fit's (``camera_shape_std``, in the unit-max shapes' units), its
    median over the locations; None for results cached before it was stored.
    """
    if ema.camera_shape_std is None:
        return None
    sigma = np.median(np.atleast_2d(ema.camera_shape_std)[use], axis=1)
    if not np.all(np.isfinite(sigma) & (sigma > 0)):
        return None
    return (sigma.min() / sigma) ** 2


def _elastic_modes(shapes: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Indices of the measured modes that are not rigid-body (suspension) motions."""
    rigid = np.stack([np.ones_like(positions), positions - positions.mean()])
    basis, _ = np.linalg.qr(rigid.T)
    projected = np.linalg.norm(basis.T @ shapes.T, axis=0) ** 2
    energy = np.sum(shapes ** 2, axis=1)
    return np.flatnonzero(projected / energy < RIGID_MAC)


def _force_window(s: Any) -> str | None:
    return None if s.force_window == "none" else s.force_window


def _decay(s: Any) -> float | None:
    return None if s.exponential_decay_s is None else 1.0 / s.exponential_decay_s
