"""Identification: CavePerception's answer for every event, as a store of its own.

The stage only applies what training fitted: phi(E)'s probabilities (written into the
events store by :func:`cavebank.classify.training.classify`), the matching's best distance per
class (the results store's score files) and the
:class:`cavebank.identify.combination.Combination` fitted by
:func:`fit` (evidence on the training split, weights on the validation split, saved as
``MODELS/combination/<matches folder name>.json``). Nothing is fitted here, so a nightly run,
an ad hoc query or an operator reads "what was this event?" without a report.

The identification store (a local folder or any fsspec URL)::

    identification/
      identification.json     format, the fingerprints and versions it was made from,
                              the columns
      months/YYYY-MM.parquet  one row per event of that month (see COLUMNS)

      live/YYYY-MM-DD/<event_id>.parquet
                              rows the live path (cavebank live) appended that day, one
                              file per set of events that became final together, named by
                              its first event
      provisional/YYYY-MM-DD/<event_id>.parquet
                              the live path's row of an event that only a continuation
                              can still change (rule 5 of cavebank.inverse.events),
                              replaced as it grows; its final row follows in live/

Each month is written whole under a temporary name and renamed, so a killed run leaves
nothing half-written and a rerun (everything is deterministic) ends with the same files;
so is each live file, whose existence marks its events as written. Read it with
:func:`read_identification` (a day the months hold stands for its live rows, which are the
same rows once the nightly flow has identified that day).
"""

from __future__ import annotations

import datetime as dt
import json
import logging
from pathlib import Path

import fsspec
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from tqdm import tqdm

import cavebank
from cavebank import versioning
from cavebank.classify.dataset import read_labels
from cavebank.classify.models import read_phi
from cavebank.forward import bank
from cavebank.identify import VERSION, evidence
from cavebank.identify.combination import Combination, class_codes, class_distances, fit_combination
from cavebank.inverse import eventstore
from cavebank.match import matching
from cavebank.settings import TASKS

log = logging.getLogger(__name__)
FORMAT = "cavebank-identification/1"
#: the answer and the next two classes of every task
RANKS = 3
COLUMNS = {
    "event_id": "the event (events store)", "day": "date", "t_start": "timestamp (UTC)",
    "t_end": "timestamp (UTC)",
    "direction": "+1 / -1 along x, 0 unknown", "speed_mps": "m/s, NaN unknown",
    "angle_deg": "degrees, NaN unknown",
    "scenario": "i class and motion, ii class only, iii motion only, iv neither",
    "<task>": "CavePerception's answer (type, cat17, arc); the type any bank type (the open "
              "vocabulary, cavebank.identify.vocabulary)", "<task>_p": "its probability",
    "<task>_2, <task>_3": "the next two classes", "<task>_2_p, <task>_3_p": "theirs",
    "phi_<task>, phi_<task>_p": "phi(E)'s own answer and probability",
    "matching_<task>": "the calibrated matching's best class (the classifier unheard; '' "
                       "where H_red is empty)",
    "restricted_<task>": "phi(E) restricted to H_red (mu = lambda = 0)",
    "type_source": "which side answered the type: classifier, both, bank or neither",
    "bank_type": "the calibrated matching's best bank type, any catalog type ('' where "
                 "H_red is empty)",
    "hred_class": "the class(es) that cut H_red ('' every type)", "n_hred": "size of H_red",
    "top_hypotheses": "bank indices of the best hypotheses", "top_types": "their types",
    "top_distances": "their sdist", "top_groups": "their dissimilarity group ranks",
}


#: how :func:`text` says which side answered the type
SOURCE_WORDS = {"classifier": "phi(E)", "both": "phi(E) and the bank", "bank": "the bank",
                "neither": "neither side sure"}


def combination_path(models_dir: str | Path, matches_dir: str) -> Path:
    """Where the combination fitted on ``matches_dir`` is saved beside the classifiers."""
    return Path(models_dir) / "combination" / f"{Path(matches_dir.rstrip('/')).name}.json"


#: the key of the best distance per bank type among the per-task distances
BANK_TYPES = "bank_type"


def bank_types(coords: pd.DataFrame) -> list[str]:
    """Every type of a bank, sorted: the open vocabulary's columns."""
    return sorted(set(coords["type"].astype(str)))


def hypothesis_labels(coords: pd.DataFrame) -> dict[str, np.ndarray]:
    """Every bank hypothesis' class of each task (cat17 as its number's text)."""
    return {"type": coords["type"].to_numpy(), "arc": coords["arc"].to_numpy(),
            "cat17": coords["cat17"].astype(int).astype(str).to_numpy()}


def score_files(matches_dir: str) -> list[Path]:
    """A results store's score files, in order."""
    return sorted((Path(matches_dir) / "scores").glob("*/*.parquet"))


def type_distances(matches_dir: str, coords: pd.DataFrame, event_ids: list[str]
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(n_events, n_types) best sdist per bank type (:func:`bank_types`) of ``event_ids``
    (inf where H_red holds none) and each type's votes among the events' nearest
    hypotheses (:data:`cavebank.identify.evidence.VOTES`), the score files read once."""
    types = bank_types(coords)
    d, v = class_distances(tqdm(score_files(matches_dir), desc="best distance per type",
                                unit="file"), list(event_ids),
                           {BANK_TYPES: class_codes(coords["type"], types)},
                           {BANK_TYPES: len(types)}, evidence.VOTES)
    return d[BANK_TYPES], v[BANK_TYPES]


def _inputs(events_url: str, events: pd.DataFrame, matches_dir: str, coords: pd.DataFrame,
            event_ids: list[str]) -> tuple[dict, dict, dict, dict]:
    """phi(E)'s classes and probabilities, the best distance per class and the classes'
    votes (:data:`cavebank.identify.evidence.VOTES`), per task, of ``event_ids``, and under
    :data:`BANK_TYPES` the best distance per bank type (:func:`bank_types`).

    Parameters
    ----------
    events : :func:`cavebank.inverse.eventstore.read_events` of ``events_url``
    coords : :func:`cavebank.forward.bank.read_coordinates` of the matches' bank
    """
    row = {e: i for i, e in enumerate(events["event_id"])}
    missing = [e for e in event_ids if e not in row]
    if missing:
        raise KeyError(f"{events_url}: {len(missing)} events not in the store, "
                       f"e.g. {missing[0]}")
    rows = np.array([row[e] for e in event_ids], dtype=np.int64)
    classes, proba = {}, {}
    for t in TASKS:
        names, p = eventstore.read_probabilities(events_url, t)
        if not names:
            raise ValueError(f"{events_url}: no class probabilities for {t}; run "
                             f"cavebank train or cavebank classify first")
        classes[t], proba[t] = names, p[rows].astype(np.float64)
    labels = hypothesis_labels(coords)
    files = score_files(matches_dir)
    types = bank_types(coords)
    codes = {t: class_codes(labels[t], classes[t]) for t in TASKS}
    codes[BANK_TYPES] = class_codes(labels["type"], types)   # every type is there
    sizes = {t: len(classes[t]) for t in TASKS} | {BANK_TYPES: len(types)}
    dists, votes = class_distances(tqdm(files, desc="best distance per class", unit="file"),
                                   event_ids, codes, sizes, evidence.VOTES)
    votes.pop(BANK_TYPES)
    return classes, proba, dists, votes


def silent_events(ranked: pd.DataFrame) -> np.ndarray:
    """Which ranked events (:data:`cavebank.match.matching.RANKED_COLUMNS`) are silent: a
    non-empty H_red ranked without groups, the ranking's mark of an event with no cell on
    the counted sensors (:func:`cavebank.match.matching.matchable`)."""
    return ((ranked["n_hred"] > 0) & (ranked["n_groups"] == 0)).to_numpy()


def fit(events_url: str, models_dir: str | Path, matches_dir: str,
        bank_url: str | None = None) -> Path:
    """Fit the combination of one results store on the saved split (training and validation
    events only) and save it beside the classifiers; returns its path. ``bank_url``: the
    store's bank where it is now (:func:`cavebank.match.matching.bank_of`), else where the
    store recorded it."""
    labels = read_labels(models_dir)
    if "true_type" not in labels:
        raise ValueError(f"{Path(models_dir) / 'labels.parquet'}: no true_type column (a "
                         f"split saved before the open vocabulary); run cavebank train again")
    labels = labels[labels["split"].isin(("train", "validation"))].reset_index(drop=True)
    coords = bank.read_coordinates(matching.bank_of(matches_dir, events_url, bank_url))
    classes, proba, dists, votes = _inputs(events_url, eventstore.read_events(events_url),
                                           matches_dir, coords, list(labels["event_id"]))
    type_d = dists.pop(BANK_TYPES)
    ranked = matching.read_matches(matches_dir).set_index("event_id")
    missing = labels.loc[~labels["event_id"].isin(ranked.index), "event_id"]
    if len(missing):
        raise KeyError(f"{matches_dir}: {len(missing)} labelled events not ranked, e.g. "
                       f"{missing.iloc[0]}")
    silent = silent_events(ranked.loc[labels["event_id"]])
    combination = fit_combination(proba, dists, classes, labels, {
        "models": read_phi(models_dir)["fingerprint"],
        "matches": matching.read_meta(matches_dir)["fingerprint"]}, type_d, bank_types(coords),
        silent, votes)
    return combination.save(combination_path(models_dir, matches_dir))


def _top(q: np.ndarray, classes: list[str], k: int) -> tuple[np.ndarray, np.ndarray]:
    """The k most probable classes of every row and their probabilities."""
    order = np.argsort(-q, axis=1, kind="stable")[:, :k]
    names = np.array(classes + [""] * max(0, k - len(classes)), dtype=object)
    pad = np.pad(q, ((0, 0), (0, max(0, k - q.shape[1]))), constant_values=np.nan)
    if q.shape[1] < k:
        order = np.hstack([order, np.arange(q.shape[1], k)[None, :].repeat(len(q), 0)])
    return names[order], np.take_along_axis(pad, order, axis=1)


def group_ranks(distances: list[int]) -> list[int]:
    """Dissimilarity group ranks of the top-k distances (sorted ascending): the top-k
    hold every smaller distance of H_red, so the dense rank among them is the group
    rank."""
    return (np.unique(distances, return_inverse=True)[1] + 1).tolist() if distances else []


def identify(events_url: str, models_dir: str | Path, matches_dir: str, out: str,
             bank_url: str | None = None) -> dict:
    """Write the identification of every event of ``events_url`` to the store ``out``.

    Refuses a combination fitted for other models or another results store. ``bank_url``
    as in :func:`fit`. Returns a summary (events, months, the fingerprints).
    """
    combination = Combination.load(combination_path(models_dir, matches_dir))
    combination.require_votes(combination_path(models_dir, matches_dir))
    phi = read_phi(models_dir)
    meta = matching.read_meta(matches_dir)
    wanted = {"models": phi["fingerprint"], "matches": meta["fingerprint"]}
    if combination.fingerprints != wanted:
        raise ValueError(f"{combination_path(models_dir, matches_dir)}: fitted for other models "
                         f"or matches; run cavebank combination fit again")
    ranked = matching.read_matches(matches_dir)
    everything = eventstore.read_events(events_url)
    bank_url = matching.bank_of(matches_dir, events_url, bank_url)
    coords = bank.read_coordinates(bank_url)
    classes, proba, dists, votes = _inputs(events_url, everything, matches_dir, coords,
                                           list(ranked["event_id"]))
    for t in TASKS:
        if classes[t] != combination.tasks[t].classes:
            raise ValueError(f"{events_url}: {t} classified with other classes than the "
                             f"combination's; run cavebank classify with {models_dir}")
    type_d = dists.pop(BANK_TYPES)
    if combination.open.types != bank_types(coords):
        raise ValueError(f"{combination_path(models_dir, matches_dir)}: fitted on a bank of "
                         f"other types; run cavebank combination fit again")
    events = everything.set_index("event_id").loc[ranked["event_id"]]
    table = identification_table(ranked, events, proba, dists, votes, type_d, combination,
                                 coords["type"].to_numpy().astype(str))
    doc = {"format": FORMAT, "fingerprints": {
        **wanted, "events": eventstore.fingerprint_of(events_url),
        "bank": bank.read_fingerprint(bank_url)},
        "fingerprint_scheme": versioning.SCHEME,
        "versions": {"cavebank": cavebank.__version__, "identify": VERSION}, "phi": {
            t: v["name"] for t, v in phi["tasks"].items()},
        "combination": {t: {"mu": f.mu, "lambda": f.lam} for t, f in combination.tasks.items()},
        "open_vocabulary": {"tau": combination.open.tau, "beta": combination.open.beta,
                            "types": len(combination.open.types),
                            "named": len(combination.open.named)},
        "inputs": {"events": events_url, "models": str(models_dir), "matches": matches_dir,
                   "reduction": meta["settings"]["reduction"]},
        "columns": COLUMNS}
    months = write_store(table, doc, out)
    return {"events": len(table), "months": months, "store": out}


def identification_table(ranked: pd.DataFrame, events: pd.DataFrame,
                         proba: dict[str, np.ndarray], dists: dict[str, np.ndarray],
                         votes: dict[str, np.ndarray], type_d: np.ndarray,
                         combination: Combination, types: np.ndarray) -> pd.DataFrame:
    """The identification rows (:data:`COLUMNS`) of ranked events.

    Parameters
    ----------
    ranked : the events' ranked rows (:data:`cavebank.match.matching.RANKED_COLUMNS`)
    events : their events (``t_start``, ``t_end`` ns; ``direction``; ``speed``, ``angle``
        float32 as stored), in the same order
    proba : task -> (n, n_classes) phi(E)'s probabilities (float32 as stored, as float)
    dists : task -> (n, n_classes) the best distance per class of phi(E)'s classes
    votes : task -> (n, n_classes) the classes' votes among each event's nearest
        hypotheses (:data:`cavebank.identify.evidence.VOTES`)
    type_d : (n, n_types) the best distance per bank type
    types : every bank hypothesis' type
    """
    classes = {t: combination.tasks[t].classes for t in TASKS}
    silent = silent_events(ranked)
    q = combination.posteriors(proba, dists, silent, votes)
    opened = combination.open_answer(q["type"], type_d, RANKS)
    alone = combination.matching_alone(dists, silent, votes)
    restricted = combination.restricted(proba, dists, silent, votes)
    cols = {
        "event_id": ranked["event_id"].to_numpy(), "day": ranked["day"].to_numpy(),
        "t_start": pd.to_datetime(events["t_start"].to_numpy(), utc=True),
        "t_end": pd.to_datetime(events["t_end"].to_numpy(), utc=True),
        "direction": events["direction"].to_numpy().astype(np.int8),
        "speed_mps": events["speed"].to_numpy().astype(np.float64),
        "angle_deg": events["angle"].to_numpy().astype(np.float64),
        "scenario": ranked["scenario"].to_numpy()}
    for t in TASKS:
        names, p = (opened.names, opened.proba) if t == "type" else _top(q[t], classes[t],
                                                                          RANKS)
        cols[t], cols[f"{t}_p"] = names[:, 0], p[:, 0]
        for k in range(1, RANKS):
            cols[f"{t}_{k + 1}"], cols[f"{t}_{k + 1}_p"] = names[:, k], p[:, k]
        pn, pp = _top(np.nan_to_num(proba[t], nan=0.0), classes[t], 1)
        cols[f"phi_{t}"], cols[f"phi_{t}_p"] = pn[:, 0], pp[:, 0]
        cols[f"matching_{t}"] = alone[t].to_numpy()
        cols[f"restricted_{t}"] = restricted[t].to_numpy()
    cols["type_source"] = np.asarray(opened.source)
    cols["bank_type"] = np.asarray(opened.bank_type)
    cols["hred_class"] = ranked["hred_class"].to_numpy()
    cols["n_hred"] = ranked["n_hred"].to_numpy()
    cols["top_hypotheses"] = ranked["top_hypotheses"].map(list).to_numpy()
    cols["top_types"] = ranked["top_hypotheses"].map(
        lambda h: types[np.asarray(h, int)].tolist()).to_numpy()
    cols["top_distances"] = ranked["top_distances"].map(list).to_numpy()
    cols["top_groups"] = ranked["top_distances"].map(lambda d: group_ranks(list(d))) \
        .to_numpy()
    # one frame from whole columns (inserting ~40 string columns one by one costs more
    # than the live path's matching of an event)
    table = pd.DataFrame(cols)
    return table


def _month(day: dt.date) -> str:
    return f"{day.year:04d}-{day.month:02d}"


def write_store(table: pd.DataFrame, doc: dict, out: str) -> int:
    """Write ``identification.json`` and one Parquet file per month (each to a temporary
    name, then renamed); files of months no longer held are removed."""
    fs, root = fsspec.core.url_to_fs(out)
    fs.makedirs(f"{root}/months", exist_ok=True)
    _put(fs, f"{root}/identification.json", json.dumps(doc, indent=1).encode())
    month = table["day"].map(_month)
    wanted = set(month)
    for m in sorted(wanted):
        part = table[(month == m).to_numpy()].reset_index(drop=True)
        sink = pa.BufferOutputStream()
        pq.write_table(pa.Table.from_pandas(part, preserve_index=False), sink)
        _put(fs, f"{root}/months/{m}.parquet", sink.getvalue().to_pybytes())
    for f in fs.ls(f"{root}/months", detail=False):
        name = f.rstrip("/").rsplit("/", 1)[-1]
        if name.endswith(".parquet") and name[:-len(".parquet")] not in wanted:
            fs.rm(f)
    return len(wanted)


def _put(fs, path: str, data: bytes) -> None:
    tmp = f"{path}.tmp"
    with fs.open(tmp, "wb") as f:
        f.write(data)
    fs.mv(tmp, path)


def read_meta(url: str) -> dict:
    """``identification.json`` of a store."""
    with fsspec.open(f"{url.rstrip('/')}/identification.json", "rt") as f:
        return json.load(f)


def _parquet_files(fs, folder: str, pattern: str) -> list[str]:
    return sorted(fs.glob(f"{folder}/{pattern}")) if fs.exists(folder) else []


def _read_files(fs, files: list[str]) -> list[pd.DataFrame]:
    frames = []
    for f in files:
        with fs.open(f, "rb") as fh:
            frames.append(pq.read_table(fh).to_pandas())
    return frames


def read_identification(url: str) -> pd.DataFrame:
    """Every event of an identification store, in event order: the months' rows, and the
    live rows of days no month holds."""
    fs, root = fsspec.core.url_to_fs(url)
    frames = _read_files(fs, _parquet_files(fs, f"{root}/months", "*.parquet"))
    done = {pd.Timestamp(d).date().isoformat() for f in frames for d in f["day"]}
    live = [f for f in _parquet_files(fs, f"{root}/live", "*/*.parquet")
            if f.rstrip("/").rsplit("/", 2)[-2] not in done]
    frames += _read_files(fs, live)
    if not frames:
        return pd.DataFrame(columns=["event_id", "day", *TASKS])
    t = pd.concat(frames, ignore_index=True)
    return t.sort_values("event_id", ignore_index=True)


def read_live(url: str, day: dt.date | None = None) -> pd.DataFrame:
    """The rows the live path appended (of one day, or all), in event order."""
    fs, root = fsspec.core.url_to_fs(url)
    frames = _read_files(fs, _parquet_files(fs, f"{root}/live", (
        f"{day.isoformat()}/*.parquet" if day else "*/*.parquet")))
    if not frames:
        return pd.DataFrame(columns=["event_id", "day", *TASKS])
    return pd.concat(frames, ignore_index=True).sort_values("event_id", ignore_index=True)


def write_provisional(table: pd.DataFrame, url: str) -> list[str]:
    """Write provisional rows (one file per event, replacing an earlier one of the same
    event); returns their paths."""
    fs, root = fsspec.core.url_to_fs(url)
    out = []
    for i in range(len(table)):
        row = table.iloc[i:i + 1].reset_index(drop=True)
        folder = f"{root}/provisional/{row['day'].iloc[0].isoformat()}"
        fs.makedirs(folder, exist_ok=True)
        sink = pa.BufferOutputStream()
        pq.write_table(pa.Table.from_pandas(row, preserve_index=False), sink)
        out.append(f"{folder}/{row['event_id'].iloc[0]}.parquet")
        _put(fs, out[-1], sink.getvalue().to_pybytes())
    return out


def read_provisional(url: str, day: dt.date) -> pd.DataFrame:
    """The live path's provisional rows of a day, in event order."""
    fs, root = fsspec.core.url_to_fs(url)
    frames = _read_files(fs, _parquet_files(fs, f"{root}/provisional/{day.isoformat()}",
                                            "*.parquet"))
    if not frames:
        return pd.DataFrame(columns=["event_id", "day", *TASKS])
    return pd.concat(frames, ignore_index=True).sort_values("event_id", ignore_index=True)


def live_event_ids(url: str, day: dt.date) -> set[str]:
    """The events of a day the live path has written."""
    t = read_live(url, day)
    return set(t["event_id"].astype(str))


def append_live(table: pd.DataFrame, url: str) -> str:
    """Append identification rows of one day (events that became final together) to the
    live part of a store, as one file written whole under a temporary name and renamed;
    returns its path."""
    days = set(table["day"])
    if len(days) != 1:
        raise ValueError(f"live rows of {len(days)} days; one file holds one day's")
    fs, root = fsspec.core.url_to_fs(url)
    day = days.pop()
    folder = f"{root}/live/{day.isoformat()}"
    fs.makedirs(folder, exist_ok=True)
    sink = pa.BufferOutputStream()
    pq.write_table(pa.Table.from_pandas(table.reset_index(drop=True), preserve_index=False),
                   sink)
    path = f"{folder}/{table['event_id'].iloc[0]}.parquet"
    _put(fs, path, sink.getvalue().to_pybytes())
    return path


def text(table: pd.DataFrame, n: int = 5) -> str:
    """A few identifications as lines an operator reads."""
    lines = []
    for r in table.head(n).itertuples(index=False):
        motion = ("unknown motion" if r.direction == 0 else
                  f"{'+x' if r.direction > 0 else '-x'} {r.speed_mps:.1f} m/s"
                  + (f" at {r.angle_deg:+.1f} deg" if np.isfinite(r.angle_deg) else ""))
        then = ", ".join(f"{c} {p:.0%}" for c, p in ((r.type_2, r.type_2_p),
                                                      (r.type_3, r.type_3_p))
                         if c and p >= 0.005)
        lines.append(f"{r.event_id} {pd.Timestamp(r.t_start):%Y-%m-%d %H:%M:%S} {motion}, "
                     f"scenario {r.scenario}: type {r.type} ({r.type_p:.0%}, "
                     f"{SOURCE_WORDS[r.type_source]}"
                     + (f"; then {then}" if then else "") + f"), cat17 {r.cat17} "
                     f"({r.cat17_p:.0%}), ARC {r.arc} ({r.arc_p:.0%}); phi(E) said "
                     f"{r.phi_type}; H_red {r.n_hred:,}")
    return "\n".join(lines)

