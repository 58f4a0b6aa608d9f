"""Ranking the hypotheses of one event by sdist: H̃, top-k, dissimilarity groups.

- Dissimilarity groups G_1, G_2, ...: the hypotheses of H_red with equal sdist, in order
  of distance; group rank 1 holds the smallest distance. H̃ = G_1.
- Group rank of a class (a type, a cat17 category, an ARC letter): the rank of the group
  holding that class's best hypothesis; 0 when the class has no hypothesis in H_red.
- Class rank of a class: 1 + the number of other classes whose best hypothesis is
  strictly nearer than its own (classes whose best tie share a rank); 0 as above. The
  group rank counts hypotheses: a wrong type with several motions nearer than the true
  type's best takes several groups, where it takes one class rank. With sdist's integer
  distances many hypotheses tie in one group; with a real-valued score (the signal
  score) each hypothesis is a group of its own and the two ranks part most.
- Top-k: the k hypotheses of smallest distance, ties in bank order.
- Predicted class of a task, the tie rule: the class with the most hypotheses in G_1;
  a tie goes to the one with more in G_2, then G_3, and so on; a tie through every group
  to the smallest label (alphabetical), so the answer never depends on the order of
  computation.
- An event that cannot be matched (no activated cell on the sensors the distance counts:
  no hypothesis is nearer to it than any other, whatever the score) has no groups: no
  H̃, no top-k, no predicted class, and every known true class at group rank 0. Its
  distances would tie, or order the hypotheses by their own size alone, and its "group
  rank 1" would hold most of H_red: counted as a hit, it would credit the matching with
  an answer it never gave.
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
    d_min : int or float
        sdist (or score) of H̃ (-1 when H_red is empty or the event cannot be matched).
    htilde : int64 array
        Bank indices of H̃, sorted.
    top_hypotheses, top_distances : int64 arrays
        The top-k.
    n_groups : int
    predicted : dict task -> str
        Empty string when H_red is empty.
    group_rank : dict task -> int
        Group rank of the true class (0: not in H_red, or the event cannot be matched;
        -1: truth unknown).
    class_rank : dict task -> int
        Class rank of the true class (0 and -1 as the group rank).
    """

    n_hred: int
    d_min: int
    htilde: np.ndarray
    top_hypotheses: np.ndarray
    top_distances: np.ndarray
    n_groups: int
    predicted: dict[str, str]
    group_rank: dict[str, int]
    class_rank: dict[str, int]


class Ranker:
    """Ranks events against one bank's class labels, coded once.

    Every task's labels become integer codes into their sorted distinct classes, so an
    event's ranking counts and compares integers (sorting each event's labels as strings,
    per task, was the matching's slowest step).

    Parameters
    ----------
    labels : task -> str array, the class of every hypothesis of the bank (type, cat17,
        arc)
    """

    def __init__(self, labels: dict[str, np.ndarray]) -> None:
        self.classes: dict[str, np.ndarray] = {}
        self.codes: dict[str, np.ndarray] = {}
        for task in TASKS:
            classes, codes = np.unique(np.asarray(labels[task]).astype(str),
                                       return_inverse=True)
            self.classes[task], self.codes[task] = classes, codes.astype(np.int32)

    def rank(self, hypotheses: np.ndarray, distances: np.ndarray, truth: dict[str, str],
             top_k: int = 10, matchable: bool = True) -> EventRanking:
        """Rank H_red of one event.

        Parameters
        ----------
        hypotheses : int64 (n,) bank indices of H_red
        distances : (n,) their sdist to the event (int), or another score (float)
        truth : task -> true class, empty string when unknown
        top_k : int
        matchable : False for an event with no activated cell on the counted sensors
            (:func:`cavebank.match.matching.matchable`): ranked without groups
        """
        hypotheses = np.asarray(hypotheses, dtype=np.int64)
        distances = np.asarray(distances)                # sdist's integers, or scores
        distances = distances.astype(np.int64 if np.issubdtype(distances.dtype, np.integer)
                                     or distances.size == 0 else np.float64)
        if hypotheses.size == 0 or not matchable:
            none = np.zeros(0, np.int64)
            unranked = {t: (-1 if not truth.get(t) else 0) for t in TASKS}
            return EventRanking(int(hypotheses.size), -1, none, none, distances[:0], 0,
                                dict.fromkeys(TASKS, ""), unranked, dict(unranked))
        order = np.lexsort((hypotheses, distances))
        hypotheses, distances = hypotheses[order], distances[order]
        new_group = np.empty(distances.size, bool)
        new_group[0] = True
        np.not_equal(distances[1:], distances[:-1], out=new_group[1:])
        starts = np.flatnonzero(new_group)              # first position of G_1, G_2, ...
        group = np.cumsum(new_group)                    # 1-based group of every position
        predicted, ranks, class_ranks = {}, {}, {}
        for task in TASKS:
            classes = self.classes[task]
            codes = self.codes[task][hypotheses]
            predicted[task] = str(classes[predict(codes, starts, classes.size)])
            true = truth.get(task, "")
            if not true:
                ranks[task] = class_ranks[task] = -1
                continue
            k = int(np.searchsorted(classes, true))
            hit = np.flatnonzero(codes == k) if k < classes.size and classes[k] == true \
                else np.zeros(0, np.int64)
            if not hit.size:
                ranks[task] = class_ranks[task] = 0
                continue
            ranks[task] = int(group[hit[0]])                      # sorted: first is best
            # the hypotheses strictly nearer than the true class's best are all of other
            # classes (its best is its first): their distinct classes rank above it
            nearer = int(starts[group[hit[0]] - 1])
            class_ranks[task] = 1 + int(np.unique(codes[:nearer]).size)
        return EventRanking(int(hypotheses.size), distances[0].item(),
                            np.sort(hypotheses[:starts[1] if starts.size > 1 else None]),
                            hypotheses[:top_k], distances[:top_k], int(starts.size),
                            predicted, ranks, class_ranks)


def predict(codes: np.ndarray, starts: np.ndarray, n_classes: int) -> int:
    """The predicted class of one task by the tie rule above.

    Parameters
    ----------
    codes : int array, the class code of every hypothesis of H_red, in order of distance
        (codes number the classes in alphabetical order)
    starts : int array, the first position of each dissimilarity group in ``codes``
    n_classes : int

    Returns
    -------
    int
        The code of the predicted class.
    """
    bounds = np.append(starts, codes.size)
    counts = np.bincount(codes[bounds[0]:bounds[1]], minlength=n_classes)
    candidates = np.flatnonzero(counts == counts.max())
    g = 1
    while candidates.size > 1 and g < starts.size:
        c = np.bincount(codes[bounds[g]:bounds[g + 1]], minlength=n_classes)[candidates]
        candidates = candidates[c == c.max()]
        g += 1
    return int(candidates[0])                        # codes in label order: the smallest


def rank_event(hypotheses: np.ndarray, distances: np.ndarray, labels: dict[str, np.ndarray],
               truth: dict[str, str], top_k: int = 10, matchable: bool = True
               ) -> EventRanking:
    """Rank H_red of one event (:meth:`Ranker.rank`, the labels coded for this call).

    Parameters
    ----------
    hypotheses : int64 (n,) bank indices of H_red
    distances : int64 (n,) their sdist to the event
    labels : task -> str array over the whole bank (type, cat17, arc)
    truth : task -> true class, empty string when unknown
    top_k : int
    matchable : see :meth:`Ranker.rank`
    """
    return Ranker(labels).rank(hypotheses, distances, truth, top_k, matchable)
