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
#   kept where they raise the score of a sample of training events by the ranks of their
#   true types by the matching's signal score on its perpendicular line
#   (catalog/match-motion-signal.yaml), the type's own events losing none; kept only if
#   the choice made without each half of the sample's days also gains on that half.
#   400 events, seed 3 (the sample an experiment chose on first). Tried: the types with 2
#   or more events in the sample, then the 10 aircraft types most often among the 3
#   nearest of the events whose own type is not (the thieves: the P8 was the nearest
#   type of 16 of 300 validation events with no event of its own in the sample).
#   Objective graded (an event scores its hits at depths 1, 2 and 3: 3 at rank 1, 1 at
#   rank 3). Both chosen on the training days first: a choice made on 400 events of half
#   of them and scored on the other half's (1,600 events cached, 4 draws of the halves)
#   adds 4.2 points to the held-out share with the plain hits, 5.7 graded, 5.2 with the
#   hits and thieves, 7.9 graded with thieves, each in every draw; 800 events add 1 point
#   more at twice the cost, and a cap of 8 events per type loses. Then on the two-year
#   default world's validation days (as above), against the rules' 47.3 / 79.0 / 81.7 %:
#   the plain hits 53.3 / 78.7 / 84.0 % (group ranks 40.2 / 80.9 / 83.2 % motion-only,
#   4,555 events), graded without thieves 52.0 / 78.3 / 84.3 % (40.6 / 79.9 / 83.5 %),
#   graded with thieves 52.7 / 78.0 / 84.7 % (43.1 / 80.3 / 84.3 %: type +2.8 [+1.9,
#   +3.8], cat17 -0.6 [-1.2, 0.0], ARC +1.1 [+0.6, +1.7] over the plain hits, by day).
# - The engines' height and lateral offset (engine_height_log_step, engine_lateral_log_step,
#   on the logarithms of factors on the catalog's placement): the placement rule's
#   semi-span fractions differ by 10 % between the A320 and the B777 and its heights rest
#   on one ground clearance (catalog/acd.yaml), so a type's engines may sit 10 % further
#   in or out and 20 % higher or lower. With these four candidates more, on the training
#   days the sample's held-out share is 52.8 % against 50.0 % (the same sample and laws),
#   and on the validation days (as above) the fidelity is 54.7 / 78.3 / 84.7 % against
#   52.7 / 78.0 / 84.7 % (type +2.0 [-1.1, +5.3] by day; per type 41.2 against 39.2 %).
#   50 of 60 types keep a shape, 15 of them an engine height (10 jets lower), 3 a lateral
#   factor. Their lower height is not a law: every jet without a shape of its own at
#   e^-0.2 loses on validation (type -0.3, per type 37.5 against 41.2 %).
type_geometry:
  method: ranking
  min_passes: 3
  rounds: 2
  log_step: 0.2
  engine_step_m: 1.0
  engine_height_log_step: 0.2
  engine_lateral_log_step: 0.1
  # The engines' shift by half the first step too (0 m: not tried). The 1 m step is
  # coarse for a type whose engines sit a few decimetres off the catalog's placement:
  # at the true motion the B737 ranked 1-3 for 30 % of its 30 validation events at 0 m
  # and 53 % with its engines 1 m forward. With 0.5 m among the candidates the choice
  # keeps it for the B737, A21N, B738 and E75S, and the fidelity (cavebank fidelity, 300
  # validation events, seed 1, signal score) is 66.0 / 89.7 / 91.3 % against 60.3 /
  # 89.7 / 91.0 % (type +5.7 [+2.6, +8.8] by day, `--against`; the B737 83 %, the other
  # types 64.1 against 63.7 %); on the test days, once, +1.7 [-0.6, +4.2]. On the check
  # worlds' validation days (each its own calibration, 300 events, 2024-05-12..29) type
  # +1.7 [+0.0, +3.0] (check-seed), -0.3 [-1.2, +0.0] (check-noisy), +3.7 [+1.6, +6.1]
  # (check-mix); cat17 and ARC within 0.3.
  engine_fine_step_m: 0.5
  # Every part's moment e^-0.3 and e^+0.3 over the type factor its passes gave (the
  # shrunk factor of cavebank.calibrate.fit): a factor that takes a type from its own
  # events is judged by the same sample as the shapes. check-seed's B38M took a factor of
  # 1.45 from its 25 passes and no test event ranked it 1-3; at the laws' 1.0, 5 of 6 did.
  # Chosen on check-seed's validation days (its own calibration with each step, cavebank
  # fidelity, 300 events, seed 1, 2024-05-12..29, signal score, --against the step of 0):
  # 0.3 type +2.7 [+0.8, +4.7], cat17 +1.0 [+0.0, +2.0], ARC +0.0; 0.5 type +0.7 [-1.1,
  # +2.5]. At 0.3 the ranking moves 6 types' moments (the B38M to 0.74, so 1.08 in all;
  # the A319 0.66 -> 0.89, the A306 0.83 -> 1.12), the other 3 further from them.
  moment_log_step: 0.3
  workers: 2
  ranking: {events: 400, seed: 3, min_events: 2, top: 3, objective: graded, thieves: 10,
            lines: [perpendicular], folds: 2}
