"""Match the events against the bank: units (event batch x bank block) on Dask, then the
ranking of each batch, then a summary.

Resumable: units and batches already written are skipped; a unit or batch is written
whole or not at all, so a killed worker's task is simply run again elsewhere.
"""

from __future__ import annotations

import time

import numpy as np
from prefect import flow, get_run_logger, task
from prefect.cache_policies import NO_CACHE

from cavebank.compute import dask_client, map_with_progress
from cavebank.match import matching
from cavebank.settings import TASKS, local_folder, match_settings
from flows.artifacts import summary_artifact
from flows.retries import RETRIES


@task(cache_policy=NO_CACHE, **RETRIES)
def plan(events: str, bank: str, out: str, archive: str | None, settings: str | None,
         overwrite: bool) -> matching.MatchPlan:
    return matching.plan_matching(events, bank, out, archive,
                                  match_settings(settings) if settings else None,
                                  overwrite=overwrite)


def _unit(unit: tuple[str, int], match_plan: matching.MatchPlan) -> int:
    return matching.score_unit(match_plan, *unit)


def _batch(batch: str, match_plan: matching.MatchPlan) -> int:
    return matching.rank_batch(match_plan, batch)


@task(cache_policy=NO_CACHE, **RETRIES)
def score_and_rank(match_plan: matching.MatchPlan, scheduler: str | None) -> int:
    if not match_plan.pending_units and not match_plan.pending_batches:
        return 0
    with dask_client(scheduler) as client:
        if match_plan.pending_units:
            total = sum(match_plan.unit_pairs.values())
            todo = sum(match_plan.unit_pairs[u] for u in match_plan.pending_units)
            map_with_progress(client, _unit, match_plan.pending_units, match_plan,
                              desc="matching", total=total, initial=total - todo,
                              unit="pair")
        map_with_progress(client, _batch, match_plan.pending_batches, match_plan,
                          desc="ranking", total=len(match_plan.events), unit="event")
    return len(match_plan.pending_units)


@task(cache_policy=NO_CACHE, **RETRIES)
def summarise(out: str) -> dict:
    m = matching.read_matches(out)
    summary = {"events": len(m), "mean_hred": float(m["n_hred"].mean()) if len(m) else 0.0}
    for t in TASKS:
        known = m[m[f"rank_{t}"] >= 0]
        summary[f"known_{t}"] = len(known)
        summary[f"top3_{t}"] = float(np.mean((known[f"rank_{t}"] >= 1)
                                             & (known[f"rank_{t}"] <= 3))) if len(known) else 0.0
        summary[f"accuracy_{t}"] = float(np.mean(known[f"predicted_{t}"] == known[f"true_{t}"])) \
            if len(known) else 0.0
    return summary


@flow(name="match")
def run_matching(events: str, bank: str, out: str, archive: str | None = None,
                 scheduler: str | None = None, overwrite: bool = False,
                 settings: str | None = None) -> dict:
    """Match every event of ``events`` against ``bank`` into the results store ``out``.

    Parameters
    ----------
    archive : str, optional
        Archive whose movement log names the true classes (group ranks).
    scheduler : str, optional
        Dask scheduler address (else $CAVEBANK_DASK_SCHEDULER, else a LocalCluster).
    overwrite : bool
        Replace a results store made with other settings, inputs or version.
    settings : str, optional
        Matching settings YAML (default ``catalog/match.yaml``).
    """
    logger = get_run_logger()
    t0 = time.perf_counter()
    out = local_folder(out, "results store")
    match_plan = plan(events, bank, out, archive, settings, overwrite)
    logger.info("%d events in %d batches, %d units (%d to score), %d batches to rank",
                len(match_plan.events), len(match_plan.batches), len(match_plan.units),
                len(match_plan.pending_units), len(match_plan.pending_batches))
    done = score_and_rank(match_plan, scheduler)
    summary = summarise(out)
    summary["scored_units"] = done
    summary["wall_s"] = round(time.perf_counter() - t0, 1)
    summary_artifact("matching", "Matching", "matching the events against the bank", summary)
    return summary
