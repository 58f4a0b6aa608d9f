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
  # A nose wheel counts at least as much as a main wheel: with the detection range as a
  # hard cutoff, a part of moment >= 1 is seen over the whole range, so this sets the
  # nose gear's footprint on the along line. Calibrated with `cavebank fidelity` on 300
  # labelled events of the default world's training days (--before 2025-03-14 --seed 1):
  # true classes in group ranks 1-3 at the true motion, type / cat17 / ARC, 8.7 / 52.7 /
  # 75.7 % at 0.8, 10.3 / 58.0 / 81.3 % at 1.6 (a 0.8 single nose wheel under-draws the
  # nose of small aircraft, whose sparse simulations then win too often).
  nose_moment_per_wheel: 1.6
  # An engine's moment grows with its steel, i.e. with the cube of its size: the value
  # here is for a nacelle (or engine block) 2 m in diameter, scaled by (D / 2 m)^3.
  # With the 1/r^3 falloff this leaves under-wing jet engines (1.6-2.4 m up) visible and
  # high-wing turboprop and rear-fuselage engines (about 3 m up) below threshold.
  engine_moment_2m: {Jet: 16.0, Turboprop: 16.0, Diesel: 24.0, Petrol: 16.0}
  gear_height_m: 0.5             # axle and brake steel above the ground

sensor:
  burial_depth_m: 0.3            # magnetometers sit 0.3 m under the apron surface
