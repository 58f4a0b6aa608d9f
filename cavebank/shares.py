"""Shares of events per class: the plain share of an outcome (the true class in group
ranks 1-3, say) is led by the frequent classes; its mean over the classes counts each
class once. Beside each other they tell a gain on every class from one that moves the
ranks toward the frequent classes.
"""

from __future__ import annotations

import numpy as np


def per_class_share(hit: np.ndarray, truth: np.ndarray) -> float:
    """The share of ``hit`` events averaged over the classes of ``truth``: each true class
    counts once, however many events it has (the balanced share; NaN without events).
    Beside the plain share it tells a gain on every class from one that moves the ranks
    toward the frequent classes, a prior the classifiers already hold.

    Parameters
    ----------
    hit : (n_events,) bool, e.g. the true class in group ranks 1-3
    truth : (n_events,) each event's true class
    """
    hit, truth = np.asarray(hit, bool), np.asarray(truth)
    if not hit.size:
        return float("nan")
    classes, index = np.unique(truth, return_inverse=True)
    return float(np.mean(np.bincount(index, weights=hit, minlength=classes.size)
                         / np.bincount(index, minlength=classes.size)))
