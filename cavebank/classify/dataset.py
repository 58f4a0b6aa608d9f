"""Labelled events for the classifiers: inputs, labels and a temporal split."""

from __future__ import annotations

import datetime as dt
import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from cavebank.inverse import eventstore
from cavebank.inverse.evaluation import assign
from cavebank.readings import archive
from cavebank.readings.archive import UNKNOWN_TYPE
from cavebank.settings import HeldOutTypes

UNKNOWN_CLASS = "Unknown"


@dataclass
class EventInputs:
    """What a classifier sees of events: engineered features and token sequences.

    Attributes
    ----------
    features : (n, F) float32, see cavebank.inverse.events.features (+ speed and direction)
    tokens : list of (n_i, T) float32 arrays, see cavebank.inverse.events.tokens
    """

    features: np.ndarray
    tokens: list[np.ndarray]

    def __len__(self) -> int:
        return len(self.tokens)

    def subset(self, idx: np.ndarray) -> EventInputs:
        """The events at ``idx``."""
        return EventInputs(self.features[idx], [self.tokens[i] for i in idx])


SPLITS = ("train", "validation", "test")
#: the split of a held-out type's training and validation events: no fit reads them
HELD_OUT = "held out"
#: the split of a labelled day before the test days but outside a learning curve's history
OUTSIDE = "outside history"
LABELS_FILE = "labels.parquet"


@dataclass
class LabelledEvents:
    """Aircraft events matched to one movement with a known type.

    Attributes
    ----------
    inputs : EventInputs
    labels : DataFrame with ``arc``, ``cat17``, ``type`` (str), ``true_type`` (the log's
        catalog type, also where ``type`` is ``Unknown``), ``day``, ``event_id`` and
        ``split`` (``train``, ``validation``, ``test``)
    fingerprint : str
        sha256 of the events store's fingerprint and the event ids used.
    """

    inputs: EventInputs
    labels: pd.DataFrame
    fingerprint: str

    def split(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Index arrays of the training events, the validation events the classifiers'
        own choices read (the earlier half of the validation days,
        :func:`validation_halves`) and the test events."""
        s = self.labels["split"].to_numpy()
        choices, _ = validation_halves(self.labels)
        return (np.flatnonzero(s == "train"), np.flatnonzero(choices),
                np.flatnonzero(s == "test"))


def validation_halves(labels: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """The validation events of the earlier half of the validation days and of the later
    half (bool masks over ``labels``; the earlier half has the middle day of an odd
    number; a validation of one day is halved by event id, i.e. by time). The classifiers
    choose their search, temperatures and mixture on the first; the combination chooses
    its weights mu and lambda on the second, which the classifiers' choices never read,
    so that the matching is not undersold by a classifier tuned on the same events."""
    val = (labels["split"] == "validation").to_numpy()
    days = np.array(sorted(set(labels["day"][val])))
    if len(days) >= 2:
        first = set(days[:(len(days) + 1) // 2])
        early = np.array([d in first for d in labels["day"]], dtype=bool)
    else:
        ids = labels["event_id"].astype(str).to_numpy()
        cut = np.sort(ids[val])[(int(val.sum()) + 1) // 2 - 1] if val.any() else ""
        early = ids <= cut
    return val & early, val & ~early


def temporal_split(days: np.ndarray, train_share: float = 0.6, val_share: float = 0.15
                   ) -> np.ndarray:
    """Temporal split by day: the earliest days train, the next validate, the last test.

    Parameters
    ----------
    days : the day of every event

    Returns
    -------
    np.ndarray
        ``train``, ``validation`` or ``test`` for every event.
    """
    distinct = np.array(sorted(set(days)))
    if len(distinct) < 3:
        raise ValueError(f"a temporal split needs at least 3 days of events, got "
                         f"{len(distinct)}")
    i = min(max(int(len(distinct) * train_share), 1), len(distinct) - 2)
    j = min(max(int(len(distinct) * (train_share + val_share)), i + 1), len(distinct) - 1)
    a, b = distinct[i], distinct[j]
    d = np.asarray(days)
    return np.where(d < a, "train", np.where(d < b, "validation", "test")).astype(object)


def history(split: np.ndarray, days: np.ndarray, history_days: int | None,
            train_share: float = 0.6, val_share: float = 0.15) -> np.ndarray:
    """The split of a learning curve's point (a site with ``history_days`` of labelled
    history): the test days as :func:`temporal_split` gave them; of the days before, only
    those less than ``history_days`` calendar days before the first test day train and
    validate (the earliest in the ratio ``train_share : val_share``, at least one day
    each), the others are :data:`OUTSIDE`. ``None``: every day (``split`` unchanged);
    0: no labelled day.

    Raises
    ------
    ValueError
        A history of one labelled day (it cannot both train and validate).
    """
    if history_days is None:
        return split
    d = np.asarray(days)
    test = split == "test"
    first = min(d[test])
    start = first - dt.timedelta(days=int(history_days))
    window = ~test & (d >= start) & (d < first)
    distinct = np.array(sorted(set(d[window])))
    out = np.where(test, "test", OUTSIDE).astype(object)
    if distinct.size == 0:
        return out
    if distinct.size < 2:
        raise ValueError(f"a history of {history_days} days holds one labelled day "
                         f"({distinct[0]}); it needs two, to train and to validate")
    n_train = min(max(round(distinct.size * train_share / (train_share + val_share)), 1),
                  distinct.size - 1)
    cut = distinct[n_train]
    out[window] = np.where(d[window] < cut, "train", "validation")
    return out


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


def vocabulary(train_types: np.ndarray, min_type_count: int) -> set[str]:
    """The type classes: the types with at least ``min_type_count`` events of the
    training split (the validation and test labels never shape it)."""
    counts = pd.Series(np.asarray(train_types, dtype=str)).value_counts()
    return set(counts.index[counts >= min_type_count])


def held_out(types: np.ndarray, arcs: np.ndarray, split: np.ndarray,
             settings: HeldOutTypes | None) -> list[str]:
    """The held-out types (sorted): the named ones, or ``count`` drawn with the seed, one
    ARC letter after another (letters in turn, a type drawn at random within each), among
    the types of the training split outside its ``skip_most_frequent`` most frequent.
    Reads only the training split's types and letters."""
    if settings is None or (settings.names is None and not settings.count):
        return []
    if settings.names is not None:
        return sorted(settings.names)
    train = pd.DataFrame({"type": np.asarray(types, str)[split == "train"],
                          "arc": np.asarray(arcs, str)[split == "train"]})
    counts = train["type"].value_counts(sort=False).sort_index()
    frequent = set(counts.sort_values(ascending=False, kind="stable")
                   .index[:settings.skip_most_frequent])
    letter = train.drop_duplicates("type").set_index("type")["arc"]
    pool = {a: sorted(t for t in letter.index[letter == a] if t not in frequent)
            for a in sorted(set(letter))}
    rng = np.random.default_rng(settings.seed)
    chosen: list[str] = []
    while len(chosen) < settings.count and any(pool.values()):
        for a in sorted(pool):
            if pool[a] and len(chosen) < settings.count:
                chosen.append(pool[a].pop(int(rng.integers(len(pool[a])))))
    if len(chosen) < settings.count:
        raise ValueError(f"held_out_types: {settings.count} asked, only {len(chosen)} "
                         f"training types outside the {settings.skip_most_frequent} most "
                         f"frequent")
    return sorted(chosen)


def label_events(events: pd.DataFrame, log: pd.DataFrame, min_type_count: int = 20,
                 train_share: float = 0.6, val_share: float = 0.15,
                 held_out_types: HeldOutTypes | None = None,
                 history_days: int | None = None) -> tuple[np.ndarray, pd.DataFrame]:
    """The events :func:`truth` knows (their indices) and their labels: ``arc``,
    ``cat17``, ``type`` (``Unknown`` outside the :func:`vocabulary` of the training
    split), ``true_type`` (the log's type, whatever the vocabulary), ``day``,
    ``event_id`` and ``split`` (:func:`temporal_split`, within ``history_days`` by
    :func:`history`; :data:`HELD_OUT` for the training and validation events of the
    :func:`held_out` types, which no fit reads)."""
    known = truth(events, log)
    idx = np.flatnonzero((known["type"] != "").to_numpy())
    known = known.iloc[idx].reset_index(drop=True)
    ev = events.iloc[idx].reset_index(drop=True)
    split = history(temporal_split(ev["day"].to_numpy(), train_share, val_share),
                    ev["day"].to_numpy(), history_days, train_share, val_share)
    apart = held_out(known["type"].to_numpy(), known["arc"].to_numpy(), split,
                     held_out_types)
    split = np.where(known["type"].isin(apart).to_numpy() & (split != "test"), HELD_OUT,
                     split).astype(object)
    vocab = vocabulary(known["type"].to_numpy()[split == "train"], min_type_count)
    types = known["type"].where(known["type"].isin(vocab), UNKNOWN_CLASS)
    return idx, pd.DataFrame({"arc": known["arc"], "cat17": known["cat17"], "type": types,
                              "true_type": known["type"], "day": ev["day"].to_numpy(),
                              "event_id": ev["event_id"].to_numpy(), "split": split})


def save_labels(labels: pd.DataFrame, models_dir: str | Path) -> Path:
    """Write the labelled events and their split beside the models: every later stage
    (fusion, identification, report) reads this file instead of recomputing the split."""
    path = Path(models_dir) / LABELS_FILE
    labels.assign(day=pd.to_datetime(labels["day"])).to_parquet(path, index=False)
    return path


def read_labels(models_dir: str | Path) -> pd.DataFrame:
    """The labelled events the models were trained, validated and tested on
    (:func:`save_labels`); ``day`` as :class:`datetime.date`."""
    path = Path(models_dir) / LABELS_FILE
    if not path.exists():
        raise FileNotFoundError(f"{path}: no saved split; run cavebank train first")
    t = pd.read_parquet(path)
    return t.assign(day=pd.to_datetime(t["day"]).dt.date)


def load_labelled(events_url: str, archive_url: str, min_type_count: int = 20,
                  read: tuple[pd.DataFrame, EventInputs] | None = None,
                  train_share: float = 0.6, val_share: float = 0.15,
                  held_out_types: HeldOutTypes | None = None,
                  history_days: int | None = None) -> LabelledEvents:
    """Join events to the movement log and keep the unambiguous, labelled aircraft.

    An event is kept when :func:`truth` knows it; its split is by day
    (:func:`temporal_split`, within ``history_days`` by :func:`history`) and types with
    fewer than ``min_type_count`` training events become ``Unknown``. ``read`` is what
    :func:`read_inputs` returned for the store, when already at hand.
    """
    events, everything = read or read_inputs(events_url)
    idx, labels = label_events(events, archive.read_movements(archive_url), min_type_count,
                               train_share, val_share, held_out_types, history_days)
    within = "" if history_days is None else f"\nhistory {history_days} days"
    fp = hashlib.sha256((eventstore.fingerprint_of(events_url) or "").encode()
                        + "\n".join(labels["event_id"]).encode() + within.encode()).hexdigest()
    return LabelledEvents(everything.subset(idx), labels, fp)
