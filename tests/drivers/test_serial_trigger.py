"""The serial trigger box backend against an emulated box on a loopback socket."""
from __future__ import annotations

import pytest

from fullfield.drivers.devices import backends, registry  # noqa: F401  (backends registers serial)
from fullfield.drivers.errors import ConfigError, DriverError
from fullfield.drivers.devices.serial_trigger import SerialTrigger
from tests.drivers.trigger_box_emulator import TriggerBoxEmulator


def open_trigger(box: TriggerBoxEmulator, **settings) -> SerialTrigger:
    trigger = registry.create("trigger", {"backend": "serial", "url": box.url, "reply_timeout": 0.5,
                                          "boot_timeout": 1.0, **settings}, {})
    trigger.configure()
    return trigger


def test_one_test_cycle_reports_the_hit_time():
    noise = b"\x00\xfe\xff boot v2\r\n"  # a bootloader's bytes before the firmware runs
    with TriggerBoxEmulator(boot_noise=noise, booting_ids=1, hits=[(0.05, 1_250_000)]) as box:
        with open_trigger(box, expect_id="fullfield-triggerbox") as trigger:
            assert trigger.identity == "fullfield-triggerbox 1.0 P1"
            trigger.arm()
            assert trigger.status() == "ARMED"
            trigger.wait(2.0)
            event = trigger.read()
        assert box.received == ["ID?", "ID?", "DISARM", "ARM", "STATUS?", "DISARM"]
    assert event.source == "serial" and event.time == pytest.approx(1.25)
    assert event.hit_times == (0.0,) and not event.double_hit


def test_second_hit_in_the_window_is_a_double_hit_and_later_ones_are_not():
    hits = [(0.02, 5_000_000), (0.03, 5_012_000), (0.6, 5_600_000)]
    with TriggerBoxEmulator(hits=hits) as box, open_trigger(box, double_hit_window=0.2) as trigger:
        trigger.arm()
        trigger.wait(2.0)
        event = trigger.read()
    assert event.double_hit and event.hit_times == pytest.approx((0.0, 0.012))


def test_hit_times_survive_the_box_clock_wrapping():
    hits = [(0.02, 2**32 - 5_000), (0.03, 7_000)]
    with TriggerBoxEmulator(hits=hits) as box, open_trigger(box, double_hit_window=0.2) as trigger:
        trigger.arm()
        trigger.wait(2.0)
        assert trigger.read().hit_times == pytest.approx((0.0, 0.012))


def test_fire_makes_the_box_report_a_hit():
    with TriggerBoxEmulator(clock_us=3_000_000) as box, open_trigger(box, double_hit_window=0.0) as trigger:
        with pytest.raises(DriverError, match="cannot fire while configured; call arm"):
            trigger.fire()
        trigger.arm()
        trigger.fire()
        trigger.wait(1.0)
        event = trigger.read()
    assert 3.0 <= event.time < 13.0 and event.hit_times == (0.0,)


def test_no_hit_within_the_timeout():
    with TriggerBoxEmulator() as box, open_trigger(box) as trigger:
        trigger.arm()
        with pytest.raises(DriverError, match=r"no hit within 0.2 s; check that the hammer"):
            trigger.wait(0.2)


def test_box_error_reply_is_a_driver_error():
    with TriggerBoxEmulator(errors={"ARM": "ERR 4 output short"}) as box, open_trigger(box) as trigger:
        with pytest.raises(DriverError, match=r"the box reports error 4 \(output short\) while ARM"):
            trigger.arm()


def test_command_without_reply_times_out():
    with TriggerBoxEmulator(silent={"ARM"}) as box, open_trigger(box) as trigger:
        with pytest.raises(DriverError, match=r"no reply to ARM within 0.5 s"):
            trigger.arm()


def test_lost_device_is_a_driver_error():
    with TriggerBoxEmulator(drop_after="ARM") as box, open_trigger(box) as trigger:
        trigger.arm()
        with pytest.raises(DriverError, match=r"lost the box \(.*disconnected.*\); check the USB cable"):
            trigger.wait(2.0)
        with pytest.raises(DriverError, match="link to the box was lost"):
            trigger.wait(1.0)


def test_wrong_protocol_or_identity_is_refused():
    with TriggerBoxEmulator(identity="fullfield-triggerbox 2.0 P2") as box:
        with pytest.raises(DriverError, match="speaks protocol 'P2', this driver speaks P1"):
            open_trigger(box)
    with TriggerBoxEmulator(identity="other-box 1.0 P1") as box:
        with pytest.raises(DriverError, match="expected 'fullfield-triggerbox'"):
            open_trigger(box, expect_id="fullfield-triggerbox")


def test_a_box_that_never_answers_id():
    with TriggerBoxEmulator(booting_ids=1000) as box:
        with pytest.raises(DriverError, match=r"no answer to ID\? within 0.3 s"):
            open_trigger(box, boot_timeout=0.3)


def test_loopback_cable_echo_is_not_a_box():
    # pyserial's loop:// returns what is written, like a loopback plug or a
    # device that echoes: the handshake must not take the echo for an answer.
    trigger = SerialTrigger({"url": "loop://", "boot_timeout": 0.3})
    with pytest.raises(DriverError, match=r"no answer to ID\?"):
        trigger.configure()
    trigger.close()


def test_port_that_cannot_be_opened():
    trigger = SerialTrigger({"url": "socket://127.0.0.1:1"})  # nothing listens on port 1
    with pytest.raises(DriverError, match="cannot open the port .*check the port name or URL"):
        trigger.configure()
    trigger.close()


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ({}, "lacks the required key 'url'"),
        ({"url": "COM5", "reply_timeout": 0}, "reply_timeout must be positive"),
        ({"url": "COM5", "double_hit_window": -1.0}, "double_hit_window must be >= 0"),
        ({"url": "COM5", "baud": 9600}, "did you mean 'baudrate'"),
    ],
)
def test_bad_settings_are_config_errors(section, message):
    with pytest.raises(ConfigError, match=message):
        registry.create("trigger", {"backend": "serial", **section}, {})


def test_simulated_box_url_runs_a_whole_test_in_process():
    url = "triggerbox://?hit_after=0.05&bounce_after=0.012&clock_us=4294912296"
    with SerialTrigger({"url": url, "double_hit_window": 0.1}) as trigger:
        trigger.configure()
        assert trigger.identity.startswith("fullfield-triggerbox-sim") and trigger.status() == "IDLE"
        trigger.arm()
        trigger.wait(2.0)
        event = trigger.read()
        assert trigger.status() == "FIRED"
    # the box clock wrapped between the two hits; the bounce is still 12 ms later
    assert event.double_hit and event.hit_times == pytest.approx((0.0, 0.012), abs=2e-6)
    with SerialTrigger({"url": "triggerbox://", "double_hit_window": 0.0}) as trigger:
        trigger.configure()
        trigger.arm()
        with pytest.raises(DriverError, match="no hit within 0.1 s"):
            trigger.wait(0.1)
        trigger.fire()
        trigger.wait(1.0)
        assert trigger.read().hit_times == (0.0,)
    with pytest.raises(DriverError, match="unknown option 'hit_at'"):
        SerialTrigger({"url": "triggerbox://?hit_at=1"}).configure()
