"""What each output in ``results.h5`` is: its units, a long name, and the names of its axes.

`analysis.pipeline.results_file.write_results` reads this table to make ``results.h5``
describe itself. Every dataset it knows gets ``units`` and ``long_name`` attributes and an
HDF5 dimension scale on each axis, so netCDF readers (``xarray`` with the ``h5netcdf``
engine) see named dimensions with coordinates. Scalars and text are stored as attributes of
their group, and an HDF5 attribute cannot carry attributes of its own, so their units go in
one JSON attribute of the group, ``units_of`` (name -> units). The prose version of this
table is ``docs/results.md``.

The table is keyed by the group's path below ``/stages`` (``"dic"``, ``"frf"``, ``"ema"``,
``"update"``). Each route's subgroup of the update (``update/camera``,
``update/accelerometer``) uses the entry ``"update/<route>"``. A key the table does not
know (a new output) is still written, only without ``units``, ``long_name`` or axes:
nothing is better than a wrong unit. The tests list such keys so they get described.

Units are SI strings: ``"1"`` means dimensionless (ratios, counts, indices, flags) and
``None`` means text. ``"px"`` is an image pixel and ``"kg^-1/2"`` is the unit of
mass-normalised mode shapes.

Dimensions (`DIMENSIONS`) are named by what runs along the axis. A dimension gets its
coordinate values from one output (``frequency`` from ``frf/freq``, ``location`` from
``dic/positions_m``, ``element`` from a route's ``element_centres``...), or from the index
(0, 1, ...), or from fixed labels (``image_axis``: row, column). Some dimensions get no
values at all (``lost_location``, ``suspension_mode``).
"""
from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from fullfield.drivers.errors import ArgumentError

__all__ = [
    "DIMENSIONS", "GROUP_FIELDS", "INDEX", "LABELS", "NO_VALUES", "ROUTE", "SUMMARY_FIELDS", "Dimension", "Field",
    "dimension_source", "field_for", "summary_field", "summary_units", "undescribed", "units_json",
]

#: Placeholder for the route in the update's subgroup paths and the summary's route-prefixed keys.
ROUTE = "<route>"
#: Dimension sources: the index 0..n-1, fixed labels, or no coordinate values at all.
INDEX, LABELS, NO_VALUES = "index", "labels", "none"


@dataclass(frozen=True)
class Field:
    """One output: what it is, its units, and the dimension of each axis.

    Parameters
    ----------
    long_name : str
        What the values are, in words (becomes the ``long_name`` attribute).
    units : str or None
        SI units (``"m"``, ``"Hz"``, ``"m/N"``, ``"1"`` for dimensionless); None for text, and
        where `units_by` gives them.
    dims : tuple of str
        The dimension name of each axis (keys of `DIMENSIONS`); empty for a scalar.
    units_by : tuple of (str, mapping), optional
        Units that depend on a text attribute of the same group: ``(attribute, value ->
        units)``, e.g. ``("acc_scaling", {"mass-normalised": "kg^-1/2", "unit-max": "1"})``.
        When the attribute holds another value, no units are written.
    """

    long_name: str
    units: str | None
    dims: tuple[str, ...] = ()
    units_by: tuple[str, Mapping[str, str]] | None = None

    def units_in(self, tree: Mapping[str, Any]) -> str | None:
        """The units of this output in the group `tree`, where they depend on its attributes.

        Parameters
        ----------
        tree : mapping
            The outputs tree of the output's group (its text attributes are looked up
            for `units_by`).

        Returns
        -------
        str or None
            The units; None for text, or where `units_by`'s attribute holds an unknown value.
        """
        if self.units_by is None:
            return self.units
        attribute, by_value = self.units_by
        return by_value.get(str(tree.get(attribute, "")))


@dataclass(frozen=True)
class Dimension:
    """A named axis: what runs along it and where its coordinate values come from.

    Parameters
    ----------
    long_name : str
        What runs along the axis, in words.
    units : str or None
        Units of the coordinate values (None: labels or no values).
    sources : tuple of (str, str)
        ``(group prefix, source)`` pairs; the first pair whose prefix starts the group's path
        (``""`` matches every group) gives the source. A source is a path into the stages'
        outputs (``"frf/freq"``; ``{group}`` stands for the group's own path), `INDEX`,
        `LABELS` or `NO_VALUES`.
    labels : tuple of str
        The coordinate values of a `LABELS` dimension, one per position along the axis.
    """

    long_name: str
    units: str | None
    sources: tuple[tuple[str, str], ...]
    labels: tuple[str, ...] = ()


_SHAPE_UNITS = {"mass-normalised": "kg^-1/2", "unit-max": "1"}

#: Every dimension of the stage groups, by name.
DIMENSIONS: dict[str, Dimension] = {
    "frequency": Dimension("frequency", "Hz", (("", "frf/freq"),)),
    "location": Dimension("location along the beam from its left end (a tracked image column)", "m",
                          (("", "dic/positions_m"),)),
    "frame": Dimension("video frame number, from the first frame recorded (time_s gives its time)", "1",
                       (("", INDEX),)),
    "point": Dimension("tracked subset (DIC point) number", "1", (("", INDEX),)),
    "image_axis": Dimension("image axis", None, (("", LABELS),), ("row", "column")),
    "image_row": Dimension("image row", "px", (("", INDEX),)),
    "image_column": Dimension("image column", "px", (("", INDEX),)),
    "subset_side": Dimension("side of the subset: (height, width), or one side of a square subset", None,
                             (("", NO_VALUES),)),
    "roi_field": Dimension("field of the region of interest", None, (("", LABELS),),
                           ("row0", "col0", "height", "width")),
    "face_edge": Dimension("edge of the beam's face in the image", None, (("", LABELS),),
                           ("top", "bottom", "left", "right")),
    "lost_location": Dimension("location where DIC lost the subsets", None, (("", NO_VALUES),)),
    "accelerometer": Dimension("accelerometer, by its location along the beam", "m", (("", "frf/acc_positions"),)),
    "hit": Dimension("roving-hammer hit, by its location along the beam", "m", (("", "frf/roving_positions"),)),
    # The update's modes are those it used: their coordinate is the index into the ema stage's
    # modes, so that xarray aligns an update group with the ema group on "mode".
    "mode": Dimension("mode number: index into the ema stage's identified modes", "1",
                      (("update", "update/modes_used"), ("", INDEX))),
    "band_edge": Dimension("edge of the band", None, (("", LABELS),), ("low", "high")),
    "pole": Dimension("pole of the stabilisation chart", "1", (("", INDEX),)),
    "accelerometer_location": Dimension("location of the accelerometer route's shapes along the beam "
                                        "(accelerometers, or roving-hammer hits)", "m",
                                        (("", "update/accelerometer_positions"),)),
    "suspension_mode": Dimension("identified mode found to be a rigid-body (suspension) motion", None,
                                 (("", NO_VALUES),)),
    "fe_mode": Dimension("FE model mode number (0: the lowest elastic mode)", "1", (("", INDEX),)),
    "element": Dimension("FE element, by its centre along the beam", "m", (("", "{group}/element_centres"),)),
    "iteration": Dimension("update iteration (0: the starting model)", "1", (("", INDEX),)),
    "fe_location": Dimension("location along the beam where the FE shapes are evaluated", "m",
                             (("", "{group}/fe_positions"),)),
}

#: The outputs of each stage group: group path below /stages -> key -> `Field`.
GROUP_FIELDS: dict[str, dict[str, Field]] = {
    "dic": {
        "points": Field("centre of each tracked subset in the reference frame (row, column)", "px",
                        ("point", "image_axis")),
        "subset": Field("subset size in the image: (height, width), or the side of a square subset", "px",
                        ("subset_side",)),
        "roi": Field("region of interest the subsets were placed in (row0, col0, height, width)", "px",
                     ("roi_field",)),
        "face": Field("edges of the beam's face found in the reference frame (top, bottom, left, right)", "px",
                      ("face_edge",)),
        "tilt_deg": Field("tilt of the beam's face in the image, positive: right end higher", "deg"),
        "left_edge_px": Field("image column of the beam's left end", "px"),
        "first_frame": Field("the reference frame of the video (dic.reference), grey levels", "1",
                             ("image_row", "image_column")),
        "positions_m": Field("location of each tracked column along the beam from its left end", "m",
                             ("location",)),
        "displacement_m": Field("deflection along the beam's normal, positive up", "m", ("location", "frame")),
        "horizontal_m": Field("axial motion along the beam, positive towards its right end", "m",
                              ("location", "frame")),
        "lost_locations_m": Field("locations where DIC lost the subsets (left out of the other outputs)", "m",
                                  ("lost_location",)),
        "time_s": Field("time of each frame from the trigger", "s", ("frame",)),
        "fps": Field("frame rate of the video", "1/s"),
        "trigger_frame": Field("index of the frame at the trigger", "1"),
        "zncc_min": Field("lowest zero-normalised cross-correlation of each subset over the frames", "1",
                          ("point",)),
        "noise_gain": Field("displacement noise of each subset per grey level of image noise", "px", ("point",)),
        "n_invalid_points": Field("number of subsets not tracked in every frame", "1"),
        "point_direction": Field("unit vector (row, column) each subset was tracked along alone; NaN: in 2-D", "1",
                                 ("point", "image_axis")),
        "point_layout": Field("how the subsets were placed: grid (rows of points) or texture (the least noisy)",
                              None),
    },
    "frf": {
        "freq": Field("frequency lines of the FRFs", "Hz", ("frequency",)),
        "cam_frf": Field("camera receptance (H1): deflection over hammer force", "m/N", ("location", "frequency")),
        "acc_frf": Field("accelerometer accelerance (H1): acceleration over hammer force", "m/s^2/N",
                         ("accelerometer", "frequency")),
        "acc_names": Field("accelerometer channel names, comma-separated, in the order of acc_frf", None),
        "acc_positions": Field("location of each accelerometer along the beam", "m", ("accelerometer",)),
        "force_position": Field("location of the hammer hit along the beam", "m"),
        "window_decay": Field("decay rate of the exponential window on force and response (0: none)", "1/s"),
        "duration_s": Field("length of the analysed time window", "s"),
        "start_s": Field("start of the analysed time window from the trigger (negative: before it)", "s"),
        "band_hz": Field("band of the FRFs' lines (low, high): frf.band_hz as set, or the band the record "
                         "resolves", "Hz", ("band_edge",)),
        "band_reason": Field("why the FRFs' band ends where it does, in words", None),
        "roving_frf": Field("roving-hammer accelerance: the fixed accelerometer over each hit's force", "m/s^2/N",
                            ("hit", "frequency")),
        "roving_freq": Field("frequency lines of the roving-hammer FRFs (those of freq)", "Hz", ("frequency",)),
        "roving_positions": Field("location of each roving-hammer hit along the beam", "m", ("hit",)),
        "roving_sensor_position": Field("location of the accelerometer the roving-hammer FRFs are read at", "m"),
    },
    "ema": {
        "frequencies_hz": Field("natural frequency of each identified mode", "Hz", ("mode",)),
        "lsfd_band_hz": Field("band of the LSFD shape fit (low, high)", "Hz", ("band_edge",)),
        "damping_ratio": Field("viscous damping ratio of each mode", "1", ("mode",)),
        "frequency_std_hz": Field("standard deviation of each natural frequency (NaN: not known)", "Hz", ("mode",)),
        "damping_std": Field("standard deviation of each damping ratio (NaN: not known)", "1", ("mode",)),
        "lscf_frequencies_hz": Field("natural frequency of each mode as LSCF found it, before any refinement", "Hz",
                                     ("mode",)),
        "lscf_damping_ratio": Field("damping ratio of each mode as LSCF found it, before any refinement", "1",
                                    ("mode",)),
        "pole_refinement": Field("how the LSCF poles were refined (ema.refine_poles; none, or why it failed)", None),
        "lambdas": Field("pole of each mode as it appears in the FRFs (the exponential window's decay included)",
                         "rad/s", ("mode",)),
        "support": Field("number of model orders at which each pole was found stable", "1", ("mode",)),
        "camera_shapes": Field("camera mode shapes (deflection), each divided by its largest magnitude", "1",
                               ("mode", "location")),
        "camera_shape_std": Field("standard deviation of camera_shapes from the FRFs' noise", "1",
                                  ("mode", "location")),
        "camera_collinearity": Field("collinearity of each camera shape (1: a real normal mode)", "1", ("mode",)),
        "camera_fit_rms": Field("RMS error of the LSFD fit at each camera location", "m/N", ("location",)),
        "acc_shapes": Field("accelerometer mode shapes, scaled as acc_scaling says", None, ("mode", "accelerometer"),
                            ("acc_scaling", _SHAPE_UNITS)),
        "acc_scaling": Field("scaling of acc_shapes: mass-normalised (kg^-1/2) or unit-max (1)", None),
        "roving_shapes": Field("roving-hammer mode shapes at the hit locations, scaled as roving_scaling says", None,
                               ("mode", "hit"), ("roving_scaling", _SHAPE_UNITS)),
        "roving_scaling": Field("scaling of roving_shapes: mass-normalised (kg^-1/2) or unit-max (1)", None),
        "stab_freq": Field("natural frequency of each pole of the stabilisation chart", "Hz", ("pole",)),
        "stab_order": Field("model order of each pole of the stabilisation chart", "1", ("pole",)),
        "stab_stable": Field("whether each pole of the stabilisation chart is stable (frequency, damping, shape)",
                             "1", ("pole",)),
        "stab_stable_freq": Field("whether each pole of the stabilisation chart is stable in frequency", "1",
                                  ("pole",)),
        "stab_stable_damping": Field("whether each pole of the stabilisation chart is stable in frequency and "
                                     "damping", "1", ("pole",)),
        "stab_physical": Field("whether each pole of the stabilisation chart decays and lies inside the band", "1",
                               ("pole",)),
    },
    "update": {
        "accelerometer_positions": Field("locations of the accelerometer route's shapes along the beam", "m",
                                         ("accelerometer_location",)),
        "modes_used": Field("the identified modes the update used (indices into the ema stage's modes)", "1",
                            ("mode",)),
        "suspension_modes": Field("identified modes found to be rigid-body (suspension) motions (indices)", "1",
                                  ("suspension_mode",)),
        "fe_initial_frequencies": Field("natural frequencies of the nominal (starting) FE model", "Hz",
                                        ("fe_mode",)),
        "modes_reason": Field("which identified modes the update used and why, in words", None),
    },
    f"update/{ROUTE}": {
        "element_centres": Field("centre of each FE element along the beam", "m", ("element",)),
        "height": Field("updated height of each element", "m", ("element",)),
        "height_std": Field("standard deviation of the updated height of each element", "m", ("element",)),
        "E": Field("updated Young's modulus of each element", "Pa", ("element",)),
        "E_std": Field("standard deviation of the updated Young's modulus of each element", "Pa", ("element",)),
        "E_global": Field("updated global Young's modulus", "Pa"),
        "E_global_std": Field("standard deviation of the updated global Young's modulus", "Pa"),
        "iterations": Field("number of update iterations", "1"),
        "stop_reason": Field("the stopping rule that ended the update, in words", None),
        "cost_history": Field("weighted cost of the update at the start and after each iteration", "1",
                              ("iteration",)),
        "frequencies_updated": Field("natural frequencies of the updated FE model", "Hz", ("fe_mode",)),
        "frequencies_measured": Field("measured natural frequencies the update used", "Hz", ("mode",)),
        "mac_matrix_initial": Field("MAC of the measured camera shapes against the nominal FE shapes", "1",
                                    ("mode", "fe_mode")),
        "mac_matrix_final": Field("MAC of the measured camera shapes against the updated FE shapes", "1",
                                  ("mode", "fe_mode")),
        "mac_initial": Field("best MAC of each measured camera shape with the nominal FE model", "1", ("mode",)),
        "mac_final": Field("best MAC of each measured camera shape with the updated FE model", "1", ("mode",)),
        "fe_positions": Field("locations along the beam where the FE shapes are evaluated", "m", ("fe_location",)),
        "fe_shapes": Field("updated FE mode shapes (deflection, mass-normalised) paired with the measured modes",
                           "kg^-1/2", ("mode", "fe_location")),
        "localisation_height": Field("height of each element after the localisation pass (updating.refine)", "m",
                                     ("element",)),
        "localisation_iterations": Field("number of iterations of the localisation pass", "1"),
        "localisation_stop_reason": Field("the stopping rule that ended the localisation pass, in words", None),
        "support": Field("whether each element lies in an anomaly the localisation found (updated alone)", "1",
                         ("element",)),
        "height_resolution_m": Field("resolution length of each element's height: the width of the average of the "
                                     "true heights its estimate is", "m", ("element",)),
        "anomaly_detected": Field("whether the span's excess compliance is above zero at its lower 95 % bound",
                                  "1"),
        "anomaly_position_m": Field("centroid of the excess compliance over the anomaly's region (NaN: none "
                                    "detected)", "m"),
        "anomaly_position_std_m": Field("standard deviation of anomaly_position_m", "m"),
        "anomaly_compliance_m": Field("excess bending compliance over the anomaly's region: the length of healthy "
                                      "beam whose compliance it adds", "m"),
        "anomaly_compliance_std_m": Field("standard deviation of anomaly_compliance_m", "m"),
        "span_compliance_m": Field("excess bending compliance over the span the modes determine (the detection's "
                                   "statistic)", "m"),
        "span_compliance_std_m": Field("standard deviation of span_compliance_m", "m"),
        "anomaly_region_m": Field("the anomaly's region: first and last element centre", "m", ("band_edge",)),
        "anomaly_reason": Field("the detection test's outcome, in words", None),
    },
}

#: The headline figures of /summary: key (``<route>_`` for each updated route) -> `Field`.
SUMMARY_FIELDS: dict[str, Field] = {
    "frequencies_hz": Field("natural frequency of each identified mode", "Hz"),
    "damping_ratio": Field("viscous damping ratio of each identified mode", "1"),
    "damping_std": Field("standard deviation of each damping ratio from the pole refinement (NaN: none)", "1"),
    "frequency_errors": Field("identified frequencies relative to the nearest true elastic ones, minus 1", "1"),
    "anomaly_width_m": Field("the anomaly's width as stated (updating.anomaly_width_m)", "m"),
    "band_hz": Field("the band of the FRFs the modes were identified in (low, high)", "Hz"),
    "band_reason": Field("why the band is what it is, in words", None),
    "modes_reason": Field("which measured modes the update used and why, in words", None),
    f"{ROUTE}_E_global": Field("updated global Young's modulus", "Pa"),
    f"{ROUTE}_anomaly_position_m": Field("centroid of the anomaly's excess compliance (NaN: none detected; the "
                                         "largest smoothed height reduction where no uncertainty was computed)", "m"),
    f"{ROUTE}_anomaly_position_ci_m": Field("95 % interval of the anomaly's position (low, high)", "m"),
    f"{ROUTE}_anomaly_detected": Field("whether an anomaly is detected: the span's excess compliance above zero at "
                                       "its lower 95 % bound", "1"),
    f"{ROUTE}_anomaly_reason": Field("the detection test's outcome, in words", None),
    f"{ROUTE}_anomaly_compliance_ci_m": Field("95 % interval of the anomaly's excess compliance (low, high)", "m"),
    f"{ROUTE}_E_global_ci": Field("95 % interval of the updated global Young's modulus (low, high)", "Pa"),
    f"{ROUTE}_n_modes": Field("number of measured modes the route's update used", "1"),
    f"{ROUTE}_anomaly_depth_m": Field("depth of the largest smoothed height reduction below the median height",
                                      "m"),
    f"{ROUTE}_anomaly_compliance_m": Field("excess bending compliance of the anomaly: the length of healthy beam "
                                           "whose bending compliance it adds", "m"),
    f"{ROUTE}_depth_at_width_m": Field("depth of a notch of the stated width that adds that compliance", "m"),
    f"{ROUTE}_element_dip_position_m": Field("location of the deepest single element", "m"),
    f"{ROUTE}_element_dip_depth_m": Field("depth of the deepest single element", "m"),
    f"{ROUTE}_second_dip_position_m": Field("location of the largest dip away from the first", "m"),
    f"{ROUTE}_second_dip_depth_m": Field("depth of the largest dip away from the first", "m"),
    f"{ROUTE}_ambiguous": Field("whether the second dip is nearly as deep as the first", "1"),
    f"{ROUTE}_model_frequency_errors": Field("updated model's paired frequencies relative to the measured, minus 1",
                                             "1"),
    f"{ROUTE}_iterations": Field("number of update iterations", "1"),
    f"{ROUTE}_stop_reason": Field("the stopping rule that ended the update, in words", None),
    f"{ROUTE}_status": Field("whether the route's answer can be trusted: ok, or why not, in words (its figures "
                             "are then NaN)", None),
    f"{ROUTE}_position_error": Field("anomaly location error against the truth, fraction of the length", "1"),
    f"{ROUTE}_depth_error": Field("anomaly depth error against the truth, relative", "1"),
    f"{ROUTE}_compliance_error": Field("excess compliance error against the truth's notch, relative", "1"),
    f"{ROUTE}_E_error": Field("global Young's modulus error against the truth, relative", "1"),
}


def _schema_path(group_path: str) -> str:
    """The `GROUP_FIELDS` entry of a group: ``update/<any route>`` -> ``update/<route>``."""
    parts = group_path.strip("/").split("/")
    if len(parts) == 2 and parts[0] == "update":
        return f"update/{ROUTE}"
    return "/".join(parts)


def field_for(group_path: str, key: str) -> Field | None:
    """The `Field` of output `key` in the stage group `group_path`, or None if not described.

    Parameters
    ----------
    group_path : str
        The group's path below ``/stages``: ``"frf"``, ``"update"``, ``"update/camera"``.
    key : str
        The output's name in that group.

    Returns
    -------
    Field or None
        None for an output the table does not describe (it is written without units).
    """
    return GROUP_FIELDS.get(_schema_path(group_path), {}).get(key)


def summary_field(key: str) -> Field | None:
    """The `Field` of a /summary key (``camera_E_global`` -> ``<route>_E_global``), or None.

    Parameters
    ----------
    key : str
        A key of `analysis.pipeline.summary.summarise`'s mapping.

    Returns
    -------
    Field or None
        The key's description; None for a key the table does not describe.
    """
    if key in SUMMARY_FIELDS:
        return SUMMARY_FIELDS[key]
    # Route-prefixed keys: the first word is the route (camera, accelerometer).
    route, _, rest = key.partition("_")
    return SUMMARY_FIELDS.get(f"{ROUTE}_{rest}") if route and rest else None


def dimension_source(name: str, group_path: str) -> str:
    """Where dimension `name` takes its coordinate values in the group `group_path`.

    Parameters
    ----------
    name : str
        A key of `DIMENSIONS`.
    group_path : str
        The group's path below ``/stages`` (``"update/camera"``).

    Returns
    -------
    str
        A path into the stages' outputs (``"frf/freq"``, ``{group}`` resolved), `INDEX`,
        `LABELS` or `NO_VALUES`.

    Raises
    ------
    ArgumentError
        When `name` is not a dimension of `DIMENSIONS`.
    """
    if name not in DIMENSIONS:
        raise ArgumentError(f"{name!r} is not a dimension of results.h5; dimensions: {', '.join(DIMENSIONS)}")
    group_path = group_path.strip("/")
    for prefix, source in DIMENSIONS[name].sources:
        if group_path == prefix or group_path.startswith(prefix + "/") or not prefix:
            return source.replace("{group}", group_path)
    return NO_VALUES


def units_json(units: Mapping[str, str | None]) -> str:
    """The ``units_of`` attribute: name -> units of a group's scalar attributes, as JSON.

    Parameters
    ----------
    units : mapping
        Attribute name -> units; names whose units are None (text) are left out.

    Returns
    -------
    str
        A JSON object, keys sorted.
    """
    return json.dumps({k: v for k, v in units.items() if v is not None}, sort_keys=True)


def summary_units(summary: Mapping[str, Any]) -> dict[str, str | None]:
    """Units of the described keys of a /summary mapping (text and unknown keys give None).

    Parameters
    ----------
    summary : mapping
        The headline figures (`analysis.pipeline.summary.summarise`).

    Returns
    -------
    dict
        Key -> units (``None`` for text and for keys the table does not describe), for
        every key of `summary`.
    """
    out: dict[str, str | None] = {}
    for key in summary:
        field = summary_field(str(key))
        out[str(key)] = None if field is None else field.units
    return out


def undescribed(outputs: Mapping[str, Mapping[str, Any]], summary: Mapping[str, Any] | None = None) -> list[str]:
    """Every output (and summary key) the table does not describe, as ``"stage/key"`` paths.

    Parameters
    ----------
    outputs : mapping
        Stage name -> outputs tree (as `analysis.pipeline.run` returns them).
    summary : mapping, optional
        The headline figures; their undescribed keys are listed as ``"summary/key"``.

    Returns
    -------
    list of str
        Sorted paths; empty when everything is described.
    """
    missing: list[str] = []

    def visit(path: str, tree: Mapping[str, Any]) -> None:
        for key, value in tree.items():
            if isinstance(value, Mapping) and path == "update":
                visit(f"{path}/{key}", value)  # a route's subgroup
            elif (described := field_for(path, str(key))) is None:
                missing.append(f"{path}/{key}")
            elif isinstance(value, np.ndarray) and len(described.dims) != value.ndim:
                missing.append(f"{path}/{key} (its {value.ndim} axes are not those described)")

    for stage, tree in outputs.items():
        visit(stage, tree)
    for key in summary or {}:
        if summary_field(str(key)) is None:
            missing.append(f"summary/{key}")
    return sorted(missing)
