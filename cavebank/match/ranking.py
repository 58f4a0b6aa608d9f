"""Ranking the hypotheses of one event by sdist: H̃, top-k, dissimilarity groups.

- Dissimilarity groups G_1, G_2, ...: the hypotheses of H_red with equal sdist, in order
  of distance; group rank 1 holds the smallest distance. H̃ = G_1.
- Group rank of a class (a type, a cat17 category, an ARC letter): the rank of the group
  holding that class's best hypothesis; 0 when the class has no hypothesis in H_red.
- Top-k: the k hypotheses of smallest distance, ties in bank order.
- Predicted class of a task, the tie rule: the class with the most hypotheses in G_1;
  a tie goes to the one with more in G_2, then G_3, and so on; a tie through every group
  to the smallest label (alphabetical), so the answer never depends on the order of
  computation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cavebank.settings import TASKS


@dataclass(frozen=True)
class EventRanking:
    """The ranked hypotheses of one event.

    Attributes
    ----------
    n_hred : int
        Size of H_red.
    d_min : int
        sdist of H̃ (-1 when H_red is empty).
    htilde : int64 array
        Bank indices of H̃, sorted.
    top_hypotheses, top_distances : int64 arrays
        The top-k.
    n_groups : int
    predicted : dict task -> str
        Empty string when H_red is empty.
    group_rank : dict task -> int
        Group rank of the true class (0: not in H_red, -1: truth unknown).
    """

    n_hred: int
    d_min: int
    htilde: np.ndarray
    top_hypotheses: np.ndarray
    top_distances: np.ndarray
    n_groups: int
    predicted: dict[str, str]
    group_rank: dict[str, int]


def predict(labels: np.ndarray, group: np.ndarray) -> str:
    """The predicted class of one task by the tie rule above.

    Parameters
    ----------
    labels : str array, the class of every hypothesis of H_red
    group : int array, the group rank (1-based) of every hypothesis of H_red
    """
    if labels.size == 0:
        return ""
    classes, cls_idx = np.unique(labels, return_inverse=True)
    first = group == 1
    counts = np.bincount(cls_idx[first], minlength=classes.size)
    candidates = np.flatnonzero(counts == counts.max())
    g = 2
    n_groups = int(group.max())
    while candidates.size > 1 and g <= n_groups:
        in_g = group == g
        c = np.bincount(cls_idx[in_g], minlength=classes.size)[candidates]
        candidates = candidates[c == c.max()]
        g += 1
    return str(classes[candidates[0]])                 # np.unique sorts: the smallest label


def rank_event(hypotheses: np.ndarray, distances: np.ndarray, labels: dict[str, np.ndarray],
               truth: dict[str, str], top_k: int = 10) -> EventRanking:
    """Rank H_red of one event.

    Parameters
    ----------
    hypotheses : int64 (n,) bank indices of H_red
    distances : int64 (n,) their sdist to the event
    labels : task -> str array over the whole bank (type, cat17, arc)
    truth : task -> true class, empty string when unknown
    top_k : int
    """
    order = np.lexsort((hypotheses, distances))
    hypotheses, distances = hypotheses[order], distances[order]
    values, group = np.unique(distances, return_inverse=True)
    group = group.astype(np.int64) + 1
    if hypotheses.size == 0:
        return EventRanking(0, -1, hypotheses, hypotheses, distances, 0,
                            dict.fromkeys(TASKS, ""),
                            {t: (-1 if not truth.get(t) else 0) for t in TASKS})
    predicted, ranks = {}, {}
    for task in TASKS:
        lab = labels[task][hypotheses]
        predicted[task] = predict(lab, group)
        true = truth.get(task, "")
        if not true:
            ranks[task] = -1
        else:
            hit = np.flatnonzero(lab == true)
            ranks[task] = int(group[hit[0]]) if hit.size else 0   # sorted: first is best
    return EventRanking(int(hypotheses.size), int(values[0]),
                        np.sort(hypotheses[group == 1]), hypotheses[:top_k],
                        distances[:top_k], int(values.size), predicted, ranks)
