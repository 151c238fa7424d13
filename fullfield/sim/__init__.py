"""The virtual lab: a true structure and a hammer hit behind the drivers' protocols.

Importing `sim` registers its backends under the name ``sim`` for the
``camera``, ``daq`` and ``trigger`` roles (imported lazily, like the real
ones). Modules: `config` (the ``sim:`` section), `structure` (the true beam
and its modes), `response` (exact modal response to the hit), `lab` (the
`VirtualLab` all devices share), `daq`, `camera_model` and `frames` (what the
devices record), `devices` (the protocol implementations), `speckle` (the
speckle pattern and its exact renderer).

Conventions of the simulated test (also in /truth of its session file):
x runs along the beam from its left end; the hammer pushes along +y and the
accelerometers measure along +y; image rows point down (``rows_along = -y``),
columns along +x; pixel (r, c) covers [r - 0.5, r + 0.5] x [c - 0.5, c + 0.5],
the beam's left end at column ``/truth/camera/beam_left_px`` and its neutral
axis at row ``beam_axis_px`` (with ``camera.tilt_deg`` the point of the left
end on the axis, the axis turned by ``tilt_deg``, right end up: see
`sim.frames`). Time 0 is the trigger (the force crossing the
trigger level) for the camera and the DAQ alike.

Options for robustness studies, all off by default (the default lab's frames
and samples do not change): several notches (``sim.notch`` as a list), a
smooth soft zone (``sim.soft_zone.profile``), a soft pendulum-like
suspension (``sim.suspension``), a DSA anti-alias filter in the DAQ
(``daq.anti_alias``), lens vignetting (``camera.vignetting``), a beam
tilted in the image (``camera.tilt_deg``), the light drifting and flickering
between frames (``camera.illumination_drift``, ``camera.flicker``,
``camera.flicker_hz``), motion blur over an exposure (``camera.exposure``,
``camera.exposure_samples``) and a face without speckle, its edges its only
features (``sim.speckle.texture: edges``).
"""
from fullfield.drivers.devices.registry import register

register("camera", "sim", "fullfield.sim.devices:camera_factory")
register("daq", "sim", "fullfield.sim.devices:daq_factory")
register("trigger", "sim", "fullfield.sim.devices:trigger_factory")
