"""The virtual lab: one true structure, one hammer hit, seen by every simulated device.

A `VirtualLab` is made from the ``sim:`` section. The simulated camera, DAQ
and trigger of one test all hold the same instance, so they see the same hit.
Time is measured from the trigger: the trigger fires when the hammer's force
crosses the trigger level (t = 0), and the camera and the DAQ both sample on
that time base (sample i of the DAQ is at ``(i - trigger_index) / rate``,
frame k at ``(k - trigger_frame) / fps``), as a shared hardware trigger makes
them.

Sign conventions: the hammer pushes along the beam's +y, the accelerometers
measure along +y; x runs from the beam's left end.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from fullfield.drivers.config import from_mapping
from fullfield.drivers.errors import ArgumentError, DriverError
from fullfield.sim.config import SimConfig
from fullfield.sim.response import Pulse, hammer_force, modal_response
from fullfield.sim.structure import ModalModel, TrueStructure, build_structure, modal_model

__all__ = ["STREAMS", "VirtualLab"]

#: Independent random streams of the lab, each derived from the seed alone, so
#: that the same seed gives the same speckle pattern, DAQ noise, camera noise and
#: light flicker whatever else a test does. New streams go at the end: stream i
#: is the seed's i-th spawned child whatever the number of streams, so adding one
#: leaves the others' numbers unchanged.
STREAMS = ("speckle", "daq", "camera", "illumination")

# Resolution of the trigger's look at the force line when counting hits, s.
_HIT_SCAN_STEP = 1e-6


class VirtualLab:
    """The true structure and the hit of one simulated test.

    Parameters
    ----------
    config : SimConfig, mapping or None
        The ``sim:`` section (None: the paper's experiment, all defaults).

    Raises
    ------
    ConfigError
        When the section is invalid.
    """

    def __init__(self, config: SimConfig | Mapping[str, Any] | None = None) -> None:
        self.config: SimConfig = from_mapping(SimConfig, config, "sim")
        self.structure: TrueStructure = build_structure(self.config)
        self.modes: ModalModel = modal_model(self.structure, self.config)
        self._gain = self.modes.deflection(np.array([self.config.hammer.position]))[:, 0]
        self.pulses: tuple[Pulse, ...] | None = None
        self.trigger_level: float | None = None
        self.armed: set[str] = set()
        self.armed_at_hit: frozenset[str] = frozenset()

    # -- randomness ----------------------------------------------------------
    def rng(self, stream: str) -> np.random.Generator:
        """A fresh generator for `stream` (one of `STREAMS`), seeded from the lab's seed only.

        Parameters
        ----------
        stream : str
            ``"speckle"``, ``"daq"``, ``"camera"`` or ``"illumination"`` (the camera's
            random light flicker, ``camera.flicker``); each call gives a new generator at
            the start of that stream's sequence.

        Returns
        -------
        numpy.random.Generator
            A new generator on the stream's child of ``SeedSequence(seed)``.

        Raises
        ------
        ArgumentError
            When `stream` is not one of `STREAMS`.
        """
        if stream not in STREAMS:
            raise ArgumentError(f"unknown random stream {stream!r}; streams: {', '.join(STREAMS)}")
        seq = np.random.SeedSequence(self.config.seed).spawn(len(STREAMS))[STREAMS.index(stream)]
        return np.random.default_rng(seq)

    # -- the hit -------------------------------------------------------------
    def hit_pulses(self, level: float) -> tuple[Pulse, ...]:
        """The hammer's pulses on the trigger's time base, for a trigger `level` in N.

        The first pulse starts before t = 0 by the time its force takes to
        reach `level`.

        Parameters
        ----------
        level : float
            Trigger level, N; must lie strictly between 0 and ``sim.hammer.peak``.

        Returns
        -------
        tuple of Pulse
            The hit, and a second pulse (``sim.hammer.double_hit``'s delay later, its
            ratio of the peak) for a double hit; start times s from the trigger.

        Raises
        ------
        DriverError
            When the hit never reaches `level` (the trigger would never fire).
        """
        h = self.config.hammer
        if not 0 < level < h.peak:
            raise DriverError(
                f"sim trigger: level {level} N is never crossed by the hit of peak {h.peak} N; "
                "lower trigger.level or raise sim.hammer.peak"
            )
        start = -h.width / math.pi * math.asin(level / h.peak)
        pulses = [Pulse(start, h.peak, h.width)]
        if h.double_hit is not None:
            pulses.append(Pulse(start + h.double_hit.delay, h.peak * h.double_hit.ratio, h.width))
        return tuple(pulses)

    def arm(self, role: str) -> None:
        """Note that the device of `role` is armed (it will see the next hit).

        Parameters
        ----------
        role : str
            The device's role: ``"camera"``, ``"daq"`` or ``"trigger"``.
        """
        self.armed.add(role)

    def disarm(self, role: str) -> None:
        """Note that the device of `role` no longer waits for a hit.

        Parameters
        ----------
        role : str
            The device's role: ``"camera"``, ``"daq"`` or ``"trigger"``
            (harmless when it was not armed).
        """
        self.armed.discard(role)

    def fire(self, level: float) -> None:
        """The hammer hits; the trigger fires at `level` N. Devices armed now see the hit.

        Parameters
        ----------
        level : float
            Trigger level, N (0 < level < ``sim.hammer.peak``); t = 0 is when
            the first pulse's force rises through it.
        """
        self.pulses = self.hit_pulses(level)
        self.trigger_level = float(level)
        self.armed_at_hit = frozenset(self.armed)

    @property
    def fired(self) -> bool:
        """True once the hammer has hit (`fire` was called)."""
        return self.pulses is not None

    def require_hit(self, role: str, timeout: float) -> tuple[Pulse, ...]:
        """The pulses of the hit that the device of `role` saw.

        Parameters
        ----------
        role : str
            The device's role (``"camera"``, ``"daq"``), named in the errors.
        timeout : float
            The device's wait timeout, s; only quoted in the error (the sim
            hit is immediate, nothing waits).

        Returns
        -------
        tuple of Pulse
            The hit's pulses (`pulses`), start times s from the trigger.

        Raises
        ------
        DriverError
            When no hit happened (the trigger was not armed) or the device was
            not armed when it happened.
        """
        if self.pulses is None:
            raise DriverError(
                f"sim {role}: no trigger within {timeout} s; the sim hammer hits when the trigger "
                "is armed and waited for (arm and wait the trigger first)"
            )
        if role not in self.armed_at_hit:
            raise DriverError(f"sim {role}: was not armed when the trigger fired; arm it before the trigger")
        return self.pulses

    def hit_times(self, window: float) -> tuple[float, ...]:
        """Times (s, from the trigger) at which the force rises through the trigger level.

        The trigger's double-hit check: it scans the force line for `window`
        seconds after the trigger at 1 us resolution.

        Parameters
        ----------
        window : float
            Time after the trigger searched for further hits, s.

        Returns
        -------
        tuple of float
            0.0 for the trigger, then each later rise; empty before any hit.
        """
        if self.pulses is None or self.trigger_level is None:
            return ()
        start = self.pulses[0].start
        t = np.arange(start, window + _HIT_SCAN_STEP, _HIT_SCAN_STEP)
        above = hammer_force(self.pulses, t) >= self.trigger_level
        rises = np.flatnonzero(above[1:] & ~above[:-1]) + 1
        times = [0.0] + [float(t[i]) for i in rises if t[i] > _HIT_SCAN_STEP]
        return tuple(times)

    # -- the response ----------------------------------------------------------
    def force(self, t: np.ndarray) -> np.ndarray:
        """Hammer force at times `t` (s from the trigger).

        Parameters
        ----------
        t : numpy.ndarray, shape (n_t,)
            Times from the trigger, s.

        Returns
        -------
        numpy.ndarray, shape (n_t,), float64
            The sum of the hit's pulses, N (0 outside them).

        Raises
        ------
        DriverError
            When there has been no hit yet.
        """
        return hammer_force(self._pulses(), np.asarray(t, dtype=float))

    def modal_coordinates(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        """Modal coordinates (or derivatives) at times `t`, shape (n_modes, n_t).

        Parameters
        ----------
        t : numpy.ndarray, shape (n_t,)
            Times from the trigger, s.
        derivative : {0, 1, 2}
            Time derivative: coordinates (0), their velocities (1) or
            accelerations (2), per second to that power.

        Returns
        -------
        numpy.ndarray, shape (n_modes, n_t), float64
            q of each mode of `modes` (sqrt(kg) m), or its derivative (per s, per s^2).

        Raises
        ------
        DriverError
            When there has been no hit yet.
        """
        m = self.modes
        return modal_response(m.frequencies, m.damping, self._gain, self._pulses(),
                              np.asarray(t, dtype=float), derivative)

    def displacement(self, x: np.ndarray, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        """Deflection (derivative 0, m), velocity (1) or acceleration (2) at positions `x`.

        Parameters
        ----------
        x : numpy.ndarray, shape (n_x,)
            Positions along the beam, m.
        t : numpy.ndarray, shape (n_t,)
            Times from the trigger, s.
        derivative : {0, 1, 2}
            Time derivative: deflection (0, m), velocity (1, m/s) or
            acceleration (2, m/s^2), along +y.

        Returns
        -------
        numpy.ndarray, shape (n_x, n_t)
            The response at each position (rows) and time (columns).
        """
        return self.modes.deflection(np.asarray(x, float)).T @ self.modal_coordinates(t, derivative)

    def _pulses(self) -> tuple[Pulse, ...]:
        if self.pulses is None:
            raise DriverError("virtual lab: there has been no hit yet (fire the trigger first)")
        return self.pulses

    # -- ground truth ----------------------------------------------------------
    def truth(self) -> dict[str, Any]:
        """The true parameters of the test, for /truth of the session file.

        Returns
        -------
        dict
            Plain values and arrays: ``E`` (= ``E_global``, the true beam's
            modulus outside any soft zone, Pa), ``frequencies_hz`` and
            ``damping_ratio`` of the elastic modes, ``element_centres``,
            ``element_E`` and ``element_height`` of the fine true beam (m, Pa,
            m), ``notch`` / ``soft_zone`` / ``suspension`` parameters, ``modes``
            (every simulated mode: frequencies, damping, kinds, deflection at
            the true beam's nodes), the hammer's pulses and the seed.

            The notches: ``notches`` always, a mapping ``{"0": {...}, "1": {...}}``
            with one entry per notch in the order of ``sim.notch`` (stored as the
            groups /truth/notches/0, /1, ...; read them in order with
            ``sorted(group, key=int)``), each with ``position``, ``width``,
            ``depth`` (m) and ``sides``; empty (an empty group) when there is no
            notch. ``notch`` (the same four values) only when there is exactly one
            notch, as before several were possible. ``soft_zone`` holds
            ``start``, ``end`` (m), ``E`` (Pa: inside a sharp zone, at the centre
            of a smooth one) and ``profile`` (``sharp`` or ``smooth``).
        """
        c = self.config
        s = self.structure
        m = self.modes
        truth: dict[str, Any] = {
            "seed": c.seed,
            "beam": {
                "length": c.beam.length, "height": c.beam.height, "width": c.beam.width,
                "E": c.beam.E, "density": c.beam.density, "poisson": c.beam.poisson,
                "shear_coefficient": c.beam.shear_coefficient, "theory": c.beam.theory,
                "n_elements": c.beam.n_elements,
                "point_mass_positions": np.array([p.position for p in c.beam.point_masses]),
                "point_mass_masses": np.array([p.mass for p in c.beam.point_masses]),
                "total_mass": s.beam.total_mass,
            },
            "E_global": c.beam.E,
            "E": c.beam.E,
            # The elastic modes alone (what the EMA must find), Hz and ratios.
            "frequencies_hz": m.frequencies[m.elastic],
            "damping_ratio": m.damping[m.elastic],
            "element_centres": s.element_centres,
            "element_E": s.element_E,
            "element_height": s.element_height,
            "modes": {
                "frequencies": m.frequencies,
                "damping": m.damping,
                "kinds": ",".join(m.kinds),
                "node_positions": s.beam.node_positions,
                "deflection": s.beam.deflection_at(m.shapes, s.beam.node_positions),
            },
            "max_frequency": c.max_frequency,
            "band": c.band,
        }
        notches = [{"position": n.position, "width": n.width, "depth": n.depth, "sides": n.sides}
                   for n in c.notches]
        if len(notches) == 1:
            truth["notch"] = dict(notches[0])
        truth["notches"] = {str(i): n for i, n in enumerate(notches)}
        if c.soft_zone is not None:
            truth["soft_zone"] = {"start": c.soft_zone.start, "end": c.soft_zone.end, "E": c.soft_zone.E,
                                  "profile": c.soft_zone.profile}
        if c.suspension is not None:
            truth["suspension"] = {"positions": np.array(c.suspension.positions),
                                   "stiffness": c.suspension.stiffness, "damping": c.suspension.damping}
        hammer = {"position": c.hammer.position, "peak": c.hammer.peak, "width": c.hammer.width}
        if self.pulses is not None:
            hammer["pulse_starts"] = np.array([p.start for p in self.pulses])
            hammer["pulse_peaks"] = np.array([p.peak for p in self.pulses])
            hammer["trigger_level"] = self.trigger_level
        truth["hammer"] = hammer
        return truth
