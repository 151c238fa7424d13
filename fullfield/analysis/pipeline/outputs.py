"""What each stage of ``analyze`` hands to the next: one frozen dataclass per stage.

The stages (`analysis.pipeline.stages`) take the earlier stages' outputs as a `StageOutputs`
and return a `DicOutput`, `FrfOutput`, `EmaOutput` or `UpdateOutput` (with one `RouteUpdate`
per route of the update). The summary, the report, the UFF export and the results file read
their attributes, so a misspelt name fails at once (and in the type checker), not at the end
of a long run.

This module is also the one place where an output meets its HDF5 form: `StageOutput.to_tree`
gives the tree of scalars, text, arrays and groups that ``results.h5`` and the stage cache
store (`drivers.session.write_tree`), named as the attributes are, and
`StageOutput.from_tree` makes the dataclass again from what `drivers.session.read_tree` reads
back. An attribute marked `absent_when_none` (the roving test's, the localisation pass's) is
left out of the tree when it is None, as a stage that has nothing to say there writes
nothing; any other None is stored as the file's ``"null"``. The units and axes of every
attribute are in `analysis.pipeline.results_schema` (the file's self-description).

Conventions: positions along the beam in m from its left end as the camera sees it;
deflections in m, positive up; frequencies in Hz; record-long arrays (``displacement_m``,
``horizontal_m``, ``cam_frf``) may be `drivers.storage.disk_array.DiskArray` records read by
blocks instead of arrays.
"""
from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any, ClassVar, TypeVar, Union

import numpy as np

from fullfield.analysis.errors import AnalysisError
from fullfield.drivers.storage.disk_array import DiskArray

__all__ = ["ROUTES", "STAGE_NAMES", "DicOutput", "EmaOutput", "FrfOutput", "OutputsMismatch", "RouteUpdate",
           "StageOutput", "StageOutputs", "UpdateOutput", "absent_when_none", "needed", "output_from_tree"]

#: The stages in the order they run.
STAGE_NAMES = ("dic", "frf", "ema", "update")

#: A record as a stage holds it: in memory, or on disk and read by blocks.
Record = Union[np.ndarray, DiskArray]

T = TypeVar("T", bound="StageOutput")
O = TypeVar("O")

ABSENT = "absent_when_none"


def absent_when_none() -> Any:
    """A dataclass field that defaults to None and is left out of the HDF5 tree while None.

    Returns
    -------
    dataclasses.Field
        ``field(default=None)`` marked so that `StageOutput.to_tree` skips it when None.
    """
    return dataclasses.field(default=None, metadata={ABSENT: True})


class OutputsMismatch(AnalysisError):
    """A stored outputs tree does not make the stage's dataclass (a cache of another version).

    The stage cache takes it as a miss: the stage runs again.
    """


class StageOutput:
    """Shared by the stage outputs: the mapping to and from the HDF5 tree."""

    #: Stage name (the group below ``/stages`` in ``results.h5``).
    stage: ClassVar[str] = ""

    def to_tree(self) -> dict[str, Any]:
        """The outputs as the tree ``results.h5`` stores (`drivers.session.write_tree`).

        Returns
        -------
        dict
            Attribute name -> value, in the order the attributes are declared; a nested
            output (a `RouteUpdate`) becomes a nested dict (an HDF5 group); an attribute
            marked `absent_when_none` is left out while None.
        """
        tree: dict[str, Any] = {}
        for spec in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, spec.name)
            if value is None and spec.metadata.get(ABSENT):
                continue
            tree[spec.name] = value.to_tree() if isinstance(value, StageOutput) else value
        return tree

    @classmethod
    def from_tree(cls: type[T], tree: Mapping[str, Any]) -> T:
        """The outputs from a tree read back from ``results.h5`` or the stage cache.

        Parameters
        ----------
        tree : mapping
            Name -> value, as `drivers.session.read_tree` gives it. Names the dataclass does
            not have (a newer minor version's additions) are ignored.

        Returns
        -------
        StageOutput
            An instance of this class.

        Raises
        ------
        OutputsMismatch
            When the tree lacks an attribute that has no default, or a group is not one.
        """
        hints = typing.get_type_hints(cls)
        values: dict[str, Any] = {}
        missing = []
        for spec in dataclasses.fields(cls):  # type: ignore[arg-type]
            if spec.name not in tree:
                if spec.default is dataclasses.MISSING and spec.default_factory is dataclasses.MISSING:
                    missing.append(spec.name)
                continue
            value = tree[spec.name]
            nested = _nested_output(hints[spec.name])
            if nested is not None and value is not None:
                if not isinstance(value, Mapping):
                    raise OutputsMismatch(f"the stored {cls.stage} outputs hold {spec.name} as a value, not a group")
                value = nested.from_tree(value)
            values[spec.name] = value
        if missing:
            raise OutputsMismatch(f"the stored {cls.stage} outputs lack {', '.join(missing)}")
        return cls(**values)


def _nested_output(hint: Any) -> type[StageOutput] | None:
    """The `StageOutput` class in a type hint (``RouteUpdate | None``), or None."""
    for candidate in (hint, *typing.get_args(hint)):
        if isinstance(candidate, type) and issubclass(candidate, StageOutput):
            return candidate
    return None


@dataclasses.dataclass(frozen=True)
class DicOutput(StageOutput):
    """The DIC stage's outputs: the beam's motion at each tracked column, in m.

    Attributes
    ----------
    points : ndarray, shape (n_points, 2), px
        Centre of each tracked subset in the reference frame (row, column).
    subset : ndarray, shape (1,) or (2,), px
        Subset size in the image: (height, width), or the side of a square subset.
    roi : ndarray, shape (4,), px
        Region of interest the subsets were placed in (row0, col0, height, width).
    face : ndarray, shape (4,), px
        Edges of the beam's face found in the reference frame (top, bottom, left, right).
    tilt_deg : float, deg
        Tilt of the beam's face in the image, positive: right end higher.
    left_edge_px : float, px
        Image column of the beam's left end.
    first_frame : ndarray, shape (n_rows, n_cols)
        The reference frame of the video (``dic.reference``), grey levels as recorded.
    positions_m : ndarray, shape (n_locations,), m
        Location of each tracked column along the beam from its left end.
    displacement_m : ndarray or DiskArray, shape (n_locations, n_frames), m
        Deflection along the beam's normal, positive up.
    horizontal_m : ndarray or DiskArray, shape (n_locations, n_frames), m
        Axial motion along the beam, positive towards its right end.
    lost_locations_m : ndarray, shape (n_lost,), m
        Locations where DIC lost the subsets (left out of the other outputs).
    time_s : ndarray, shape (n_frames,), s
        Time of each frame from the trigger.
    fps : float, 1/s
        Frame rate of the video.
    trigger_frame : int
        Index of the frame at the trigger.
    zncc_min : ndarray, shape (n_points,)
        Lowest zero-normalised cross-correlation of each subset over the frames.
    noise_gain : ndarray, shape (n_points,), px
        Displacement noise of each subset per grey level of image noise.
    n_invalid_points : int
        Number of subsets not tracked in every frame.
    point_direction : ndarray, shape (n_points, 2), or None
        Unit vector (row, column) each subset was tracked along alone; NaN: tracked in 2-D;
        None when the tracking did not say (every subset in 2-D).
    point_layout : str
        How the subsets were placed: ``"grid"`` (rows of points) or ``"texture"`` (the least
        noisy subsets).
    """

    stage: ClassVar[str] = "dic"

    points: np.ndarray
    subset: np.ndarray
    roi: np.ndarray
    face: np.ndarray
    tilt_deg: float
    left_edge_px: float
    first_frame: np.ndarray
    positions_m: np.ndarray
    displacement_m: Record
    horizontal_m: Record
    lost_locations_m: np.ndarray
    time_s: np.ndarray
    fps: float
    trigger_frame: int
    zncc_min: np.ndarray
    noise_gain: np.ndarray
    n_invalid_points: int
    point_direction: np.ndarray | None
    point_layout: str


@dataclasses.dataclass(frozen=True)
class FrfOutput(StageOutput):
    """The FRF stage's outputs: camera receptances and accelerometer accelerances on the same lines.

    Attributes
    ----------
    freq : ndarray, shape (n_freq,), Hz
        Frequency lines of the FRFs.
    cam_frf : ndarray or DiskArray, shape (n_locations, n_freq), complex, m/N
        Camera receptance (H1): deflection over hammer force, at ``DicOutput.positions_m``.
    acc_frf : ndarray, shape (n_accelerometers, n_freq), complex, m/s^2/N
        Accelerometer accelerance (H1): acceleration over hammer force.
    acc_names : str
        Accelerometer channel names, comma-separated, in the order of `acc_frf`.
    acc_positions : ndarray, shape (n_accelerometers,), m
        Location of each accelerometer along the beam.
    force_position : float, m
        Location of the hammer hit along the beam (NaN: not known).
    window_decay : float, 1/s
        Decay rate of the exponential window on force and response (0: none).
    duration_s : float, s
        Length of the analysed time window.
    start_s : float, s
        Start of the analysed time window from the trigger (negative: before it).
    band_hz : ndarray, shape (2,), Hz
        The band of the FRFs' lines (low, high): ``frf.band_hz`` as set, or with ``"auto"`` the
        band the record resolves (`analysis.modal.usable_band`).
    band_reason : str
        Why the band ends where it does, in words (``"force 20 dB down at 3150 Hz"``,
        ``"0.8 x camera Nyquist (3200 Hz); ..."``, ``"frf.band_hz as set"``).
    roving_frf : ndarray, shape (n_hits, n_freq), complex, m/s^2/N, or None
        Roving-hammer accelerance: the fixed accelerometer over each hit's force; None
        without a roving test (and then the four ``roving_*`` are None).
    roving_freq : ndarray, shape (n_freq,), Hz, or None
        Frequency lines of the roving-hammer FRFs (those of `freq`).
    roving_positions : ndarray, shape (n_hits,), m, or None
        Location of each roving-hammer hit along the beam.
    roving_sensor_position : float, m, or None
        Location of the accelerometer the roving-hammer FRFs are read at.
    """

    stage: ClassVar[str] = "frf"

    freq: np.ndarray
    cam_frf: Record
    acc_frf: np.ndarray
    acc_names: str
    acc_positions: np.ndarray
    force_position: float
    window_decay: float
    duration_s: float
    start_s: float
    band_hz: np.ndarray
    band_reason: str
    roving_frf: np.ndarray | None = absent_when_none()
    roving_freq: np.ndarray | None = absent_when_none()
    roving_positions: np.ndarray | None = absent_when_none()
    roving_sensor_position: float | None = absent_when_none()

    @property
    def accelerometer_names(self) -> list[str]:
        """The accelerometer channel names in the order of `acc_frf`."""
        return str(self.acc_names).split(",") if self.acc_names else []


@dataclasses.dataclass(frozen=True)
class EmaOutput(StageOutput):
    """The hybrid EMA's outputs: LSCF poles from the accelerometers, LSFD shapes from both.

    Attributes
    ----------
    frequencies_hz : ndarray, shape (n_modes,), Hz
        Natural frequency of each identified mode.
    lsfd_band_hz : ndarray, shape (2,), Hz
        Band of the LSFD shape fit (low, high).
    damping_ratio : ndarray, shape (n_modes,)
        Viscous damping ratio of each mode.
    damping_std : ndarray, shape (n_modes,)
        Standard deviation of each damping ratio (NaN: not known).
    frequency_std_hz : ndarray, shape (n_modes,), Hz
        Standard deviation of each natural frequency (NaN: not known).
    lscf_frequencies_hz : ndarray, shape (n_modes,), Hz
        Natural frequency of each mode as LSCF found it, before any refinement.
    lscf_damping_ratio : ndarray, shape (n_modes,)
        Damping ratio of each mode as LSCF found it, before any refinement.
    pole_refinement : str
        How the LSCF poles were refined (``ema.refine_poles``; ``"none"``, or why it failed).
    lambdas : ndarray, shape (n_modes,), complex, rad/s
        Pole of each mode as it appears in the FRFs (the exponential window's decay included).
    support : ndarray, shape (n_modes,), int
        Number of model orders at which each pole was found stable.
    camera_shapes : ndarray, shape (n_modes, n_locations)
        Camera mode shapes (deflection), each divided by its largest magnitude.
    camera_shape_std : ndarray, shape (n_modes, n_locations), or None
        Standard deviation of `camera_shapes` from the FRFs' noise; None in results cached
        before it was stored.
    camera_collinearity : ndarray, shape (n_modes,)
        Collinearity of each camera shape (1: a real normal mode).
    camera_fit_rms : ndarray, shape (n_locations,), m/N
        RMS error of the LSFD fit at each camera location.
    acc_shapes : ndarray, shape (n_modes, n_accelerometers)
        Accelerometer mode shapes, scaled as `acc_scaling` says.
    acc_scaling : str
        Scaling of `acc_shapes`: ``"mass-normalised"`` (kg^-1/2) or ``"unit-max"`` (1).
    stab_freq : ndarray, shape (n_poles,), Hz
        Natural frequency of each pole of the stabilisation chart.
    stab_order : ndarray, shape (n_poles,), int
        Model order of each pole of the stabilisation chart.
    stab_stable : ndarray, shape (n_poles,), bool
        Whether each pole is stable in frequency, damping and shape.
    stab_stable_freq : ndarray, shape (n_poles,), bool
        Whether each pole is stable in frequency.
    stab_stable_damping : ndarray, shape (n_poles,), bool
        Whether each pole is stable in frequency and damping.
    stab_physical : ndarray, shape (n_poles,), bool
        Whether each pole decays and lies inside the band.
    roving_shapes : ndarray, shape (n_modes, n_hits), or None
        Roving-hammer mode shapes at the hit locations, scaled as `roving_scaling` says; None
        without a roving test.
    roving_scaling : str or None
        Scaling of `roving_shapes` (as `acc_scaling`); None without a roving test.
    """

    stage: ClassVar[str] = "ema"

    frequencies_hz: np.ndarray
    lsfd_band_hz: np.ndarray
    damping_ratio: np.ndarray
    damping_std: np.ndarray
    frequency_std_hz: np.ndarray
    lscf_frequencies_hz: np.ndarray
    lscf_damping_ratio: np.ndarray
    pole_refinement: str
    lambdas: np.ndarray
    support: np.ndarray
    camera_shapes: np.ndarray
    camera_shape_std: np.ndarray | None
    camera_collinearity: np.ndarray
    camera_fit_rms: np.ndarray
    acc_shapes: np.ndarray
    acc_scaling: str
    stab_freq: np.ndarray
    stab_order: np.ndarray
    stab_stable: np.ndarray
    stab_stable_freq: np.ndarray
    stab_stable_damping: np.ndarray
    stab_physical: np.ndarray
    roving_shapes: np.ndarray | None = absent_when_none()
    roving_scaling: str | None = absent_when_none()


@dataclasses.dataclass(frozen=True)
class RouteUpdate(StageOutput):
    """One route's model update (camera or accelerometers): the updated elements and its modes.

    Attributes
    ----------
    element_centres : ndarray, shape (n_elements,), m
        Centre of each FE element along the beam.
    height : ndarray, shape (n_elements,), m
        Updated height of each element.
    E : ndarray, shape (n_elements,), Pa
        Updated Young's modulus of each element.
    iterations : int
        Number of update iterations.
    stop_reason : str
        The stopping rule that ended the update, in words.
    cost_history : ndarray, shape (iterations + 1,)
        Weighted cost of the update at the start and after each iteration.
    frequencies_updated : ndarray, shape (n_fe_modes,), Hz
        Natural frequencies of the updated FE model.
    frequencies_measured : ndarray, shape (n_used,), Hz
        Measured natural frequencies the update used.
    mac_matrix_initial : ndarray, shape (n_used, n_fe_modes)
        MAC of the measured camera shapes against the nominal FE shapes.
    mac_matrix_final : ndarray, shape (n_used, n_fe_modes)
        MAC of the measured camera shapes against the updated FE shapes.
    mac_initial : ndarray, shape (n_used,)
        Best MAC of each measured camera shape with the nominal FE model.
    mac_final : ndarray, shape (n_used,)
        Best MAC of each measured camera shape with the updated FE model.
    fe_positions : ndarray, shape (n_fine,), m
        Locations along the beam where the FE shapes are evaluated.
    fe_shapes : ndarray, shape (n_used, n_fine), kg^-1/2
        Updated FE mode shapes (deflection, mass-normalised) paired with the measured modes.
    E_global : float, Pa
        Updated global Young's modulus (the elements' mean when E is not a global parameter).
    E_global_std : float, Pa, or None
        Standard deviation of `E_global`; None when E was not updated as one global value.
    height_std : ndarray, shape (n_elements,), m, or None
        Standard deviation of the updated height of each element; None when the heights were
        not updated.
    E_std : ndarray, shape (n_elements,), Pa, or None
        Standard deviation of the updated Young's modulus of each element; None when the
        elements' moduli were not updated.
    localisation_height : ndarray, shape (n_elements,), m, or None
        Height of each element after the localisation pass (``updating.refine``); None without
        one (and then the other three ``localisation_*`` / `support` are None).
    localisation_iterations : int or None
        Number of iterations of the localisation pass.
    localisation_stop_reason : str or None
        The stopping rule that ended the localisation pass, in words.
    support : ndarray, shape (n_elements,), bool, or None
        Whether each element lies in an anomaly the localisation found (updated alone).
    height_resolution_m : ndarray, shape (n_elements,), m, or None
        Each element's resolution length: the width of the average of the true heights that
        its estimate is (the resolution matrix's row, `analysis.updating.resolution_length`);
        `height_std` is the spread of that average. None when the heights were not updated.
    anomaly_detected : bool or None
        Whether the span's excess compliance is above zero at its lower 95 % bound
        (`analysis.updating.severity`); None with the heights not updated (and then the other
        ``anomaly_*`` / ``span_*`` are None too).
    anomaly_position_m, anomaly_position_std_m : float or None
        Centroid of the excess compliance over the anomaly's region, and its standard
        deviation, m; NaN when none is detected.
    anomaly_compliance_m, anomaly_compliance_std_m : float or None
        Excess compliance ``integral (EI_ref / EI - 1) dx`` over the region, and its standard
        deviation, m.
    span_compliance_m, span_compliance_std_m : float or None
        The same over the whole span the modes determine (the detection's statistic), m.
    anomaly_region_m : ndarray, shape (2,), m, or None
        The region (first and last element centre).
    anomaly_reason : str or None
        The detection test's outcome in words.
    """

    stage: ClassVar[str] = "update"

    element_centres: np.ndarray
    height: np.ndarray
    E: np.ndarray
    iterations: int
    stop_reason: str
    cost_history: np.ndarray
    frequencies_updated: np.ndarray
    frequencies_measured: np.ndarray
    mac_matrix_initial: np.ndarray
    mac_matrix_final: np.ndarray
    mac_initial: np.ndarray
    mac_final: np.ndarray
    fe_positions: np.ndarray
    fe_shapes: np.ndarray
    E_global: float
    E_global_std: float | None = absent_when_none()
    height_std: np.ndarray | None = absent_when_none()
    E_std: np.ndarray | None = absent_when_none()
    localisation_height: np.ndarray | None = absent_when_none()
    localisation_iterations: int | None = absent_when_none()
    localisation_stop_reason: str | None = absent_when_none()
    support: np.ndarray | None = absent_when_none()
    height_resolution_m: np.ndarray | None = absent_when_none()
    anomaly_detected: bool | None = absent_when_none()
    anomaly_position_m: float | None = absent_when_none()
    anomaly_position_std_m: float | None = absent_when_none()
    anomaly_compliance_m: float | None = absent_when_none()
    anomaly_compliance_std_m: float | None = absent_when_none()
    span_compliance_m: float | None = absent_when_none()
    span_compliance_std_m: float | None = absent_when_none()
    anomaly_region_m: np.ndarray | None = absent_when_none()
    anomaly_reason: str | None = absent_when_none()


#: The update's routes, in the order the report shows them.
ROUTES = ("camera", "accelerometer")


@dataclasses.dataclass(frozen=True)
class UpdateOutput(StageOutput):
    """The updating stage's outputs: what both routes share, and each route's update.

    Attributes
    ----------
    accelerometer_positions : ndarray, shape (n_accelerometer_locations,), m
        Locations of the accelerometer route's shapes along the beam (the accelerometers', or
        the roving hammer's hits).
    modes_used : ndarray, shape (n_used,), int
        The identified modes the update used (indices into `EmaOutput.frequencies_hz`).
    suspension_modes : ndarray, shape (n_suspension,), int
        Identified modes found to be rigid-body (suspension) motions (indices).
    fe_initial_frequencies : ndarray, shape (n_fe_modes,), Hz
        Natural frequencies of the nominal (starting) FE model.
    modes_reason : str
        Which modes the update used and why, in words (``"4 elastic modes paired by MAC >= 0.8
        (2 suspension modes left out)"``; the modes left out with their best MAC).
    camera : RouteUpdate or None
        The update to the camera's modes; None when ``updating.routes`` leaves it out.
    accelerometer : RouteUpdate or None
        The update to the accelerometers' modes; None when ``updating.routes`` leaves it out.
    """

    stage: ClassVar[str] = "update"

    accelerometer_positions: np.ndarray
    modes_used: np.ndarray
    suspension_modes: np.ndarray
    fe_initial_frequencies: np.ndarray
    modes_reason: str
    camera: RouteUpdate | None = absent_when_none()
    accelerometer: RouteUpdate | None = absent_when_none()

    @property
    def routes(self) -> dict[str, RouteUpdate]:
        """The routes that ran, camera first: route name -> its update."""
        found = {name: getattr(self, name) for name in ROUTES}
        return {name: route for name, route in found.items() if route is not None}


@dataclasses.dataclass(frozen=True)
class StageOutputs:
    """The outputs of the stages that have run so far (None: not run yet).

    Attributes
    ----------
    dic : DicOutput or None
        The DIC stage's.
    frf : FrfOutput or None
        The FRF stage's.
    ema : EmaOutput or None
        The hybrid EMA's.
    update : UpdateOutput or None
        The model update's.
    """

    dic: DicOutput | None = None
    frf: FrfOutput | None = None
    ema: EmaOutput | None = None
    update: UpdateOutput | None = None

    #: Stage name -> the class of its outputs.
    TYPES: ClassVar[dict[str, type[StageOutput]]] = {}

    def with_stage(self, name: str, output: StageOutput) -> StageOutputs:
        """These outputs with stage `name`'s set to `output`.

        Parameters
        ----------
        name : str
            One of `STAGE_NAMES`.
        output : StageOutput
            That stage's outputs.

        Returns
        -------
        StageOutputs
            A new instance (this one is frozen).
        """
        changes: dict[str, Any] = {name: output}
        return dataclasses.replace(self, **changes)

    def trees(self) -> dict[str, dict[str, Any]]:
        """Stage name -> outputs tree (`StageOutput.to_tree`) of every stage that has run.

        Returns
        -------
        dict
            In the order the stages run.
        """
        return {name: output.to_tree() for name in STAGE_NAMES
                if (output := getattr(self, name)) is not None}


StageOutputs.TYPES.update(dic=DicOutput, frf=FrfOutput, ema=EmaOutput, update=UpdateOutput)


def output_from_tree(name: str, tree: Mapping[str, Any]) -> StageOutput:
    """Stage `name`'s outputs from their stored tree.

    Parameters
    ----------
    name : str
        One of `STAGE_NAMES`.
    tree : mapping
        As `drivers.session.read_tree` reads it.

    Returns
    -------
    StageOutput
        The stage's dataclass.

    Raises
    ------
    OutputsMismatch
        When the tree does not make it.
    """
    return StageOutputs.TYPES[name].from_tree(tree)



def needed(output: O | None, name: str) -> O:
    """`output`, which the caller needs: an earlier stage's outputs.

    Parameters
    ----------
    output : StageOutput or None
        An attribute of a `StageOutputs` (``done.dic``).
    name : str
        The stage's name, for the message.

    Returns
    -------
    StageOutput
        `output` itself.

    Raises
    ------
    AnalysisError
        When it is None: that stage has not run (a stage called out of order).
    """
    if output is None:
        raise AnalysisError(f"the {name} stage's outputs are needed but that stage has not run")
    return output
