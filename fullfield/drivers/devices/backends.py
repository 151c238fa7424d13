"""The real device backends of `drivers`, registered by name.

Each entry is a ``"module:factory"`` path, imported only when a config asks
for it, so that nidaqmx and pyserial load only with their own backend. The
virtual lab's backends (``sim``) register themselves from the ``sim``
package.
"""
from fullfield.drivers.devices.registry import register

register("camera", "photron-file", "fullfield.drivers.devices.photron_file:factory")
register("daq", "nidaqmx", "fullfield.drivers.devices.nidaq:factory")
register("trigger", "serial", "fullfield.drivers.devices.serial_trigger:factory")
register("trigger", "software", "fullfield.drivers.devices.software_trigger:factory")
