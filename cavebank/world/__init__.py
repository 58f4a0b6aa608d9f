"""The historical world and the recorded readings: what the sensors saw.

Owns the world model that generates realistic readings of traffic (:mod:`.traffic`,
:mod:`.generation`, :mod:`.history`), the archive of readings and its movement log
(:mod:`.archive`), and the import of real readings (:mod:`.ingest`). Physically and
geometrically different from the forward model: imports :mod:`cavebank.scene` and the
shared modules, never :mod:`cavebank.forward`.
"""

# the algorithm version of the stage's output (cavebank.versioning): bump it when the
# output changes for the same input, and record the new golden digest
VERSION = 2
