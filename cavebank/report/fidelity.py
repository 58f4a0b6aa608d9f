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
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from cavebank.forward import emulation
from cavebank.forward.bank import sensor_model
from cavebank.forward.hypotheses import load_space, object_key
from cavebank.forward.simulate import Motion, SensorModel, simulate, simulate_deviation
from cavebank.inverse import detect, eventstore
from cavebank.inverse.evaluation import labelled_aircraft
from cavebank.levels import thermometer
from cavebank.match.matching import masked
from cavebank.match.ranking import rank_event
from cavebank.match.sdist import sdist_many
from cavebank.overlap import SCORES, log_deviation, score_many
from cavebank.readings import archive
from cavebank.scene.field import Layout, cleared, line_columns, load_layout
from cavebank.scene.objects import CATALOG, ObjectType, load_objects
from cavebank.settings import TASKS
from cavebank.shares import per_class_share
from cavebank.world import generation as world
from cavebank.world.traffic import Movement, schedule_day


def _ideal_sensors(n_sensors: int, depth_m: float) -> world.SensorErrors:
    """Sensors without errors: unit gain, no offset, rotation or drift, phase 0, all at
    the nominal burial depth ``depth_m``."""
    return world.SensorErrors(np.ones((n_sensors, 3)), np.zeros((n_sensors, 3)),
                              np.broadcast_to(np.eye(3), (n_sensors, 3, 3)).copy(),
                              np.zeros((n_sensors, 3)), np.zeros(n_sensors),
                              np.full(n_sensors, depth_m))


def world_simulation(w: world.World, obj: ObjectType, layout: Layout, motion: Motion,
                     model: SensorModel, movement: Movement | None = None,
                     levels_nT: tuple[float, ...] = (), deviation: bool = False
                     ) -> np.ndarray:
    """The activation matrix of ``obj`` at ``motion`` made by the world's physics at its
    mean moments (no airframe spread, no permanent moment), ideal sensors and constant
    speed: |B| of the dipoles (nT) per sensor through the detection emulation of
    ``model.reporting`` (no noise).

    Parameters
    ----------
    movement : a movement of the world's traffic whose kinematics (speed change, stop)
        replace the constant speed; ``motion`` is then not used, nor its tug.
    levels_nT : thresholds of a thermometer-coded matrix (:mod:`cavebank.levels`), nT
    deviation : the held deviation of each activated cell instead (nT, 0 elsewhere;
        :func:`cavebank.forward.emulation.emulate_deviation`)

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
    eps = emulation.noise(np.random.default_rng(0), *sig.shape, rm)
    if deviation:
        return emulation.emulate_deviation(sig, eps, rm)
    return emulation.emulate(sig, eps, rm, levels_nT)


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


def recorded_deviation(archive_url: str, events: pd.DataFrame, matrices: list[np.ndarray],
                       dt_s: float) -> list[np.ndarray]:
    """The held deviation of the readings (:func:`cavebank.inverse.detect.event_deviation`,
    nT) in every activated cell of the recorded events' B(E), 0 elsewhere: the recorded
    side of the ``signal`` score and of the levels.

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
            out[i] = np.where(matrices[i], level, 0.0)
    return out


def recorded_levels(archive_url: str, events: pd.DataFrame, matrices: list[np.ndarray],
                    dt_s: float, levels_nT: tuple[float, ...]) -> list[np.ndarray]:
    """The recorded events' activation matrices thermometer-coded (:mod:`cavebank.levels`)
    by the held deviation of their readings (:func:`recorded_deviation`)."""
    return [thermometer(b, d, levels_nT) for b, d in
            zip(matrices, recorded_deviation(archive_url, events, matrices, dt_s), strict=True)]


@dataclass(frozen=True)
class Distances:
    """Every sampled event against every type simulated at its true motion.

    Attributes
    ----------
    events : one row per event: ``event_id``, ``day``, ``type`` (the logged type),
        ``n_ones`` (ones of B(E), over every level plane)
    types : the simulated types, in column order
    labels : task -> the class of each type (``types``' order)
    scores : score name -> (n_events, n_types) distances (sdist, or
        :mod:`cavebank.overlap`'s scores in [0, 1])
    """

    events: pd.DataFrame
    types: np.ndarray
    labels: dict[str, np.ndarray]
    scores: dict[str, np.ndarray]


def true_motion_distances(events_url: str, archive_url: str, space_path: str | Path,
                          n: int = 60, seed: int = 0,
                          geometry_yaml: str | Path = CATALOG / "geometry.yaml",
                          before: dt.date | None = None, after: dt.date | None = None,
                          min_overlap: int | None = None,
                          lines: list[str] | None = None,
                          world_path: str | Path | None = None,
                          true_kinematics: bool = False,
                          levels_nT: tuple[float, ...] = (),
                          scores: tuple[str, ...] = ("sdist",),
                          scale_nT: float = 40.0, on_grid: bool = False) -> Distances:
    """Distances of each sampled event to every catalog type simulated at its true
    motion, by each score.

    Parameters
    ----------
    space_path : hypothesis space YAML (its layout, sensor model, start position, seed)
    n, seed : sample size and its seed (:func:`labelled_aircraft`)
    before, after : only events of days before ``before`` and from ``after`` on (a split's
        days)
    min_overlap : sdist's partial matching, rows (None: full-length diagonals)
    lines : bus lines every score counts (the matching's ``lines``; None: every sensor)
    geometry_yaml : forward-model geometry and magnetics
    world_path : a world YAML: simulate with its physics (:func:`world_simulation`)
        instead of the forward model
    true_kinematics : with ``world_path``, each movement's own kinematics (its speed
        change or stop, redrawn from the world's traffic model) instead of constant speed
    levels_nT : sdist on both sides thermometer-coded by these deviation thresholds, nT
        (:mod:`cavebank.levels`; empty: binary, as the bank)
    scores : ``sdist`` and any of :data:`cavebank.overlap.SCORES`
    scale_nT : the ``signal`` score's log-deviation scale (:func:`log_deviation`), nT
    on_grid : simulate at the bank's grid point nearest the true motion (its nearest
        speed, angle and offset of the space) instead: what the grid costs

    With the forward model (no ``world_path``) and a space that tows, an event of a
    movement towed by the space's vehicle is matched against every aircraft type towed
    (:meth:`cavebank.forward.hypotheses.HypothesisSpace.simulated_objects`), at the
    towing speeds with ``on_grid``.

    Raises
    ------
    ValueError
        On an unknown score, ``true_kinematics`` without a world, or a deviation asked
        of a sensor model without a reporting model.
    """
    unknown = [k for k in scores if k not in ("sdist", *SCORES)]
    if unknown or not scores:
        raise ValueError(f"unknown score {unknown[0] if unknown else None!r}; expected "
                         f"sdist or one of {', '.join(SCORES)}")
    if true_kinematics and world_path is None:
        raise ValueError("true_kinematics needs a world (world_path)")
    if on_grid and (true_kinematics or world_path is not None):
        raise ValueError("on_grid simulates the bank's grid: not with the world's physics")
    objects = load_objects(geometry_yaml=Path(geometry_yaml))
    space = load_space(space_path, objects)
    layout, model = load_layout(space.layout), sensor_model(space, Path(geometry_yaml))
    needs_deviation = bool(levels_nT) or "signal" in scores
    if needs_deviation and model.reporting is None:
        raise ValueError(f"{space_path}: levels and the signal score need a sensor model "
                         "with a reporting section (nT)")
    columns = line_columns(layout, lines)
    n_planes = 1 + len(levels_nT)
    ev, mv = labelled_aircraft(events_url, archive_url, n, seed, set(space.types), before,
                               after)
    recorded = [eventstore.read_activation(events_url, e) for e in ev["event_id"]]
    deviations = recorded_deviation(archive_url, ev, recorded, model.dt) \
        if needs_deviation else [None] * len(ev)
    w = None if world_path is None else world.load_world(world_path)
    simulated = space.simulated_objects(objects)    # a towed movement: its towed aircraft
    days: dict[int, dict[str, Movement]] = {}
    types = np.array(space.types)
    labels = {"type": types,
              "cat17": np.array([str(objects[t].record.get("cat17", "")) for t in types]),
              "arc": np.array([str(objects[t].record.get("arc", "")) for t in types])}
    out = {k: np.zeros((len(ev), types.size)) for k in scores}
    n_ones = np.zeros(len(ev), dtype=np.int64)
    rows = tqdm(mv.itertuples(index=False), total=len(mv), desc="events", unit="event")
    for k, m in enumerate(rows):
        motion = Motion(int(m.direction), float(m.speed), float(m.angle), float(m.offset),
                        space.start_position)
        by = space.towed_by if w is None and space.towed_by is not None \
            and m.towed_by == space.towed_by else ""
        if on_grid:
            motion = nearest_grid_motion(motion, space.towed_speeds if by else space.speeds,
                                         space.angles, space.offsets)
        movement = world_movement(w, str(m.movement_id), objects, days) \
            if true_kinematics else None
        sim_objects = [simulated.get(object_key(t, by), objects[t]) for t in types]
        if needs_deviation:
            devs = [simulate_deviation(sim_objects[i], layout, motion, model,
                                       np.random.default_rng([space.seed, i])) if w is None
                    else world_simulation(w, objects[t], layout, motion, model, movement,
                                          deviation=True)
                    for i, t in enumerate(types)]
            sims = [thermometer(d > 0, d, levels_nT) for d in devs]
            event = thermometer(recorded[k], deviations[k], levels_nT)
        else:
            sims = [simulate(sim_objects[i], layout, motion, model,
                             np.random.default_rng([space.seed, i])) if w is None
                    else world_simulation(w, objects[t], layout, motion, model, movement)
                    for i, t in enumerate(types)]
            event = recorded[k]
        n_ones[k] = int(event.sum())
        for name in scores:
            if name == "sdist":
                cols = None if columns is None else np.tile(columns, n_planes)
                out[name][k] = sdist_many(masked(event, cols), [masked(s, cols) for s in sims],
                                          min_overlap=min_overlap)
            elif name == "signal":
                x = [log_deviation(cleared(d, columns), scale_nT) for d in devs]
                out[name][k] = score_many(name, log_deviation(
                    cleared(deviations[k], columns), scale_nT), x)
            else:
                binary = [masked(s[:, :layout.n_sensors], columns) for s in sims]
                out[name][k] = score_many(name, masked(recorded[k], columns), binary)
    table = pd.DataFrame({"event_id": ev["event_id"].to_numpy(), "day": ev["day"].to_numpy(),
                          "type": mv["object"].to_numpy(), "n_ones": n_ones})
    return Distances(table, types, labels, out)


def nearest_grid_motion(motion: Motion, speeds: tuple[float, ...], angles: tuple[float, ...],
                        offsets: tuple[float, ...]) -> Motion:
    """``motion`` with its speed, angle and offset moved to the nearest grid values."""
    def near(values, x):
        return float(values[int(np.argmin(np.abs(np.asarray(values) - x)))])

    return dataclasses.replace(motion, speed=near(speeds, motion.speed),
                               angle=near(angles, motion.angle),
                               offset=near(offsets, motion.offset))


def hub_radii(distances: Distances, k: int = 10) -> pd.DataFrame:
    """Each type's local scale: the mean of its ``k`` smallest distances over the events
    (CSLS, Conneau et al. 2018, "Word translation without parallel data", ICLR), per
    score. A type near every event (a hub) has a small radius.

    Returns
    -------
    DataFrame with ``score``, ``type``, ``radius`` (the score's units), ``k``
    """
    if k < 1:
        raise ValueError(f"k must be at least 1, got {k}")
    rows = []
    for name, d in distances.scores.items():
        kk = min(k, d.shape[0])
        radius = np.sort(d, axis=0)[:kk].mean(axis=0) if kk else np.zeros(d.shape[1])
        rows.append(pd.DataFrame({"score": name, "type": distances.types, "radius": radius,
                                  "k": kk}))
    return pd.concat(rows, ignore_index=True)


def ranks_of(distances: Distances, radii: pd.DataFrame | None = None) -> pd.DataFrame:
    """Group ranks of the true type, cat17 and ARC by each score, and with ``radii``
    (:func:`hub_radii` of other events) also after CSLS hubness reduction:
    d'(E, t) = d(E, t) - r_t / 2, the distance form of 2 cos(x, y) - r(x) - r(y) for
    one event (its own radius shifts all its types alike).

    Returns
    -------
    DataFrame, one row per event, score and ``hubness`` (``none``, ``csls``):
    ``event_id``, ``day``, ``type``, ``n_ones``, ``d_true``, ``d_min``, ``nearest`` (the
    type of smallest distance), ``n_top3`` (types in group ranks 1-3: sdist's ties make
    groups of many) and ``rank_<task>`` (1 = the nearest group; 0 and no ``nearest`` for
    an event whose distances are all equal, which tells the types apart not at all: an
    event without a counted cell, say, none on the matching's lines).

    Raises
    ------
    ValueError
        If ``radii`` lack a score or a type of ``distances``.
    """
    variants = [(name, "none", d) for name, d in distances.scores.items()]
    if radii is not None:
        for name, d in distances.scores.items():
            r = radii[radii["score"] == name].set_index("type")["radius"]
            missing = [t for t in distances.types if t not in r.index]
            if missing:
                raise ValueError(f"radii of score {name} lack type {missing[0]}")
            variants.append((name, "csls", d - r.loc[distances.types].to_numpy()[None, :] / 2))
    ev, types, labels = distances.events, distances.types, distances.labels
    out = []
    for name, hub, d in variants:
        for k in range(len(ev)):
            true_type = ev["type"][k]
            truth = {task: labels[task][types == true_type][0] for task in TASKS}
            # every type at one distance (no counted cell on either side): no answer
            r = rank_event(np.arange(types.size), d[k], labels, truth, top_k=1,
                           matchable=bool(np.ptp(d[k]) > 0))
            out.append({"event_id": ev["event_id"][k], "day": ev["day"][k],
                        "type": true_type, "n_ones": int(ev["n_ones"][k]), "score": name,
                        "hubness": hub, "d_true": float(d[k][types == true_type][0]),
                        "d_min": float(d[k].min()),
                        "n_top3": int((d[k] <= np.unique(d[k])[:3].max()).sum()),
                        "nearest": str(types[r.top_hypotheses[0]]) if r.n_groups else "",
                        **{f"rank_{t}": r.group_rank[t] for t in TASKS}})
    return pd.DataFrame(out)


def true_motion_ranks(events_url: str, archive_url: str, space_path: str | Path,
                      n: int = 60, seed: int = 0, **options) -> pd.DataFrame:
    """:func:`ranks_of` the :func:`true_motion_distances` (its keyword ``options``)."""
    return ranks_of(true_motion_distances(events_url, archive_url, space_path, n, seed,
                                          **options))


def summary(ranks: pd.DataFrame) -> pd.DataFrame:
    """Per score and hubness: the share of events whose true class lies in group ranks
    1-3 per task, the type's share averaged over the true types (``per_type_top3``:
    :func:`cavebank.shares.per_class_share`), the median group rank of the true
    type, the mean number of types in those groups, the hub rate (the share of events
    whose nearest type is the most frequent nearest type) and the largest hub
    ratio (a type's events as the nearest over its events as the truth, at least 1).
    """
    rows = []
    for (name, hub), g in ranks.groupby(["score", "hubness"], sort=False):
        row = {"score": name, "hubness": hub, "n_events": len(g)}
        for t in TASKS:
            row[f"top3_{t}"] = float(((g[f"rank_{t}"] >= 1) & (g[f"rank_{t}"] <= 3)).mean())
        row["per_type_top3"] = per_class_share(g["rank_type"].between(1, 3).to_numpy(),
                                               g["type"].to_numpy())
        row["median_rank_type"] = float(g.loc[g["rank_type"] > 0, "rank_type"].median())
        row["mean_n_top3"] = float(g["n_top3"].mean())
        answered = g[g["nearest"] != ""]
        row["n_uninformative"] = len(g) - len(answered)
        nearest = answered["nearest"].value_counts()
        if nearest.empty:
            rows.append({**row, "hub_rate": np.nan, "hub_type": "", "hub_ratio": np.nan})
            continue
        row["hub_rate"] = float(nearest.iloc[0] / len(answered))
        truth = g["type"].value_counts()
        ratio = nearest / np.maximum(truth.reindex(nearest.index).fillna(0), 1)
        row["hub_type"], row["hub_ratio"] = str(ratio.idxmax()), float(ratio.max())
        rows.append(row)
    return pd.DataFrame(rows)


def paired_against(ranks: pd.DataFrame, base: pd.DataFrame, n_replicates: int = 2000,
                   seed: int = 0) -> pd.DataFrame:
    """Each score's share of events with the true class in group ranks 1-3 beside
    ``base``'s (another model's :func:`ranks_of` of the same events, as ``--out`` writes
    it), and their difference with its 95 % interval paired by day
    (:func:`cavebank.report.bootstrap.share_bootstrap`).

    Returns
    -------
    DataFrame, one row per score, hubness and task present in both: ``share``,
    ``base_share``, ``difference``, ``lo`` and ``hi`` (fractions).

    Raises
    ------
    ValueError
        If the two hold other events (another sample: other ``-n``, ``--seed``,
        ``--before`` or ``--after``) or no score in common.
    """
    from cavebank.report.bootstrap import interval, share_bootstrap

    rows = []
    for (name, hub), g in ranks.groupby(["score", "hubness"], sort=False):
        b = base[(base["score"] == name) & (base["hubness"] == hub)]
        if b.empty:
            continue
        if sorted(g["event_id"]) != sorted(b["event_id"]):
            raise ValueError(f"the base ranks of score {name} hold other events than "
                             "these: sample both with the same -n, --seed, --before and "
                             "--after")
        b = b.set_index("event_id").loc[g["event_id"]]
        for t in TASKS:
            hit = g[f"rank_{t}"].between(1, 3).to_numpy()
            base_hit = b[f"rank_{t}"].between(1, 3).to_numpy()
            lo, hi = interval(share_bootstrap(hit, base_hit, g["day"].to_numpy(),
                                              n_replicates, seed))
            rows.append({"score": name, "hubness": hub, "task": t,
                         "share": float(hit.mean()), "base_share": float(base_hit.mean()),
                         "difference": float(hit.mean() - base_hit.mean()), "lo": lo,
                         "hi": hi})
    if not rows:
        raise ValueError("the base ranks share no score with these")
    return pd.DataFrame(rows)
