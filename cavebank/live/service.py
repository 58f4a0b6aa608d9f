"""``cavebank live``: identifications seconds after an aircraft crosses.

The loop polls the inbox (:mod:`cavebank.live.inbox`), pushes the good readings into the
detection stream (:mod:`cavebank.live.stream`), identifies each event that became final
with the bank held in memory (:mod:`cavebank.live.identifier`), appends the rows to the
pipeline's identification store (``live/``) and prints them as ``cavebank identify``
does. An event that only a continuation can still change (fusion's wait, up to 75 s) is
identified provisional first (``provisional/``, printed so), as soon as its description's
readings are in.

State, under ``DATA/live/`` (written whole to a temporary name and renamed):

    state.json      the day the stream is in, its baseline (the day before's medians),
                    and how far each inbox file was read and which days it held
    quarantine/     the rows the inbox refused, per file
    latency.csv     per row written (``kind`` provisional or final): the event's last
                    reading's arrival, when its last segment closed, when the stream gave
                    it and when its row was written (wall seconds)

**Restart.** The identification rows are the commit: a set of events is written as one
file, then the state. A restarted ``live`` takes the day and its baseline from the state,
skips the files that held only earlier days, reads the others again from their start
(readings of earlier days dropped) and so rebuilds the day's detection exactly; the
events of that day already in the store are recognised by their id and neither described
nor written again. Nothing is lost (the inbox keeps the files) and nothing is written
twice.
"""

from __future__ import annotations

import csv
import datetime as dt
import json
import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from cavebank.identify.identification import (
    append_live,
    live_event_ids,
    text,
    write_provisional,
)
from cavebank.inverse.run import EventDescriptions
from cavebank.live.identifier import LiveIdentifier
from cavebank.live.inbox import Cursor, Inbox
from cavebank.live.stream import (
    DetectionStream,
    FinalEvent,
    day_of,
    day_start_ns,
    rest_baseline,
)
from cavebank.readings import archive
from cavebank.settings import (
    PipelineSettings,
    inverse_settings,
    match_settings,
    pipeline_files,
)

log = logging.getLogger(__name__)
FORMAT = "cavebank-live/1"
LATENCY_COLUMNS = ["event_id", "kind", "t_end_ns", "last_arrival", "closed", "given",
                   "written"]


def _atomic_json(path: Path, doc: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc))
    os.replace(tmp, path)


@dataclass
class LiveState:
    """What a restart needs (see the module)."""

    day: dt.date | None = None
    baseline: np.ndarray | None = None
    known: np.ndarray | None = None
    files: dict[str, Cursor] = field(default_factory=dict)

    @classmethod
    def load(cls, path: Path) -> LiveState:
        if not path.exists():
            return cls()
        d = json.loads(path.read_text())
        if d.get("format") != FORMAT:
            raise ValueError(f"{path}: not a cavebank live state (format {d.get('format')!r})")
        return cls(dt.date.fromisoformat(d["day"]), np.array(d["baseline"], np.float64),
                   np.array(d["known"], bool), {k: Cursor(**v) for k, v in d["files"].items()})


class Live:
    """The live path of one pipeline (see the module).

    Parameters
    ----------
    config : the pipeline file (``catalog/pipelines/*.yaml``); its ``inverse`` settings
        must take the ``previous_day`` baseline
    inbox : the folder the gateway writes readings files into
    echo : print each identification line
    """

    def __init__(self, config: str | Path, inbox: str | Path, echo: bool = True) -> None:
        c: PipelineSettings = pipeline_files(config)
        self.c = c
        self.echo = echo
        self.settings = inverse_settings(c.inverse)
        self.folder = Path(c.data) / "live"
        self.folder.mkdir(parents=True, exist_ok=True)
        self.out = c.identification
        self.identifier = LiveIdentifier(c.models, c.matches, c.bank, match_settings(c.match))
        # the field the bank was simulated on; the archive, where there is one, must be it
        self.layout = self.identifier.layout
        ids = [str(x) for x in self.layout.sensor_id]
        if archive.exists(c.archive) and archive.sensor_ids(c.archive) != ids:
            raise archive.ArchiveMismatch(f"{c.archive}: sensors differ from the bank's "
                                          f"layout {self.layout.name}")
        Path(inbox).mkdir(parents=True, exist_ok=True)     # the gateway may start later
        state = LiveState.load(self.folder / "state.json")
        self.inbox = Inbox(inbox, [str(s) for s in self.layout.sensor_id],
                           self.folder / "quarantine", self._resume_cursors(state))
        self.stream: DetectionStream | None = None
        if state.day is not None:
            self.stream = DetectionStream(self.layout, self.settings, state.day,
                                          (state.baseline, state.known),
                                          live_event_ids(self.out, state.day))
        self.written = 0
        self.latency = self.folder / "latency.csv"

    def _resume_cursors(self, state: LiveState) -> dict[str, Cursor]:
        """Files that held only days before the state's keep their cursor; the others
        are read again from the start (their quarantine rewritten)."""
        keep = {}
        self._reread = set()
        for name, cur in state.files.items():
            if state.day is not None and cur.last_day and \
                    dt.date.fromisoformat(cur.last_day) < state.day:
                keep[name] = cur
            else:
                self._reread.add(name)
                (self.folder / "quarantine" / f"{Path(name).stem}.csv").unlink(missing_ok=True)
        return keep

    def _first_stream(self, day: dt.date) -> DetectionStream:
        """The stream of the first day seen: the baseline from the archive's day before,
        where it has it (as the batch path takes it)."""
        previous = None
        before = day - dt.timedelta(days=1)
        if archive.exists(self.c.archive) and before in archive.days(self.c.archive):
            _, s, xyz = archive.read_day(self.c.archive, before)
            previous = rest_baseline(s, xyz, self.layout.n_sensors)
        return DetectionStream(self.layout, self.settings, day, previous,
                               live_event_ids(self.out, day))

    def step(self) -> int:
        """One poll: read, detect, identify, write; returns the readings read."""
        pieces = self.inbox.poll()
        now = time.time()
        n = 0
        for piece in pieces:
            good = piece.good
            if not len(good):
                continue
            order = np.lexsort((good["sensor"].to_numpy(), good["time_ns"].to_numpy()))
            good = good.iloc[order].reset_index(drop=True)
            t = good["time_ns"].to_numpy(np.int64)
            s = good["sensor"].to_numpy(np.int16)
            if self.stream is not None:
                t = self._drop_late(piece.file, good, t, s)
                good = good.iloc[-len(t):] if len(t) else good.iloc[:0]
                s = good["sensor"].to_numpy(np.int16)
            if not len(t):
                continue
            if self.stream is None:
                self.stream = self._first_stream(day_of(int(t[0])))
            self._write(self.stream.push(t, s, good[["x", "y", "z"]].to_numpy(np.float64), now))
            n += len(t)
        if pieces:
            self._save_state()
        return n

    def _drop_late(self, file: str, good: pd.DataFrame, t: np.ndarray, s: np.ndarray
                   ) -> np.ndarray:
        """Quarantine the readings earlier than those the stream already judged (a day the
        stream has left, or before its latest reading; a file read again after a restart
        drops its earlier days' readings silently: they were judged before it); returns
        the times kept (a suffix: ``good`` is sorted)."""
        mark = self.stream.watermark
        start = self.stream.day
        before = t < day_start_ns(start)
        late = before.copy()
        if mark is not None:
            late |= (t < mark[0]) | ((t == mark[0]) & (s <= mark[1]))
        k = int(late.sum())
        # a file read again after a restart: its earlier days were judged before it
        judged = int(before.sum()) if file in self._reread else 0
        if k > judged:
            rows = good.iloc[judged:k]
            rejected = pd.DataFrame({
                "line": rows["line"].to_numpy(), "reason":
                "late: earlier than a reading the live path already judged",
                "field": "time", "time": rows["time_ns"].astype(str).to_numpy(),
                "sensor_id": np.array(self.inbox.sensor_ids)[rows["sensor"].to_numpy()],
                "x_nT": rows["x"].map(repr).to_numpy(), "y_nT": rows["y"].map(repr).to_numpy(),
                "z_nT": rows["z"].map(repr).to_numpy()})
            self.inbox.keep(file, rejected)
        return t[k:]

    def _write(self, given: list[FinalEvent]) -> None:
        """Identify what the stream gave, day by day: provisional rows replaced per event,
        final rows appended (the commit)."""
        todo = [f for f in given if f.description is not None]
        for day in sorted({f.day for f in todo}):
            for provisional in (True, False):
                mine = [f for f in todo if f.day == day and f.provisional == provisional]
                if not mine:
                    continue
                decided = time.time()
                d = EventDescriptions(*(
                    np.concatenate([getattr(f.description, k) for f in mine])
                    if not isinstance(getattr(mine[0].description, k), list)
                    else sum((getattr(f.description, k) for f in mine), [])
                    for k in EventDescriptions.__dataclass_fields__))
                table = self.identifier.identify(day, [f.event_id for f in mine], d)
                if provisional:
                    write_provisional(table, self.out)
                else:
                    append_live(table, self.out)
                    self.written += len(table)
                self._log_latency(mine, decided, time.time())
                if self.echo:
                    lines = text(table, n=len(table)).splitlines()
                    print("\n".join(("provisional " if provisional else "") + x
                                    for x in lines), flush=True)

    def _log_latency(self, given: list[FinalEvent], decided: float, written: float) -> None:
        new = not self.latency.exists()
        with open(self.latency, "a", newline="") as fh:
            w = csv.writer(fh)
            if new:
                w.writerow(LATENCY_COLUMNS)
            for f in given:
                w.writerow([f.event_id, "provisional" if f.provisional else "final",
                            f.event.t_end, f"{f.last_arrival:.6f}", f"{f.closed:.6f}",
                            f"{decided:.6f}", f"{written:.6f}"])

    def _save_state(self) -> None:
        if self.stream is None:
            return
        _atomic_json(self.folder / "state.json", {
            "format": FORMAT, "day": self.stream.day.isoformat(),
            "baseline": self.stream.start_baseline.tolist(),
            "known": self.stream.start_known.tolist(), "files": self.inbox.state()})

    def run(self, poll_s: float = 0.2, stop_when_idle_s: float | None = None) -> int:
        """Poll until stopped (Ctrl-C), or until the inbox has been idle
        ``stop_when_idle_s``; returns the identifications written."""
        idle_since = time.monotonic()
        while True:
            if self.step():
                idle_since = time.monotonic()
            elif stop_when_idle_s is not None and \
                    time.monotonic() - idle_since >= stop_when_idle_s:
                return self.written
            else:
                time.sleep(poll_s)
