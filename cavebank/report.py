"""Reports: Table 1 with the CavePerception rows, group-rank histograms (the paper's
Fig. 3), the share of true classes in the first three group ranks, one page linking all.

CavePerception is scored on the same test split (days apart) and the same labels as the
classifiers of Table 1. Its answer is the fusion of :mod:`cavebank.fusion` (matching
evidence fit on the training split, its weight mu and, for cat17 and ARC, the weight
lambda of the fused type answer chosen on the validation split); the
"matching alone" rows are the matching's tie rule (:mod:`cavebank.ranking`) and the
calibrated evidence's best class. A predicted type outside the classifiers' type classes
counts as ``Unknown``, the class those rare types carry in Table 1.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cavebank import archive, bank, eventstore, evidence, fusion, matching  # noqa: E402
from cavebank.dataset import UNKNOWN_CLASS, label_events, temporal_split  # noqa: E402
from cavebank.metrics import weighted_prf  # noqa: E402
from cavebank.ranking import TASKS  # noqa: E402
from cavebank.training import load_config, table1, write_table  # noqa: E402

TASK_NAMES = {"type": "aircraft type", "cat17": "17 geometric categories", "arc": "ARC"}
MAX_RANK = 20


def split_labels(events_url: str, archive_url: str, cfg: dict | None = None
                 ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The labelled events of Table 1's training, validation and test splits:
    ``event_id`` and one column per task (only the events table and the log are read,
    not the classifiers' inputs)."""
    cfg = cfg or load_config()
    _, labels = label_events(eventstore.read_events(events_url),
                             archive.read_movements(archive_url), cfg["min_type_count"])
    splits = temporal_split(labels, cfg["split"]["train_share"], cfg["split"]["val_share"])
    train, val, test = (labels.iloc[i].reset_index(drop=True) for i in splits)
    return train, val, test


def fused_rows(name: str, events_url: str, folder: str, train: pd.DataFrame,
               val: pd.DataFrame, test: pd.DataFrame) -> tuple[list[dict], list[dict], dict]:
    """Table 1 rows of the fused answer and of the calibrated matching alone (evidence fit
    on ``train``, weights mu and then lambda chosen on ``val``, both scored on ``test``),
    and the fitted evidence with the chosen weights and their validation trials. The
    coarser tasks hear the fused type answer (:func:`cavebank.fusion.log_from_types`,
    type shares of ``train``)."""
    coords = bank.read_coordinates(matching.read_meta(folder)["bank"])
    bank_labels = {"type": coords["type"].to_numpy(), "arc": coords["arc"].to_numpy(),
                   "cat17": coords["cat17"].astype(int).astype(str).to_numpy()}
    order = {e: i for i, e in enumerate(eventstore.read_events(events_url)["event_id"])}
    files = sorted((Path(folder) / "scores").glob("*/*.parquet"))
    ids = list(train["event_id"]) + list(val["event_id"]) + list(test["event_id"])
    probabilities = {t: eventstore.read_probabilities(events_url, t) for t in TASKS}
    for t, (classes, _) in probabilities.items():
        if not classes:
            raise ValueError(f"{events_url}: no class probabilities for {t}; run "
                             f"cavebank classify first")
    dists = fusion.class_distances(
        files, ids, {t: fusion.class_codes(bank_labels[t], c) for t, (c, _) in
                     probabilities.items()},
        {t: len(c) for t, (c, _) in probabilities.items()})
    fused, alone, chosen = [], [], {}
    rows_of = [order[e] for e in ids]
    n_tr, n_va = len(train), len(val)
    va, te = slice(n_tr, n_tr + n_va), slice(n_tr + n_va, None)
    q = None                         # the fused type answer, for the coarser tasks
    for t in ("type", *(t for t in TASKS if t != "type")):
        classes, proba = probabilities[t]
        dist, p = dists[t], proba[rows_of]
        model = evidence.fit(dist[:n_tr], fusion.truth_index(train[t].to_numpy(), classes),
                             len(classes))
        log_ev = model.log_proba(dist)
        mu, trials = fusion.choose_weight(p[va], log_ev[va], val[t].to_numpy(), classes)
        chosen[t] = {"mu": mu, "validation": trials, "evidence_weights":
                     model.weights.tolist(), "evidence_fit_events": model.n_fit,
                     "lambda": 0.0}
        log_types = None
        if t == "type":
            q = fusion.type_posterior(p, log_ev, mu)
        else:
            log_types = fusion.log_from_types(q, fusion.class_map(
                train["type"].to_numpy(), train[t].to_numpy(), probabilities["type"][0],
                classes))
            lam, lam_trials = fusion.choose_type_weight(p[va], log_ev[va], mu, log_types[va],
                                                        val[t].to_numpy(), classes)
            chosen[t].update({"lambda": lam, "validation_lambda": lam_trials})
        y = test[t].to_numpy()
        lt = None if log_types is None else log_types[te]
        for out, pred in ((fused, fusion.predictions(p[te], log_ev[te], classes, mu, lt,
                                                     chosen[t]["lambda"])),
                          (alone, fusion.matching_alone(p[te], log_ev[te], classes))):
            pr, rc, f1 = weighted_prf(y, pred.to_numpy())
            out.append({"task": t, "precision": pr, "recall": rc, "f1": f1})
    return ([dict(r, model=name) for r in fused],
            [dict(r, model=f"{name}: matching alone, calibrated") for r in alone], chosen)


def matched_test(matches: pd.DataFrame, labels: pd.DataFrame) -> pd.DataFrame:
    """The matches of the test events, with their Table 1 labels (``label_<task>``)."""
    m = labels.rename(columns={t: f"label_{t}" for t in TASKS}).merge(
        matches, on="event_id", how="left", validate="one_to_one")
    known_types = set(labels["type"])
    m["predicted_type"] = m["predicted_type"].fillna("")
    m.loc[~m["predicted_type"].isin(known_types), "predicted_type"] = UNKNOWN_CLASS
    for t in ("cat17", "arc"):
        m[f"predicted_{t}"] = m[f"predicted_{t}"].fillna("")
    return m


def rows(name: str, m: pd.DataFrame) -> list[dict]:
    """Table 1 rows (weighted precision, recall, F1) of a matched test split."""
    out = []
    for t in TASKS:
        p, r, f = weighted_prf(m[f"label_{t}"].to_numpy(), m[f"predicted_{t}"].to_numpy())
        out.append({"model": name, "task": t, "precision": p, "recall": r, "f1": f})
    return out


def top3_share(m: pd.DataFrame, task: str) -> float:
    """Share of events whose true class lies in group ranks 1 to 3."""
    r = m[f"rank_{task}"].to_numpy()
    r = r[r >= 0]
    return float(np.mean((r >= 1) & (r <= 3))) if r.size else float("nan")


def plot_group_ranks(m: pd.DataFrame, task: str, out: Path, title: str) -> Path:
    """Histogram of the group rank of the true class (as in the paper's Fig. 3): ranks 1
    to MAX_RANK, then the ranks beyond, then events whose true class is not in H_red."""
    r = m[f"rank_{task}"].to_numpy()
    r = r[r >= 0]
    counts = [int((r == k).sum()) for k in range(1, MAX_RANK + 1)]
    counts += [int((r > MAX_RANK).sum()), int((r == 0).sum())]
    labels = [str(k) for k in range(1, MAX_RANK + 1)] + [f">{MAX_RANK}", "not in\nH_red"]
    share = np.array(counts) / max(r.size, 1)
    fig, ax = plt.subplots(figsize=(9, 3.6))
    colors = ["tab:green"] * 3 + ["tab:blue"] * (MAX_RANK - 3) + ["tab:gray", "tab:red"]
    ax.bar(range(len(counts)), share, color=colors)
    ax.set_xticks(range(len(counts)), labels, fontsize=8)
    ax.set_xlabel("group rank of the true class")
    ax.set_ylabel("share of test events")
    ax.set_title(f"{title}: {TASK_NAMES[task]} ({r.size:,} events, "
                 f"{top3_share(m, task):.1%} in ranks 1-3)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def write_report(events_url: str, archive_url: str, models_dir: str | Path,
                 matches: dict[str, str], out: str | Path) -> dict:
    """Table 1 (the classifiers' rows from ``models_dir``, one CavePerception row per
    results store in ``matches``: row name -> folder), the group-rank PNGs and shares of
    every results store, and ``report.md`` linking them. Returns the figures."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    classifier_rows = pd.read_json(Path(models_dir) / "rows.json")
    train, val, labels = split_labels(events_url, archive_url)
    all_rows = classifier_rows[["model", "task", "precision", "recall", "f1"]] \
        .to_dict("records")
    figures: dict = {"n_test": len(labels), "n_validation": len(val), "n_train": len(train),
                     "stores": {}}
    pngs = []
    for k, (name, folder) in enumerate(matches.items()):
        m = matched_test(matching.read_matches(folder), labels)
        fused, alone, chosen = fused_rows(name, events_url, folder, train, val, labels)
        all_rows += fused
        if k == 0:
            all_rows += rows(f"{name}: matching alone", m) + alone
        slug = name.lower().replace(" ", "-").replace("(", "").replace(")", "")
        f = {"mean_hred": float(m["n_hred"].mean()), "fusion": chosen,
             "hred_lacks_truth": {t: float((m[f"rank_{t}"] == 0).mean()) for t in TASKS}}
        for t in TASKS:
            f[f"top3_{t}"] = top3_share(m, t)
            pngs.append((name, t, plot_group_ranks(m, t, out / f"group-rank-{slug}-{t}.png",
                                                  name).name))
        figures["stores"][name] = f
    table = table1(all_rows)
    csv, md = write_table(table, out)
    figures["table1"] = {f"{m} {t}": float(table.loc[m, (t, "f1")])
                         for m in table.index for t in TASKS}
    lines = ["# CavePerception report", "",
             f"Test split: {len(labels):,} labelled aircraft events (days apart from "
             "training). Weighted precision, recall and F1.", "",
             f"## Table 1 ([CSV]({csv.name}))", "", md.read_text(), "",
             "## Group ranks of the true class", "",
             "| results | " + " | ".join(f"{t} in ranks 1-3" for t in TASKS) + " | mean H_red |",
             "|---|" + "---|" * (len(TASKS) + 1)]
    for name, f in figures["stores"].items():
        lines.append(f"| {name} | " + " | ".join(f"{f[f'top3_{t}']:.1%}" for t in TASKS)
                     + f" | {f['mean_hred']:,.0f} |")
    lines.append("")
    for name, t, png in pngs:
        lines += [f"### {name}: {TASK_NAMES[t]}", "", f"![{name} {t}]({png})", ""]
    lines += ["## Sources", "", f"- events: `{events_url}`", f"- archive: `{archive_url}`",
              f"- models: `{models_dir}`"] + [f"- {n}: `{p}`" for n, p in matches.items()]
    lines += ["## Fusion weights (evidence fit on the training split; mu, then lambda "
              "chosen on the validation split)", "",
              "mu weighs the matching evidence of the task, lambda the fused type answer "
              "summed to the task's classes.", "",
              "| results | " + " | ".join(TASKS) + " |", "|---|" + "---|" * len(TASKS)]
    for name, f in figures["stores"].items():
        lines.append(f"| {name} | " + " | ".join(
            f"mu {f['fusion'][t]['mu']:g}" + (f", lambda {f['fusion'][t]['lambda']:g}"
                                              if t != "type" else "") for t in TASKS) + " |")
    lines.append("")
    (out / "report.md").write_text("\n".join(lines) + "\n")
    (out / "figures.json").write_text(json.dumps(figures, indent=1, default=float))
    figures["report"] = str(out / "report.md")
    return figures
