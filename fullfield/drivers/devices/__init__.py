"""The devices of a test behind one protocol per role, and the registry that picks a backend.

- `protocols`: `Camera`, `DAQ`, `Trigger` (configure, arm, wait, read, close);
- `registry`: ``register(role, name, "module:factory")`` and `open_device`; `backends`
  registers the real ones;
- real backends: `photron_file` (a Photron recording played as a camera), `nidaq` (with
  `nidaq_settings`; NI-DAQmx through nidaqmx), `serial_trigger` (the trigger box; `serial_sim`
  emulates it), `software_trigger` with `level_detect` (a level crossing in the DAQ's stream).

What belongs here: anything that talks to hardware or stands in for it. Vendor libraries load
only inside their backend module.
"""
