"""Robustness curves as one flow of pipelines (:mod:`cavebank.report.sweep`): one whole
pipeline per point of a sweep's grid, on its own short world, all sharing one bank; then
the sweep's table and one PNG of curves per knob. Resumable: a point whose report is
newer than its settings files is done, and a pipeline resumes stage by stage. The flow
only wires."""

from __future__ import annotations

import time
from pathlib import Path

from prefect import flow, get_run_logger

from cavebank.compute import flow_cluster
from cavebank.lock import data_slot
from cavebank.report.sweep import collect, plot_knob, points, write_point
from cavebank.settings import pipeline_files, sweep_settings
from flows.pipeline import pipeline


def _done(config: Path) -> bool:
    figures = config.parent / "report" / "figures.json"
    return figures.exists() and figures.stat().st_mtime > max(
        (config.parent / n).stat().st_mtime for n in ("world.yaml", "pipeline.yaml"))


@flow(name="sweep")
def sweep(config: str = "catalog/sweeps/default.yaml", scheduler: str | None = None,
          overwrite: bool = False) -> dict:
    """Run every point of a sweep (``catalog/sweeps/*.yaml``) and draw its curves.

    Parameters
    ----------
    scheduler : str, optional
        Dask scheduler address for every point's pipeline (else one LocalCluster for the
        whole sweep).
    overwrite : bool
        Replace a point's stores made with other settings.
    """
    logger = get_run_logger()
    t0 = time.perf_counter()
    s = sweep_settings(config)
    pts = points(s)
    for p in pts:       # every point's settings files, before the cluster starts
        pipeline_files(write_point(s, p, config))
    with data_slot(s.data, "sweep"), flow_cluster(scheduler) as scheduler:
        for i, p in enumerate(pts, start=1):
            cfg = write_point(s, p, config)
            if _done(cfg):
                logger.info("point %d/%d %s: done before", i, len(pts), p.name)
                continue
            t = time.perf_counter()
            pipeline.with_options(name=f"pipeline {p.name}")(
                config=str(cfg), scheduler=scheduler, overwrite=overwrite)
            elapsed = time.perf_counter() - t0
            logger.info("point %d/%d %s done in %.0f s (sweep %.0f s, about %.0f s to go)",
                        i, len(pts), p.name, time.perf_counter() - t, elapsed,
                        elapsed / i * (len(pts) - i))
        table = collect(s, pts)
        csv = Path(s.data) / "sweep.csv"
        table.to_csv(csv, index=False, float_format="%.4f")
        pngs = [str(plot_knob(table, s, k, Path(s.data) / f"sweep-{k}.png")) for k in s.knobs]
    wall = round(time.perf_counter() - t0, 1)
    logger.info("sweep %s: %d points in %.0f s; %s", s.name, len(pts), wall, csv)
    return {"csv": str(csv), "pngs": pngs, "points": [p.name for p in pts], "wall_s": wall}
