# The default historical world: two years of an apron crossing at a mid-size airport.
# Read by cavebank.world; every number is a difficulty knob.
name: default
layout: paper
start_date: 2024-01-01
days: 731                    # 2024 is a leap year: two full years to 2025-12-31
seed: 20240101

traffic:
  # Movements a day: each day's mean is drawn in [min, max] (30-80, a busy stand
  # area of a regional hub), times a weekday factor (Mon..Sun), then Poisson.
  movements_per_day: {min: 30, max: 80}
  weekday_factor: [1.05, 1.0, 1.0, 1.05, 1.1, 0.85, 0.95]
  # Departure and arrival banks: [hour of day, weight, spread (h)].
  banks: [[6.5, 0.30, 1.0], [9.5, 0.15, 1.5], [13.0, 0.20, 2.0], [17.5, 0.25, 1.5],
          [21.0, 0.10, 1.5]]
  vehicle_share: 0.15
  vehicles: {TUG: 0.35, BUS: 0.35, CAR: 0.15, FUEL: 0.15}
  towed_share: 0.06          # aircraft towed by a TUG
  tow_bar_m: 4.0             # tug rear axle to the aircraft's nose gear
  # Type frequencies follow the catalog's US IFR operations (heavily skewed); every
  # type weighs at least this many operations, so rare types do occur.
  rare_type_floor_operations: 300
  aircraft_engine_classes: [Jet, Turboprop]
  arc_share: null            # letter -> share; null: as the prior has them
  type_share: {}             # type -> share (a hub carrier's fleet); {}: none fixed
  speed_mps: {median: 5.0, sigma: 0.35, min: 1.5, max: 12.0}   # lognormal, at the field
  towed_speed_mps: [1.0, 3.0]
  vehicle_speed_mps: [3.0, 10.0]
  max_accel_mps2: 0.1        # speed changes along the field at up to this rate
  speed_change_share: 0.5    # movements that accelerate or decelerate over the field
  stop_share: 0.04           # movements that stop on the field
  stop_s: [5.0, 40.0]
  offset_m: {sd: 0.6, max: 2.5}
  angle_deg: {sd: 1.5, max: 6.0}
  close_pair_share: 0.05     # a second object follows this many seconds behind
  close_pair_gap_s: [3.0, 15.0]
  unknown_label_share: 0.08  # movement-log rows without a type (ZZZZ)

magnetics:
  # Earth's field at the sensors, nT: x along the guiding line, y left, z up
  # (about 48 µT total, 66 deg inclination: central Europe, IGRF-13 at 50 N).
  earth_field_nT: [19000, 1500, -44000]
  # induced moment of a braked main wheel (brake, axle and wheel steel) with a tyre of
  # the reference diameter (an A320's 46 in); scales with (D / D_ref)^3
  wheel_moment_Am2: 6.0
  reference_tyre_diameter_m: 1.17
  engine_moment_Am2_2m: 60.0 # an engine 2 m in diameter; scales with (D / 2 m)^3
  fuselage_moment_Am2_per_m: 0.4   # seat rails, fittings: small, along the belly
  fuselage_height_m: 1.5
  vehicle_chassis_Am2_per_m: 6.0   # a steel chassis is strongly magnetic
  airframe_variation_sd: 0.25      # log-normal spread of each airframe's moments
  permanent_share: 0.3             # permanent moment, random direction, vs induced

geometry:
  # The world's own geometry of each type (cavebank.world.geometry, which cites every
  # range): drawn once per (seed, type) about the catalog record, or by fixed rules.
  model: drawn
  drawn:
    main_gear_load_share: [0.88, 0.95]     # of the maximum take-off mass
    nose_load_share: [0.06, 0.12]
    deflection_of_section_height: [0.30, 0.35]
    dual_spacing_per_diameter: [0.75, 1.10]
    axle_spacing_per_diameter: [1.05, 1.45]
    leg_gap_m: [0.3, 1.0]                  # between the bogies of two wing legs
    body_gear_lateral_per_gear_width: [0.12, 0.25]
    body_gear_aft_per_bogie_length: [0.6, 1.4]
    unbraked_wheel_share: [0.3, 0.6]       # a nose wheel's moment vs a braked wheel's
    table_rounding_ft: 0.1                 # the FAA table's resolution
    engine_shift_sd_m: 0.5
    engine_lateral_sd: 0.05
    engine_height_sd: 0.12
    min_nacelle_clearance_m: 0.3
    type_moment_sd: 0.3                    # brakes, axles, engine steel of a type
  # model: rules (the geometry of the forward model's kind, for the sweep's "off")
  rules:
    tyre_width_m: {intercept: 0.18, per_gear_width: 0.025}
    dual_spacing_per_tyre_width: 2.2
    axle_spacing_per_tyre_width: 3.2
    bogie_length_per_tyre_width: 2.6
    body_gear_lateral_per_gear_width: 0.2
    nose_tyre_width_fraction: 0.75
    nose_wheel_share: 0.5
    wheel_height_m: 0.5

sensors:
  burial_depth_m: 0.3
  burial_depth_sd_m: 0.02    # each sensor's own depth: a core-drilled hole's tolerance
  sample_hz: 10              # internal sampling while something is near
  quiet_step_s: 5.0          # internal sampling when nothing is near
  near_m: 12.0               # an object is near within this distance of a sensor
  deadband_nT: 40.0          # report when the reading moved this far from the last report
  heartbeat_s: 60.0          # ... or when this long has passed
  noise_nT: 3.0
  gain_sd: 0.03
  offset_sd_nT: 300.0
  orientation_sd_deg: 2.0
  drift_nT_per_K: [0.5, 3.0]
  diurnal_amplitude_K: 8.0   # surface temperature swing, peak at 15:00
  seasonal_amplitude_K: 10.0 # peak in mid July
  spike_rate_per_day: 2.0
  spike_nT: [500.0, 5000.0]
  packet_loss: 0.01
  clock_offset_sd_s: 0.02    # each sensor's clock error, redrawn daily
  clock_jitter_s: 0.004
