# The forward calibration the golden digests are computed at (tests/test_golden.py): a
# copy of catalog/geometry.yaml as it was when they were recorded, kept fixed.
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
  # Relative magnetic moments: one main-gear wheel with its axle and brake = 1.
  moment_per_wheel: 1.0
  # the moment laws of the calibration at their prior (every wheel alike, engines by
  # the cube of their diameter): the golden outputs predate them
  wheel_load_share: 0.95
  wheel_load_ref_kg: 18500
  wheel_load_exponent: 0.0
  engine_diameter_exponent: 3.0
  # A nose wheel: lighter than a main wheel with its brake. Calibrated with the detection
  # emulation (catalog/spaces/*.yaml reporting; before its dipole factor, at 1000 nT per
  # unit) by `cavebank fidelity` on 100 labelled events of the default world's training
  # days (--before 2025-03-14 --seed 1), true classes in group ranks 1-3 at the true
  # motion, type / cat17 / ARC: 0.3 28 / 71 / 75 %, 0.5 29 / 73 / 78 %, 0.8 25 / 69 / 73 %.
  # The threshold model (no reporting) wanted 1.6: with its hard range cutoff the nose set
  # only its footprint on the along line.
  nose_moment_per_wheel: 0.5
  # An engine's moment grows with its steel, i.e. with the cube of its size: the value
  # here is for a nacelle (or engine block) 2 m in diameter, scaled by (D / 2 m)^3.
  # With 1400 nT per unit (the default space's reporting) a 2 m engine 2 m up moves the
  # sensor below it by 1400 * 10 * (0.8 / 2.3)^3 = 589 nT and one 4 m to the side by
  # 48 nT (with the dipole factor of cavebank.simulate), beyond the 40 nT deadband.
  # Calibrated as the nose wheel (same 100 events): 6 gave 37 / 71 / 79 %, 10 gave
  # 29 / 73 / 78 %, 14 gave 27 / 74 / 77 % (median type rank 7, 9, 12); 10 keeps cat17
  # and ARC, the tasks the bank is reduced by.
  engine_moment_2m: {Jet: 10.0, Turboprop: 10.0, Diesel: 15.0, Petrol: 10.0}
  gear_height_m: 0.5             # axle and brake steel above the ground

sensor:
  burial_depth_m: 0.3            # magnetometers sit 0.3 m under the apron surface
