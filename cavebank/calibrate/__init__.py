"""Calibration: the forward model's magnetics fitted on an archive's labelled events.

Owns the passes a fit reads (:mod:`.passes`: each training event's recorded deviations
beside the forward model's unit signals at its known motion), the fit of the moment
laws, the gear height and the per-type factors on those signals (:mod:`.fit`), each
type's own shape fitted to its passes (:mod:`.shape`) or chosen by the ranking on
training events (:mod:`.choice`), the whole fit in its order (:mod:`.calibration`), and
the calibration store that the bank build takes (:mod:`.store`). May import scene, forward,
readings (the archive's readings and movement log), inverse and classify (the split saved
with the models): never :mod:`cavebank.world`, its physics or its files, which the layout
test and a test of the files it opens check.
"""

# the algorithm version of the stage's output (cavebank.versioning): bump it when the
# output changes for the same input
VERSION = 9
