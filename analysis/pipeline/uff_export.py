"""Export of FRFs (UFF dataset 58) and mode shapes (UFF dataset 55) for modal software.

Writing is done by pyuff; this module maps our arrays and units onto its fields and writes
atomically (a temporary file beside the target, then a rename). UFF codes used:
function type 4 (frequency response function); specific data types 8/11/12 (displacement /
velocity / acceleration) over 13 (excitation force); abscissa 18 (frequency, Hz); analysis
type 2 (normal mode) with data characteristic 2 (3 translations per node).
"""
from __future__ import annotations

import os
from typing import Sequence

import numpy as np
import pyuff

from analysis.errors import AnalysisError, ArgumentError
from drivers.atomic import atomic_path

__all__ = ["read_uff", "write_frf_uff", "write_shapes_uff"]

#: UFF specific data type of the response for each FRF kind.
_SPEC = {"receptance": 8, "mobility": 11, "accelerance": 12}
#: Length and time exponents of the response's unit (m, m/s, m/s^2): pyuff carries length only.
_LEN_EXP = {"receptance": 1, "mobility": 1, "accelerance": 1}
_UNITS = {"receptance": "m/N", "mobility": "m/s/N", "accelerance": "m/s^2/N"}


def _nodes(nodes: Sequence[int] | None, n: int, what: str) -> np.ndarray:
    if nodes is None:
        return np.arange(1, n + 1)
    nodes = np.asarray(nodes, dtype=int)
    if nodes.shape != (n,):
        raise ArgumentError(f"{what}: {nodes.size} node numbers given for {n} locations")
    if np.any(nodes < 1):
        raise ArgumentError(f"{what}: UFF node numbers must be >= 1")
    return nodes


def _check_dir(direction: int) -> int:
    if direction not in (1, 2, 3, -1, -2, -3):
        raise ArgumentError(f"direction {direction} must be +-1, +-2 or +-3 (UFF x, y, z)")
    return direction


def write_frf_uff(path: str | os.PathLike, frf: np.ndarray, freq: np.ndarray, *, kind: str,
                  response_nodes: Sequence[int] | None = None, reference_node: int = 1,
                  response_direction: int = 3, reference_direction: int = 3,
                  description: str = "fullfield FRF") -> None:
    """Write FRFs as UFF dataset 58 records, one per location.

    Parameters
    ----------
    path : path-like
        Target ``.uff`` file (replaced atomically).
    frf : ndarray, shape (n_loc, n_freq), complex
        FRFs in SI (m/N, m/s/N or m/s^2/N).
    freq : ndarray, shape (n_freq,)
        Equally spaced lines, Hz.
    kind : {"receptance", "mobility", "accelerance"}
    response_nodes : sequence of int, shape (n_loc,), optional
        Node number of each location (default 1..n_loc).
    reference_node : int
        Node of the force.
    response_direction, reference_direction : int
        UFF direction codes (+-1, +-2, +-3 for x, y, z).
    description : str
        Written in the records' first ID line.
    """
    if kind not in _SPEC:
        raise ArgumentError(f"FRF kind {kind!r} is unknown; use one of {sorted(_SPEC)}")
    frf = np.atleast_2d(np.asarray(frf))
    freq = np.asarray(freq, dtype=float)
    if frf.ndim != 2 or frf.shape[1] != freq.size or freq.size < 2:
        raise ArgumentError(f"frf must be (n_loc, n_freq={freq.size}) with >= 2 lines; got {frf.shape}")
    d = np.diff(freq)
    if not np.allclose(d, d[0], rtol=1e-9, atol=0):
        raise ArgumentError("UFF 58 export needs equally spaced lines")
    if not np.all(np.isfinite(frf)):
        raise ArgumentError("FRFs contain NaN/inf (e.g. 0 Hz after a conversion); crop the band first")
    nodes = _nodes(response_nodes, frf.shape[0], "write_frf_uff")
    sets = []
    for j, node in enumerate(nodes):
        sets.append(pyuff.prepare_58(
            binary=0, id1=description[:80], id2=f"{kind} {_UNITS[kind]}", id3="", id4="", id5="",
            func_type=4, ver_num=0, load_case_id=0,
            rsp_ent_name="resp", rsp_node=int(node), rsp_dir=_check_dir(response_direction),
            ref_ent_name="force", ref_node=int(reference_node), ref_dir=_check_dir(reference_direction),
            abscissa_spacing=1, abscissa_spec_data_type=18, abscissa_axis_units_lab="Hz",
            ordinate_spec_data_type=_SPEC[kind], ordinate_len_unit_exp=_LEN_EXP[kind],
            ordinate_axis_units_lab=_UNITS[kind].split("/N")[0],
            orddenom_spec_data_type=13, orddenom_force_unit_exp=1, orddenom_axis_units_lab="N",
            data=np.asarray(frf[j], dtype=complex), x=freq))
    _write(path, sets)


def write_shapes_uff(path: str | os.PathLike, shapes: np.ndarray, frequencies: np.ndarray,
                     damping: np.ndarray | None = None, *, nodes: Sequence[int] | None = None,
                     direction: int = 3, modal_mass: np.ndarray | None = None,
                     description: str = "fullfield mode shapes") -> None:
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
        Modal masses, kg (1 for mass-normalised shapes).
    description : str
        Written in the records' first ID line (e.g. the shapes' scaling).
    """
    shapes = np.atleast_2d(np.asarray(shapes))
    if np.iscomplexobj(shapes):
        raise ArgumentError("write_shapes_uff writes real normal modes; convert with modal_shapes first")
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
    sets = []
    for r in range(n_modes):
        comp = [np.zeros(n_loc) for _ in range(3)]
        comp[abs(direction) - 1] = np.sign(direction) * shapes[r].astype(float)
        sets.append(pyuff.prepare_55(
            id1=description[:80], id2=f"mode {r + 1}", id3="", id4="", id5="",
            model_type=1, analysis_type=2, data_ch=2, spec_data_type=8, data_type=2,
            r1=comp[0], r2=comp[1], r3=comp[2], load_case=1, mode_n=r + 1, freq=float(frequencies[r]),
            modal_m=float(modal_mass[r]), modal_damp_vis=float(damping[r]), modal_damp_his=0.0,
            node_nums=nodes.astype(int)))
    _write(path, sets)


def _write(path, sets) -> None:
    with atomic_path(path) as tmp:
        # pyuff appends to an existing file in "add" mode; the temporary file is fresh.
        pyuff.UFF(str(tmp)).write_sets(sets, mode="overwrite")


def read_uff(path: str | os.PathLike) -> list[dict]:
    """Read every dataset of a UFF file (pyuff's dictionaries), e.g. to check an export.

    Parameters
    ----------
    path : path-like
        A ``.uff`` file (e.g. from :func:`write_frf_uff` or :func:`write_shapes_uff`).
    """
    try:
        sets = pyuff.UFF(str(path)).read_sets()
    except Exception as exc:  # pyuff raises bare Exceptions on bad files
        raise AnalysisError(f"cannot read UFF file {path}: {exc}") from exc
    sets = [sets] if isinstance(sets, dict) else list(sets)
    if not sets:
        raise AnalysisError(f"cannot read UFF file {path}: it holds no UFF dataset")
    return sets
