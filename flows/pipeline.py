"""CavePerception end to end (the paper's Algorithm 1) as one flow of subflows: bank,
history, inverse, train (then, where the pipeline calibrates, the calibration and its
bank), match (the classifier's answer, the probabilistic reduction and
the motion only), fit the combination, identify, report. Every stage is resumable; the flow
only wires them."""

from __future__ import annotations

import time

from prefect import flow, get_run_logger
from prefect.runtime import flow_run

from cavebank.compute import flow_cluster
from cavebank.lock import data_slot
from cavebank.settings import PipelineSettings, pipeline_files
from flows.bank import build_bank
from flows.calibrate import calibrate_forward_model
from flows.history import generate_history
from flows.identify import identify_events
from flows.inverse import run_inverse
from flows.match import run_matching
from flows.report import write_report
from flows.train import fit_combination, train_models

#: Table 1 row -> (matching settings, results store, identification store) attributes;
#: the motion-only row where the pipeline names ``motion_match``
ROWS = {"CavePerception": ("match", "matches", "identification"),
        "CavePerception (probabilistic H_red)": ("probabilistic_match",
                                                 "probabilistic_matches",
                                                 "probabilistic_identification"),
        "CavePerception (motion-only H_red)": ("motion_match", "motion_matches",
                                               "motion_identification")}


def rows(c: PipelineSettings) -> dict[str, tuple[str, str, str]]:
    """The CavePerception rows a pipeline configuration runs."""
    return {row: attrs for row, attrs in ROWS.items() if getattr(c, attrs[0])}


def match_identify_report(c: PipelineSettings, scheduler: str | None, overwrite: bool,
                          refit: bool) -> dict:
    """The matching subflows (both reductions and, when configured, the motion only),
    the combination of each (fitted when ``refit``, else the saved one applied), the
    identification stores and the report of one pipeline (its settings, read once)."""
    for s, m, _ in rows(c).values():
        run_matching(events=c.events, bank=c.bank, out=getattr(c, m), archive=c.archive,
                     scheduler=scheduler, overwrite=overwrite, settings=getattr(c, s))
    samples = []
    for _, m, ident in rows(c).values():
        if refit:
            fit_combination(events=c.events, models=c.models, matches=getattr(c, m),
                            bank=c.bank)
        samples.append(identify_events(events=c.events, models=c.models,
                                       matches=getattr(c, m), out=getattr(c, ident),
                                       bank=c.bank))
    figures = write_report(models=c.models, identification=_identification(c), out=c.report)
    figures["identification_sample"] = samples[0]["sample"]
    return figures


def calibrated_bank(c: PipelineSettings, scheduler: str | None) -> None:
    """Where the pipeline calibrates: fit the forward model on the saved split's training
    events and build the bank from that calibration. Both stores are the pipeline's own,
    derived from its archive and split: a changed input (a retrained split) replaces them."""
    if c.calibrate is None:
        return
    calibrate_forward_model(events=c.events, archive=c.archive, models=c.models,
                            space=c.space, out=c.calibration, settings=c.calibrate,
                            overwrite=True)
    build_bank(space=c.space, out=c.bank, scheduler=scheduler, overwrite=True,
               calibration=c.calibration)


def _identification(c: PipelineSettings) -> dict[str, str]:
    return {row: getattr(c, ident) for row, (_, _, ident) in rows(c).items()}


@flow(name="cave-perception")
def pipeline(config: str = "catalog/pipelines/demo.yaml", scheduler: str | None = None,
             overwrite: bool = False) -> dict:
    """Run every stage of a pipeline configuration (``catalog/pipelines/*.yaml``).

    Parameters
    ----------
    scheduler : str, optional
        Dask scheduler address (else $CAVEBANK_DASK_SCHEDULER, else one LocalCluster for
        the whole run, every stage on it).
    overwrite : bool
        Replace stores made with other settings or an older version.
    """
    logger = get_run_logger()
    t0 = time.perf_counter()
    c = pipeline_files(config)     # every settings file, before the cluster starts
    with data_slot(c.data, "pipeline"), flow_cluster(scheduler) as scheduler:
        if c.calibrate is None:
            build_bank(space=c.space, out=c.bank, scheduler=scheduler, overwrite=overwrite)
        generate_history(world=c.world, archive=c.archive, scheduler=scheduler,
                         overwrite=overwrite)
        run_inverse(archive=c.archive, events=c.events, scheduler=scheduler,
                    overwrite=overwrite, settings=c.inverse)
        train_models(events=c.events, archive=c.archive, out=c.models, settings=c.train)
        calibrated_bank(c, scheduler)
        figures = match_identify_report(c, scheduler, overwrite, refit=True)
    figures["wall_s"] = round(time.perf_counter() - t0, 1)
    figures["flow_run_id"] = flow_run.id
    logger.info("pipeline %s done in %.0f s; report: %s", c.name, figures["wall_s"],
                figures["report"])
    return figures
