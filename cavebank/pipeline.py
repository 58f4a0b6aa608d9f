"""A pipeline configuration (``catalog/pipelines/*.yaml``): which space, world and
matching settings, and where every store of a run lies."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from cavebank.errors import CatalogError

ROOT = Path(__file__).resolve().parent.parent
_KEYS = ("name", "space", "world", "data", "match", "probabilistic_match")


@dataclass(frozen=True)
class PipelineConfig:
    """Inputs and stores of one pipeline (paths absolute).

    Attributes
    ----------
    name : str
    space, world, match, probabilistic_match : str
        Hypothesis space, world and matching settings YAML files.
    data : str
        Folder of the stores: ``bank.zarr``, ``archive``, ``events.zarr``, ``models``,
        ``matches``, ``matches-probabilistic``, ``matches-motion``, ``identification``,
        ``identification-probabilistic``, ``identification-motion``, ``report``.
    inbox : str or None
        Folder whose readings files the nightly schedule imports (None: generate the
        world's next day).
    motion_match : str or None
        Matching settings of H_red from the motion only (a CavePerception row of its own
        and the report's second view of the group ranks); None: not run.
    shared_bank : str or None
        A bank store of another pipeline of the same space to use instead of
        ``DATA/bank.zarr`` (several worlds, one bank).
    """

    name: str
    space: str
    world: str
    data: str
    match: str
    probabilistic_match: str
    inbox: str | None = None
    motion_match: str | None = None
    shared_bank: str | None = None

    def store(self, name: str) -> str:
        """Path of one store of the run."""
        return str(Path(self.data) / name)

    @property
    def bank(self) -> str:
        return self.shared_bank or self.store("bank.zarr")

    @property
    def archive(self) -> str:
        return self.store("archive")

    @property
    def events(self) -> str:
        return self.store("events.zarr")

    @property
    def models(self) -> str:
        return self.store("models")

    @property
    def matches(self) -> str:
        return self.store("matches")

    @property
    def probabilistic_matches(self) -> str:
        return self.store("matches-probabilistic")

    @property
    def motion_matches(self) -> str:
        return self.store("matches-motion")

    @property
    def identification(self) -> str:
        return self.store("identification")

    @property
    def probabilistic_identification(self) -> str:
        return self.store("identification-probabilistic")

    @property
    def motion_identification(self) -> str:
        return self.store("identification-motion")

    @property
    def report(self) -> str:
        return self.store("report")


def load_pipeline(path: str | Path) -> PipelineConfig:
    """Read a pipeline YAML; relative paths are taken from the repository root."""
    path = Path(path)
    raw = yaml.safe_load(path.read_text()) or {}
    for key in _KEYS:
        if key not in raw:
            raise CatalogError(str(path), "pipeline", key, "missing")

    def absolute(p: str | None) -> str | None:
        return None if p is None else str(p if Path(p).is_absolute() else ROOT / p)

    return PipelineConfig(raw["name"], *(absolute(raw[k]) for k in _KEYS[1:]),
                          inbox=absolute(raw.get("inbox")),
                          motion_match=absolute(raw.get("motion_match")),
                          shared_bank=absolute(raw.get("bank")))
