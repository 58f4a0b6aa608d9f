"""Import real readings into the archive, validating every row.

Input: CSV (with a header) or Parquet in long format, one reading per row::

    time,sensor_id,x_nT,y_nT,z_nT
    2025-06-02T05:02:39.124070Z,L034,19234.5,1422.1,-44012.9

``time`` is ISO 8601 (a time without zone is UTC) or Unix seconds; ``sensor_id`` one of
the layout's ids; ``x_nT``, ``y_nT``, ``z_nT`` the sensor's own axes in nT. Each row is
checked in this order and the first failure is its reason: truncated row (too few
fields) or extra fields, bad type (not a time, not a number), not finite (NaN, inf), out
of range (beyond +-``range_nT``), unknown sensor, out of order (earlier than a previous
row of the same sensor), duplicate timestamp (same sensor and time as a previous row),
duplicate of an archived reading. Rejected rows go, with their line number, reason,
field and raw text, to ``quarantine/<file>-<batch>.csv`` in the archive; good rows land
exactly (int64 ns, float64 nT) as one batch per UTC day named ``import-<sha of file>``, so
importing a file twice changes nothing and a killed import resumes.
"""

from __future__ import annotations

import csv
import datetime as dt
import hashlib
import io
from collections import Counter
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from pathlib import Path

import fsspec
import numpy as np
import pandas as pd

from cavebank.errors import RefusedInput
from cavebank.readings import archive
from cavebank.scene.field import load_layout

COLUMNS = ("time", "sensor_id", "x_nT", "y_nT", "z_nT")
VALUES = ("x_nT", "y_nT", "z_nT")
RANGE_NT = 400_000.0   # +-400 uT: beyond the range of common 3-axis magnetometers


class ImportRefused(RefusedInput, ValueError):
    """A file that cannot be read as readings at all (wrong header, not CSV/Parquet)."""


@dataclass
class ImportSummary:
    """What an import did."""

    file: str
    rows: int = 0
    imported: int = 0
    already: int = 0
    quarantined: Counter = field(default_factory=Counter)
    days: list[str] = field(default_factory=list)
    quarantine_file: str | None = None

    def text(self) -> str:
        """A human summary."""
        lines = [f"{self.file}: {self.rows:,} rows, {self.imported:,} imported into "
                 f"{len(self.days)} day(s), {sum(self.quarantined.values()):,} quarantined"
                 + (f", {self.already:,} already in the archive" if self.already else "")]
        for reason, n in self.quarantined.most_common():
            lines.append(f"  {n:>8,}  {reason}")
        if self.quarantine_file:
            lines.append(f"quarantine: {self.quarantine_file}")
        return "\n".join(lines)


def _read_raw(path: Path) -> tuple[pd.DataFrame, list[tuple[int, str, str, list[str]]]]:
    """Rows as strings with their line numbers, and the rows rejected while parsing."""
    bad: list[tuple[int, str, str, list[str]]] = []
    if path.suffix.lower() in (".parquet", ".pq"):
        try:
            df = pd.read_parquet(path)
        except Exception as err:  # noqa: BLE001 - any pyarrow failure means unreadable
            raise ImportRefused(f"{path}: not a readable Parquet file ({err})") from None
        missing = [c for c in COLUMNS if c not in df.columns]
        if missing:
            raise ImportRefused(f"{path}: header lacks column(s) {missing}; "
                                f"expected {list(COLUMNS)}, found {list(df.columns)}")
        if pd.api.types.is_datetime64_any_dtype(df["time"]):
            t = df["time"]
            t = t.dt.tz_localize("UTC") if t.dt.tz is None else t.dt.tz_convert("UTC")
            df["time"] = t.map(lambda v: v.isoformat() if pd.notna(v) else "")
        raw = pd.DataFrame({
            c: (df[c].map(repr) if pd.api.types.is_float_dtype(df[c])        # nan stays nan
                else df[c].astype(object).where(df[c].notna(), "").astype(str))
            for c in COLUMNS})
        raw.insert(0, "line", np.arange(1, len(raw) + 1))
        return raw, bad
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ImportRefused(f"{path}: empty file, expected a header {list(COLUMNS)}") from None
        except (csv.Error, UnicodeDecodeError) as err:
            raise ImportRefused(f"{path}: not a CSV file ({err})") from None
        check_header(path, header)
        return csv_rows(reader, header, 0)


def check_header(path: str | Path, header: list[str]) -> None:
    """Refuse a CSV header that lacks or repeats one of :data:`COLUMNS`."""
    missing = [c for c in COLUMNS if c not in header]
    if missing or len(set(header)) != len(header):
        raise ImportRefused(f"{path}: header {header} lacks or repeats column(s); "
                            f"expected {list(COLUMNS)} (missing: {missing})")


def csv_rows(reader, header: list[str], line_offset: int
             ) -> tuple[pd.DataFrame, list[tuple[int, str, str, list[str]]]]:
    """The rows of a CSV reader (after the header) as strings with their line numbers
    (the reader's own plus ``line_offset``: a piece of a file), and the rows rejected
    while parsing (truncated, extra fields)."""
    idx = [header.index(c) for c in COLUMNS]
    bad: list[tuple[int, str, str, list[str]]] = []
    lines, rows = [], []
    for row in reader:
        lineno = reader.line_num + line_offset
        if not row:
            continue
        if len(row) < len(header):
            bad.append((lineno, f"truncated row: {len(row)} of {len(header)} fields",
                        header[len(row)], row))
            continue
        if len(row) > len(header):
            bad.append((lineno, f"extra fields: {len(row)} for {len(header)} columns", "-",
                        row))
            continue
        lines.append(lineno)
        rows.append([row[i].strip() for i in idx])
    raw = pd.DataFrame(rows, columns=list(COLUMNS), dtype=object)
    raw.insert(0, "line", np.array(lines, dtype=np.int64))
    return raw, bad


def _epoch_ns(text: str) -> int | None:
    """Unix seconds as written (e.g. ``1748944800.25``) to exact ns, or None."""
    try:
        value = Decimal(text)
    except InvalidOperation:
        return None
    if not value.is_finite():
        return None
    return int((value * 1_000_000_000).to_integral_value())


def _parse_time(text: pd.Series) -> pd.Series:
    """ns since the epoch (Int64, <NA> where not a time): ISO 8601 or Unix seconds."""
    ns = pd.Series(pd.array([_epoch_ns(x) for x in text], dtype="Int64"), index=text.index)
    iso = ns.isna() & (text != "")
    if iso.any():
        parsed = pd.to_datetime(text[iso], format="ISO8601", utc=True, errors="coerce")
        ok = parsed.notna()
        ns[parsed.index[ok]] = parsed[ok].dt.as_unit("ns").astype("int64").to_numpy()
    return ns


def validate(raw: pd.DataFrame, sensor_ids: list[str], range_nT: float = RANGE_NT,
             prior: np.ndarray | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Split parsed rows into good readings and rejected rows.

    ``prior``: for rows that continue earlier ones (a file read in pieces), each sensor's
    latest time among the earlier rows that passed the field checks (int64 ns, the int64
    minimum where none): the order and duplicate checks then judge the rows as if the
    earlier ones came first.

    Returns
    -------
    good : DataFrame with ``line``, ``time_ns``, ``sensor``, ``x``, ``y``, ``z``
    rejected : DataFrame with ``line``, ``reason``, ``field`` and the raw columns
    """
    reason = pd.Series("", index=raw.index, dtype=object)
    fld = pd.Series("", index=raw.index, dtype=object)

    def reject(mask: pd.Series, why: str, column: str) -> None:
        new = mask & (reason == "")
        reason[new] = why
        fld[new] = column

    t = _parse_time(raw["time"])
    reject(t.isna(), "bad type: not a time", "time")
    values = {}
    for c in VALUES:
        v = pd.to_numeric(raw[c], errors="coerce").astype(float)
        reject(v.isna() & ~raw[c].str.lower().isin(["nan", "-nan", "+nan"]),
               "bad type: not a number", c)
        values[c] = v
    for c in VALUES:
        reject(~np.isfinite(values[c]), "not finite", c)
    for c in VALUES:
        reject(values[c].abs() > range_nT, f"out of range: beyond +-{range_nT:,.0f} nT", c)
    index = {s: i for i, s in enumerate(sensor_ids)}
    sensor = raw["sensor_id"].map(index)
    reject(sensor.isna(), "unknown sensor", "sensor_id")
    ok = reason == ""
    if ok.any():
        s_ok, t_ok = sensor[ok].astype(int), t[ok].astype(np.int64)
        prev_max = t_ok.groupby(s_ok).cummax().groupby(s_ok).shift(1)
        before = pd.Series(prior[s_ok.to_numpy()] if prior is not None else
                           np.iinfo(np.int64).min, index=s_ok.index)
        reject(((t_ok < prev_max) | (t_ok < before)).reindex(raw.index, fill_value=False),
               "out of order: earlier than a previous reading of this sensor", "time")
        ok = reason == ""
        pairs = pd.DataFrame({"s": sensor[ok], "t": t[ok]})
        repeated = pairs.duplicated(keep="first") | (pairs["t"].astype(np.int64) ==
                                                     before.reindex(pairs.index))
        reject(repeated.reindex(raw.index, fill_value=False),
               "duplicate timestamp: same sensor and time as a previous row", "time")
    ok = reason == ""
    good = pd.DataFrame({"line": raw["line"][ok], "time_ns": t[ok].astype(np.int64),
                         "sensor": sensor[ok].astype(np.int16),
                         **{c[0]: values[c][ok] for c in VALUES}})
    rejected = raw[~ok].copy()
    rejected.insert(1, "reason", reason[~ok])
    rejected.insert(2, "field", fld[~ok])
    return good, rejected


def import_readings(path: str | Path, url: str, layout: str = "paper",
                    range_nT: float = RANGE_NT) -> ImportSummary:
    """Validate a file of readings and add its good rows to the archive.

    Raises
    ------
    ImportRefused
        If the file cannot be read as readings at all; nothing is written then.
    """
    path = Path(path)
    lay = load_layout(layout)
    archive.create_archive(url, lay)
    ids = archive.sensor_ids(url)
    batch = "import-" + hashlib.sha256(path.read_bytes()).hexdigest()[:12]
    raw, parse_bad = _read_raw(path)
    good, rejected = validate(raw, ids, range_nT)
    summary = ImportSummary(str(path), rows=len(raw) + len(parse_bad))
    days = pd.to_datetime(good["time_ns"], unit="ns").dt.date
    dup_frames = []
    for day, rows in good.groupby(days, sort=True):
        day = dt.date.fromisoformat(str(day))
        if archive.batch_complete(url, day, batch):
            summary.already += len(rows)
            continue
        t_arch, s_arch, _ = archive.read_day(url, day)
        known = pd.MultiIndex.from_arrays([s_arch.astype(np.int64), t_arch])
        clash = pd.MultiIndex.from_arrays([rows["sensor"].astype(np.int64),
                                           rows["time_ns"]]).isin(known)
        if clash.any():
            d = raw.loc[rows.index[clash]].copy()
            d.insert(1, "reason", "duplicate of an archived reading")
            d.insert(2, "field", "time")
            dup_frames.append(d)
            rows = rows[~clash]
        rows = rows.sort_values(["time_ns", "sensor"], kind="stable")
        archive.write_batch(url, day, batch, rows["time_ns"].to_numpy(),
                            rows["sensor"].to_numpy(),
                            rows[["x", "y", "z"]].to_numpy(dtype=np.float64),
                            {"source": f"import {path.name}", "layout": lay.name})
        summary.imported += len(rows)
        summary.days.append(day.isoformat())
    parse_frame = pd.DataFrame(
        [{"line": ln, "reason": why, "field": f,
          **{c: (r[i] if i < len(r) else "") for i, c in enumerate(COLUMNS)}}
         for ln, why, f, r in parse_bad])
    quarantine = pd.concat([x for x in (parse_frame, rejected, *dup_frames) if len(x)],
                           ignore_index=True) if (parse_bad or len(rejected) or dup_frames) \
        else None
    if quarantine is not None:
        quarantine = quarantine.sort_values("line", kind="stable")
        summary.quarantined = Counter(r.split(":")[0] for r in quarantine["reason"])
        fs, root = fsspec.core.url_to_fs(url)
        fs.makedirs(f"{root}/quarantine", exist_ok=True)
        target = f"{root}/quarantine/{path.stem}-{batch}.csv"
        buf = io.StringIO()
        quarantine.to_csv(buf, index=False)
        with fs.open(target, "w") as fh:
            fh.write(buf.getvalue())
        summary.quarantine_file = target
    return summary
