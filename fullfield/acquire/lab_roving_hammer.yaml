# Preset: the paper's accelerometer experiment on the virtual lab, a roving
# hammer: the two accelerometers stay at 100 and 300 mm and the hammer hits 9
# points, one DAQ block per hit into one session file (/daq holds the first
# hit, /roving every hit; acquire.roving.read_roving reads them). No camera.
#   acquire --sim --preset roving-hammer --out roving.h5
session:
  roving:
    positions: [0.05, 0.10, 0.15, 0.20, 0.25, 0.30, 0.35, 0.40, 0.45]
camera: null
