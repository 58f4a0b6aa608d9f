"""CavePerception's answer: the inverse model's class probabilities and the forward
model's matching evidence, combined.

For an event and a task (type, cat17, ARC), every class c of the classifier has a
probability p(c) (calibrated, written back as ``proba_<task>``) and, when H_red holds
hypotheses of c, a best distance d_c (the smallest sdist over them; a bank type outside
the classifier's type classes counts for ``Unknown``). The fused score is

    s(c) = log p(c) - lam * (d_c - d_min) / max(d_min, 1)

over the classes that H_red holds (H_red = H_sim ∩ H_real: the others are ruled out),
d_min the event's smallest distance; the answer is the class of largest s. lam = 0 is the
classifier restricted to H_red; large lam is the matching's best class. lam is chosen on
the validation split (days apart from the test split) by weighted F1, never on the test.
An event with an empty H_red keeps the classifier's answer.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from cavebank.dataset import UNKNOWN_CLASS
from cavebank.metrics import weighted_prf

LAMBDAS = (0.0, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0)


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


def fuse(proba: np.ndarray, distances: np.ndarray, lam: float) -> np.ndarray:
    """Index of the fused class of every event (see the module docstring)."""
    logp = np.log(np.maximum(np.nan_to_num(proba, nan=0.0), 1e-12))
    d_min = distances.min(axis=1, keepdims=True)
    has = np.isfinite(d_min[:, 0])
    finite = np.isfinite(distances)
    base = np.where(has[:, None], d_min, 0.0)
    excess = np.where(finite, distances - base, 0.0) / np.maximum(base, 1.0)
    s = np.where(finite, logp - lam * excess, -np.inf)
    fused = np.argmax(s, axis=1)
    return np.where(has, fused, np.argmax(logp, axis=1))


def choose_lambda(proba: np.ndarray, distances: np.ndarray, truth: np.ndarray,
                  classes: list[str], lambdas: tuple[float, ...] = LAMBDAS
                  ) -> tuple[float, list[dict]]:
    """The lam of best weighted F1 (the smallest on ties) on labelled events."""
    names = np.array(classes, dtype=object)
    trials = [{"lam": lam, "f1": weighted_prf(truth, names[fuse(proba, distances, lam)])[2]}
              for lam in lambdas]
    best = max(trials, key=lambda t: (t["f1"], -t["lam"]))
    return best["lam"], trials


def predictions(proba: np.ndarray, distances: np.ndarray, classes: list[str],
                lam: float) -> pd.Series:
    """The fused class names."""
    return pd.Series(np.array(classes, dtype=object)[fuse(proba, distances, lam)])
