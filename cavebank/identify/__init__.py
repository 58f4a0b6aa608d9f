"""Identification: CavePerception's answer for every event.

Owns the evidence of the matching (:mod:`.evidence`), its combination with phi(E)
fitted in training (:mod:`.combination`), and the identification store that operators
and reports read (:mod:`.identification`). May import every stage below it but the world.
"""

# the algorithm version of the stage's output (cavebank.versioning): bump it when the
# output changes for the same input, and record the new golden digest
VERSION = 10
