"""A roving-hammer test: one hit per listed position into one session file.

The accelerometers stay where they are and the hammer hits each position of
``session.roving.positions`` in turn (the paper's accelerometer experiment
hits 9 points); each hit is one DAQ block. There is no camera. The session
file is an ordinary session of the first hit (``/daq``, ``/trigger``) with
every hit in ``/roving`` (layout in `drivers.session.roving`); `read_roving`
reads them back.

With real devices the devices are made and configured once and re-armed for
each hit (the operator is told where to hit next through `announce`). On the
virtual lab the hammer's position is part of the lab, so each hit gets its
own `sim.lab.VirtualLab` with ``sim.hammer.position`` at that hit, and its own
sim devices. A force channel's position is the hit's position in every
record.

Ctrl-C or a device failure between or during hits stops the test like
`acquire.run.run_test`: the hits already recorded are saved, marked
incomplete, never over an existing file.
"""
from __future__ import annotations

import contextlib
import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fullfield.acquire.config import LabConfig, structure_mapping
from fullfield.acquire.run import Recorded, abort, close_devices, make_shared, open_devices, record_one
from fullfield.drivers.storage.atomic import check_writable
from fullfield.drivers.config import to_mapping
from fullfield.drivers.errors import ConfigError, FullfieldError, StorageError
from fullfield.drivers.records import DaqRecord
from fullfield.drivers.session.roving import read_roving_group, write_session_ext
from fullfield.sim.config import SimConfig
from fullfield.sim.daq import SimDaqSettings

__all__ = [
    "Announce", "RovingSummary", "at_position", "hit_daq_section", "hit_sim_config", "read_roving",
    "run_roving",
]

#: ``announce(index, n_hits, position)`` is called before each hit is waited for.
Announce = Callable[[int, int, float], None]


@dataclass(frozen=True)
class RovingSummary:
    """What a roving test recorded, for the operator.

    Attributes
    ----------
    path : Path
        The session file.
    positions : tuple of float
        Hit positions, m, one per hit.
    channels : tuple of str
        DAQ channel names.
    sample_rate : float
        Hz.
    peak_forces : tuple of float
        Largest absolute force of each hit, N (NaN without a force channel).
    double_hits : tuple of bool
        The trigger's double-hit flag of each hit.
    file_bytes : int
        Size of the session file, bytes.
    """

    path: Path
    positions: tuple[float, ...]
    channels: tuple[str, ...]
    sample_rate: float
    peak_forces: tuple[float, ...]
    double_hits: tuple[bool, ...]
    file_bytes: int

    def lines(self) -> list[str]:
        """The summary as short lines of text.

        Returns
        -------
        list of str
            The session file and its size, the DAQ channels and rate, the number of hits,
            then one line per hit (position m, peak force N, double-hit flag).
        """
        out = [f"session  {self.path}  ({self.file_bytes / 1e6:.1f} MB)",
               f"daq      {len(self.channels)} channels ({', '.join(self.channels)}) at {self.sample_rate:g} Hz",
               f"roving   {len(self.positions)} hits"]
        for i, (x, f, double) in enumerate(zip(self.positions, self.peak_forces, self.double_hits)):
            out.append(f"  hit {i + 1:>2} at x = {x:.3f} m: peak force {f:.1f} N{'  DOUBLE HIT' if double else ''}")
        return out


def run_roving(config: LabConfig, out: str | os.PathLike, *, announce: Announce | None = None,
               command: str | None = None) -> RovingSummary:
    """Record one DAQ block per hit position of ``config.session.roving`` into the session file `out`.

    Parameters
    ----------
    config : LabConfig
        A validated lab config with ``session.roving`` and no camera.
    out : path-like
        The ``.h5`` session file.
    announce : callable, optional
        ``announce(index, n_hits, position_m)`` before each hit is waited for
        (tell the operator where to hit).
    command : str, optional
        The command line, for the provenance.

    Returns
    -------
    RovingSummary

    Raises
    ------
    ConfigError
        Without ``session.roving``, with a camera, or when a device's settings
        are invalid (before anything runs).
    AcquisitionAborted
        On Ctrl-C or a device failure once the first hit is armed; the hits
        recorded so far are saved, marked incomplete.
    """
    roving = config.session.roving
    if roving is None:
        raise ConfigError("run_roving needs session.roving.positions in the lab config")
    if config.camera is not None:
        raise ConfigError("a roving test records no video; set 'camera: null'")
    out = Path(out)
    check_writable(out.parent)    # before the first hit, not after the last
    positions = list(roving.positions)
    per_hit = config.uses_sim()
    # Every hit's lab is validated now, so a bad position fails before the first hit.
    sims = [hit_sim_config(config.sim, x, i) for i, x in enumerate(positions)] if per_hit else []
    recorded = Recorded()
    labs: list[Any] = []
    with contextlib.ExitStack() as stack:
        shared = _hit_shared(sims[0]) if per_hit else make_shared(config, None)
        devices = _open_hit(config, shared, stack, positions[0] if per_hit else None)
        current = Recorded()
        label = f"hit 1/{len(positions)} at x = {positions[0]:g} m"
        try:
            for i, x in enumerate(positions):
                label = f"hit {i + 1}/{len(positions)} at x = {x:g} m"
                current = Recorded(step=f"preparing {label}")
                if per_hit and i > 0:
                    close_devices(stack)  # the previous hit's lab and devices
                    shared = _hit_shared(sims[i])
                    devices = _open_hit(config, shared, stack, x)
                if announce is not None:
                    announce(i, len(positions), x)
                record_one(devices, config.session.timeout, current)
                recorded.hits.append(at_position(current.daq, x))
                recorded.hit_triggers.append(current.trigger)
                recorded.hit_positions.append(x)
                if per_hit:
                    labs.append(shared["sim_lab"])
        except (KeyboardInterrupt, FullfieldError) as exc:
            close_devices(stack)
            recorded.step = f"{label}, {current.step}"
            raise abort(exc, recorded, out, lambda path: _write_roving(
                path, config, recorded, labs, command, complete=False)) from exc
    try:
        path = _write_roving(out, config, recorded, labs, command)
    except StorageError as exc:
        # Every hit is recorded but the folder refuses the file: save it where it can go.
        raise abort(exc, recorded, out, lambda path: _write_roving(path, config, recorded, labs, command),
                    whole=True) from exc
    forces = []
    for hit in recorded.hits:
        rows = hit.of_kind("force")
        forces.append(float(np.max(np.abs(hit.data[rows]))) if rows else float("nan"))
    first = recorded.hits[0]
    return RovingSummary(
        path=path, positions=tuple(positions), channels=tuple(c.name for c in first.channels),
        sample_rate=first.sample_rate, peak_forces=tuple(forces),
        double_hits=tuple(t.double_hit for t in recorded.hit_triggers), file_bytes=path.stat().st_size,
    )


def read_roving(path: str | os.PathLike) -> tuple[np.ndarray, list[DaqRecord]]:
    """The hits of a roving-hammer session file.

    Parameters
    ----------
    path : path-like
        A session file written by `run_roving`.

    Returns
    -------
    positions : numpy.ndarray, shape (n_hits,)
        Hit position of each hit, m from the beam's left end.
    hits : list of DaqRecord, length n_hits
        Each hit's DAQ block, (n_channels, n_samples) in SI units (N, m/s^2),
        time 0 at its trigger; the force channel's position is the hit's.

    Raises
    ------
    FormatError
        When the file is not a session file with a ``/roving`` group.
    """
    positions, hits, _ = read_roving_group(path)
    return positions, hits


def hit_sim_config(sim: SimConfig, position: float, index: int = 0) -> SimConfig:
    """The virtual lab of hit `index`: `sim` with the hammer at `position` m (validated).

    Each hit gets its own seed, derived from ``sim.seed`` and `index`, so the
    sensor noise of two hits is independent (as on a real test) and the same
    config still gives the same file.

    Parameters
    ----------
    sim : SimConfig
        The ``sim:`` section of the lab config.
    position : float
        The hit's position along the beam, m from its left end.
    index : int
        0-based index of the hit, mixed with ``sim.seed`` into its seed.

    Returns
    -------
    SimConfig
        A copy of `sim` with ``hammer.position`` = `position` and the hit's own ``seed``.
    """
    seed = int(np.random.SeedSequence([sim.seed, index]).generate_state(1)[0])
    return dataclasses.replace(sim, seed=seed, hammer=dataclasses.replace(sim.hammer, position=float(position)))


def hit_daq_section(section: dict[str, Any], position: float) -> dict[str, Any]:
    """A ``sim`` DAQ section for a hit at `position`: its force channels measure the hammer there.

    Parameters
    ----------
    section : dict
        The ``daq`` section of the lab config (``backend: sim``), not changed;
        without ``channels`` the default channels of `SimDaqSettings` are used.
    position : float
        The hit's position along the beam, m, given to every force channel.

    Returns
    -------
    dict
        A copy of `section` whose ``channels`` is a list of plain dicts, the ``force`` ones
        with ``position`` = `position`.
    """
    out = dict(section)
    channels = out.get("channels")
    if channels is None:
        channels = to_mapping(SimDaqSettings())["channels"]
    out["channels"] = [
        {**dict(ch), "position": float(position)} if dict(ch).get("kind") == "force" else dict(ch)
        for ch in channels
    ]
    return out


def at_position(record: DaqRecord, position: float) -> DaqRecord:
    """`record` with its force channels' position set to the hit's `position` m.

    Parameters
    ----------
    record : DaqRecord
        One hit's DAQ block (not changed; a copy is returned).
    position : float
        The hit's position along the beam, m.

    Returns
    -------
    DaqRecord
        A copy of `record` whose ``force`` channels have ``position`` = `position`.
    """
    channels = tuple(dataclasses.replace(c, position=float(position)) if c.kind == "force" else c
                     for c in record.channels)
    return dataclasses.replace(record, channels=channels)


# -- helpers ---------------------------------------------------------------------
def _hit_shared(sim: SimConfig) -> dict[str, Any]:
    return {"sim_config": sim}


def _open_hit(config: LabConfig, shared: dict, stack: contextlib.ExitStack,
              position: float | None) -> dict[str, Any]:
    """Make and configure the devices (for the sim lab of a hit at `position`, or once for real devices)."""
    sections = None
    if position is not None and config.daq.get("backend") == "sim":
        sections = {"daq": hit_daq_section(config.daq, position)}
    devices = open_devices(config, shared, stack, sections)
    for device in devices.values():
        device.configure()
    return devices


def _write_roving(path: Path, config: LabConfig, recorded: Recorded, labs: list[Any],
                  command: str | None, complete: bool | None = None) -> Path:
    truth = None
    if labs:
        truth = labs[0].truth()
        truth["roving"] = {
            "positions": np.array([lab.config.hammer.position for lab in labs]),
            "pulse_starts": np.array([lab.pulses[0].start for lab in labs]),
            "trigger_level": labs[0].trigger_level,
            "seeds": np.array([lab.config.seed for lab in labs]),
        }
    return write_session_ext(
        path, complete=complete, roving_hits=recorded.hits, roving_positions=recorded.hit_positions,
        roving_triggers=recorded.hit_triggers, planned_positions=config.session.roving.positions,
        daq=recorded.hits[0], video=None, trigger=recorded.hit_triggers[0],
        structure=structure_mapping(config.structure), config_text=config.text, truth=truth,
        video_mode=config.session.video_mode, command=command,
    )
