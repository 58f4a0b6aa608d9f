"""Inverse modeling of the archive, one day at a time, into the events store."""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass

import numpy as np

from cavebank import versioning
from cavebank.inverse import VERSION, eventstore
from cavebank.inverse.events import (
    TOKEN_FEATURES,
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
    """The events' fingerprint: the inverse stage's version and its settings."""
    return versioning.fingerprint("inverse", VERSION, settings.model_dump(mode="json"))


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


def process_day(day: dt.date, plan: InversePlan) -> int:
    """Detect, cluster, fuse and describe one day's events and write them; returns the
    number of events."""
    t, s, xyz = archive.read_day(plan.archive, day)
    found = detect_events(t, s, xyz, plan.layout, plan.settings)
    events = found.events
    det = plan.settings.detection
    mats, levels, motion, feats, toks = [], [], [], [], []
    max_tokens = plan.settings.sequence.max_tokens
    for e in events:
        b = event_rows(e, t, s, plan.layout.n_sensors, det.dt_s)
        mats.append(b)
        levels.append(event_levels(e, t, s, found.deviation, plan.layout.n_sensors, det.dt_s))
        motion.append(motion_of(e, t, s, xyz, found.baseline, plan.layout, plan.settings))
        feats.append(features(b, e, s, xyz, plan.layout, found.deviation))
        toks.append(tokens(e, t, s, xyz, found.baseline, found.deviation, plan.layout,
                           max_tokens))
    n_feat = len(feature_names(plan.layout))
    eventstore.write_day(
        plan.events, day, np.array([e.t_start for e in events], np.int64),
        np.array([e.t_end for e in events], np.int64), mats,
        np.array([m.direction for m in motion], np.int8),
        np.array([m.speed for m in motion], np.float32),
        np.array([m.angle for m in motion], np.float32),
        np.array([len(e.points) for e in events], np.int32),
        np.array(feats, np.float32).reshape(len(events), n_feat), toks, levels)
    return len(events)
