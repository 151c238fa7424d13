"""A fake of nidaqmx's interpreter layer, the boundary NI's own unit tests fake.

``nidaqmx.Task`` gets its interpreter from ``nidaqmx.utils._select_interpreter``
and sends every driver call through it (``create_ai_accel_chan``,
``cfg_samp_clk_timing``, ``read_analog_f64``...). Replacing that interpreter
keeps the whole of nidaqmx's real ``Task``, channel, timing, trigger and
stream-reader code running, so the driver under test is checked against
nidaqmx's real signatures (a misspelt keyword is a TypeError there) and the
fake sees the exact C-level calls with enum values already turned to codes.

The fake implements only the methods the real Task code calls on the path of
a finite, triggered IEPE acquisition, each with the parameter names of
``nidaqmx._base_interpreter.BaseInterpreter`` (a test checks they match).
It also plays the hardware: voltages per physical channel, scaled by the
sensitivity and units the driver configured (DAQmx's documented scaling),
a reference trigger that finds the analog edge in the voltages, and a
start trigger at a digital edge given by the test.
"""
from __future__ import annotations

import functools
import inspect
from typing import Any

import numpy as np
from nidaqmx.errors import DaqError

STANDARD_GRAVITY = 9.80665
POUND_FORCE = 4.4482216152605

# DAQmx codes of nidaqmx.constants, written out so that the fake does not
# trust the enums the driver passes.
TERMINAL_DEFAULT = -1
EXCIT_INTERNAL, EXCIT_NONE = 10200, 10230
ACCEL_G, ACCEL_MS2 = 10186, 12470
ACCEL_SENS_MV_G, ACCEL_SENS_V_G = 12509, 12510
FORCE_N, FORCE_LB = 15875, 15876
FORCE_SENS_MV_N, FORCE_SENS_MV_LB = 15891, 15892
RISING, FALLING = 10280, 10171
FINITE, CONTINUOUS = 10178, 10123
START_TRIGGER, REFERENCE_TRIGGER = 12491, 12490
COUPLING_ATTRIBUTE, AC, DC = 0x64, 10045, 10050
TASK_NAME_ATTRIBUTE = 0x1276
NUM_CHANS_ATTRIBUTE = 0x217B
TASK_COMMIT = 3
GROUP_BY_CHANNEL, GROUP_BY_SCAN = 0, 1
WAIT_NOT_DONE = -200560


class FakeDaqmxMisuse(AssertionError):
    """The driver made a call real DAQmx would refuse (fails the test)."""


def _recorded(method):
    """Record each call as (name, {parameter: value}) by the real parameter names."""
    signature = inspect.signature(method)

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        bound = signature.bind(self, *args, **kwargs)
        arguments = dict(bound.arguments)
        arguments.pop("self")
        self.calls.append((method.__name__, arguments))
        if method.__name__ in self.fail:
            raise self.fail[method.__name__]
        return method(self, *args, **kwargs)

    return wrapper


def _to_units(volts: np.ndarray, chan: dict) -> np.ndarray:
    """Scale sensor volts as DAQmx does for the units and sensitivity configured."""
    if chan["kind"] == "accel":
        per_g = {ACCEL_SENS_MV_G: 1e-3, ACCEL_SENS_V_G: 1.0}[chan["sensitivity_units"]] * chan["sensitivity"]
        g = volts / per_g
        return {ACCEL_G: g, ACCEL_MS2: g * STANDARD_GRAVITY}[chan["units"]]
    per_unit = {FORCE_SENS_MV_N: 1e-3, FORCE_SENS_MV_LB: 1e-3}[chan["sensitivity_units"]] * chan["sensitivity"]
    value = volts / per_unit
    if chan["sensitivity_units"] == FORCE_SENS_MV_LB:
        value = value * POUND_FORCE  # lbf -> N before the output units
    return {FORCE_N: value, FORCE_LB: value / POUND_FORCE}[chan["units"]]


class FakeInterpreter:
    """Stands in for ``LibraryInterpreter``; records every call.

    Parameters
    ----------
    volts : dict of str to numpy.ndarray
        Sensor output voltage per physical channel (``"Dev1/ai0"``), one
        long stream each, V.
    digital_edge_at : int or None
        Sample index of the stream at which the start trigger's digital edge
        arrives; None: never.
    """

    def __init__(self, volts: dict[str, np.ndarray], digital_edge_at: int | None = None) -> None:
        self.volts = {k: np.asarray(v, dtype=float) for k, v in volts.items()}
        self.digital_edge_at = digital_edge_at
        self.calls: list[tuple[str, dict[str, Any]]] = []
        self.fail: dict[str, Exception] = {}
        self.task_name = ""
        self.channels: list[dict] = []
        self.coupling: dict[str, int] = {}
        self.timing: dict | None = None
        self.ref_trigger: dict | None = None
        self.start_trigger: dict | None = None
        self.exported: dict[int, str] = {}
        self.running = False
        self.cleared = False
        self.cursor = 0  # samples already read from a continuous stream

    def named(self, name: str) -> list[dict[str, Any]]:
        """Arguments of every recorded call of `name`, in order."""
        return [args for method, args in self.calls if method == name]

    # -- task ---------------------------------------------------------------
    @_recorded
    def create_task(self, session_name):
        self.task_name = session_name
        return "fake-task-handle", True

    @_recorded
    def get_task_attribute_string(self, task, attribute):
        if attribute != TASK_NAME_ATTRIBUTE:
            raise FakeDaqmxMisuse(f"unexpected task attribute {attribute:#x}")
        return self.task_name

    @_recorded
    def task_control(self, task, action):
        if action != TASK_COMMIT:
            raise FakeDaqmxMisuse(f"unexpected task control action {action}")

    @_recorded
    def start_task(self, task):
        if self.timing is None:
            raise FakeDaqmxMisuse("task started without a sample clock")
        if self.running:
            raise DaqError("The specified operation cannot be performed while the task is running.", -200479)
        self.running = True
        self.cursor = 0

    @_recorded
    def stop_task(self, task):
        self.running = False

    @_recorded
    def clear_task(self, task):
        self.cleared = True
        self.running = False

    @_recorded
    def wait_until_task_done(self, task, time_to_wait):
        if not self.running or self.timing["mode"] != FINITE:
            raise FakeDaqmxMisuse("waited on a task that was not started, or that never ends")
        if self._first_sample() is None:
            raise DaqError("Wait Until Done did not indicate that the task was done.", WAIT_NOT_DONE)

    # -- channels -----------------------------------------------------------
    def _add_channel(self, kind, physical_channel, name_to_assign_to_channel, terminal_config, min_val, max_val,
                     units, sensitivity, sensitivity_units, current_excit_source, current_excit_val,
                     custom_scale_name):
        if physical_channel not in self.volts:
            raise DaqError(f"Physical channel {physical_channel} does not exist.", -200170)
        if terminal_config != TERMINAL_DEFAULT or custom_scale_name != "":
            raise FakeDaqmxMisuse("unexpected terminal configuration or custom scale")
        if current_excit_source not in (EXCIT_INTERNAL, EXCIT_NONE) or not min_val < max_val:
            raise FakeDaqmxMisuse("bad excitation source or range")
        chan = {
            "kind": kind,
            "physical": physical_channel,
            "name": name_to_assign_to_channel,
            "units": units,
            "sensitivity": sensitivity,
            "sensitivity_units": sensitivity_units,
            "range": (min_val, max_val),
        }
        _to_units(np.zeros(1), chan)  # refuses unit codes DAQmx does not accept for the channel type
        self.channels.append(chan)

    @_recorded
    def create_ai_accel_chan(self, task, physical_channel, name_to_assign_to_channel, terminal_config, min_val,
                             max_val, units, sensitivity, sensitivity_units, current_excit_source,
                             current_excit_val, custom_scale_name):
        self._add_channel("accel", physical_channel, name_to_assign_to_channel, terminal_config, min_val, max_val,
                          units, sensitivity, sensitivity_units, current_excit_source, current_excit_val,
                          custom_scale_name)

    @_recorded
    def create_ai_force_iepe_chan(self, task, physical_channel, name_to_assign_to_channel, terminal_config,
                                  min_val, max_val, units, sensitivity, sensitivity_units, current_excit_source,
                                  current_excit_val, custom_scale_name):
        self._add_channel("force", physical_channel, name_to_assign_to_channel, terminal_config, min_val, max_val,
                          units, sensitivity, sensitivity_units, current_excit_source, current_excit_val,
                          custom_scale_name)

    def internal_get_last_created_chan(self):
        # Like the gRPC interpreter and DAQmx before 24Q3: Task falls back to the assigned name.
        raise NotImplementedError

    @_recorded
    def set_chan_attribute_int32(self, task, channel, attribute, value):
        if attribute != COUPLING_ATTRIBUTE or value not in (AC, DC):
            raise FakeDaqmxMisuse(f"unexpected channel attribute {attribute:#x} = {value}")
        if channel not in [c["name"] for c in self.channels]:
            raise DaqError(f"Channel {channel} is not in the task.", -200486)
        self.coupling[channel] = value

    # -- timing and triggers --------------------------------------------------
    @_recorded
    def cfg_samp_clk_timing(self, task, rate, source, active_edge, sample_mode, samps_per_chan):
        if sample_mode not in (FINITE, CONTINUOUS):
            raise FakeDaqmxMisuse(f"unexpected sample mode {sample_mode}")
        self.timing = {"rate": rate, "mode": sample_mode, "n": samps_per_chan}

    @_recorded
    def cfg_anlg_edge_ref_trig(self, task, trigger_source, pretrigger_samples, trigger_slope, trigger_level):
        if trigger_source not in [c["physical"] for c in self.channels]:
            raise DaqError(f"Trigger source {trigger_source} is not a channel of the task.", -200265)
        self.ref_trigger = {"source": trigger_source, "pre": pretrigger_samples, "slope": trigger_slope,
                            "level": trigger_level}

    @_recorded
    def cfg_dig_edge_start_trig(self, task, trigger_source, trigger_edge):
        self.start_trigger = {"source": trigger_source, "edge": trigger_edge}

    @_recorded
    def export_signal(self, task, signal_id, output_terminal):
        self.exported[signal_id] = output_terminal

    # -- reading ------------------------------------------------------------
    @_recorded
    def get_read_attribute_uint32(self, task, attribute):
        if attribute != NUM_CHANS_ATTRIBUTE:
            raise FakeDaqmxMisuse(f"unexpected read attribute {attribute:#x}")
        return len(self.channels)

    @_recorded
    def read_analog_f64(self, task, num_samps_per_chan, timeout, fill_mode, read_array):
        if not self.running:
            raise FakeDaqmxMisuse("read from a task that was not started")
        start = self._first_sample()
        if start is None:
            raise DaqError("Some or all of the samples requested have not yet been acquired.", -200284)
        if self.timing["mode"] == CONTINUOUS:
            # A stream: each read continues where the last one ended.
            start += self.cursor
            self.cursor += num_samps_per_chan
        scaled = np.stack([_to_units(self.volts[c["physical"]], c) for c in self.channels])
        block = scaled[:, start:start + num_samps_per_chan]
        if block.shape[1] < num_samps_per_chan:
            raise DaqError("Attempted to read samples that are no longer available.", -200279)
        if fill_mode == GROUP_BY_CHANNEL:
            read_array.reshape(-1)[:] = block.reshape(-1)
        elif fill_mode == GROUP_BY_SCAN:
            read_array.reshape(-1)[:] = block.T.reshape(-1)
        else:
            raise FakeDaqmxMisuse(f"unexpected fill mode {fill_mode}")
        return read_array, num_samps_per_chan

    def _first_sample(self) -> int | None:
        """Stream index of the record's first sample, as the hardware triggers; None: no trigger."""
        if self.ref_trigger is not None:
            trig = self.ref_trigger
            chan = next(c for c in self.channels if c["physical"] == trig["source"])
            x = _to_units(self.volts[trig["source"]], chan)
            if trig["slope"] == FALLING:
                x, level = -x, -trig["level"]
            else:
                level = trig["level"]
            # An analog edge: the sample where the signal goes from below the
            # level to at or above it, once the pretrigger samples are in.
            edges = np.flatnonzero((x[:-1] < level) & (x[1:] >= level)) + 1
            edges = edges[edges >= trig["pre"]]
            if edges.size == 0:
                return None
            return int(edges[0]) - trig["pre"]
        if self.start_trigger is not None:
            return self.digital_edge_at
        return 0


def install(monkeypatch, fake: FakeInterpreter) -> FakeInterpreter:
    """Make ``nidaqmx.Task()`` use `fake` instead of the NI-DAQmx C library."""
    import nidaqmx.utils

    monkeypatch.setattr(nidaqmx.utils, "_select_interpreter", lambda grpc_options=None, interpreter=None: fake)
    return fake
