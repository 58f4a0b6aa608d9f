"""Classification phi(E): the learned inverse classifiers of the events.

Owns the labelled dataset and its split (:mod:`.dataset`), the estimators behind one
interface (:mod:`.estimators`), their metrics (:mod:`.metrics`), persistence
(:mod:`.models`) and training (:mod:`.training`). May import :mod:`cavebank.scene`,
:mod:`cavebank.readings`, :mod:`cavebank.inverse` and the shared modules.
"""

# the algorithm version of the stage's output (cavebank.versioning): bump it when the
# output changes for the same input, and record the new golden digest
VERSION = 2
