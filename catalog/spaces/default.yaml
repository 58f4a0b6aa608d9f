# H0 of the default bank: every catalog type (240 aircraft, 4 ground vehicles) on a
# grid of apron taxi motions. 244 types x 2 directions x 21 speeds x 5 angles x
# 8 offsets = 409,920 hypotheses. The speed and offset steps are half those of
# catalog/spaces/coarse.yaml: at the true motion, the coarse grid's nearest point costs
# 12.3 points of type in group ranks 1-3 on the two-year default world's validation days
# (cavebank fidelity --on-grid), this grid 3.0; issue 25 sets the limit at 5. Angles
# made twice as fine gave nothing (docs/measurements.md, "Fidelity at the true motion").
name: default
layout: paper
objects:
  vehicles: [TUG, BUS, CAR, FUEL]
directions: [1, -1]
# Apron and taxilane speeds: 2 to 12 m/s (about 4 to 23 kt; FAA AC 150/5300-13B
# designs taxilanes for 15 kt, and taxiing rarely exceeds 20-25 kt on straight taxiways).
speeds_mps: {start: 2, stop: 12, step: 0.5}
angles_deg: [-4, -2, 0, 2, 4]
offsets_m: [-1.75, -1.25, -0.75, -0.25, 0.25, 0.75, 1.25, 1.75]
start_position_m: 120
# Aircraft towed nose first by a tow tractor (the movement log's towed_by; 5.9 % of the
# two-year world's aircraft movements), simulated as the aircraft with the TUG's parts
# ahead of its nose gear. Untowed, their events' nearest type was the TUG for 30 % of them
# (99.7 % of the events whose nearest type was the TUG were towed aircraft). Chosen on
# the two-year world's training days (before 2025-03-14): the towing speeds cover the
# towed movements' 1-99 % (1.03-3.79 m/s) at the grid's step; the tow bar (from the nose
# gear to the tug's rear axle) by the true type in group ranks 1-3 at the true motion,
# signal score, 100 towed training events: untowed 21.0 %, 4 m 28.0 %, 4.5 m 30.0 %,
# 5 m 33.0 %, 5.5 m 30.0 %, 6 m 26.0 % (docs/measurements.md, "Towed aircraft").
towed:
  by: TUG
  speeds_mps: {start: 1.0, stop: 4.0, step: 0.5}
  tow_bar_m: 5.0
# The forward model's sensor (cavebank.reporting): the simulated field, in nT, through
# the sensors' deadband reporting and the smoothed z-score of catalog/inverse.yaml, as
# recorded events are made. The signal is evaluated within detection_range_m of a part
# (beyond 6 m a 2 m engine moves a sensor by less than the deadband).
detection_range_m: 6.0
reporting:
  # Field of a unit signal (one main-gear wheel 0.8 m above the sensor), nT: calibrated
  # with `cavebank fidelity` on 300 training-day events (-n 300 --seed 1 --before
  # 2025-03-14), type / cat17 / ARC in group ranks 1-3 at the true motion: 1200 nT
  # 28 / 65 / 77 %, 1400 30 / 65 / 77 %, 1700 29 / 64 / 73 %, 2000 29 / 63 / 72 %
  # (without the dipole factor, 1000 nT: 25 / 64 / 77 %; see catalog/geometry.yaml).
  nT_per_unit: 1400.0
  deadband_nT: 40.0          # the sensors' reporting deadband (their firmware setting)
  noise_nT: 0.0              # no simulated noise: types of one geometry tie exactly
dt_s: 0.1
seed: 20250101
chunk_size: 512
