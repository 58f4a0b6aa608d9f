"""Inverse modeling over the archive: events of every day, then the evaluation.

Resumable and appending: days whose events are complete are skipped, new archive days
are added.
"""

from __future__ import annotations

import time

from prefect import flow, get_run_logger, task
from prefect.cache_policies import NO_CACHE

from cavebank.compute import dask_client, map_with_progress
from cavebank.inverse import evaluation
from cavebank.inverse import run as inverse
from cavebank.readings import archive
from cavebank.settings import inverse_settings
from flows.artifacts import summary_artifact
from flows.retries import RETRIES


@task(cache_policy=NO_CACHE, **RETRIES)
def plan(archive_url: str, events_url: str, overwrite: bool, settings: str | None
         ) -> inverse.InversePlan:
    return inverse.plan_inverse(archive_url, events_url, overwrite,
                                inverse_settings(settings) if settings else None)


@task(cache_policy=NO_CACHE, **RETRIES)
def detect_days(inverse_plan: inverse.InversePlan, scheduler: str | None) -> int:
    if not inverse_plan.pending:
        return 0
    n_days = len(archive.days(inverse_plan.archive))
    with dask_client(scheduler) as client:
        map_with_progress(client, _one_day, inverse_plan.pending, inverse_plan, desc="inverse days",
                          total=n_days, initial=n_days - len(inverse_plan.pending),
                          unit="day")
    return len(inverse_plan.pending)


def _one_day(day, inverse_plan) -> int:
    inverse.process_day(day, inverse_plan)
    return 1


@task(cache_policy=NO_CACHE, **RETRIES)
def evaluate(archive_url: str, events_url: str) -> dict:
    figures = evaluation.evaluate_store(events_url, archive_url)
    if figures is None:
        get_run_logger().info("%s holds no movement log (real readings): evaluation "
                              "skipped", archive_url)
        return {"evaluated": False}
    return figures


@flow(name="inverse")
def run_inverse(archive: str, events: str, scheduler: str | None = None,
                overwrite: bool = False, settings: str | None = None) -> dict:
    """Detect the events of every archive day into ``events`` and evaluate them against
    the movement log (``overwrite`` replaces a store made with other settings or version;
    ``settings``: the inverse settings file, default ``catalog/inverse.yaml``)."""
    logger = get_run_logger()
    t0 = time.perf_counter()
    inverse_plan = plan(archive, events, overwrite, settings)
    logger.info("%d archive days to process", len(inverse_plan.pending))
    done = detect_days(inverse_plan, scheduler)
    figures = evaluate(archive, events)
    figures["processed_days"] = done
    figures["wall_s"] = round(time.perf_counter() - t0, 1)
    summary_artifact("inverse-evaluation", "Inverse modeling",
                     "inverse modeling against the movement log", figures)
    return figures
