"""Calibration: the forward model fitted on the archive's labelled training events,
between the inverse models (and the split saved with the classifiers) and the bank."""

from __future__ import annotations

from prefect import flow, get_run_logger, task
from prefect.artifacts import create_markdown_artifact
from prefect.cache_policies import NO_CACHE

from cavebank.calibrate import store
from cavebank.settings import CATALOG


@task(cache_policy=NO_CACHE)
def fit(events: str, archive: str, models: str, space: str, out: str, settings: str,
        geometry: str, overwrite: bool) -> dict:
    return store.calibrate(events, archive, models, space, out, settings, geometry,
                           overwrite).meta


@flow(name="calibrate")
def calibrate_forward_model(events: str, archive: str, models: str, space: str, out: str,
                            settings: str = str(CATALOG / "calibrate.yaml"),
                            geometry: str = str(CATALOG / "geometry.yaml"),
                            overwrite: bool = False) -> dict:
    """Fit the forward model's moment laws, gear height, per-type factors and shapes on
    the training split of ``events`` (the split saved in ``models``) and write the
    calibration store ``out``; a store of the same inputs is kept."""
    meta = fit(events, archive, models, space, out, settings, geometry, overwrite)
    f, laws = meta["fit"], meta["laws"]
    rms = f["rms_log_residual"]
    md = "\n".join([
        f"# Calibration {meta['fingerprint'][:12]}", "",
        f"{f['n_passes']} passes ({f['n_rejected']} training events rejected), "
        f"{f['n_cells']:,} cells.", "",
        "| rms log-residual | prior | laws | laws and type factors |", "|---|---|---|---|",
        f"| ln(1 + nT / scale) | {rms['prior']:.3f} | {rms['laws']:.3f} | "
        f"{rms['laws_and_types']:.3f} |", "",
        "| law | value |", "|---|---|",
        *[f"| {k} | {v} |" for k, v in laws.items()], "", store.shapes_line(f)])
    create_markdown_artifact(key="calibration", markdown=md,
                             description="the forward model fitted on the archive")
    get_run_logger().info("calibration %s: rms log-residual %.3f -> %.3f", out,
                          rms["prior"], rms["laws_and_types"])
    return meta
