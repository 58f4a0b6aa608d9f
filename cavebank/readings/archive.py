"""The archive: sparse, irregular magnetometer readings by day, and the movement log.

Layout under an archive URL (a local folder or any fsspec URL)::

    readings.zarr/                      Zarr v3 group; attrs: format, layout, sensor ids
      days/YYYY-MM-DD/BATCH/            one group per batch of readings of one UTC day
        time    (reading) int64   ns since the Unix epoch, UTC, as the sensor stamped it
        sensor  (reading) int16   index into the layout's sensor ids
        x, y, z (reading) float64 nT, the sensor's own axes
    movements/date=YYYY-MM-DD/BATCH.parquet   the movement log (ground truth) of a batch
    quarantine/                         rejected rows of imports, with their reasons

A batch is written by one task only (generation writes batch ``world``; each import a
batch named by the hash of its file) and gets ``complete = true`` last, so a killed job
redoes exactly the incomplete batches. Batches are never rewritten once complete: the
archive only grows (new days, new batches). A day's readings are the union of its
complete batches, sorted by time then sensor.
"""

from __future__ import annotations

import datetime as dt
import hashlib
from pathlib import PurePosixPath

import fsspec
import numcodecs  # noqa: F401  (registers codecs used by zarr)
import numpy as np
import pandas as pd
import xarray as xr
import zarr

from cavebank import integrity, stores
from cavebank.errors import RefusedInput
from cavebank.scene.field import Layout

FORMAT = "cavebank-archive/1"
CHUNK = 1 << 20                      # readings per storage chunk
MOVEMENT_COLUMNS = ["movement_id", "t_enter", "t_exit", "object", "kind", "towed_by", "arc",
                    "cat17", "direction", "speed", "angle", "offset", "stopped"]
#: the movement log's ``object`` of an aircraft whose type is not known (ICAO Doc 8643's
#: designator for it)
UNKNOWN_TYPE = "ZZZZ"


class ArchiveMismatch(RefusedInput, RuntimeError):
    """An archive made for another sensor layout, or a batch of another origin."""


def _join(url: str, *parts: str) -> str:
    return "/".join([url.rstrip("/"), *parts])


def _readings(url: str, mode: str) -> zarr.Group:
    return stores.open_group(_join(url, "readings.zarr"), mode)


def create_archive(url: str, layout: Layout) -> None:
    """Create an empty archive for a layout, or check that an existing one matches it."""
    ids = [str(s) for s in layout.sensor_id]
    try:
        root = _readings(url, "r")
    except (FileNotFoundError, zarr.errors.GroupNotFoundError):
        root = None
    if root is not None:
        if root.attrs.get("sensor_ids") != ids:
            raise ArchiveMismatch(f"{url} is an archive of layout {root.attrs.get('layout')!r} "
                                  f"with other sensors than {layout.name!r}")
        return
    root = _readings(url, "w")
    root.require_group("days")
    root.attrs.update({"format": FORMAT, "layout": layout.name, "sensor_ids": ids,
                       "units": {"time": "ns since 1970-01-01 UTC", "x": "nT", "y": "nT",
                                 "z": "nT"}})


def exists(url: str) -> bool:
    """Whether an archive is at ``url``."""
    fs, root = fsspec.core.url_to_fs(url)
    return fs.exists(f"{root}/readings.zarr")


def delete(url: str) -> None:
    """Remove an archive with everything in it."""
    fs, root = fsspec.core.url_to_fs(url)
    fs.rm(root, recursive=True)


def layout_name(url: str) -> str:
    """The name of the sensor layout an archive was made for."""
    return str(_readings(url, "r").attrs["layout"])


def sensor_ids(url: str) -> list[str]:
    """The sensor ids of an archive, in index order."""
    return list(_readings(url, "r").attrs["sensor_ids"])


def batch_complete(url: str, day: dt.date, batch: str) -> bool:
    """Whether a batch of a day is completely written."""
    try:
        g = _readings(url, "r")[f"days/{day.isoformat()}/{batch}"]
    except KeyError:
        return False
    return bool(g.attrs.get("complete", False))


def batch_attrs(url: str, day: dt.date, batch: str) -> dict:
    """The attributes (provenance) of a batch."""
    return dict(_readings(url, "r")[f"days/{day.isoformat()}/{batch}"].attrs)


def write_batch(url: str, day: dt.date, batch: str, time_ns: np.ndarray, sensor: np.ndarray,
                xyz: np.ndarray, attrs: dict, movements: pd.DataFrame | None = None) -> None:
    """Write one batch of one day (replacing an incomplete one), marking it complete last.

    Parameters
    ----------
    url : str
    day : datetime.date
        The UTC day every ``time_ns`` falls in.
    batch : str
        Batch name, unique within the day.
    time_ns, sensor, xyz :
        Readings: int64 ns, int16 sensor index, (N, 3) float64 nT; sorted by time.
    attrs : dict
        Provenance (source, fingerprint), stored on the batch.
    movements : pandas.DataFrame, optional
        The movement log rows of this batch.
    """
    if batch_complete(url, day, batch):
        raise ArchiveMismatch(f"{url}: batch {batch} of {day} is complete and never rewritten")
    lo = np.datetime64(day.isoformat(), "ns").astype(np.int64)
    if time_ns.size and (time_ns.min() < lo or time_ns.max() >= lo + 86400 * 10**9):
        raise ValueError(f"batch {batch}: readings outside {day}")
    root = _readings(url, "r+")
    days = root.require_group("days")
    day_group = days.require_group(day.isoformat())
    if batch in day_group:
        del day_group[batch]
    g = day_group.create_group(batch)
    n = int(time_ns.size)
    for name, values in (("time", time_ns.astype(np.int64)), ("sensor", sensor.astype(np.int16)),
                         ("x", xyz[:, 0]), ("y", xyz[:, 1]), ("z", xyz[:, 2])):
        a = g.create_array(name, shape=(n,), chunks=(max(min(n, CHUNK), 1),), dtype=values.dtype,
                           compressors=integrity.COMPRESSORS, dimension_names=["reading"])
        if n:
            a[:] = values
    if movements is not None:
        fs, root_path = fsspec.core.url_to_fs(url)
        folder = str(PurePosixPath(root_path) / "movements" / f"date={day.isoformat()}")
        fs.makedirs(folder, exist_ok=True)
        with fs.open(f"{folder}/{batch}.parquet", "wb") as fh:
            movements[MOVEMENT_COLUMNS].to_parquet(fh, index=False)
    stores.finish(_join(url, "readings.zarr", "days", day.isoformat(), batch),
                  {**attrs, "n": n, "complete": True})


def days(url: str) -> list[dt.date]:
    """Days that hold at least one complete batch, in order."""
    root = _readings(url, "r")["days"]
    out = []
    for name, group in root.groups():
        if any(b.attrs.get("complete", False) for _, b in group.groups()):
            out.append(dt.date.fromisoformat(name))
    return sorted(out)


def read_day(url: str, day: dt.date) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All complete readings of a day: (time_ns, sensor, xyz), sorted by time then sensor."""
    root = _readings(url, "r")
    key = f"days/{day.isoformat()}"
    parts = []
    if key in root:
        for _, b in sorted(root[key].groups()):
            if b.attrs.get("complete", False):
                col = {k: integrity.read(b[k], store=url) for k in ("time", "sensor", "x",
                                                                         "y", "z")}
                parts.append((col["time"], col["sensor"],
                              np.column_stack([col["x"], col["y"], col["z"]])))
    if not parts:
        return np.zeros(0, np.int64), np.zeros(0, np.int16), np.zeros((0, 3))
    t = np.concatenate([p[0] for p in parts])
    s = np.concatenate([p[1] for p in parts])
    xyz = np.concatenate([p[2] for p in parts])
    o = np.lexsort((s, t))
    return t[o], s[o], xyz[o]


def open_day(url: str, day: dt.date) -> xr.Dataset:
    """An xarray view of one day: dimension ``reading``; ``time`` (datetime64[ns], UTC),
    ``sensor`` (id) and ``sensor_index`` coordinates; ``x``, ``y``, ``z`` in nT."""
    t, s, xyz = read_day(url, day)
    ids = np.array(sensor_ids(url))
    return xr.Dataset(
        {axis: ("reading", xyz[:, i], {"units": "nT"}) for i, axis in enumerate("xyz")},
        coords={"time": ("reading", t.astype("datetime64[ns]")),
                "sensor": ("reading", ids[s] if s.size else np.zeros(0, ids.dtype)),
                "sensor_index": ("reading", s)},
        attrs={"day": day.isoformat(), "archive": url})


def read_movements(url: str) -> pd.DataFrame:
    """The whole movement log (all complete batches), sorted by entry time."""
    fs, root_path = fsspec.core.url_to_fs(url)
    base = PurePosixPath(root_path) / "movements"
    frames = []
    for d in days(url):
        folder = base / f"date={d.isoformat()}"
        for f in sorted(fs.glob(f"{folder}/*.parquet")):
            if batch_complete(url, d, PurePosixPath(f).stem):
                with fs.open(f, "rb") as fh:
                    frames.append(pd.read_parquet(fh))
    if not frames:
        return pd.DataFrame(columns=MOVEMENT_COLUMNS)
    return pd.concat(frames, ignore_index=True).sort_values("t_enter", ignore_index=True)


def movements_digest(url: str) -> str:
    """The SHA-256 of the movement log's content (:func:`read_movements`, every value as
    text): the same for an archive copied or moved elsewhere, so it says whose recordings
    a store was made from where paths do not."""
    log = read_movements(url)
    data = pd.util.hash_pandas_object(log.astype(str), index=False).to_numpy().tobytes()
    return hashlib.sha256(data).hexdigest()
