"""The real device backends of `drivers`, registered by name.

Each entry is a ``"module:factory"`` path, imported only when a config asks
for it, so that nidaqmx and pyserial load only with their own backend. The
virtual lab's backends (``sim``) register themselves from the ``sim``
package.
"""
from drivers.registry import register

register("camera", "photron-file", "drivers.photron_file:factory")
register("daq", "nidaqmx", "drivers.nidaq:factory")
register("trigger", "serial", "drivers.serial_trigger:factory")
register("trigger", "software", "drivers.software_trigger:factory")
