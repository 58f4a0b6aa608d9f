"""Weighted precision, recall and F1 (the paper's Table 1), written out."""

from __future__ import annotations

import numpy as np


def weighted_prf(y_true: np.ndarray, y_pred: np.ndarray) -> tuple[float, float, float]:
    """Support-weighted precision, recall and F1 over the classes of y_true and y_pred.

    Per class c: precision = TP / predicted c (0 when nothing is predicted c), recall =
    TP / true c, F1 = 2 P R / (P + R) (0 when both are 0); each weighted by the number of
    true c (as ``sklearn.metrics.precision_recall_fscore_support(average="weighted",
    zero_division=0)``).
    """
    y_true, y_pred = np.asarray(y_true), np.asarray(y_pred)
    if y_true.size == 0:
        return 0.0, 0.0, 0.0
    labels = np.union1d(y_true, y_pred)
    p_sum = r_sum = f_sum = 0.0
    for c in labels:
        support = np.sum(y_true == c)
        if support == 0:
            continue
        tp = np.sum((y_true == c) & (y_pred == c))
        predicted = np.sum(y_pred == c)
        p = tp / predicted if predicted else 0.0
        r = tp / support
        f = 2 * p * r / (p + r) if p + r else 0.0
        p_sum += support * p
        r_sum += support * r
        f_sum += support * f
    n = y_true.size
    return float(p_sum / n), float(r_sum / n), float(f_sum / n)
