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
"""

from __future__ import annotations

import math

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
