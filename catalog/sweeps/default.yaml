# The default robustness sweep: one knob at a time around the default world, each point
# the whole pipeline on 90 days of a seed nothing was tuned on, all on the default bank
# (built by make two-year). `cavebank sweep --config catalog/sweeps/default.yaml`;
# a cluster runs `grid: full` through the same flow (2 x 4 x 2 x 2 x 2 x 2 = 256 points).
name: default
world: catalog/worlds/default.yaml
start_date: 2024-03-01
days: 90
seed: 909090
grid: one-at-a-time
space: catalog/spaces/default.yaml
bank: data/default/bank.zarr
match: catalog/match.yaml
motion_match: catalog/match-motion.yaml
data: data/sweeps/default
knobs:
  # each airframe's log-normal spread of its moments (uncited: the question of issue 7)
  airframe_spread:
    default: "0.25"
    values:
      "0": {magnetics: {airframe_variation_sd: 0.0}}
      "0.1": {magnetics: {airframe_variation_sd: 0.1}}
      "0.25": {}
      "0.4": {magnetics: {airframe_variation_sd: 0.4}}
  sensor_noise:
    default: x1
    values:
      x1: {}
      x2: {sensors: {noise_nT: 6.0}}
  # no deadband (every sample reported), no errors, no noise, no spikes, no radio loss
  ideal_sensors:
    default: "off"
    values:
      "off": {}
      "on":
        sensors: {deadband_nT: 0.0, noise_nT: 0.0, gain_sd: 0.0, offset_sd_nT: 0.0,
                  orientation_sd_deg: 0.0, drift_nT_per_K: [0.0, 0.0],
                  spike_rate_per_day: 0.0, packet_loss: 0.0, clock_offset_sd_s: 0.0,
                  clock_jitter_s: 0.0, burial_depth_sd_m: 0.0}
  speed_changes:
    default: "on"
    values:
      "off": {traffic: {speed_change_share: 0.0, stop_share: 0.0}}
      "on": {}
  # the paper's condition (catalog/worlds/paper-apron.yaml)
  traffic_mix:
    default: default
    values:
      default: {}
      paper-apron:
        traffic: {aircraft_engine_classes: [Jet], arc_share: {C: 0.70, D: 0.10, E: 0.20},
                  type_share: {A320: 0.21}, rare_type_floor_operations: 100000}
  # off: every type at the rule geometry of the forward model's own constants and every
  # sensor at 0.3 m. The world's geometry.rules (catalog/worlds/default.yaml) hold the
  # constants of world version 1; the forward model's nose wheel (0.15 of a main wheel)
  # and gear height (0.45 m) were recalibrated since, so they are set here
  # (tests/report/test_sweep.py compares every rule with catalog/geometry.yaml).
  geometry_deviations:
    default: "on"
    values:
      "off": {geometry: {model: rules, rules: {nose_wheel_share: 0.15, wheel_height_m: 0.45}},
              sensors: {burial_depth_sd_m: 0.0}}
      "on": {}
