"""The inbox as a live source: readings files in the import format
(:mod:`cavebank.readings.ingest`), read as a sensor gateway writes them.

A CSV file is read from where the last poll stopped up to its last complete line (a line
being written is left for the next poll); a Parquet file is read whole once it is there
(a gateway renames it into the inbox when written). Files are taken in name order. Each
piece is validated as the import validates the whole file (the same checks, in the same
order, the order and duplicate checks carried across pieces and files), and its rejected
rows, with line, reason, field and raw text, are appended to
``QUARANTINE/<file stem>.csv``. The nightly import of the same files keeps its own
quarantine in the archive; a reading repeated across two files is named a duplicate
timestamp here and a duplicate of an archived reading there.
"""

from __future__ import annotations

import csv
import io
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from cavebank.readings.ingest import (
    COLUMNS,
    RANGE_NT,
    ImportRefused,
    _read_raw,
    check_header,
    csv_rows,
    validate,
)

SUFFIXES = (".csv", ".parquet", ".pq")
QUARANTINE_COLUMNS = ["line", "reason", "field", *COLUMNS]


@dataclass
class Cursor:
    """How far a file has been read: ``offset`` bytes, ``line`` lines (the header
    included), its ``header``; ``first_day``, ``last_day`` the days of its good readings
    (ISO dates, '' none yet)."""

    offset: int = 0
    line: int = 0
    header: list[str] | None = None
    first_day: str = ""
    last_day: str = ""


@dataclass
class Piece:
    """What one poll read of one file: the good readings (``time_ns``, ``sensor``, ``x``,
    ``y``, ``z``, ``line``) and the rejected rows (:data:`QUARANTINE_COLUMNS`)."""

    file: str
    good: pd.DataFrame
    rejected: pd.DataFrame


class Inbox:
    """New readings of a folder, validated (see the module).

    Parameters
    ----------
    folder : the inbox
    sensor_ids : the layout's sensor ids, in index order
    quarantine : folder of the rejected rows
    cursors : where each file was left (a restart), by file name
    """

    def __init__(self, folder: str | Path, sensor_ids: list[str], quarantine: str | Path,
                 cursors: dict[str, Cursor] | None = None, range_nT: float = RANGE_NT
                 ) -> None:
        self.folder = Path(folder)
        self.sensor_ids = list(sensor_ids)
        self.quarantine = Path(quarantine)
        self.cursors = dict(cursors or {})
        self.range_nT = range_nT
        self.prior = np.full(len(self.sensor_ids), np.iinfo(np.int64).min, dtype=np.int64)
        self.rejected = 0

    def files(self) -> list[Path]:
        """The inbox's readings files, in name order."""
        return sorted(p for p in self.folder.iterdir()
                      if p.is_file() and p.suffix.lower() in SUFFIXES)

    def poll(self) -> list[Piece]:
        """Every file's new complete lines, validated; the rejected rows quarantined."""
        out = []
        for path in self.files():
            cursor = self.cursors.setdefault(path.name, Cursor())
            raw_bad = self._read(path, cursor)
            if raw_bad is None:
                continue
            raw, parse_bad = raw_bad
            good, rejected = validate(raw, self.sensor_ids, self.range_nT, self.prior)
            if len(good):
                latest = good.groupby("sensor")["time_ns"].max()
                idx = latest.index.to_numpy().astype(int)
                self.prior[idx] = np.maximum(self.prior[idx], latest.to_numpy())
                days = pd.to_datetime(good["time_ns"], unit="ns").dt.date
                first, last = min(days).isoformat(), max(days).isoformat()
                cursor.first_day = min(cursor.first_day or first, first)
                cursor.last_day = max(cursor.last_day, last)
            parsed = pd.DataFrame(
                [{"line": ln, "reason": why, "field": f,
                  **{c: (r[i] if i < len(r) else "") for i, c in enumerate(COLUMNS)}}
                 for ln, why, f, r in parse_bad], columns=QUARANTINE_COLUMNS)
            rejected = pd.concat([x for x in (parsed, rejected[QUARANTINE_COLUMNS])
                                  if len(x)], ignore_index=True) \
                if len(parsed) or len(rejected) else parsed
            rejected = rejected.sort_values("line", kind="stable", ignore_index=True)
            self.keep(path.name, rejected)
            out.append(Piece(path.name, good.reset_index(drop=True), rejected))
        return out

    def _read(self, path: Path, cursor: Cursor):
        size = path.stat().st_size
        if size <= cursor.offset:
            return None
        if path.suffix.lower() != ".csv":
            cursor.offset = size
            return _read_raw(path)
        with open(path, "rb") as fh:
            fh.seek(cursor.offset)
            data = fh.read(size - cursor.offset)
        end = data.rfind(b"\n")
        if end < 0:
            return None
        try:
            text = data[:end + 1].decode("utf-8")
        except UnicodeDecodeError as err:
            raise ImportRefused(f"{path}: not a CSV file ({err})") from None
        reader = csv.reader(io.StringIO(text, newline=""))
        if cursor.header is None:
            header = [h.strip() for h in next(reader)]
            check_header(path, header)
            cursor.header = header
        rows = csv_rows(reader, cursor.header, cursor.line)
        cursor.offset += end + 1
        cursor.line += text.count("\n")
        return rows

    def keep(self, file: str, rejected: pd.DataFrame) -> None:
        """Append rejected rows to the file's quarantine (its header once)."""
        if not len(rejected):
            return
        self.rejected += len(rejected)
        self.quarantine.mkdir(parents=True, exist_ok=True)
        target = self.quarantine / f"{Path(file).stem}.csv"
        new = not target.exists()
        with open(target, "a", newline="", encoding="utf-8") as fh:
            rejected[QUARANTINE_COLUMNS].to_csv(fh, index=False, header=new)

    def state(self) -> dict:
        """The cursors, JSON-ready."""
        return {name: asdict(c) for name, c in self.cursors.items()}
