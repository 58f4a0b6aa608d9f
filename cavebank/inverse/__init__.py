"""Inverse modeling: from recorded readings to events and their motion.

Owns detection (:mod:`.detect`), ST-DBSCAN clustering (:mod:`.cluster`), the events,
their cluster and event fusion and features (:mod:`.events`), the motion estimate
(:mod:`.motion`), the events store (:mod:`.eventstore`), the run over an archive
(:mod:`.run`) and its evaluation against the movement log (:mod:`.evaluation`). May
import :mod:`cavebank.scene`, :mod:`cavebank.readings` and the shared modules; never
:mod:`cavebank.forward` or :mod:`cavebank.world`.
"""

# the algorithm version of the stage's output (cavebank.versioning): bump it when the
# output changes for the same input, and record the new golden digest
VERSION = 3
