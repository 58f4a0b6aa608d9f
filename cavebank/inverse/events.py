"""The inverse pipeline of one day: readings -> activations -> events -> clusters ->
fused objects -> B(E), motion vector and features.

Rules (parameters in ``catalog/inverse.yaml``):

1. Activation: per sensor, the smoothed z-score of |s^t| on its own samples
   (cavebank.inverse.detect).
2. Events: maximal spans of activated samples (any sensor) with gaps <= event_gap_s.
3. Clusters: ST-DBSCAN of an event's activated samples in (x, y, t); noise (-1), such as
   a spike on one sensor, is dropped; an event with no cluster is dropped.
4. Cluster fusion: clusters whose time spans overlap or are closer than cluster_gap_s
   are one object; groups of clusters apart in time become separate events.
5. Event fusion: consecutive events closer than fusion.event_gap_s, where a sensor
   active in the last edge_window_s of the first is active in the first edge_window_s of
   the second, are one object that stopped on the field; and consecutive events closer
   than fusion.fragment_gap_s (or overlapping) of which one has no activated sample on
   the perpendicular line are one object: every pass over the field crosses that line,
   so such an event is a fragment of a pass (its along-line sensors activated apart from
   the rest), not an object of its own.
6. B(E): each sensor's state from its own samples (activated and belonging to the
   event, or not), held between samples, on a dt grid from the first to the last
   activated sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cavebank.inverse.cluster import st_dbscan
from cavebank.inverse.detect import (
    activated_readings,
    event_deviation,
    event_matrix,
    segment_events,
)
from cavebank.inverse.motion import (
    MOMENT_Z_SIGN,
    estimate_motion,
    lateral_from_phase,
    pass_integral,
    velocity,
)
from cavebank.scene.field import Layout, line_columns
from cavebank.settings import EventFusion, InverseSettings


@dataclass
class Event:
    """One detected event (one object, after fusion).

    Attributes
    ----------
    t_start, t_end : int
        First and last activated sample, ns since the epoch.
    points : np.ndarray
        Indices (into the day's readings) of its activated samples.
    """

    t_start: int
    t_end: int
    points: np.ndarray


def _fuse_clusters(t_s: np.ndarray, labels: np.ndarray, gap_s: float) -> list[np.ndarray]:
    """Groups of point indices: clusters chained by overlapping or near time spans."""
    spans = sorted((t_s[labels == c].min(), t_s[labels == c].max(), c)
                   for c in np.unique(labels[labels >= 0]))
    groups: list[list[int]] = []
    end = -np.inf
    for lo, hi, c in spans:
        if groups and lo <= end + gap_s:
            groups[-1].append(c)
            end = max(end, hi)
        else:
            groups.append([c])
            end = hi
    return [np.flatnonzero(np.isin(labels, g)) for g in groups]


@dataclass
class DayDetection:
    """What detection found in a day of readings.

    Attributes
    ----------
    events : list of Event, in time order
    active : bool per reading
    deviation : float per reading, |s^t| in nT
    baseline : (n_sensors, 3) each sensor's baseline reading, nT
    """

    events: list[Event]
    active: np.ndarray
    deviation: np.ndarray
    baseline: np.ndarray


def segment_objects(points: np.ndarray, time_ns: np.ndarray, sensor: np.ndarray,
                    layout: Layout, cfg: InverseSettings) -> list[Event]:
    """The objects of one event segment (rules 3-4): its activated readings ``points``
    (indices into the day's readings, in time order) clustered by ST-DBSCAN, noise dropped,
    clusters near in time fused; in order of their first sample."""
    cl = cfg.clustering
    t_s = (time_ns[points] - time_ns[points[0]]) / 1e9
    labels = st_dbscan(t_s, layout.xy[sensor[points]], cl.eps1_m, cl.eps2_s, cl.min_samples)
    out = []
    for group in _fuse_clusters(t_s, labels, cfg.fusion.cluster_gap_s):
        p = points[group]
        out.append(Event(int(time_ns[p].min()), int(time_ns[p].max()), p))
    return sorted(out, key=lambda e: e.t_start)


def detect_events(time_ns: np.ndarray, sensor: np.ndarray, xyz: np.ndarray, layout: Layout,
                  cfg: InverseSettings,
                  previous: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
                  ) -> DayDetection:
    """Events of a day (rules 1-5); ``previous``: the day before's readings, for the
    ``previous_day`` baseline."""
    det = cfg.detection
    active, dev, baseline = activated_readings(time_ns, sensor, xyz, layout.n_sensors, det,
                                               previous)
    idx = np.flatnonzero(active)
    events: list[Event] = []
    for a, b in segment_events(time_ns[idx], det.event_gap_s):
        events.extend(segment_objects(idx[a:b], time_ns, sensor, layout, cfg))
    events.sort(key=lambda e: e.t_start)
    return DayDetection(fuse_events(events, time_ns, sensor, cfg.fusion, crossing(layout)),
                        active, dev, baseline)


def crossing(layout: Layout) -> np.ndarray:
    """The sensors of the line every pass crosses (bool per sensor): the perpendicular
    line's."""
    return line_columns(layout, ["perpendicular"])


def fusable(prev: Event, e: Event, time_ns: np.ndarray, sensor: np.ndarray,
            fusion: EventFusion, crossing: np.ndarray) -> bool:
    """Rule 5: whether ``e`` continues ``prev``: one object that stopped on the field, or
    a fragment of one pass (``crossing``: bool per sensor, the perpendicular line's)."""
    gap = e.t_start - prev.t_end
    if gap <= fusion.fragment_gap_s * 1e9 and not (
            crossing[sensor[prev.points]].any() and crossing[sensor[e.points]].any()):
        return True
    if not 0 <= gap <= fusion.event_gap_s * 1e9:
        return False
    edge = int(fusion.edge_window_s * 1e9)
    tail = set(sensor[prev.points[time_ns[prev.points] >= prev.t_end - edge]])
    head = set(sensor[e.points[time_ns[e.points] <= e.t_start + edge]])
    return bool(tail & head)


def fused(prev: Event, e: Event) -> Event:
    """``prev`` and its continuation ``e`` as one event."""
    return Event(prev.t_start, max(prev.t_end, e.t_end),
                 np.sort(np.concatenate([prev.points, e.points])))


def fuse_events(events: list[Event], time_ns: np.ndarray, sensor: np.ndarray,
                fusion: EventFusion, crossing: np.ndarray) -> list[Event]:
    """Rule 5 over a day's events in order: each one that continues the last fused one
    joins it (``crossing``: bool per sensor, the perpendicular line's)."""
    out: list[Event] = []
    for e in events:
        if out and fusable(out[-1], e, time_ns, sensor, fusion, crossing):
            out[-1] = fused(out[-1], e)
        else:
            out.append(e)
    return out


def event_rows(event: Event, time_ns: np.ndarray, sensor: np.ndarray, n_sensors: int,
               dt_s: float) -> np.ndarray:
    """B(E) of one event (rule 6)."""
    lo = np.searchsorted(time_ns, event.t_start - 120 * 10**9)   # states before the event
    hi = np.searchsorted(time_ns, event.t_end, side="right")
    mine = np.zeros(hi - lo, dtype=bool)
    inside = event.points[(event.points >= lo) & (event.points < hi)]
    mine[inside - lo] = True
    return event_matrix(event.t_start, event.t_end, time_ns[lo:hi], sensor[lo:hi], mine,
                        n_sensors, dt_s)


def event_levels(event: Event, time_ns: np.ndarray, sensor: np.ndarray,
                 deviation_nT: np.ndarray, n_sensors: int, dt_s: float) -> np.ndarray:
    """The held deviation |s^t| (nT) of every cell of the event's B(E) (rows as
    :func:`event_rows`), from the day's deviation of each reading."""
    lo = np.searchsorted(time_ns, event.t_start - 120 * 10**9)
    hi = np.searchsorted(time_ns, event.t_end, side="right")
    return event_deviation(event.t_start, event.t_end, time_ns[lo:hi], sensor[lo:hi],
                           deviation_nT[lo:hi], n_sensors, dt_s)


def features(b: np.ndarray, event: Event, sensor: np.ndarray, xyz: np.ndarray,
             layout: Layout, deviation: np.ndarray) -> np.ndarray:
    """Engineered features of an event for the classifiers (float32).

    Per perpendicular-line sensor, ordered by y: the share of the event's rows it is
    active (occupancy) and log10(1 + its peak deviation in nT); then the number of active
    perpendicular and along-line sensors, the lateral extent (m) of the active
    perpendicular sensors, and the duration (s).
    """
    perp = np.flatnonzero(layout.line == "perpendicular")
    perp = perp[np.argsort(layout.xy[perp, 1])]
    along = np.flatnonzero(layout.line == "along")
    occupancy = b[:, perp].mean(axis=0) if b.shape[0] else np.zeros(perp.size)
    peak = np.zeros(layout.n_sensors)
    np.maximum.at(peak, sensor[event.points], deviation[event.points])
    active_perp = b[:, perp].any(axis=0)
    ys = layout.xy[perp[active_perp], 1]
    extra = [active_perp.sum(), b[:, along].any(axis=0).sum(), np.ptp(ys) if ys.size else 0.0,
             (event.t_end - event.t_start) / 1e9]
    return np.concatenate([occupancy, np.log10(1 + peak[perp]), extra]).astype(np.float32)


TOKEN_FEATURES = ["dt_prev_s", "t_s", "x_m", "y_m", "perpendicular", "log10_dev_nT",
                  "dir_x", "dir_y", "dir_z"]


def tokens(event: Event, time_ns: np.ndarray, sensor: np.ndarray, xyz: np.ndarray,
           baseline: np.ndarray, deviation: np.ndarray, layout: Layout,
           max_tokens: int) -> np.ndarray:
    """The event as a sequence for the Transformer: one token per activated sample, in
    time order (evenly thinned to ``max_tokens``), with the irregular time step to the
    previous token, the time since t0 (s), the sensor's position (m) and line, log10 of
    1 + the deviation (nT) and the deviation's direction (:data:`TOKEN_FEATURES`)."""
    p = event.points[np.argsort(time_ns[event.points], kind="stable")]
    if p.size > max_tokens:
        p = p[np.round(np.linspace(0, p.size - 1, max_tokens)).astype(int)]
    t = (time_ns[p] - event.t_start) / 1e9
    d = xyz[p] - baseline[sensor[p]]
    norm = np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    return np.column_stack([
        np.diff(t, prepend=t[0]), t, layout.xy[sensor[p]],
        (layout.line[sensor[p]] == "perpendicular").astype(float),
        np.log10(1 + deviation[p]), d / norm]).astype(np.float32)


def feature_names(layout: Layout) -> list[str]:
    """Names of :func:`features`' columns."""
    perp = np.flatnonzero(layout.line == "perpendicular")
    perp = perp[np.argsort(layout.xy[perp, 1])]
    ids = layout.sensor_id[perp]
    return ([f"occupancy_{s}" for s in ids] + [f"peak_log_nT_{s}" for s in ids]
            + ["n_active_perp", "n_active_along", "perp_extent_m", "duration_s"])


def _onsets(event: Event, time_ns: np.ndarray, sensor: np.ndarray, layout: Layout,
            cfg: InverseSettings) -> tuple[np.ndarray, np.ndarray, float]:
    """The along-line sensors an event activated, each one's onset (its first activated
    sample, s after t0) and the speed those onsets give (m/s, NaN unknown)."""
    p = event.points
    t = (time_ns[p] - event.t_start) / 1e9
    s = sensor[p]
    along = np.flatnonzero(layout.line[s] == "along")
    o = along[np.lexsort((t[along], s[along]))]          # by sensor, then time
    ids, first = np.unique(s[o], return_index=True)
    onset = t[o][first] if ids.size else np.zeros(0)
    v = abs(velocity(layout.xy[ids, 0], onset, cfg.motion)) if ids.size else math.nan
    return ids, onset, v


def motion_reach_ns(speed_mps: float, cfg: InverseSettings) -> int:
    """How far before t0 and after tk the motion reads an event's readings at
    ``speed_mps`` (:func:`motion_of`): the pass search and both pass windows, plus 1 s; ns."""
    mc = cfg.motion
    return int((mc.pass_search_m + 2 * mc.pass_window_m) / speed_mps * 1e9) + 10**9


def readings_after_ns(event: Event, time_ns: np.ndarray, sensor: np.ndarray,
                      layout: Layout, cfg: InverseSettings) -> int:
    """How long after an event's last sample its description reads readings
    (:func:`motion_of`'s reach; 0 where the speed is unknown), ns: a live path describes
    it once the readings are in that far."""
    _, _, v = _onsets(event, time_ns, sensor, layout, cfg)
    return motion_reach_ns(v, cfg) if math.isfinite(v) and v > 0 else 0


def motion_of(event: Event, time_ns: np.ndarray, sensor: np.ndarray, xyz: np.ndarray,
              baseline: np.ndarray, layout: Layout, cfg: InverseSettings):
    """The motion vector of an event from its activated samples (cavebank.inverse.motion).

    Onsets: each along-line sensor's first activated sample. Nose-gear passes: from all
    of that sensor's reports around the event (activated or not), the strongest deviation
    within ``pass_search_m`` of travel after the onset, integrated (held between reports)
    over +- ``pass_window_m`` of travel; its phase atan2(-Y, -Z) gives the lateral
    position, its size sqrt(Y^2 + Z^2) (nT m) the weight.

    Parameters
    ----------
    baseline : (n_sensors, 3) each sensor's baseline reading (nT)
    """
    mc = cfg.motion
    ids, onset, v = _onsets(event, time_ns, sensor, layout, cfg)
    x = layout.xy[ids, 0]
    lateral = np.full(ids.size, np.nan)
    weight = np.zeros(ids.size)
    if math.isfinite(v) and v > 0:
        pad = motion_reach_ns(v, cfg)
        lo = np.searchsorted(time_ns, event.t_start - pad)
        hi = np.searchsorted(time_ns, event.t_end + pad, side="right")
        near_t = (time_ns[lo:hi] - event.t_start) / 1e9
        near_s = sensor[lo:hi]
        phase = np.full(ids.size, np.nan)
        for i, (sid, on) in enumerate(zip(ids, onset, strict=True)):
            mine = np.flatnonzero(near_s == sid)
            ts = near_t[mine]
            dev = xyz[lo + mine, 1:] - baseline[sid, 1:]              # (B_y, B_z)
            look = np.flatnonzero((ts >= on) & (ts <= on + mc.pass_search_m / v))
            if look.size == 0:
                continue
            peak = look[np.argmax(np.linalg.norm(dev[look], axis=1))]
            yz = pass_integral(ts, dev, ts[peak], mc.pass_window_m / v) * v   # nT m
            phase[i] = math.atan2(MOMENT_Z_SIGN * yz[0], MOMENT_Z_SIGN * yz[1])
            weight[i] = min(1.0, math.hypot(*yz) / mc.weight_ref_nT_m)
        lateral = layout.xy[ids, 1] + lateral_from_phase(phase, mc)
    return estimate_motion(x, onset, lateral, mc, weight)
