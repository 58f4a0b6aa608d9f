"""Training phi(E): budgeted searches, fits, Table 1 rows, saved models, predictions
written back to the events store.

phi(E), the inverse classifier behind H_red and the fusion, is chosen, not assumed: per
task the mixture of the learned models' calibrated probabilities (RF, XGBoost,
Transformer; a single model when one weight is 1) of best weighted F1 on the validation
split (:func:`cavebank.classify.estimators.choose_mixture`), saved as the model ``phi`` and written
into the events store. The split and the labels are saved with the models
(:func:`cavebank.classify.dataset.save_labels`) and read by every later stage.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import numpy as np
import pandas as pd

from cavebank.classify import VERSION, models
from cavebank.classify.dataset import (
    EventInputs,
    LabelledEvents,
    load_labelled,
    read_inputs,
    save_labels,
)
from cavebank.classify.estimators import MODELS, MixtureClassifier, choose_mixture
from cavebank.classify.metrics import weighted_prf
from cavebank.inverse import eventstore
from cavebank.settings import TASKS, TrainSettings, train_settings
from cavebank.versioning import fingerprint

log = logging.getLogger(__name__)
#: beside each saved model: its Table 1 row and the key it was trained under
ROW_FILE = "row.json"
#: the models phi(E) may mix (the majority baseline carries no evidence)
PHI_MEMBERS = ("rf", "xgboost", "transformer")


def _make(name: str, params: dict, seed: int, device: str):
    extra = {"device": device} if name == "transformer" else {}
    return MODELS[name](**params, **({"seed": seed} if name != "random" else {}), **extra)


def search(name: str, data: LabelledEvents, task: str, train: np.ndarray, val: np.ndarray,
           cfg: TrainSettings, device: str = "cpu") -> tuple[dict, list[dict]]:
    """The candidate of ``cfg.search[name]`` with the best weighted F1 on validation.

    Each candidate fits on at most ``search_max_train`` training events (the earliest
    ones are not favoured: an even, seeded sample). A single candidate is not searched
    (no trials): its validation F1 is that of the final fit.
    """
    if len(cfg.search[name]) == 1:
        return cfg.search[name][0], []
    y = data.labels[task].to_numpy()
    rng = np.random.default_rng(cfg.seed)
    sub = train if len(train) <= cfg.search_max_train else \
        np.sort(rng.choice(train, cfg.search_max_train, replace=False))
    trials = []
    for params in cfg.search[name]:
        m = _make(name, params, cfg.seed, device).fit(data.inputs.subset(sub), y[sub])
        f1 = weighted_prf(y[val], m.predict(data.inputs.subset(val)))[2]
        trials.append({"params": params, "val_f1": f1})
    best = max(trials, key=lambda t: t["val_f1"])
    return best["params"], trials


def task_key(name: str, task: str, cfg: TrainSettings, data: LabelledEvents) -> str:
    """What one saved model of one task means: the classify stage's version, the model,
    the task, the training settings and the training events' fingerprint."""
    return fingerprint("train", VERSION, {"model": name, "task": task,
                                          "settings": cfg.model_dump(mode="json")},
                       {"events": data.fingerprint})


def saved_task(folder: Path, key: str, fingerprint_: str) -> tuple[dict, object] | None:
    """The Table 1 row and the model saved in ``folder`` under ``key`` (a resumed
    training), or None when it is missing, of other settings or unreadable."""
    try:
        saved = json.loads((folder / ROW_FILE).read_text())
        if saved["key"] != key:
            return None
        return saved["row"], models.load(folder, fingerprint_)
    except (OSError, ValueError, KeyError, models.ModelMismatch):
        return None


def train_task(name: str, data: LabelledEvents, task: str, split, cfg: TrainSettings, out: Path,
               device: str = "cpu") -> tuple[dict, object]:
    """Search, fit on the training split, calibrate on validation, score the test split,
    save. Returns the Table 1 row and the fitted model; a model saved under the same
    :func:`task_key` (an interrupted training) is read back instead of fitted again."""
    folder = out / task / name
    key = task_key(name, task, cfg, data)
    if (done := saved_task(folder, key, data.fingerprint)) is not None:
        return done
    train, val, test = split
    y = data.labels[task].to_numpy()
    t0 = time.perf_counter()
    params, trials = search(name, data, task, train, val, cfg, device)
    m = _make(name, params, cfg.seed, device).fit(data.inputs.subset(train), y[train])
    if not trials:
        trials = [{"params": params,
                   "val_f1": weighted_prf(y[val], m.predict(data.inputs.subset(val)))[2]}]
    m.calibrate(data.inputs.subset(val), y[val])
    pred = m.predict(data.inputs.subset(test))
    unclassified = float(np.mean(
        m.predict_or_unclassified(data.inputs.subset(test), cfg.confidence_threshold)
        == "unclassified"))
    models.save(m, folder, task, data.fingerprint)
    row = _row(name, task, y[test], pred, unclassified, len(train), params, trials, t0)
    (folder / ROW_FILE).write_text(json.dumps({"key": key, "row": row}, indent=1))
    return row, m


def _row(name: str, task: str, y: np.ndarray, pred: np.ndarray, unclassified: float,
         n_train: int, params: dict, trials: list[dict], t0: float) -> dict:
    p, r, f = weighted_prf(y, pred)
    return {"model": models.ROW_NAMES[name], "task": task, "precision": p, "recall": r, "f1": f,
            "unclassified_share": unclassified, "n_train": n_train, "n_test": len(y),
            "params": params, "search": trials, "seconds": time.perf_counter() - t0}


def train_phi(fitted: dict, data: LabelledEvents, task: str, split, cfg: TrainSettings, out: Path
              ) -> tuple[dict, MixtureClassifier]:
    """phi(E) of one task: the mixture of ``fitted`` (name -> model) of best validation
    F1, calibrated on validation, scored on the test split, saved as ``phi``."""
    _, val, test = split
    t0 = time.perf_counter()
    y = data.labels[task].to_numpy()
    x_val = data.inputs.subset(val)
    first = next(iter(fitted.values()))
    weights, trials = choose_mixture({n: m.predict_proba(x_val) for n, m in fitted.items()},
                                     first.classes_, y[val], cfg.phi_grid_step)
    phi = MixtureClassifier(fitted, weights)
    phi.calibrate(x_val, y[val])
    x_test = data.inputs.subset(test)
    unclassified = float(np.mean(phi.predict_or_unclassified(
        x_test, cfg.confidence_threshold) == "unclassified"))
    models.save(phi, out / task / models.PHI, task, data.fingerprint)
    best = max(trials, key=lambda t: (t["f1"], -t["nll"]))
    return _row(models.PHI, task, y[test], phi.predict(x_test), unclassified, len(split[0]),
                {"weights": phi.weights, "validation_f1": best["f1"]}, [], t0), phi


def phi_name(weights: dict[str, float]) -> str:
    """How a row names phi(E): ``XGBoost`` or ``0.6 XGBoost + 0.4 RF``."""
    parts = sorted(weights.items(), key=lambda kv: -kv[1])
    if len(parts) == 1:
        return models.ROW_NAMES[parts[0][0]]
    return " + ".join(f"{w:g} {models.ROW_NAMES[n]}" for n, w in parts)


def predict(models_dir: str | Path, inputs: EventInputs, name: str = models.PHI,
            fingerprint: str | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The saved ``name`` models' calibrated probabilities of every event of ``inputs``:
    task -> (classes, (n, n_classes) probabilities). ``fingerprint`` (the training
    events') is checked when given."""
    out = {}
    for task in TASKS:
        m = models.load(Path(models_dir) / task / name, fingerprint)
        out[task] = (m.classes_.astype(str), m.predict_proba(inputs))
    return out


def classify(events_url: str, models_dir: str | Path, name: str = models.PHI,
             threshold: float | None = None, fingerprint: str | None = None,
             read: tuple[pd.DataFrame, EventInputs] | None = None) -> int:
    """Predictions of the saved ``name`` models for every event of a store, written into
    it: class (``unclassified`` below ``threshold``, by default the one the models were
    trained with: :func:`cavebank.classify.models.confidence_threshold`), confidence and
    the calibrated probabilities of every class (see
    :func:`cavebank.inverse.eventstore.write_classification`).

    ``fingerprint`` (the training events') is checked when given; None classifies any
    events (new days). ``read`` is what :func:`read_inputs` returned, when at hand.
    Returns the number of events.
    """
    threshold = models.confidence_threshold(models_dir) if threshold is None else threshold
    events, inputs = read or read_inputs(events_url)
    results = {task: answers(classes, proba, threshold) for task, (classes, proba)
               in predict(models_dir, inputs, name, fingerprint).items()}
    eventstore.write_classification(events_url, events["day"].to_numpy(), results, name)
    return len(events)


def answers(classes: np.ndarray, proba: np.ndarray, threshold: float
            ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """phi(E)'s answers of one task as the events store keeps them: the most probable
    class (``unclassified`` where its probability is below ``threshold``), that
    probability and every class's (float32, as stored)."""
    cls = classes[np.argmax(proba, axis=1)].astype(object)
    conf = proba.max(axis=1)
    cls[conf < threshold] = "unclassified"
    return cls.astype(str), conf.astype(np.float32), (classes, proba.astype(np.float32))


def train_all(events_url: str, archive_url: str, out: str | Path, names=tuple(MODELS),
              tasks=TASKS, cfg: TrainSettings | None = None, device: str = "cpu",
              history_days: int | None = None, into_events: bool = True) -> list[dict]:
    """Train every model for every task and phi(E) (:func:`train_phi`); write Table 1, the
    models, the labelled split (``labels.parquet``), ``phi.json`` and, ``into_events``,
    phi(E)'s predictions into the events store. ``history_days``: train and validate
    on the labelled days of that many days before the test days only
    (:func:`cavebank.classify.dataset.history`: a learning curve's point)."""
    cfg = cfg or train_settings()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    events, inputs = read_inputs(events_url)          # the store is read once
    data = load_labelled(events_url, archive_url, cfg.min_type_count, (events, inputs),
                         cfg.split.train_share, cfg.split.val_share, cfg.held_out_types,
                         history_days)
    save_labels(data.labels, out)
    split = data.split()
    rows, phi = [], {}
    for task in tasks:
        fitted = {}
        for name in names:
            row, m = train_task(name, data, task, split, cfg, out, device)
            log.info("%s %s: F1 %.3f in %.0f s", row["model"], task, row["f1"], row["seconds"])
            rows.append(row)
            if name in PHI_MEMBERS:
                fitted[name] = m
        row, m = train_phi(fitted, data, task, split, cfg, out)
        log.info("phi(E) %s = %s: validation F1 %.3f, test F1 %.3f", task,
                 phi_name(m.weights), row["params"]["validation_f1"], row["f1"])
        rows.append(row)
        phi[task] = {"weights": m.weights, "name": phi_name(m.weights),
                     "validation_f1": row["params"]["validation_f1"]}
    models.write_table(models.table1(rows), out)
    (out / "rows.json").write_text(pd.DataFrame(rows).to_json(orient="records", indent=2))
    models.write_phi(out, data.fingerprint, phi, cfg.confidence_threshold)
    if into_events:
        classify(events_url, out, models.PHI, cfg.confidence_threshold, data.fingerprint,
                 (events, inputs))
    return rows
