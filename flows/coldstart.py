"""The cold start's learning curve (:mod:`cavebank.report.coldstart`) as one flow.

The bank's answers come once; then, per point of history, the classifiers trained on those
days and the point scored; then the table, its Markdown and the PNG. Resumable: a point's
training resumes model by model (its saved keys), and a point whose row was written for
the same models and matches is not scored again. The flow only wires.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
from prefect import flow, get_run_logger, task
from prefect.cache_policies import NO_CACHE

from cavebank.classify import training
from cavebank.classify.dataset import read_inputs, read_labels
from cavebank.classify.models import read_phi
from cavebank.identify import VERSION as IDENTIFY_VERSION
from cavebank.match import matching
from cavebank.report import coldstart
from cavebank.settings import coldstart_settings, pipeline_settings, train_settings

ROW_FILE = "row.json"


@task(cache_policy=NO_CACHE)
def train_point(events: str, archive: str, out: str, days: int, settings: str) -> str:
    training.train_all(events, archive, out, history_days=days, into_events=False,
                       cfg=train_settings(settings))
    return read_phi(out)["fingerprint"]


@task(cache_policy=NO_CACHE)
def score_point(bank_: coldstart.BankAnswers, inputs, test: np.ndarray, labels, days: int,
                models: str | None) -> dict:
    answers = coldstart.point_answers(bank_, test, inputs,
                                      None if models is None else Path(models))
    fit = read_labels(models)["split"].value_counts() if models is not None else {}
    return coldstart.score_point(days, labels["true_type"].to_numpy()[test],
                                 labels["day"].to_numpy()[test], answers,
                                 int(fit.get("train", 0)), int(fit.get("validation", 0)))


@flow(name="cold-start")
def cold_start(config: str = "catalog/coldstart.yaml") -> dict:
    """The learning curve of ``config`` (``catalog/coldstart.yaml``): ``coldstart.csv``,
    ``coldstart.md`` and ``coldstart.png`` in its data folder."""
    logger = get_run_logger()
    t0 = time.perf_counter()
    s = coldstart_settings(config)
    p = pipeline_settings(s.pipeline)
    labels = read_labels(p.models)          # the pipeline's split: its test days
    bank_ = coldstart.bank_answers(s.matches, list(labels["event_id"]))
    events, everything = read_inputs(p.events)
    row_of = {e: i for i, e in enumerate(events["event_id"])}
    inputs = everything.subset(np.array([row_of[e] for e in labels["event_id"]], np.int64))
    test = np.flatnonzero((labels["split"] == "test").to_numpy())
    matches_fp = matching.read_meta(s.matches)["fingerprint"]
    rows = []
    for i, days in enumerate(s.days, start=1):
        folder = Path(s.data) / f"{days}d"
        folder.mkdir(parents=True, exist_ok=True)
        models = None if days == 0 else str(folder / "models")
        phi_fp = None if models is None else train_point(p.events, p.archive, models, days,
                                                            p.train)
        # a row is redone when its models, its matches or the combination's code change
        key = {"days": days, "models": phi_fp, "matches": matches_fp,
               "identify": IDENTIFY_VERSION}
        saved = folder / ROW_FILE
        done = json.loads(saved.read_text()) if saved.exists() else None
        if done is not None and done["key"] == key:
            row = done["row"]
        else:
            row = score_point(bank_, inputs, test, labels, days, models)
            saved.write_text(json.dumps({"key": key, "row": row}, indent=1))
        rows.append(row)
        elapsed = time.perf_counter() - t0
        logger.info("point %d/%d (%d days): CavePerception %.3f, phi(E) %.3f, matching "
                    "alone %.3f; %.0f s so far", i, len(s.days), days,
                    row["CavePerception f1"], row["phi(E) f1"], row["matching alone f1"],
                    elapsed)
    table = pd.DataFrame(rows)
    out = Path(s.data)
    table.to_csv(out / "coldstart.csv", index=False, float_format="%.4f")
    (out / "coldstart.md").write_text(coldstart.markdown(table, coldstart.caveats(s.matches)))
    png = coldstart.plot(table, out / "coldstart.png")
    wall = round(time.perf_counter() - t0, 1)
    logger.info("cold start: %d points in %.0f s; %s", len(rows), wall, out / "coldstart.md")
    return {"csv": str(out / "coldstart.csv"), "md": str(out / "coldstart.md"),
            "png": str(png), "catch_up": coldstart.catch_up(table), "wall_s": wall}
