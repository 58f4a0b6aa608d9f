"""The events store: per day, every detected event with B(E), motion and features.

Zarr v3, one group per UTC day, written by one task and marked ``complete`` last::

    events.zarr/                 attrs: format, layout, sensor_ids, feature_names,
                                 fingerprint (inverse version + settings), settings
      days/YYYY-MM-DD/
        event_id   (event) string   YYYYMMDD-NNNN
        t_start, t_end (event) int64   ns since the epoch, first and last activated sample
        n_rows     (event) int32    rows of B(E) (dt apart)
        row_offset (event) int64    first row of the event in ``bits``
        bits       (row, byte) uint8  B(E) rows, bit-packed like the bank's
        deviation  (row, sensor) uint8  the held deviation of each activated cell of
                                     B(E), coded (cavebank.codes; 0 where not activated)
        direction  (event) int8     +1 / -1, 0 unknown
        speed      (event) float32  m/s, NaN unknown
        angle      (event) float32  degrees, NaN unknown
        n_points   (event) int32    activated samples
        features   (event, feature) float32  see cavebank.inverse.events.features
        n_tokens, token_offset (event)   the event's rows in ``tokens``
        tokens     (token, token_feature) float32  the event as a sequence of activated
                                         samples (cavebank.inverse.events.tokens)
      index.parquet              the event rows of every complete day, and the days it
                                 covers (kept by :func:`read_events`)
"""

from __future__ import annotations

import datetime as dt
import json
import os

import fsspec
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import zarr

from cavebank import codes, integrity, stores, versioning
from cavebank.bits import pack, unpack
from cavebank.errors import RefusedInput

FORMAT = "cavebank-events/1"


class EventStoreMismatch(RefusedInput, RuntimeError):
    """An events store made with other settings, code or sensor layout."""


REBUILD = "cavebank inverse run --archive ARCHIVE --events URL --overwrite"


def _root(url: str, mode: str) -> zarr.Group:
    return stores.open_group(url, mode)


def exists(url: str) -> bool:
    """Whether an events store is at ``url``."""
    fs, root = fsspec.core.url_to_fs(url)
    return fs.exists(f"{root}/zarr.json")


def fingerprint_of(url: str) -> str | None:
    """The fingerprint an events store was made with."""
    return _root(url, "r").attrs.get("fingerprint")


def delete(url: str) -> None:
    """Remove an events store."""
    fs, root = fsspec.core.url_to_fs(url)
    fs.rm(root, recursive=True)


def create_store(url: str, sensor_ids: list[str], layout: str, feature_names: list[str],
                 fingerprint: str, settings: dict, token_features: list[str]) -> None:
    """Create an empty events store, or check that an existing one was made alike."""
    try:
        root = _root(url, "r")
    except (FileNotFoundError, zarr.errors.GroupNotFoundError):
        root = None
    if root is not None:
        versioning.check_scheme(root.attrs, url, REBUILD)
        if root.attrs.get("fingerprint") != fingerprint:
            raise EventStoreMismatch(
                f"{url} was made with other inverse settings or version "
                f"({root.attrs.get('fingerprint', '')[:12]} vs {fingerprint[:12]}); "
                f"write the events of these settings to a new store")
        return
    root = _root(url, "w")
    root.require_group("days")
    root.attrs.update({"format": FORMAT, "layout": layout, "sensor_ids": list(sensor_ids),
                       "feature_names": feature_names, "token_features": token_features,
                       "fingerprint": fingerprint,
                       "fingerprint_scheme": versioning.SCHEME, "settings": settings})


def day_complete(url: str, day: dt.date) -> bool:
    """Whether a day's events are completely written."""
    try:
        return bool(_root(url, "r")[f"days/{day.isoformat()}"].attrs.get("complete", False))
    except KeyError:
        return False


def write_day(url: str, day: dt.date, t_start: np.ndarray, t_end: np.ndarray,
              matrices: list[np.ndarray], direction: np.ndarray, speed: np.ndarray,
              angle: np.ndarray, n_points: np.ndarray, features: np.ndarray,
              tokens: list[np.ndarray], deviations: list[np.ndarray]) -> None:
    """Write the events of one day (replacing an incomplete group), complete last;
    ``deviations`` are the held deviations (nT) of each event's B(E) cells."""
    root = _root(url, "r+")
    days = root.require_group("days")
    name = day.isoformat()
    if name in days:
        if days[name].attrs.get("complete", False):
            raise EventStoreMismatch(f"{url}: events of {day} are complete, never rewritten")
        del days[name]
    g = days.create_group(name)
    n = len(matrices)
    n_sensors = len(root.attrs["sensor_ids"])
    n_bytes = 8 * -(-n_sensors // 64)
    n_rows = np.array([m.shape[0] for m in matrices], dtype=np.int32)
    offset = np.concatenate([[0], np.cumsum(n_rows)[:-1]]).astype(np.int64) if n else \
        np.zeros(0, np.int64)
    bits = np.concatenate([pack(m, n_bytes) for m in matrices]) if n else \
        np.zeros((0, n_bytes), np.uint8)
    ids = np.array([f"{day.strftime('%Y%m%d')}-{i:04d}" for i in range(n)],
                   dtype=np.dtypes.StringDType())

    def put(key: str, values: np.ndarray, dims: list[str]) -> None:
        chunks = tuple(max(s, 1) for s in values.shape)
        a = g.create_array(key, shape=values.shape, chunks=chunks, dtype=values.dtype,
                           dimension_names=dims, compressors=integrity.COMPRESSORS)
        if values.size:
            a[...] = values

    put("event_id", ids, ["event"])
    put("t_start", np.asarray(t_start, np.int64), ["event"])
    put("t_end", np.asarray(t_end, np.int64), ["event"])
    put("n_rows", n_rows, ["event"])
    put("row_offset", offset, ["event"])
    put("bits", bits, ["row", "byte"])
    put("deviation", np.concatenate([codes.encode(d, m) for d, m in
                                     zip(deviations, matrices, strict=True)]) if n else
        np.zeros((0, n_sensors), np.uint8), ["row", "sensor"])
    put("direction", np.asarray(direction, np.int8), ["event"])
    put("speed", np.asarray(speed, np.float32), ["event"])
    put("angle", np.asarray(angle, np.float32), ["event"])
    put("n_points", np.asarray(n_points, np.int32), ["event"])
    put("features", np.asarray(features, np.float32).reshape(n, -1), ["event", "feature"])
    n_tok = np.array([len(x) for x in tokens], dtype=np.int32)
    put("n_tokens", n_tok, ["event"])
    put("token_offset", np.concatenate([[0], np.cumsum(n_tok)[:-1]]).astype(np.int64)
        if n else np.zeros(0, np.int64), ["event"])
    width = len(root.attrs["token_features"])
    put("tokens", np.concatenate(tokens).astype(np.float32) if n else
        np.zeros((0, width), np.float32), ["token", "token_feature"])
    stores.finish(_day_url(url, name), {"n": n, "complete": True})


def _day_url(url: str, day: str) -> str:
    """The URL of a day's group (``xarray.open_zarr`` opens it as it is)."""
    return f"{url.rstrip('/')}/days/{day}"


INDEX = "index.parquet"


def days(url: str) -> list[dt.date]:
    """Days with complete events, in order."""
    root = _root(url, "r")["days"]
    return sorted(dt.date.fromisoformat(k) for k, g in root.groups()
                  if g.attrs.get("complete", False))


_COLUMNS = ("event_id", "t_start", "t_end", "n_rows", "direction", "speed", "angle",
            "n_points")


def _scan(root: zarr.Group, day_list: list[dt.date]) -> pd.DataFrame:
    """The event rows of ``day_list`` read from their day groups."""
    frames = []
    for d in day_list:
        g = root[f"days/{d.isoformat()}"]
        if g.attrs["n"]:
            cols = {c: integrity.read(g[c]) for c in _COLUMNS}
            cols["event_id"] = np.array(cols["event_id"].tolist(), dtype=str)
            frames.append(pd.DataFrame({"day": d, **cols}))
    if not frames:
        return pd.DataFrame(columns=["day", *_COLUMNS])
    return pd.concat(frames, ignore_index=True)


def _read_index(url: str) -> tuple[pd.DataFrame | None, set[dt.date]]:
    fs, root = fsspec.core.url_to_fs(url)
    path = f"{root}/{INDEX}"
    if not fs.exists(path):
        return None, set()
    with fs.open(path, "rb") as f:
        t = pq.read_table(f)
    covered = {dt.date.fromisoformat(d) for d in json.loads(t.schema.metadata[b"days"])}
    return t.to_pandas(), covered


def _write_index(url: str, table: pd.DataFrame, covered: list[dt.date]) -> None:
    fs, root = fsspec.core.url_to_fs(url)
    t = pa.Table.from_pandas(table, preserve_index=False)
    t = t.replace_schema_metadata({**(t.schema.metadata or {}), b"days": json.dumps(
        [d.isoformat() for d in covered]).encode()})
    tmp = f"{root}/.{INDEX}.{os.getpid()}.tmp"
    with fs.open(tmp, "wb") as f:
        pq.write_table(t, f)
    fs.mv(tmp, f"{root}/{INDEX}")


def read_events(url: str) -> pd.DataFrame:
    """All complete events: one row each with ``day`` and the per-event arrays.

    The rows of complete days never change (a day is written whole, once), so they are
    kept in the store's index (``index.parquet``, with the days it covers) and only days
    completed since are read from their groups, then added to it.

    Raises
    ------
    cavebank.versioning.OutdatedStore
        If the store was written by an older fingerprint scheme.
    """
    root = _root(url, "r")
    versioning.check_scheme(root.attrs, url, REBUILD)
    complete = days(url)
    indexed, covered = _read_index(url)
    missing = [d for d in complete if d not in covered]
    if indexed is None or missing:
        fresh = _scan(root, missing)
        parts = [t for t in (indexed, fresh) if t is not None and len(t)]
        table = pd.concat(parts, ignore_index=True) if parts else fresh
        table = table.sort_values("event_id", kind="stable").reset_index(drop=True)
        _write_index(url, table, sorted(covered | set(missing)))
        indexed = table
    keep = set(complete)
    return indexed[indexed["day"].isin(keep)].reset_index(drop=True)


def read_features(url: str) -> tuple[np.ndarray, list[str]]:
    """The feature matrix of all complete events (rows as in :func:`read_events`)."""
    root = _root(url, "r")
    names = list(root.attrs["feature_names"])
    parts = [integrity.read(root[f"days/{d.isoformat()}"]["features"], store=url)
             for d in days(url)
             if root[f"days/{d.isoformat()}"].attrs["n"]]
    return (np.concatenate(parts) if parts else np.zeros((0, len(names)), np.float32)), names


def read_tokens(url: str) -> list[np.ndarray]:
    """The token sequence of every complete event (order of :func:`read_events`)."""
    root = _root(url, "r")
    out: list[np.ndarray] = []
    for d in days(url):
        g = root[f"days/{d.isoformat()}"]
        if g.attrs["n"]:
            tok, off, n = (integrity.read(g[k], store=url) for k in ("tokens", "token_offset",
                                                                     "n_tokens"))
            out.extend(tok[o:o + k] for o, k in zip(off, n, strict=True))
    return out


def read_activation(url: str, event_id: str) -> np.ndarray:
    """B(E) of one event as a bool (n_rows, n_sensors) matrix."""
    root = _root(url, "r")
    day = dt.datetime.strptime(event_id.split("-")[0], "%Y%m%d").date()
    g = root[f"days/{day.isoformat()}"]
    i = int(event_id.split("-")[1])
    lo, n = int(integrity.read(g["row_offset"], i, url)), int(integrity.read(g["n_rows"], i, url))
    return unpack(integrity.read(g["bits"], slice(lo, lo + n), url), len(root.attrs["sensor_ids"]))


def write_classification(url: str, event_days: np.ndarray, results: dict, model: str) -> None:
    """Write per-event predictions into each day's group, as ``class_<task>`` (string,
    ``unclassified`` below the threshold) and ``confidence_<task>`` (float32), and, where
    given, ``proba_<task>`` (event, class) float32 with the class names in its attribute
    ``classes``; one day group at a time (a day's arrays are its own chunks).

    Parameters
    ----------
    event_days : the ``day`` of every event, in :func:`read_events` order
    results : task -> (classes, confidences) or (classes, confidences, (names, proba)),
        arrays in the same order
    model : name of the model, stored as the group attribute ``classified_by``

    Each day is finished again (:func:`cavebank.stores.finish`), its consolidated
    metadata holding the new arrays.
    """
    for d in days(url):
        g = stores.open_group(_day_url(url, d.isoformat()), "r+")
        mine = np.flatnonzero(event_days == d)
        for task, result in results.items():
            cls, conf = result[0], result[1]
            arrays = [(f"class_{task}", np.array(cls[mine].tolist(),
                                                 dtype=np.dtypes.StringDType()), {}),
                      (f"confidence_{task}", conf[mine].astype(np.float32), {})]
            if len(result) > 2:
                names, proba = result[2]
                arrays.append((f"proba_{task}", proba[mine].astype(np.float32),
                               {"classes": [str(c) for c in names]}))
            elif f"proba_{task}" in g:
                del g[f"proba_{task}"]
            for key, values, attrs in arrays:
                if key in g:
                    del g[key]
                dims = ["event", f"class_{task}"][:values.ndim]
                a = g.create_array(key, shape=values.shape,
                                   chunks=tuple(max(s, 1) for s in values.shape),
                                   dtype=values.dtype, dimension_names=dims, attributes=attrs,
                                   compressors=integrity.COMPRESSORS)
                if len(mine):
                    a[...] = values
        stores.finish(_day_url(url, d.isoformat()), {"classified_by": model})


def read_classification(url: str, tasks: tuple[str, ...]) -> pd.DataFrame:
    """The written-back class and confidence of every complete event (order of
    :func:`read_events`): columns ``class_<task>`` (empty string where a day has none)
    and ``confidence_<task>`` (NaN there)."""
    root = _root(url, "r")
    frames = []
    for d in days(url):
        g = root[f"days/{d.isoformat()}"]
        n = g.attrs["n"]
        if not n:
            continue
        cols = {}
        for task in tasks:
            c, p = f"class_{task}", f"confidence_{task}"
            cols[c] = np.array(g[c][:].tolist(), dtype=str) if c in g else np.full(n, "")
            cols[p] = g[p][:].astype(np.float64) if p in g else np.full(n, np.nan)
        frames.append(pd.DataFrame(cols))
    if not frames:
        return pd.DataFrame({f"{k}_{t}": [] for t in tasks for k in ("class", "confidence")})
    return pd.concat(frames, ignore_index=True)


def read_probabilities(url: str, task: str) -> tuple[list[str], np.ndarray]:
    """Class names and the (event, class) probabilities of one task over every complete
    event (order of :func:`read_events`); a day without them gives NaN rows."""
    root = _root(url, "r")
    groups = [root[f"days/{d.isoformat()}"] for d in days(url)]
    groups = [g for g in groups if g.attrs["n"]]
    names: list[str] | None = None
    for g in groups:
        if f"proba_{task}" in g:
            names = list(g[f"proba_{task}"].attrs["classes"])
            break
    if names is None:
        return [], np.zeros((sum(g.attrs["n"] for g in groups), 0), np.float32)
    parts = []
    for g in groups:
        a = g[f"proba_{task}"] if f"proba_{task}" in g else None
        if a is None or list(a.attrs["classes"]) != names:
            parts.append(np.full((g.attrs["n"], len(names)), np.nan, np.float32))
        else:
            parts.append(integrity.read(a))
    return names, np.concatenate(parts)


def read_day_deviations(url: str, day: dt.date) -> tuple[list[str], list[np.ndarray]]:
    """Event ids and the coded held deviations (uint8 n_rows x n_sensors,
    :mod:`cavebank.codes`) of every event of one day, rows and cells as B(E)'s."""
    root = _root(url, "r")
    g = root[f"days/{day.isoformat()}"]
    if not g.attrs["n"]:
        return [], []
    dev, off, n, ids = (integrity.read(g[k], store=url) for k in ("deviation", "row_offset",
                                                                   "n_rows", "event_id"))
    return [str(x) for x in ids.tolist()], [dev[o:o + k] for o, k in zip(off, n, strict=True)]


def read_day_activations(url: str, day: dt.date) -> tuple[list[str], list[np.ndarray]]:
    """Event ids and B(E) (bool n_rows x n_sensors) of every event of one day."""
    root = _root(url, "r")
    g = root[f"days/{day.isoformat()}"]
    if not g.attrs["n"]:
        return [], []
    n_sensors = len(root.attrs["sensor_ids"])
    bits, off, n, ids = (integrity.read(g[k], store=url) for k in ("bits", "row_offset",
                                                                    "n_rows", "event_id"))
    ids = [str(x) for x in ids.tolist()]
    return ids, [unpack(bits[o:o + k], n_sensors) for o, k in zip(off, n, strict=True)]
