"""The scheduled flows and their deployments: nightly (the previous day through detect,
classify, match, identify and the reports), weekly (retrain, rematch, refit the combination,
identify, report), a bank refresh that rebuilds the bank when the catalog or space
changed, and, for a pipeline with an inbox, the live path (``cavebank live``) as a
long-running deployment.

    python -m flows.schedules [--config catalog/pipelines/demo.yaml] [--start-server]

serves the deployments against ``PREFECT_API_URL``, or against a ``prefect server``
it starts on 127.0.0.1:4200 first (``--start-server``; ``make serve``).
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
from pathlib import Path

import zarr
from prefect import flow, get_run_logger, serve
from prefect.client.schemas.objects import ConcurrencyLimitConfig, ConcurrencyLimitStrategy

from cavebank.compute import flow_cluster
from cavebank.forward import bank
from cavebank.lock import data_slot
from cavebank.prefect_server import prefect_server
from cavebank.readings import archive
from cavebank.readings.ingest import import_readings
from cavebank.settings import pipeline_files
from flows.bank import bank_plan, build_bank
from flows.history import generate_history
from flows.inverse import run_inverse
from flows.pipeline import calibrated_bank, match_identify_report
from flows.train import classify_events, train_models

#: cron strings (UTC): nightly after midnight, weekly on Sunday night, refresh hourly
NIGHTLY_CRON = "30 1 * * *"
WEEKLY_CRON = "0 3 * * 0"
REFRESH_CRON = "15 * * * *"
#: the live deployment is scheduled this often, one run at a time (a new run is cancelled
#: while one runs): a live run that stopped is started again within this many seconds
LIVE_INTERVAL_S = 60


@flow(name="nightly")
def nightly(config: str = "catalog/pipelines/demo.yaml", scheduler: str | None = None) -> dict:
    """The previous day: import the inbox's readings files (or, for a synthetic world,
    generate its next day), detect, classify with the saved phi(E), match (only the
    reopened window is redone), identify with the saved combination and update the reports
    (Table 1 stays on the models' test split; the new days are a section of their
    own)."""
    c = pipeline_files(config)
    logger = get_run_logger()
    with data_slot(c.data, "nightly"), flow_cluster(scheduler) as scheduler:
        if c.inbox:
            for f in sorted(Path(c.inbox).glob("*")):
                if f.suffix.lower() in (".csv", ".parquet"):
                    logger.info("%s", import_readings(f, c.archive).text())
        else:
            last = max(archive.days(c.archive), default=None) if archive.exists(c.archive) \
                else None
            through = last + dt.timedelta(days=1) if last else None
            generate_history(world=c.world, archive=c.archive, scheduler=scheduler,
                             through=through)
        run_inverse(archive=c.archive, events=c.events, scheduler=scheduler,
                    settings=c.inverse)
        classify_events(events=c.events, models=c.models)
        return match_identify_report(c, scheduler, overwrite=False, refit=False)


@flow(name="weekly")
def weekly(config: str = "catalog/pipelines/demo.yaml", scheduler: str | None = None) -> dict:
    """Retrain phi(E) on every labelled event (a new split, saved), recalibrate the
    forward model and rebuild its bank where the pipeline calibrates, then rematch
    (windows whose classes changed are redone), refit the combination, identify and
    update the reports."""
    c = pipeline_files(config)
    with data_slot(c.data, "weekly"), flow_cluster(scheduler) as scheduler:
        train_models(events=c.events, archive=c.archive, out=c.models, settings=c.train)
        calibrated_bank(c, scheduler)
        return match_identify_report(c, scheduler, overwrite=False, refit=True)


@flow(name="bank-refresh")
def bank_refresh(config: str = "catalog/pipelines/demo.yaml",
                 scheduler: str | None = None) -> dict:
    """Rebuild the bank when its catalog, space or forward version changed (its
    fingerprint differs from the one the catalog gives now); then rematch and report when
    there is something to match. Returns whether it rebuilt. Each of the three flows holds
    the data folder's slot for its run (:func:`cavebank.lock.data_slot`) and one Dask
    cluster (:func:`cavebank.compute.flow_cluster`)."""
    c = pipeline_files(config)
    with data_slot(c.data, "bank-refresh"), flow_cluster(scheduler) as scheduler:
        calibration = c.calibration if c.calibrate and Path(c.calibration).exists() else None
        wanted = bank_plan(c.space, calibration)
        try:
            current = bank.read_fingerprint(c.bank)
        except (FileNotFoundError, zarr.errors.GroupNotFoundError, KeyError):
            current = None
        if current == wanted.fingerprint and not bank.pending_chunks(c.bank):
            get_run_logger().info("bank %s is up to date", c.bank)
            return {"rebuilt": False}
        build_bank(space=c.space, out=c.bank, scheduler=scheduler, overwrite=True,
                   calibration=calibration)
        if Path(c.models).exists() and Path(c.events).exists():
            match_identify_report(c, scheduler, overwrite=True, refit=True)
        return {"rebuilt": True}


@flow(name="live")
def live(config: str = "catalog/pipelines/live.yaml") -> int:
    """The live path on the pipeline's inbox until cancelled (cavebank.live.service):
    identifications appended to the identification store's ``live/`` seconds after each
    event; the nightly flow imports the same files into the archive after midnight.
    Returns the identifications written."""
    from cavebank.live.service import Live

    c = pipeline_files(config)
    if not c.inbox:
        raise ValueError(f"{config}: no inbox; the live path reads one")
    return Live(config, c.inbox).run()


def deployments(config: str) -> list:
    """The deployments of a pipeline configuration: nightly, weekly and bank-refresh on
    their cron schedules, and, where it has an inbox, live (every
    :data:`LIVE_INTERVAL_S`, one run at a time)."""
    params = {"config": config}
    out = [nightly.to_deployment(name="nightly", cron=NIGHTLY_CRON, parameters=params),
           weekly.to_deployment(name="weekly", cron=WEEKLY_CRON, parameters=params),
           bank_refresh.to_deployment(name="bank-refresh", cron=REFRESH_CRON,
                                      parameters=params)]
    if pipeline_files(config).inbox:
        out.append(live.to_deployment(
            name="live", interval=LIVE_INTERVAL_S, parameters=params,
            concurrency_limit=ConcurrencyLimitConfig(
                limit=1, collision_strategy=ConcurrencyLimitStrategy.CANCEL_NEW)))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", default="catalog/pipelines/demo.yaml")
    p.add_argument("--start-server", action="store_true",
                   help="start a prefect server on 127.0.0.1 first (stopped on exit)")
    p.add_argument("--port", type=int, default=4200)
    a = p.parse_args()
    config = str(Path(a.config).resolve())
    if not a.start_server:
        serve(*deployments(config))
        return
    with prefect_server(a.port) as url:
        names = ", ".join(d.name for d in deployments(config))
        print(f"prefect server: {url.removesuffix('/api')} (UI); serving {names} of "
              f"{config}", flush=True)
        os.environ["PREFECT_API_URL"] = url
        from prefect.settings import PREFECT_API_URL, temporary_settings
        with temporary_settings({PREFECT_API_URL: url}):
            serve(*deployments(config))


if __name__ == "__main__":
    main()
