"""Generate the historical world into the archive, one Dask task per day.

Resumable and append-only: days whose ``world`` batch is complete are skipped, so a run
killed at any point and started again ends with the same archive as an uninterrupted
one, and raising ``days`` in the world file appends the new days.
"""

from __future__ import annotations

import datetime as dt
import time

from prefect import flow, get_run_logger, task
from prefect.artifacts import create_markdown_artifact
from prefect.cache_policies import NO_CACHE

from cavebank.compute import dask_client, map_with_progress
from cavebank.world import history
from flows.retries import RETRIES


@task(cache_policy=NO_CACHE, **RETRIES)
def plan(world_file: str, archive: str, overwrite: bool,
         through: dt.date | None) -> history.HistoryPlan:
    return history.plan_history(world_file, archive, overwrite, through)


@task(cache_policy=NO_CACHE, **RETRIES)
def generate_days(history_plan: history.HistoryPlan, scheduler: str | None) -> int:
    if not history_plan.pending:
        return 0
    with dask_client(scheduler) as client:
        return map_with_progress(client, history.generate_and_write_day, history_plan.pending,
                                 history_plan, desc="world days", total=history_plan.world.days,
                                 initial=history_plan.world.days - len(history_plan.pending),
                                 unit="day")


@flow(name="generate-history")
def generate_history(world: str, archive: str, scheduler: str | None = None,
                     overwrite: bool = False, through: dt.date | None = None) -> dict:
    """Fill ``archive`` with the readings and movement log of the world in ``world``.

    Parameters
    ----------
    world : str
        World YAML (``catalog/worlds/*.yaml``).
    archive : str
        Archive folder or fsspec URL.
    scheduler : str, optional
        Dask scheduler address (else $CAVEBANK_DASK_SCHEDULER, else a LocalCluster).
    overwrite : bool
        Replace an archive made by another world configuration or version.
    through : date, optional
        Extend the world to this day (appending days).
    """
    logger = get_run_logger()
    t0 = time.perf_counter()
    history_plan = plan(world, archive, overwrite, through)
    logger.info("%s: %d days from %s, %d to generate", history_plan.world.name,
                history_plan.world.days, history_plan.world.start_date,
                len(history_plan.pending))
    made = generate_days(history_plan, scheduler)
    summary = {"archive": archive, "world": history_plan.world.name,
               "days": history_plan.world.days, "generated": made,
               "wall_s": round(time.perf_counter() - t0, 1)}
    create_markdown_artifact(
        key="history", description=f"world {history_plan.world.name}",
        markdown="\n".join(["# Historical world", "", "| | |", "|---|---|"]
                           + [f"| {k} | {v} |" for k, v in summary.items()]))
    return summary
