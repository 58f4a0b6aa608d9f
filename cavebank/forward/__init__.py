"""Forward modeling: every plausible object and motion simulated over the field.

Owns the hypothesis space H0 (:mod:`.hypotheses`), the simulation of one hypothesis
(:mod:`.simulate`), the emulation of the sensors' reporting and detection on simulated
readings (:mod:`.emulation`), and the bank of activation matrices B(D_S) (:mod:`.bank`).
May import :mod:`cavebank.scene` and the shared modules; never :mod:`cavebank.inverse`
nor :mod:`cavebank.world`.
"""

# the algorithm version of the stage's output (cavebank.versioning): bump it when the
# output changes for the same input, and record the new golden digest
VERSION = 2
