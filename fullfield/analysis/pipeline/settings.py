"""The analysis config: every choice of the stages of ``analyze``, validated.

The defaults are the paper's choices for its real experiment: camera shapes
square-weighted, accelerometer shapes unitary, every element's height plus one
global Young's modulus updated; the band and the modes come from the data (every
mode the record resolves, where the paper took the first three). A YAML file
overrides any key; ``--set section.key=value`` overrides one from the
command line.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import yaml

from fullfield.analysis.dic.distributed import validate_address
from fullfield.drivers.limits import MAX_ELEMENTS
from fullfield.drivers.config import brief, dump_yaml, from_mapping, load_yaml, safe_load, to_mapping
from fullfield.drivers.errors import ConfigError

__all__ = [
    "AnalysisSettings", "DicSettings", "EmaSettings", "FrfSettings", "ReportSettings", "UpdateSettings",
    "parse_settings", "section_dict", "settings_yaml",
]


def _check(section: str, obj: Any, rules: dict[str, tuple[Any, str]]) -> None:
    """Refuse a settings value out of its range, naming the key and the range allowed.

    `rules` maps a field to ``(test, allowed)``: ``test(value)`` is true for a usable value and
    ``allowed`` says which values are, in words.
    """
    for name, (test, allowed) in rules.items():
        value = getattr(obj, name)
        try:
            ok = bool(test(value))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ConfigError(f"analysis.{section}.{name} must be {allowed}, got {value!r}")


def _positive(value: Any) -> bool:
    return value > 0


def _roi(value: Any) -> bool:
    return value == "auto" or (len(value) == 4 and value[0] >= 0 and value[1] >= 0 and value[2] > 0 and value[3] > 0)


def _subset(value: Any) -> bool:
    return value == "auto" or (all(v >= 3 for v in value) if isinstance(value, list) else value >= 3)


@dataclass(frozen=True)
class DicSettings:
    """Subset tracking on the video.

    ``roi`` is ``[row0, col0, height, width]`` of the beam's face in px, or
    ``"auto"`` to find the bright face on the dark background. Points sit in
    up to ``rows`` rows across the face, ``step`` px apart along it; the rows
    of a column are averaged into one location (the paper averages 8 rows).
    ``subset`` is a side in px (square), ``[height, width]``, or ``"auto"``:
    subsets ``subset_width`` px long and as high as fits inside the face with
    the interpolant's taps and ``edge_margin`` px of motion (at most 31). The
    face's edges on the dark background are the strongest features of the
    image, and subsets that hold them follow the interpolant's error at the
    edges rather than the speckles; long subsets recover the pixel count
    (the noise) of the paper's 31 x 31 that a 29 px face has no room for.

    Attributes
    ----------
    roi : [row0, col0, height, width] or "auto"
        Region of the subset centres, px; ``"auto"``: centres inside the face that
        ``analysis.dic.find_face`` finds, ``edge_margin`` px in from its edges; on a face tilted
        in the image, each column's centres follow its axis line (``analysis.dic.face_grid``).
    subset : int, [height, width] or "auto"
        Subset side in px (odd), a rectangle's rows and columns (odd each), or ``"auto"``
        (see above).
    subset_width : int
        Columns (px, odd) of an ``"auto"`` subset.
    edge_margin : int
        Motion allowance, px, between an ``"auto"`` subset (and, with ``roi`` ``"auto"``, every
        subset) and the face's edges.
    step : int
        Spacing of the points along the beam, px (columns).
    rows : int
        Rows of points across the face; with a given ``roi``, its height divided by ``rows``
        is the row step.
    reference : int
        Index of the reference frame (zero displacement).
    max_iterations : int
        Gauss-Newton steps per point and frame (``track``'s ``max_iter``, 1 to 255).
    tolerance : float
        Gauss-Newton step, px, that ends the iteration (``track``'s ``tol``).
    beam_left_px : float or "auto"
        Image column of the beam's left end, px: positions along the beam are measured from
        it; ``"auto"``: the face's left edge (on a tilted face, the column where the left end
        crosses the face's axis line; positions are measured along that line).
    chunk_frames : int or None
        Frames read and tracked per chunk; None: about 2 MB of coefficients.
    scheduler : str or None
        A Dask scheduler's address (``tcp://HOST:8786``): track on its workers, the points in
        blocks (`analysis.dic.distributed`; the workers must see the video at the same path).
        None: on this machine. Where the tracking runs does not change its result, so it is
        not part of the stage's cache key.
    direction : "auto", "y" or null
        ``track``'s ``direction``: ``"auto"`` (default) tracks each subset in 2-D where its
        texture fixes both directions and along the image axis it fixes where it does not (an
        edge, stripes along the beam); ``"y"``: every subset along the image's rows only (the
        bending direction of a level beam); null: 2-D only (one-directional subsets refused).
        The chain needs the deflection only, so a subset tracked along y is a full result.
    criterion : "znssd" or "ssd"
        ``track``'s ``criterion``: ``"znssd"`` (default), blind to changes of the light
        (drift, flicker, a lamp at mains frequency); ``"ssd"``, the plain SSD: up to a third
        less noise on subsets that hold a single edge, under a light that does not change; a
        change of light reads as motion (docs/offline.md).
    points : "auto", "grid" or "texture"
        Where the subsets go: ``"grid"``, the rows of points of ``roi``; ``"texture"``, at
        every ``step`` px along the beam, the ``rows`` subsets (at most) with the least noisy
        vertical displacement among those that straddle or lie inside the face
        (``analysis.dic.texture_points``: edges, natural texture); ``"auto"`` (default): the
        grid, unless most of its subsets have no texture (a face without speckle), then
        ``"texture"``.
    memory_mb : float
        The stage's record-long outputs (deflection and axial motion, 16 B per location and
        frame) stay in memory up to this many MB (default 64); a longer recording's are
        written to the output's ``.cache/records`` chunk by chunk as the tracking goes, and
        read back by blocks (the FRF stage, the stage cache, ``results.h5``), so the memory
        does not grow with the recording's length. Where they live does not change them: not
        part of the stage's cache key.
    """

    roi: list[int] | Literal["auto"] = "auto"
    subset: int | list[int] | Literal["auto"] = "auto"
    subset_width: int = 61
    edge_margin: int = 6
    step: int = 4
    rows: int = 3
    reference: int = 0
    max_iterations: int = 20
    tolerance: float = 1e-2  # px of the last Gauss-Newton step; the error left is of order tol^2
    beam_left_px: float | Literal["auto"] = "auto"
    chunk_frames: int | None = None  # frames per read; None: about 2 MB
    scheduler: str | None = None
    direction: Literal["auto", "y"] | None = "auto"
    criterion: Literal["znssd", "ssd"] = "znssd"
    points: Literal["auto", "grid", "texture"] = "auto"
    memory_mb: float = 64.0

    def __post_init__(self) -> None:
        _check("dic", self, {
            "roi": (_roi, "auto or [row0, col0, height, width] with row0, col0 >= 0 and height, width > 0 px"),
            "subset": (_subset, "auto or a subset size (or [height, width]) of at least 3 px"),
            "subset_width": (lambda v: v >= 3, "at least 3 px"),
            "edge_margin": (lambda v: v >= 0, ">= 0 px"),
            "step": (lambda v: v >= 1, "at least 1 px"),
            "rows": (lambda v: v >= 1, "at least 1"),
            "reference": (lambda v: v >= 0, "a frame index >= 0"),
            "max_iterations": (lambda v: v >= 1, "at least 1"),
            "tolerance": (_positive, "> 0 px"),
            "beam_left_px": (lambda v: v == "auto" or v >= 0, "auto or >= 0 px"),
            "chunk_frames": (lambda v: v is None or v >= 1, "null or at least 1 frame"),
            # validate_address raises its own one-line ConfigError, saying what is wrong with the address
            "scheduler": (lambda v: v is None or bool(validate_address(v, "analysis.dic.scheduler")),
                          "null or a scheduler address such as tcp://HOST:8786"),
            "memory_mb": (lambda v: v >= 0, ">= 0 MB"),
        })


@dataclass(frozen=True)
class FrfSettings:
    """FRF estimation: band, windows and which channel is the force.

    Attributes
    ----------
    band_hz : (float, float) or "auto"
        Lines kept, Hz (inclusive); the upper limit must lie below the camera's Nyquist
        frequency. ``"auto"`` (default): from the data, 0 Hz up to where the hammer's force
        has fallen 20 dB below its low-frequency level (the force channel's autospectrum over
        the analysed window, force- and exponential-windowed as the FRFs are; the level is the
        median over the lines of the lowest 10 % of the band, 0 Hz left out), and at most 0.8
        times the slowest channel's Nyquist frequency (the camera's ``fps / 2``; never above the
        DAQ's): `analysis.modal.usable_band`. The band used and why are kept with the FRFs
        (``band_hz``, ``band_reason``).
    force_channel : str or "auto"
        Name of the DAQ channel that holds the force; ``"auto"``: the first channel of kind
        ``"force"``.
    force_window : {"auto", "none"}
        ``"auto"``: a tapered rectangular window around the hammer pulse
        (``analysis.modal.force_window``); ``"none"``: the force as recorded.
    exponential_decay_s : float or None
        Time constant ``tau`` of an exponential window on force and responses, s (decay rate
        ``1 / tau``, removed again from the identified damping); None: no window.
    """

    band_hz: tuple[float, float] | Literal["auto"] = "auto"
    force_channel: str | Literal["auto"] = "auto"
    force_window: Literal["auto", "none"] = "auto"
    exponential_decay_s: float | None = None  # time constant of an exponential window, s

    def __post_init__(self) -> None:
        _check("frf", self, {
            "band_hz": (lambda v: v == "auto" or 0 <= v[0] < v[1], "auto or [low, high] Hz with 0 <= low < high"),
            "exponential_decay_s": (lambda v: v is None or v > 0, "null or > 0 s"),
        })


@dataclass(frozen=True)
class EmaSettings:
    """LSCF pole estimation and automatic selection; LSFD shapes.

    Attributes
    ----------
    max_order : int
        Highest LSCF model order of the stabilisation chart (capped at the band's lines
        minus 2).
    approx_frequencies_hz : list of float or None
        Where to pick poles, Hz (``analysis.modal.select_poles``' ``approx_frequencies``);
        None: the automatic selection.
    min_frequency_hz : float
        Lower end of the band searched for poles, Hz.
    lsfd_start_fraction : float
        LSFD fits from this fraction of the lowest selected pole's frequency up.
    residuals : bool
        Fit the LSFD's lower and upper residuals.
    refine_poles : {"local", "global", "none"}
        Refine the selected poles by nonlinear least squares on the accelerometers' FRFs
        (`analysis.modal.refine_poles`): LSCF's linearised fit biases the damping of lightly
        damped modes, and the refinement gives each pole's uncertainty. ``"none"``: the LSCF
        poles as selected.
    """

    max_order: int = 40
    approx_frequencies_hz: list[float] | None = None
    min_frequency_hz: float = 50.0  # below it: the suspension's bounce and rock modes
    # LSFD starts at this fraction of the lowest selected pole: the suspension's modes below
    # it (lightly damped, not among the poles) would leak into the shapes.
    lsfd_start_fraction: float = 0.5
    residuals: bool = True
    refine_poles: Literal["local", "global", "none"] = "local"

    def __post_init__(self) -> None:
        _check("ema", self, {
            "max_order": (lambda v: v >= 2, "at least 2"),
            "approx_frequencies_hz": (lambda v: v is None or (len(v) > 0 and all(f > 0 for f in v)),
                                      "null or a non-empty list of frequencies > 0 Hz"),
            "min_frequency_hz": (lambda v: v >= 0, ">= 0 Hz"),
            "lsfd_start_fraction": (lambda v: 0 < v < 1, "between 0 and 1 (exclusive)"),
        })


@dataclass(frozen=True)
class UpdateSettings:
    """Sensitivity-based updating of the nominal model.

    Attributes
    ----------
    n_modes : int or "auto"
        Elastic measured modes used. An int: the lowest that many (suspension modes left out).
        ``"auto"`` (default): every identified elastic mode (not a suspension mode: one with at
        least ``analysis.pipeline.stages.RIGID_MAC`` (0.9) of its shape's energy in a rigid-body
        line over the camera's locations) that pairs one to one (the Hungarian
        assignment of `analysis.updating.pair_modes`) with a mode of the nominal model at a MAC
        of at least `mac_threshold`, the shapes compared as the camera route compares them
        (averaged over the subsets, without their rigid-body line where ``rigid_free``); the
        identified modes all lie in the FRFs' band (``frf.band_hz``); the rule is
        `analysis.pipeline.stages.paired_modes`. Where the lowest elastic mode pairs with
        none, or fewer than half of them pair, the model is not the structure measured and the
        analysis is refused. Which modes and why is kept with the update (``modes_reason``).
    parameters : list of {"E", "height", "E_global"}
        What is updated (``analysis.updating.update``'s ``parameters``).
    n_elements : int or None
        Elements of the FE model; None: the structure's own (``beam_from_spec``).
    theory : {"euler", "timoshenko"} or None
        Beam theory of the FE model; None: the structure's own.
    weighting : {"unitary", "absolute", "square"}
        Weighting of the camera's shape residuals.
    accelerometer_weighting : {"unitary", "absolute", "square"}
        Weighting of the accelerometers' (or the roving hits') shape residuals.
    normalisation : {"relative", "global"}
        Shape residual normalisation (``UpdateOptions.normalisation``).
    regularisation : {"paper", "gcv", "lcurve", "smooth", "tv"} or float
        Tikhonov weight of the steps (``UpdateOptions.regularisation``).
    prior : float
        Weight, relative to the Tikhonov one, of the prior holding each element's parameter
        near nominal (``UpdateOptions.prior``).
    eigenvalue_weight : float
        Factor on the paper's eigenvalue weights (``MeasuredModes.eigenvalue_weight``).
    mode_weighting : {"noise", "equal"}
        ``"noise"``: each camera shape's weights times the reciprocal of its noise variance
        (the LSFD fit's, median over the locations) relative to the least noisy shape's, so a
        higher mode seen with less force counts for what it is worth; ``"equal"``: every mode
        as the weighting makes it (``MeasuredModes.mode_weights``).
    model_subset_window : bool
        Average the model's deflections over each DIC subset's length along the beam
        (``MeasuredModes.window``) for the camera route.
    rigid_free : bool
        Compare the camera's shapes with the model's orthogonally to rigid-body motion
        (``MeasuredModes.rigid_free``): suspension motion leaking into the shapes is ignored.
        Free-free models only: a model held at an end has no rigid motion to leave out.
    stop : {"cost", "discrepancy", "iterations"}
        Stopping rule (``UpdateOptions.stop``); ``"discrepancy"`` uses the camera shapes' noise
        from the LSFD fit (``ModeShapes.std``; the camera route only, the accelerometer route
        then stops by ``"cost"``).
    tolerance : float
        Relative cost decrease below which ``"cost"`` stops.
    discrepancy_factor : float
        ``"discrepancy"`` stops when the cost is at most this times the noise's expected cost.
    smoothness : float
        Weight of the ``"smooth"`` and ``"tv"`` priors relative to the Tikhonov weight
        (``UpdateOptions.smoothness``).
    nominal_section : bool
        Hold the updated heights' median (off the free ends) at the nominal height, the global
        modulus taking the square of the factor after every step: the bending modes determine
        ``E h^2`` alone (``UpdateOptions.hold_median``).
    anomaly_width_m : float or None
        The anomaly's width along the beam where the user knows it (a saw cut), m: the
        summary then gives the depth that the dip's excess compliance means for a notch that
        wide (``<route>_depth_at_width_m``). The low modes determine the compliance, not the
        width and the depth apart.
    refine : {"none", "anomalies"}
        ``"anomalies"``: localise, then quantify. The update above locates the anomalies
        (``analysis.updating.anomaly_support`` on its heights); a second update, from the nominal
        model, holds the elements outside them at nominal (a prior of weight ``refine_hold``) and
        frees those inside. Both profiles are kept (``localisation_height`` and ``height``).
    refine_hold : float
        Prior weight, relative to the Tikhonov one, on the elements outside the anomalies.
    refine_fraction : float
        An anomaly's smoothed reduction must exceed this fraction of the deepest one.
    refine_pad_m : float
        Length added on each side of every anomaly found, m.
    refine_significance : float
        ... and exceed this many robust standard deviations of the profile's own scatter.
    max_iterations : int
        Most update steps.
    mac_threshold : float
        Smallest MAC of a measured-numerical pair.
    routes : list of {"camera", "accelerometer"}
        The measured sets updated to, each separately, in this order.
    """

    n_modes: int | Literal["auto"] = "auto"
    parameters: list[Literal["E", "height", "E_global"]] = field(default_factory=lambda: ["height", "E_global"])
    n_elements: int | None = None
    theory: Literal["euler", "timoshenko"] | None = None
    weighting: Literal["unitary", "absolute", "square"] = "square"  # of the camera shapes
    accelerometer_weighting: Literal["unitary", "absolute", "square"] = "unitary"
    normalisation: Literal["relative", "global"] = "relative"
    # The defaults below, from regularisation to max_iterations, were chosen over the robustness
    # matrix (benchmarks/robustness.py, docs/accuracy.md), not on one case.
    regularisation: Literal["paper", "gcv", "lcurve", "smooth", "tv"] | float = "tv"
    prior: float = 0.0  # weight (relative to the Tikhonov one) holding each height near nominal
    eigenvalue_weight: float = 10.0  # the updated model then reproduces the measured frequencies
    mode_weighting: Literal["noise", "equal"] = "noise"
    model_subset_window: bool = True  # average the model over each DIC subset's length
    rigid_free: bool = True
    stop: Literal["cost", "discrepancy", "iterations"] = "cost"
    tolerance: float = 1e-3
    discrepancy_factor: float = 1.0
    smoothness: float = 0.1
    nominal_section: bool = True
    anomaly_width_m: float | None = None
    refine: Literal["none", "anomalies"] = "none"
    refine_hold: float = 30.0
    refine_fraction: float = 0.3
    refine_pad_m: float = 0.01
    refine_significance: float = 2.0
    max_iterations: int = 150
    mac_threshold: float = 0.8
    routes: list[Literal["camera", "accelerometer"]] = field(default_factory=lambda: ["camera", "accelerometer"])

    def __post_init__(self) -> None:
        if self.anomaly_width_m is not None and not self.anomaly_width_m > 0:
            raise ConfigError("analysis.updating.anomaly_width_m must be > 0 m (or null), got "
                              f"{self.anomaly_width_m!r}")
        _check("updating", self, {
            "n_modes": (lambda v: v == "auto" or v >= 1, "auto or at least 1"),
            "parameters": (lambda v: len(v) > 0 and len(set(v)) == len(v), "a non-empty list, each kind once"),
            "n_elements": (lambda v: v is None or 2 <= v <= MAX_ELEMENTS, f"null or 2 to {MAX_ELEMENTS} "
                                                                          "(drivers.limits.MAX_ELEMENTS)"),
            "regularisation": (lambda v: isinstance(v, str) or v > 0, "a rule's name or a weight > 0"),
            "prior": (lambda v: v >= 0, ">= 0"),
            "eigenvalue_weight": (_positive, "> 0"),
            "tolerance": (_positive, "> 0"),
            "discrepancy_factor": (_positive, "> 0"),
            "smoothness": (lambda v: v >= 0, ">= 0"),
            "refine_hold": (lambda v: v >= 0, ">= 0"),
            "refine_fraction": (lambda v: 0 < v <= 1, "in (0, 1]"),
            "refine_pad_m": (lambda v: v >= 0, ">= 0 m"),
            "refine_significance": (lambda v: v >= 0, ">= 0"),
            "max_iterations": (lambda v: v >= 0, ">= 0"),
            "mac_threshold": (lambda v: 0 < v <= 1, "in (0, 1]"),
            "routes": (lambda v: len(v) > 0 and len(set(v)) == len(v), "a non-empty list of routes, each once"),
        })


@dataclass(frozen=True)
class ReportSettings:
    """What the report shows.

    Attributes
    ----------
    enabled : bool
        Write ``report.html`` and its figures.
    dpi : int
        Resolution of the report's PNG figures, dots per inch.
    uff : bool
        Also write the camera's and accelerometers' FRFs and shapes as UFF files.
    """

    enabled: bool = True
    dpi: int = 90
    uff: bool = True  # also export FRFs (dataset 58) and shapes (dataset 55) for modal software

    def __post_init__(self) -> None:
        _check("report", self, {"dpi": (lambda v: 20 <= v <= 1200, "between 20 and 1200")})


@dataclass(frozen=True)
class AnalysisSettings:
    """All stages' settings.

    Attributes
    ----------
    dic : DicSettings
        Subset tracking (stage ``dic``).
    frf : FrfSettings
        FRF estimation (stage ``frf``).
    ema : EmaSettings
        Pole estimation and shapes (stage ``ema``).
    updating : UpdateSettings
        Model updating (stage ``update``).
    report : ReportSettings
        Report and UFF export (after the stages).
    """

    dic: DicSettings = field(default_factory=DicSettings)
    frf: FrfSettings = field(default_factory=FrfSettings)
    ema: EmaSettings = field(default_factory=EmaSettings)
    updating: UpdateSettings = field(default_factory=UpdateSettings)
    report: ReportSettings = field(default_factory=ReportSettings)


def parse_settings(text: str = "", source: str = "<analysis config>",
                   overrides: list[str] | None = None) -> AnalysisSettings:
    """Settings from YAML `text` plus ``section.key=value`` `overrides`.

    Parameters
    ----------
    text : str
        YAML of an analysis config (sections ``dic``, ``frf``, ``ema``, ``updating``,
        ``report``); empty: the defaults.
    source : str
        Name of the config (its path) for error messages.
    overrides : list of str, optional
        ``section.key=value`` items (``--set``), the value parsed as YAML, applied after
        ``text``.

    Returns
    -------
    AnalysisSettings
        Every stage's settings, checked (the defaults where `text` and `overrides` say
        nothing).

    Raises
    ------
    ConfigError
        On an unknown section or key, a wrong type, or a malformed override.
    """
    data = load_yaml(text, source) if text else {}
    for item in overrides or []:
        key, sep, value = item.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot or not name:
            raise ConfigError(f"--set {brief(item)}: expected section.key=value, e.g. updating.weighting=unitary")
        try:
            parsed: Any = safe_load(value)
        except yaml.YAMLError as exc:
            raise ConfigError(f"--set {brief(item)}: the value is not valid YAML ({exc})") from None
        sub = data.setdefault(section, {})
        if not isinstance(sub, dict):
            raise ConfigError(f"section {section!r} must be a mapping")
        sub[name] = parsed
    return from_mapping(AnalysisSettings, data, "analysis")


def settings_yaml(settings: AnalysisSettings) -> str:
    """The YAML text of `settings` (what ``analyze --print-config`` shows).

    Parameters
    ----------
    settings : AnalysisSettings
        The settings to write; :func:`parse_settings` reads the text back to equal ones.

    Returns
    -------
    str
        YAML text that `parse_settings` reads back to the same settings.
    """
    return dump_yaml(settings)


def section_dict(settings: AnalysisSettings, name: str) -> dict[str, Any]:
    """One section as a plain dict (the input of a stage's cache key).

    Parameters
    ----------
    settings : AnalysisSettings
        The settings.
    name : {"dic", "frf", "ema", "updating", "report"}
        Section (attribute of `settings`).

    Returns
    -------
    dict
        Setting name -> value of section `name`, as plain YAML types.
    """
    return to_mapping(getattr(settings, name))
