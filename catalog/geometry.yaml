# Forward-model geometry and magnetics (cavebank.objects, cavebank.simulate).
# Every detectable part is a rectangle in the body frame (x forward of the main gear,
# y to the left), made as a shapely polygon.

tyre:
  # Tyre width grows with the aircraft: 0.18 m + 0.025 x main gear width, which gives
  # 0.40 m for the A320 (46x17R20, 0.43 m), 0.50 m for the B777 (50x20R22, 0.51 m),
  # 0.24 m for a tow tractor. Diameter, the centre distance of the tyres of one axle
  # and the axle spacing of a tandem bogie are multiples of that width
  # (B777 bogie: 1.45 m axle spacing, 1.40 m track; A320: 0.93 m track).
  width_intercept_m: 0.18
  width_per_gear_width: 0.025
  diameter_per_width: 2.6
  dual_spacing_per_width: 2.2
  axle_spacing_per_width: 3.2

nose_gear:
  tyre_width_fraction: 0.75      # nose tyres are narrower than main tyres
  dual_when_main_wheels_over: 2  # twin nose wheels unless the main gear is two singles

body_gear:
  lateral_per_gear_width: 0.20   # body gears at +-0.2 W (B747 +-1.9 m of 12.4 m)
  aft_per_bogie_length: 1.0      # one bogie length behind the wing gear

magnetics:
  # The prior of the calibration (cavebank calibrate fits these on an archive's
  # labelled events and writes them, with a factor per type, into its own copy).
  # Relative magnetic moments: one main-gear wheel with its axle and brake = 1 at the
  # reference load, times (load per main wheel / reference)^exponent; the prior's
  # exponent 0 makes every wheel alike. 95 % of the maximum take-off mass on the main
  # gear is the FAA's pavement-design convention (AC 150/5320-6G, section 3.2.1).
  moment_per_wheel: 1.0
  wheel_load_share: 0.95
  wheel_load_ref_kg: 18500       # an A320's main wheel: 95 % of 78 t over 4 wheels
  wheel_load_exponent: 0.0
  # A nose wheel, as a share of a main wheel: smaller and without a brake. Calibrated by
  # `cavebank fidelity` on 100 labelled events of the training days of the default world
  # with its own geometry (world version 2; -n 100 --seed 1 --before 2025-03-14), true
  # classes in group ranks 1-3 at the true motion, type / cat17 / ARC (median type rank):
  # 0.5 25 / 55 / 66 % (14), 0.3 25 / 60 / 63 % (13), 0.15 27 / 64 / 68 % (10),
  # 0.1 24 / 61 / 64 % (10.5); with the gear height below, 0.15 gives 28 / 64 / 69 % (10).
  # (On world version 1, whose geometry was these rules, 0.5 was best.)
  nose_moment_per_wheel: 0.15
  # An engine's moment grows with its steel, i.e. with the cube of its size: the value
  # here is for a nacelle (or engine block) 2 m in diameter, scaled by (D / 2 m)^3.
  # With 1400 nT per unit (the default space's reporting) a 2 m engine 2 m up moves the
  # sensor below it by 1400 * 10 * (0.8 / 2.3)^3 = 589 nT and one 4 m to the side by
  # 48 nT (with the dipole factor of cavebank.simulate), beyond the 40 nT deadband.
  # Calibrated as the nose wheel (same 100 events): 6 gave 37 / 71 / 79 %, 10 gave
  # 29 / 73 / 78 %, 14 gave 27 / 74 / 77 % (median type rank 7, 9, 12); 10 keeps cat17
  # and ARC, the tasks the bank is reduced by.
  engine_moment_2m: {Jet: 10.0, Turboprop: 10.0, Diesel: 15.0, Petrol: 10.0}
  engine_diameter_exponent: 3.0  # steel volume of a geometrically similar engine
  type_factor: {}                # per type: every part's moment times this (calibration)
  # axle and brake steel above the ground; calibrated with the nose wheel (same events):
  # 0.4 gave 20 / 60 / 77 % at nose 0.5, 0.45 the figures above, 0.5 those at nose 0.15
  gear_height_m: 0.45

sensor:
  burial_depth_m: 0.3            # magnetometers sit 0.3 m under the apron surface
