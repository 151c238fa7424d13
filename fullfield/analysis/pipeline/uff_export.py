"""Export of FRFs (UFF dataset 58) and mode shapes (dataset 55), with units (164) and nodes (2411).

Writing is done by pyuff; this module maps our arrays and units onto its fields and writes
atomically (a temporary file beside the target, then a rename). UFF codes used:
function type 4 (frequency response function); specific data types 8/11/12 (displacement /
velocity / acceleration) over 13 (excitation force); abscissa 18 (frequency, Hz); analysis
type 2 (normal mode) with data characteristic 2 (3 translations per node); units code 1
(SI: m, N, K; every factor 1); nodes in double precision (2411) in the global Cartesian
system 0.

A run's export (:func:`write_run_uff`) writes four files, each whole by itself: dataset 164,
then 2411 with the nodes its records name, then its 58 or 55 records. One node numbering
serves every file of a run, so that the same number is the same point everywhere:

- camera points ``10001, 10002, ...`` (``CAMERA_NODE_BASE + 1 + i``) in the order of
  ``DicOutput.positions_m``;
- accelerometers ``20001, 20002, ...`` (``ACCELEROMETER_NODE_BASE + 1 + i``) in the order of
  ``FrfOutput.acc_names``;
- the hit (the FRFs' reference): the node of the accelerometer it lies within 1 mm of (the
  driving point, as `stages.run_ema` takes it for mass normalisation), so that the
  driving-point FRF reads ``rsp_node == ref_node`` as modal software expects; else its own
  node ``30001`` (``HIT_NODE``). Where the hit position is unknown the records still name
  ``30001`` as their reference, no 2411 entry is written for it (a UFF node needs
  coordinates, and a guessed position would mislead) and every record's id line says so.

Blocks of 10000 leave room for any camera row (9999 points; a 4096-px sensor at a 1-px step
gives fewer). Coordinates, m: x along the beam from its left end as the camera sees it, y up
(the deflection's positive direction), z = x cross y (towards the camera); every node lies on
the beam's axis line, y = z = 0 (the camera points on the face's centre line, the
accelerometers and the hit at their positions along the beam): in bending a section moves
as one. Directions: responses +y (code 2: deflection positive up, accelerometers measuring
along +y) and the reference +y (code 2): the samples are in the structure frame of
`drivers.formats.daq_files` and `sim`, where a positive force pushes along +y; the mass-normalised
shapes of `analysis.modal.modal_shapes` (``phi_k^2 > 0`` at the driving point) rest on the
same: force and response along one direction.
"""
from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pyuff

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.pipeline.outputs import DicOutput, EmaOutput, FrfOutput
from fullfield.drivers.storage.atomic import atomic_path
from fullfield.drivers.storage.fileset import FileSet

__all__ = ["ACCELEROMETER_NODE_BASE", "CAMERA_NODE_BASE", "HIT_NODE", "read_uff", "write_frf_uff",
           "write_run_uff", "write_shapes_uff"]

#: Camera point i (0-based, left to right as in ``DicOutput.positions_m``) is node CAMERA_NODE_BASE + 1 + i.
CAMERA_NODE_BASE = 10000
#: Accelerometer i (0-based, in the order of ``FrfOutput.acc_names``) is node ACCELEROMETER_NODE_BASE + 1 + i.
ACCELEROMETER_NODE_BASE = 20000
#: The hit's node where it is not at an accelerometer (or its position is unknown).
HIT_NODE = 30001
#: Largest number of points of one kind the blocks of node numbers hold.
_BLOCK = 9999
#: A hit this close to an accelerometer (m) is at it: the tolerance `stages.run_ema` uses.
_AT_SENSOR_M = 1e-3
#: UFF direction of responses and force: +y (see the module docstring).
_RESPONSE_DIRECTION = 2
_REFERENCE_DIRECTION = 2

#: UFF specific data type of the response for each FRF kind.
_SPEC = {"receptance": 8, "mobility": 11, "accelerance": 12}
#: Length and time exponents of the response's unit (m, m/s, m/s^2): pyuff carries length only.
_LEN_EXP = {"receptance": 1, "mobility": 1, "accelerance": 1}
_UNITS = {"receptance": "m/N", "mobility": "m/s/N", "accelerance": "m/s^2/N"}
#: What each shape scaling of `analysis.modal.ModeShapes` means, for the 55 records' id line.
_SCALING_NOTE = {
    "mass-normalised": "mass-normalised: phi in kg^-1/2, modal mass 1 kg",
    "unit-max": "unit-max: largest |phi| of each mode 1, modal mass not given (0)",
}


def _nodes(nodes: Sequence[int] | None, n: int, what: str) -> np.ndarray:
    if nodes is None:
        return np.arange(1, n + 1)
    numbers = np.asarray(nodes, dtype=int)
    if numbers.shape != (n,):
        raise ArgumentError(f"{what}: {numbers.size} node numbers given for {n} locations")
    if np.any(numbers < 1):
        raise ArgumentError(f"{what}: UFF node numbers must be >= 1")
    return numbers


def _check_dir(direction: int) -> int:
    if direction not in (1, 2, 3, -1, -2, -3):
        raise ArgumentError(f"direction {direction} must be +-1, +-2 or +-3 (UFF x, y, z)")
    return direction


def _id_lines(notes: Sequence[str], what: str) -> list[str]:
    """`notes` as the id3..id5 lines (80 characters each), padded with empty lines."""
    notes = [notes] if isinstance(notes, str) else list(notes)
    if len(notes) > 3:
        raise ArgumentError(f"{what}: {len(notes)} notes given; a record has room for 3 (id3 to id5)")
    return [str(n)[:80] for n in notes] + [""] * (3 - len(notes))


def _header_sets(geometry: Mapping[int, Sequence[float]] | None, needed: np.ndarray, what: str) -> list[dict]:
    """Datasets 164 (SI) and 2411 (the nodes of `geometry`) to write first; none without geometry."""
    if geometry is None:
        return []
    if not geometry:
        raise ArgumentError(f"{what}: geometry holds no node")
    labels = np.asarray([int(k) for k in geometry], dtype=int)
    try:
        xyz = np.asarray([tuple(geometry[k]) for k in geometry], dtype=float)
    except (TypeError, ValueError):  # ragged or not numbers
        xyz = np.zeros(0)
    if xyz.shape != (labels.size, 3):
        raise ArgumentError(f"{what}: geometry needs (x, y, z) for each node")
    if np.any(labels < 1):
        raise ArgumentError(f"{what}: UFF node numbers must be >= 1")
    if not np.all(np.isfinite(xyz)):
        raise ArgumentError(f"{what}: node coordinates contain NaN/inf (omit a node whose position is unknown)")
    missing = sorted(set(int(n) for n in needed) - set(labels.tolist()))
    if missing:
        raise ArgumentError(f"{what}: nodes {missing} have no coordinates in geometry")
    zeros = np.zeros(labels.size, dtype=int)
    return [
        pyuff.prepare_164(units_code=1, units_description="SI: Meter (newton)", temp_mode=1, length=1.0,
                          force=1.0, temp=1.0, temp_offset=0.0),
        pyuff.prepare_2411(node_nums=labels, def_cs=zeros, disp_cs=zeros, color=zeros + 1,
                           x=xyz[:, 0].copy(), y=xyz[:, 1].copy(), z=xyz[:, 2].copy()),
    ]


def _frf_sets(frf, freq, *, kind, response_nodes, reference_node, response_direction, reference_direction,
              description, response_names, reference_name, notes, geometry) -> list[dict]:
    """Every dataset of an FRF file, checked before anything is written."""
    if kind not in _SPEC:
        raise ArgumentError(f"FRF kind {kind!r} is unknown; use one of {sorted(_SPEC)}")
    frf = np.atleast_2d(np.asarray(frf))
    freq = np.asarray(freq, dtype=float)
    if frf.ndim != 2 or freq.ndim != 1 or frf.shape[1] != freq.size or freq.size < 2:
        raise ArgumentError(f"frf must be (n_loc, n_freq={freq.size}) with >= 2 lines; got {frf.shape}")
    d = np.diff(freq)
    if not np.allclose(d, d[0], rtol=1e-9, atol=0):
        raise ArgumentError("UFF 58 export needs equally spaced lines")
    if not np.all(np.isfinite(frf)):
        raise ArgumentError("FRFs contain NaN/inf (e.g. 0 Hz after a conversion); crop the band first")
    nodes = _nodes(response_nodes, frf.shape[0], "write_frf_uff")
    if int(reference_node) < 1:
        raise ArgumentError("write_frf_uff: UFF node numbers must be >= 1")
    names = ["resp"] * nodes.size if response_names is None else [str(n) for n in response_names]
    if len(names) != nodes.size:
        raise ArgumentError(f"write_frf_uff: {len(names)} response names given for {nodes.size} locations")
    ids = _id_lines(notes, "write_frf_uff")
    rsp_dir, ref_dir = _check_dir(response_direction), _check_dir(reference_direction)
    # The reference may lack coordinates (a hit whose position is unknown); the responses may not.
    sets = _header_sets(geometry, nodes, "write_frf_uff")
    for j, node in enumerate(nodes):
        sets.append(pyuff.prepare_58(
            binary=0, id1=description[:80], id2=f"{kind} {_UNITS[kind]}", id3=ids[0], id4=ids[1], id5=ids[2],
            func_type=4, ver_num=0, load_case_id=0,
            # Entity names are fixed 10-character fields; a longer one would shift the node numbers.
            rsp_ent_name=names[j][:10], rsp_node=int(node), rsp_dir=rsp_dir,
            ref_ent_name=str(reference_name)[:10], ref_node=int(reference_node), ref_dir=ref_dir,
            abscissa_spacing=1, abscissa_spec_data_type=18, abscissa_axis_units_lab="Hz",
            ordinate_spec_data_type=_SPEC[kind], ordinate_len_unit_exp=_LEN_EXP[kind],
            ordinate_axis_units_lab=_UNITS[kind].split("/N")[0],
            orddenom_spec_data_type=13, orddenom_force_unit_exp=1, orddenom_axis_units_lab="N",
            data=np.asarray(frf[j], dtype=complex), x=freq))
    return sets


def write_frf_uff(path: str | os.PathLike, frf: np.ndarray, freq: np.ndarray, *, kind: str,
                  response_nodes: Sequence[int] | None = None, reference_node: int = 1,
                  response_direction: int = 3, reference_direction: int = 3,
                  description: str = "fullfield FRF", response_names: Sequence[str] | None = None,
                  reference_name: str = "force", notes: Sequence[str] = (),
                  geometry: Mapping[int, Sequence[float]] | None = None) -> None:
    """Write FRFs as UFF dataset 58 records, one per location (after 164 and 2411 with `geometry`).

    Parameters
    ----------
    path : path-like
        Target ``.uff`` file (replaced atomically).
    frf : ndarray, shape (n_loc, n_freq), complex
        FRFs in SI (m/N, m/s/N or m/s^2/N).
    freq : ndarray, shape (n_freq,)
        Equally spaced lines, Hz.
    kind : {"receptance", "mobility", "accelerance"}
        What `frf` holds: the response's specific data type (8, 11, 12) over force (13).
    response_nodes : sequence of int, shape (n_loc,), optional
        Node number of each location (default 1..n_loc).
    reference_node : int
        Node of the force. It may be missing from `geometry` (a hit whose position is
        unknown: say so in `notes`).
    response_direction, reference_direction : int
        UFF direction codes (+-1, +-2, +-3 for x, y, z).
    description : str
        Written in the records' first ID line (80 characters kept).
    response_names : sequence of str, shape (n_loc,), optional
        Each record's response entity name (10 characters kept; default ``"resp"``).
    reference_name : str
        The reference entity name (10 characters kept).
    notes : sequence of str
        Up to 3 lines written as every record's id3..id5 (80 characters each kept).
    geometry : mapping int -> (x, y, z), optional
        Node number -> coordinates, m. When given, the file starts with dataset 164 (SI units)
        and dataset 2411 of these nodes (in the mapping's order); every response node must be
        among them.

    Raises
    ------
    ArgumentError
        Before anything is written: an unknown kind, unequal lines, NaN/inf values, node
        numbers < 1 or not one per location, a response node without coordinates, more
        than 3 notes.
    """
    _write(path, _frf_sets(frf, freq, kind=kind, response_nodes=response_nodes, reference_node=reference_node,
                           response_direction=response_direction, reference_direction=reference_direction,
                           description=description, response_names=response_names,
                           reference_name=reference_name, notes=notes, geometry=geometry))


def _shape_sets(shapes, frequencies, damping, *, nodes, direction, modal_mass, description, notes,
                geometry) -> list[dict]:
    """Every dataset of a shapes file, checked before anything is written."""
    shapes = np.atleast_2d(np.asarray(shapes))
    if np.iscomplexobj(shapes):
        raise ArgumentError("write_shapes_uff writes real normal modes; convert with modal_shapes first")
    if shapes.ndim != 2:
        raise ArgumentError(f"shapes must be (n_modes, n_loc); got {shapes.shape}")
    n_modes, n_loc = shapes.shape
    frequencies = np.asarray(frequencies, dtype=float)
    if frequencies.shape != (n_modes,):
        raise ArgumentError(f"{frequencies.size} frequencies given for {n_modes} shapes")
    damping = np.zeros(n_modes) if damping is None else np.asarray(damping, dtype=float)
    modal_mass = np.zeros(n_modes) if modal_mass is None else np.asarray(modal_mass, dtype=float)
    if damping.shape != (n_modes,) or modal_mass.shape != (n_modes,):
        raise ArgumentError("damping and modal_mass need one value per mode")
    if not np.all(np.isfinite(shapes)):
        raise ArgumentError("mode shapes contain NaN/inf")
    direction = _check_dir(direction)
    nodes = _nodes(nodes, n_loc, "write_shapes_uff")
    ids = _id_lines(notes, "write_shapes_uff")
    sets = _header_sets(geometry, nodes, "write_shapes_uff")
    for r in range(n_modes):
        comp = [np.zeros(n_loc) for _ in range(3)]
        comp[abs(direction) - 1] = np.sign(direction) * shapes[r].astype(float)
        sets.append(pyuff.prepare_55(
            id1=description[:80], id2=f"mode {r + 1}", id3=ids[0], id4=ids[1], id5=ids[2],
            model_type=1, analysis_type=2, data_ch=2, spec_data_type=8, data_type=2,
            r1=comp[0], r2=comp[1], r3=comp[2], load_case=1, mode_n=r + 1, freq=float(frequencies[r]),
            modal_m=float(modal_mass[r]), modal_damp_vis=float(damping[r]), modal_damp_his=0.0,
            node_nums=nodes.astype(int)))
    return sets


def write_shapes_uff(path: str | os.PathLike, shapes: np.ndarray, frequencies: np.ndarray,
                     damping: np.ndarray | None = None, *, nodes: Sequence[int] | None = None,
                     direction: int = 3, modal_mass: np.ndarray | None = None,
                     description: str = "fullfield mode shapes", notes: Sequence[str] = (),
                     geometry: Mapping[int, Sequence[float]] | None = None) -> None:
    """Write real mode shapes as UFF dataset 55 records (normal modes), one per mode.

    Parameters
    ----------
    path : path-like
        Target ``.uff`` file (replaced atomically).
    shapes : ndarray, shape (n_modes, n_loc)
        Real shapes; written as the component along ``direction``, the others zero.
    frequencies : ndarray, shape (n_modes,)
        Natural frequencies, Hz.
    damping : ndarray, shape (n_modes,), optional
        Viscous damping ratios.
    nodes : sequence of int, shape (n_loc,), optional
        Node number of each location (default 1..n_loc).
    direction : int
        1, 2 or 3 (x, y, z); a negative code flips the sign.
    modal_mass : ndarray, shape (n_modes,), optional
        Modal masses, kg (1 for mass-normalised shapes; default 0: not given).
    description : str
        Written in the records' first ID line (80 characters kept); the second says the mode.
    notes : sequence of str
        Up to 3 lines written as every record's id3..id5 (80 characters each kept), e.g. the
        shapes' scaling.
    geometry : mapping int -> (x, y, z), optional
        Node number -> coordinates, m. When given, the file starts with dataset 164 (SI units)
        and dataset 2411 of these nodes (in the mapping's order); every node of `nodes` must
        be among them.

    Raises
    ------
    ArgumentError
        Before anything is written: complex shapes, one frequency, damping or modal mass not
        per mode, NaN/inf values, node numbers < 1 or not one per location, a node without
        coordinates, more than 3 notes.
    """
    _write(path, _shape_sets(shapes, frequencies, damping, nodes=nodes, direction=direction,
                             modal_mass=modal_mass, description=description, notes=notes, geometry=geometry))


def _text(value: Any) -> str:
    """A text output as str (HDF5 gives bytes back for some)."""
    if isinstance(value, np.ndarray):
        value = value[()]
    return value.decode() if isinstance(value, bytes) else str(value)


def _positions(value: Any, n: int, what: str) -> np.ndarray:
    x = np.atleast_1d(np.asarray(value, dtype=float))
    if x.shape != (n,):
        raise ArgumentError(f"write_run_uff: {x.size} {what} positions for {n} FRFs")
    if not np.all(np.isfinite(x)):
        raise ArgumentError(f"write_run_uff: the {what} positions contain NaN/inf")
    if n > _BLOCK:
        raise ArgumentError(f"write_run_uff: {n} {what} points; the node numbering holds {_BLOCK}")
    return x


def write_run_uff(outputs: FileSet, frf: FrfOutput, ema: EmaOutput, dic: DicOutput) -> dict[str, np.ndarray]:
    """Write a run's four UFF files into its file set, with one node numbering for all.

    The files, each starting with dataset 164 (SI) and 2411 (the nodes its records name):

    - ``camera_frf.uff``: 58 records of the camera receptances (m/N), responses the camera
      nodes, reference the hit node;
    - ``accelerometer_frf.uff``: 58 records of the accelerances (m/s^2/N), responses the
      accelerometer nodes (entity names the channels'), reference the hit node;
    - ``camera_shapes.uff``: 55 records of the camera shapes (unit-max, modal mass 0);
    - ``accelerometer_shapes.uff``: 55 records of the accelerometer shapes, modal mass 1 kg
      for each mode when mass-normalised (0 when unit-max).

    The node numbers, coordinates and directions are those of the module docstring: camera
    points 10001.., accelerometers 20001.., the hit at its accelerometer's node (within 1 mm)
    or 30001; responses and reference along +y (code 2). The id lines (id3..id5) of every
    record say where the hit was and the shapes' scaling.

    Where ``frf.force_position`` is NaN (the hit position was not given), the FRFs keep the
    hit node 30001 as their reference, the files hold no node 30001 (a UFF node needs
    coordinates; a guessed one would put the excitation where it was not), and the records'
    id lines say "hit position unknown". Nothing is raised: the FRFs and shapes are still
    right, only the reference cannot be drawn. (The accelerometer shapes are then unit-max,
    as `stages.run_ema` finds no driving point.)

    Parameters
    ----------
    outputs : FileSet
        The run's files (`drivers.storage.fileset.FileSet`); the four files join it (published with
        the rest by the caller).
    frf : FrfOutput
        The FRF stage's outputs; read: ``freq`` (n_freq,) Hz, equally spaced; ``cam_frf``
        (n_cam, n_freq) complex receptance, m/N; ``acc_frf`` (n_acc, n_freq) complex
        accelerance, m/s^2/N; ``acc_positions`` (n_acc,) m; ``acc_names`` (comma-joined
        channel names); ``force_position`` (m; NaN when unknown).
    ema : EmaOutput
        The EMA stage's outputs; read: ``camera_shapes`` (n_modes, n_cam), unit-max;
        ``acc_shapes`` (n_modes, n_acc); ``acc_scaling`` ("mass-normalised" or "unit-max");
        ``frequencies_hz`` (n_modes,) Hz; ``damping_ratio`` (n_modes,).
    dic : DicOutput
        The DIC stage's outputs; read: ``positions_m`` (n_cam,), each camera point's position
        along the beam from its left end, m.

    Returns
    -------
    dict
        The numbering: ``"camera"`` (n_cam,) int, ``"accelerometer"`` (n_acc,) int, ``"hit"``
        (1,) int (the reference node of every FRF), and ``"coordinates"`` (n_nodes, 4) float:
        node number, x, y, z (m) of every node with coordinates (the hit's own node absent
        when its position is unknown).

    Raises
    ------
    ArgumentError
        Before any file is written: arrays whose sizes disagree, positions
        with NaN/inf, an unknown shape scaling, more than 9999 points of a kind, and whatever
        :func:`write_frf_uff` and :func:`write_shapes_uff` refuse.
    StorageError
        When a file cannot be written (from `drivers.storage.fileset.FileSet.file`).
    """
    freq = np.asarray(frf.freq, dtype=float)
    cam_frf = np.atleast_2d(np.asarray(frf.cam_frf))
    acc_frf = np.atleast_2d(np.asarray(frf.acc_frf))
    cam_x = _positions(dic.positions_m, cam_frf.shape[0], "camera")
    acc_x = _positions(frf.acc_positions, acc_frf.shape[0], "accelerometer")
    acc_names = [n.strip() for n in _text(frf.acc_names).split(",")]
    if len(acc_names) != acc_x.size:
        raise ArgumentError(f"write_run_uff: {len(acc_names)} accelerometer names for {acc_x.size} FRFs")
    hit_x = float(np.asarray(frf.force_position, dtype=float))
    scaling = _text(ema.acc_scaling)
    if scaling not in _SCALING_NOTE:
        raise ArgumentError(f"write_run_uff: shape scaling {scaling!r} is unknown; "
                            f"expected one of {sorted(_SCALING_NOTE)}")
    cam_shapes = np.atleast_2d(np.asarray(ema.camera_shapes, dtype=float))
    acc_shapes = np.atleast_2d(np.asarray(ema.acc_shapes, dtype=float))
    freqs = np.atleast_1d(np.asarray(ema.frequencies_hz, dtype=float))
    damping = np.atleast_1d(np.asarray(ema.damping_ratio, dtype=float))
    if cam_shapes.shape[1] != cam_x.size or acc_shapes.shape[1] != acc_x.size:
        raise ArgumentError(f"write_run_uff: shapes at {cam_shapes.shape[1]} camera and {acc_shapes.shape[1]} "
                            f"accelerometer locations for {cam_x.size} and {acc_x.size} FRFs")

    cam_nodes = CAMERA_NODE_BASE + 1 + np.arange(cam_x.size)
    acc_nodes = ACCELEROMETER_NODE_BASE + 1 + np.arange(acc_x.size)
    xyz = {int(n): (float(x), 0.0, 0.0) for n, x in zip(cam_nodes, cam_x)}
    xyz.update({int(n): (float(x), 0.0, 0.0) for n, x in zip(acc_nodes, acc_x)})
    at_sensor = np.flatnonzero(np.abs(acc_x - hit_x) <= _AT_SENSOR_M) if np.isfinite(hit_x) else np.array([], int)
    if at_sensor.size:
        hit_node, hit_note = int(acc_nodes[at_sensor[0]]), f"at accelerometer {acc_names[at_sensor[0]]}"
    else:
        hit_node = HIT_NODE
        if np.isfinite(hit_x):
            xyz[hit_node] = (hit_x, 0.0, 0.0)
            hit_note = f"at x = {1000 * hit_x:.1f} mm"
        else:
            hit_note = "hit position unknown: no coordinates"
    frame = "SI; x along beam from left end, y up; directions +y (force and response)"
    reference = f"reference: hammer hit, node {hit_node} +y, {hit_note}"[:80]

    def geometry(nodes) -> dict[int, tuple[float, float, float]]:
        return {int(n): xyz[int(n)] for n in nodes if int(n) in xyz}

    common = dict(reference_node=hit_node, response_direction=_RESPONSE_DIRECTION,
                  reference_direction=_REFERENCE_DIRECTION, reference_name="hammer", notes=[reference, frame])
    mass = np.ones(freqs.size) if scaling == "mass-normalised" else np.zeros(freqs.size)
    # Every file's datasets are made (and checked) before the first is written.
    files = {
        "camera_frf.uff": _frf_sets(cam_frf, freq, kind="receptance", response_nodes=cam_nodes,
                                    description="fullfield camera FRF", response_names=["camera"] * cam_x.size,
                                    geometry=geometry([*cam_nodes, hit_node]), **common),
        "accelerometer_frf.uff": _frf_sets(acc_frf, freq, kind="accelerance", response_nodes=acc_nodes,
                                           description="fullfield accelerometer FRF", response_names=acc_names,
                                           geometry=geometry([*acc_nodes, hit_node]), **common),
        "camera_shapes.uff": _shape_sets(cam_shapes, freqs, damping, nodes=cam_nodes, direction=_RESPONSE_DIRECTION,
                                         modal_mass=np.zeros(freqs.size),
                                         description="fullfield camera shapes, unit-max",
                                         notes=[_SCALING_NOTE["unit-max"], reference, frame],
                                         geometry=geometry(cam_nodes)),
        "accelerometer_shapes.uff": _shape_sets(acc_shapes, freqs, damping, nodes=acc_nodes,
                                                direction=_RESPONSE_DIRECTION, modal_mass=mass,
                                                description=f"fullfield accelerometer shapes, {scaling}",
                                                notes=[_SCALING_NOTE[scaling], reference, frame],
                                                geometry=geometry(acc_nodes)),
    }
    for name, sets in files.items():
        with outputs.file(name) as tmp:
            _write_sets(tmp, sets)
    coordinates = np.array([(n, *c) for n, c in xyz.items()], dtype=float)
    return {"camera": cam_nodes, "accelerometer": acc_nodes, "hit": np.array([hit_node]),
            "coordinates": coordinates}


def _write_sets(path, sets) -> None:
    # pyuff appends to an existing file in "add" mode; "overwrite" starts the file afresh.
    pyuff.UFF(str(path)).write_sets(sets, mode="overwrite")


def _write(path, sets) -> None:
    with atomic_path(path) as tmp:
        _write_sets(tmp, sets)


def read_uff(path: str | os.PathLike) -> list[dict]:
    """Read every dataset of a UFF file (pyuff's dictionaries), e.g. to check an export.

    Parameters
    ----------
    path : path-like
        A ``.uff`` file (e.g. from :func:`write_frf_uff` or :func:`write_shapes_uff`).

    Returns
    -------
    list of dict
        One dictionary per dataset, in the file's order, with pyuff's keys (``type``,
        ``data``, ``x``, ...).
    """
    try:
        sets = pyuff.UFF(str(path)).read_sets()
    except Exception as exc:  # pyuff raises bare Exceptions on bad files
        raise AnalysisError(f"cannot read UFF file {path}: {exc}") from exc
    sets = [sets] if isinstance(sets, dict) else list(sets)
    if not sets:
        raise AnalysisError(f"cannot read UFF file {path}: it holds no UFF dataset")
    return sets
