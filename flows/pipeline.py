"""CavePerception end to end (the paper's Algorithm 1) as one flow of subflows: bank,
history, inverse, train, match (the classifier's answer and the probabilistic
reduction), report. Every stage is resumable; the flow only wires them."""

from __future__ import annotations

import time

from prefect import flow, get_run_logger

from cavebank.pipeline import load_pipeline
from flows.bank import build_bank
from flows.history import generate_history
from flows.inverse import run_inverse
from flows.match import run_matching
from flows.report import write_report
from flows.train import train_models

ROWS = {"CavePerception": "matches", "CavePerception (probabilistic H_red)":
        "probabilistic_matches"}


def match_and_report(config: str, scheduler: str | None, overwrite: bool) -> dict:
    """The matching subflows (both reductions) and the report of one pipeline."""
    c = load_pipeline(config)
    for settings, out in ((c.match, c.matches), (c.probabilistic_match, c.probabilistic_matches)):
        run_matching(events=c.events, bank=c.bank, out=out, archive=c.archive,
                     scheduler=scheduler, overwrite=overwrite, settings=settings)
    return write_report(events=c.events, archive=c.archive, models=c.models,
                        matches={row: getattr(c, attr) for row, attr in ROWS.items()},
                        out=c.report)


@flow(name="cave-perception")
def pipeline(config: str = "catalog/pipelines/demo.yaml", scheduler: str | None = None,
             overwrite: bool = False) -> dict:
    """Run every stage of a pipeline configuration (``catalog/pipelines/*.yaml``).

    Parameters
    ----------
    scheduler : str, optional
        Dask scheduler address (else $CAVEBANK_DASK_SCHEDULER, else a LocalCluster).
    overwrite : bool
        Replace stores made with other settings or code.
    """
    logger = get_run_logger()
    t0 = time.perf_counter()
    c = load_pipeline(config)
    build_bank(space=c.space, out=c.bank, scheduler=scheduler, overwrite=overwrite)
    generate_history(world=c.world, archive=c.archive, scheduler=scheduler,
                     overwrite=overwrite)
    run_inverse(archive=c.archive, events=c.events, scheduler=scheduler, overwrite=overwrite)
    train_models(events=c.events, archive=c.archive, out=c.models)
    figures = match_and_report(config, scheduler, overwrite)
    figures["wall_s"] = round(time.perf_counter() - t0, 1)
    logger.info("pipeline %s done in %.0f s; report: %s", c.name, figures["wall_s"],
                figures["report"])
    return figures
