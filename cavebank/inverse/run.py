"""Inverse modeling of the archive, one day at a time, into the events store."""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass

import numpy as np

from cavebank import versioning
from cavebank.inverse import VERSION, eventstore
from cavebank.inverse.events import (
    TOKEN_FEATURES,
    Event,
    detect_events,
    event_levels,
    event_rows,
    feature_names,
    features,
    motion_of,
    tokens,
)
from cavebank.readings import archive
from cavebank.scene.field import Layout, load_layout
from cavebank.settings import InverseSettings, inverse_settings


@dataclass(frozen=True, eq=False)
class InversePlan:
    """An inverse run: where from, where to, with what, which days are left."""

    archive: str
    events: str
    layout: Layout
    settings: InverseSettings
    pending: list[dt.date]


def fingerprint(settings: InverseSettings) -> str:
    """The events' fingerprint: the inverse stage's version and its settings (the default
    baseline left out, so stores made before the setting existed keep theirs)."""
    raw = settings.model_dump(mode="json")
    if raw["detection"]["baseline"] == "day":
        del raw["detection"]["baseline"]
    return versioning.fingerprint("inverse", VERSION, raw)


def plan_inverse(archive_url: str, events_url: str, overwrite: bool = False,
                 settings: InverseSettings | None = None) -> InversePlan:
    """Create or check the events store and list the archive days it lacks.

    ``overwrite`` deletes an events store made with other settings or an older version
    instead of refusing it; ``settings`` defaults to ``catalog/inverse.yaml``.
    """
    settings = settings or inverse_settings()
    ids = archive.sensor_ids(archive_url)
    layout = load_layout(archive.layout_name(archive_url))
    if [str(s) for s in layout.sensor_id] != ids:
        raise archive.ArchiveMismatch(f"{archive_url}: sensors differ from layout {layout.name}")
    raw = settings.model_dump(mode="json")
    fp = fingerprint(settings)
    if overwrite and eventstore.exists(events_url) and eventstore.fingerprint_of(events_url) != fp:
        eventstore.delete(events_url)
    eventstore.create_store(events_url, ids, layout.name, feature_names(layout), fp, raw,
                            TOKEN_FEATURES)
    pending = [d for d in archive.days(archive_url) if not eventstore.day_complete(events_url, d)]
    return InversePlan(archive_url, events_url, layout, settings, pending)


def previous_readings(archive_url: str, day: dt.date, settings: InverseSettings
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The day before's readings where the baseline is the previous day's (else None)."""
    if settings.detection.baseline != "previous_day":
        return None
    return archive.read_day(archive_url, day - dt.timedelta(days=1))


@dataclass
class EventDescriptions:
    """What the events store holds of some events of one day, in event order (the
    arguments of :func:`cavebank.inverse.eventstore.write_day`)."""

    t_start: np.ndarray
    t_end: np.ndarray
    matrices: list[np.ndarray]
    direction: np.ndarray
    speed: np.ndarray
    angle: np.ndarray
    n_points: np.ndarray
    features: np.ndarray
    tokens: list[np.ndarray]
    deviations: list[np.ndarray]


def describe(events: list[Event], time_ns: np.ndarray, sensor: np.ndarray, xyz: np.ndarray,
             deviation_nT: np.ndarray, baseline: np.ndarray, layout: Layout,
             settings: InverseSettings) -> EventDescriptions:
    """B(E), held deviations, motion, features and token sequence of ``events`` (rule 6,
    cavebank.inverse.events), from the day's readings so far: each event reads its day
    from 120 s before its first sample to its motion's pass window after its last.

    Parameters
    ----------
    deviation_nT : |s^t| of every reading, nT
    baseline : (n_sensors, 3) each sensor's baseline reading, nT
    """
    det = settings.detection
    n = layout.n_sensors
    mats, levels, motion, feats, toks = [], [], [], [], []
    for e in events:
        b = event_rows(e, time_ns, sensor, n, det.dt_s)
        mats.append(b)
        levels.append(event_levels(e, time_ns, sensor, deviation_nT, n, det.dt_s))
        motion.append(motion_of(e, time_ns, sensor, xyz, baseline, layout, settings))
        feats.append(features(b, e, sensor, xyz, layout, deviation_nT))
        toks.append(tokens(e, time_ns, sensor, xyz, baseline, deviation_nT, layout,
                           settings.sequence.max_tokens))
    n_feat = len(feature_names(layout))
    return EventDescriptions(
        np.array([e.t_start for e in events], np.int64),
        np.array([e.t_end for e in events], np.int64), mats,
        np.array([m.direction for m in motion], np.int8),
        np.array([m.speed for m in motion], np.float32),
        np.array([m.angle for m in motion], np.float32),
        np.array([len(e.points) for e in events], np.int32),
        np.array(feats, np.float32).reshape(len(events), n_feat), toks, levels)


def process_day(day: dt.date, plan: InversePlan) -> int:
    """Detect, cluster, fuse and describe one day's events and write them; returns the
    number of events."""
    t, s, xyz = archive.read_day(plan.archive, day)
    found = detect_events(t, s, xyz, plan.layout, plan.settings,
                          previous_readings(plan.archive, day, plan.settings))
    d = describe(found.events, t, s, xyz, found.deviation, found.baseline, plan.layout,
                 plan.settings)
    eventstore.write_day(plan.events, day, d.t_start, d.t_end, d.matrices, d.direction,
                         d.speed, d.angle, d.n_points, d.features, d.tokens, d.deviations)
    return len(found.events)
