"""Training: phi(E) (the baselines of the paper's Table 1, the Transformer and their
mixture chosen on validation), and the combination of each results store (evidence on the
training split, weights on the validation split)."""

from __future__ import annotations

from pathlib import Path

from prefect import flow, get_run_logger, task
from prefect.artifacts import create_markdown_artifact, create_table_artifact
from prefect.cache_policies import NO_CACHE

from cavebank.classify import training
from cavebank.identify import identification as identify
from cavebank.settings import local_folder, train_settings


@task(cache_policy=NO_CACHE)
def train(events: str, archive: str, out: str, device: str, settings: str | None) -> list[dict]:
    return training.train_all(events, archive, out, device=device,
                              cfg=None if settings is None else train_settings(settings))


@flow(name="train")
def train_models(events: str, archive: str, out: str, device: str = "cpu",
                 settings: str | None = None) -> list[dict]:
    """Train Random, RF, XGBoost and the Transformer for ARC, cat17 and type on the
    labelled events (temporal split), choose phi(E) on validation, save them under ``out``
    with Table 1 and the split, and write phi(E)'s classification into the events
    store. ``settings``: a training settings file (default ``catalog/train.yaml``)."""
    logger = get_run_logger()
    out = local_folder(out, "models folder")
    rows = train(events, archive, out, device, settings)
    md = (Path(out) / "table1.md").read_text()
    create_markdown_artifact(key="table1", markdown="# Table 1\n\n" + md,
                             description="weighted precision, recall, F1 on the test split")
    create_table_artifact(key="table1-rows", table=[
        {k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()
         if k in ("model", "task", "precision", "recall", "f1", "unclassified_share")}
        for r in rows])
    logger.info("Table 1 in %s", Path(out) / "table1.md")
    return rows


@flow(name="classify")
def classify_events(events: str, models: str) -> int:
    """Classify every event of ``events`` with the saved phi(E) (new days of the nightly
    schedule) and write classes and probabilities back."""
    n = training.classify(events, local_folder(models, "models folder"))
    get_run_logger().info("classified %d events with %s", n, models)
    return n


@flow(name="fit-combination")
def fit_combination(events: str, models: str, matches: str, bank: str | None = None) -> str:
    """Fit CavePerception's combination on the matches of ``matches`` (training and validation
    events of the saved split; ``bank``: its bank, default the one it recorded) and save
    it beside the classifiers."""
    path = identify.fit(events, local_folder(models, "models folder"),
                        local_folder(matches, "results store"), bank)
    get_run_logger().info("combination of %s fitted: %s", matches, path)
    return str(path)
