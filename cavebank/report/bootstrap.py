"""Paired bootstrap intervals of a weighted-F1 gain, resampled by day.

Two answers A and B of the same test events (CavePerception and phi(E) restricted to
H_red, say) differ in weighted F1 (:func:`cavebank.classify.metrics.weighted_prf`) by
F1(A) - F1(B). Events of one day share their traffic, weather and sensor state, so the
resampling unit is the day (a cluster bootstrap; Field and Welsh, JRSS B 69:369, 2007):
each replicate draws as many days as the test has, with replacement, takes every event of
each drawn day as often as the day was drawn, and scores both answers on that same
sample (paired). The interval is the 2.5 and 97.5 percentiles of the replicates' gains.

:func:`day_bootstrap` computes a replicate from per-day confusion counts (true positives,
predictions and support per class and day, summed with the days' multiplicities);
:func:`day_bootstrap_literal` builds each replicate's events and scores them with
``weighted_prf``. Both draw the same days from the same seed and must agree.
:func:`share_bootstrap` does the same for the difference of two shares of hits.
"""

from __future__ import annotations

import numpy as np

from cavebank.classify.metrics import weighted_prf


def _draws(n_days: int, n_replicates: int, seed: int) -> np.ndarray:
    """(n_replicates, n_days) multiplicity of each day in each replicate."""
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, n_days, size=(n_replicates, n_days))
    return np.stack([np.bincount(p, minlength=n_days) for p in pick])


def _per_day(truth: np.ndarray, answer: np.ndarray, day_index: np.ndarray, n_days: int,
             classes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per day and class: true positives, predictions, support ((n_days, n_classes) each)."""
    t = np.searchsorted(classes, truth)
    a = np.searchsorted(classes, answer)
    k = classes.size
    tp = np.zeros((n_days, k))
    pred = np.zeros((n_days, k))
    sup = np.zeros((n_days, k))
    np.add.at(sup, (day_index, t), 1)
    np.add.at(pred, (day_index, a), 1)
    hit = t == a
    np.add.at(tp, (day_index[hit], t[hit]), 1)
    return tp, pred, sup


def _weighted_f1(tp: np.ndarray, pred: np.ndarray, sup: np.ndarray) -> np.ndarray:
    """Weighted F1 of summed counts (rows: replicates), as ``weighted_prf`` defines it."""
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.where(pred > 0, tp / pred, 0.0)
        r = np.where(sup > 0, tp / sup, 0.0)
        f = np.where(p + r > 0, 2 * p * r / (p + r), 0.0)
    n = sup.sum(axis=1)
    return np.where(n > 0, (sup * f).sum(axis=1) / np.maximum(n, 1), 0.0)


def day_bootstrap(truth: np.ndarray, a: np.ndarray, b: np.ndarray, days: np.ndarray,
                  n_replicates: int = 2000, seed: int = 0) -> np.ndarray:
    """The replicates' gains F1(a) - F1(b) (n_replicates,), resampled by day.

    Parameters
    ----------
    truth, a, b : the true classes and two answers of the same events (str)
    days : each event's day
    """
    truth, a, b = (np.asarray(x).astype(str) for x in (truth, a, b))
    labels, day_index = np.unique(np.asarray(days), return_inverse=True)
    classes = np.union1d(np.union1d(truth, a), b)
    w = _draws(labels.size, n_replicates, seed)
    out = []
    for answer in (a, b):
        tp, pred, sup = _per_day(truth, answer, day_index, labels.size, classes)
        out.append(_weighted_f1(w @ tp, w @ pred, w @ sup))
    return out[0] - out[1]


def day_bootstrap_literal(truth: np.ndarray, a: np.ndarray, b: np.ndarray, days: np.ndarray,
                          n_replicates: int = 2000, seed: int = 0) -> np.ndarray:
    """:func:`day_bootstrap` written out: each replicate's events gathered and scored."""
    truth, a, b = (np.asarray(x).astype(str) for x in (truth, a, b))
    labels, day_index = np.unique(np.asarray(days), return_inverse=True)
    members = [np.flatnonzero(day_index == d) for d in range(labels.size)]
    out = np.zeros(n_replicates)
    for r, counts in enumerate(_draws(labels.size, n_replicates, seed)):
        idx = np.concatenate([np.tile(members[d], c) for d, c in enumerate(counts) if c]
                             or [np.zeros(0, np.int64)])
        out[r] = weighted_prf(truth[idx], a[idx])[2] - weighted_prf(truth[idx], b[idx])[2]
    return out


def share_bootstrap(a: np.ndarray, b: np.ndarray, days: np.ndarray,
                    n_replicates: int = 2000, seed: int = 0) -> np.ndarray:
    """The replicates' gains share(a) - share(b) (n_replicates,), resampled by day: two
    hit indicators of the same events (the true type in group ranks 1-3 under two
    models, say), each replicate's share its drawn events' mean, as a fraction.

    Parameters
    ----------
    a, b : hits of the same events (bool)
    days : each event's day
    """
    a, b = (np.asarray(x, dtype=float) for x in (a, b))
    labels, day_index = np.unique(np.asarray(days), return_inverse=True)
    w = _draws(labels.size, n_replicates, seed)
    count = w @ np.bincount(day_index, minlength=labels.size)
    return (w @ np.bincount(day_index, weights=a - b, minlength=labels.size)) / count


def interval(gains: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """The percentile interval of the replicates' gains."""
    lo, hi = np.percentile(gains, [50 * (1 - level), 50 * (1 + level)])
    return float(lo), float(hi)
