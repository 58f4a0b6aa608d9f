"""CavePerception's answer: the inverse model's class probabilities and the forward
model's matching evidence, combined.

For an event and a task (type, cat17, ARC), every class c of the classifier has a
probability p(c) (calibrated, written back as ``proba_<task>``) and, when H_red holds
hypotheses of c, a best distance d_c (the smallest sdist over them; a bank type outside
the classifier's type classes counts for ``Unknown``). The matching's evidence
P_m(c | event) is the calibrated conditional logit of :mod:`cavebank.evidence`, fit on the
training split. The fused score is

    s(c) = log p(c) + mu * log P_m(c | event)

over the classes that H_red holds (H_red = H_sim ∩ H_real: the others are ruled out).
mu = 0 is the classifier restricted to H_red; large mu is the calibrated matching's best
class. mu is chosen on the validation split (days apart from training and test) by
weighted F1, never on the test. An event with an empty H_red keeps the classifier's
answer.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from cavebank.dataset import UNKNOWN_CLASS
from cavebank.metrics import weighted_prf

WEIGHTS = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0, 5.0)


def class_codes(bank_labels: np.ndarray, classes: list[str]) -> np.ndarray:
    """For every bank hypothesis, the index of its class among ``classes`` (a type the
    classifier lacks: ``Unknown`` where it has that class, else -1)."""
    index = {c: i for i, c in enumerate(classes)}
    unknown = index.get(UNKNOWN_CLASS, -1)
    return np.array([index.get(str(x), unknown) for x in bank_labels], dtype=np.int64)


def class_distances(score_files: list[Path], event_ids: list[str],
                    codes: dict[str, np.ndarray], n_classes: dict[str, int]
                    ) -> dict[str, np.ndarray]:
    """Per task, the (event, class) best sdist over each event's H_red (inf where H_red
    holds no hypothesis of the class), for the events ``event_ids``; the matching's score
    files are read once, one at a time.

    Parameters
    ----------
    codes : task -> :func:`class_codes` of the bank
    n_classes : task -> number of classes
    """
    row = {e: i for i, e in enumerate(event_ids)}
    out = {t: np.full((len(event_ids), n_classes[t]), np.inf) for t in codes}
    for f in score_files:
        t = pq.read_table(f).to_pandas()
        r = t["event_id"].map(row)
        keep = r.notna().to_numpy()
        if not keep.any():
            continue
        ev = r[keep].to_numpy(np.int64)
        hyp = t["hypothesis"].to_numpy(np.int64)[keep]
        d = t["distance"].to_numpy(np.float64)[keep]
        for task, c in codes.items():
            cl = c[hyp]
            ok = cl >= 0
            np.minimum.at(out[task], (ev[ok], cl[ok]), d[ok])
    return out


def _log_classifier(proba: np.ndarray) -> np.ndarray:
    """log p(c), a missing probability (NaN) or zero floored at 1e-12."""
    return np.log(np.maximum(np.nan_to_num(proba, nan=0.0), 1e-12))


def fuse(proba: np.ndarray, log_evidence: np.ndarray, mu: float) -> np.ndarray:
    """Index of the fused class of every event (see the module docstring).

    Parameters
    ----------
    proba : (n_events, n_classes) classifier probabilities.
    log_evidence : (n_events, n_classes) log P_m(c | event), -inf where H_red holds no
        hypothesis of c (:meth:`cavebank.evidence.MatchingEvidence.log_proba`).
    mu : weight of the matching evidence.
    """
    logp = _log_classifier(proba)
    held = np.isfinite(log_evidence)
    s = np.where(held, logp + mu * np.where(held, log_evidence, 0.0), -np.inf)
    return np.where(held.any(axis=1), np.argmax(s, axis=1), np.argmax(logp, axis=1))


def choose_weight(proba: np.ndarray, log_evidence: np.ndarray, truth: np.ndarray,
                  classes: list[str], weights: tuple[float, ...] = WEIGHTS
                  ) -> tuple[float, list[dict]]:
    """The mu of best weighted F1 (the smallest on ties) on labelled events."""
    names = np.array(classes, dtype=object)
    trials = [{"mu": mu, "f1": weighted_prf(truth, names[fuse(proba, log_evidence, mu)])[2]}
              for mu in weights]
    best = max(trials, key=lambda t: (t["f1"], -t["mu"]))
    return best["mu"], trials


def predictions(proba: np.ndarray, log_evidence: np.ndarray, classes: list[str],
                mu: float) -> pd.Series:
    """The fused class names."""
    return pd.Series(np.array(classes, dtype=object)[fuse(proba, log_evidence, mu)])


def matching_alone(proba: np.ndarray, log_evidence: np.ndarray, classes: list[str]
                   ) -> pd.Series:
    """The calibrated matching's best class (the classifier's where H_red is empty)."""
    logp = _log_classifier(proba)
    held = np.isfinite(log_evidence).any(axis=1)
    best = np.where(held, np.argmax(log_evidence, axis=1), np.argmax(logp, axis=1))
    return pd.Series(np.array(classes, dtype=object)[best])


def truth_index(truth: np.ndarray, classes: list[str]) -> np.ndarray:
    """Index of each true class among ``classes`` (-1 for a class the classifier lacks)."""
    index = {c: i for i, c in enumerate(classes)}
    return np.array([index.get(str(t), -1) for t in truth], dtype=np.int64)
