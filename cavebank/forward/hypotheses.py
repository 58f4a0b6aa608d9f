"""The hypothesis space H0: object types x direction x speed x angle x lateral offset.

A space is read from ``catalog/spaces/*.yaml`` into a frozen :class:`HypothesisSpace`;
its :meth:`~HypothesisSpace.grid` enumerates the hypotheses in a fixed order (type, then
direction, speed, angle, offset), which is the bank's ``hypothesis`` index. A space with
a ``towed`` section then enumerates every aircraft type again, towed by a vehicle at the
towing speeds, in the same order: the untowed hypotheses keep their indices.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from cavebank.errors import CatalogError
from cavebank.scene.objects import ObjectType, towed
from cavebank.settings import ObjectSelection, space_settings

#: The fields of a space's towing, left out of its canonical text when it tows nothing
#: (a space written before towing keeps its fingerprint).
TOWING_FIELDS = ("towed_by", "towed_types", "towed_speeds", "tow_bar_m")


def object_key(type_: str, towed_by: str) -> str:
    """The key of a hypothesis's simulated object: its type, or ``TYPE+VEHICLE`` when
    towed ('' ``towed_by``: not towed)."""
    return f"{type_}+{towed_by}" if towed_by else type_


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
    towed_by : str or None
        The vehicle that tows (``towed.by``), or None: nothing towed.
    towed_types : tuple of str
        The aircraft types of ``types``, each towed too.
    towed_speeds : tuple of float
        Towing speeds, m/s (the other axes are the space's).
    tow_bar_m : float
        From the nose gear to the towing vehicle's rear axle, metres.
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
    towed_by: str | None = None
    towed_types: tuple[str, ...] = ()
    towed_speeds: tuple[float, ...] = ()
    tow_bar_m: float = 0.0

    @property
    def size(self) -> int:
        """Number of hypotheses."""
        per_speed = len(self.directions) * len(self.angles) * len(self.offsets)
        return per_speed * (len(self.types) * len(self.speeds)
                            + len(self.towed_types) * len(self.towed_speeds))

    def simulated_objects(self, objects: dict[str, ObjectType]) -> dict[str, ObjectType]:
        """The objects the grid simulates, by :func:`object_key`: each type of the space,
        and each towed type with its towing vehicle
        (:func:`cavebank.scene.objects.towed`)."""
        out = {t: objects[t] for t in self.types}
        for t in self.towed_types:
            out[object_key(t, self.towed_by)] = towed(objects[t], objects[self.towed_by],
                                                      self.tow_bar_m)
        return out

    def grid(self, objects: dict[str, ObjectType]) -> pd.DataFrame:
        """All hypotheses in bank order, with their labels from the catalog.

        Returns
        -------
        pandas.DataFrame
            Columns ``type``, ``arc``, ``cat17``, ``direction``, ``speed``, ``angle``,
            ``offset``, ``towed_by`` ('' where not towed); index 0..size-1 is the
            hypothesis index.
        """
        rows = [(*r, "") for r in itertools.product(
            self.types, self.directions, self.speeds, self.angles, self.offsets)]
        rows += [(*r, self.towed_by) for r in itertools.product(
            self.towed_types, self.directions, self.towed_speeds, self.angles, self.offsets)]
        df = pd.DataFrame(rows, columns=["type", "direction", "speed", "angle", "offset",
                                         "towed_by"])
        df.insert(1, "arc", [objects[t].arc for t in df["type"]])
        df.insert(2, "cat17", np.array([objects[t].cat17 for t in df["type"]], dtype=np.int8))
        df["direction"] = df["direction"].astype(np.int8)
        for c in ("speed", "angle", "offset"):
            df[c] = df[c].astype(np.float32)
        return df

    def canonical(self) -> str:
        """A canonical JSON text of the space (for fingerprints); without the towing
        fields where nothing is towed."""
        d = asdict(self)
        if self.towed_by is None:
            for f in TOWING_FIELDS:
                del d[f]
        return json.dumps(d, sort_keys=True, separators=(",", ":"))


def _select_types(sel: ObjectSelection, objects: dict[str, ObjectType],
                  path: str) -> tuple[str, ...]:
    """The space's object types: the named (or every aircraft) type filtered by ARC,
    cat17 and IFR operations, then the named vehicles."""
    if sel.types is not None:
        for i, t in enumerate(sel.types):
            if t not in objects:
                raise CatalogError(path, f"objects.types[{i}]", "types", f"unknown type {t!r}")
        chosen = list(dict.fromkeys(sel.types))
    else:
        chosen = [t for t, o in objects.items() if o.kind == "aircraft"]
    chosen = [t for t in chosen
              if objects[t].kind == "vehicle" or (
                  (sel.arc is None or objects[t].arc in sel.arc)
                  and (sel.cat17 is None or objects[t].cat17 in sel.cat17)
                  and objects[t].ifr_operations >= sel.min_ifr_operations)]
    for i, v in enumerate(sel.vehicles):
        if v not in objects or objects[v].kind != "vehicle":
            raise CatalogError(path, f"objects.vehicles[{i}]", "vehicles",
                               f"unknown vehicle {v!r}")
        if v not in chosen:
            chosen.append(v)
    if not chosen:
        raise CatalogError(path, "objects", "objects", "no object type is selected")
    return tuple(chosen)


def load_space(path: str | Path, objects: dict[str, ObjectType]) -> HypothesisSpace:
    """Read and validate a hypothesis-space YAML file (:class:`cavebank.settings.
    SpaceSettings`), its types resolved against the object catalog.

    Parameters
    ----------
    path : str or Path
        ``catalog/spaces/NAME.yaml``.
    objects : dict
        The object catalog (:func:`cavebank.scene.objects.load_objects`), to resolve types.

    Raises
    ------
    CatalogError
        Naming the file, the YAML key (record) and the field: an unknown or missing key,
        an unknown type, a negative or zero speed, a direction other than +-1, ...
    """
    s = space_settings(path)
    types = _select_types(s.objects, objects, str(path))
    tow = {}
    if s.towed is not None:
        by = s.towed.by
        if by not in objects or objects[by].kind != "vehicle":
            raise CatalogError(str(path), "towed", "by", f"unknown vehicle {by!r}")
        tow = {"towed_by": by, "towed_speeds": tuple(s.towed.speeds_mps),
               "tow_bar_m": s.towed.tow_bar_m,
               "towed_types": tuple(t for t in types if objects[t].kind == "aircraft")}
    return HypothesisSpace(
        name=s.name, layout=s.layout, types=types,
        directions=tuple(s.directions), speeds=tuple(s.speeds_mps),
        angles=tuple(s.angles_deg), offsets=tuple(s.offsets_m),
        start_position=s.start_position_m, detection_range=s.detection_range_m,
        noise_level=s.noise_level or 0.0, dt=s.dt_s, seed=s.seed, chunk_size=s.chunk_size,
        reporting=None if s.reporting is None else tuple(s.reporting.model_dump().items()),
        **tow,
    )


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
