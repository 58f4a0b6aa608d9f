"""Forward-model fidelity: how well the forward model explains recorded events when the
motion is known exactly.

For labelled aircraft events (one movement each, a catalog type), every catalog type is
simulated at the logged motion of the event's movement (direction, speed at the field,
angle, offset) with the sensor model of a hypothesis space and the geometry of a
``geometry.yaml``; the event is ranked against those simulations by sdist as the
matching would rank it (dissimilarity groups, :func:`cavebank.match.ranking.rank_event`). The
share of true classes in group ranks 1-3 then measures the forward model alone, free of
motion estimation, the bank's grid and H_red: the figure to compare forward-model
calibrations by (each costs seconds, a bank rebuild and rematch minutes).

With a world configuration (``world=``), the types are instead simulated by the world's
own physics (:func:`world_simulation`: its point dipoles at their mean moments, without
the airframe-to-airframe spread or permanent moments, ideal sensors, no noise, constant
speed) through the same detection emulation: what a forward model that knew the world's
physics could reach, the ceiling that calibrating :mod:`cavebank.forward.simulate` can approach.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from cavebank.forward import emulation
from cavebank.forward.bank import sensor_model
from cavebank.forward.hypotheses import load_space
from cavebank.forward.simulate import Motion, SensorModel, simulate
from cavebank.inverse import detect, eventstore
from cavebank.inverse.evaluation import assign
from cavebank.levels import thermometer
from cavebank.match.matching import line_columns, masked
from cavebank.match.ranking import rank_event
from cavebank.match.sdist import sdist_many
from cavebank.scene.field import Layout, load_layout
from cavebank.scene.objects import CATALOG, ObjectType, load_objects
from cavebank.settings import TASKS
from cavebank.world import archive
from cavebank.world import generation as world
from cavebank.world.traffic import Movement, schedule_day


def labelled_aircraft(events_url: str, archive_url: str, n: int, seed: int = 0,
                      types: set[str] | None = None, before: dt.date | None = None
                      ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """A random sample of ``n`` events (of days before ``before``, if given) that overlap
    exactly one movement, of an aircraft of a known (catalog) type: the events' rows and
    their movements' log rows."""
    events = eventstore.read_events(events_url)
    if before is not None:
        events = events[events["day"] < before].reset_index(drop=True)
    log = archive.read_movements(archive_url)
    a = assign(events, log)
    ok = ((a["movement"] >= 0) & (a["n_overlapping"] == 1)).to_numpy()
    ev = events[ok].reset_index(drop=True)
    mv = log.iloc[a["movement"].to_numpy()[ok]].reset_index(drop=True)
    keep = (mv["kind"] == "aircraft").to_numpy().copy()
    if types is not None:
        keep &= mv["object"].isin(types).to_numpy()
    ev, mv = ev[keep].reset_index(drop=True), mv[keep].reset_index(drop=True)
    pick = np.sort(np.random.default_rng(seed).choice(len(ev), min(n, len(ev)), replace=False))
    return ev.iloc[pick].reset_index(drop=True), mv.iloc[pick].reset_index(drop=True)


def _ideal_sensors(n_sensors: int, depth_m: float) -> world.SensorErrors:
    """Sensors without errors: unit gain, no offset, rotation or drift, phase 0, all at
    the nominal burial depth ``depth_m``."""
    return world.SensorErrors(np.ones((n_sensors, 3)), np.zeros((n_sensors, 3)),
                              np.broadcast_to(np.eye(3), (n_sensors, 3, 3)).copy(),
                              np.zeros((n_sensors, 3)), np.zeros(n_sensors),
                              np.full(n_sensors, depth_m))


def world_simulation(w: world.World, obj: ObjectType, layout: Layout, motion: Motion,
                     model: SensorModel, movement: Movement | None = None,
                     levels_nT: tuple[float, ...] = ()) -> np.ndarray:
    """The activation matrix of ``obj`` at ``motion`` made by the world's physics at its
    mean moments (no airframe spread, no permanent moment), ideal sensors and constant
    speed: |B| of the dipoles (nT) per sensor through the detection emulation of
    ``model.reporting`` (no noise).

    Parameters
    ----------
    movement : a movement of the world's traffic whose kinematics (speed change, stop)
        replace the constant speed; ``motion`` is then not used, nor its tug.
    levels_nT : thresholds of a thermometer-coded matrix (:mod:`cavebank.levels`), nT

    Raises
    ------
    ValueError
        If the world samples at another rate than the sensor model's time step, or the
        sensor model has no reporting model.
    """
    if model.reporting is None:
        raise ValueError("world_simulation needs a sensor model with a reporting section")
    if abs(w.sensors["sample_hz"] * model.dt - 1.0) > 1e-9:
        raise ValueError(f"{w.path}: sample_hz {w.sensors['sample_hz']:g} does not match the "
                         f"sensor model's time step {model.dt} s")
    mag = {**w.magnetics, "airframe_variation_sd": 0.0, "permanent_share": 0.0}
    mean_world = dataclasses.replace(w, magnetics=mag)
    pos, induced, permanent = world.dipoles(obj, mean_world, np.random.default_rng(0))
    m = Movement("reference", 1000.0, obj.type, None, motion.direction, motion.speed, 0.0,
                 None, 0.0, motion.angle, motion.offset, True) if movement is None \
        else dataclasses.replace(movement, object_type=obj.type, towed_by=None)
    _, field, _, _ = world.movement_field(m, pos, induced, permanent, layout, mean_world,
                                           _ideal_sensors(layout.n_sensors,
                                                          w.sensors["burial_depth_m"]))
    rm = dataclasses.replace(model.reporting, nT_per_unit=1.0, noise_nT=0.0)
    sig = np.linalg.norm(field, axis=2)
    return emulation.emulate(sig, emulation.noise(np.random.default_rng(0), *sig.shape, rm),
                                 rm, levels_nT)


def world_movement(w: world.World, movement_id: str, objects: dict[str, ObjectType],
                   days: dict[int, dict[str, Movement]] | None = None) -> Movement:
    """The movement ``movement_id`` (``DDDDD-JJJ``, as the movement log names it) of the
    world's traffic model, redrawn from the world's seed.

    Parameters
    ----------
    objects : the catalog the traffic draws its types from (their records and kinds)
    days : a cache of the days' traffic already drawn (day index -> id -> movement)

    Raises
    ------
    KeyError
        If the world's traffic of that day has no such movement (another world).
    """
    days = {} if days is None else days
    day = int(movement_id.split("-")[0])
    if day not in days:
        moves = schedule_day(w.traffic, objects, day, w.day(day).weekday(), w.seed)
        days[day] = {m.movement_id: m for m in moves}
    if movement_id not in days[day]:
        raise KeyError(f"{w.path}: no movement {movement_id} in its traffic")
    return days[day][movement_id]


def recorded_levels(archive_url: str, events: pd.DataFrame, matrices: list[np.ndarray],
                    dt_s: float, levels_nT: tuple[float, ...]) -> list[np.ndarray]:
    """The recorded events' activation matrices thermometer-coded (:mod:`cavebank.levels`)
    by the held deviation of their readings (:func:`cavebank.inverse.detect.event_deviation`).

    Parameters
    ----------
    events : rows of the events store (``day``, ``t_start``, ``t_end``)
    matrices : their B(E), in that order
    dt_s : the events' time step, s
    """
    out: list[np.ndarray | None] = [None] * len(events)
    for day, rows in events.groupby("day").groups.items():
        t, s, xyz = archive.read_day(archive_url, day)
        n_sensors = matrices[rows[0]].shape[1]
        dev, _ = detect.day_deviation(t, s, xyz, n_sensors)
        for i in rows:
            t0, tk = int(events["t_start"][i]), int(events["t_end"][i])
            lo = np.searchsorted(t, t0 - 120 * 10**9)      # as cavebank.inverse.events.event_rows
            hi = np.searchsorted(t, tk, side="right")
            level = detect.event_deviation(t0, tk, t[lo:hi], s[lo:hi], dev[lo:hi],
                                           n_sensors, dt_s)
            out[i] = thermometer(matrices[i], level, levels_nT)
    return out


def true_motion_ranks(events_url: str, archive_url: str, space_path: str | Path,
                      n: int = 60, seed: int = 0,
                      geometry_yaml: str | Path = CATALOG / "geometry.yaml",
                      before: dt.date | None = None,
                      min_overlap: int | None = None,
                      lines: list[str] | None = None,
                      world_path: str | Path | None = None,
                      true_kinematics: bool = False,
                      levels_nT: tuple[float, ...] = ()) -> pd.DataFrame:
    """Group ranks of the true type, cat17 and ARC among all catalog types simulated at
    each sampled event's true motion.

    Parameters
    ----------
    space_path : hypothesis space YAML (its layout, sensor model, start position, seed)
    n, seed : sample size and its seed (:func:`labelled_aircraft`)
    before : only events of earlier days (calibrate on the training split's days)
    min_overlap : partial matching's minimum overlap, rows (None: full-length diagonals)
    lines : bus lines the distance counts (the matching's ``lines``; None: every sensor)
    geometry_yaml : forward-model geometry and magnetics
    world_path : a world YAML: simulate with its physics (:func:`world_simulation`)
        instead of the forward model
    true_kinematics : with ``world_path``, each movement's own kinematics (its speed
        change or stop, redrawn from the world's traffic model) instead of constant speed
    levels_nT : thermometer-code both sides by these deviation thresholds, nT
        (:mod:`cavebank.levels`; empty: binary, as the bank)

    Returns
    -------
    DataFrame, one row per event: ``event_id``, ``type``, ``n_ones`` (ones of the
    event's matrix), ``d_true`` (sdist to the true type's simulation), ``d_min``, ``nearest``
    (the type of smallest sdist) and ``rank_<task>`` (1 = the nearest group).
    """
    if true_kinematics and world_path is None:
        raise ValueError("true_kinematics needs a world (world_path)")
    objects = load_objects(geometry_yaml=Path(geometry_yaml))
    space = load_space(space_path, objects)
    layout, model = load_layout(space.layout), sensor_model(space, Path(geometry_yaml))
    columns = line_columns(layout, lines)
    if columns is not None:
        columns = np.tile(columns, 1 + len(levels_nT))
    ev, mv = labelled_aircraft(events_url, archive_url, n, seed, set(space.types), before)
    recorded = [eventstore.read_activation(events_url, e) for e in ev["event_id"]]
    if levels_nT:
        recorded = recorded_levels(archive_url, ev, recorded, model.dt, levels_nT)
    w = None if world_path is None else world.load_world(world_path)
    days: dict[int, dict[str, Movement]] = {}
    types = np.array(space.types)
    labels = {"type": types,
              "cat17": np.array([str(objects[t].record.get("cat17", "")) for t in types]),
              "arc": np.array([str(objects[t].record.get("arc", "")) for t in types])}
    out = []
    rows = tqdm(mv.itertuples(index=False), total=len(mv), desc="events", unit="event")
    for k, m in enumerate(rows):
        event = recorded[k]
        motion = Motion(int(m.direction), float(m.speed), float(m.angle), float(m.offset),
                        space.start_position)
        movement = world_movement(w, str(m.movement_id), objects, days) \
            if true_kinematics else None
        sims = [simulate(objects[t], layout, motion, model,
                         np.random.default_rng([space.seed, i]), levels_nT) if w is None
                else world_simulation(w, objects[t], layout, motion, model, movement,
                                      levels_nT)
                for i, t in enumerate(types)]
        d = sdist_many(masked(event, columns), [masked(s, columns) for s in sims],
                       min_overlap=min_overlap)
        truth = {task: labels[task][types == m.object][0] for task in TASKS}
        r = rank_event(np.arange(types.size), d, labels, truth, top_k=1)
        out.append({"event_id": ev["event_id"][k], "type": m.object,
                    "n_ones": int(event.sum()), "d_true": int(d[types == m.object][0]),
                    "d_min": int(d.min()), "nearest": str(types[r.top_hypotheses[0]]),
                    **{f"rank_{t}": r.group_rank[t] for t in TASKS}})
    return pd.DataFrame(out)


def summary(ranks: pd.DataFrame) -> dict[str, float]:
    """Share of events whose true class lies in group ranks 1-3, per task, and their
    median group rank of the true type."""
    out = {f"top3_{t}": float(((ranks[f"rank_{t}"] >= 1) & (ranks[f"rank_{t}"] <= 3)).mean())
           for t in TASKS}
    out["median_rank_type"] = float(ranks["rank_type"].median())
    return out
