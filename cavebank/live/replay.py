"""A recorded day written into an inbox as a sensor gateway writes it: the import
format's lines, appended in time order at a chosen speed against real time.

Used to check the live path against the batch path (the same day through both) and to
measure its latency (``benchmarks/bench_live.py``).
"""

from __future__ import annotations

import datetime as dt
import time
from pathlib import Path

import numpy as np

from cavebank.readings import archive
from cavebank.readings.ingest import COLUMNS


def day_readings(archive_url: str, day: dt.date, close: bool = True
                 ) -> tuple[np.ndarray, list[str]]:
    """A day of an archive as import-format lines (Unix seconds to the ns, the values
    exactly), in the archive's order; with ``close``, one heartbeat of the next day's first
    second after them (the gateway's next report, which ends the day for the live path).

    Returns
    -------
    time_ns : int64 time of each line
    lines : the lines, without the header
    """
    t, s, xyz = archive.read_day(archive_url, day)
    ids = np.array(archive.sensor_ids(archive_url))
    if close and t.size:
        nxt = np.datetime64((day + dt.timedelta(days=1)).isoformat(), "ns").astype(np.int64)
        t = np.append(t, nxt + 10**9)
        s = np.append(s, s[-1])
        xyz = np.vstack([xyz, xyz[-1]])
    lines = [f"{v // 10**9}.{v % 10**9:09d},{ids[j]},{x!r},{y!r},{z!r}"
             for v, j, (x, y, z) in zip(t.tolist(), s.tolist(), xyz.tolist(), strict=True)]
    return t, lines


def header() -> str:
    """The import format's header line."""
    return ",".join(COLUMNS)


def replay(time_ns: np.ndarray, lines: list[str], target: str | Path, speed: float | None,
           period_s: float = 0.05, log: list | None = None) -> None:
    """Append ``lines`` to the CSV file ``target`` (its header first) as they fall due:
    the reading at time t is written ``(t - t0) / speed`` seconds after the start
    (``speed`` None: as fast as it can be written), in batches every ``period_s``.

    ``log`` gets (time ns of the batch's last reading, wall time it was flushed) per batch.
    """
    target = Path(target)
    with open(target, "a", encoding="utf-8") as fh:
        if fh.tell() == 0:
            fh.write(header() + "\n")
            fh.flush()
        start = time.time()
        t0 = int(time_ns[0]) if len(time_ns) else 0
        i = 0
        n = len(lines)
        while i < n:
            if speed is None:
                j = min(n, i + 20_000)
            else:
                due = t0 + (time.time() - start) * speed * 1e9
                j = int(np.searchsorted(time_ns, due, side="right"))
                if j <= i:
                    time.sleep(period_s)
                    continue
            fh.write("\n".join(lines[i:j]) + "\n")
            fh.flush()
            if log is not None:
                log.append((int(time_ns[j - 1]), time.time()))
            i = j
            if speed is not None:
                time.sleep(period_s)
