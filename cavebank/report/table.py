"""Reports: Table 1 with the CavePerception rows, group-rank histograms (the paper's
Fig. 3) and shares, the days since training, one page linking all. Nothing is fitted here.

The protocol:

- Every row is scored on the models' own test split (``MODELS/labels.parquet``, days
  apart from training and validation), whatever days the stores have gained since.
- The type classes are the classifiers' (a vocabulary of the training split); a
  predicted type outside them counts as ``Unknown``, never decided by test labels.
- A task whose test events or classifiers hold a single class is "not scored (one
  class)": every answer would be right.
- CavePerception's answers are read from identification stores
  (:mod:`cavebank.identify.identification`); phi(E) alone is a row of its own, so that a
  mixture's own gain is not credited to the matching, and so is phi(E) restricted to
  H_red (mu = lambda = 0), so that the restriction's gain is not either: the bank is
  credited only with CavePerception's gain above that row, given with a paired 95 %
  interval resampled by day (:mod:`cavebank.report.bootstrap`).
- The matching-alone rows come from the motion-only store where there is one (H_red
  from the motion only), and an empty H_red is a wrong answer there, not the
  classifier's.
- Group ranks are shown for every results store: after H_red as the paper does (H_red
  cut by phi(E)'s class: that class's rank is then decided by the classifier, 1 or 0)
  and with H_red from the motion only (every type), which measures the matching itself.
- A second table, "every type", scores the type against the log's true type
  (``true_type``: ``Unknown`` is wrong where the log knows the type), by how many training
  events the true type has: phi(E), CavePerception with the open vocabulary
  (:mod:`cavebank.identify.vocabulary`) and the matching alone (its best bank type, from
  the motion-only store where there is one).
- Days after the split's last day are a separate section (counts, class mix, agreement
  with phi(E), and, where the log labels them, their F1), never mixed into Table 1.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cavebank.classify import models  # noqa: E402
from cavebank.classify.dataset import HELD_OUT, UNKNOWN_CLASS, read_labels  # noqa: E402
from cavebank.classify.metrics import weighted_prf  # noqa: E402
from cavebank.forward import bank  # noqa: E402
from cavebank.identify import identification as identify
from cavebank.identify import vocabulary
from cavebank.match import matching  # noqa: E402
from cavebank.readings import archive  # noqa: E402
from cavebank.report.bootstrap import day_bootstrap, interval  # noqa: E402
from cavebank.report.comparison import EVENTS_FILE, event_answers  # noqa: E402
from cavebank.settings import TASKS  # noqa: E402
from cavebank.shares import per_class_share  # noqa: E402

TASK_NAMES = {"type": "aircraft type", "cat17": "17 geometric categories", "arc": "ARC"}
MAX_RANK = 20
NOT_SCORED = "not scored (one class)"
METRICS = ("precision", "recall", "f1")
BOOTSTRAP_REPLICATES = 2000


def as_type_classes(predicted: np.ndarray, type_classes: list[str]) -> np.ndarray:
    """The Unknown rule: a predicted type outside the classifiers' type classes (or none,
    an empty H_red) is ``Unknown``."""
    p = np.asarray(predicted, dtype=object)
    return np.where(np.isin(p.astype(str), list(type_classes)), p, UNKNOWN_CLASS)


def score(name: str, truth: pd.DataFrame, answers: pd.DataFrame,
          classes: dict[str, list[str]]) -> list[dict]:
    """Table 1 rows of one model: weighted precision, recall and F1 per task, or
    :data:`NOT_SCORED` (NaN figures) where the task has one class.

    Parameters
    ----------
    truth, answers : one column per task, rows aligned (the test events)
    classes : task -> the classifiers' classes
    """
    out = []
    for t in TASKS:
        y = truth[t].to_numpy().astype(str)
        pred = answers[t].to_numpy()
        if t == "type":
            pred = as_type_classes(pred, classes[t])
        if len(set(y)) < 2 or len(classes[t]) < 2:
            out.append({"model": name, "task": t, **dict.fromkeys(METRICS, math.nan),
                        "scored": False})
            continue
        p, r, f = weighted_prf(y, pred.astype(str))
        out.append({"model": name, "task": t, "precision": p, "recall": r, "f1": f,
                    "scored": True})
    return out


def table1_markdown(table: pd.DataFrame) -> str:
    """Table 1 as Markdown, three decimals; only the best value of each column bold (every
    row that shows it, on a tie); an unscored task reads :data:`NOT_SCORED`."""
    cols = list(table.columns)
    header = "| model | " + " | ".join(f"{t} {m}" for t, m in cols) + " |"
    lines = [header, "|" + "---|" * (len(cols) + 1)]
    shown = table.round(3)
    best = {c: shown[c].max(skipna=True) for c in cols}
    for name, row in shown.iterrows():
        cells = []
        for c in cols:
            v = row[c]
            if not np.isfinite(v):
                cells.append(NOT_SCORED if c[1] == "f1" else "-")
            else:
                cells.append(f"**{v:.3f}**" if v == best[c] else f"{v:.3f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def rank_counts(ranks: np.ndarray) -> tuple[list[int], float]:
    """Histogram of group ranks of the true class (ranks 1..MAX_RANK, beyond, not in
    H_red) over the events whose truth is known (rank >= 0), and the share in ranks 1-3
    (NaN when none is known)."""
    r = np.asarray(ranks)
    r = r[r >= 0]
    counts = [int((r == k).sum()) for k in range(1, MAX_RANK + 1)]
    counts += [int((r > MAX_RANK).sum()), int((r == 0).sum())]
    share = float(np.mean((r >= 1) & (r <= 3))) if r.size else math.nan
    return counts, share


def plot_group_ranks(ranks: np.ndarray, out: Path, title: str) -> Path:
    """The histogram of :func:`rank_counts` as a PNG."""
    counts, share = rank_counts(ranks)
    n = max(sum(counts), 1)
    labels = [str(k) for k in range(1, MAX_RANK + 1)] + [f">{MAX_RANK}", "not in\nH_red"]
    fig, ax = plt.subplots(figsize=(9, 3.6))
    colors = ["tab:green"] * 3 + ["tab:blue"] * (MAX_RANK - 3) + ["tab:gray", "tab:red"]
    ax.bar(range(len(counts)), np.array(counts) / n, color=colors)
    ax.set_xticks(range(len(counts)), labels, fontsize=8)
    ax.set_xlabel("group rank of the true class")
    ax.set_ylabel("share of test events")
    ax.set_title(f"{title} ({sum(counts):,} events, {share:.1%} in ranks 1-3)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in name.lower()).strip("-")


def since_training(ident: pd.DataFrame, ranked: pd.DataFrame, last_day,
                   type_classes: list[str]) -> dict:
    """The days after the split's last day: events, days, the answers' class mix, their
    agreement with phi(E) and, where the movement log labels them, weighted F1."""
    new = ident[ident["day"] > last_day]
    out: dict = {"events": len(new), "days": int(new["day"].nunique())}
    if not len(new):
        return out
    out["first_day"], out["last_day"] = str(new["day"].min()), str(new["day"].max())
    out["arc_mix"] = new["arc"].value_counts(normalize=True).round(3).to_dict()
    out["top_types"] = new["type"].value_counts().head(5).to_dict()
    out["agreement_with_phi"] = {t: float((new[t] == new[f"phi_{t}"]).mean()) for t in TASKS}
    truth = ranked.set_index("event_id").reindex(new["event_id"])
    known = (truth["true_type"].fillna("") != "").to_numpy()
    out["labelled"] = int(known.sum())
    if known.any():
        y = truth[known]
        out["f1"] = {t: weighted_prf(
            (as_type_classes(y[f"true_{t}"].to_numpy(), type_classes) if t == "type"
             else y[f"true_{t}"].to_numpy()).astype(str),
            new[known][t].to_numpy().astype(str))[2] for t in TASKS}
    return out


def _group_ranks(test: pd.DataFrame, ranked: pd.DataFrame, name: str, out: Path,
                 pngs: list) -> dict:
    """Mean H_red and the share in group ranks 1-3 per task of the test events of a
    results store, plain and per class (:func:`cavebank.shares.per_class_share`), and in
    class ranks 1-3 (:mod:`cavebank.match.ranking`); the group ranks' histograms written
    as PNGs (appended to ``pngs``)."""
    m = test[["event_id"]].merge(ranked, on="event_id", how="inner")
    f = {"mean_hred": float(m["n_hred"].mean()) if len(m) else math.nan}
    for t in TASKS:
        f[f"top3_{t}"] = rank_counts(m[f"rank_{t}"].to_numpy())[1]
        f[f"class_top3_{t}"] = rank_counts(m[f"class_rank_{t}"].to_numpy())[1]
        known = m[m[f"rank_{t}"] >= 0]
        f[f"per_class_top3_{t}"] = per_class_share(
            known[f"rank_{t}"].between(1, 3).to_numpy(), known[f"true_{t}"].astype(str).to_numpy())
        png = plot_group_ranks(m[f"rank_{t}"].to_numpy(),
                               out / f"group-rank-{_slug(name)}-{t}.png",
                               f"{name}: {TASK_NAMES[t]}")
        pngs.append((name, t, png.name))
    return f


def frequent_classes(train: pd.DataFrame, test: pd.DataFrame, k: int = 3) -> dict:
    """The trivial ranking's shares, the baseline of the group and class ranks: per task,
    the share of the test events whose true class is one of the ``k`` most frequent of
    the training split (ties by label), plain and per class.

    Parameters
    ----------
    train, test : the saved split's rows (``true_type``, ``cat17``, ``arc``)
    """
    f = {}
    for t in TASKS:
        col = "true_type" if t == "type" and "true_type" in train else t
        counts = train[col].astype(str).value_counts()
        top = sorted(counts.index, key=lambda c: (-counts[c], c))[:k]
        truth = test[col].astype(str).to_numpy()
        hit = np.isin(truth, top)
        f[f"top3_{t}"] = float(hit.mean()) if hit.size else math.nan
        f[f"per_class_top3_{t}"] = per_class_share(hit, truth)
    return f


def hub(nearest: np.ndarray, truth: np.ndarray, floor: float = 0.01, limit: float = 3.0
        ) -> dict:
    """The hub among a store's test events: the type nearest for most of them, the share
    it is nearest for (the hub rate) and its share of their true types; and, among the
    types nearest for at least ``floor`` of the events, the largest ratio of that share to
    the type's true share (inf for a type never true), how many are nearest more than
    ``limit`` times as often as they are true (issue 25's bound) and the share of the
    events those are nearest for.

    Parameters
    ----------
    nearest : the type of each event's best hypothesis ('' for an empty H_red)
    truth : each event's true type
    """
    near = pd.Series(np.asarray(nearest).astype(str))
    near = near[near != ""]
    true = pd.Series(np.asarray(truth).astype(str)).value_counts(normalize=True)
    if near.empty:
        return {"type": "", "rate": math.nan, "true_share": math.nan, "worst": "",
                "worst_ratio": math.nan, "n_over": 0, "over_share": math.nan}
    share = near.value_counts(normalize=True)
    top = str(share.index[0])
    frequent = share[share >= floor]
    ratio = frequent / true.reindex(frequent.index).fillna(0.0)
    worst = str(ratio.sort_values(ascending=False, kind="stable").index[0])
    over = ratio[ratio > limit]
    return {"type": top, "rate": float(share.iloc[0]), "true_share": float(true.get(top, 0.0)),
            "worst": worst, "worst_ratio": float(ratio[worst]), "n_over": int(over.size),
            "over_share": float(frequent[over.index].sum())}


def _answer(column: pd.Series, task: str, classes: dict[str, list[str]]) -> np.ndarray:
    """An answer column as scored: a type outside the classifiers' classes is Unknown."""
    a = column.to_numpy()
    return (as_type_classes(a, classes[task]) if task == "type" else a).astype(str)


def _gains(name: str, test: pd.DataFrame, answers: pd.DataFrame,
           classes: dict[str, list[str]]) -> list[dict]:
    """CavePerception's weighted-F1 gain over phi(E) restricted to H_red (what the bank
    adds) and over phi(E), per task, with paired 95 % intervals resampled by test day
    (:mod:`cavebank.report.bootstrap`)."""
    out = []
    for t in TASKS:
        y = test[t].to_numpy().astype(str)
        if len(set(y)) < 2 or len(classes[t]) < 2:
            continue
        cp = _answer(answers[t], t, classes)
        for other, col in (("phi(E) restricted to H_red", f"restricted_{t}"),
                           ("phi(E)", f"phi_{t}")):
            b = _answer(answers[col], t, classes)
            g = day_bootstrap(y, cp, b, test["day"].to_numpy(), BOOTSTRAP_REPLICATES)
            lo, hi = interval(g)
            out.append({"results": name, "task": t, "over": other,
                        "gain": weighted_prf(y, cp)[2] - weighted_prf(y, b)[2],
                        "low": lo, "high": hi})
    return out


#: the groups of the "every type" table: training events of the true type
SUPPORT_GROUPS = (("20 or more", 20, None), ("1-19", 1, 19), ("none", 0, 0))


def support_group(counts: np.ndarray) -> np.ndarray:
    """The :data:`SUPPORT_GROUPS` name of each training-event count."""
    c = np.asarray(counts)
    out = np.full(c.shape, "", dtype=object)
    for name, lo, hi in SUPPORT_GROUPS:
        out[(c >= lo) & ((c <= hi) if hi is not None else True)] = name
    return out


def every_type(test: pd.DataFrame, counts: pd.Series, answers: dict[str, np.ndarray]
               ) -> pd.DataFrame:
    """The "every type" table: per row of ``answers`` (name -> predicted type of every
    test event) and per :data:`SUPPORT_GROUPS` group (and "all"), the events, the weighted
    F1 and the accuracy against ``test["true_type"]``.

    Parameters
    ----------
    counts : training events per true type (:func:`cavebank.identify.vocabulary.training_counts`)
    """
    y = test["true_type"].to_numpy().astype(str)
    group = support_group(pd.Series(y).map(counts).fillna(0).to_numpy().astype(int))
    rows = []
    for name, pred in answers.items():
        pred = np.asarray(pred).astype(str)
        for g in ("all", *(n for n, _, _ in SUPPORT_GROUPS)):
            m = np.ones(len(y), bool) if g == "all" else group == g
            rows.append({"model": name, "group": g, "events": int(m.sum()),
                         "f1": weighted_prf(y[m], pred[m])[2] if m.any() else math.nan,
                         "accuracy": float((y[m] == pred[m]).mean()) if m.any() else math.nan})
    return pd.DataFrame(rows)


def every_type_gains(test: pd.DataFrame, answers: dict[str, np.ndarray], over: str = "phi(E)",
                     n_replicates: int = BOOTSTRAP_REPLICATES) -> list[dict]:
    """Each open-vocabulary row's weighted-F1 gain over ``over`` against the log's true
    type on every test event, with its paired 95 % interval resampled by test day."""
    y = test["true_type"].to_numpy().astype(str)
    base = np.asarray(answers[over]).astype(str)
    out = []
    for name, a in answers.items():
        if not name.endswith("open vocabulary"):
            continue
        a = np.asarray(a).astype(str)
        lo, hi = interval(day_bootstrap(y, a, base, test["day"].to_numpy(), n_replicates))
        out.append({"model": name, "over": over, "low": lo, "high": hi,
                    "gain": weighted_prf(y, a)[2] - weighted_prf(y, base)[2]})
    return out


def held_out_accuracy(test: pd.DataFrame, held: list[str],
                      ranked: dict[str, list[np.ndarray]]) -> list[dict]:
    """Top-1 and top-3 accuracy against ``test["true_type"]`` on the test events of the
    held-out types ``held``, per row of ``ranked`` (name -> the answer and the next
    classes, one array of every test event per rank; fewer than three: top-3 is NaN)."""
    m = test["true_type"].isin(held).to_numpy()
    y = test["true_type"].to_numpy().astype(str)[m]
    out = []
    for name, cols in ranked.items():
        hits = [np.asarray(c).astype(str)[m] == y for c in cols]
        out.append({"model": name, "events": int(m.sum()),
                    "top1": float(hits[0].mean()) if m.any() else math.nan,
                    "top3": float(np.any(hits[:3], axis=0).mean())
                    if m.any() and len(hits) >= 3 else math.nan})
    return out


def distinct_types(top_types: pd.Series, k: int = 3) -> list[np.ndarray]:
    """The first ``k`` distinct types of each event's ranked hypotheses ('' padding)."""
    firsts = [list(dict.fromkeys(t))[:k] if isinstance(t, list | np.ndarray) else []
              for t in top_types]
    return [np.array([f[i] if i < len(f) else "" for f in firsts], dtype=object)
            for i in range(k)]


def every_type_markdown(table: pd.DataFrame) -> str:
    """The "every type" table as Markdown: one row per model, weighted F1 (accuracy) per
    group."""
    groups = list(dict.fromkeys(table["group"]))
    n = table.drop_duplicates("group").set_index("group")["events"]
    lines = ["| model | " + " | ".join(f"{g} ({n[g]:,} events)" for g in groups) + " |",
             "|---|" + "---|" * len(groups)]
    for name, t in table.groupby("model", sort=False):
        t = t.set_index("group")
        lines.append(f"| {name} | " + " | ".join(
            "-" if not np.isfinite(t.loc[g, "f1"]) else
            f"{t.loc[g, 'f1']:.3f} ({t.loc[g, 'accuracy']:.1%})" for g in groups) + " |")
    return "\n".join(lines) + "\n"


def _rules(every: dict) -> str:
    """Each store's fitted open-vocabulary rule in words."""
    def one(rule: dict) -> str:
        beta = rule.get("beta")
        return (f"tau {rule['tau']:g}, "
                + ("beta none (a named class is never replaced)" if beta is None
                   else f"beta {beta:g}"))
    return "; ".join(f"{n}: {one(r)}" for n, r in every["rules"].items())


def _page(figures: dict, test: pd.DataFrame, md: str, caveats: list[str],
          pngs: list[tuple[str, str, str]], last_day, models_dir: str | Path,
          identification: dict[str, str]) -> list[str]:
    """The lines of ``report.md``: the test split, Table 1, the group ranks and their
    figures, the days since training, the combination's weights and the sources."""
    lines = ["# CavePerception report", "",
             f"Test split (saved with the models): {len(test):,} labelled aircraft events, "
             f"days {test['day'].min()} to {test['day'].max()} (training and validation "
             "before them). Weighted precision, recall and F1; the best of each column "
             "bold.", "",
             "phi(E), the classifier behind H_red and the combination (chosen on the validation "
             "split): " + "; ".join(f"{t} = {v}" for t, v in figures["phi"].items()) + ". "
             "Every CavePerception row uses it; its row alone is `phi(E)`.", "",
             "## Table 1 ([CSV](table1.csv))", "", md, "",
             "## Group ranks of the true class", "",
             "Each share beside its mean over the true classes (each class counted once: "
             "a gain there is not the frequent classes taking the ranks). The class rank "
             "counts each wrong class once, however many of its hypotheses are nearer "
             "(the group rank counts them all).", "",
             "| results | " + " | ".join(f"{t} in ranks 1-3 (per class)" for t in TASKS)
             + " | " + " | ".join(f"{t} in class ranks 1-3" for t in TASKS)
             + " | mean H_red |",
             "|---|" + "---|" * (2 * len(TASKS) + 1)]
    base = figures["frequent_classes"]
    lines.append("| the three most frequent training classes (the trivial ranking) | "
                 + " | ".join(f"{base[f'top3_{t}']:.1%} ({base[f'per_class_top3_{t}']:.1%})"
                              for t in TASKS)
                 + " | " + " | ".join(f"{base[f'top3_{t}']:.1%}" for t in TASKS) + " | - |")
    for name, f in figures["stores"].items():
        lines.append(f"| {name} | " + " | ".join(
            f"{f[f'top3_{t}']:.1%} ({f[f'per_class_top3_{t}']:.1%})" for t in TASKS)
            + " | " + " | ".join(f"{f[f'class_top3_{t}']:.1%}" for t in TASKS)
            + f" | {f['mean_hred']:,.0f} |")
    lines += [""] + [f"- {c}" for c in caveats] + [""]
    lines += [f"- {name}: the nearest type is the {f['hub']['type']} for "
              f"{f['hub']['rate']:.1%} of the test events, the true type of "
              f"{f['hub']['true_share']:.1%} (the hub rate); the most over-chosen type is "
              f"the {f['hub']['worst']}, "
              + ("never a true type" if math.isinf(f["hub"]["worst_ratio"]) else
                 f"nearest {f['hub']['worst_ratio']:.1f} times as often as it is true")
              + f"; {f['hub']['n_over']} types nearest for at least 1% of the events are "
                f"nearest more than 3 times as often as they are true, for "
                f"{f['hub']['over_share']:.1%} of the events together"
              for name, f in figures["stores"].items() if f["hub"]["type"]]
    lines += ["", "## What the bank adds", "",
              "CavePerception's weighted-F1 gain on the test split over phi(E) restricted to "
              "H_red (mu = lambda = 0: the same pipeline without the matching's evidence; "
              "only a gain above it is the bank's) and over phi(E) alone, with paired 95 % "
              f"intervals from {BOOTSTRAP_REPLICATES:,} replicates resampled by test day.",
              "", "| results | task | over | gain | 95 % interval |", "|---|---|---|---|---|"]
    lines += [f"| {g['results']} | {g['task']} | {g['over']} | {g['gain']:+.3f} | "
              f"[{g['low']:+.3f}, {g['high']:+.3f}] |" for g in figures["gains"]]
    lines += [""]
    if "every_type" in figures:
        lines += ["## Every type ([CSV](every_type.csv))", "",
                  "The type against the log's true type (`Unknown` is wrong where the log "
                  "knows it), by the training events of the true type: weighted F1 "
                  "(accuracy). CavePerception answers with the open vocabulary (a bank type "
                  "where its closed answer is `Unknown`, or where the bank's share of "
                  "`Unknown` outweighs the named class beta times; "
                  f"{_rules(figures['every_type'])}; chosen on validation); the matching "
                  f"alone is the best bank type of {figures['every_type']['alone_from']}.",
                  "", figures["every_type"]["markdown"], ""]
        lines += [f"- {g['model']} over {g['over']}: {g['gain']:+.3f} "
                  f"[{g['low']:+.3f}, {g['high']:+.3f}] (paired 95 % interval by test day)"
                  for g in figures["every_type"]["gains"]]
    if "held_out" in figures:
        h = figures["held_out"]
        lines += ["## Held-out types", "",
                  f"{len(h['types'])} types whose training and validation events no fit read "
                  f"({', '.join(h['types'])}); their test events, true type first and in the "
                  "first three:", "", "| model | events | top-1 | top-3 |", "|---|---|---|---|"]
        lines += [f"| {r['model']} | {r['events']:,} | {r['top1']:.1%} | "
                  + ("-" if not np.isfinite(r["top3"]) else f"{r['top3']:.1%}") + " |"
                  for r in h["rows"]] + [""]
    for name, t, png in pngs:
        lines += [f"### {name}: {TASK_NAMES[t]}", "", f"![{name} {t}]({png})", ""]
    lines += ["## Days since training (not in Table 1)", ""]
    for name, f in figures["stores"].items():
        s = f["since_training"]
        if not s["events"]:
            lines.append(f"- {name}: no events after {last_day}.")
            continue
        agree = ", ".join(f"{t} {v:.1%}" for t, v in s["agreement_with_phi"].items())
        lines.append(f"- {name}: {s['events']:,} events on {s['days']} days "
                     f"({s['first_day']} to {s['last_day']}); ARC mix {s['arc_mix']}; "
                     f"most frequent types {s['top_types']}; agreement with phi(E) {agree}"
                     + (f"; weighted F1 on the {s['labelled']:,} the log labels: " + ", ".join(
                         f"{t} {v:.3f}" for t, v in s["f1"].items()) if "f1" in s else ""))
    lines += ["", "## Combination weights (fitted in training: evidence on the training split, "
              "mu then lambda on the validation split)", "",
              "| results | " + " | ".join(TASKS) + " |", "|---|" + "---|" * len(TASKS)]
    for name, f in figures["stores"].items():
        lines.append(f"| {name} | " + " | ".join(
            f"mu {f['combination'][t]['mu']:g}" + (f", lambda {f['combination'][t]['lambda']:g}"
                                              if t != "type" else "") for t in TASKS) + " |")
    lines += ["", "## Sources", "", f"- models: `{models_dir}`"] + \
        [f"- {n}: `{u}`" for n, u in identification.items()]
    return lines


def _resolved(url: str | None) -> str | None:
    return None if url is None or "://" in url else str(Path(url).resolve())


def bank_provenance(name: str, matches_dir: str) -> str | None:
    """What a reader must know of the bank a results store was matched against: a bank
    calibrated on another archive than the store's events came from was fitted elsewhere
    (None where it was fitted on this archive; a bank of the prior geometry says so)."""
    meta = matching.read_meta(matches_dir)
    try:
        record = bank.read_calibration_record(meta["bank"])
    except (FileNotFoundError, KeyError):
        return f"{name}: its bank ({meta['bank']}) is not where the matching recorded it."
    if record is None:
        return (f"{name}: the bank is the catalog's prior geometry (catalog/geometry.yaml), "
                "fitted on no recordings.")
    site = record.get("site", {})
    fitted, here = _resolved(site.get("archive")), _resolved(meta.get("archive"))
    if here is None or fitted == here or _same_recordings(meta["archive"], site):
        return None
    return (f"{name}: the bank was calibrated on another site's recordings ({fitted}), "
            f"not on this archive ({here}): it was fitted elsewhere.")


def _same_recordings(url: str, site: dict) -> bool:
    """Whether the archive at ``url`` holds the movement log the calibration's ``site``
    was fitted on (an archive copied or moved: another path, the same recordings);
    False where the site has no digest (a calibration made before it kept one)."""
    digest = site.get("movements")
    return digest is not None and archive.exists(url) and \
        archive.movements_digest(url) == digest


def training_support(labels: pd.DataFrame, test: pd.DataFrame) -> np.ndarray:
    """Training events of each test event's true type (the log's ``true_type`` where the
    split keeps it, else the scored ``type``), 0 for a type training never saw."""
    col = "true_type" if "true_type" in labels else "type"
    counts = labels.loc[labels["split"] == "train", col].astype(str).value_counts()
    return test[col].astype(str).map(counts).fillna(0).to_numpy()


def write_report(models_dir: str | Path, identification: dict[str, str],
                 out: str | Path) -> dict:
    """Table 1 (the classifiers' rows and phi(E) from ``models_dir``, one CavePerception
    row per identification store: row name -> URL), the group-rank PNGs and shares, the
    days since training, and ``report.md`` linking them. Returns the figures."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    labels = read_labels(models_dir)
    test = labels[labels["split"] == "test"].reset_index(drop=True)
    classes = models.classes(models_dir)
    phi = models.read_phi(models_dir)
    saved = pd.read_json(Path(models_dir) / "rows.json")
    rows = [{"model": r["model"], "task": r["task"],
             **{m: (r[m] if len(set(test[r["task"]])) > 1 and len(classes[r["task"]]) > 1
                    else math.nan) for m in METRICS}}
            for r in saved.to_dict("records")]
    figures: dict = {"n_test": len(test), "n_validation": int((labels["split"] == "validation")
                                                            .sum()),
                     "n_train": int((labels["split"] == "train").sum()),
                     "phi": {t: v["name"] for t, v in phi["tasks"].items()}, "stores": {},
                     "frequent_classes": frequent_classes(labels[labels["split"] == "train"],
                                                          test)}
    pngs, caveats, alone_rows, per_event = [], [], [], []
    support = training_support(labels, test)
    last_day = labels["day"].max()
    idents = {name: (identify.read_identification(url), identify.read_meta(url))
              for name, url in identification.items()}
    own = [n for n, (_, m) in idents.items() if not m["inputs"]["reduction"].get("category")]
    alone_from = own[0] if own else next(iter(idents))
    if not own:
        caveats.append(f"The matching-alone rows come from {alone_from}, whose H_red is cut "
                       "by phi(E): its class decides them in part (no motion-only store).")
    gains = []
    for name, (ident, meta) in idents.items():
        ranked = matching.read_matches(meta["inputs"]["matches"])
        ans = test[["event_id", "day"]].merge(ident.drop(columns="day"), on="event_id",
                                              how="left", validate="1:1")
        answers = ans.fillna({c: "" for c in ans.columns if ans[c].dtype == object})
        rows += score(name, test, answers, classes)
        restricted = answers[[f"restricted_{t}" for t in TASKS]].set_axis(list(TASKS), axis=1)
        rows += score(f"{name}: phi(E) restricted to H_red", test, restricted, classes)
        gains += _gains(name, test, answers, classes)
        alone = test[["event_id"]].merge(ranked, on="event_id", how="left", validate="1:1") \
            .rename(columns={f"predicted_{t}": t for t in TASKS}).fillna({t: "" for t in TASKS})
        if name == alone_from:
            alone_rows += score(f"{name}: matching alone", test, alone, classes)
            alone_rows += score(f"{name}: matching alone, calibrated", test, answers[
                [f"matching_{t}" for t in TASKS]].set_axis(list(TASKS), axis=1), classes)
        per_event.append(event_answers(name, test, pd.DataFrame(
            {c: _answer(answers[c], t, classes) for t in TASKS
             for c in (t, f"restricted_{t}", f"matching_{t}")}
            | {f"alone_{t}": _answer(alone[t], t, classes) for t in TASKS}),
            ranked, support))
        provenance = bank_provenance(name, meta["inputs"]["matches"])
        if provenance:
            caveats.append(provenance)
        r = meta["inputs"]["reduction"]
        if r.get("category") and r.get("probability_mass") is None:
            caveats.append(f"{name}: H_red is cut by phi(E)'s {r['category']}, so the "
                           f"{r['category']} group rank of a classified event is 1 or 0: "
                           "it is decided by the classifier, not by the matching.")
        elif not r.get("category"):
            caveats.append(f"{name}: H_red holds every type at the estimated motion, so "
                           "its group ranks are the matching's own (phi(E) enters only "
                           "the combination).")
        f = _group_ranks(test, ranked, name, out, pngs)
        nearest = test[["event_id", "true_type" if "true_type" in test else "type"]].merge(
            ident[["event_id", "top_types"]], on="event_id", how="inner")
        f["hub"] = hub(nearest["top_types"].map(
            lambda t: str(t[0]) if len(t) else "").to_numpy(), nearest.iloc[:, 1].to_numpy())
        f.update({"combination": meta["combination"], "reduction": r,
                  "since_training": since_training(ident, ranked, last_day, classes["type"])})
        figures["stores"][name] = f
    figures["gains"] = gains
    pd.concat(per_event, ignore_index=True).to_parquet(out / EVENTS_FILE, index=False)
    if "true_type" in labels:
        by_event = {n: test[["event_id"]].merge(i, on="event_id", how="left",
                                                validate="1:1").fillna("")
                    for n, (i, _) in idents.items()}
        first, alone = by_event[next(iter(idents))], by_event[alone_from]
        answers = {"phi(E)": first["phi_type"],
                   **{f"{n}, open vocabulary": e["type"] for n, e in by_event.items()},
                   f"{alone_from}: matching alone": alone["bank_type"]}
        et = every_type(test, vocabulary.training_counts(labels), answers)
        et.to_csv(out / "every_type.csv", index=False, float_format="%.3f")
        held = sorted(set(labels.loc[labels["split"] == HELD_OUT, "true_type"].astype(str)))
        if held:
            figures["held_out"] = {"types": held, "rows": held_out_accuracy(test, held, {
                "phi(E)": [first["phi_type"]],
                **{f"{n}, open vocabulary": [e["type"], e["type_2"], e["type_3"]]
                   for n, e in by_event.items()},
                f"{alone_from}: matching alone": distinct_types(alone["top_types"])})}
        figures["every_type"] = {"rows": et.to_dict("records"), "alone_from": alone_from,
                                 "gains": every_type_gains(test, answers),
                                 "rules": {n: {k: m["open_vocabulary"].get(k)
                                               for k in ("tau", "beta")}
                                           for n, (_, m) in idents.items()},
                                 "markdown": every_type_markdown(et)}
    rows += alone_rows
    table = models.table1(rows)
    flat = table.copy()
    flat.columns = [f"{t} {m}" for t, m in flat.columns]
    flat.to_csv(out / "table1.csv", float_format="%.3f")
    md = table1_markdown(table)
    (out / "table1.md").write_text(md)
    figures["table1"] = {f"{m} {t}": float(table.loc[m, (t, "f1")])
                         for m in table.index for t in TASKS}
    lines = _page(figures, test, md, caveats, pngs, last_day, models_dir, identification)
    (out / "report.md").write_text("\n".join(lines) + "\n")
    (out / "figures.json").write_text(json.dumps(figures, indent=1, default=str))
    figures["report"] = str(out / "report.md")
    return figures
