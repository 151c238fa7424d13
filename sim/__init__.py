"""The virtual lab: a true structure and a hammer hit behind the drivers' protocols.

Importing `sim` registers its backends under the name ``sim`` for the
``camera``, ``daq`` and ``trigger`` roles (imported lazily, like the real
ones). Modules: `config` (the ``sim:`` section), `structure` (the true beam
and its modes), `response` (exact modal response to the hit), `lab` (the
`VirtualLab` all devices share), `daq`, `camera_model` and `frames` (what the
devices record), `devices` (the protocol implementations), `speckle` (the
speckle pattern and its exact renderer).
"""
from drivers.registry import register

register("camera", "sim", "sim.devices:camera_factory")
register("daq", "sim", "sim.devices:daq_factory")
register("trigger", "sim", "sim.devices:trigger_factory")
