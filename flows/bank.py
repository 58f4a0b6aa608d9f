"""Build the hypothesis bank: plan, create the store, simulate its chunks on Dask.

Resumable: chunks already marked done are skipped, so a build killed at any point and
started again ends with the same store as an uninterrupted one.
"""

from __future__ import annotations

import time
from pathlib import Path

from prefect import flow, get_run_logger, task
from prefect.artifacts import create_markdown_artifact
from prefect.cache_policies import NO_CACHE

from cavebank.calibrate.store import read_calibration
from cavebank.compute import dask_client, map_with_progress
from cavebank.forward import bank
from cavebank.forward.hypotheses import load_space
from cavebank.scene.objects import load_objects
from flows.retries import RETRIES


def bank_plan(space_file: str, calibration: str | None = None) -> bank.BankPlan:
    """The plan of the bank of ``space_file``: the catalog's prior forward model, or
    the one a calibration store fitted (recorded in the bank)."""
    if calibration is None:
        objects = load_objects()
        space = load_space(space_file, objects)
        return bank.plan_bank(space, objects, space_file=space_file)
    fitted = read_calibration(calibration)
    objects = load_objects(geometry_yaml=fitted.geometry_yaml)
    space = load_space(space_file, objects)
    return bank.plan_bank(space, objects, space_file=space_file,
                          geometry_yaml=fitted.geometry_yaml,
                          calibration={"fingerprint": fitted.fingerprint, "site": fitted.site})


@task(cache_policy=NO_CACHE, **RETRIES)
def plan(space_file: str, calibration: str | None) -> bank.BankPlan:
    return bank_plan(space_file, calibration)


@task(cache_policy=NO_CACHE, **RETRIES)
def prepare_store(out: str, bank_plan: bank.BankPlan, overwrite: bool) -> list[int]:
    bank.create_store(out, bank_plan, overwrite=overwrite)
    return bank.pending_chunks(out)


@task(cache_policy=NO_CACHE, **RETRIES)
def simulate_chunks(out: str, bank_plan: bank.BankPlan, pending: list[int],
                    scheduler: str | None) -> int:
    if not pending:
        return 0
    n = len(bank_plan.hypotheses)
    todo = sum(s.stop - s.start for s in map(bank_plan.chunk_slice, pending))
    with dask_client(scheduler) as client:
        return map_with_progress(client, bank.build_chunk, pending, out, bank_plan,
                                 desc="simulating", total=n, initial=n - todo,
                                 unit="hyp")


@task(cache_policy=NO_CACHE, **RETRIES)
def consolidate(out: str) -> None:
    bank.consolidate(out)


@flow(name="build-bank")
def build_bank(space: str, out: str, scheduler: str | None = None,
               overwrite: bool = False, calibration: str | None = None) -> dict:
    """Build (or resume) the bank of ``space`` into ``out``.

    Parameters
    ----------
    space : str
        Hypothesis-space YAML file.
    out : str
        Store path or fsspec URL.
    scheduler : str, optional
        Dask scheduler address (else $CAVEBANK_DASK_SCHEDULER, else a LocalCluster).
    overwrite : bool
        Replace a store made from another catalog, space or forward version.
    calibration : str, optional
        A calibration store (``cavebank calibrate``): simulate with its fitted forward
        model, and record it in the bank; None: the prior geometry of the catalog.
    """
    logger = get_run_logger()
    t0 = time.perf_counter()
    bank_plan = plan(space, calibration)
    pending = prepare_store(out, bank_plan, overwrite)
    logger.info("%s: %d hypotheses in %d chunks, %d to build, max %d rows",
                Path(space).name, len(bank_plan.hypotheses), bank_plan.n_chunks,
                len(pending), bank_plan.max_rows)
    built = simulate_chunks(out, bank_plan, pending, scheduler)
    consolidate(out)
    wall = time.perf_counter() - t0
    summary = {"store": out, "hypotheses": len(bank_plan.hypotheses), "built": built,
               "chunks": bank_plan.n_chunks, "wall_s": round(wall, 1),
               "fingerprint": bank_plan.fingerprint,
               "calibration": (bank_plan.calibration or {}).get("fingerprint", "prior")}
    create_markdown_artifact(
        key="bank-build",
        markdown="\n".join(["# Hypothesis bank", "", "| | |", "|---|---|"]
                           + [f"| {k} | {v} |" for k, v in summary.items()]),
        description=f"bank of {Path(space).name}")
    return summary
