# The scenario matrix of benchmarks/coverage_intervals.py (issue 30): the 13 scenarios of
# robustness_scenarios.yaml (included, first) and those below. Each `lab` is an overlay on the
# default virtual lab (acquire/lab_default.yaml, merged key by key; a list replaces the
# default's list), `analysis` optional `--set` overrides of analyze, `family` the kind of anomaly
# (every family holds at least two noise seeds, sim.seed), `tags` for --only.
#
# What is scored follows from the session's /truth (notches, soft zone, or nothing: a healthy
# beam); `node_of_mode: 3` marks a notch placed on a curvature node of the free-free beam's third
# bending mode (coverage_intervals.py checks the position against the FE model of the default beam:
# 0.1786 and 0.3203 m for the healthy true beam, E 190 GPa, both 4 g accelerometers).
#
# `acceptance`: the fast subset (`coverage_intervals.py --fast`, `make test`): one notched beam, one
# healthy beam, the node case, the double hit.

include: [robustness_scenarios.yaml]

acceptance: [default, healthy_foam_seed5, node3_left_seed10, double_hit]

# The family of each included robustness scenario.
families:
  default: notch20
  notch20_offcentre: notch20
  notch20_quarter_seed1: notch20
  fps16k_short_small_frame: notch20
  notch5_pendulum_at_sensor: notch5
  notch10_foam_hammer_away: node3          # 0.32 m: on mode 3's curvature node, the hammer away
  notch10_near_sensor: notch10
  notch10_near_end: notch10
  fps5k_long: notch10
  realistic_daq_tilt_vignetting: notch10
  healthy_pendulum: healthy
  two_notches: two_notches
  smooth_soft_zone: soft_zone

x-channels-hammer-at-0.2: &hammer_02
  - {name: force, kind: force, position: 0.2, sensitivity: 0.00225, noise: 0.02, range: 5.0}
  - {name: acc1, kind: acceleration, position: 0.1, sensitivity: 0.00051, noise: 0.03, range: 5.0}
  - {name: acc2, kind: acceleration, position: 0.3, sensitivity: 0.00051, noise: 0.03, range: 5.0}

x-channels-hammer-at-0.3: &hammer_03
  - {name: force, kind: force, position: 0.3, sensitivity: 0.00225, noise: 0.02, range: 5.0}
  - {name: acc1, kind: acceleration, position: 0.1, sensitivity: 0.00051, noise: 0.03, range: 5.0}
  - {name: acc2, kind: acceleration, position: 0.3, sensitivity: 0.00051, noise: 0.03, range: 5.0}

x-pendulum: &pendulum {positions: [0.112, 0.388], stiffness: 540.0, damping: 0.005}

scenarios:
  # -- healthy beams: every "detected" is a false alarm (with healthy_pendulum, seed 0)
  - name: healthy_foam_seed5
    family: healthy
    tags: [healthy]
    lab: {sim: {seed: 5, notch: null}}

  - name: healthy_foam_hammer_away_seed6
    family: healthy
    tags: [healthy]
    lab: {sim: {seed: 6, notch: null, hammer: {position: 0.2}}, daq: {channels: *hammer_02}}

  - name: healthy_pendulum_hammer_away_seed7
    family: healthy
    tags: [healthy]
    lab: {sim: {seed: 7, notch: null, suspension: *pendulum, hammer: {position: 0.2}}, daq: {channels: *hammer_02}}

  - name: healthy_foam_hammer_at_acc2_seed8
    family: healthy
    tags: [healthy]
    lab: {sim: {seed: 8, notch: null, hammer: {position: 0.3}}, daq: {channels: *hammer_03}}

  # -- the default notch (20 mm, 3 mm deep, midspan) with another noise seed
  - name: default_seed13
    family: notch20
    lab: {sim: {seed: 13}}

  # -- notches on a curvature node of mode 3 (35 % of the height, 10 mm wide)
  - name: node3_left_seed10
    family: node3
    node_of_mode: 3
    lab: {sim: {seed: 10, notch: {position: 0.1786, width: 0.010, depth: 0.00525}}}

  - name: node3_right_seed14
    family: node3
    node_of_mode: 3
    lab: {sim: {seed: 14, notch: {position: 0.3203, width: 0.010, depth: 0.00525}, suspension: *pendulum}}

  # -- a 5 mm wide notch, 35 % deep, on foam (the pendulum one is notch5_pendulum_at_sensor)
  - name: notch5_foam_seed9
    family: notch5
    lab: {sim: {seed: 9, notch: {position: 0.27, width: 0.005, depth: 0.00525}}}

  # -- a 10 mm notch 35 % deep off the symmetric middle
  - name: notch10_deep_seed16
    family: notch10
    lab: {sim: {seed: 16, notch: {position: 0.4, width: 0.010, depth: 0.00525}}}

  # -- two notches of different size
  - name: two_notches_seed11
    family: two_notches
    lab: {sim: {seed: 11, notch: [{position: 0.12, width: 0.010, depth: 0.00525}, {position: 0.36, width: 0.020}]}}

  # -- a sharp modulus drop, no notch
  - name: soft_zone_sharp_seed12
    family: soft_zone
    lab: {sim: {seed: 12, notch: null, soft_zone: {start: 0.19, end: 0.21, E: 100.0e+9, profile: sharp}}}

  # -- the double hit (the preset `acquire --sim --preset double-hit`, and a later, stronger one)
  - name: double_hit
    family: double_hit
    tags: [bad_data]
    lab: {sim: {hammer: {double_hit: {delay: 0.002, ratio: 0.3}}}}

  - name: double_hit_seed15
    family: double_hit
    tags: [bad_data]
    lab: {sim: {seed: 15, hammer: {double_hit: {delay: 0.003, ratio: 0.5}}}}
