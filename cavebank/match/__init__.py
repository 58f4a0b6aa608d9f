"""Matching: recorded events against the bank by the time-invariant Hamming distance.

Owns sdist and its kernels (:mod:`.sdist`), H_red (:mod:`.reduction`), dissimilarity
groups and group ranks (:mod:`.ranking`), and the matching run with its results store
(:mod:`.matching`). May import every stage below it but the world (scene, forward,
readings, inverse, classify) and the shared modules.
"""

# the algorithm version of the stage's output (cavebank.versioning): bump it when the
# output changes for the same input, and record the new golden digest
VERSION = 2
