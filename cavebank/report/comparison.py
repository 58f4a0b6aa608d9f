"""Two runs of the same test split, paired event by event.

A setting is credited end to end by running the pipeline twice on one world, one events
store and one saved split, the setting changed and nothing else (the calibration's
engine step, say: ``catalog/calibrate.yaml``), and reading both runs' stores with
``cavebank report``. Each report keeps its test events' answers and ranks in
``events.parquet`` (:func:`event_answers`: one row per results store and test event, each
answer as Table 1 scores it); ``cavebank report --against OTHER`` pairs this report's
file with the other's (:func:`paired_runs`) and gives, per results store of one name in
both and per task, each figure of this run beside the other's and their difference with
a paired 95 % interval resampled by test day (:mod:`cavebank.report.bootstrap`):

- weighted F1 of CavePerception, of phi(E) restricted to H_red, of the matching alone
  (an empty H_red wrong) and of the matching alone calibrated;
- the shares of events whose true class is in group ranks 1-3 and in class ranks 1-3
  (:mod:`cavebank.match.ranking`), over the events whose truth is known in both;
- the type's group-rank share by the true type's training events
  (:data:`SUPPORT_BINS`): where among rare and frequent types a change moved it.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cavebank.classify.metrics import weighted_prf  # noqa: E402
from cavebank.report.bootstrap import day_bootstrap, interval, share_bootstrap  # noqa: E402
from cavebank.settings import TASKS  # noqa: E402

#: the file of a report folder that holds its test events' answers and ranks
EVENTS_FILE = "events.parquet"
#: weighted-F1 figures: column prefix -> name
ANSWERS = {"cavebank": "CavePerception", "restricted": "phi(E) restricted to H_red",
           "alone": "the matching alone", "matching": "the matching alone, calibrated"}
#: rank figures: column prefix -> name (the true class in ranks 1-3)
RANKS = {"rank": "group ranks 1-3", "class_rank": "class ranks 1-3"}
#: the type's group ranks by the true type's training events: name, lowest, highest
SUPPORT_BINS = (("fewer than 30", 0, 29), ("30-299", 30, 299), ("300 or more", 300, None))
#: the columns every events file holds
COLUMNS = ("results", "event_id", "day", "support",
           *(f"{p}_{t}" for p in ("true", *ANSWERS, *RANKS) for t in TASKS))


def event_answers(name: str, test: pd.DataFrame, answers: pd.DataFrame,
                  ranked: pd.DataFrame, support: pd.Series) -> pd.DataFrame:
    """One results store's rows of ``events.parquet``.

    Parameters
    ----------
    name : the results store's Table 1 row name
    test : the test events (``event_id``, ``day`` and the truth of each task as scored)
    answers : the identification's answers of the same events, rows aligned, each as
        scored (a type outside the classifiers' classes ``Unknown``): ``<task>``,
        ``restricted_<task>``, ``matching_<task>`` and ``alone_<task>``
    ranked : the results store's ranked events (``rank_<task>``, ``class_rank_<task>``);
        an event it lacks gets rank -1 (not counted, as the report's group ranks)
    support : training events of each test event's true type, rows aligned
    """
    out = pd.DataFrame({"results": name, "event_id": test["event_id"].to_numpy(),
                        "day": test["day"].astype(str).to_numpy(),
                        "support": np.asarray(support, dtype=np.int64)})
    r = test[["event_id"]].merge(ranked, on="event_id", how="left", validate="1:1")
    for t in TASKS:
        out[f"true_{t}"] = test[t].astype(str).to_numpy()
        out[f"cavebank_{t}"] = answers[t].astype(str).to_numpy()
        for p in ("restricted", "alone", "matching"):
            out[f"{p}_{t}"] = answers[f"{p}_{t}"].astype(str).to_numpy()
        for p in RANKS:
            out[f"{p}_{t}"] = r[f"{p}_{t}"].fillna(-1).astype(np.int64).to_numpy()
    return out[list(COLUMNS)]


def _row(name: str, task: str, figure: str, value: float, base: float,
         gains: np.ndarray, n: int) -> dict:
    lo, hi = interval(gains)
    return {"results": name, "task": task, "figure": figure, "events": n, "value": value,
            "base": base, "difference": value - base, "lo": lo, "hi": hi}


def paired_runs(events: pd.DataFrame, base: pd.DataFrame, n_replicates: int = 2000,
                seed: int = 0) -> pd.DataFrame:
    """Each figure of ``events`` (this report's :func:`event_answers`) beside ``base``'s
    (another run's of the same test events), per results store in both and task, with
    the difference's paired 95 % interval resampled by test day.

    Returns
    -------
    DataFrame: ``results``, ``task``, ``figure`` (an :data:`ANSWERS` or :data:`RANKS`
    name, or the type's group ranks of a :data:`SUPPORT_BINS` group), ``events``,
    ``value``, ``base``, ``difference``, ``lo``, ``hi`` (F1 or a share, as a fraction).
    A task whose test events hold one class is left out (Table 1 does not score it).

    Raises
    ------
    ValueError
        If the two share no results store name, or a store's test events or their truth
        differ (another split: report both runs with the same models).
    """
    names = [n for n in events["results"].unique() if n in set(base["results"])]
    if not names:
        here, there = (", ".join(e["results"].unique()) for e in (events, base))
        raise ValueError(f"no results store of this report ({here}) is in the other "
                         f"({there}): name the rows alike with --identification NAME=STORE")
    rows = []
    for name in names:
        a = events[events["results"] == name].sort_values("event_id", ignore_index=True)
        b = base[base["results"] == name].sort_values("event_id", ignore_index=True)
        truth = [f"true_{t}" for t in TASKS]
        if not (a["event_id"].tolist() == b["event_id"].tolist()
                and a[truth].equals(b[truth])):
            raise ValueError(f"results {name}: field event_id or true_<task>: the other "
                             "report holds other test events or other truth; report both "
                             "runs on the same models' split")
        days = a["day"].to_numpy()
        for t in TASKS:
            y = a[f"true_{t}"].to_numpy()
            if len(set(y)) < 2:
                continue
            for p, figure in ANSWERS.items():
                x, z = a[f"{p}_{t}"].to_numpy(), b[f"{p}_{t}"].to_numpy()
                rows.append(_row(name, t, figure, weighted_prf(y, x)[2],
                                 weighted_prf(y, z)[2],
                                 day_bootstrap(y, x, z, days, n_replicates, seed), len(y)))
            for p, figure in RANKS.items():
                known = (a[f"{p}_{t}"] >= 0).to_numpy() & (b[f"{p}_{t}"] >= 0).to_numpy()
                rows.append(_share(name, t, figure, a[f"{p}_{t}"], b[f"{p}_{t}"], known,
                                   days, n_replicates, seed))
            if t != "type":
                continue
            for group, lo, hi in SUPPORT_BINS:
                s = a["support"].to_numpy()
                m = (s >= lo) & ((s <= hi) if hi is not None else True) \
                    & (a["rank_type"] >= 0).to_numpy() & (b["rank_type"] >= 0).to_numpy()
                rows.append(_share(name, t, f"group ranks 1-3, true type with {group} "
                                   "training events", a["rank_type"], b["rank_type"], m, days,
                                   n_replicates, seed))
    return pd.DataFrame(rows)


def _share(name: str, task: str, figure: str, ranks: pd.Series, base: pd.Series,
           mask: np.ndarray, days: np.ndarray, n_replicates: int, seed: int) -> dict:
    """The share of ``mask``'s events in ranks 1-3 here and in the base, paired."""
    x = ranks.between(1, 3).to_numpy()[mask]
    z = base.between(1, 3).to_numpy()[mask]
    if not mask.any():
        return {"results": name, "task": task, "figure": figure, "events": 0,
                "value": np.nan, "base": np.nan, "difference": np.nan, "lo": np.nan,
                "hi": np.nan}
    return _row(name, task, figure, float(x.mean()), float(z.mean()),
                share_bootstrap(x, z, days[mask], n_replicates, seed), int(mask.sum()))


def paired_markdown(table: pd.DataFrame, against: str) -> str:
    """:func:`paired_runs` as a Markdown table: F1 to three decimals, shares in percent."""
    lines = [f"Against `{against}` (the other run of the same test events): this run, the "
             "other, and the difference with its paired 95 % interval by test day.", "",
             "| results | task | figure | events | this run | other | difference [95 %] |",
             "|---|---|---|---|---|---|---|"]
    for r in table.to_dict("records"):
        share = r["figure"] not in ANSWERS.values()
        if not r["events"]:
            lines.append(f"| {r['results']} | {r['task']} | {r['figure']} | 0 | - | - | - |")
            continue
        fmt = (lambda v: f"{100 * v:.1f} %") if share else (lambda v: f"{v:.3f}")
        sfmt = (lambda v: f"{100 * v:+.1f}") if share else (lambda v: f"{v:+.3f}")
        lines.append(f"| {r['results']} | {r['task']} | {r['figure']} | {r['events']:,} | "
                     f"{fmt(r['value'])} | {fmt(r['base'])} | {sfmt(r['difference'])} "
                     f"[{sfmt(r['lo'])}, {sfmt(r['hi'])}] |")
    return "\n".join(lines) + "\n"


def plot_paired(table: pd.DataFrame, path: str | Path) -> Path:
    """:func:`paired_runs`' differences with their 95 % intervals as a PNG: weighted F1
    on the left, shares in percentage points on the right, one row per results store,
    task and figure, a line at 0 (no change)."""
    table = table.dropna(subset=["value"])
    f1 = table[table["figure"].isin(ANSWERS.values())]
    shares = table[~table["figure"].isin(ANSWERS.values())]
    fig, axes = plt.subplots(1, 2, figsize=(13, 0.3 * max(len(f1), len(shares), 4) + 1.2),
                             constrained_layout=True)
    for ax, part, scale, unit in ((axes[0], f1, 1.0, "weighted F1"),
                                  (axes[1], shares, 100.0, "percentage points")):
        y = np.arange(len(part))[::-1]
        d = scale * part["difference"].to_numpy()
        err = scale * np.abs(part[["lo", "hi"]].to_numpy().T - part["difference"].to_numpy())
        ax.errorbar(d, y, xerr=err, fmt="o", capsize=3)
        ax.axvline(0, color="grey", lw=0.8)
        ax.set_yticks(y, [f"{r}: {t}, {f}" for r, t, f in
                          part[["results", "task", "figure"]].itertuples(index=False)],
                      fontsize=7)
        ax.set_xlabel(f"this run - the other, {unit} (95 % by day)", fontsize=9)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
