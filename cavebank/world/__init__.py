"""The synthetic world: an airport apron whose traffic and magnetics make the readings.

Owns the world model that generates realistic readings of traffic (:mod:`.traffic`,
:mod:`.generation`, :mod:`.history`), written into the archive through
:mod:`cavebank.readings` like any other source of readings. Physically and geometrically
different from the forward model: imports :mod:`cavebank.scene`,
:mod:`cavebank.readings` and the shared modules, never :mod:`cavebank.forward`; no stage
that reads readings imports it (the report's fidelity check alone, which compares the
forward model with the world's own physics).
"""

# the algorithm version of the stage's output (cavebank.versioning): bump it when the
# output changes for the same input, and record the new golden digest
VERSION = 2
