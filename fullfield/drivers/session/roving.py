"""Session files beyond one clean test: roving-hammer hits and partial (incomplete) tests.

`drivers.session` writes one test: one DAQ block in ``/daq``. Two cases
need a little more, added here without changing that schema (a reader of
schema 1.x that knows nothing of them still reads the file):

- A roving-hammer test records one DAQ block per hit, at a list of hit
  positions, the accelerometers fixed. ``/daq`` (and ``/trigger``) hold the
  first hit, so the file is an ordinary session of that hit, and a group
  ``/roving`` holds every hit::

      /roving           attrs n_hits, n_planned; datasets positions (n_hits,) m,
                        planned_positions (n_planned,) m
      /roving/hit_000   the layout of /daq (dataset data, attrs sample_rate,
                        trigger_index, complete, channel_*), plus attrs
                        position (m), trigger_time (s), trigger_source, double_hit
      /roving/hit_001   ...

- A test that stopped half way (Ctrl-C, a device failure) is written with the
  root's ``complete`` attribute False even when the records it holds are
  whole (e.g. the DAQ block is, but the video never came).

Both go through `drivers.session.write_session` (into a temporary file that
is renamed when whole), so the rest of the file is exactly what it writes.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from fullfield.drivers.errors import FormatError
from fullfield.drivers.records import DaqRecord, TriggerEvent
from fullfield.drivers.session.single import open_h5, read_daq_group, write_daq_group, write_session

__all__ = ["ROVING_GROUP", "hit_name", "read_roving_group", "write_session_ext"]

ROVING_GROUP = "roving"


def hit_name(index: int) -> str:
    """Name of the group of hit `index` under ``/roving`` (``hit_000``, ``hit_001``...).

    Parameters
    ----------
    index : int
        0-based index of the hit in recording order.

    Returns
    -------
    str
        ``"hit_<index>"``, the index zero-padded to 3 digits.
    """
    return f"hit_{index:03d}"


def write_session_ext(
    path: str | Path,
    *,
    complete: bool | None = None,
    roving_hits: Sequence[DaqRecord] | None = None,
    roving_positions: Sequence[float] | None = None,
    roving_triggers: Sequence[TriggerEvent] | None = None,
    planned_positions: Sequence[float] | None = None,
    **session: Any,
) -> Path:
    """`drivers.session.write_session` with a ``/roving`` group and/or a forced ``complete``, atomically.

    Parameters
    ----------
    path : str or Path
        The ``.h5`` file to create (replaced only once the new one is whole).
    complete : bool, optional
        When False, the root is marked incomplete whatever the records say.
        None: as `write_session` decides (all records complete).
    roving_hits : sequence of DaqRecord, optional
        The DAQ block of each recorded hit, in order; same channels in each.
    roving_positions : sequence of float, optional
        Hit position of each recorded hit, m, shape (n_hits,).
    roving_triggers : sequence of TriggerEvent, optional
        The trigger event of each hit (its time, source and double-hit flag
        are stored with the hit).
    planned_positions : sequence of float, optional
        Every position the test meant to hit, m (default: `roving_positions`).
    **session
        Keyword arguments of `write_session` (``daq``, ``video``, ``trigger``,
        ``structure``, ``config_text``, ``truth``, ``video_mode``, ``command``).

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    FormatError
        When the roving arguments disagree in length or the hits' channels differ.
    """
    final = Path(path)
    hits = list(roving_hits) if roving_hits is not None else None
    if hits is not None:
        positions = np.asarray(roving_positions if roving_positions is not None else [], float)
        triggers: list[TriggerEvent | None] = (list(roving_triggers) if roving_triggers is not None
                                               else [None] * len(hits))
        if positions.shape != (len(hits),) or len(triggers) != len(hits):
            raise FormatError(
                f"roving session: {len(hits)} hits but {positions.size} positions and {len(triggers)} "
                "trigger events; give one of each per hit"
            )
        names = [[c.name for c in h.channels] for h in hits]
        if any(n != names[0] for n in names):
            raise FormatError(f"roving session: every hit must have the same DAQ channels, got {names}")
        planned = np.asarray(planned_positions if planned_positions is not None else positions, float)

    def extend(h5: h5py.File) -> None:
        if complete is False:
            h5.attrs["complete"] = False
        if hits is not None:
            _write_roving(h5.create_group(ROVING_GROUP), hits, positions, triggers, planned)
            if len(hits) < planned.size or not all(h.complete for h in hits):
                h5.attrs["complete"] = False

    return write_session(final, **session, extend=extend)


def _write_roving(group: h5py.Group, hits: list[DaqRecord], positions: np.ndarray,
                  triggers: list[TriggerEvent | None], planned: np.ndarray) -> None:
    group.attrs["n_hits"] = len(hits)
    group.attrs["n_planned"] = planned.size
    group.create_dataset("positions", data=positions)
    group.create_dataset("planned_positions", data=planned)
    for i, (hit, x, trigger) in enumerate(zip(hits, positions, triggers)):
        sub = group.create_group(hit_name(i))
        write_daq_group(sub, hit)  # the very layout of /daq
        sub.attrs["position"] = float(x)
        if trigger is not None:
            sub.attrs["trigger_time"] = trigger.time
            sub.attrs["trigger_source"] = trigger.source
            sub.attrs["double_hit"] = trigger.double_hit


def read_roving_group(path: str | Path, *, allow_external: bool = False
                      ) -> tuple[np.ndarray, list[DaqRecord], dict[str, Any]]:
    """The hits of a roving session file.

    Parameters
    ----------
    path : str or Path
        A session file written with ``roving_hits``.
    allow_external : bool
        Follow HDF5 external links, external raw storage and virtual datasets outside the
        file's folder (`drivers.session.open_h5`); refused by default.

    Returns
    -------
    positions : numpy.ndarray, shape (n_hits,)
        Hit position of each recorded hit, m.
    hits : list of DaqRecord, length n_hits
        Each hit's DAQ block, (n_channels, n_samples) in SI units.
    info : dict
        ``planned_positions`` (n_planned,) m, ``complete`` (the root's flag),
        and per hit ``trigger_time`` (s), ``double_hit`` (bool), lists of n_hits.

    Raises
    ------
    FormatError
        When the file is missing, not HDF5, or has no ``/roving`` group.
    """
    path = Path(path)
    with open_h5(path, allow_external=allow_external) as h5:
        if ROVING_GROUP not in h5:
            raise FormatError(f"{path}: no /{ROVING_GROUP} group; not a roving-hammer session")
        group = h5[ROVING_GROUP]
        try:
            n = int(group.attrs["n_hits"])
            positions = np.asarray(group["positions"][()], float)
            hits = [read_daq_group(group[hit_name(i)], path) for i in range(n)]
            info = {
                "planned_positions": np.asarray(group["planned_positions"][()], float),
                "complete": bool(h5.attrs.get("complete", True)),
                "trigger_time": [float(group[hit_name(i)].attrs.get("trigger_time", np.nan)) for i in range(n)],
                "double_hit": [bool(group[hit_name(i)].attrs.get("double_hit", False)) for i in range(n)],
            }
        except (KeyError, ValueError, TypeError) as exc:
            raise FormatError(f"{path}: malformed /{ROVING_GROUP} group ({exc})") from exc
    if positions.shape != (n,):
        raise FormatError(f"{path}: /{ROVING_GROUP} holds {n} hits but {positions.size} positions")
    return positions, hits, info
