"""The ``sim:`` section of a lab config: the true structure, its anomalies and the hit.

Every key has a default, so an empty section is the paper's real experiment:
a free-free steel beam 500 mm long, 15 mm high and 10 mm wide on two foam
pads, two 4 g accelerometers at 100 and 300 mm, a notch 3 mm deep and 20 mm
wide in the middle (cut on both sides, so the height goes from 15 to 12 mm),
hit at 100 mm by 300 N over 0.25 ms. The paper's figure with the dimensions is not available: the
cross-section here is our choice; the paper's notch was one-sided (use
``sides: top``). The true beam is an `analysis.fe.BeamSpec`, the same description as the
nominal model's (``structure``), with the same keys and defaults; it is stiffer
(E 190 GPa against 180 GPa) and modelled finer (2000 Timoshenko elements).

The dataclasses validate physical sense (positive sizes, positions on the
beam, notches apart) and raise `ConfigError` naming the key.

Anomalies a robustness study varies (each off by default): several notches (``notch`` as a
list), a soft zone with a smooth modulus profile (``soft_zone.profile: smooth``) and a soft,
pendulum-like suspension (a low ``suspension.stiffness``, e.g. 540 N/m per pad: rock and bounce
at 6.7 and 7.0 Hz, with ``damping: 0.005`` ringing through the whole record).
"""
from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from fullfield.analysis.fe import BeamSpec, PointMassSpec
from fullfield.drivers.config import from_mapping
from fullfield.drivers.errors import ConfigError

__all__ = ["DoubleHitConfig", "HammerConfig", "NotchConfig", "SimConfig", "SoftZoneConfig", "SpeckleConfig",
           "SuspensionConfig", "TEXTURES", "default_true_beam"]

#: The face's textures (``sim.speckle.texture``): the painted speckle, or the bare face's edges only.
TEXTURES = ("speckle", "edges")


def default_true_beam() -> BeamSpec:
    """The virtual lab's true beam: the nominal `BeamSpec` but stiffer, finer and instrumented.

    E 190 GPa (the nominal model starts from 180 GPa), 2000 Timoshenko elements (finer than the
    999 of the model that gets updated) and the two 4 g accelerometers at 100 and 300 mm.

    Returns
    -------
    BeamSpec
    """
    return BeamSpec(E=190e9, n_elements=2000,
                    point_masses=[PointMassSpec(0.1, 0.004), PointMassSpec(0.3, 0.004)])


@dataclass
class NotchConfig:
    """A rectangular notch: centre `position` (m from the left end), `width` and `depth` (m).

    Parameters
    ----------
    position : float
        Centre of the notch, m from the beam's left end (default 0.25: the middle of the
        500 mm beam). The whole notch, ``position +- width / 2``, must lie on the beam
        (checked by `SimConfig`).
    width : float
        Length of the notch along the beam, m, > 0 (default 0.020).
    depth : float
        Total depth cut from the section's height, m, > 0 and less than ``sim.beam.height``
        (checked by `SimConfig`; default 0.003: 15 to 12 mm).
    sides : {"both", "top", "bottom"}
        Where the depth is cut. ``both`` (default) cuts depth/2 from the top and from the
        bottom (the neutral axis stays in the middle, as a 1D beam model assumes); ``top``
        or ``bottom`` cuts the whole depth from one side, as in the paper's beam (the beam
        model is the same: only the image differs).
    """

    position: float = 0.25
    width: float = 0.020
    depth: float = 0.003
    sides: Literal["both", "top", "bottom"] = "both"

    def __post_init__(self) -> None:
        _positive(self.width, "sim.notch.width")
        _positive(self.depth, "sim.notch.depth")


@dataclass
class SoftZoneConfig:
    """A zone of reduced Young's modulus from `start` to `end` (m), of modulus `E` (Pa).

    Parameters
    ----------
    start, end : float
        Ends of the zone, m from the beam's left end; `end` must be after `start`, and both
        on the beam, 0 to ``sim.beam.length`` (checked by `SimConfig`).
    E : float
        Young's modulus inside the zone (``sharp``) or at its centre (``smooth``), Pa, > 0.
    profile : {"sharp", "smooth"}
        ``sharp`` (default): the modulus is `E` from `start` to `end` and the beam's
        ``sim.beam.E`` outside, a step at each end. ``smooth``: a raised-cosine dip,
        ``E(x) = E0 - (E0 - E) (1 - cos(2 pi (x - start) / (end - start))) / 2`` on
        [start, end] (E0 = ``sim.beam.E``): E0 at `start` and `end`, `E` at the centre, with
        no step in the modulus or its slope. Either way an element gets the
        compliance-weighted mean of ``1/E(x)`` over its length (exact: the smooth profile's
        integral of 1/E has a closed form), so ``/truth/element_E`` shows the profile.
    """

    start: float
    end: float
    E: float
    profile: Literal["sharp", "smooth"] = "sharp"

    def __post_init__(self) -> None:
        if not self.end > self.start:
            raise ConfigError(f"sim.soft_zone: end ({self.end}) must be after start ({self.start})")
        _positive(self.E, "sim.soft_zone.E")
        if self.profile not in ("sharp", "smooth"):
            raise ConfigError(f"sim.soft_zone.profile must be 'sharp' or 'smooth', got {self.profile!r}")


@dataclass
class SuspensionConfig:
    """Foam pads under the beam: vertical springs of `stiffness` N/m at `positions` m.

    Parameters
    ----------
    positions : list of float
        Where the pads are, m from the beam's left end; at least 2 (a beam on one pad tips
        over), each on the beam, 0 to ``sim.beam.length`` (checked by `SimConfig`; default
        0.112 and 0.388).
    stiffness : float
        Vertical stiffness of each pad, N/m, > 0 (default 16000).
    damping : float
        Modal damping ratio of the bounce and the rock mode, in [0, 1) (default 0.1: foam
        is lossy).

    Notes
    -----
    The pads turn the free beam's two rigid-body modes into a bounce and a rock
    mode of a few tens of Hz (36 and 38 Hz by default: firm foam, 12 % of the
    first bending frequency), with modal damping `damping` (foam is lossy).
    Their frequencies are those of the rigid beam on the springs (the 2 x 2
    problem of its mass, first and second moments of mass (rotary inertia of
    the sections included) and the pads' stiffness): a soft, pendulum-like
    suspension (``stiffness: 540``, ``damping: 0.005``) gives a 6.7 Hz rock
    and a 7.0 Hz bounce that ring through the whole 0.4 s record (5 % decay),
    with up to 11 px of rigid motion in the image (at the left end, the
    hammer hitting at 0.1 m), which the default 72 px view holds.
    Their coupling into the elastic modes is neglected (it would shift the
    bending frequencies by at most 2e-4 relative). The default stiffness and
    the hammer's 300 N make the camera see about 1.8 px of rigid motion and
    0.1 px of bending (0.03-0.05 px per mode below 2 kHz).
    """

    positions: list[float] = field(default_factory=lambda: [0.112, 0.388])
    stiffness: float = 16000.0
    damping: float = 0.1

    def __post_init__(self) -> None:
        if len(self.positions) < 2:
            raise ConfigError("sim.suspension.positions needs at least 2 pads (a beam on one pad tips over)")
        _positive(self.stiffness, "sim.suspension.stiffness")
        if not 0 <= self.damping < 1:
            raise ConfigError(f"sim.suspension.damping must be in [0, 1), got {self.damping}")


@dataclass
class DoubleHitConfig:
    """A second, weaker hit (the hammer bouncing back): `delay` s after the first, `ratio` of its peak.

    Parameters
    ----------
    delay : float
        Time from the start of the first pulse to the start of the second, s, > 0; it must
        exceed the pulse width ``sim.hammer.width`` (checked by `HammerConfig`; default
        0.002).
    ratio : float
        Peak of the second pulse as a fraction of the first's ``sim.hammer.peak``, > 0
        (default 0.3); its width is the first's.
    """

    delay: float = 0.002
    ratio: float = 0.3

    def __post_init__(self) -> None:
        _positive(self.delay, "sim.hammer.double_hit.delay")
        _positive(self.ratio, "sim.hammer.double_hit.ratio")


@dataclass
class HammerConfig:
    """The hit: a half-sine force pulse of `peak` N and `width` s at `position` m, along +y.

    Parameters
    ----------
    position : float
        Where the hammer hits, m from the beam's left end, on the beam, 0 to
        ``sim.beam.length`` (checked by `SimConfig`; default 0.1).
    peak : float
        Peak force of the half-sine pulse, N, > 0 (default 300); a trigger level must lie
        strictly between 0 and it.
    width : float
        Duration of the pulse, s, > 0 (default 0.00025). It depends on the hammer's tip
        (about 0.1-0.3 ms for a steel tip on steel, up to a few ms for a soft rubber tip).
    double_hit : DoubleHitConfig or None
        A second, weaker hit after the first (its delay must exceed `width`); None
        (default): one hit.
    """

    position: float = 0.1
    peak: float = 300.0
    width: float = 0.00025
    double_hit: DoubleHitConfig | None = None

    def __post_init__(self) -> None:
        _positive(self.peak, "sim.hammer.peak")
        _positive(self.width, "sim.hammer.width")
        if self.double_hit is not None and self.double_hit.delay <= self.width:
            raise ConfigError(
                f"sim.hammer.double_hit.delay ({self.double_hit.delay} s) must exceed the pulse width "
                f"({self.width} s): the second hit comes after the first"
            )


@dataclass
class SpeckleConfig:
    """The speckle pattern painted on the beam's face (px in the image) and its lighting.

    Sizes are in px of the camera's image; intensities are fractions of the camera's full
    scale.

    Parameters
    ----------
    grid_step : float
        Distance between neighbouring nodes of the pattern's jittered grid (one speckle per
        node), px, > 0 (default 6.0).
    speckle_size : float
        Mean speckle diameter, px, as the FWHM of its Gaussian, > 0 (default 3.5).
    randomness : float
        Position jitter of each speckle from its node, as a fraction of `grid_step` along
        each axis, in [0, 1] (0 gives a regular grid; default 0.35).
    size_variation : float
        Relative spread of the speckle diameters (uniform in
        ``speckle_size * (1 +- size_variation)``), in [0, 1) (default 0.2).
    background : float
        The lit paint's intensity, fraction of full scale, in [0, 1] (default 0.85).
    contrast : float
        The speckles' darkness: a fully dark speckle is ``background * (1 - contrast)``,
        in [0, 1] (default 0.7).
    dark : float
        Intensity of the black screen behind the beam, fraction of full scale, in [0, 1]
        (default 0.05).
    texture : {"speckle", "edges"}
        What the face shows. ``speckle`` (default): the painted speckle pattern. ``edges``: a
        bare face, uniformly lit at `background` on the `dark` screen, with no speckle (the
        pattern's keys and `contrast` are then unused): its top and bottom edges, its ends and
        the notches' walls, drawn exactly as with speckle, are the only features to track.
    """

    grid_step: float = 6.0
    speckle_size: float = 3.5
    randomness: float = 0.35
    size_variation: float = 0.2
    background: float = 0.85
    contrast: float = 0.7
    dark: float = 0.05
    texture: str = "speckle"

    def __post_init__(self) -> None:
        if self.texture not in TEXTURES:
            close = difflib.get_close_matches(str(self.texture), TEXTURES, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(f"sim.speckle.texture {self.texture!r} is not a texture{hint}; textures: "
                              f"{', '.join(TEXTURES)}")
        _positive(self.grid_step, "sim.speckle.grid_step")
        _positive(self.speckle_size, "sim.speckle.speckle_size")
        for key in ("randomness", "background", "contrast", "dark"):
            if not 0 <= getattr(self, key) <= 1:
                raise ConfigError(f"sim.speckle.{key} must be in [0, 1], got {getattr(self, key)}")
        if not 0 <= self.size_variation < 1:
            raise ConfigError(f"sim.speckle.size_variation must be in [0, 1), got {self.size_variation}")


@dataclass
class SimConfig:
    """The virtual lab: true beam, anomalies, suspension, damping, hammer, speckle and seed.

    Parameters
    ----------
    seed : int
        Seed of the lab's independent random streams (speckle pattern, DAQ noise, camera
        noise): the same seed gives the same test (default 0).
    beam : analysis.fe.BeamSpec
        The true beam before its anomalies, a `BeamSpec` as the nominal model is (its
        ``supports`` must stay free-free: the pads are the ``suspension``; at least 10
        elements); by default `default_true_beam`.
    notch : NotchConfig, list of NotchConfig or None
        The notch (default: `NotchConfig`, 3 mm deep in the middle), or several notches as a
        list (of mappings in a config: ``notch: [{position: 0.15}, {position: 0.35, width:
        0.01}]``, each key defaulting to `NotchConfig`'s); None or an empty list: no notch.
        Notches must not overlap (they may touch); each must lie on the beam and be shallower
        than the beam. Use `notches` to read them as a list.
    soft_zone : SoftZoneConfig or None
        A zone of reduced Young's modulus; None (default): none.
    suspension : SuspensionConfig or None
        The foam pads (default: `SuspensionConfig`); None: a truly free beam, whose two
        rigid-body modes keep zero frequency (it drifts after the hit).
    damping : float or list of float
        The modal damping ratio of every elastic mode, or a list (lowest mode first; the
        last value holds for the modes beyond it); each in (0, 1) (default 0.005).
    max_frequency : float
        Hz, > 0: elastic modes up to it make up the response (default 3800).
    band : float
        Hz, > 0 and at most `max_frequency`: the band the test must resolve; the camera's
        and the DAQ's Nyquist frequencies must exceed it (default 2000).
    hammer : HammerConfig
        The hit (default: `HammerConfig`, 300 N over 0.25 ms at 100 mm).
    speckle : SpeckleConfig
        The speckle pattern on the beam's face and its lighting (default: `SpeckleConfig`).
    """

    seed: int = 0
    beam: BeamSpec = field(default_factory=default_true_beam)
    # NotchConfig | list[NotchConfig] | None, converted by __post_init__ (`_notch_value`). The
    # annotation is Any because drivers.config's union coercion reports a failed arm only as
    # "is not NotchConfig or a list", losing the key (an unknown or bad key of a notch);
    # __post_init__ converts the value itself and names ``sim.notch[.key]`` or
    # ``sim.notch[i].key``.
    notch: Any = field(default_factory=NotchConfig)
    soft_zone: SoftZoneConfig | None = None
    suspension: SuspensionConfig | None = field(default_factory=SuspensionConfig)
    damping: float | list[float] = 0.005
    max_frequency: float = 3800.0
    band: float = 2000.0
    hammer: HammerConfig = field(default_factory=HammerConfig)
    speckle: SpeckleConfig = field(default_factory=SpeckleConfig)

    def __post_init__(self) -> None:
        length = self.beam.length
        self.notch = _notch_value(self.notch)
        if self.beam.supports != "free-free":
            raise ConfigError(f"sim.beam.supports must be free-free (the beam lies on the foam pads of "
                              f"sim.suspension), got {self.beam.supports!r}")
        if self.beam.n_elements < 10:
            raise ConfigError(f"sim.beam.n_elements must be at least 10, got {self.beam.n_elements}")
        keys = ["sim.notch"] if isinstance(self.notch, NotchConfig) else [
            f"sim.notch[{i}]" for i in range(len(self.notches))]
        for key, n in zip(keys, self.notches):
            if n.position - n.width / 2 < 0 or n.position + n.width / 2 > length:
                raise ConfigError(
                    f"{key}: position {n.position} m with width {n.width} m is not on the beam "
                    f"(0 to {length} m)"
                )
            if n.depth >= self.beam.height:
                raise ConfigError(
                    f"{key}.depth ({n.depth} m) must be less than the beam's height ({self.beam.height} m)"
                )
        spans = [(n.position - n.width / 2, n.position + n.width / 2) for n in self.notches]
        for j, (lo_j, hi_j) in enumerate(spans):
            for i, (lo_i, hi_i) in enumerate(spans[:j]):
                if min(hi_i, hi_j) - max(lo_i, lo_j) > _TOUCH:
                    raise ConfigError(
                        f"sim.notch[{j}] ({lo_j:g} to {hi_j:g} m) overlaps sim.notch[{i}] ({lo_i:g} to "
                        f"{hi_i:g} m); notches must not overlap (they may touch): move them apart or merge them"
                    )
        if self.soft_zone is not None:
            _on_beam(self.soft_zone.start, length, "sim.soft_zone.start")
            _on_beam(self.soft_zone.end, length, "sim.soft_zone.end")
        if self.suspension is not None:
            for i, p in enumerate(self.suspension.positions):
                _on_beam(p, length, f"sim.suspension.positions[{i}]")
        _on_beam(self.hammer.position, length, "sim.hammer.position")
        zetas = self.damping if isinstance(self.damping, list) else [self.damping]
        if not zetas or any(not 0 < z < 1 for z in zetas):
            raise ConfigError(f"sim.damping must be ratios in (0, 1), got {self.damping}")
        _positive(self.max_frequency, "sim.max_frequency")
        _positive(self.band, "sim.band")
        if self.band > self.max_frequency:
            raise ConfigError(
                f"sim.band ({self.band} Hz) must not exceed sim.max_frequency ({self.max_frequency} Hz): "
                "the modes in the band must be simulated"
            )

    @property
    def notches(self) -> list[NotchConfig]:
        """The notches as a list: ``[notch]`` for one, the list for several, ``[]`` for none."""
        if self.notch is None:
            return []
        if isinstance(self.notch, NotchConfig):
            return [self.notch]
        return list(self.notch)

    def damping_of(self, n_modes: int) -> list[float]:
        """Damping ratio of each of the `n_modes` lowest elastic modes.

        Parameters
        ----------
        n_modes : int
            Number of elastic modes, lowest first; beyond the length of a `damping` list
            its last value repeats.

        Returns
        -------
        list of float
            `n_modes` damping ratios.
        """
        zetas = self.damping if isinstance(self.damping, list) else [self.damping]
        return [zetas[min(i, len(zetas) - 1)] for i in range(n_modes)]


# Notches closer than this (m) count as touching, not overlapping (rounding of position +- width / 2).
_TOUCH = 1e-12


def _notch_value(value: Any) -> NotchConfig | list[NotchConfig] | None:
    """``sim.notch`` as a `NotchConfig`, a list of them or None, with errors naming the key."""
    if value is None or isinstance(value, NotchConfig):
        return value
    if isinstance(value, Mapping):
        return from_mapping(NotchConfig, value, "sim.notch")
    if isinstance(value, (list, tuple)):
        out = []
        for i, item in enumerate(value):
            where = f"sim.notch[{i}]"
            if item is None:
                raise ConfigError(f"{where}: expected a notch (a mapping of position, width, depth, sides), got null")
            try:
                out.append(from_mapping(NotchConfig, item, where))
            except ConfigError as exc:
                # NotchConfig's own checks name "sim.notch.<key>"; name the item instead.
                raise ConfigError(str(exc).replace("sim.notch.", f"{where}.")) from exc
        return out
    raise ConfigError(
        f"sim.notch: expected a notch (a mapping of position, width, depth, sides), a list of them "
        f"or null, got {type(value).__name__} {value!r}"
    )


def _positive(value: float, where: str) -> None:
    if not value > 0:
        raise ConfigError(f"{where} must be positive, got {value}")


def _on_beam(position: float, length: float, where: str) -> None:
    if not 0 <= position <= length:
        raise ConfigError(f"{where} = {position} m is off the beam (0 to {length} m)")
