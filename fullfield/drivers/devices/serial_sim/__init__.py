"""pyserial URL handlers of fullfield: a simulated trigger box at ``triggerbox://``.

pyserial finds a handler for ``scheme://`` as the module ``protocol_<scheme>``
of a package listed in ``serial.protocol_handler_packages``;
`drivers.devices.serial_trigger` adds this package there before opening a port.
"""
