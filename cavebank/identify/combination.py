"""CavePerception's answer: the inverse model's class probabilities and the forward
model's matching evidence, combined.

For an event and a task (type, cat17, ARC), every class c of the classifier has a
probability p(c) (calibrated, written back as ``proba_<task>``) and, when H_red holds
hypotheses of c, a best distance d_c (the smallest sdist over them; a bank type outside
the classifier's type classes counts for ``Unknown``) and its votes v_c among the
event's nearest hypotheses (:func:`class_distances`). The matching's evidence
P_m(c | event) is the calibrated conditional logit of :mod:`cavebank.identify.evidence`,
fit on the training split. The combined score is

    s(c) = log p(c) + mu * log P_m(c | event)

over the classes that H_red holds (H_red = H_sim ∩ H_real: the others are ruled out).
mu = 0 is the classifier restricted to H_red; large mu is the calibrated matching's best
class. mu is the grid weight of largest mean log-likelihood of the true class under the
combined posterior (:func:`log_likelihood`) on the later half of the validation days
(apart from training and test, and from the earlier half on which the classifiers chose
their search, temperatures and mixture), never on the test. Not weighted F1: on about 330
events its curve over mu is flat within 0.01 and its argmax jumps with a handful of
decisions (check-seed's motion-only ARC: 5.0 on one half of the validation days, 0 on
the other), while the log-likelihood reads every event's probability of its true class
and moves smoothly (identify version 10; docs/measurements.md, "How mu and lambda are
chosen"). An event with an empty H_red keeps the classifier's answer (the matching alone
then has none: :func:`matching_alone`).

An event with no activated cell on the counted sensors (a silent event,
:func:`cavebank.match.matching.matchable`) has no signal score: its distances are sdist's
alone, the simulations' own ones on those sensors, so the classes nearest it are those
whose simulations leave the line as quiet. That says something of the class (a weak
field, a small aircraft: on check-seed's test days CavePerception names the ARC of such
events for 58.5 % with that evidence, phi(E) for 46.9 %), but not what the distance of an
event with cells says: one evidence model for both gave the silent events' near-flat
distances the weights of the others. So every task has two evidence models, fit on the
training split's silent events and on the others; mu is one.

The coarser tasks (cat17, ARC) also hear the type task: the combined type answer as a
distribution q(type) (:func:`type_posterior`), summed over the types of each coarse class
with the shares of the training split (:func:`class_map`), gives P_t(c), and

    s(c) = log p(c) + mu * log P_m(c | event) + lambda * log P_t(c),

lambda chosen in the same way after mu (lambda = 0 is the score above). The type
task carries what the matching knows of the whole geometry (gear, engines, wheelbase),
which a coarse class's evidence, a best distance per class, loses; with a probabilistic
H_red (several ARC letters) it is what lets the matching move the ARC answer.

:func:`fit_combination` fits all of it once, in training (evidence on the training split, mu
and lambda on the validation split), into a :class:`Combination` saved beside the classifiers;
:meth:`Combination.posteriors` only applies it (the identification stage).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from cavebank.classify.dataset import UNKNOWN_CLASS, validation_halves
from cavebank.classify.metrics import weighted_prf
from cavebank.identify import VERSION, evidence, vocabulary
from cavebank.settings import TASKS

WEIGHTS = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0, 5.0)
#: the identify version from which the weights are chosen by log-likelihood; a combination
#: saved before (its file names no version) is refused
LIKELIHOOD_VERSION = 10
#: log-likelihoods within this of the largest (nats per event) are a tie, the smallest
#: weight kept: flat evidence gives every weight the same posterior up to rounding (about
#: 1e-16), and no choice should rest on that
TIE_NATS = 1e-9


def class_codes(bank_labels: np.ndarray, classes: list[str]) -> np.ndarray:
    """For every bank hypothesis, the index of its class among ``classes`` (a type the
    classifier lacks: ``Unknown`` where it has that class, else -1)."""
    index = {c: i for i, c in enumerate(classes)}
    unknown = index.get(UNKNOWN_CLASS, -1)
    return np.array([index.get(str(x), unknown) for x in bank_labels], dtype=np.int64)


def class_distances(score_files: Iterable[Path], event_ids: list[str],
                    codes: dict[str, np.ndarray], n_classes: dict[str, int], votes: int = 0
                    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Per task, the (event, class) best sdist over each event's H_red (inf where H_red
    holds no hypothesis of the class) and the class's votes, for the events
    ``event_ids``; the matching's score files are read once, one at a time.

    The event ids of a file are looked up in one hashed pass (Arrow) and the minima
    taken over flat (event, class) cells; each event's ``votes`` nearest hypotheses
    (by distance, ties by bank index) are merged file by file into a running table.
    :func:`class_distances_reference` is the same by the row
    (``benchmarks/bench_identify.py`` compares them).

    Parameters
    ----------
    codes : task -> :func:`class_codes` of the bank
    n_classes : task -> number of classes
    votes : the nearest hypotheses counted per event (:data:`cavebank.identify.evidence.VOTES`);
        0: no votes (the second dict is empty)

    Returns
    -------
    distances : task -> (n_events, n_classes)
    votes : task -> (n_events, n_classes) how many of the event's ``votes`` nearest
        hypotheses are of each class (a hypothesis of no class takes its place and counts
        for none)
    """
    wanted = pa.array(list(event_ids), pa.string())
    n = len(event_ids)
    out = {t: np.full(n * n_classes[t], np.inf) for t in codes}
    near = _Nearest(n, votes)
    for f in score_files:
        table = pq.read_table(f, columns=["event_id", "hypothesis", "distance"])
        index = pc.index_in(table.column("event_id").cast(pa.string()), value_set=wanted)
        valid = pc.is_valid(index)
        keep = valid.to_numpy(zero_copy_only=False)
        if not keep.any():
            continue
        ev = index.filter(valid).to_numpy().astype(np.int64)
        hyp = table.column("hypothesis").to_numpy().astype(np.int64)[keep]
        d = table.column("distance").to_numpy().astype(np.float64)[keep]
        for task, c in codes.items():
            cl = c[hyp]
            ok = cl >= 0
            np.minimum.at(out[task], ev[ok] * n_classes[task] + cl[ok], d[ok])
        near.merge(ev, d, hyp)
    distances = {t: v.reshape(n, n_classes[t]) for t, v in out.items()}
    return distances, ({t: near.votes(c, n_classes[t]) for t, c in codes.items()}
                       if votes else {})


class _Nearest:
    """Each event's k nearest hypotheses so far: distances and bank indices (n, k),
    sorted by distance then index; empty places hold inf and :data:`_NONE`."""

    def __init__(self, n_events: int, k: int):
        self.k = k
        self.d = np.full((n_events, k), np.inf)
        self.h = np.full((n_events, k), _NONE, dtype=np.int64)

    def merge(self, ev: np.ndarray, d: np.ndarray, hyp: np.ndarray) -> None:
        """Take the rows (event index, distance, hypothesis) of one file in."""
        if not self.k:
            return
        # only a row nearer than the event's k-th so far (or as near, of a smaller index)
        # can enter: after the first files most rows are dropped here
        last_d, last_h = self.d[ev, -1], self.h[ev, -1]
        enter = (d < last_d) | ((d == last_d) & (hyp < last_h))
        if not enter.any():
            return
        ev, d, hyp = ev[enter], d[enter], hyp[enter]
        mine = np.unique(ev)
        e = np.concatenate([np.repeat(mine, self.k), ev])
        dd = np.concatenate([self.d[mine].ravel(), d])
        hh = np.concatenate([self.h[mine].ravel(), hyp])
        order = np.lexsort((hh, dd, e))
        e, dd, hh = e[order], dd[order], hh[order]
        place = np.arange(e.size) - np.searchsorted(e, e, side="left")
        top = place < self.k
        self.d[e[top], place[top]] = dd[top]
        self.h[e[top], place[top]] = hh[top]

    def votes(self, codes: np.ndarray, n_classes: int) -> np.ndarray:
        """(n_events, n_classes) the classes of the nearest hypotheses, counted."""
        out = np.zeros((self.h.shape[0], n_classes))
        held = self.h != _NONE
        rows = np.nonzero(held)[0]
        cl = codes[self.h[held]]
        ok = cl >= 0
        np.add.at(out, (rows[ok], cl[ok]), 1.0)
        return out


#: no hypothesis (an empty place among an event's nearest)
_NONE = np.iinfo(np.int64).max


def from_types(type_distances: np.ndarray, type_labels: np.ndarray, classes: list[str]
               ) -> np.ndarray:
    """The best sdist per class from the best per bank type: the smallest over the types
    of each class (``type_labels``: each bank type's class label, :func:`class_codes`
    maps them; a type of no class is left out). The same as :func:`class_distances` on
    the classes' codes wherever each type has one class.

    Parameters
    ----------
    type_distances : (n_events, n_types) best sdist per bank type (inf: not in H_red)
    """
    codes = class_codes(type_labels, classes)
    out = np.full((type_distances.shape[0], len(classes)), np.inf)
    for c in range(len(classes)):
        members = np.flatnonzero(codes == c)
        if members.size:
            out[:, c] = type_distances[:, members].min(axis=1)
    return out


def votes_from_types(type_votes: np.ndarray, type_labels: np.ndarray, classes: list[str]
                     ) -> np.ndarray:
    """The votes per class from the votes per bank type: the sum over the types of each
    class (``type_labels`` as in :func:`from_types`). The same as :func:`class_distances`'s
    votes on the classes' codes wherever each type has one class.

    Parameters
    ----------
    type_votes : (n_events, n_types) each bank type's votes among the event's nearest
    """
    codes = class_codes(type_labels, classes)
    out = np.zeros((type_votes.shape[0], len(classes)))
    for c in range(len(classes)):
        out[:, c] = type_votes[:, codes == c].sum(axis=1)
    return out


def class_distances_reference(score_files: Iterable[Path], event_ids: list[str],
                              codes: dict[str, np.ndarray], n_classes: dict[str, int],
                              votes: int = 0
                              ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """:func:`class_distances` written literally: every score row, one at a time, and each
    event's rows sorted whole for its nearest."""
    row = {e: i for i, e in enumerate(event_ids)}
    out = {t: np.full((len(event_ids), n_classes[t]), np.inf) for t in codes}
    seen: dict[int, list[tuple[float, int]]] = {i: [] for i in range(len(event_ids))}
    for f in score_files:
        t = pq.read_table(f).to_pydict()
        for e, h, d in zip(t["event_id"], t["hypothesis"], t["distance"], strict=True):
            if e not in row:
                continue
            seen[row[e]].append((float(d), int(h)))
            for task, c in codes.items():
                if c[h] >= 0 and d < out[task][row[e], c[h]]:
                    out[task][row[e], c[h]] = d
    counted = {t: np.zeros((len(event_ids), n_classes[t])) for t in codes}
    for i, pairs in seen.items():
        for _, h in sorted(pairs)[:votes]:
            for task, c in codes.items():
                if c[h] >= 0:
                    counted[task][i, c[h]] += 1
    return out, (counted if votes else {})


def _of(votes: dict[str, np.ndarray] | None, task: str) -> np.ndarray | None:
    """One task's votes (None where there are none)."""
    return None if votes is None else votes[task]


def _log_classifier(proba: np.ndarray) -> np.ndarray:
    """log p(c), a missing probability (NaN) or zero floored at 1e-12."""
    return np.log(np.maximum(np.nan_to_num(proba, nan=0.0), 1e-12))


def _score(proba: np.ndarray, log_evidence: np.ndarray, mu: float,
           log_types: np.ndarray | None, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """The combined score s(c) (-inf outside H_red) and the classifier's log p(c)."""
    logp = _log_classifier(proba)
    held = np.isfinite(log_evidence)
    s = logp + mu * np.where(held, log_evidence, 0.0)
    if log_types is not None and lam != 0.0:
        s = s + lam * log_types
    return np.where(held, s, -np.inf), logp


def combine(proba: np.ndarray, log_evidence: np.ndarray, mu: float,
         log_types: np.ndarray | None = None, lam: float = 0.0) -> np.ndarray:
    """Index of the combined class of every event (see the module docstring).

    Parameters
    ----------
    proba : (n_events, n_classes) classifier probabilities.
    log_evidence : (n_events, n_classes) log P_m(c | event), -inf where H_red holds no
        hypothesis of c (:meth:`cavebank.identify.evidence.MatchingEvidence.log_proba`).
    mu : weight of the matching evidence.
    log_types : (n_events, n_classes) log P_t(c), the combined type answer summed to these
        classes (:func:`log_from_types`); None for the type task itself.
    lam : its weight lambda.
    """
    s, logp = _score(proba, log_evidence, mu, log_types, lam)
    held = np.isfinite(log_evidence)
    return np.where(held.any(axis=1), np.argmax(s, axis=1), np.argmax(logp, axis=1))


def log_likelihood(proba: np.ndarray, log_evidence: np.ndarray, truth: np.ndarray,
                   mu: float, log_types: np.ndarray | None = None, lam: float = 0.0
                   ) -> float:
    """Mean log of the combined posterior's probability of the true class (nats per
    event), over the events whose true class H_red holds: elsewhere the posterior gives
    it nothing at any weight (a class outside H_red) or the same at every weight (an
    empty H_red, the classifier's answer), so they cannot move a choice.

    Parameters
    ----------
    truth : (n_events,) the index of each true class (:func:`truth_index`; -1: a class the
        classifier lacks, left out)
    mu, log_types, lam : as :func:`posterior`

    Returns
    -------
    NaN where no event counts.
    """
    rows = np.flatnonzero(truth >= 0)
    rows = rows[np.isfinite(log_evidence[rows, truth[rows]])]
    if not rows.size:
        return float("nan")
    z = _shifted(proba[rows], log_evidence[rows], mu,
                 None if log_types is None else log_types[rows], lam)
    with np.errstate(divide="ignore"):                 # exp(-inf) outside H_red: 0
        log_q = z - np.log(np.exp(z).sum(axis=1, keepdims=True))
    return float(np.mean(log_q[np.arange(rows.size), truth[rows]]))


def _best(trials: list[dict], key: str) -> float:
    """The weight of largest log-likelihood, the smallest among those within
    :data:`TIE_NATS` of it (and where no event counts: NaN is worst)."""
    ll = np.array([t["log_likelihood"] for t in trials], dtype=float)
    ll = np.where(np.isnan(ll), -np.inf, ll)
    near = ll >= ll.max() - TIE_NATS if np.isfinite(ll.max()) else np.ones(ll.size, bool)
    return min(t[key] for t, n in zip(trials, near, strict=True) if n)


def _trial(key: str, weight: float, proba: np.ndarray, log_evidence: np.ndarray,
           truth: np.ndarray, classes: list[str], mu: float, log_types: np.ndarray | None,
           lam: float) -> dict:
    """One weight's validation record: its log-likelihood (which chooses) and weighted F1
    (what the report scores)."""
    names = np.array(classes, dtype=object)
    y = truth_index(truth, classes)
    return {key: weight,
            "log_likelihood": log_likelihood(proba, log_evidence, y, mu, log_types, lam),
            "f1": weighted_prf(truth, names[combine(proba, log_evidence, mu, log_types,
                                                    lam)])[2]}


def choose_weight(proba: np.ndarray, log_evidence: np.ndarray, truth: np.ndarray,
                  classes: list[str], weights: tuple[float, ...] = WEIGHTS
                  ) -> tuple[float, list[dict]]:
    """The mu of largest :func:`log_likelihood` (the smallest on ties) on labelled events
    (``truth``: their class names), and every weight's record."""
    trials = [_trial("mu", mu, proba, log_evidence, truth, classes, mu, None, 0.0)
              for mu in weights]
    return _best(trials, "mu"), trials


def choose_type_weight(proba: np.ndarray, log_evidence: np.ndarray, mu: float,
                       log_types: np.ndarray, truth: np.ndarray, classes: list[str],
                       weights: tuple[float, ...] = WEIGHTS) -> tuple[float, list[dict]]:
    """The lambda of largest :func:`log_likelihood` (the smallest on ties) on labelled
    events, mu fixed (chosen first by :func:`choose_weight`)."""
    trials = [_trial("lambda", lam, proba, log_evidence, truth, classes, mu, log_types, lam)
              for lam in weights]
    return _best(trials, "lambda"), trials


def predictions(proba: np.ndarray, log_evidence: np.ndarray, classes: list[str],
                mu: float, log_types: np.ndarray | None = None, lam: float = 0.0
                ) -> pd.Series:
    """The combined class names."""
    return pd.Series(np.array(classes, dtype=object)[combine(proba, log_evidence, mu,
                                                          log_types, lam)])


def posterior(proba: np.ndarray, log_evidence: np.ndarray, mu: float,
              log_types: np.ndarray | None = None, lam: float = 0.0) -> np.ndarray:
    """The combined answer as a distribution (n_events, n_classes): the softmax of the
    combined score over the classes H_red holds; the classifier's probabilities
    (normalised) for an event with an empty H_red. Its argmax is :func:`combine`."""
    q = np.exp(_shifted(proba, log_evidence, mu, log_types, lam))
    return q / q.sum(axis=1, keepdims=True)


def _shifted(proba: np.ndarray, log_evidence: np.ndarray, mu: float,
             log_types: np.ndarray | None, lam: float) -> np.ndarray:
    """The score :func:`posterior` normalises (the classifier's log p(c) for an event
    with an empty H_red), less its largest value per event: the log of the posterior up
    to each event's normaliser, every held class at 0 or below."""
    s, logp = _score(proba, log_evidence, mu, log_types, lam)
    s = np.where(np.isfinite(log_evidence).any(axis=1, keepdims=True), s, logp)
    return s - s.max(axis=1, keepdims=True)


def type_posterior(proba: np.ndarray, log_evidence: np.ndarray, mu: float) -> np.ndarray:
    """The combined type answer q (n_events, n_types), which the coarser tasks hear."""
    return posterior(proba, log_evidence, mu)


def class_map(types: np.ndarray, coarse: np.ndarray, type_classes: list[str],
              classes: list[str]) -> np.ndarray:
    """(n_types, n_classes): the share of each coarse class among the labelled events of
    each type class (one 1 per row for a catalog type; a mix for ``Unknown``, which lumps
    rare types; a zero row for a type class without events).

    Parameters
    ----------
    types, coarse : the type and the coarse class (cat17 or ARC) of labelled events
    """
    t_idx, c_idx = truth_index(types, type_classes), truth_index(coarse, classes)
    ok = (t_idx >= 0) & (c_idx >= 0)
    m = np.zeros((len(type_classes), len(classes)))
    np.add.at(m, (t_idx[ok], c_idx[ok]), 1.0)
    return m / np.maximum(m.sum(axis=1, keepdims=True), 1.0)


def log_from_types(q: np.ndarray, shares: np.ndarray) -> np.ndarray:
    """log P_t(c) = log sum_type q(type) shares(type, c), floored at log 1e-12."""
    return np.log(np.maximum(q @ shares, 1e-12))


def matching_alone(log_evidence: np.ndarray, classes: list[str]) -> pd.Series:
    """The calibrated matching's best class, and no answer ('') where H_red is empty:
    the matching alone never hears the classifier."""
    held = np.isfinite(log_evidence).any(axis=1)
    best = np.array(classes, dtype=object)[np.argmax(log_evidence, axis=1)]
    return pd.Series(np.where(held, best, ""), dtype=object)


def truth_index(truth: np.ndarray, classes: list[str]) -> np.ndarray:
    """Index of each true class among ``classes`` (-1 for a class the classifier lacks)."""
    index = {c: i for i, c in enumerate(classes)}
    return np.array([index.get(str(t), -1) for t in truth], dtype=np.int64)


@dataclass
class TaskCombination:
    """The fitted combination of one task.

    Attributes
    ----------
    classes : the classifier's classes (the columns of every array)
    evidence : the matching evidence, fit on the training split's events with cells on
        the counted sensors
    mu, lam : the weights, chosen on the validation split (lam 0 for the type task)
    shares : (n_type_classes, n_classes) :func:`class_map` of the training split (None
        for the type task)
    validation : the weights tried, their validation log-likelihood and F1
    silent : the evidence of a silent event (see the module), fit on the training
        split's silent events (None: every event is taken as one with cells)
    """

    classes: list[str]
    evidence: evidence.MatchingEvidence
    mu: float
    lam: float = 0.0
    shares: np.ndarray | None = None
    validation: dict = field(default_factory=dict)
    silent: evidence.MatchingEvidence | None = None

    def log_evidence(self, distances: np.ndarray, silent: np.ndarray | None = None,
                     votes: np.ndarray | None = None) -> np.ndarray:
        """log P_m(c | event), (n_events, n_classes): the silent events' (``silent``, bool
        per event; None: none) from :attr:`silent`, the others' from :attr:`evidence`;
        ``votes`` (n_events, n_classes) where the models were fit with them."""
        out = self.evidence.log_proba(distances, votes)
        if silent is not None and self.silent is not None and np.any(silent):
            out[silent] = self.silent.log_proba(distances[silent],
                                                None if votes is None else votes[silent])
        return out

    def to_dict(self) -> dict:
        def model(e: evidence.MatchingEvidence | None) -> dict | None:
            return None if e is None else {"bias": e.bias.tolist(),
                                           "weights": e.weights.tolist(), "n_fit": e.n_fit}
        return {"classes": self.classes, "mu": self.mu, "lambda": self.lam,
                "evidence": model(self.evidence), "silent_evidence": model(self.silent),
                "shares": None if self.shares is None else self.shares.tolist(),
                "validation": self.validation}

    @classmethod
    def from_dict(cls, d: dict) -> TaskCombination:
        def model(e: dict | None) -> evidence.MatchingEvidence | None:
            return None if e is None else evidence.MatchingEvidence(
                np.array(e["bias"]), np.array(e["weights"]), e["n_fit"])
        return cls(d["classes"], model(d["evidence"]), d["mu"], d["lambda"],
                   None if d["shares"] is None else np.array(d["shares"]), d["validation"],
                   model(d["silent_evidence"]))


@dataclass
class Combination:
    """CavePerception's fitted answer for every task, and what it was fitted on.

    Attributes
    ----------
    tasks : task -> :class:`TaskCombination`
    fingerprints : ``models`` (the training events'), ``matches`` (the results store's)
    open : the type's open vocabulary (:mod:`cavebank.identify.vocabulary`)
    """

    tasks: dict[str, TaskCombination]
    fingerprints: dict[str, str]
    open: vocabulary.OpenVocabulary

    def posteriors(self, proba: dict[str, np.ndarray], distances: dict[str, np.ndarray],
                   silent: np.ndarray | None = None,
                   votes: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """The combined distribution of every task (type first: the others hear it).

        Parameters
        ----------
        proba : task -> (n_events, n_classes) phi(E)'s probabilities
        distances : task -> (n_events, n_classes) best sdist per class (inf: not in H_red)
        silent : bool (n_events,), the events with no cell on the counted sensors (None:
            none)
        votes : task -> (n_events, n_classes) the classes' votes among each event's
            nearest hypotheses (:func:`class_distances`; None: a combination fit without)
        """
        out: dict[str, np.ndarray] = {}
        for t in ("type", *(t for t in TASKS if t != "type")):
            f = self.tasks[t]
            log_ev = f.log_evidence(distances[t], silent, _of(votes, t))
            log_types = None if f.shares is None else log_from_types(out["type"], f.shares)
            out[t] = posterior(proba[t], log_ev, f.mu, log_types, f.lam)
        return out

    def matching_alone(self, distances: dict[str, np.ndarray],
                       silent: np.ndarray | None = None,
                       votes: dict[str, np.ndarray] | None = None) -> dict[str, pd.Series]:
        """The calibrated matching's best class of every task ('' where H_red is empty)."""
        return {t: matching_alone(f.log_evidence(distances[t], silent, _of(votes, t)),
                                  f.classes) for t, f in self.tasks.items()}

    def open_answer(self, q_type: np.ndarray, type_distances: np.ndarray, k: int = 3
                    ) -> vocabulary.OpenAnswer:
        """The type's open-vocabulary answer (:mod:`cavebank.identify.vocabulary`).

        Parameters
        ----------
        q_type : (n, n_classes) the combined type answer (:meth:`posteriors`)
        type_distances : (n, n_types) best sdist per bank type (inf: not in H_red)
        """
        return self.open.answer(q_type, self.tasks["type"].classes, type_distances, k)

    def restricted(self, proba: dict[str, np.ndarray], distances: dict[str, np.ndarray],
                   silent: np.ndarray | None = None,
                   votes: dict[str, np.ndarray] | None = None) -> dict[str, pd.Series]:
        """phi(E) restricted to H_red (mu = lambda = 0) for every task: the classifier's
        best class among those H_red holds (its own where H_red is empty, as the
        combination). What CavePerception gains above it is the bank's."""
        return {t: predictions(proba[t], f.log_evidence(distances[t], silent, _of(votes, t)),
                               f.classes, 0.0) for t, f in self.tasks.items()}

    def require_votes(self, path: str | Path) -> None:
        """Refuse a combination whose evidence reads no votes (fitted before identify
        version 9, or by a caller that had none), where the stage gives them.

        Raises
        ------
        ValueError
            Naming ``path`` (where it was loaded from) and the remedy.
        """
        if not all(f.evidence.voted for f in self.tasks.values()):
            raise ValueError(f"{path}: fitted without the votes of the nearest hypotheses "
                             f"(before identify version 9); run cavebank combination fit "
                             f"again")

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps({
            "identify": VERSION, "fingerprints": self.fingerprints,
            "tasks": {t: f.to_dict() for t, f in self.tasks.items()},
            "open": vocabulary.to_dict(self.open)}, indent=1))
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Combination:
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"{path}: no fitted combination; run cavebank combination fit")
        d = json.loads(path.read_text())
        if "open" not in d:
            raise ValueError(f"{path}: fitted before the open vocabulary (identify version "
                             f"3); run cavebank combination fit again")
        if any("silent_evidence" not in f for f in d["tasks"].values()):
            raise ValueError(f"{path}: fitted before the silent events' evidence (identify "
                             f"version 7); run cavebank combination fit again")
        if d.get("identify", 0) < LIKELIHOOD_VERSION:
            raise ValueError(f"{path}: its weights were chosen by weighted F1 (before identify "
                             f"version {LIKELIHOOD_VERSION}); run cavebank combination fit "
                             f"again")
        return cls({t: TaskCombination.from_dict(f) for t, f in d["tasks"].items()},
                   d["fingerprints"], vocabulary.from_dict(d["open"]))


def fit_combination(proba: dict[str, np.ndarray], distances: dict[str, np.ndarray],
                    classes: dict[str, list[str]], labels: pd.DataFrame,
                    fingerprints: dict[str, str], type_distances: np.ndarray,
                    types: list[str], silent: np.ndarray | None = None,
                    votes: dict[str, np.ndarray] | None = None) -> Combination:
    """Fit the combination on labelled events: the evidence of each task on the training
    split, mu and then lambda by log-likelihood on the later half of the validation days
    (the half the classifiers' own choices did not read, :func:`validation_halves`; never
    the test split), and the type's open vocabulary (its evidence on the training split's true
    types, its threshold on the same later half).

    Parameters
    ----------
    proba, distances : task -> (n, n_classes) for the labelled events, in ``labels`` order
    classes : task -> the classifier's classes
    labels : ``split``, ``true_type`` and one column per task
        (:func:`cavebank.classify.dataset.read_labels`)
    type_distances : (n, n_types) best sdist per bank type ``types``
    silent : bool (n,), the events with no cell on the counted sensors, which get an
        evidence model of their own (None: one model for every event)
    votes : task -> (n, n_classes) the classes' votes among each event's nearest
        hypotheses (:func:`class_distances`); None: evidence models without them
    """
    tr = (labels["split"] == "train").to_numpy()
    quiet = np.zeros(len(labels), bool) if silent is None else np.asarray(silent, bool)
    _, va = validation_halves(labels)       # the days the classifiers' choices left alone
    train, val = labels[tr], labels[va]
    tasks: dict[str, TaskCombination] = {}
    q = None
    for t in ("type", *(t for t in TASKS if t != "type")):
        c, p, d = classes[t], proba[t], distances[t]
        y = truth_index(labels[t].to_numpy(), c)
        v = _of(votes, t)
        model = evidence.fit(d[tr & ~quiet], y[tr & ~quiet], len(c),
                             votes=None if v is None else v[tr & ~quiet])
        quiet_model = None if silent is None else evidence.fit(
            d[tr & quiet], y[tr & quiet], len(c), votes=None if v is None else v[tr & quiet])
        log_ev = TaskCombination(c, model, 0.0, silent=quiet_model).log_evidence(d, silent, v)
        truth = val[t].to_numpy()
        mu, trials = choose_weight(p[va], log_ev[va], truth, c)
        if t == "type":
            tasks[t] = TaskCombination(c, model, mu, validation={"mu": trials},
                                       silent=quiet_model)
            q = type_posterior(p, log_ev, mu)
            continue
        shares = class_map(train["type"].to_numpy(), train[t].to_numpy(), classes["type"], c)
        log_types = log_from_types(q, shares)
        lam, lam_trials = choose_type_weight(p[va], log_ev[va], mu, log_types[va], truth, c)
        tasks[t] = TaskCombination(c, model, mu, lam, shares,
                                   {"mu": trials, "lambda": lam_trials}, quiet_model)
    open_vocabulary = vocabulary.fit_open(q, classes["type"], type_distances, types,
                                          labels["true_type"].to_numpy(), tr, va)
    return Combination(tasks, fingerprints, open_vocabulary)
