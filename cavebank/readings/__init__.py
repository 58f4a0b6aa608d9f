"""The readings: what the sensors reported, and what moved over them (the movement log).

Owns the archive store (:mod:`.archive`: readings by day and batch, the movement log,
the quarantine) and the import of readings files into it with their quarantine
(:mod:`.ingest`). Whatever made the readings (the synthetic world of
:mod:`cavebank.world`, a sensor gateway, another simulator) writes through this stage;
the inverse models, the calibration, the matching and the live path read through it.
Imports :mod:`cavebank.scene` (the sensor layout) and the shared modules only: never the
world that may have generated the readings.
"""

