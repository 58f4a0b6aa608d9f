"""The matching's evidence about an event's class, calibrated on labelled events.

For an event and a task, the matching gives every class c that H_red holds a best
distance d_c (the smallest sdist over its hypotheses). Raw distances favour classes whose
simulations activate few cells: the Hamming distance of a sparse simulation to any event
is small (about the event's own ones), so the raw nearest class is biased towards small
footprints. The evidence model corrects that with a conditional logit over the classes
H_red holds,

    P(c | event) = exp(u_c) / sum_{c' in H_red} exp(u_c'),
    u_c = b_c - w . x_c,    x_c = (e_c, sqrt(e_c), log(1 + r_c)),

with e_c = (d_c - d_min) / max(d_min, 1) the relative excess over the event's smallest
distance, r_c the class's rank (0 = nearest) among the classes H_red holds, b_c a bias
per class (L2-regularised) and w three shared weights. It is fit by maximum likelihood on
the events of the training split, whose H_red holds their true class: the matching
alone, calibrated, never seeing the classifier.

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


@dataclass(frozen=True)
class MatchingEvidence:
    """A fitted evidence model of one task.

    Attributes
    ----------
    bias : np.ndarray
        (n_classes,) b_c.
    weights : np.ndarray
        (3,) w of the excess, its square root and the log rank.
    n_fit : int
        Labelled events it was fit on.
    """

    bias: np.ndarray
    weights: np.ndarray
    n_fit: int

    def log_proba(self, distances: np.ndarray) -> np.ndarray:
        """log P(c | event), (n_events, n_classes); -inf where H_red holds no hypothesis
        of c, and -inf everywhere for an event with an empty H_red."""
        finite, x = features(distances)
        u = np.where(finite, self.bias[None, :] - x @ self.weights, -np.inf)
        return _log_softmax(u)


def features(distances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which classes H_red holds and their features x_c.

    Parameters
    ----------
    distances : (n_events, n_classes) best sdist per class, inf where H_red holds none.

    Returns
    -------
    finite : bool (n_events, n_classes)
    x : float (n_events, n_classes, 3); zeros where not finite
    """
    finite = np.isfinite(distances)
    d = np.where(finite, distances, np.inf)
    d_min = d.min(axis=1, keepdims=True)
    base = np.where(np.isfinite(d_min), d_min, 1.0)
    excess = np.where(finite, (d - base) / np.maximum(base, 1.0), 0.0)
    order = np.argsort(d, axis=1, kind="stable")
    rank = np.empty_like(order)
    np.put_along_axis(rank, order, np.arange(d.shape[1])[None, :].repeat(d.shape[0], 0), 1)
    x = np.stack([excess, np.sqrt(excess), np.log1p(rank)], axis=-1)
    return finite, np.where(finite[..., None], x, 0.0)


def _log_softmax(u: np.ndarray) -> np.ndarray:
    m = u.max(axis=1, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    s = np.exp(u - m).sum(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s > 0, u - m - np.log(s), -np.inf)


def fit(distances: np.ndarray, truth: np.ndarray, n_classes: int, l2: float = 1e-3
        ) -> MatchingEvidence:
    """Maximum-likelihood fit on labelled events (the training split).

    Parameters
    ----------
    distances : (n_events, n_classes) best sdist per class (inf: not in H_red).
    truth : int (n_events,) index of the true class, -1 for none.
    l2 : weight of the biases' L2 penalty (per event).

    Only events whose H_red holds their true class and at least two classes inform the
    choice; with none, the model is the raw nearest class (zero biases, rank weight 1).
    A class that is the true one of none of them keeps bias 0 (see the module).
    """
    finite, x = features(distances)
    t = np.asarray(truth)
    ok = (t >= 0) & (finite.sum(axis=1) >= 2)
    ok[ok] &= finite[np.flatnonzero(ok), t[ok]]
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return MatchingEvidence(np.zeros(n_classes), np.array([0.0, 0.0, 1.0]), 0)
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

    theta0 = np.concatenate([np.zeros(n_classes), np.array([0.0, 0.0, 1.0])])
    seen = np.bincount(ts, minlength=n_classes) > 0
    bounds = [(None, None) if s else (0.0, 0.0) for s in seen] + [(None, None)] * 3
    res = minimize(nll, theta0, jac=True, method="L-BFGS-B", bounds=bounds)
    return MatchingEvidence(res.x[:n_classes], res.x[n_classes:], int(idx.size))
