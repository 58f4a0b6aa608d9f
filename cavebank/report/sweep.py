"""Robustness curves: the whole pipeline over a grid of the world's difficulty knobs.

A sweep (``catalog/sweeps/NAME.yaml``, :class:`cavebank.settings.SweepSettings`) names a
base world, a short span and seed of its own, and knobs. Each knob value is a set of
overrides of the world's sections. Each point of the grid gets its own folder, holding
a world file (the base world with the point's overrides), a pipeline file (the shared
bank) and that pipeline's stores. The sweep's table and curves are read from the
points' reports (``report/figures.json``):

- CavePerception's weighted F1 and the best single classifier's, per task;
- the share of true classes in group ranks 1-3, both with the classifier's H_red
  (CavePerception) and with H_red from the motion only (the matching's own);
- the majority share (the Random row's weighted recall).
"""

from __future__ import annotations

import itertools
import json
import re
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402
import yaml  # noqa: E402

from cavebank.settings import TASKS, SweepSettings, merge  # noqa: E402

#: the classifiers a CavePerception row is set beside (phi(E) mixes them)
CLASSIFIERS = ("RF", "XGBoost", "Transformer")
CAVEPERCEPTION = "CavePerception"
MOTION_ONLY = "CavePerception (motion-only H_red)"
COLUMNS = ["point", "knob", "value", "task", "caveperception_f1", "best_classifier",
           "best_classifier_f1", "phi_f1", "top3_caveperception", "top3_motion_only",
           "majority_share", "n_test"]


@dataclass(frozen=True)
class Point:
    """One point of a sweep.

    Attributes
    ----------
    name : str
        ``base``, or ``knob=value[,knob=value...]`` for the values off the base.
    values : dict
        Knob -> value, every knob (the base's value where the point leaves it).
    """

    name: str
    values: dict[str, str]

    @property
    def folder(self) -> str:
        """The point's folder name (its name with file-safe characters)."""
        return re.sub(r"[^A-Za-z0-9._=,-]", "_", self.name)


def points(s: SweepSettings) -> list[Point]:
    """The points of a sweep, the base first.

    ``one-at-a-time``: the base (every knob at its default), then each other value of
    each knob with the rest at their defaults. ``full``: every combination.
    """
    base = {k: knob.default for k, knob in s.knobs.items()}
    if s.grid == "full":
        combos = [dict(zip(s.knobs, vs, strict=True))
                  for vs in itertools.product(*(list(k.values) for k in s.knobs.values()))]
    else:
        combos = [base] + [{**base, k: v} for k, knob in s.knobs.items()
                           for v in knob.values if v != knob.default]
    combos.sort(key=lambda c: c != base)
    return [Point(_name(c, base), c) for c in combos]


def _name(values: dict[str, str], base: dict[str, str]) -> str:
    off = [f"{k}={v}" for k, v in values.items() if v != base[k]]
    return ",".join(off) or "base"


def write_point(s: SweepSettings, point: Point, sweep_path: str) -> Path:
    """Write a point's world and pipeline files into its folder and return the pipeline
    file. The files only change when the sweep's settings do."""
    folder = Path(s.data) / point.folder
    folder.mkdir(parents=True, exist_ok=True)
    over: dict = {}
    for k, v in point.values.items():
        over = merge(over, s.knobs[k].values[v])
    world = {"base": s.world, "name": f"{s.name}-{point.folder}",
             "start_date": s.start_date.isoformat(), "days": s.days, "seed": s.seed, **over}
    pipe = {"name": f"{s.name}-{point.folder}", "space": s.space, "world": str(
        folder / "world.yaml"), "data": str(folder), "match": s.match, "bank": s.bank,
            "motion_match": s.motion_match, "train": s.train}
    head = f"# point {point.name} of the sweep {sweep_path} (written by cavebank sweep)\n"
    for name, doc in (("world.yaml", world), ("pipeline.yaml", pipe)):
        text = head + yaml.safe_dump(doc, sort_keys=False)
        path = folder / name
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
    return folder / "pipeline.yaml"


def point_rows(s: SweepSettings, point: Point, table1: pd.DataFrame, figures: dict
               ) -> list[dict]:
    """The sweep's rows (one per task) of one point's report: its Table 1 (``table1.csv``)
    and figures (``figures.json``)."""
    t1 = table1.set_index("model")

    def cell(model: str, col: str) -> float | None:
        v = t1[col].get(model) if col in t1 else None
        return None if v is None or v != v else float(v)

    off = [k for k, v in point.values.items() if v != s.knobs[k].default]
    stores = figures["stores"]
    rows = []
    for task in TASKS:
        f1 = {m: cell(m, f"{task} f1") for m in CLASSIFIERS}
        f1 = {m: v for m, v in f1.items() if v is not None}
        best = max(f1, key=f1.get) if f1 else None
        rows.append({
            "point": point.name, "knob": ",".join(off) or "base",
            "value": ",".join(point.values[k] for k in off) or "base", "task": task,
            "caveperception_f1": cell(CAVEPERCEPTION, f"{task} f1"),
            "best_classifier": best, "best_classifier_f1": f1.get(best),
            "phi_f1": cell("phi(E)", f"{task} f1"),
            "top3_caveperception": stores.get(CAVEPERCEPTION, {}).get(f"top3_{task}"),
            "top3_motion_only": stores.get(MOTION_ONLY, {}).get(f"top3_{task}"),
            "majority_share": cell("Random", f"{task} recall"),
            "n_test": figures["n_test"]})
    return rows


def collect(s: SweepSettings, pts: list[Point]) -> pd.DataFrame:
    """The sweep's table: a row per (point, task) of every point with a report."""
    rows = []
    for p in pts:
        report = Path(s.data) / p.folder / "report"
        if (report / "figures.json").exists():
            rows += point_rows(s, p, pd.read_csv(report / "table1.csv"),
                               json.loads((report / "figures.json").read_text()))
    return pd.DataFrame(rows, columns=COLUMNS)


def plot_knob(table: pd.DataFrame, s: SweepSettings, knob: str, out: Path) -> Path:
    """One knob's curves: per task, CavePerception's F1 against the best classifier's and
    phi(E)'s (top; the gap to phi(E) is what the bank adds) and both group-rank shares
    (bottom), over the knob's values (the base's value
    from the base point)."""
    order = list(s.knobs[knob].values)
    default = s.knobs[knob].default
    sel = table[(table["knob"] == knob) | (table["point"] == "base")].copy()
    sel["x"] = sel.apply(lambda r: default if r["point"] == "base" else r["value"], axis=1)
    sel = sel[sel["x"].isin(order)]
    fig, axes = plt.subplots(2, len(TASKS), figsize=(4 * len(TASKS), 6.5), squeeze=False)
    for j, task in enumerate(TASKS):
        t = sel[sel["task"] == task].set_index("x").reindex(order)
        x = range(len(order))
        top, bottom = axes[0][j], axes[1][j]
        top.plot(x, t["caveperception_f1"], "o-", label="CavePerception")
        top.plot(x, t["best_classifier_f1"], "s--", label="best classifier")
        top.plot(x, t["phi_f1"], "d-.", label="phi(E) alone")
        top.plot(x, t["majority_share"], ":", color="grey", label="majority share")
        bottom.plot(x, t["top3_caveperception"], "o-", label="classifier's H_red")
        bottom.plot(x, t["top3_motion_only"], "^--", label="motion-only H_red")
        top.set_title(f"{task}: weighted F1")
        bottom.set_title(f"{task}: true class in group ranks 1-3")
        for ax in (top, bottom):
            ax.set_xticks(list(x), [f"{v}*" if v == default else v for v in order])
            ax.set_ylim(0, 1)
            ax.grid(alpha=0.3)
            ax.set_xlabel(f"{knob} (* the base)")
        if j == 0:
            top.legend(fontsize=8)
            bottom.legend(fontsize=8)
    fig.suptitle(f"sweep {s.name}: {knob}")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
