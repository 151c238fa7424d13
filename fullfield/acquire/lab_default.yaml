# fullfield lab config: the virtual lab of the paper's real experiment.
# `acquire --sim --out test.h5` runs exactly this; `acquire config` prints it.
# Each device section's `backend:` picks the device (sim, photron-file, nidaqmx,
# serial, software); the other keys are that backend's settings. SI units.

session:
  timeout: 60.0          # s to wait for the trigger and the data
  video_mode: link       # link: the session file points at the .cihx; copy: frames copied in

camera:
  backend: sim
  fps: 8000.0            # Nyquist 4 kHz: above the modes up to 3.8 kHz and the 2 kHz band
  duration: 0.4          # s, pretrigger included (the paper: 100 kfps x 1 s)
  pretrigger: 0.01       # s
  mm_per_px: 0.515       # the beam's 500 mm are 971 px
  sensor: [1024, 1024]   # width, height px (Photron FASTCAM SA-Z)
  roi: [476, 0, 72, 1024]  # row0, col0, height, width on the sensor (px, rows first)
  bits: 12
  full_well: 20000.0     # electrons at full scale
  read_noise: 20.0       # electrons rms
  offset: 64.0           # black level, DN
  psf_sigma: 0.8         # px: the optics' Gaussian blur (lens + pixel crosstalk)
  vignetting: 0.0        # relative loss of light at the image's corners (0 to 0.8)
  tilt_deg: 0.0          # the beam's axis in the image, degrees (+: right end higher; |t| <= 3)
  illumination_drift: 0.0  # relative change of the light per s (e.g. -0.05: it fades 5 %/s)
  flicker: 0.0           # relative rms of the light from frame to frame (0 to 0.2)
  flicker_hz: null       # null: random per frame; else a sinusoid at this frequency (100: mains lamps)
  exposure: null         # s, <= 1/fps: motion blur over a window centred on each frame (null: none)
  exposure_samples: null # instants averaged over the exposure (null: enough for 0.1 px between them)

daq:
  backend: sim
  sample_rate: 51200.0
  duration: 0.4
  pretrigger: 0.01
  adc_bits: 24
  anti_alias: false      # true: a DSA card's linear-phase FIR (flat to 0.45 fs, -120 dB from 0.55 fs)
  channels:              # sensitivity in V per SI unit; noise rms in the SI unit
    - {name: force, kind: force, position: 0.1, sensitivity: 0.00225, noise: 0.02, range: 5.0}
    - {name: acc1, kind: acceleration, position: 0.1, sensitivity: 0.00051, noise: 0.03, range: 5.0}
    - {name: acc2, kind: acceleration, position: 0.3, sensitivity: 0.00051, noise: 0.03, range: 5.0}

trigger:
  backend: sim
  level: 5.0             # N on the hammer's force
  double_hit_window: 0.02  # s after the trigger in which a second hit is flagged

# The nominal model the test is of (written to /structure; the updating starts from it).
structure:
  length: 0.5
  height: 0.015
  width: 0.010
  E: 180.0e+9
  density: 7400.0
  n_elements: 999
  theory: timoshenko
  poisson: 0.3
  shear_coefficient: 0.8333333333333334
  point_masses:
    - {position: 0.1, mass: 0.004}
    - {position: 0.3, mass: 0.004}
  supports: free-free

# The virtual lab's true structure and hit (used by the sim backends only).
sim:
  seed: 0
  beam:                  # true beam: 15 x 10 mm steel, stiffer than nominal
    length: 0.5
    height: 0.015
    width: 0.010
    E: 190.0e+9
    density: 7400.0
    poisson: 0.3
    shear_coefficient: 0.8333333333333334
    theory: timoshenko
    n_elements: 2000     # finer than the 999 elements of the model that is updated
    point_masses:        # the two 4 g accelerometers
      - {position: 0.1, mass: 0.004}
      - {position: 0.3, mass: 0.004}
  notch:                 # 3 mm deep, 20 mm wide, in the middle: height 15 -> 12 mm
                         # (three modes do not resolve the depth of a much narrower cut)
    position: 0.25
    width: 0.020
    depth: 0.003
    sides: both          # both: 1.5 mm from top and bottom; top/bottom: one-sided (as the paper's)
                         # several: a list, e.g. [{position: 0.15}, {position: 0.35, width: 0.01}]
  soft_zone: null        # e.g. {start: 0.30, end: 0.31, E: 36.0e+9, profile: sharp}  (or smooth: a raised cosine)
  suspension:            # foam pads: bounce and rock modes at 36 and 38 Hz
    positions: [0.112, 0.388]
    stiffness: 16000.0   # N/m per pad
    damping: 0.1
  damping: 0.005         # modal damping of the elastic modes (or a list, lowest mode first)
  max_frequency: 3800.0  # Hz: the modes up to here make the response
  band: 2000.0           # Hz: the band the test must resolve
  hammer:
    position: 0.1
    peak: 300.0          # N: about 0.1 px of bending, 1.8 px of rigid motion
    width: 0.00025       # s (a hard tip)
    double_hit: null     # e.g. {delay: 0.002, ratio: 0.3}
  speckle:
    grid_step: 6.0
    speckle_size: 3.5
    randomness: 0.35
    size_variation: 0.2
    background: 0.85
    contrast: 0.7
    dark: 0.05
    texture: speckle     # speckle, or edges: a bare face (its edges, ends and notches the only features)
