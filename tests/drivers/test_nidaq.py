"""The nidaqmx backend, tested at nidaqmx's interpreter boundary.

nidaqmx's real Task, channel, timing, trigger and stream-reader code runs;
only the interpreter (the layer that calls the C library) is a fake, so the
exact DAQmx calls per channel kind and trigger type are asserted, and a
keyword the real methods do not take fails the test.
"""
from __future__ import annotations

import inspect
import math

import nidaqmx
import numpy as np
import pytest
from nidaqmx._base_interpreter import BaseInterpreter

from fullfield.drivers.devices import backends, registry  # noqa: F401  (backends registers nidaqmx)
from fullfield.drivers.errors import ConfigError, DriverError
from fullfield.drivers.devices.nidaq import NidaqDAQ, factory
from tests.drivers import fake_daqmx as fx
from tests.drivers.fake_daqmx import FakeInterpreter, install

FS = 51200.0
N_STREAM = 20000
HIT_AT = 6000  # stream sample at the middle of the hammer pulse's rise
FORCE_MV_PER_N = 2.25
ACC_MV_PER_G = 100.0


def hammer_volts(rng: np.random.Generator) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """Sensor volts per physical channel, and the true force (N) and acceleration (m/s^2)."""
    t = np.arange(N_STREAM) / FS
    force = 1e-3 * rng.standard_normal(N_STREAM)  # N of noise
    pulse = (t >= HIT_AT / FS - 1e-4) & (t < HIT_AT / FS + 4e-4)
    force[pulse] += 200.0 * np.sin(np.pi * (t[pulse] - (HIT_AT / FS - 1e-4)) / 5e-4)
    acc = np.where(t > HIT_AT / FS, 30.0 * np.exp(-(t - HIT_AT / FS) * 20) * np.sin(2 * np.pi * 150 * t), 0.0)
    return {
        "Dev1/ai0": force * FORCE_MV_PER_N * 1e-3,
        "Dev1/ai1": acc / 9.80665 * ACC_MV_PER_G * 1e-3,
        "Dev1/ai2": np.zeros(N_STREAM),
    }, force, acc


def settings(**overrides) -> dict:
    base = {
        "device": "Dev1",
        "n_samples": 4096,
        "export_start_trigger": "/Dev1/PFI0",
        "trigger": {"type": "reference-analog", "source": "force", "level": 20.0, "slope": "rising",
                    "pretrigger_samples": 1000},
        "channels": [
            {"name": "force", "kind": "force", "physical_channel": "ai0", "sensitivity": FORCE_MV_PER_N,
             "sensitivity_unit": "mV/N"},
            {"name": "acc1", "kind": "acceleration", "physical_channel": "Dev1/ai1", "sensitivity": ACC_MV_PER_G,
             "sensitivity_unit": "mV/g", "position": 0.25, "coupling": "AC", "range": [-500.0, 500.0]},
        ],
    }
    base.update(overrides)
    return base


@pytest.fixture
def hardware(monkeypatch, rng):
    volts, force, acc = hammer_volts(rng)
    fake = install(monkeypatch, FakeInterpreter(volts, digital_edge_at=3000))
    return fake, force, acc


def test_fake_has_the_real_interpreter_signatures():
    # The fake is only a valid stand-in while its methods match NI's interface.
    names = [n for n, m in inspect.getmembers(FakeInterpreter, inspect.isfunction) if not n.startswith("_")]
    names.remove("named")
    assert "read_analog_f64" in names and len(names) == 17
    for name in names:
        assert inspect.signature(getattr(FakeInterpreter, name)) == inspect.signature(
            getattr(BaseInterpreter, name)
        ), name


def test_iepe_channels_are_created_with_si_units_and_calibrated_sensitivity(hardware):
    fake, _, _ = hardware
    with NidaqDAQ() as daq:
        daq.configure(settings())
    force, accel = fake.named("create_ai_force_iepe_chan"), fake.named("create_ai_accel_chan")
    assert len(force) == 1 and len(accel) == 1
    f, a = force[0], accel[0]
    assert f["physical_channel"] == "Dev1/ai0" and f["name_to_assign_to_channel"] == "force"
    assert f["units"] == fx.FORCE_N and f["sensitivity_units"] == fx.FORCE_SENS_MV_N
    assert f["sensitivity"] == pytest.approx(FORCE_MV_PER_N)
    assert f["current_excit_source"] == fx.EXCIT_INTERNAL and f["current_excit_val"] == 0.004
    # default range: the module's +-5 V full scale over the sensitivity
    assert (f["min_val"], f["max_val"]) == pytest.approx((-5.0 / 2.25e-3, 5.0 / 2.25e-3))
    assert a["physical_channel"] == "Dev1/ai1" and a["name_to_assign_to_channel"] == "acc1"
    assert a["units"] == fx.ACCEL_MS2 and a["sensitivity_units"] == fx.ACCEL_SENS_MV_G
    assert a["sensitivity"] == pytest.approx(ACC_MV_PER_G)
    assert (a["min_val"], a["max_val"]) == (-500.0, 500.0)
    assert fake.coupling == {"force": fx.AC, "acc1": fx.AC}
    assert fake.named("task_control") == [{"task": "fake-task-handle", "action": fx.TASK_COMMIT}]
    assert fake.cleared


def test_sensitivity_in_si_units_is_converted_for_daqmx(hardware):
    fake, _, _ = hardware
    cfg = settings()
    cfg["channels"][1].update(sensitivity=10.2, sensitivity_unit="mV/(m/s^2)", coupling="DC",
                              excitation_current=0.0)
    cfg["channels"][0].update(sensitivity=10.0, sensitivity_unit="mV/lbf")
    with NidaqDAQ() as daq:
        daq.configure(cfg)
    a = fake.named("create_ai_accel_chan")[0]
    assert a["sensitivity"] == pytest.approx(10.2 * 9.80665)  # mV/g
    assert a["current_excit_source"] == fx.EXCIT_NONE and a["current_excit_val"] == 0.0
    assert fake.named("create_ai_force_iepe_chan")[0]["sensitivity"] == pytest.approx(10.0 / 4.4482216152605)
    assert fake.coupling["acc1"] == fx.DC


def test_clock_reference_trigger_and_export(hardware):
    fake, _, _ = hardware
    with NidaqDAQ() as daq:
        daq.configure(settings())
    assert fake.named("cfg_samp_clk_timing") == [
        {"task": "fake-task-handle", "rate": 51200.0, "source": "", "active_edge": fx.RISING,
         "sample_mode": fx.FINITE, "samps_per_chan": 4096}
    ]
    assert fake.named("cfg_anlg_edge_ref_trig") == [
        {"task": "fake-task-handle", "trigger_source": "Dev1/ai0", "pretrigger_samples": 1000,
         "trigger_slope": fx.RISING, "trigger_level": 20.0}
    ]
    assert fake.named("cfg_dig_edge_start_trig") == []
    assert fake.named("export_signal") == [
        {"task": "fake-task-handle", "signal_id": fx.START_TRIGGER, "output_terminal": "/Dev1/PFI0"}
    ]


def test_reference_triggered_record_is_in_si_units_around_the_hit(hardware):
    fake, force, acc = hardware
    daq = registry.create("daq", {"backend": "nidaqmx", **settings()}, {})
    with daq:
        daq.configure()
        daq.arm()
        daq.wait(5.0)
        record = daq.read()
    assert record.sample_rate == FS and record.trigger_index == 1000 and record.n_samples == 4096
    crossing = int(np.flatnonzero(force >= 20.0)[0])  # the pulse rises from noise far below the level
    assert abs(crossing - HIT_AT) < 6
    first = crossing - 1000
    sent = fake.named("read_analog_f64")[0]
    assert sent["num_samps_per_chan"] == 4096 and sent["fill_mode"] == fx.GROUP_BY_CHANNEL
    assert sent["read_array"] is not None and sent["read_array"].shape == (2, 4096)
    np.testing.assert_allclose(record.channel("force"), force[first:first + 4096], atol=1e-9)
    np.testing.assert_allclose(record.channel("acc1"), acc[first:first + 4096], atol=1e-9)
    # the trigger sample is the first at or above the level, after one below it
    f = record.channel("force")
    assert f[record.trigger_index] >= 20.0 > f[record.trigger_index - 1]
    info = record.channels
    assert [(c.name, c.kind, c.unit) for c in info] == [("force", "force", "N"), ("acc1", "acceleration", "m/s^2")]
    assert info[0].sensitivity == pytest.approx(2.25e-3)  # V/N
    assert info[1].sensitivity == pytest.approx(0.1 / 9.80665) and info[1].position == 0.25  # V/(m/s^2)
    methods = [m for m, _ in fake.calls]
    assert methods.index("start_task") < methods.index("wait_until_task_done") < methods.index("read_analog_f64")
    assert methods[-1] == "clear_task"


def test_falling_slope_triggers_on_the_way_down(hardware):
    fake, force, _ = hardware
    cfg = settings()
    cfg["trigger"]["slope"] = "falling"
    with NidaqDAQ(cfg) as daq:
        daq.configure()
        daq.arm()
        daq.wait(1.0)
        record = daq.read()
    assert fake.named("cfg_anlg_edge_ref_trig")[0]["trigger_slope"] == fx.FALLING
    f = record.channel("force")
    assert f[record.trigger_index] <= 20.0 < f[record.trigger_index - 1]


def test_digital_start_trigger(hardware):
    fake, force, _ = hardware
    cfg = settings(export_start_trigger=None)
    cfg["trigger"] = {"type": "start-digital", "source": "PFI1", "slope": "falling", "pretrigger_samples": 0}
    with NidaqDAQ(cfg) as daq:
        daq.configure()
        daq.arm()
        daq.wait(1.0)
        record = daq.read()
    assert fake.named("cfg_dig_edge_start_trig") == [
        {"task": "fake-task-handle", "trigger_source": "/Dev1/PFI1", "trigger_edge": fx.FALLING}
    ]
    assert fake.named("cfg_anlg_edge_ref_trig") == [] and fake.named("export_signal") == []
    assert record.trigger_index == 0
    np.testing.assert_allclose(record.channel("force"), force[3000:3000 + 4096], atol=1e-9)


def test_no_trigger_within_the_timeout_is_a_driver_error(monkeypatch, rng):
    volts, _, _ = hammer_volts(rng)
    volts["Dev1/ai0"] = np.zeros(N_STREAM)  # nobody hits the structure
    install(monkeypatch, FakeInterpreter(volts))
    with NidaqDAQ(settings()) as daq:
        daq.configure()
        daq.arm()
        with pytest.raises(DriverError, match=r"timed out after 0.5 s .*-200560.*check the trigger"):
            daq.wait(0.5)


def test_missing_physical_channel_is_a_driver_error_naming_it(hardware):
    cfg = settings()
    cfg["channels"][1]["physical_channel"] = "ai7"
    with NidaqDAQ() as daq, pytest.raises(DriverError, match=r"adding channel 'acc1' on Dev1/ai7 failed .*-200170.*NI MAX"):
        daq.configure(cfg)


def test_device_error_on_start_is_a_driver_error(hardware):
    fake, _, _ = hardware
    fake.fail["start_task"] = nidaqmx.errors.DaqError("Device cannot be accessed.", -201003)
    with NidaqDAQ(settings()) as daq:
        daq.configure()
        with pytest.raises(DriverError, match=r"starting the task failed on Dev1 \(DAQmx error -201003"):
            daq.arm()


def test_without_ni_daqmx_the_error_says_what_to_install(monkeypatch):
    # What LibraryInterpreter() raises on a machine without NI's C library.
    def no_driver(grpc_options=None, interpreter=None):
        raise nidaqmx.errors.DaqNotFoundError("Could not find an installation of NI-DAQmx.")

    monkeypatch.setattr(nidaqmx.utils, "_select_interpreter", no_driver)
    assert not issubclass(nidaqmx.errors.DaqNotFoundError, nidaqmx.errors.DaqError)
    with NidaqDAQ(settings()) as daq, pytest.raises(DriverError, match=r"NI-DAQmx is not installed.*installdriver"):
        daq.configure()


def test_misspelt_keyword_reaches_the_real_task_code(hardware):
    # The guard this fake exists for: the real nidaqmx signature rejects it.
    task = nidaqmx.Task("t")
    with pytest.raises(TypeError, match="current_excit_value"):
        task.ai_channels.add_ai_accel_chan("Dev1/ai1", current_excit_value=0.004)
    task.close()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"channels": []}, "at least one channel"),
        ({"n_samples": 100, "duration": 1.0}, "not both"),
        ({"trigger": {"source": "nope"}}, "source 'nope' names no channel"),
        ({"trigger": {"pretrigger_samples": 4095}}, "pretrigger_samples must be at least 2"),
        ({"trigger": {"type": "start-digital", "pretrigger_samples": 0}}, "needs 'source'"),
        ({"trigger": {"type": "start-digital", "source": "/Dev1/PFI1", "pretrigger_samples": 100}},
         "a start-digital trigger has no pretrigger samples"),
        ({"acquisition": "continuous"}, "reference triggers need a finite acquisition"),
        ({"block_size": 0}, "block_size must be positive"),
        ({"sample_rte": 100.0}, "did you mean 'sample_rate'"),
    ],
)
def test_bad_settings_are_config_errors(change, message):
    with pytest.raises(ConfigError, match=message):
        factory(settings(**change), {})


def test_bad_channel_settings_are_config_errors():
    cfg = settings()
    cfg["channels"][1]["sensitivity_unit"] = "mV/N"
    with pytest.raises(ConfigError, match=r"'acc1'.*not valid for a acceleration channel; valid units: mV/g"):
        factory(cfg, {})
    cfg = settings()
    cfg["channels"][1]["physical_channel"] = "ai0"
    with pytest.raises(ConfigError, match="two channels use one physical channel"):
        factory(cfg, {})


def test_duration_sets_the_record_length_and_reconfigure_replaces_the_task(hardware):
    fake, _, _ = hardware
    cfg = settings(n_samples=None, duration=0.05)
    with NidaqDAQ() as daq:
        daq.configure(cfg)
        daq.configure(cfg)
        assert fake.named("clear_task") == [{"task": "fake-task-handle"}]  # the first task
    assert [t["samps_per_chan"] for t in fake.named("cfg_samp_clk_timing")] == [2560, 2560]


def test_continuous_stream_feeds_the_software_trigger_which_cuts_the_record(hardware):
    fake, force, acc = hardware
    cfg = settings(acquisition="continuous", n_samples=None, block_size=1000, export_start_trigger=None,
                   trigger={"type": "none"})
    shared: dict = {}
    daq = registry.create("daq", {"backend": "nidaqmx", **cfg}, shared)
    trigger = registry.create("trigger", {"backend": "software", "channel": "force", "level": 20.0,
                                          "hysteresis": 5.0, "pretrigger_samples": 1000, "n_samples": 4096}, shared)
    with daq, trigger:
        daq.configure()
        trigger.configure()
        daq.arm()
        trigger.arm()
        trigger.wait(1.0)
        daq.wait(1.0)
        record = daq.read()
        event = trigger.read()
    assert fake.named("cfg_samp_clk_timing")[0]["sample_mode"] == fx.CONTINUOUS
    assert fake.named("cfg_samp_clk_timing")[0]["samps_per_chan"] == 51200  # >= 1 s of buffer
    assert fake.named("cfg_anlg_edge_ref_trig") == [] and fake.named("cfg_dig_edge_start_trig") == []
    reads = fake.named("read_analog_f64")
    crossing = int(np.flatnonzero(force >= 20.0)[0])
    # blocks are read only until the one holding the record's last sample
    assert all(r["num_samps_per_chan"] == 1000 for r in reads) and len(reads) == math.ceil((crossing + 3096) / 1000)
    assert record.trigger_index == 1000 and record.n_samples == 4096
    np.testing.assert_allclose(record.channel("force"), force[crossing - 1000:crossing + 3096], atol=1e-9)
    np.testing.assert_allclose(record.channel("acc1"), acc[crossing - 1000:crossing + 3096], atol=1e-9)
    assert record.channels[1].unit == "m/s^2" and event.source == "software:force"
    assert crossing - 1 < event.time * FS <= crossing


def test_continuous_daq_needs_the_trigger_first(hardware):
    cfg = settings(acquisition="continuous", export_start_trigger=None, trigger={"type": "none"})
    with NidaqDAQ(cfg) as daq:
        with pytest.raises(DriverError, match="needs acquisition: continuous"):
            next(NidaqDAQ(settings()).blocks())
        daq.configure()
        with pytest.raises(DriverError, match="has not started; call arm"):
            next(daq.blocks())
        daq.arm()
        with pytest.raises(DriverError, match="wait on the trigger .* before waiting on the DAQ"):
            daq.wait(1.0)


def test_the_documented_config_example_is_valid():
    from fullfield.drivers.devices import nidaq
    from fullfield.drivers.config import load_yaml

    text = nidaq.__doc__.split("A config section looks like::")[1]
    section = load_yaml(text)["daq"]
    assert section.pop("backend") == "nidaqmx"
    config = nidaq.from_mapping(nidaq.NidaqSettings, section, "daq")
    assert config.record_length == 102400 and config.trigger.pretrigger == 2048
    assert [c.sensitivity_si for c in config.channels] == pytest.approx([2.25e-3, 0.1 / 9.80665])


def test_reference_trigger_exported_for_a_camera_that_must_see_the_hit(hardware):
    fake, _, _ = hardware
    with NidaqDAQ(settings(export_start_trigger=None, export_reference_trigger="PFI2")) as daq:
        daq.configure()
    assert fake.named("export_signal") == [
        {"task": "fake-task-handle", "signal_id": fx.REFERENCE_TRIGGER, "output_terminal": "/Dev1/PFI2"}
    ]
    cfg = settings(export_reference_trigger="PFI2")
    cfg["trigger"] = {"type": "start-digital", "source": "PFI1"}
    with pytest.raises(ConfigError, match="export_reference_trigger needs trigger type reference-analog"):
        factory(cfg, {})


def test_without_the_nidaqmx_package_the_error_says_what_to_pip_install(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "nidaqmx", None)  # what an absent package looks like to import
    with NidaqDAQ(settings()) as daq, pytest.raises(DriverError, match=r"pip install 'nidaqmx>=1,<2'"):
        daq.configure()


def test_other_major_versions_of_nidaqmx_are_refused(monkeypatch):
    monkeypatch.setattr(nidaqmx, "__version__", "2.0.0")
    with NidaqDAQ(settings()) as daq, pytest.raises(DriverError, match="written for nidaqmx 1.x, found 2.0.0"):
        daq.configure()
