"""The matching's evidence about an event's class, calibrated on labelled events.

For an event and a task, the matching gives every class c that H_red holds a best
distance d_c (the smallest sdist over its hypotheses). Raw distances favour classes whose
simulations activate few cells: the Hamming distance of a sparse simulation to any event
is small (about the event's own ones), so the raw nearest class is biased towards small
footprints. The evidence model corrects that with a conditional logit over the classes
H_red holds,

    P(c | event) = exp(u_c) / sum_{c' in H_red} exp(u_c'),
    u_c = b_c - w . x_c,    x_c = (e_c, sqrt(e_c), log(1 + r_c)[, log(1 + v_c)]),

with e_c = (d_c - d_min) / max(d_min, 1) the relative excess over the event's smallest
distance, r_c the class's rank (0 = nearest) among the classes H_red holds, b_c a bias
per class (L2-regularised) and w shared weights. The optional v_c are the class's votes:
how many of the event's :data:`VOTES` nearest hypotheses (ties by bank index) are of
class c, the k-nearest-neighbour rule's count (Cover and Hart, IEEE Trans. Inf. Theory
13, 1967). The best distance alone says nothing of how much of the class's motion grid
lies near the event; a true class usually has several neighbouring motions near it, a
wrong one its single best. It is fit by maximum likelihood on the events of the training
split, whose H_red holds their true class: the matching alone, calibrated, never seeing
the classifier.

A class that is never the true one among those events keeps b_c = 0. From absence alone
the likelihood would drive its bias down (it is only ever a wrong class in the softmax),
which teaches the matching that a type the training never saw is never there: the open
vocabulary could then not name it. Measured on the two-year world with 20 held-out
types (docs/measurements.md), the fitted biases put their true type first for 5.9 % of
their test events and 0 bias for 10.2 %, at 1 point of validation top-1 over the seen
types. How rare a type is belongs to the classifier's ``Unknown`` and the open
vocabulary's rule, not to the matching's likelihood.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

#: The event's nearest hypotheses whose classes are counted as votes (v_c). Chosen on
#: check-seed's validation days (662 events, the evidence fit on its training split,
#: motion-only store): the matching alone's type accuracy 54.4 % without votes, 56.2 % with
#: the 10 nearest, 57.1 % with 20, 57.6 % with 50 (+3.2 [+1.3, +4.9] by day), 57.3 % with
#: 100 and 56.3 % with 200 (docs/measurements.md, "The matching's votes").
VOTES = 50


@dataclass(frozen=True)
class MatchingEvidence:
    """A fitted evidence model of one task.

    Attributes
    ----------
    bias : np.ndarray
        (n_classes,) b_c.
    weights : np.ndarray
        (3,) w of the excess, its square root and the log rank; (4,) with the log votes
        after them (a model fit with votes).
    n_fit : int
        Labelled events it was fit on.
    """

    bias: np.ndarray
    weights: np.ndarray
    n_fit: int

    @property
    def voted(self) -> bool:
        """Whether the model reads the votes v_c (it was fit with them)."""
        return self.weights.size == 4

    def log_proba(self, distances: np.ndarray, votes: np.ndarray | None = None
                  ) -> np.ndarray:
        """log P(c | event), (n_events, n_classes); -inf where H_red holds no hypothesis
        of c, and -inf everywhere for an event with an empty H_red.

        Raises
        ------
        ValueError
            If the model was fit with votes and none are given, or the other way round.
        """
        if self.voted != (votes is not None):
            raise ValueError("the evidence model was fit " + ("with" if self.voted else
                             "without") + " the votes of the nearest hypotheses; "
                             "give them " + ("too" if self.voted else "no votes"))
        finite, x = features(distances, votes)
        u = np.where(finite, self.bias[None, :] - x @ self.weights, -np.inf)
        return _log_softmax(u)


def features(distances: np.ndarray, votes: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """Which classes H_red holds and their features x_c.

    Parameters
    ----------
    distances : (n_events, n_classes) best sdist per class, inf where H_red holds none.
    votes : (n_events, n_classes) each class's hypotheses among the event's nearest
        (:data:`VOTES`); None: no vote feature.

    Returns
    -------
    finite : bool (n_events, n_classes)
    x : float (n_events, n_classes, 3, or 4 with votes); zeros where not finite
    """
    finite = np.isfinite(distances)
    d = np.where(finite, distances, np.inf)
    d_min = d.min(axis=1, keepdims=True)
    base = np.where(np.isfinite(d_min), d_min, 1.0)
    excess = np.where(finite, (d - base) / np.maximum(base, 1.0), 0.0)
    order = np.argsort(d, axis=1, kind="stable")
    rank = np.empty_like(order)
    np.put_along_axis(rank, order, np.arange(d.shape[1])[None, :].repeat(d.shape[0], 0), 1)
    columns = [excess, np.sqrt(excess), np.log1p(rank)]
    if votes is not None:
        columns.append(np.log1p(np.asarray(votes, dtype=np.float64)))
    x = np.stack(columns, axis=-1)
    return finite, np.where(finite[..., None], x, 0.0)


def _log_softmax(u: np.ndarray) -> np.ndarray:
    m = u.max(axis=1, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    s = np.exp(u - m).sum(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s > 0, u - m - np.log(s), -np.inf)


def fit(distances: np.ndarray, truth: np.ndarray, n_classes: int, l2: float = 1e-3,
        votes: np.ndarray | None = None) -> MatchingEvidence:
    """Maximum-likelihood fit on labelled events (the training split).

    Parameters
    ----------
    distances : (n_events, n_classes) best sdist per class (inf: not in H_red).
    truth : int (n_events,) index of the true class, -1 for none.
    l2 : weight of the biases' L2 penalty (per event).
    votes : (n_events, n_classes) the classes' votes (see :func:`features`); None: a
        model without them.

    Only events whose H_red holds their true class and at least two classes inform the
    choice; with none, the model is the raw nearest class (zero biases, rank weight 1,
    and a vote weight 0). A class that is the true one of none of them keeps bias 0 (see
    the module).
    """
    finite, x = features(distances, votes)
    start = np.array([0.0, 0.0, 1.0] + [0.0] * (x.shape[-1] - 3))
    t = np.asarray(truth)
    ok = (t >= 0) & (finite.sum(axis=1) >= 2)
    ok[ok] &= finite[np.flatnonzero(ok), t[ok]]
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return MatchingEvidence(np.zeros(n_classes), start, 0)
    fin, xs, ts = finite[idx], x[idx], t[idx]
    rows = np.arange(idx.size)
    onehot = np.zeros((idx.size, n_classes))
    onehot[rows, ts] = 1.0

    def nll(theta: np.ndarray) -> tuple[float, np.ndarray]:
        b, w = theta[:n_classes], theta[n_classes:]
        u = np.where(fin, b[None, :] - xs @ w, -np.inf)
        lp = _log_softmax(u)
        p = np.exp(lp)
        value = -lp[rows, ts].mean() + l2 * float(b @ b)
        grad_b = (p - onehot).mean(axis=0) + 2 * l2 * b
        # d(-log p_y)/dw = x_y - sum_c p_c x_c
        grad_w = (xs[rows, ts] - np.einsum("nc,ncf->nf", p, xs)).mean(axis=0)
        return value, np.concatenate([grad_b, grad_w])

    theta0 = np.concatenate([np.zeros(n_classes), start])
    seen = np.bincount(ts, minlength=n_classes) > 0
    bounds = [(None, None) if s else (0.0, 0.0) for s in seen] + [(None, None)] * start.size
    res = minimize(nll, theta0, jac=True, method="L-BFGS-B", bounds=bounds)
    return MatchingEvidence(res.x[:n_classes], res.x[n_classes:], int(idx.size))
