"""Detection carried across pieces of readings: the batch path's rules 1-6
(:mod:`cavebank.inverse.events`) applied as the readings arrive, each event given out
once no later reading can change it.

The batch path sees a whole UTC day at once. :class:`DetectionStream` holds the day's
readings so far and what detection knows of them, and decides when a rule's answer is
final, reading by reading:

- **Activation** (rule 1) is causal: each sensor's smoothed z-score is carried from one
  piece to the next (:class:`cavebank.zscore.ZScoreStream`, bit-equal to the whole day's),
  against the baseline the ``previous_day`` setting gives at the day's start
  (:func:`cavebank.inverse.detect.day_baseline`). A sensor without readings the day before
  waits for its first ``lag`` readings, which never signal.
- **An event segment** (rule 2) is closed once the stream's time (its latest reading) lies
  more than ``event_gap_s`` past its last activated reading: every later reading is later.
- **Its objects** (rules 3-4) are the batch path's clustering of the closed segment.
- **Fusion** (rule 5) joins an object to the one before it when it starts within
  ``fusion.event_gap_s`` of its end (``fusion.fragment_gap_s``, never longer, for a
  fragment of a pass): an object is final when the next one does not
  continue it, or when nothing can start that soon any more (the open segment's first
  reading, else the stream's time, lies further on). This is the stream's longest wait:
  75 s of readings after an event's end on the default settings. Meanwhile the event is
  given out **provisional** as it stands (once per extent, once its description's readings
  are in): its final description is the same unless a continuation joined it.
- **Its description** (rule 6, B(E), motion, features) reads the readings up to its
  motion's pass window after its end (:func:`cavebank.inverse.events.readings_after_ns`).

At the day's end (the first reading of the next day) everything open is final, as at the
end of the batch path's day. Readings must come in time order (then sensor, as the
archive sorts them): one earlier than the readings already judged is refused (the
caller quarantines it).
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass, field

import numpy as np

from cavebank.inverse.detect import deviation, rest_baseline
from cavebank.inverse.events import (
    Event,
    crossing,
    fusable,
    fused,
    readings_after_ns,
    segment_objects,
)
from cavebank.inverse.run import EventDescriptions, describe
from cavebank.scene.field import Layout
from cavebank.settings import InverseSettings
from cavebank.zscore import ZScoreStream

DAY_NS = 86_400 * 10**9


def day_of(time_ns: int) -> dt.date:
    """The UTC day of a time, ns since the epoch."""
    return (dt.datetime(1970, 1, 1) + dt.timedelta(microseconds=time_ns // 1000)).date()


def day_start_ns(day: dt.date) -> int:
    """The first ns of a UTC day."""
    return (day - dt.date(1970, 1, 1)).days * DAY_NS


class _Growing:
    """A column that grows by appending, stored with doubling capacity."""

    def __init__(self, dtype, width: int | None = None) -> None:
        self.n = 0
        self._shape = () if width is None else (width,)
        self._a = np.zeros((1024, *self._shape), dtype)

    def extend(self, values: np.ndarray) -> None:
        need = self.n + len(values)
        if need > len(self._a):
            grown = np.zeros((max(need, 2 * len(self._a)), *self._shape), self._a.dtype)
            grown[:self.n] = self._a[:self.n]
            self._a = grown
        self._a[self.n:need] = values
        self.n = need

    @property
    def values(self) -> np.ndarray:
        return self._a[:self.n]


@dataclass
class FinalEvent:
    """An event no later reading can change (or, ``provisional``, one that only a
    continuation can still change), described.

    Attributes
    ----------
    day : its UTC day
    index : its place among the day's events (the events store's ``YYYYMMDD-NNNN``)
    event : the event (reading indices into the day)
    description : what the events store holds of it (one event)
    last_arrival : wall time (time.time) its last activated reading arrived
    closed : wall time its last segment was closed (rule 2 decided; the rest of the
        wait is fusion's and the motion's)
    provisional : not final yet: the event as it stands while a continuation could still
        join it (rule 5); its final description follows, the same unless one joined
    """

    day: dt.date
    index: int
    event: Event
    description: EventDescriptions | None
    last_arrival: float
    closed: float
    provisional: bool = False

    @property
    def event_id(self) -> str:
        return f"{self.day.strftime('%Y%m%d')}-{self.index:04d}"


@dataclass
class DetectionStream:
    """Rules 1-6 over readings pushed in pieces (see the module).

    Parameters
    ----------
    layout, settings : the sensor layout and the inverse settings (``detection.baseline``
        must be ``previous_day``: the day's own median is only known at its end)
    day : the UTC day the stream starts in
    previous : each sensor's baseline from the day before and whether it had readings
        then (:func:`rest_baseline`); None: none known
    skip : event ids not to describe (already written: a restart)
    """

    layout: Layout
    settings: InverseSettings
    day: dt.date
    previous: tuple[np.ndarray, np.ndarray] | None = None
    skip: set[str] = field(default_factory=set)

    def __post_init__(self) -> None:
        if self.settings.detection.baseline != "previous_day":
            raise ValueError("detection.baseline is 'day': a day's own median is known only "
                             "when it ends; the live path needs 'previous_day' "
                             "(catalog/inverse-live.yaml)")
        self._crossing = crossing(self.layout)
        self._start_day(self.day, self.previous)

    # --- the day's state ---------------------------------------------------------------
    def _start_day(self, day: dt.date, previous: tuple[np.ndarray, np.ndarray] | None
                   ) -> None:
        n = self.layout.n_sensors
        det = self.settings.detection
        self.day = day
        self.baseline = np.zeros((n, 3)) if previous is None else previous[0].copy()
        self.known = np.zeros(n, dtype=bool) if previous is None else previous[1].copy()
        self.start_baseline, self.start_known = self.baseline.copy(), self.known.copy()
        self._pending: list[list[int]] = [[] for _ in range(n)]
        self._zscore = [ZScoreStream(det.lag, det.threshold, det.influence) for _ in range(n)]
        self._t, self._s = _Growing(np.int64), _Growing(np.int16)
        self._xyz, self._dev = _Growing(np.float64, 3), _Growing(np.float64)
        self._active = _Growing(bool)
        self._arrival = _Growing(np.float64)
        self._active_idx = _Growing(np.int64)
        self._segment_from = 0            # first activated reading of the open segment
        self._current: Event | None = None
        self._closed = 0.0                # wall time the current event's segment closed
        self._provisional: tuple | None = None    # the current event's extent last given
        self._ready: list[tuple[Event, float]] = []
        self._now = 0.0
        self._count = 0

    @property
    def n_readings(self) -> int:
        """Readings of the day held."""
        return self._t.n

    @property
    def watermark(self) -> tuple[int, int] | None:
        """(time ns, sensor) of the latest reading held, None before the first."""
        return None if self._t.n == 0 else (int(self._t.values[-1]), int(self._s.values[-1]))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The day's readings so far: time ns, sensor, xyz nT, |s^t| nT."""
        return self._t.values, self._s.values, self._xyz.values, self._dev.values

    # --- pushing readings --------------------------------------------------------------
    def push(self, time_ns: np.ndarray, sensor: np.ndarray, xyz: np.ndarray,
             arrival: float) -> list[FinalEvent]:
        """Add readings (sorted by time then sensor, none earlier than
        :attr:`watermark`) that arrived at wall time ``arrival``; returns the events that
        became final, in order (a day's end among them closes that day first), and the
        event that only a continuation can still change, provisional, once its
        description's readings are in (each extent of it once).

        Raises
        ------
        ValueError
            If a reading is earlier than one already held.
        """
        out: list[FinalEvent] = []
        if len(time_ns) == 0:
            return out
        mark = self.watermark
        if mark is not None and (int(time_ns[0]), int(sensor[0])) <= mark:
            raise ValueError(f"reading at {int(time_ns[0])} ns (sensor {int(sensor[0])}) is "
                             f"not after the latest held, {mark}")
        start = 0
        while start < len(time_ns):
            day = day_of(int(time_ns[start]))
            if day != self.day:
                out += self.end_day()
                self._start_day(day, self._rest(day))
            stop = int(np.searchsorted(time_ns, day_start_ns(self.day) + DAY_NS))
            out += self._push_day(time_ns[start:stop], sensor[start:stop], xyz[start:stop],
                                  arrival)
            start = stop
        return out

    def _rest(self, day: dt.date) -> tuple[np.ndarray, np.ndarray] | None:
        """The baseline the next day starts with: this day's medians, if it was the day
        before."""
        if day != self.day + dt.timedelta(days=1):
            return None
        return rest_baseline(self._s.values, self._xyz.values, self.layout.n_sensors)

    def _push_day(self, time_ns, sensor, xyz, arrival) -> list[FinalEvent]:
        first = self._t.n
        k = len(time_ns)
        self._t.extend(time_ns)
        self._s.extend(sensor)
        self._xyz.extend(xyz)
        self._dev.extend(np.zeros(k))
        self._active.extend(np.zeros(k, dtype=bool))
        self._arrival.extend(np.full(k, arrival))
        self._now = arrival
        self._activate(first, sensor)
        self._segments(first)
        return self._final(closing=False)

    def _activate(self, first: int, sensor: np.ndarray) -> None:
        """|s^t| and the z-score's signal of the new readings (rule 1)."""
        det = self.settings.detection
        dev, act, xyz = self._dev.values, self._active.values, self._xyz.values
        order = np.argsort(sensor, kind="stable")
        bounds = np.searchsorted(sensor[order], np.arange(self.layout.n_sensors + 1))
        for j in np.unique(sensor):
            idx = first + order[bounds[j]:bounds[j + 1]]
            if not self.known[j]:
                self._pending[j].extend(idx.tolist())
                if len(self._pending[j]) < det.lag:
                    continue
                idx = np.array(self._pending[j], dtype=np.int64)
                self.baseline[j] = np.median(xyz[idx[:det.lag]], axis=0)
                self.known[j] = True
                self._pending[j] = []
            dev[idx] = deviation(xyz[idx], self.baseline[j])
            act[idx] = self._zscore[j].push(dev[idx]) > 0

    def _segments(self, first: int) -> None:
        """Close the event segments that no later reading can extend (rule 2)."""
        gap = self.settings.detection.event_gap_s * 1e9
        new = first + np.flatnonzero(self._active.values[first:])
        self._active_idx.extend(new)
        idx = self._active_idx.values
        t = self._t.values
        lo = self._segment_from
        if lo < len(idx):
            cuts = lo + 1 + np.flatnonzero(np.diff(t[idx[lo:]]) > gap)
            for c in cuts:
                self._close(idx[self._segment_from:c])
                self._segment_from = int(c)
        if self._segment_from < len(idx) and t[-1] - t[idx[-1]] > gap:
            self._close(idx[self._segment_from:])
            self._segment_from = len(idx)

    def _close(self, points: np.ndarray) -> None:
        """A closed segment's objects, fused onto the events before them (rules 3-5)."""
        t, s = self._t.values, self._s.values
        for e in segment_objects(points.copy(), t, s, self.layout, self.settings):
            if self._current is not None and fusable(self._current, e, t, s,
                                                      self.settings.fusion, self._crossing):
                self._current = fused(self._current, e)
            else:
                if self._current is not None:
                    self._ready.append((self._current, self._closed))
                self._current = e
            self._closed = self._now

    def _final(self, closing: bool) -> list[FinalEvent]:
        """The events nothing can change any more, described, in order."""
        t = self._t.values
        if self._current is not None:
            idx = self._active_idx.values
            earliest = t[idx[self._segment_from]] if self._segment_from < len(idx) else t[-1]
            if closing or earliest - self._current.t_end > \
                    self.settings.fusion.event_gap_s * 1e9:
                self._ready.append((self._current, self._closed))
                self._current = None
        out = []
        while self._ready:
            e, closed = self._ready[0]
            if not closing and not self._described(e):
                break
            self._ready.pop(0)
            out.append(self._describe(e, closed, self._count))
            self._count += 1
        e = self._current
        if e is not None and (e.t_start, e.t_end, e.points.size) != self._provisional \
                and self._described(e):
            self._provisional = (e.t_start, e.t_end, e.points.size)
            out.append(self._describe(e, self._closed, self._count + len(self._ready),
                                      provisional=True))
        return out

    def _described(self, e: Event) -> bool:
        """Whether every reading an event's description reads is in."""
        return self._t.values[-1] > e.t_end + readings_after_ns(
            e, self._t.values, self._s.values, self.layout, self.settings)

    def _describe(self, e: Event, closed: float, index: int, provisional: bool = False
                  ) -> FinalEvent:
        final = FinalEvent(self.day, index, e, None,
                           float(self._arrival.values[e.points.max()]), closed, provisional)
        if final.event_id not in self.skip:
            t, s, xyz, dev = self.arrays()
            final.description = describe([e], t, s, xyz, dev, self.baseline, self.layout,
                                         self.settings)
        return final

    def end_day(self) -> list[FinalEvent]:
        """Close the day: every open segment and event is final (the batch path's day ends
        with its last reading)."""
        if self._segment_from < self._active_idx.n:
            self._close(self._active_idx.values[self._segment_from:])
            self._segment_from = self._active_idx.n
        return self._final(closing=True) if self._t.n else []
