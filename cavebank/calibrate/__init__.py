"""Calibration: the forward model's magnetics fitted on an archive's labelled events.

Owns the passes a fit reads (:mod:`.passes`: each training event's recorded deviations
beside the forward model's unit signals at its known motion), the fit of the moment
laws, the gear height and the per-type factors on those signals (:mod:`.fit`), and the
calibration store that the bank build takes (:mod:`.store`). May import scene, forward,
inverse and classify (the split saved with the models), and of world only the archive's
reader (:mod:`cavebank.world.archive`): never the world's physics or its files, which
a test checks.
"""

# the algorithm version of the stage's output (cavebank.versioning): bump it when the
# output changes for the same input
VERSION = 3
