"""Detection: per-sensor activation of the readings by the smoothed z-score
(:mod:`cavebank.zscore`), events, and the held states of B(E)."""

from __future__ import annotations

import numpy as np

from cavebank.settings import Detection
from cavebank.zscore import smoothed_zscore


def deviation(xyz: np.ndarray, baseline: np.ndarray) -> np.ndarray:
    """|s^t|: the magnitude of a sensor's readings against its baseline reading, nT."""
    return np.linalg.norm(xyz - baseline, axis=1)


def _by_sensor(sensor: np.ndarray, n_sensors: int) -> list[np.ndarray]:
    """Each sensor's reading indices, in time order (the day's order kept)."""
    order = np.argsort(sensor, kind="stable")
    bounds = np.searchsorted(sensor[order], np.arange(n_sensors + 1))
    return [order[bounds[j]:bounds[j + 1]] for j in range(n_sensors)]


def rest_baseline(sensor: np.ndarray, xyz: np.ndarray, n_sensors: int,
                  groups: list[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each sensor's per-axis median reading over some readings (nT, (n_sensors, 3); 0
    where it has none) and whether it had any (``groups``: each sensor's readings, if
    already found)."""
    out = np.zeros((n_sensors, 3))
    have = np.zeros(n_sensors, dtype=bool)
    for j, idx in enumerate(groups if groups is not None else _by_sensor(sensor, n_sensors)):
        if idx.size:
            out[j], have[j] = np.median(xyz[idx], axis=0), True
    return out, have


def day_baseline(time_ns: np.ndarray, sensor: np.ndarray, xyz: np.ndarray, n_sensors: int,
                 s: Detection, previous: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                 groups: list[np.ndarray] | None = None) -> np.ndarray:
    """Each sensor's baseline reading for a day, nT: (n_sensors, 3).

    ``s.baseline`` ``day``: the per-axis median of the sensor's readings of the day.
    ``previous_day``: the per-axis median of its readings of ``previous`` (the day before,
    as ``time_ns, sensor, xyz``); a sensor without readings that day takes the median of
    its first ``lag`` readings of this day, which the smoothed z-score only reads once
    they are all in (its first ``lag`` samples never signal), so the baseline is known
    whenever a reading is judged. A sensor without readings keeps 0.

    Parameters
    ----------
    time_ns, sensor, xyz :
        A day of readings sorted by time (see cavebank.readings.archive.read_day).
    groups :
        Each sensor's reading indices of this day, if already found.
    """
    groups = groups if groups is not None else _by_sensor(sensor, n_sensors)
    if s.baseline == "day":
        return rest_baseline(sensor, xyz, n_sensors, groups)[0]
    if previous is None:
        out, have = np.zeros((n_sensors, 3)), np.zeros(n_sensors, dtype=bool)
    else:
        out, have = rest_baseline(previous[1], previous[2], n_sensors)
    for j in np.flatnonzero(~have):
        idx = groups[j][:s.lag]
        if idx.size:
            out[j] = np.median(xyz[idx], axis=0)
    return out


def day_deviation(time_ns: np.ndarray, sensor: np.ndarray, xyz: np.ndarray, n_sensors: int,
                  groups: list[np.ndarray] | None = None,
                  baseline: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """|s^t| of every reading of a day against its sensor's baseline reading
    (``groups``: the readings of each sensor, if already found; ``baseline``: each
    sensor's baseline, default the per-axis median of the day).

    Returns
    -------
    deviation : np.ndarray
        |s^t| per reading, nT.
    baseline : np.ndarray
        (n_sensors, 3) each sensor's baseline, nT.
    """
    groups = groups if groups is not None else _by_sensor(sensor, n_sensors)
    if baseline is None:
        baseline = rest_baseline(sensor, xyz, n_sensors, groups)[0]
    dev = np.zeros(time_ns.size)
    for j, idx in enumerate(groups):
        if idx.size:
            dev[idx] = deviation(xyz[idx], baseline[j])
    return dev, baseline


def activated_readings(time_ns: np.ndarray, sensor: np.ndarray, xyz: np.ndarray,
                       n_sensors: int, s: Detection,
                       previous: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which readings are activated: per sensor, on its own irregular samples, where the
    smoothed z-score of |s^t| signals above its moving band (|s^t| >= tau(s^t)).

    Parameters
    ----------
    time_ns, sensor, xyz :
        A day of readings sorted by time (see cavebank.readings.archive.read_day).
    previous :
        The day before's readings, for ``s.baseline`` ``previous_day``
        (:func:`day_baseline`).

    Returns
    -------
    active : np.ndarray
        bool per reading.
    deviation, baseline : np.ndarray
        :func:`day_deviation`.
    """
    groups = _by_sensor(sensor, n_sensors)
    baseline = day_baseline(time_ns, sensor, xyz, n_sensors, s, previous, groups)
    dev, baseline = day_deviation(time_ns, sensor, xyz, n_sensors, groups, baseline)
    active = np.zeros(time_ns.size, dtype=bool)
    for idx in groups:
        if idx.size:
            # |s^t| >= tau(s^t): only deviations above the band activate
            active[idx] = smoothed_zscore(dev[idx], s.lag, s.threshold, s.influence) > 0
    return active, dev, baseline


def segment_events(t_active_ns: np.ndarray, gap_s: float) -> list[tuple[int, int]]:
    """Maximal spans of activated samples with gaps of at most ``gap_s``.

    Parameters
    ----------
    t_active_ns : sorted int64 times of activated readings (any sensor)

    Returns
    -------
    list of (start, stop)
        Index ranges into ``t_active_ns`` (stop exclusive), one per event E(t0, tk).
    """
    if t_active_ns.size == 0:
        return []
    cut = np.flatnonzero(np.diff(t_active_ns) > gap_s * 1e9) + 1
    starts = np.concatenate([[0], cut])
    stops = np.concatenate([cut, [t_active_ns.size]])
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


def _held(t0_ns: int, tk_ns: int, time_ns: np.ndarray, sensor: np.ndarray,
          values: np.ndarray, n_sensors: int, dt_s: float) -> np.ndarray:
    """Each sensor's latest value at or before every row t0 + r dt up to tk (zero before
    its first sample)."""
    dt_ns = int(round(dt_s * 1e9))
    n_rows = (tk_ns - t0_ns) // dt_ns + 1
    grid = t0_ns + np.arange(n_rows) * dt_ns
    out = np.zeros((n_rows, n_sensors), dtype=values.dtype)
    for j in np.unique(sensor):
        m = sensor == j
        tj, vj = time_ns[m], values[m]
        k = np.searchsorted(tj, grid, side="right") - 1    # last sample at or before row
        ok = k >= 0
        out[ok, j] = vj[k[ok]]
    return out


def event_matrix(t0_ns: int, tk_ns: int, time_ns: np.ndarray, sensor: np.ndarray,
                 active: np.ndarray, n_sensors: int, dt_s: float) -> np.ndarray:
    """B(E): the activation matrix of an event on the bank's time grid.

    Row r covers time t0 + r dt; each sensor's state (from its own readings, activated or
    not) is held from one of its samples to the next, and nothing is held past tk.

    Parameters
    ----------
    t0_ns, tk_ns : int
        The event's first and last activated sample, ns.
    time_ns, sensor, active :
        The readings of (at least) the event's span and just before it, sorted by time.

    Returns
    -------
    np.ndarray
        bool (n_rows, n_sensors), n_rows = floor((tk - t0) / dt) + 1.
    """
    return _held(t0_ns, tk_ns, time_ns, sensor, active.astype(bool), n_sensors, dt_s)


def event_deviation(t0_ns: int, tk_ns: int, time_ns: np.ndarray, sensor: np.ndarray,
                    deviation_nT: np.ndarray, n_sensors: int, dt_s: float) -> np.ndarray:
    """The held deviation |s^t| of every cell of B(E) (rows as :func:`event_matrix`), nT:
    what the levels of a thermometer-coded matrix (:mod:`cavebank.levels`) are read from.
    """
    return _held(t0_ns, tk_ns, time_ns, sensor, deviation_nT.astype(np.float64), n_sensors,
                 dt_s)
