"""Passes: the labelled training events a calibration fits on, each with the deviations
its sensors recorded and the forward model's unit signals at its known motion.

A pass is an event of the training split (the split saved with the models) that
overlaps exactly one movement of the log, an aircraft of a catalog type. Its motion is
the logged one (direction, speed at the field, angle, offset); where the log has none
the event's own estimate stands in (offset 0). Its recorded signal is the held deviation
|s| of every sensor (:func:`cavebank.inverse.detect.event_deviation`, nT) on the bank's
time grid from ``margin_s`` before the event's first activated sample to ``margin_s``
after its last, so that quiet rows on both sides count too, and which of its cells hold a
report made in that row (``reported``): a sensor reports when its reading moved more
than the deadband from its last report, so between reports its true deviation lies
within the deadband of the held one, and only at a report is it the held value.

The forward model's field (its vector model, :mod:`cavebank.forward.simulate`) is linear
in the parts' moments and in the Earth field's direction, so for each pass the fit needs
only nine unit fields (:func:`unit_bases`): the main and body gears with a moment of one
per wheel, the nose gear with one per wheel, and the engines with one each
(:data:`UNIT_MAGNETICS`), each magnetised along the three axes of the field frame, in nT
(times the reporting model's ``nT_per_unit``). The
recorded rows and the simulated steps are aligned once, by the largest cross-correlation
of their log-deviations under the prior moments (:func:`align`).

Events that cannot be passes are kept in a table with their reason (:func:`training_passes`).
"""

from __future__ import annotations

import dataclasses
import datetime as dt
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.signal import fftconvolve
from tqdm import tqdm

from cavebank.classify.dataset import read_labels
from cavebank.forward.simulate import Motion, SensorModel, unit_field, window
from cavebank.inverse import detect, eventstore
from cavebank.inverse.evaluation import single_aircraft
from cavebank.readings import archive
from cavebank.scene.field import Layout
from cavebank.scene.objects import ObjectType

PART_CLASSES = ("main", "nose", "engine")
# the magnetics under which every part's moment is its unit: wheels count one each
UNIT_MAGNETICS = {"moment_per_wheel": 1.0, "wheel_load_exponent": 0.0,
                  "nose_moment_per_wheel": 1.0, "engine_diameter_exponent": 0.0,
                  "type_factor": {}}


def part_class(name: str) -> str:
    """The moment law a part follows: ``main`` (wing and body gears), ``nose`` (the nose
    gear, a vehicle's front axle) or ``engine``."""
    if name.startswith(("main_gear", "body_gear")):
        return "main"
    if name.startswith(("nose_gear", "front_axle")):
        return "nose"
    if name.startswith("engine"):
        return "engine"
    raise ValueError(f"part {name!r} follows no moment law")


@dataclass(frozen=True)
class Pass:
    """One labelled training event.

    Attributes
    ----------
    event_id, day, type : the event and its logged type
    motion : its known motion (start position of the hypothesis space)
    motion_source : ``log`` or ``estimate``
    recorded : float (n_rows, n_sensors) held deviation of every sensor, nT, rows dt
        apart from ``margin_s`` before the event to ``margin_s`` after it
    reported : bool (n_rows, n_sensors), the cells whose held value was reported in that
        row (the row is the first that holds it)
    """

    event_id: str
    day: dt.date
    type: str
    motion: Motion
    motion_source: str
    recorded: np.ndarray
    reported: np.ndarray


def training_passes(events_url: str, archive_url: str, models_dir: str,
                    types: set[str], start_position: float, dt_s: float, margin_s: float,
                    max_per_type: int, max_events: int, seed: int
                    ) -> tuple[list[Pass], pd.DataFrame]:
    """The passes of the training split: at most ``max_per_type`` events of each type and
    ``max_events`` in all (a seeded sample, rare types whole), read day by day.

    Parameters
    ----------
    types : the catalog types a pass may have (the hypothesis space's)
    start_position, dt_s : the hypothesis space's start position (m) and time step (s)
    margin_s : quiet time recorded on each side of the event, s

    Returns
    -------
    passes : in day order
    rejected : ``event_id``, ``reason`` for every training event that is not a pass
    """
    events = eventstore.read_events(events_url)
    events = events[events["event_id"].isin(training_ids(models_dir))].reset_index(drop=True)
    log = archive.read_movements(archive_url)
    mv, reason = single_aircraft(events, log, types)
    ok = np.flatnonzero(reason == "")
    rng = np.random.default_rng(seed)
    picked = []
    for _, idx in pd.Series(ok).groupby(mv["object"].to_numpy()[ok]).groups.items():
        members = ok[np.asarray(idx)]
        picked.append(np.sort(rng.choice(members, min(max_per_type, members.size),
                                         replace=False)))
    keep = np.sort(np.concatenate(picked)) if picked else np.zeros(0, np.int64)
    if keep.size > max_events:
        keep = np.sort(rng.choice(keep, max_events, replace=False))
    rejected = pd.DataFrame({"event_id": events["event_id"].to_numpy()[reason != ""],
                             "reason": reason[reason != ""].astype(str)})
    passes: list[Pass] = []
    chosen = events.iloc[keep].reset_index(drop=True)
    moves = mv.iloc[keep].reset_index(drop=True)
    margin_ns = int(round(margin_s * 1e9))
    n_sensors = len(archive.sensor_ids(archive_url))
    days = tqdm(chosen.groupby("day").groups.items(), desc="calibration days", unit="day")
    for day, rows in days:
        t, s, xyz = archive.read_day(archive_url, day)
        dev, _ = detect.day_deviation(t, s, xyz, n_sensors)
        for i in rows:
            t0 = int(chosen["t_start"][i]) - margin_ns
            tk = int(chosen["t_end"][i]) + margin_ns
            lo = np.searchsorted(t, t0 - 120 * 10**9)      # as cavebank.inverse.events
            hi = np.searchsorted(t, tk, side="right")
            recorded = detect.event_deviation(t0, tk, t[lo:hi], s[lo:hi], dev[lo:hi],
                                              n_sensors, dt_s)
            reported = report_cells(t0, t[lo:hi], s[lo:hi], recorded.shape, dt_s)
            m = moves.iloc[i]
            motion, source = known_motion(m, chosen.iloc[i], start_position)
            passes.append(Pass(str(chosen["event_id"][i]), day, str(m["object"]), motion,
                               source, recorded, reported))
    return passes, rejected


def training_ids(models_dir: str) -> set[str]:
    """The event ids of the training split saved with the models."""
    labels = read_labels(models_dir)
    return set(labels.loc[labels["split"] == "train", "event_id"])


def known_motion(movement: pd.Series, event: pd.Series, start_position: float
                 ) -> tuple[Motion, str]:
    """An event's known motion and where it comes from: its movement's logged one
    (``log``), or where the log has none the event's own estimate with offset 0
    (``estimate``)."""
    if all(np.isfinite(float(movement[c])) for c in ("speed", "angle", "offset")):
        return Motion(int(movement["direction"]), float(movement["speed"]),
                      float(movement["angle"]), float(movement["offset"]),
                      start_position), "log"
    return Motion(int(event["direction"]), float(event["speed"]), float(event["angle"]), 0.0,
                  start_position), "estimate"


def report_cells(t0_ns: int, time_ns: np.ndarray, sensor: np.ndarray, shape: tuple[int, int],
                 dt_s: float) -> np.ndarray:
    """The cells of a held matrix (rows t0 + r dt, :func:`cavebank.inverse.detect.event_deviation`)
    that first hold a reading: a reading at t is held from row ceil((t - t0) / dt) on."""
    dt_ns = int(round(dt_s * 1e9))
    out = np.zeros(shape, dtype=bool)
    after = time_ns >= t0_ns
    row = -(-(time_ns[after] - t0_ns) // dt_ns)
    ok = row < shape[0]
    out[row[ok], sensor[after][ok]] = True
    return out


def unit_bases(obj: ObjectType, layout: Layout, motion: Motion, model: SensorModel,
               nT_per_unit: float, reach_from: ObjectType) -> tuple[int, np.ndarray]:
    """The unit fields of ``obj`` (built with :data:`UNIT_MAGNETICS`) per part class and
    per axis of the Earth field's direction (the vector model,
    :func:`cavebank.forward.simulate.unit_field`), each part evaluated as far as the
    same part of ``reach_from`` (the prior's object) reaches.

    Returns
    -------
    k_lo : the first time step of the object's window
    bases : float (3, 3, n_steps, n_sensors, 3), nT per unit moment: part class (main,
        nose, engine), field-frame axis of the moment, time step, sensor, component
    """
    win = window(obj, layout, motion, model, reach_from)
    k_lo, n_steps = (0, 0) if win is None else (win[0], win[1] - win[0] + 1)
    out = np.zeros((len(PART_CLASSES), 3, n_steps, layout.n_sensors, 3))
    for c, name in enumerate(PART_CLASSES):
        mine = [i for i, p in enumerate(obj.parts) if part_class(p.name) == name]
        if not mine:
            continue
        k, f = unit_field(dataclasses.replace(obj, parts=tuple(obj.parts[i] for i in mine)),
                          layout, motion, model,
                          dataclasses.replace(reach_from,
                                              parts=tuple(reach_from.parts[i] for i in mine)))
        out[c, :, k - k_lo:k - k_lo + f.shape[1]] = f
    return k_lo, nT_per_unit * out


def align(recorded: np.ndarray, predicted: np.ndarray, scale_nT: float) -> int:
    """The shift o (rows) at which recorded row r faces simulated step r - o: the
    largest cross-correlation of the two log-deviation images ln(1 + |s| / scale),
    summed over sensors."""
    if recorded.shape[0] == 0 or predicted.shape[0] == 0:
        return 0
    a, b = np.log1p(recorded / scale_nT), np.log1p(predicted / scale_nT)
    c = fftconvolve(a, b[::-1], axes=0).sum(axis=1)
    return int(np.argmax(c)) - (b.shape[0] - 1)


def aligned(sim: np.ndarray, n_rows: int, shift: int) -> np.ndarray:
    """A simulation (n_steps, ...) on the recorded rows: row r holds step r - shift,
    zeros where the simulation has no such step."""
    out = np.zeros((n_rows, *sim.shape[1:]))
    lo, hi = max(0, shift), min(n_rows, shift + sim.shape[0])
    if hi > lo:
        out[lo:hi] = sim[lo - shift:hi - shift]
    return out
