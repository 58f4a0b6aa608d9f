"""The open vocabulary: any bank type as the answer, where the classifier has none.

The classifiers name only the types with at least ``min_type_count`` training events;
every other type is their class ``Unknown``. The bank holds every catalog type. Where
CavePerception's closed answer (:mod:`cavebank.identify.combination`) is ``Unknown``, the
matching names the type, as the paper's conclusion has it ("missing information from the
inverse side is filled in by assignments from the simulations").

For an event, let q(c) be the combined type answer over the classifier's classes and
P_b(t | event) the calibrated matching's evidence over every bank type t (the conditional
logit of :mod:`cavebank.identify.evidence`, fit on the training split against the log's
true types; a type without training events has the bias 0, the shared weights alone).
The open distribution is

    q_open(c) = q(c)                                   for a class the classifier names,
    q_open(t) = q(Unknown) * pi(t),  pi(t) = P_b(t) / sum_{t' rare, in H_red} P_b(t')
                                                       for a type it does not name (rare),

with what H_red holds of no rare type left on ``Unknown``. Let r be the rare type of
largest pi. The answer is r where pi(r) >= tau and either

- the closed answer is ``Unknown``, or
- the classifier's thin support shows: q(Unknown) pi(r) >= beta q(closed answer), i.e.
  the share of "none of the classes it names" that the bank gives r outweighs the named
  class beta times over (phi(E) puts a type it never saw in the named class it resembles,
  so its ``Unknown`` mass is the trace it leaves);

else the closed answer. tau and beta are chosen together on the later half of the
validation days (the half the classifiers' own choices did not read) by weighted F1
against the log's true type; on ties the largest beta (``None``: never over a named
class, first) and then the smallest tau. With beta ``None`` a named class is never
replaced, so the paper's Table 1 (vocabulary from training: a rare type scores as
``Unknown``) is unchanged; with a beta it can lose where r is wrong, and the report's
Table 1 shows by how much.

Which side answered (``type_source``): ``classifier`` (a named class the matching's best bank
type disagrees with), ``both`` (a named class the matching's best bank type agrees with),
``bank`` (a rare type the matching named), ``neither`` (``Unknown`` remains).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd

from cavebank.classify.dataset import UNKNOWN_CLASS
from cavebank.classify.metrics import weighted_prf
from cavebank.identify import evidence

#: tau tried on validation; above 1: never answer a rare type
THRESHOLDS = (0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.01)
#: beta tried on validation, the most cautious first (None: never over a named class; 0:
#: wherever pi >= tau)
OVERRIDES = (None, 4.0, 2.0, 1.0, 0.5, 0.25, 0.1, 0.05, 0.02, 0.01, 0.0)
SOURCES = ("classifier", "both", "bank", "neither")


@dataclass(frozen=True)
class OpenAnswer:
    """The open-vocabulary answer of every event.

    Attributes
    ----------
    names : (n, k) object, the answer and the next classes (any bank type or a class)
    proba : (n, k) their q_open (NaN padding)
    source : (n,) object, one of :data:`SOURCES`
    bank_type : (n,) object, the calibrated matching's best bank type ('' for an empty
        H_red): the matching alone, open vocabulary
    """

    names: np.ndarray
    proba: np.ndarray
    source: np.ndarray
    bank_type: np.ndarray


@dataclass
class OpenVocabulary:
    """The fitted open vocabulary of the type task.

    Attributes
    ----------
    types : every bank type (the columns of the evidence)
    named : the classifier's type classes other than ``Unknown``
    evidence : P_b over ``types``, fit on the training split's true types
    tau : the confidence among the rare types above which the bank answers
    beta : how far the bank's share of ``Unknown`` must outweigh a named answer to replace
        it (None: never)
    validation : the (tau, beta) tried and their validation F1 (true types)
    """

    types: list[str]
    named: list[str]
    evidence: evidence.MatchingEvidence
    tau: float
    beta: float | None = None
    validation: list[dict] = field(default_factory=list)

    def _rare(self) -> np.ndarray:
        named = set(self.named)
        return np.array([t not in named for t in self.types], dtype=bool)

    def answer(self, q_type: np.ndarray, classes: list[str], distances: np.ndarray,
               k: int = 3) -> OpenAnswer:
        """The open answer of every event.

        Parameters
        ----------
        q_type : (n, n_classes) the combined type answer over the classifier's ``classes``
        distances : (n, n_types) best sdist per bank type (inf: not in H_red)
        k : the answer and k - 1 next classes
        """
        tau, beta = self.tau, self.beta
        n = len(q_type)
        log_ev = self.evidence.log_proba(distances)
        held = np.isfinite(log_ev)
        any_held = held.any(axis=1)
        best = np.array(self.types, dtype=object)[np.argmax(np.where(held, log_ev, -np.inf),
                                                           axis=1)]
        bank_type = np.where(any_held, best, "")
        rare = self._rare()
        p_b = np.where(held & rare[None, :], np.exp(np.where(held, log_ev, -np.inf)), 0.0)
        mass = p_b.sum(axis=1, keepdims=True)
        pi = np.divide(p_b, mass, out=np.zeros_like(p_b), where=mass > 0)
        unknown = classes.index(UNKNOWN_CLASS) if UNKNOWN_CLASS in classes else -1
        q_unknown = q_type[:, unknown] if unknown >= 0 else np.zeros(n)
        pi_rare = pi[:, rare]
        # q_open: the classifier's classes, then the rare bank types; Unknown keeps only
        # what H_red gives no rare type
        q_open = np.hstack([q_type, q_unknown[:, None] * pi_rare])
        if unknown >= 0:
            q_open[:, unknown] = q_unknown * (mass[:, 0] <= 0)
        rare_types = [t for t, r in zip(self.types, rare, strict=True) if r]
        names_all = np.array(list(classes) + rare_types, dtype=object)
        closed = np.argmax(q_type, axis=1)
        if pi_rare.shape[1]:
            rare_best, rare_conf = np.argmax(pi_rare, axis=1), pi_rare.max(axis=1)
        else:
            rare_best, rare_conf = np.zeros(n, np.int64), np.zeros(n)
        over = closed == unknown
        if beta is not None:
            q_closed = np.take_along_axis(q_type, closed[:, None], axis=1)[:, 0]
            over |= q_unknown * rare_conf >= beta * q_closed
        by_bank = over & (mass[:, 0] > 0) & (rare_conf >= tau)
        first = np.where(by_bank, len(classes) + rare_best, closed)
        # the answer first, then the others by q_open
        order = np.argsort(-q_open, axis=1, kind="stable")
        rest = order[order != first[:, None]].reshape(n, -1)
        top = np.hstack([first[:, None], rest])[:, :k]
        names = names_all[top]
        proba = np.take_along_axis(q_open, top, axis=1)
        # Unknown as the answer carries the classifier's mass of "no class it names"
        proba[:, 0] = np.where(names[:, 0] == UNKNOWN_CLASS, q_unknown, proba[:, 0])
        source = np.where(by_bank, "bank", np.where(
            names[:, 0] == UNKNOWN_CLASS, "neither",
            np.where(names[:, 0] == bank_type, "both", "classifier"))).astype(object)
        return OpenAnswer(names, proba, source, bank_type.astype(object))


def fit_open(q_type: np.ndarray, classes: list[str], distances: np.ndarray,
             types: list[str], true_type: np.ndarray, train: np.ndarray,
             validation: np.ndarray, thresholds: tuple[float, ...] = THRESHOLDS,
             overrides: tuple[float | None, ...] = OVERRIDES) -> OpenVocabulary:
    """Fit the evidence over every bank type on the training split's true types, then tau
    and beta on ``validation`` (bool masks over the rows).

    Parameters
    ----------
    q_type : (n, n_classes) the combined type answer of the labelled events
    distances : (n, n_types) best sdist per bank type
    true_type : (n,) the log's type of each event (``true_type`` of the saved split)
    """
    truth = np.array([{t: i for i, t in enumerate(types)}.get(str(x), -1) for x in true_type],
                     dtype=np.int64)
    model = evidence.fit(distances[train], truth[train], len(types))
    named = [c for c in classes if c != UNKNOWN_CLASS]
    vocab = OpenVocabulary(list(types), named, model, tau=thresholds[-1])
    y = np.asarray(true_type, dtype=str)[validation]
    trials = []
    for rank, beta in enumerate(overrides):
        for tau in thresholds:
            a = replace(vocab, tau=tau, beta=beta).answer(q_type[validation], classes,
                                                          distances[validation], k=1)
            f1 = weighted_prf(y, a.names[:, 0].astype(str))[2] if y.size else 0.0
            trials.append({"tau": tau, "beta": beta, "f1": f1, "rank": rank})
    best = max(trials, key=lambda t: (t["f1"], -t["rank"], -t["tau"]))
    vocab.tau, vocab.beta = best["tau"], best["beta"]
    vocab.validation = [{k: v for k, v in t.items() if k != "rank"} for t in trials]
    return vocab


def to_dict(v: OpenVocabulary) -> dict:
    """A saved open vocabulary (JSON-ready)."""
    e = v.evidence
    return {"types": v.types, "named": v.named, "tau": v.tau, "beta": v.beta,
            "validation": v.validation,
            "evidence": {"bias": e.bias.tolist(), "weights": e.weights.tolist(),
                         "n_fit": e.n_fit}}


def from_dict(d: dict) -> OpenVocabulary:
    """:func:`to_dict` read back."""
    e = d["evidence"]
    return OpenVocabulary(d["types"], d["named"], evidence.MatchingEvidence(
        np.array(e["bias"]), np.array(e["weights"]), e["n_fit"]), d["tau"], d.get("beta"),
        d["validation"])


def training_counts(labels: pd.DataFrame) -> pd.Series:
    """Training events per true type (the groups of the "every type" table)."""
    train = labels[labels["split"] == "train"]
    return train["true_type"].astype(str).value_counts()
