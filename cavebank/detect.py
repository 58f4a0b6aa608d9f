"""Detection: the smoothed z-score, per-sensor activation, and events.

:func:`smoothed_zscore` is the robust peak-detection algorithm of J.-P. G. van Brakel's
answer to StackOverflow question 22583391 ("Peak signal detection in realtime timeseries
data"): a sample is a signal when it deviates from the moving mean of the last ``lag``
filtered samples by more than ``threshold`` moving standard deviations; signals enter the
filtered series with weight ``influence``. :func:`smoothed_zscore_reference` is a literal
transcription of the published loop (window mean and population standard deviation
written out as sums in window order), :func:`smoothed_zscore` the compiled loop that
performs the same floating-point operations in the same order, hence equal on every input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np


def smoothed_zscore_reference(y: np.ndarray, lag: int, threshold: float,
                              influence: float) -> np.ndarray:
    """The published smoothed z-score loop, literally (slow; the reference).

    Parameters
    ----------
    y : array of float
    lag : int
        Window of the moving mean and standard deviation, samples.
    threshold : float
        Signal when |y[i] - mean[i-1]| > threshold * std[i-1].
    influence : float
        Weight of a signal sample in the filtered series (0: none).

    Returns
    -------
    np.ndarray
        int8 signals: +1 above, -1 below, 0 none; the first ``lag`` samples are 0.
    """
    y = [float(v) for v in y]
    n = len(y)
    signals = [0] * n
    if n <= lag or lag < 1:
        return np.zeros(n, dtype=np.int8)
    filtered = list(y)
    avg = [0.0] * n
    std = [0.0] * n

    def mean_std(window: list[float]) -> tuple[float, float]:
        total = 0.0
        for v in window:
            total += v
        m = total / len(window)
        sq = 0.0
        for v in window:
            sq += (v - m) * (v - m)
        return m, math.sqrt(sq / len(window))

    avg[lag - 1], std[lag - 1] = mean_std(y[0:lag])
    for i in range(lag, n):
        if abs(y[i] - avg[i - 1]) > threshold * std[i - 1]:
            signals[i] = 1 if y[i] > avg[i - 1] else -1
            filtered[i] = influence * y[i] + (1 - influence) * filtered[i - 1]
        else:
            signals[i] = 0
            filtered[i] = y[i]
        avg[i], std[i] = mean_std(filtered[i - lag + 1:i + 1])
    return np.array(signals, dtype=np.int8)


@numba.njit(cache=True, nogil=True)
def _zscore(y: np.ndarray, lag: int, threshold: float, influence: float) -> np.ndarray:
    n = y.size
    signals = np.zeros(n, dtype=np.int8)
    if n <= lag or lag < 1:
        return signals
    filtered = y.copy()
    total = 0.0
    for j in range(lag):
        total += y[j]
    avg = total / lag
    sq = 0.0
    for j in range(lag):
        sq += (y[j] - avg) * (y[j] - avg)
    std = math.sqrt(sq / lag)
    for i in range(lag, n):
        if abs(y[i] - avg) > threshold * std:
            signals[i] = 1 if y[i] > avg else -1
            filtered[i] = influence * y[i] + (1 - influence) * filtered[i - 1]
        else:
            filtered[i] = y[i]
        total = 0.0
        for j in range(i - lag + 1, i + 1):
            total += filtered[j]
        avg = total / lag
        sq = 0.0
        for j in range(i - lag + 1, i + 1):
            sq += (filtered[j] - avg) * (filtered[j] - avg)
        std = math.sqrt(sq / lag)
    return signals


def smoothed_zscore(y: np.ndarray, lag: int, threshold: float, influence: float) -> np.ndarray:
    """Smoothed z-score signals (compiled; equal to :func:`smoothed_zscore_reference`).

    Parameters
    ----------
    y : array of float
    lag : int
        Window, samples.
    threshold : float
        In moving standard deviations.
    influence : float
        Weight of signals in the filtered series, 0..1.

    Returns
    -------
    np.ndarray
        int8 signals (-1, 0, 1).
    """
    return _zscore(np.ascontiguousarray(y, dtype=np.float64), int(lag), float(threshold),
                   float(influence))


@dataclass(frozen=True)
class DetectionSettings:
    """How readings become activations and events (``catalog/inverse.yaml``).

    Attributes
    ----------
    lag : int
        z-score window, samples of one sensor.
    threshold : float
        z-score threshold, moving standard deviations.
    influence : float
        z-score influence.
    event_gap_s : float
        Activated samples closer than this in time belong to one event, seconds.
    dt_s : float
        Time step of B(E), seconds (the bank's).
    """

    lag: int = 20
    threshold: float = 5.0
    influence: float = 0.0
    event_gap_s: float = 1.5
    dt_s: float = 0.1


def deviation(xyz: np.ndarray, baseline: np.ndarray) -> np.ndarray:
    """|s^t|: the magnitude of a sensor's readings against its baseline reading, nT."""
    return np.linalg.norm(xyz - baseline, axis=1)


def day_deviation(time_ns: np.ndarray, sensor: np.ndarray, xyz: np.ndarray, n_sensors: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """|s^t| of every reading of a day against its sensor's baseline reading.

    Returns
    -------
    deviation : np.ndarray
        |s^t| per reading, nT.
    baseline : np.ndarray
        (n_sensors, 3) each sensor's baseline: its per-axis median of the day, nT.
    """
    dev = np.zeros(time_ns.size)
    baseline = np.zeros((n_sensors, 3))
    order = np.argsort(sensor, kind="stable")
    bounds = np.searchsorted(sensor[order], np.arange(n_sensors + 1))
    for j in range(n_sensors):
        idx = order[bounds[j]:bounds[j + 1]]
        if idx.size:
            baseline[j] = np.median(xyz[idx], axis=0)
            dev[idx] = deviation(xyz[idx], baseline[j])
    return dev, baseline


def activations(time_ns: np.ndarray, sensor: np.ndarray, xyz: np.ndarray, n_sensors: int,
                s: DetectionSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which readings are activated: per sensor, on its own irregular samples, where the
    smoothed z-score of |s^t| signals above its moving band (|s^t| >= tau(s^t)).

    Parameters
    ----------
    time_ns, sensor, xyz :
        A day of readings sorted by time (see cavebank.archive.read_day).

    Returns
    -------
    active : np.ndarray
        bool per reading.
    deviation, baseline : np.ndarray
        :func:`day_deviation`.
    """
    dev, baseline = day_deviation(time_ns, sensor, xyz, n_sensors)
    active = np.zeros(time_ns.size, dtype=bool)
    order = np.argsort(sensor, kind="stable")           # time order kept within a sensor
    bounds = np.searchsorted(sensor[order], np.arange(n_sensors + 1))
    for j in range(n_sensors):
        idx = order[bounds[j]:bounds[j + 1]]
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
