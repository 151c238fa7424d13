"""drivers.session.roving: /roving hits and a forced 'incomplete' on top of an ordinary session file."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.drivers.errors import FormatError
from fullfield.drivers.records import ChannelInfo, DaqRecord, TriggerEvent
from fullfield.drivers.session import read_session
from fullfield.drivers.session.roving import read_roving_group, write_session_ext

CHANNELS = (ChannelInfo("force", "force", "N", 2.25e-3, 0.1), ChannelInfo("acc1", "acceleration", "m/s^2", 5e-4, 0.3))


def _hit(rng, position: float, trigger_index: int = 5) -> DaqRecord:
    channels = (ChannelInfo("force", "force", "N", 2.25e-3, position), CHANNELS[1])
    return DaqRecord(rng.standard_normal((2, 64)), 1000.0, channels, trigger_index=trigger_index)


def test_hits_round_trip_and_the_first_is_the_session_s_daq(tmp_path, rng):
    hits = [_hit(rng, x, 5 + i) for i, x in enumerate([0.05, 0.2, 0.4])]
    triggers = [TriggerEvent(1.5 * i, "serial", double_hit=(i == 1), hit_times=(0.0,)) for i in range(3)]
    path = write_session_ext(tmp_path / "r.h5", roving_hits=hits, roving_positions=[0.05, 0.2, 0.4],
                             roving_triggers=triggers, daq=hits[0], video=None, trigger=triggers[0],
                             structure={"length": 0.5})
    positions, read, info = read_roving_group(path)
    assert positions.tolist() == [0.05, 0.2, 0.4]
    for a, b in zip(hits, read):
        assert np.array_equal(a.data, b.data) and a.channels == b.channels and a.trigger_index == b.trigger_index
    assert info["complete"] and info["trigger_time"] == [0.0, 1.5, 3.0] and info["double_hit"] == [False, True, False]
    with read_session(path) as s:
        assert s.complete and np.array_equal(s.daq.data, hits[0].data) and s.structure == {"length": 0.5}


def test_fewer_hits_than_planned_or_forced_incomplete_mark_the_root(tmp_path, rng):
    hits = [_hit(rng, 0.1)]
    path = write_session_ext(tmp_path / "r.h5", roving_hits=hits, roving_positions=[0.1],
                             planned_positions=[0.1, 0.2], daq=hits[0], video=None, trigger=None, structure={})
    _, _, info = read_roving_group(path)
    assert not info["complete"] and info["planned_positions"].tolist() == [0.1, 0.2]
    plain = write_session_ext(tmp_path / "p.h5", complete=False, daq=hits[0], video=None, trigger=None,
                              structure={})
    with read_session(plain) as s:
        assert not s.complete and s.daq.complete  # the record whole, the test not


def test_inconsistent_roving_arguments_are_format_errors(tmp_path, rng):
    hits = [_hit(rng, 0.1), _hit(rng, 0.2)]
    with pytest.raises(FormatError, match="2 hits but 1 positions"):
        write_session_ext(tmp_path / "r.h5", roving_hits=hits, roving_positions=[0.1], daq=hits[0], video=None,
                          trigger=None, structure={})
    other = DaqRecord(np.zeros((1, 64)), 1000.0, CHANNELS[:1])
    with pytest.raises(FormatError, match="same DAQ channels"):
        write_session_ext(tmp_path / "r.h5", roving_hits=[hits[0], other], roving_positions=[0.1, 0.2],
                          daq=hits[0], video=None, trigger=None, structure={})
    assert not (tmp_path / "r.h5").exists()
