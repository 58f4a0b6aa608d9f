"""The traffic model: who crosses the field when, how fast, where and how.

A day's schedule is drawn from the world's ``traffic`` knobs with a generator seeded by
(world seed, day index), so a day is the same whenever and wherever it is made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cavebank.scene.objects import ObjectType


@dataclass(frozen=True)
class Movement:
    """One object crossing the field.

    Attributes
    ----------
    movement_id : str
    t_cross : float
        Seconds after the day's midnight UTC at which the main gear centre passes the
        crossing point (x = 0 in the field's frame).
    object_type : str
        Catalog type (the truth, also for unknown-labelled log rows).
    towed_by : str or None
        Vehicle type of a tug pulling an aircraft.
    direction : int
    speed : float
        Speed at the crossing point, m/s.
    accel : float
        Constant acceleration over the field, m/s^2 (0 for most).
    stop_at : float or None
        Track position (m from the crossing point) at which it stops, if it stops.
    stop_s : float
        Duration of the stop, seconds.
    angle : float
        Heading off the guiding line, degrees.
    offset : float
        Lateral offset at x = 0, metres.
    label_known : bool
        Whether the movement log names its type.
    """

    movement_id: str
    t_cross: float
    object_type: str
    towed_by: str | None
    direction: int
    speed: float
    accel: float
    stop_at: float | None
    stop_s: float
    angle: float
    offset: float
    label_known: bool


def type_weights(objects: dict[str, ObjectType], cfg: dict) -> tuple[list[str], np.ndarray]:
    """Aircraft types and their sampling probabilities.

    The prior is each type's US IFR operations, at least ``rare_type_floor_operations``,
    over the types of ``aircraft_engine_classes``. ``arc_share`` (letter -> share) fixes
    the share of each ARC letter; types of other letters do not occur. ``type_share``
    (type -> share) fixes the share of single types, such as a hub carrier's fleet. Both
    take their mass from the prior of their letter; the rest of a letter's share is
    spread by the prior.

    Raises
    ------
    ValueError
        Naming the key: shares that do not sum to 1, an unknown or excluded type, or
        fixed types that take more than their letter's share.
    """
    types = [t for t, o in objects.items() if o.kind == "aircraft"
             and o.record["engine_class"] in cfg["aircraft_engine_classes"]]
    prior = {t: float(max(objects[t].ifr_operations, cfg["rare_type_floor_operations"]))
             for t in types}
    fixed = cfg["type_share"]
    for t in fixed:
        if t not in prior:
            raise ValueError(f"type_share: {t} is not an aircraft of aircraft_engine_classes")
    letters = cfg["arc_share"]
    if letters is None:
        total = sum(prior.values())
        letters = {}
        for t, w in prior.items():
            letters[objects[t].arc] = letters.get(objects[t].arc, 0.0) + w / total
    elif abs(sum(letters.values()) - 1.0) > 1e-6:
        raise ValueError(f"arc_share: the shares sum to {sum(letters.values()):g}, not 1")
    probs: dict[str, float] = {}
    for letter, share in letters.items():
        own = [t for t in types if objects[t].arc == letter]
        free = [t for t in own if t not in fixed]
        rest = share - sum(fixed.get(t, 0.0) for t in own)
        if rest < -1e-9 or (rest > 1e-9 and not free):
            raise ValueError(f"type_share: the fixed types of ARC {letter} take "
                             f"{share - rest:g}, its share is {share:g}")
        mass = sum(prior[t] for t in free)
        probs.update({t: fixed[t] for t in own if t in fixed})
        probs.update({t: rest * prior[t] / mass for t in free})
    for t in fixed:
        if t not in probs:
            raise ValueError(f"type_share: {t} is of ARC {objects[t].arc}, not in arc_share")
    kept = [t for t in types if probs.get(t, 0.0) > 0]
    w = np.array([probs[t] for t in kept])
    return kept, w / w.sum()


def _clipped_normal(rng: np.random.Generator, sd: float, limit: float) -> float:
    return float(np.clip(rng.normal(0.0, sd), -limit, limit))


def schedule_day(cfg: dict, objects: dict[str, ObjectType], day_index: int, weekday: int,
                 seed: int) -> list[Movement]:
    """Draw one day's movements.

    Parameters
    ----------
    cfg : dict
        The ``traffic`` section of a world.
    objects : dict
        The object catalog.
    day_index : int
        Days since the world's start date.
    weekday : int
        0 = Monday.
    seed : int
        The world seed.

    Returns
    -------
    list of Movement
        Sorted by crossing time.
    """
    rng = np.random.default_rng([seed, day_index, 1])
    lo, hi = cfg["movements_per_day"]["min"], cfg["movements_per_day"]["max"]
    mean = rng.uniform(lo, hi) * cfg["weekday_factor"][weekday]
    n = int(rng.poisson(mean))
    banks = np.array(cfg["banks"], dtype=float)
    which = rng.choice(len(banks), size=n, p=banks[:, 1] / banks[:, 1].sum())
    hours = np.clip(rng.normal(banks[which, 0], banks[which, 2]), 0.05, 23.9)
    times = np.sort(hours * 3600.0)
    types, probs = type_weights(objects, cfg)
    vehicles = list(cfg["vehicles"])
    vprobs = np.array([cfg["vehicles"][v] for v in vehicles], dtype=float)
    sp = cfg["speed_mps"]
    out: list[Movement] = []

    def draw(t: float, follow: Movement | None) -> Movement:
        if follow is None:
            is_vehicle = rng.random() < cfg["vehicle_share"]
            obj = str(rng.choice(vehicles, p=vprobs / vprobs.sum())) if is_vehicle \
                else str(rng.choice(types, p=probs))
            direction = 1 if rng.random() < 0.5 else -1
        else:
            is_vehicle = objects[follow.object_type].kind == "vehicle"
            obj = str(rng.choice(types, p=probs))
            direction = follow.direction
        towed = (not is_vehicle) and rng.random() < cfg["towed_share"]
        if towed:
            speed = rng.uniform(*cfg["towed_speed_mps"])
        elif is_vehicle:
            speed = rng.uniform(*cfg["vehicle_speed_mps"])
        else:
            speed = float(np.clip(sp["median"] * math.exp(rng.normal(0, sp["sigma"])),
                                  sp["min"], sp["max"]))
        accel = 0.0
        if rng.random() < cfg["speed_change_share"]:
            accel = rng.uniform(-1, 1) * cfg["max_accel_mps2"]
        stop_at = None
        stop_s = 0.0
        if rng.random() < cfg["stop_share"]:
            stop_at, stop_s = float(rng.uniform(-20, 20)), float(rng.uniform(*cfg["stop_s"]))
            accel = 0.0
        return Movement(
            movement_id=f"{day_index:05d}-{len(out):03d}", t_cross=float(t), object_type=obj,
            towed_by="TUG" if towed else None, direction=direction, speed=float(speed),
            accel=float(accel), stop_at=stop_at, stop_s=stop_s,
            angle=_clipped_normal(rng, cfg["angle_deg"]["sd"], cfg["angle_deg"]["max"]),
            offset=_clipped_normal(rng, cfg["offset_m"]["sd"], cfg["offset_m"]["max"]),
            label_known=bool(rng.random() >= cfg["unknown_label_share"]))

    for t in times:
        m = draw(t, None)
        out.append(m)
        if rng.random() < cfg["close_pair_share"]:
            out.append(draw(t + rng.uniform(*cfg["close_pair_gap_s"]), m))
    return sorted(out, key=lambda m: m.t_cross)
