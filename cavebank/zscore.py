"""The smoothed z-score, shared by the inverse side (detection) and the forward
side (detection emulation).

:func:`smoothed_zscore` is the robust peak-detection algorithm of J.-P. G. van Brakel's
answer to StackOverflow question 22583391 ("Peak signal detection in realtime timeseries
data"): a sample is a signal when it deviates from the moving mean of the last ``lag``
filtered samples by more than ``threshold`` moving standard deviations; signals enter the
filtered series with weight ``influence``. :func:`smoothed_zscore_reference` is a literal
transcription of the published loop (window mean and population standard deviation
written out as sums in window order), :func:`smoothed_zscore` the compiled loop that
performs the same floating-point operations in the same order, hence equal on every input.
:class:`ZScoreStream` is the same loop fed in pieces (a live sensor's readings as they
arrive): it carries the last ``lag`` filtered samples and the moving mean and standard
deviation from one piece to the next, so the signals of the pieces joined are those of
the whole series, bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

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
def _window_stats(a: np.ndarray, start: int, lag: int) -> tuple[float, float]:
    """Mean and population standard deviation of a[start:start + lag], summed in order."""
    total = 0.0
    for j in range(start, start + lag):
        total += a[j]
    avg = total / lag
    sq = 0.0
    for j in range(start, start + lag):
        sq += (a[j] - avg) * (a[j] - avg)
    return avg, math.sqrt(sq / lag)


@numba.njit(cache=True, nogil=True)
def _zscore(y: np.ndarray, lag: int, threshold: float, influence: float) -> np.ndarray:
    n = y.size
    signals = np.zeros(n, dtype=np.int8)
    if n <= lag or lag < 1:
        return signals
    filtered = y.copy()
    avg, std = _window_stats(y, 0, lag)
    for i in range(lag, n):
        if abs(y[i] - avg) > threshold * std:
            signals[i] = 1 if y[i] > avg else -1
            filtered[i] = influence * y[i] + (1 - influence) * filtered[i - 1]
        else:
            filtered[i] = y[i]
        avg, std = _window_stats(filtered, i - lag + 1, lag)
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


@numba.njit(cache=True, nogil=True)
def _zscore_resume(y: np.ndarray, window: np.ndarray, n_seen: int, stats: np.ndarray,
                   lag: int, threshold: float, influence: float) -> np.ndarray:
    """:func:`_zscore` continued: ``window`` holds the last min(n_seen, lag) filtered
    samples (oldest first; updated in place), ``stats`` the moving (mean, std) once
    n_seen >= lag (updated in place); the same operations in the same order."""
    n = y.size
    signals = np.zeros(n, dtype=np.int8)
    for k in range(n):
        if n_seen < lag:
            window[n_seen] = y[k]
            n_seen += 1
            if n_seen == lag:
                stats[0], stats[1] = _window_stats(window, 0, lag)
            continue
        avg, std = stats[0], stats[1]
        last = window[lag - 1]
        if abs(y[k] - avg) > threshold * std:
            signals[k] = 1 if y[k] > avg else -1
            f = influence * y[k] + (1 - influence) * last
        else:
            f = y[k]
        for j in range(lag - 1):
            window[j] = window[j + 1]
        window[lag - 1] = f
        n_seen += 1
        stats[0], stats[1] = _window_stats(window, 0, lag)
    return signals


@dataclass
class ZScoreStream:
    """The smoothed z-score of one series fed in pieces (see the module).

    Attributes
    ----------
    lag, threshold, influence : as :func:`smoothed_zscore`
    n_seen : samples fed so far
    window : the last min(n_seen, lag) filtered samples, oldest first
    stats : the moving (mean, std) once ``n_seen >= lag``
    """

    lag: int
    threshold: float
    influence: float
    n_seen: int = 0
    window: np.ndarray = field(default=None)
    stats: np.ndarray = field(default=None)

    def __post_init__(self) -> None:
        if self.lag < 1:
            raise ValueError(f"lag {self.lag}: at least 1 sample")
        self.window = np.zeros(self.lag) if self.window is None else \
            np.array(self.window, dtype=np.float64)
        self.stats = np.zeros(2) if self.stats is None else np.array(self.stats, np.float64)

    def push(self, y: np.ndarray) -> np.ndarray:
        """The int8 signals of the next samples ``y`` (as :func:`smoothed_zscore` gives
        them within the whole series)."""
        y = np.ascontiguousarray(y, dtype=np.float64)
        out = _zscore_resume(y, self.window, self.n_seen, self.stats, int(self.lag),
                             float(self.threshold), float(self.influence))
        self.n_seen += y.size
        return out

    def to_dict(self) -> dict:
        """The state, JSON-ready (floats as Python floats: exact through JSON)."""
        return {"lag": self.lag, "threshold": self.threshold, "influence": self.influence,
                "n_seen": self.n_seen, "window": self.window.tolist(),
                "stats": self.stats.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> ZScoreStream:
        """:meth:`to_dict` read back."""
        return cls(d["lag"], d["threshold"], d["influence"], d["n_seen"], d["window"],
                   d["stats"])
