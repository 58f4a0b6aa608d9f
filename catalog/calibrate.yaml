# Calibrating the forward model on an archive's labelled training events
# (cavebank.calibrate; `cavebank calibrate`). Read by cavebank.settings.CalibrationSettings.
max_per_type: 25         # events of one type at most (rare types whole)
max_events: 2500         # events in all (a seeded sample when more)
seed: 0
margin_s: 3.0            # quiet time recorded on each side of an event, s
row_step: 2              # every second row of 0.1 s: the field changes over metres
max_cells: 600000        # cells of the laws' least squares (a seeded sample)
scale_nT: 40.0           # residuals on ln(1 + |s| / 40 nT): the sensors' deadband
gear_height_m: {min: 0.2, max: 1.2}   # the profile's search interval, m
# The Earth field's direction the fit starts from (the vector field model of
# cavebank.forward.simulate) where the prior geometry names none: inclination below the
# horizontal, declination of its horizontal part from the site's guiding line, degrees.
# 66 deg is the inclination at 50 deg N in central Europe (IGRF-13, NOAA NCEI's magnetic
# field calculator); the declination from the guiding line depends on how the apron lies,
# so the fit starts from 0 and takes it from the recordings.
earth_field: {inclination_deg: 66.0, declination_deg: 0.0}
# A factor per type on every part's moment (one), or one on its wheels and one on its
# engines (per_part), each shrunk toward the laws by its type's passes. Chosen on the
# two-year default world's validation days (cavebank fidelity, 300 events, signal score):
# per_part puts the true type in ranks 1-3 for 45.3 % against 47.3 % with one.
type_factors: one
# Each type's own shape: its wheels' height, a factor on its tyre width (bogie width,
# wheel spacings) and its engines' fore-aft shift. First steps e^0.2 (22 %) on height and
# tyre, 1 m on the engines.
# - passes (cavebank.calibrate.shape): searched on the type's passes with the laws held,
#   halved each round (2 rounds reach e^0.3 and 1.5 m), kept where it predicts the type's
#   left-out passes better than the rules. Not chosen: on the two-year default world's
#   validation days (cavebank fidelity, 300 events, signal score) it puts the true type /
#   cat17 / ARC in ranks 1-3 for 48.3 / 74.3 / 81.0 % against 47.3 / 79.0 / 81.7 % with
#   the rules: the shaped types' own events gain (50.0 -> 57.0 %) and the other types'
#   lose as much (67.2 -> 60.2 %), the shaped types now nearer to them.
# - ranking (cavebank.calibrate.choice): the candidates one first step from the rules,
#   kept where they raise the share of a sample of training events whose true type ranks
#   among the 3 nearest by the matching's signal score on its perpendicular line
#   (catalog/match-motion-signal.yaml), the type's own events losing none; kept only if
#   the choice made without each half of the sample's days also gains on that half.
#   400 events, seed 3 (the sample an experiment chose on first). Chosen on the two-year
#   default world's validation days (as above): 53.3 / 78.7 / 84.0 % against the rules'
#   47.3 / 79.0 / 81.7 %; the motion-only matching's group ranks 40.2 / 80.9 / 83.2 %
#   against 35.7 / 79.5 / 81.5 % (catalog/match-motion-signal.yaml, 4,555 events).
type_geometry:
  method: ranking
  min_passes: 3
  rounds: 2
  log_step: 0.2
  engine_step_m: 1.0
  workers: 2
  ranking: {events: 400, seed: 3, min_events: 2, top: 3, lines: [perpendicular], folds: 2}
