"""cavebank: CavePerception's simulation bank, inverse models and matching.

The public API: what users and their notebooks import, from ``cavebank`` itself, whatever
the layout inside (each name is loaded from its stage on first use, so ``import
cavebank`` stays cheap). Documented in ``docs/api.md``.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_API = {
    # the bank (forward modeling)
    "open_bank": "cavebank.forward.bank", "activation": "cavebank.forward.bank",
    "read_coordinates": "cavebank.forward.bank", "read_layout": "cavebank.forward.bank",
    "simulate": "cavebank.forward.simulate", "Motion": "cavebank.forward.simulate",
    "load_space": "cavebank.forward.hypotheses",
    # the scene
    "load_objects": "cavebank.scene.objects", "load_layout": "cavebank.scene.field",
    # the archive of readings
    "open_day": "cavebank.readings.archive", "read_day": "cavebank.readings.archive",
    "read_movements": "cavebank.readings.archive", "load_world": "cavebank.world.generation",
    # inverse modeling
    "smoothed_zscore": "cavebank.zscore", "st_dbscan": "cavebank.inverse.cluster",
    "read_events": "cavebank.inverse.eventstore",
    "read_activation": "cavebank.inverse.eventstore",
    "read_classification": "cavebank.inverse.eventstore",
    # matching
    "sdist": "cavebank.match.sdist", "sdist_many": "cavebank.match.sdist",
    "SimulationSet": "cavebank.match.sdist", "line_columns": "cavebank.scene.field",
    "masked": "cavebank.match.matching", "masked_bits": "cavebank.match.matching",
    "read_matches": "cavebank.match.matching", "read_scores": "cavebank.match.matching",
    # identification
    "read_identification": "cavebank.identify.identification",
    "read_live": "cavebank.identify.identification",
    "read_provisional": "cavebank.identify.identification",
    # the live path
    "Live": "cavebank.live.service", "DetectionStream": "cavebank.live.stream",
    # settings
    "inverse_settings": "cavebank.settings", "match_settings": "cavebank.settings",
    "train_settings": "cavebank.settings", "pipeline_settings": "cavebank.settings",
}
__all__ = sorted(_API)


def __getattr__(name: str):
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'cavebank' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_API})
