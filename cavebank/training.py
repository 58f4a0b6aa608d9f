"""Training phi(E): budgeted searches, fits, Table 1 rows, saved models, predictions
written back to the events store."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from cavebank import eventstore, models
from cavebank.classify import MODELS
from cavebank.dataset import TASKS, EventInputs, LabelledEvents, load_labelled, read_inputs
from cavebank.metrics import weighted_prf
from cavebank.objects import CATALOG

log = logging.getLogger(__name__)
ROW_NAMES = {"random": "Random", "rf": "RF", "xgboost": "XGBoost", "transformer": "Transformer"}


def load_config(path: str | Path = CATALOG / "train.yaml") -> dict:
    """``catalog/train.yaml``."""
    return yaml.safe_load(Path(path).read_text())


def _make(name: str, params: dict, seed: int, device: str):
    extra = {"device": device} if name == "transformer" else {}
    return MODELS[name](**params, **({"seed": seed} if name != "random" else {}), **extra)


def search(name: str, data: LabelledEvents, task: str, train: np.ndarray, val: np.ndarray,
           cfg: dict, device: str = "cpu") -> tuple[dict, list[dict]]:
    """The candidate of ``cfg['search'][name]`` with the best weighted F1 on validation.

    Each candidate fits on at most ``search_max_train`` training events (the earliest
    ones are not favoured: an even, seeded sample).
    """
    y = data.labels[task].to_numpy()
    rng = np.random.default_rng(cfg["seed"])
    sub = train if len(train) <= cfg["search_max_train"] else \
        np.sort(rng.choice(train, cfg["search_max_train"], replace=False))
    trials = []
    for params in cfg["search"][name]:
        m = _make(name, params, cfg["seed"], device).fit(data.inputs.subset(sub), y[sub])
        f1 = weighted_prf(y[val], m.predict(data.inputs.subset(val)))[2]
        trials.append({"params": params, "val_f1": f1})
    best = max(trials, key=lambda t: t["val_f1"])
    return best["params"], trials


def train_task(name: str, data: LabelledEvents, task: str, split, cfg: dict, out: Path,
               device: str = "cpu") -> dict:
    """Search, fit on the training split, calibrate on validation, score the test split,
    save. Returns the Table 1 row."""
    train, val, test = split
    y = data.labels[task].to_numpy()
    t0 = time.perf_counter()
    params, trials = search(name, data, task, train, val, cfg, device)
    m = _make(name, params, cfg["seed"], device).fit(data.inputs.subset(train), y[train])
    m.calibrate(data.inputs.subset(val), y[val])
    pred = m.predict(data.inputs.subset(test))
    p, r, f = weighted_prf(y[test], pred)
    unclassified = float(np.mean(
        m.predict_or_unclassified(data.inputs.subset(test), cfg["confidence_threshold"])
        == "unclassified"))
    models.save(m, out / task / name, task, data.fingerprint)
    return {"model": ROW_NAMES[name], "task": task, "precision": p, "recall": r, "f1": f,
            "unclassified_share": unclassified, "n_train": len(train), "n_test": len(test),
            "params": params, "search": trials, "seconds": time.perf_counter() - t0}


def table1(rows: list[dict]) -> pd.DataFrame:
    """Rows model, columns task x (precision, recall, f1)."""
    df = pd.DataFrame(rows)
    wide = df.pivot(index="model", columns="task", values=["precision", "recall", "f1"])
    wide = wide.swaplevel(axis=1)
    wide = wide[[(t, m) for t in TASKS for m in ("precision", "recall", "f1")
                 if (t, m) in wide.columns]]
    order = [n for n in ROW_NAMES.values() if n in wide.index] + \
        [n for n in wide.index if n not in ROW_NAMES.values()]
    return wide.reindex(order)


def write_table(table: pd.DataFrame, out: Path) -> tuple[Path, Path]:
    """Table 1 as CSV and Markdown."""
    flat = table.copy()
    flat.columns = [f"{t} {m}" for t, m in flat.columns]
    csv = out / "table1.csv"
    flat.to_csv(csv, float_format="%.3f")
    md = out / "table1.md"
    header = "| model | " + " | ".join(flat.columns) + " |"
    lines = [header, "|" + "---|" * (len(flat.columns) + 1)]
    lines += [f"| {i} | " + " | ".join(f"{v:.3f}" for v in row) + " |"
              for i, row in flat.iterrows()]
    md.write_text("\n".join(lines) + "\n")
    return csv, md


def classify(events_url: str, models_dir: str | Path, name: str = "transformer",
             threshold: float | None = None, fingerprint: str | None = None,
             read: tuple[pd.DataFrame, EventInputs] | None = None) -> int:
    """Predictions of the saved ``name`` models for every event of a store, written into
    it: class (``unclassified`` below ``threshold``), confidence and the calibrated
    probabilities of every class (see :func:`cavebank.eventstore.write_classification`).

    ``fingerprint`` (the training events') is checked when given; None classifies any
    events (new days). ``read`` is what :func:`read_inputs` returned, when at hand.
    Returns the number of events.
    """
    threshold = load_config()["confidence_threshold"] if threshold is None else threshold
    events, inputs = read or read_inputs(events_url)
    results = {}
    for task in TASKS:
        m = models.load(Path(models_dir) / task / name, fingerprint)
        proba = m.predict_proba(inputs)
        cls = m.classes_[np.argmax(proba, axis=1)].astype(object)
        conf = proba.max(axis=1)
        cls[conf < threshold] = "unclassified"
        results[task] = (cls.astype(str), conf.astype(np.float32),
                         (m.classes_.astype(str), proba.astype(np.float32)))
    eventstore.write_classification(events_url, events["day"].to_numpy(), results, name)
    return len(events)


def train_all(events_url: str, archive_url: str, out: str | Path, names=tuple(MODELS),
              tasks=TASKS, cfg: dict | None = None, device: str = "cpu") -> list[dict]:
    """Train every model for every task; write Table 1, the models and the predictions of
    the Transformer (or the last model) back to the events store."""
    cfg = cfg or load_config()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    events, inputs = read_inputs(events_url)          # the store is read once
    data = load_labelled(events_url, archive_url, cfg["min_type_count"], (events, inputs))
    split = data.split(cfg["split"]["train_share"], cfg["split"]["val_share"])
    rows = []
    for task in tasks:
        for name in names:
            row = train_task(name, data, task, split, cfg, out, device)
            log.info("%s %s: F1 %.3f in %.0f s", row["model"], task, row["f1"], row["seconds"])
            rows.append(row)
    write_table(table1(rows), out)
    (out / "rows.json").write_text(pd.DataFrame(rows).to_json(orient="records", indent=2))
    classify(events_url, out, names[-1], cfg["confidence_threshold"], data.fingerprint,
             (events, inputs))
    return rows
