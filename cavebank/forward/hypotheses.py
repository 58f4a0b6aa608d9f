"""The hypothesis space H0: object types x direction x speed x angle x lateral offset.

A space is read from ``catalog/spaces/*.yaml`` into a frozen :class:`HypothesisSpace`;
its :meth:`~HypothesisSpace.grid` enumerates the hypotheses in a fixed order (type, then
direction, speed, angle, offset), which is the bank's ``hypothesis`` index.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from cavebank.errors import CatalogError
from cavebank.scene.objects import ObjectType
from cavebank.settings import resolve

_REQUIRED = ("name", "layout", "objects", "directions", "speeds_mps", "angles_deg",
             "offsets_m", "start_position_m", "detection_range_m", "dt_s")


@dataclass(frozen=True)
class HypothesisSpace:
    """A grid of hypotheses and the scalar settings of its simulations.

    Attributes
    ----------
    name : str
    layout : str
        Layout name or path (see :func:`cavebank.scene.field.load_layout`).
    types : tuple of str
        Object type codes.
    directions : tuple of int
        +1 moves towards +x along the guiding line, -1 towards -x.
    speeds : tuple of float
        m/s, positive.
    angles : tuple of float
        Heading off the guiding line, degrees, counter-clockwise positive.
    offsets : tuple of float
        Lateral offset of the main gear centre from the guiding line at x = 0, metres
        (+y is left of the +x direction).
    start_position : float
        Distance of the main gear centre before the crossing point at t = 0, metres.
    detection_range : float
        Horizontal distance within which a sensor sees a part, metres (with
        ``reporting``: within which its signal is evaluated).
    noise_level : float
        Signal noise of the threshold model, standard deviation as a fraction of the
        activation threshold (0 with ``reporting``).
    dt : float
        Time step of the activation matrices, seconds.
    seed : int
        Seed of the simulation noise (each hypothesis draws from (seed, index)).
    chunk_size : int
        Hypotheses per bank chunk (one task writes one chunk).
    reporting : tuple of (str, float) pairs or None
        The detection emulation's sensor (``reporting:`` in the YAML: ``nT_per_unit``,
        ``deadband_nT``, ``noise_nT``; cavebank.forward.emulation), or None for the threshold
        model.
    """

    name: str
    layout: str
    types: tuple[str, ...]
    directions: tuple[int, ...]
    speeds: tuple[float, ...]
    angles: tuple[float, ...]
    offsets: tuple[float, ...]
    start_position: float
    detection_range: float
    noise_level: float
    dt: float = 0.1
    seed: int = 0
    chunk_size: int = 512
    reporting: tuple[tuple[str, float], ...] | None = None

    @property
    def size(self) -> int:
        """Number of hypotheses."""
        return (len(self.types) * len(self.directions) * len(self.speeds)
                * len(self.angles) * len(self.offsets))

    def grid(self, objects: dict[str, ObjectType]) -> pd.DataFrame:
        """All hypotheses in bank order, with their labels from the catalog.

        Returns
        -------
        pandas.DataFrame
            Columns ``type``, ``arc``, ``cat17``, ``direction``, ``speed``, ``angle``,
            ``offset``; index 0..size-1 is the hypothesis index.
        """
        rows = itertools.product(self.types, self.directions, self.speeds, self.angles,
                                 self.offsets)
        df = pd.DataFrame(list(rows), columns=["type", "direction", "speed", "angle", "offset"])
        df.insert(1, "arc", [objects[t].arc for t in df["type"]])
        df.insert(2, "cat17", np.array([objects[t].cat17 for t in df["type"]], dtype=np.int8))
        df["direction"] = df["direction"].astype(np.int8)
        for c in ("speed", "angle", "offset"):
            df[c] = df[c].astype(np.float32)
        return df

    def canonical(self) -> str:
        """A canonical JSON text of the space (for fingerprints)."""
        return json.dumps(asdict(self), sort_keys=True, separators=(",", ":"))


def _axis(raw: object, path: str, key: str, field: str) -> tuple[float, ...]:
    if isinstance(raw, dict):
        try:
            start, stop, step = (float(raw[k]) for k in ("start", "stop", "step"))
        except KeyError as err:
            raise CatalogError(path, key, err.args[0], "missing in a range") from None
        if step <= 0:
            raise CatalogError(path, key, "step", f"must be positive, got {step}")
        values = list(np.round(np.arange(start, stop + step / 2, step), 6))
    elif isinstance(raw, list):
        values = raw
    else:
        raise CatalogError(path, key, field, "must be a list or a {start, stop, step} range")
    if not values:
        raise CatalogError(path, key, field, "empty")
    out = []
    for i, v in enumerate(values):
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise CatalogError(path, f"{key}[{i}]", field, f"not a number: {v!r}") from None
        if not np.isfinite(f):
            raise CatalogError(path, f"{key}[{i}]", field, f"not finite: {v!r}")
        out.append(f)
    return tuple(out)


def _select_types(raw: dict, objects: dict[str, ObjectType], path: str) -> tuple[str, ...]:
    if not isinstance(raw, dict):
        raise CatalogError(path, "objects", "objects", "must be a mapping")
    if "types" in raw:
        types = raw["types"]
        if not isinstance(types, list):
            raise CatalogError(path, "objects.types", "types", "must be a list")
        for i, t in enumerate(types):
            if t not in objects:
                raise CatalogError(path, f"objects.types[{i}]", "type", f"unknown type {t!r}")
        chosen = list(dict.fromkeys(types))
    else:
        chosen = [t for t, o in objects.items() if o.kind == "aircraft"]
    arcs = raw.get("arc")
    cats = raw.get("cat17")
    min_ops = raw.get("min_ifr_operations", 0)
    chosen = [t for t in chosen
              if objects[t].kind == "vehicle" or (
                  (arcs is None or objects[t].arc in arcs)
                  and (cats is None or objects[t].cat17 in cats)
                  and objects[t].ifr_operations >= min_ops)]
    for i, v in enumerate(raw.get("vehicles", [])):
        if v not in objects or objects[v].kind != "vehicle":
            raise CatalogError(path, f"objects.vehicles[{i}]", "type", f"unknown vehicle {v!r}")
        if v not in chosen:
            chosen.append(v)
    if not chosen:
        raise CatalogError(path, "objects", "types", "no object type is selected")
    return tuple(chosen)


def load_space(path: str | Path, objects: dict[str, ObjectType]) -> HypothesisSpace:
    """Read and validate a hypothesis-space YAML file.

    Parameters
    ----------
    path : str or Path
        ``catalog/spaces/NAME.yaml``.
    objects : dict
        The object catalog (:func:`cavebank.scene.objects.load_objects`), to resolve types.

    Raises
    ------
    CatalogError
        Naming the file, the YAML key (record) and the field: a missing key, an unknown
        type, a negative or zero speed, a direction other than +-1, ...
    """
    p = str(path)
    try:
        raw = yaml.safe_load(resolve(path).read_text())
    except yaml.YAMLError as err:
        raise CatalogError(p, "-", "-", f"not valid YAML: {err}") from None
    if not isinstance(raw, dict):
        raise CatalogError(p, "-", "-", "must be a YAML mapping")
    for key in _REQUIRED:
        if key not in raw:
            raise CatalogError(p, key, key, "missing field")
    speeds = _axis(raw["speeds_mps"], p, "speeds_mps", "speed")
    for i, s in enumerate(speeds):
        if s <= 0:
            raise CatalogError(p, f"speeds_mps[{i}]", "speed", f"must be positive, got {s} m/s")
    directions = _axis(raw["directions"], p, "directions", "direction")
    for i, d in enumerate(directions):
        if d not in (1.0, -1.0):
            raise CatalogError(p, f"directions[{i}]", "direction", f"must be +1 or -1, got {d}")
    angles = _axis(raw["angles_deg"], p, "angles_deg", "angle")
    for i, a in enumerate(angles):
        if abs(a) >= 45:
            raise CatalogError(p, f"angles_deg[{i}]", "angle",
                               f"{a} degrees is not a crossing along the guiding line")
    scalars = {}
    for key, lo in (("start_position_m", 0.0), ("detection_range_m", 0.0), ("dt_s", 0.0)):
        v = _axis([raw[key]], p, key, key)[0]
        if v <= lo:
            raise CatalogError(p, key, key, f"must be positive, got {v}")
        scalars[key] = v
    if "noise_level" not in raw and "reporting" not in raw:
        raise CatalogError(p, "noise_level", "noise_level",
                           "missing field (the threshold model's noise; or give reporting)")
    if "noise_level" in raw and "reporting" in raw:
        raise CatalogError(p, "noise_level", "noise_level",
                           "the threshold model's noise has no meaning beside reporting "
                           "(its noise is reporting.noise_nT)")
    noise = _axis([raw.get("noise_level", 0.0)], p, "noise_level", "noise_level")[0]
    if noise < 0:
        raise CatalogError(p, "noise_level", "noise_level", f"must be >= 0, got {noise}")
    chunk = int(raw.get("chunk_size", 512))
    if chunk < 1:
        raise CatalogError(p, "chunk_size", "chunk_size", f"must be >= 1, got {chunk}")
    reporting = _reporting(raw.get("reporting"), p)
    return HypothesisSpace(
        name=str(raw["name"]), layout=str(raw["layout"]),
        types=_select_types(raw["objects"], objects, p),
        directions=tuple(int(d) for d in directions), speeds=speeds, angles=angles,
        offsets=_axis(raw["offsets_m"], p, "offsets_m", "offset"),
        start_position=scalars["start_position_m"],
        detection_range=scalars["detection_range_m"], noise_level=noise,
        dt=scalars["dt_s"], seed=int(raw.get("seed", 0)), chunk_size=chunk,
        reporting=reporting,
    )


_REPORTING = ("nT_per_unit", "deadband_nT", "noise_nT")


def _reporting(raw: object, p: str) -> tuple[tuple[str, float], ...] | None:
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise CatalogError(p, "reporting", "reporting", f"must be a mapping, got {raw!r}")
    out = []
    for key in _REPORTING:
        if key not in raw:
            raise CatalogError(p, "reporting", key, "missing")
        v = _axis([raw[key]], p, f"reporting.{key}", key)[0]
        if v < 0 or (v == 0 and key == "nT_per_unit"):
            raise CatalogError(p, "reporting", key, f"must be positive, got {v}")
        out.append((key, v))
    unknown = sorted(set(raw) - set(_REPORTING))
    if unknown:
        raise CatalogError(p, "reporting", unknown[0], "unknown key")
    return tuple(out)


@dataclass(frozen=True)
class RealHypothesis:
    """H_real: what inverse modeling says of one event; None is unknown (a wildcard).

    Attributes
    ----------
    object_class : str or None
        Predicted type, cat17 (as ``"cat17:N"``) or ARC (as ``"arc:X"``).
    direction : int or None
    speed : float or None
        m/s.
    angle : float or None
        Degrees.
    """

    object_class: str | None
    direction: int | None
    speed: float | None
    angle: float | None

    @property
    def scenario(self) -> str:
        """The paper's four scenarios: ``i`` class and motion, ``ii`` class only,
        ``iii`` motion only, ``iv`` neither (motion = direction and speed)."""
        cls = self.object_class is not None
        motion = self.direction is not None and self.speed is not None
        return {(True, True): "i", (True, False): "ii", (False, True): "iii",
                (False, False): "iv"}[(cls, motion)]

    @classmethod
    def from_estimates(cls, object_class: str | None, direction: int, speed: float,
                       angle: float) -> RealHypothesis:
        """From inverse estimates where 0 / NaN mark unknown components."""
        def known(v: float) -> float | None:
            return None if v is None or not np.isfinite(v) else float(v)
        return cls(object_class, None if direction == 0 else int(direction), known(speed),
                   known(angle))
