"""Labelled events for the classifiers: inputs, labels and a temporal split."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import pandas as pd

from cavebank import archive, eventstore
from cavebank.evaluation import assign
from cavebank.traffic import UNKNOWN_TYPE

TASKS = ("arc", "cat17", "type")
UNKNOWN_CLASS = "Unknown"


@dataclass
class EventInputs:
    """What a classifier sees of events: engineered features and token sequences.

    Attributes
    ----------
    features : (n, F) float32, see cavebank.events.features (+ speed and direction)
    tokens : list of (n_i, T) float32 arrays, see cavebank.events.tokens
    """

    features: np.ndarray
    tokens: list[np.ndarray]

    def __len__(self) -> int:
        return len(self.tokens)

    def subset(self, idx: np.ndarray) -> EventInputs:
        """The events at ``idx``."""
        return EventInputs(self.features[idx], [self.tokens[i] for i in idx])


@dataclass
class LabelledEvents:
    """Aircraft events matched to one movement with a known type.

    Attributes
    ----------
    inputs : EventInputs
    labels : DataFrame with ``arc``, ``cat17``, ``type`` (str), ``day``, ``event_id``
    fingerprint : str
        sha256 of the events store's fingerprint and the event ids used.
    """

    inputs: EventInputs
    labels: pd.DataFrame
    fingerprint: str

    def split(self, train_share: float = 0.6, val_share: float = 0.15
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`temporal_split` of the labels."""
        return temporal_split(self.labels, train_share, val_share)


def temporal_split(labels: pd.DataFrame, train_share: float = 0.6, val_share: float = 0.15
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Temporal split by day: the earliest days train, the next validate, the last test.
    Returns index arrays into ``labels`` (which has a ``day`` column)."""
    days = np.array(sorted(set(labels["day"])))
    if len(days) < 3:
        raise ValueError(f"a temporal split needs at least 3 days of events, got {len(days)}")
    i = min(max(int(len(days) * train_share), 1), len(days) - 2)
    j = min(max(int(len(days) * (train_share + val_share)), i + 1), len(days) - 1)
    a, b = days[i], days[j]
    d = labels["day"].to_numpy()
    return np.flatnonzero(d < a), np.flatnonzero((d >= a) & (d < b)), np.flatnonzero(d >= b)


def read_inputs(events_url: str) -> tuple[pd.DataFrame, EventInputs]:
    """Every event of a store (labelled or not): its row of ``read_events`` and its inputs
    (engineered features plus speed and direction, token sequences)."""
    events = eventstore.read_events(events_url)
    features, _ = eventstore.read_features(events_url)
    extra = np.column_stack([np.nan_to_num(events["speed"].to_numpy(), nan=-1.0),
                             events["direction"].to_numpy()]).astype(np.float32)
    return events, EventInputs(np.hstack([features, extra]), eventstore.read_tokens(events_url))


def truth(events: pd.DataFrame, log: pd.DataFrame) -> pd.DataFrame:
    """The true type, cat17 and ARC of each event (``type``, ``cat17``, ``arc``; empty
    strings where unknown): known when the event overlaps exactly one movement, an
    aircraft whose type the log names."""
    log = log.reset_index(drop=True)
    a = assign(events, log)
    keep = ((a["movement"] >= 0) & (a["n_overlapping"] == 1)).to_numpy()
    mv = log.iloc[np.where(keep, a["movement"].to_numpy(), 0)] if len(log) else log
    out = pd.DataFrame({"type": "", "cat17": "", "arc": ""}, index=events.index)
    if not len(log):
        return out
    ok = keep & (mv["kind"] == "aircraft").to_numpy() & (mv["object"] != UNKNOWN_TYPE).to_numpy()
    mv = mv[ok]
    out.loc[ok, "type"] = mv["object"].astype(str).to_numpy()
    out.loc[ok, "cat17"] = mv["cat17"].astype(int).astype(str).to_numpy()
    out.loc[ok, "arc"] = mv["arc"].astype(str).to_numpy()
    return out


def label_events(events: pd.DataFrame, log: pd.DataFrame, min_type_count: int = 20
                 ) -> tuple[np.ndarray, pd.DataFrame]:
    """The events :func:`truth` knows (their indices) and their labels: ``arc``,
    ``cat17``, ``type`` (``Unknown`` for types with fewer than ``min_type_count`` such
    events), ``day``, ``event_id``."""
    known = truth(events, log)
    idx = np.flatnonzero((known["type"] != "").to_numpy())
    known = known.iloc[idx].reset_index(drop=True)
    ev = events.iloc[idx].reset_index(drop=True)
    types = known["type"]
    counts = types.value_counts()
    types = types.where(types.map(counts) >= min_type_count, UNKNOWN_CLASS)
    return idx, pd.DataFrame({"arc": known["arc"], "cat17": known["cat17"], "type": types,
                              "day": ev["day"].to_numpy(),
                              "event_id": ev["event_id"].to_numpy()})


def load_labelled(events_url: str, archive_url: str, min_type_count: int = 20,
                  read: tuple[pd.DataFrame, EventInputs] | None = None) -> LabelledEvents:
    """Join events to the movement log and keep the unambiguous, labelled aircraft.

    An event is kept when :func:`truth` knows it. Types with fewer than
    ``min_type_count`` such events become ``Unknown``. ``read`` is what
    :func:`read_inputs` returned for the store, when already at hand.
    """
    events, everything = read or read_inputs(events_url)
    idx, labels = label_events(events, archive.read_movements(archive_url), min_type_count)
    fp = hashlib.sha256((eventstore.fingerprint_of(events_url) or "").encode()
                        + "\n".join(labels["event_id"]).encode()).hexdigest()
    return LabelledEvents(everything.subset(idx), labels, fp)
