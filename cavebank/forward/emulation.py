"""Detection emulation: simulated readings through the sensor's deadband reporting and
the inverse side's smoothed z-score, as recorded events are made.

A recorded activation matrix B(E) is not "a part within range": a sensor reports only
when its reading moved more than a deadband from its last report, the smoothed z-score
(:func:`cavebank.zscore.smoothed_zscore`) runs over those reports, and an activated
report holds until the sensor's next report (:func:`cavebank.inverse.detect.event_matrix`).
Strong parts (engines, bogies) are seen metres away, a sensor whose reading falls back
within the deadband stays activated, and a second part passing the same sensor meets a
band that the first one raised. The forward model reproduces that chain on its own
signal: per sensor, the deviation |s| = |(A s(t) + n_x, n_y, n_z)| with A in nT per unit
signal and white noise n in nT, a quiet prefix of ``lag`` noise-only samples (the
heartbeats before the object), reports on the deadband, the z-score over the prefix and
the reports, and every positively signalled report held to the next. Rows run from the
first to the last signalled report (nothing is held past the event's last activated
sample).

:func:`emulate_literal` is the literal reference (a plain loop per sensor and
:func:`cavebank.zscore.smoothed_zscore_reference`); :func:`emulate` is compiled and
must equal it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from cavebank.levels import thermometer
from cavebank.zscore import _zscore, smoothed_zscore_reference


@dataclass(frozen=True)
class ReportingModel:
    """How simulated readings become activations.

    Attributes
    ----------
    nT_per_unit : float
        Field of a unit signal (a main-gear wheel right above the sensor), nT.
    deadband_nT : float
        A sensor reports when its deviation moved more than this from its last report, nT.
    noise_nT : float
        White noise per axis, standard deviation, nT.
    lag, threshold, influence :
        The smoothed z-score of the inverse side (``catalog/inverse.yaml`` detection).
    """

    nT_per_unit: float
    deadband_nT: float
    noise_nT: float
    lag: int
    threshold: float
    influence: float


def noise(rng: np.random.Generator, n_steps: int, n_sensors: int, m: ReportingModel
          ) -> np.ndarray:
    """Standard normal noise of the quiet prefix and the window: (lag + n_steps,
    n_sensors, 3) float32, scaled by ``noise_nT`` where used. Zeros, and nothing drawn
    from ``rng``, when ``noise_nT`` is 0 (the draw would cost more than the rest of a
    simulation)."""
    shape = (m.lag + n_steps, n_sensors, 3)
    if m.noise_nT == 0:
        return np.zeros(shape, dtype=np.float32)
    return rng.standard_normal(shape, dtype=np.float32)


def _trim(held: np.ndarray, level: np.ndarray, signalled: np.ndarray,
          levels_nT: tuple[float, ...]) -> np.ndarray:
    rows = np.flatnonzero(signalled)
    if rows.size == 0:
        return np.zeros((0, held.shape[1] * (1 + len(levels_nT))), dtype=bool)
    span = slice(rows[0], rows[-1] + 1)
    return thermometer(held[span], level[span], levels_nT) if levels_nT else held[span]


def _deviation(a: float, n: np.ndarray) -> float:
    x0 = a + n[0]
    return math.sqrt(x0 * x0 + n[1] * n[1] + n[2] * n[2])


def _held_literal(signal: np.ndarray, eps: np.ndarray, m: ReportingModel
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The held activations, their held deviations (nT) and the signalled rows of a
    simulated signal, one sensor at a time (the literal reference)."""
    n_steps, n_sensors = signal.shape
    held = np.zeros((n_steps, n_sensors), dtype=bool)
    level = np.zeros((n_steps, n_sensors))
    signalled = np.zeros(n_steps, dtype=bool)
    sd = m.noise_nT
    for j in range(n_sensors):
        y = [_deviation(0.0, sd * eps[q, j].astype(float)) for q in range(m.lag)]
        steps, last = [], y[-1]
        for k in range(n_steps):
            dev = _deviation(m.nT_per_unit * signal[k, j], sd * eps[m.lag + k, j].astype(float))
            if abs(dev - last) > m.deadband_nT:
                y.append(dev)
                steps.append(k)
                last = dev
        z = smoothed_zscore_reference(np.array(y), m.lag, m.threshold, m.influence)[m.lag:]
        for r, k in enumerate(steps):
            if z[r] > 0:
                stop = steps[r + 1] if r + 1 < len(steps) else n_steps
                held[k:stop, j] = True
                level[k:stop, j] = y[m.lag + r]
                signalled[k] = True
    return held, level, signalled


def emulate_literal(signal: np.ndarray, eps: np.ndarray, m: ReportingModel,
                        levels_nT: tuple[float, ...] = ()) -> np.ndarray:
    """Reference: the activation matrix of a simulated signal, one sensor at a time.

    Parameters
    ----------
    signal : float (n_steps, n_sensors), the forward model's signal (unit: a gear part
        right above the sensor)
    eps : :func:`noise` for the window
    levels_nT : thresholds of the deviation of the held report, nT: with any, the matrix
        is thermometer-coded (:func:`cavebank.levels.thermometer`)

    Returns
    -------
    bool (n_rows, n_sensors x (1 + len(levels_nT))), from the first to the last
    signalled report
    """
    return _trim(*_held_literal(signal, eps, m), levels_nT)


def deviation_literal(signal: np.ndarray, eps: np.ndarray, m: ReportingModel) -> np.ndarray:
    """Reference: the held deviation |s| (nT) of every activated cell of the activation
    matrix of a simulated signal (0 elsewhere), rows as :func:`emulate_literal`."""
    held, level, signalled = _held_literal(signal, eps, m)
    return _trim_deviation(held, level, signalled)


def _trim_deviation(held: np.ndarray, level: np.ndarray, signalled: np.ndarray
                    ) -> np.ndarray:
    rows = np.flatnonzero(signalled)
    if rows.size == 0:
        return np.zeros((0, held.shape[1]))
    span = slice(rows[0], rows[-1] + 1)
    return np.where(held[span], level[span], 0.0)


@numba.njit(cache=True, nogil=True)
def _activations(signal, eps, a, deadband, sd, lag, threshold, influence, held, level,
                 signalled):
    n_steps, n_sensors = signal.shape
    y = np.empty(lag + n_steps)
    step = np.empty(n_steps, np.int64)
    for j in range(n_sensors):
        for q in range(lag):
            x0, x1, x2 = sd * eps[q, j, 0], sd * eps[q, j, 1], sd * eps[q, j, 2]
            y[q] = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        m, last = lag, y[lag - 1]
        for k in range(n_steps):
            x0 = a * signal[k, j] + sd * eps[lag + k, j, 0]
            x1, x2 = sd * eps[lag + k, j, 1], sd * eps[lag + k, j, 2]
            dev = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
            if abs(dev - last) > deadband:
                y[m] = dev
                step[m - lag] = k
                m += 1
                last = dev
        if m == lag:
            continue
        # the smoothed z-score over the quiet prefix and the reports (cavebank.inverse.detect)
        z = _zscore(y[:m], lag, threshold, influence)
        for i in range(lag, m):
            if z[i] > 0:
                k0 = step[i - lag]
                k1 = step[i - lag + 1] if i + 1 < m else n_steps
                signalled[k0] = True
                for k in range(k0, k1):
                    held[k, j] = True
                if level.shape[0]:                  # only when levels are asked for
                    for k in range(k0, k1):
                        level[k, j] = y[i]


def _held(signal: np.ndarray, eps: np.ndarray, m: ReportingModel, with_level: bool
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The compiled :func:`_held_literal`; the held deviations (a float per cell) only
    ``with_level``."""
    n_steps, n_sensors = signal.shape
    held = np.zeros((n_steps, n_sensors), dtype=bool)
    level = np.zeros((n_steps, n_sensors) if with_level else (0, n_sensors))
    signalled = np.zeros(n_steps, dtype=bool)
    _activations(np.ascontiguousarray(signal, dtype=np.float64), eps, float(m.nT_per_unit),
                 float(m.deadband_nT), float(m.noise_nT), int(m.lag), float(m.threshold),
                 float(m.influence), held, level, signalled)
    return held, level, signalled


def emulate(signal: np.ndarray, eps: np.ndarray, m: ReportingModel,
                levels_nT: tuple[float, ...] = ()) -> np.ndarray:
    """The activation matrix of a simulated signal (compiled; equal to
    :func:`emulate_literal`)."""
    return _trim(*_held(signal, eps, m, bool(levels_nT)), levels_nT)


def emulate_deviation(signal: np.ndarray, eps: np.ndarray, m: ReportingModel) -> np.ndarray:
    """The held deviation |s| (nT) of every activated cell of the activation matrix of a
    simulated signal, 0 elsewhere (compiled; equal to :func:`deviation_literal`): the
    recorded side's :func:`cavebank.inverse.detect.event_deviation` on B(E)'s ones."""
    return _trim_deviation(*_held(signal, eps, m, True))


def emulate_with_deviation(signal: np.ndarray, eps: np.ndarray, m: ReportingModel
                           ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`emulate` and :func:`emulate_deviation` of one signal from one emulation:
    the activation matrix and the held deviation (nT) of its cells, the same rows."""
    held, level, signalled = _held(signal, eps, m, True)
    return _trim(held, level, signalled, ()), _trim_deviation(held, level, signalled)
