"""Inverse modeling against the movement log: detection, motion, splits and merges.

An event and a movement match when the event's span overlaps the movement's time at
the field ([t_enter, t_exit], widened by ``slack_s``). A movement is detected when some
event matches it, an event is correct (precision) when it matches some movement. For
motion each event is assigned to the movement it overlaps most; a movement is split when
several events are assigned to it, and an event is merged when it overlaps several
movements (two objects in one event).
"""

from __future__ import annotations

import datetime as dt
import json

import fsspec
import numpy as np
import pandas as pd

from cavebank.inverse import eventstore
from cavebank.readings import archive


def assign(events: pd.DataFrame, log: pd.DataFrame, slack_s: float = 2.0) -> pd.DataFrame:
    """For each event: the movement it overlaps most (``movement``, -1 if none) and how
    many movements it overlaps (``n_overlapping``).

    Parameters
    ----------
    events : DataFrame with ``t_start``, ``t_end`` (int64 ns)
    log : DataFrame with ``t_enter``, ``t_exit`` (timestamps)
    """
    ms = log["t_enter"].map(lambda t: t.value).to_numpy() - int(slack_s * 1e9)
    me = log["t_exit"].map(lambda t: t.value).to_numpy() + int(slack_s * 1e9)
    order = np.argsort(ms)
    ms, me = ms[order], me[order]
    best = np.full(len(events), -1)
    count = np.zeros(len(events), dtype=int)
    longest = np.maximum.accumulate(me - ms) if len(ms) else np.zeros(0)
    for k, (a, b) in enumerate(zip(events["t_start"].to_numpy(), events["t_end"].to_numpy(),
                                   strict=True)):
        hi = np.searchsorted(ms, b, side="right")
        lo = np.searchsorted(ms, a - (longest[hi - 1] if hi else 0), side="left")
        cand = np.arange(lo, hi)
        overlap = np.minimum(me[cand], b) - np.maximum(ms[cand], a)
        cand, overlap = cand[overlap >= 0], overlap[overlap >= 0]
        count[k] = cand.size
        if cand.size:
            best[k] = order[cand[np.argmax(overlap)]]
    return pd.DataFrame({"movement": best, "n_overlapping": count}, index=events.index)


def single_aircraft(events: pd.DataFrame, log: pd.DataFrame, types: set[str] | None = None
                    ) -> tuple[pd.DataFrame, np.ndarray]:
    """The movement of each event that overlaps exactly one movement of an aircraft (of
    ``types``, if given): labelled events whose object is known, one per event.

    Returns
    -------
    movements : the log row of each event's movement (its nearest row where there is none)
    reason : per event, '' where it qualifies, else why not
    """
    a = assign(events, log)
    reason = np.full(len(events), "", dtype=object)
    reason[(a["movement"] < 0).to_numpy()] = "overlaps no movement"
    reason[(a["n_overlapping"] > 1).to_numpy()] = "overlaps more than one movement"
    mv = log.iloc[np.clip(a["movement"].to_numpy(), 0, None)].reset_index(drop=True) \
        if len(log) else log.reindex(range(len(events))).reset_index(drop=True)
    reason[(reason == "") & (mv["kind"] != "aircraft").to_numpy()] = "not an aircraft"
    if types is not None:
        reason[(reason == "") & ~mv["object"].isin(types).to_numpy()] = \
            "type not in the hypothesis space"
    return mv, reason


def labelled_aircraft(events_url: str, archive_url: str, n: int, seed: int = 0,
                      types: set[str] | None = None, before: dt.date | None = None,
                      after: dt.date | None = None, ids: set[str] | None = None
                      ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """A random sample of ``n`` events (of days before ``before`` and from ``after`` on,
    and among ``ids``, if given: a split's) that overlap exactly one movement, of an
    aircraft of a known (catalog) type: the events' rows and their movements' log rows."""
    events = eventstore.read_events(events_url)
    if ids is not None:
        events = events[events["event_id"].isin(ids)].reset_index(drop=True)
    if before is not None:
        events = events[events["day"] < before].reset_index(drop=True)
    if after is not None:
        events = events[events["day"] >= after].reset_index(drop=True)
    moves, reason = single_aircraft(events, archive.read_movements(archive_url), types)
    keep = reason == ""
    ev, mv = events[keep].reset_index(drop=True), moves[keep].reset_index(drop=True)
    pick = np.sort(np.random.default_rng(seed).choice(len(ev), min(n, len(ev)), replace=False))
    return ev.iloc[pick].reset_index(drop=True), mv.iloc[pick].reset_index(drop=True)


def _overlapped(log: pd.DataFrame, events: pd.DataFrame, slack_s: float = 2.0) -> np.ndarray:
    """Whether each movement overlaps some event."""
    starts = np.sort(events["t_start"].to_numpy())
    ends_by_start = events["t_end"].to_numpy()[np.argsort(events["t_start"].to_numpy())]
    reach = np.maximum.accumulate(ends_by_start) if len(starts) else np.zeros(0)
    a = log["t_enter"].map(lambda t: t.value).to_numpy() - int(slack_s * 1e9)
    b = log["t_exit"].map(lambda t: t.value).to_numpy() + int(slack_s * 1e9)
    k = np.searchsorted(starts, b, side="right") - 1     # last event starting before b
    return (k >= 0) & (reach[np.maximum(k, 0)] >= a) if len(starts) else np.zeros(len(a), bool)


def evaluate(events: pd.DataFrame, log: pd.DataFrame) -> dict:
    """Detection and motion figures of events against the movement log.

    Parameters
    ----------
    events : DataFrame with ``t_start``, ``t_end``, ``direction`` (0 unknown), ``speed``
        (m/s, NaN unknown), ``angle`` (degrees, NaN unknown)
    log : the movement log (cavebank.readings.archive.MOVEMENT_COLUMNS)

    Returns
    -------
    dict
        ``aircraft_recall``, ``recall`` (all movements), ``precision``,
        ``direction_accuracy``, ``speed_mae_mps``, ``angle_mae_deg``, the zero baseline
        ``angle_zero_mae_deg`` (the MAE of predicting angle 0 on the same events) and
        ``angle_zero_mae_all_deg`` (on every matched event), the shares of known
        motion, ``split_movements``, ``merged_events`` and the counts.
    """
    log = log.reset_index(drop=True)
    a = assign(events, log)
    matched = a["movement"] >= 0
    detected = _overlapped(log, events)
    n_events_per_movement = np.bincount(a.loc[matched, "movement"], minlength=len(log))
    aircraft = (log["kind"] == "aircraft").to_numpy()
    ev = events[matched.to_numpy()]
    truth = log.iloc[a.loc[matched, "movement"].to_numpy()].reset_index(drop=True)
    dir_known = ev["direction"].to_numpy() != 0
    speed_known = np.isfinite(ev["speed"].to_numpy())
    angle_known = np.isfinite(ev["angle"].to_numpy())
    true_angle = truth["angle"].to_numpy(dtype=float)
    out = {
        "movements": int(len(log)), "aircraft_movements": int(aircraft.sum()),
        "events": int(len(events)),
        "aircraft_recall": float(detected[aircraft].mean()) if aircraft.any() else float("nan"),
        "recall": float(detected.mean()) if len(log) else float("nan"),
        "precision": float(matched.mean()) if len(events) else float("nan"),
        "direction_known": float(dir_known.mean()) if len(ev) else float("nan"),
        "direction_accuracy": float((ev["direction"].to_numpy()[dir_known]
                                     == truth["direction"].to_numpy()[dir_known]).mean())
        if dir_known.any() else float("nan"),
        "speed_known": float(speed_known.mean()) if len(ev) else float("nan"),
        "speed_mae_mps": float(np.abs(ev["speed"].to_numpy()[speed_known]
                                      - truth["speed"].to_numpy()[speed_known]).mean())
        if speed_known.any() else float("nan"),
        "angle_known": float(angle_known.mean()) if len(ev) else float("nan"),
        "angle_mae_deg": float(np.abs(ev["angle"].to_numpy()[angle_known]
                                      - truth["angle"].to_numpy()[angle_known]).mean())
        if angle_known.any() else float("nan"),
        # the zero baseline: predicting angle 0, on the same events as angle_mae_deg and
        # on every matched event with a true angle
        "angle_zero_mae_deg": float(np.abs(true_angle[angle_known]).mean())
        if angle_known.any() else float("nan"),
        "angle_zero_mae_all_deg": float(np.abs(true_angle[np.isfinite(true_angle)]).mean())
        if np.isfinite(true_angle).any() else float("nan"),
        "split_movements": int((n_events_per_movement > 1).sum()),
        "merged_events": int((a["n_overlapping"] > 1).sum()),
    }
    return out


def save(figures: dict, url: str) -> str:
    """Write the figures as JSON to a local path or any fsspec URL."""
    with fsspec.open(url, "w") as f:
        f.write(json.dumps(figures, indent=2, sort_keys=True))
    return url


def evaluate_store(events_url: str, archive_url: str) -> dict | None:
    """Evaluate the events store against the archive's movement log, over the days the
    events cover, and save the figures as ``EVENTS/evaluation.json``.

    Returns
    -------
    The figures, or None when the archive holds no movement log (real readings: there is
    nothing to evaluate against, and nothing is written).
    """
    log = archive.read_movements(archive_url)
    if log.empty:
        return None
    events = eventstore.read_events(events_url)
    log = log[pd.to_datetime(log["t_enter"]).dt.date.isin(set(events["day"]))]
    figures = evaluate(events, log)
    save(figures, f"{events_url.rstrip('/')}/evaluation.json")
    return figures


def text(figures: dict) -> str:
    """The figures as an aligned table."""
    return "\n".join(f"{k:>22}  {v:.4g}" if isinstance(v, float) else f"{k:>22}  {v}"
                     for k, v in figures.items())
