"""The models folder: classifiers saved with their versions and the data they learnt from.

A model folder holds ``model.json`` (kind, task, classes, hyper-parameters, temperature,
the fingerprint of the training events, library versions) and the weights in each
library's own format: a torch ``state_dict`` (``weights.pt``, loaded with
``weights_only=True``), an XGBoost model (``weights.ubj``), a scikit-learn forest
(``weights.joblib``, scikit-learn's documented persistence); the majority baseline needs
none, and a mixture (phi(E)) names its members, saved in the sibling folders. Loading
refuses a model trained on other events, or by other library versions. Beside the models:
``phi.json`` (phi(E)'s mixture per task and the training events' fingerprint) and Table 1
(``table1.csv``, ``table1.md``); read them here, not through training.
"""

from __future__ import annotations

import json
from pathlib import Path

import joblib
import numpy as np
import pandas as pd
import sklearn
import torch

import cavebank
from cavebank.classify import VERSION
from cavebank.classify.estimators import (
    BoostClassifier,
    ForestClassifier,
    MajorityClassifier,
    MixtureClassifier,
    TransformerClassifier,
)
from cavebank.errors import RefusedInput
from cavebank.settings import TASKS, train_settings

#: Table 1's row of each model folder name
ROW_NAMES = {"random": "Random", "rf": "RF", "xgboost": "XGBoost", "transformer": "Transformer",
             "phi": "phi(E)"}
#: phi(E)'s folder name
PHI = "phi"
PHI_FILE = "phi.json"


class ModelMismatch(RefusedInput, RuntimeError):
    """A saved model that does not belong to these events or these libraries."""


def _versions() -> dict:
    import xgboost

    return {"cavebank": cavebank.__version__, "classify": VERSION, "torch": torch.__version__,
            "sklearn": sklearn.__version__, "xgboost": xgboost.__version__,
            "numpy": np.__version__}


def save(model, folder: str | Path, task: str, fingerprint: str) -> Path:
    """Write ``model`` (fitted) to ``folder``."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    kind = type(model).__name__
    meta = {"kind": kind, "task": task, "fingerprint": fingerprint,
            "classes": model.classes_.tolist(), "temperature": model.temperature,
            "params": getattr(model, "params", {}), "seed": getattr(model, "seed", None),
            "versions": _versions()}
    if isinstance(model, MixtureClassifier):
        meta["members"] = model.weights
    elif isinstance(model, MajorityClassifier):
        meta["prior"] = model.prior_.tolist()
    elif isinstance(model, TransformerClassifier):
        meta["n_in"] = model.n_in_
        meta["feature_mean"] = model.feature_mean_.tolist()
        meta["feature_std"] = model.feature_std_.tolist()
        torch.save(model.model_.state_dict(), out / "weights.pt")
    elif isinstance(model, BoostClassifier):
        model.model_.save_model(out / "weights.ubj")
    elif isinstance(model, ForestClassifier):
        joblib.dump(model.model_, out / "weights.joblib")
    (out / "model.json").write_text(json.dumps(meta, indent=2))
    return out


def load(folder: str | Path, fingerprint: str | None):
    """Read a model saved by :func:`save`.

    ``fingerprint`` is that of the events it must have been trained on; None loads it to
    classify other events (new days), checking only the library versions.

    Raises
    ------
    ModelMismatch
        If it was trained on other events (``fingerprint``) or saved by other versions.
    """
    folder = Path(folder)
    meta = json.loads((folder / "model.json").read_text())
    if fingerprint is not None and meta["fingerprint"] != fingerprint:
        raise ModelMismatch(f"{folder}: trained on other events (fingerprint "
                            f"{meta['fingerprint'][:12]}, expected {fingerprint[:12]})")
    if meta["versions"] != _versions():
        raise ModelMismatch(f"{folder}: saved with {meta['versions']}, running {_versions()}")
    kind = meta["kind"]
    if kind == "MixtureClassifier":
        members = {n: load(folder.parent / n, fingerprint) for n in meta["members"]}
        model = MixtureClassifier(members, meta["members"])
    elif kind == "MajorityClassifier":
        model = MajorityClassifier()
        model.prior_ = np.array(meta["prior"])
    elif kind == "TransformerClassifier":
        p = dict(meta["params"])
        model = TransformerClassifier(**p, seed=meta["seed"])
        model.classes_ = np.array(meta["classes"])
        model.n_in_ = meta["n_in"]
        model.feature_mean_ = np.array(meta["feature_mean"])
        model.feature_std_ = np.array(meta["feature_std"])
        model.model_ = model._model(model.n_in_, len(model.feature_mean_))
        model.model_.load_state_dict(torch.load(folder / "weights.pt", weights_only=True))
        model.model_.eval()
    elif kind == "BoostClassifier":
        from xgboost import XGBClassifier

        model = BoostClassifier(**meta["params"], seed=meta["seed"])
        model.model_ = XGBClassifier()
        model.model_.load_model(folder / "weights.ubj")
    elif kind == "ForestClassifier":
        model = ForestClassifier(**meta["params"], seed=meta["seed"])
        model.model_ = joblib.load(folder / "weights.joblib")
    else:
        raise ModelMismatch(f"{folder}: unknown model kind {kind!r}")
    model.classes_ = np.array(meta["classes"])
    model.temperature = meta["temperature"]
    return model


def table1(rows: list[dict]) -> pd.DataFrame:
    """Rows model (the classifiers of :data:`ROW_NAMES` first, then the others in the
    order given), columns task x (precision, recall, f1)."""
    df = pd.DataFrame(rows)
    wide = df.pivot(index="model", columns="task", values=["precision", "recall", "f1"])
    wide = wide.swaplevel(axis=1)
    wide = wide[[(t, m) for t in TASKS for m in ("precision", "recall", "f1")
                 if (t, m) in wide.columns]]
    order = [n for n in ROW_NAMES.values() if n in wide.index] + \
        [n for n in dict.fromkeys(df["model"]) if n not in ROW_NAMES.values()]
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


def write_phi(models_dir: str | Path, fingerprint: str, tasks: dict[str, dict],
              confidence_threshold: float) -> Path:
    """Write :data:`PHI_FILE`: the training events' ``fingerprint``, the
    ``confidence_threshold`` the models were trained with (their answers below it are
    ``unclassified``, on every later day too) and, per task, phi(E)'s ``weights``,
    ``name`` and ``validation_f1``."""
    path = Path(models_dir) / PHI_FILE
    path.write_text(json.dumps({"fingerprint": fingerprint,
                                "confidence_threshold": confidence_threshold,
                                "tasks": tasks}, indent=1))
    return path


def confidence_threshold(models_dir: str | Path) -> float:
    """The confidence threshold the saved models were trained with. A folder written before
    it was saved (no ``confidence_threshold`` in :data:`PHI_FILE`) was trained with
    ``catalog/train.yaml``'s, the only one training read then."""
    saved = read_phi(models_dir).get("confidence_threshold")
    return train_settings().confidence_threshold if saved is None else float(saved)


def read_phi(models_dir: str | Path) -> dict:
    """:data:`PHI_FILE` as :func:`write_phi` wrote it."""
    return json.loads((Path(models_dir) / PHI_FILE).read_text())


def classes(models_dir: str | Path, name: str = PHI) -> dict[str, list[str]]:
    """The classes of the saved model ``name`` of every task."""
    return {t: json.loads((Path(models_dir) / t / name / "model.json").read_text())["classes"]
            for t in TASKS}
