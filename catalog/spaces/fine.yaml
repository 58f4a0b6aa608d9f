# The default space at half its speed and offset steps: 244 types x 2 directions x
# 21 speeds x 5 angles x 8 offsets = 409,920 hypotheses (3.8 times the default's).
# At the true motion the default grid's nearest point costs 12.3 points of type in group
# ranks 1-3 (cavebank fidelity --on-grid, validation days of the two-year default world);
# this one 3.0. End to end, motion-only H_red with the signal re-rank on the same
# validation days, it adds 1.9 points of type [0.6, 3.4] (cat17 -0.5, ARC +0.1), for a
# bank 3.3 times as slow to build (12 min 11 s from the calibration, 372 MB) and a
# matching 3.7 times as slow (docs/measurements.md, "Fidelity at the true motion").
base: default.yaml
name: fine
speeds_mps: {start: 2, stop: 12, step: 0.5}
offsets_m: [-1.75, -1.25, -0.75, -0.25, 0.25, 0.75, 1.25, 1.75]
