"""The backend registry and the device life cycle every backend shares."""
from __future__ import annotations

import pytest

from fullfield.drivers.devices import registry
from fullfield.drivers.errors import ConfigError, DriverError
from fullfield.drivers.devices.protocols import Device


class Recorder(Device):
    def __init__(self, settings, shared):
        super().__init__("recorder")
        self.settings, self.shared, self.calls = settings, shared, []

    def _configure(self, settings):
        self.calls.append(("configure", settings))

    def _arm(self):
        self.calls.append("arm")

    def _wait(self, timeout):
        self.calls.append(("wait", timeout))

    def _read(self):
        return "record"

    def _close(self):
        self.calls.append("close")


registry.register("camera", "test-recorder", Recorder)


def test_create_picks_backend_and_passes_settings():
    shared = {"lab": object()}
    device = registry.create("camera", {"backend": "test-recorder", "fps": 10}, shared)
    assert isinstance(device, Recorder)
    assert device.settings == {"fps": 10} and device.shared is shared


def test_unknown_backend_lists_the_valid_ones():
    with pytest.raises(ConfigError, match=r"section 'camera': unknown backend 'nope'; valid backends: .*test-recorder"):
        registry.create("camera", {"backend": "nope"})
    with pytest.raises(ConfigError, match="has no 'backend' key"):
        registry.create("camera", {})


def test_unloadable_backend_is_driver_error():
    registry.register("daq", "test-missing", "no_such_module_xyz:factory")
    with pytest.raises(DriverError, match="cannot be loaded"):
        registry.create("daq", {"backend": "test-missing"})


def test_life_cycle_order_is_enforced():
    with Recorder({}, {}) as device:
        with pytest.raises(DriverError, match="cannot arm while new; call configure"):
            device.arm()
        device.configure({"a": 1})
        with pytest.raises(DriverError, match="cannot wait while configured; call arm"):
            device.wait(1.0)
        device.arm()
        with pytest.raises(DriverError, match="cannot read while armed; call wait"):
            device.read()
        with pytest.raises(DriverError, match="timeout must be positive"):
            device.wait(0)
        device.wait(2.0)
        assert device.read() == "record"
        device.arm()  # a second test with the same settings
    assert device.state == "closed" and device.calls[-1] == "close"
    with pytest.raises(DriverError, match="closed"):
        device.configure()
    device.close()  # twice is harmless
