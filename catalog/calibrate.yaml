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
