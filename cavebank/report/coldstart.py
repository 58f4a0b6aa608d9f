"""The cold start: what a new site knows from its first day, against days of history.

A new installation has no labelled history, so only the bank can answer. The learning
curve holds a pipeline's test days fixed (its saved split). For each N of the settings'
``days`` it fits phi(E) and CavePerception's combination on the labelled days of the last
N days before the test days only (:func:`cavebank.classify.dataset.history`).

- At N = 0 nothing is fitted. CavePerception is the bank alone: the raw nearest bank type
  (:func:`cavebank.identify.evidence.fit` on no events), and phi(E) has no answer.
- From N > 0, phi(E) is trained on those days. The combination (evidence on their training
  split, weights and the open vocabulary's threshold on their validation split) makes
  CavePerception's open-vocabulary answer (:mod:`cavebank.identify.vocabulary`).

Every point is scored on the same test events against the log's true type (the "every
type" protocol: ``Unknown`` is wrong where the log knows the type). The scores are
weighted F1 and accuracy of phi(E), CavePerception and the matching alone (the best
bank type of the evidence fitted on those N days). CavePerception's gain over phi(E)
comes with a paired interval by test day (:mod:`cavebank.report.bootstrap`).

The bank and its results store are one for the whole curve. To be honest at N = 0 the
bank must be fitted on no labels (the catalog's prior geometry). A calibrated bank has
read the training split's history, and :func:`caveats` says so.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd

from cavebank.classify.dataset import EventInputs, read_labels
from cavebank.classify.metrics import weighted_prf
from cavebank.classify.training import predict
from cavebank.forward import bank
from cavebank.identify import evidence
from cavebank.identify.combination import (
    fit_combination,
    from_types,
    matching_alone,
    votes_from_types,
)
from cavebank.identify.identification import (
    bank_types,
    hypothesis_labels,
    silent_events,
    type_distances,
)
from cavebank.match import matching
from cavebank.report.bootstrap import day_bootstrap, interval
from cavebank.settings import TASKS

#: the rows of every point, in the order the table and the figure show them
ROWS = ("phi(E)", "CavePerception", "matching alone")


@dataclass(frozen=True)
class BankAnswers:
    """What the matching says of the pipeline's labelled events: the same at every point.

    Attributes
    ----------
    event_ids : (n,) the labelled events, in the pipeline's saved split order
    types : every bank type (the columns of ``distances``)
    distances : (n, n_types) best sdist per bank type (inf: not in H_red)
    votes : (n, n_types) each bank type's votes among the event's nearest hypotheses
        (:data:`cavebank.identify.evidence.VOTES`)
    type_labels : task -> (n_types,) each bank type's class of that task
    silent : bool (n,), the events with no cell on the counted sensors
        (:func:`cavebank.identify.identification.silent_events`)
    """

    event_ids: np.ndarray
    types: list[str]
    distances: np.ndarray
    votes: np.ndarray
    type_labels: dict[str, np.ndarray]
    silent: np.ndarray

    def of_classes(self, task: str, classes: list[str]) -> np.ndarray:
        """(n, n_classes) best sdist per class of a classifier's ``classes``."""
        return from_types(self.distances, self.type_labels[task], classes)

    def votes_of_classes(self, task: str, classes: list[str]) -> np.ndarray:
        """(n, n_classes) votes per class of a classifier's ``classes``."""
        return votes_from_types(self.votes, self.type_labels[task], classes)


def bank_answers(matches_dir: str, event_ids: list[str]) -> BankAnswers:
    """The best distance per bank type of ``event_ids`` from a motion-only results store.

    Raises
    ------
    ValueError
        If a classifier's class cut the store's H_red: that classifier was trained on the
        pipeline's whole history, which no point before it may read.
    """
    meta = matching.read_meta(matches_dir)
    cut = meta["settings"]["reduction"].get("category")
    if cut is not None:
        raise ValueError(f"{matches_dir}: H_red cut by phi(E)'s {cut}, trained on the whole "
                         f"history; the cold start needs a motion-only store")
    coords = bank.read_coordinates(meta["bank"])
    types = bank_types(coords)
    per_type = pd.DataFrame(hypothesis_labels(coords)).drop_duplicates("type") \
        .set_index("type").loc[types]
    labels = {t: (np.array(types, dtype=object) if t == "type"
                  else per_type[t].to_numpy().astype(object)) for t in TASKS}
    ranked = matching.read_matches(matches_dir).set_index("event_id")
    distances, votes = type_distances(matches_dir, coords, list(event_ids))
    return BankAnswers(np.asarray(event_ids, dtype=object), types, distances, votes, labels,
                       silent_events(ranked.loc[list(event_ids)]))


def caveats(matches_dir: str) -> list[str]:
    """What the reader must know of the curve's bank: a calibrated one has read history."""
    record = bank.read_calibration_record(matching.read_meta(matches_dir)["bank"])
    if record is None:
        return []
    return [f"The bank was calibrated (calibration {str(record['fingerprint'])[:12]}, site "
            f"{record.get('site')}) on labelled history: at 0 days it knows more than a "
            f"new site's bank would."]


def nearest_types(bank_: BankAnswers, rows: np.ndarray) -> np.ndarray:
    """The raw nearest bank type of the events at ``rows`` ('' for an empty H_red): the
    evidence fitted on no events."""
    raw = evidence.fit(np.zeros((0, len(bank_.types))), np.zeros(0, np.int64),
                       len(bank_.types))
    return matching_alone(raw.log_proba(bank_.distances[rows]), bank_.types).to_numpy()


def point_answers(bank_: BankAnswers, test: np.ndarray, inputs: EventInputs | None,
                  models_dir: Path | None) -> dict[str, np.ndarray]:
    """The type answers of the test events (``test``: rows of ``bank_``) at one point.

    Parameters
    ----------
    inputs : the classifiers' inputs of every row of ``bank_`` (None at 0 days)
    models_dir : the point's trained models and saved split (None: no history)
    """
    if models_dir is None:
        nearest = nearest_types(bank_, test)
        return {"phi(E)": np.full(test.size, "", dtype=object), "CavePerception": nearest,
                "matching alone": nearest}
    labels = read_labels(models_dir).set_index("event_id").loc[bank_.event_ids] \
        .reset_index()
    fit_rows = np.flatnonzero(labels["split"].isin(("train", "validation")).to_numpy())
    rows = np.concatenate([fit_rows, test])
    scored = predict(models_dir, inputs.subset(rows))
    classes = {t: list(c) for t, (c, _) in scored.items()}
    proba = {t: p.astype(np.float64) for t, (_, p) in scored.items()}
    dists = {t: bank_.of_classes(t, classes[t])[rows] for t in TASKS}
    votes = {t: bank_.votes_of_classes(t, classes[t])[rows] for t in TASKS}
    fit_part, test_part = np.arange(fit_rows.size), np.arange(fit_rows.size, rows.size)
    combination = fit_combination(
        {t: p[fit_part] for t, p in proba.items()}, {t: d[fit_part] for t, d in dists.items()},
        classes, labels.iloc[fit_rows].reset_index(drop=True), {},
        bank_.distances[fit_rows], bank_.types, bank_.silent[fit_rows],
        {t: v[fit_part] for t, v in votes.items()})
    q = combination.posteriors({t: p[test_part] for t, p in proba.items()},
                               {t: d[test_part] for t, d in dists.items()}, bank_.silent[test],
                               {t: v[test_part] for t, v in votes.items()})
    opened = combination.open_answer(q["type"], bank_.distances[test], 1)
    phi = np.array(classes["type"], dtype=object)[np.argmax(proba["type"][test_part], axis=1)]
    return {"phi(E)": phi, "CavePerception": opened.names[:, 0],
            "matching alone": opened.bank_type}


def score_point(days: int, truth: np.ndarray, test_days: np.ndarray,
                answers: dict[str, np.ndarray], n_train: int, n_validation: int,
                n_replicates: int = 2000) -> dict:
    """One row of the curve: each answer's weighted F1 and accuracy against the true
    types, and CavePerception's gain over phi(E) with its paired 95 % interval by day."""
    y = np.asarray(truth).astype(str)
    row: dict = {"days": days, "train_events": n_train, "validation_events": n_validation}
    for name in ROWS:
        a = np.asarray(answers[name]).astype(str)
        row[f"{name} f1"] = weighted_prf(y, a)[2]
        row[f"{name} accuracy"] = float((a == y).mean())
    a, b = (np.asarray(answers[n]).astype(str) for n in ("CavePerception", "phi(E)"))
    lo, hi = interval(day_bootstrap(y, a, b, test_days, n_replicates))
    row["gain"] = row["CavePerception f1"] - row["phi(E) f1"]
    row["gain_lo"], row["gain_hi"] = lo, hi
    return row


def catch_up(table: pd.DataFrame) -> dict[str, int | None]:
    """The first history (days) at which phi(E)'s F1 reaches the matching alone's at the
    same point (the classifiers know more than the bank), and the first at which
    CavePerception's gain over phi(E) is no longer above 0 (its interval reaches 0);
    None where it never happens on the curve."""
    t = table.sort_values("days")
    phi_reaches = t[t["phi(E) f1"] >= t["matching alone f1"]]
    no_gain = t[t["gain_lo"] <= 0]
    return {"phi_reaches_bank": int(phi_reaches["days"].iloc[0]) if len(phi_reaches) else None,
            "gain_ends": int(no_gain["days"].iloc[0]) if len(no_gain) else None}


def markdown(table: pd.DataFrame, notes: list[str]) -> str:
    """The curve as Markdown: one row per point, weighted F1 (accuracy) of each answer,
    the gain and its interval, then the catch-up days and the caveats."""
    lines = ["| days of history | train / validation events | " +
             " | ".join(ROWS) + " | CavePerception - phi(E) [95 % by day] |",
             "|---|---|" + "---|" * (len(ROWS) + 1)]
    for _, r in table.iterrows():
        cells = [f"{r[f'{n} f1']:.3f} ({r[f'{n} accuracy']:.1%})" for n in ROWS]
        fitted = f"{int(r['train_events']):,} / {int(r['validation_events']):,}"
        lines.append(f"| {int(r['days'])} | {fitted} | " + " | ".join(cells)
                     + f" | {r['gain']:+.3f} [{r['gain_lo']:+.3f}, {r['gain_hi']:+.3f}] |")
    up = catch_up(table)
    lines += ["", "phi(E) reaches the matching alone at "
              + (f"{up['phi_reaches_bank']} days" if up["phi_reaches_bank"] is not None
                 else "no point of the curve")
              + "; CavePerception's gain over phi(E) stops being above 0 at "
              + (f"{up['gain_ends']} days" if up["gain_ends"] is not None
                 else "no point of the curve") + "."]
    lines += [f"\n{n}" for n in notes]
    return "\n".join(lines) + "\n"


def plot(table: pd.DataFrame, out: Path) -> Path:
    """The curve as a PNG: each answer's weighted F1 over the days of history (top) and
    CavePerception's gain over phi(E) with its interval (bottom)."""
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = table.sort_values("days")
    x = np.arange(len(t))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.5, 6.5), sharex=True)
    for name, style in zip(ROWS, ("d-.", "o-", "^--"), strict=True):
        top.plot(x, t[f"{name} f1"], style, label=name)
    top.set_ylabel("type weighted F1 (true type)")
    top.set_ylim(0, 1)
    top.legend(fontsize=8)
    top.grid(alpha=0.3)
    bottom.errorbar(x, t["gain"], yerr=[t["gain"] - t["gain_lo"], t["gain_hi"] - t["gain"]],
                    fmt="o-", capsize=3)
    bottom.axhline(0, color="grey", lw=0.8)
    bottom.set_ylabel("CavePerception - phi(E)")
    bottom.set_xticks(x, [str(d) for d in t["days"]])
    bottom.set_xlabel("days of labelled history before the test days")
    bottom.grid(alpha=0.3)
    fig.suptitle("cold start: the type against the log, by days of history")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
