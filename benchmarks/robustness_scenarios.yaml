# The scenario matrix of benchmarks/robustness.py: each `lab` is an overlay on the default
# virtual lab (acquire/lab_default.yaml, merged key by key; a list replaces the default's list),
# `analysis` optional `--set` overrides of analyze, `narrowest_notch_mm` the acceptance class
# (depth within 35 % below 10 mm, else 20 %), `score` what is scored (`notches`, the default;
# `healthy`: no dip may appear; `soft`: a modulus anomaly, scored on E and frequencies only),
# `tags` for --only.
#
# Suspensions: `foam` (the default: bounce and rock at 36-38 Hz, damping 0.1) or `pendulum`
# (540 N/m per pad, 6.7-7 Hz, damping 0.005: rigid motion that lasts the whole record), or
# none (a free beam drifting after the hit). Accelerometers at 0.1 and 0.3 m.

x-channels-hammer-at-0.2: &hammer_02
  - {name: force, kind: force, position: 0.2, sensitivity: 0.00225, noise: 0.02, range: 5.0}
  - {name: acc1, kind: acceleration, position: 0.1, sensitivity: 0.00051, noise: 0.03, range: 5.0}
  - {name: acc2, kind: acceleration, position: 0.3, sensitivity: 0.00051, noise: 0.03, range: 5.0}

x-pendulum: &pendulum {positions: [0.112, 0.388], stiffness: 540.0, damping: 0.005}

scenarios:
  - name: default
    tags: [core]
    narrowest_notch_mm: 20
    lab: {}

  - name: notch20_offcentre
    tags: [core, fast]
    narrowest_notch_mm: 20
    lab: {sim: {notch: {position: 0.35}}}

  - name: notch5_pendulum_at_sensor
    # The independent recording's case: a 5 mm notch cut 35 % deep at 0.37 L, soft suspension,
    # the hammer at the 100 mm accelerometer.
    tags: [core, fast]
    narrowest_notch_mm: 5
    lab: {sim: {notch: {position: 0.185, width: 0.005, depth: 0.00525}, suspension: *pendulum}}

  - name: notch10_foam_hammer_away
    # The notch at mode 3's node (322 mm, where that mode does not bend) and the hammer near
    # another of its nodes: the hardest to locate.
    tags: [core]
    narrowest_notch_mm: 10
    lab:
      sim: {notch: {position: 0.32, width: 0.010}, hammer: {position: 0.2}}
      daq: {channels: *hammer_02}

  - name: notch10_near_sensor
    tags: [core]
    narrowest_notch_mm: 10
    lab: {sim: {notch: {position: 0.29, width: 0.010}}}

  - name: notch10_near_end
    tags: [core, fast]
    narrowest_notch_mm: 10
    lab: {sim: {notch: {position: 0.07, width: 0.010}, suspension: *pendulum}}

  - name: notch20_quarter_seed1
    tags: [core]
    narrowest_notch_mm: 20
    lab: {sim: {seed: 1, notch: {position: 0.125}, suspension: *pendulum, hammer: {position: 0.2}},
          daq: {channels: *hammer_02}}

  - name: fps5k_long
    tags: [core]
    narrowest_notch_mm: 10
    lab:
      sim: {seed: 2, notch: {position: 0.2, width: 0.010}}
      camera: {fps: 5000.0, duration: 0.5}
      daq: {duration: 0.5}

  - name: fps16k_short_small_frame
    tags: [core]
    narrowest_notch_mm: 20
    lab:
      sim: {seed: 3, notch: {position: 0.27}}
      camera: {fps: 16000.0, duration: 0.2, roi: [480, 0, 64, 1024], read_noise: 40.0}
      daq: {duration: 0.2}

  - name: healthy_pendulum
    # No anomaly at all: whatever dips the route reports are false alarms.
    tags: [core]
    score: healthy
    narrowest_notch_mm: 20
    lab: {sim: {notch: null, suspension: *pendulum}}

  - name: two_notches
    tags: [core]
    narrowest_notch_mm: 10
    lab: {sim: {notch: [{position: 0.15, width: 0.010}, {position: 0.34, width: 0.010}]}}

  - name: smooth_soft_zone
    # A smooth modulus dip (raised cosine, 190 -> 120 GPa over 40 mm) and no notch: the
    # heights take it (E is updated as one global value), so it is scored on E and frequencies.
    tags: [core]
    score: soft
    narrowest_notch_mm: 20
    lab: {sim: {notch: null, soft_zone: {start: 0.28, end: 0.32, E: 120.0e+9, profile: smooth}}}

  - name: realistic_daq_tilt_vignetting
    # DAQ noise as a real lab's (force 0.05 N, acceleration 0.05 m/s^2 rms, anti-alias filter),
    # the camera 1 deg off level with 30 % vignetting and more read noise.
    tags: [core]
    narrowest_notch_mm: 10
    lab:
      sim: {seed: 4, notch: {position: 0.36, width: 0.010}}
      camera: {tilt_deg: 1.0, vignetting: 0.3, read_noise: 40.0}
      daq:
        anti_alias: true
        channels:
          - {name: force, kind: force, position: 0.1, sensitivity: 0.00225, noise: 0.05, range: 5.0}
          - {name: acc1, kind: acceleration, position: 0.1, sensitivity: 0.00051, noise: 0.05, range: 5.0}
          - {name: acc2, kind: acceleration, position: 0.3, sensitivity: 0.00051, noise: 0.05, range: 5.0}
