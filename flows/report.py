"""Reports: Table 1 with the CavePerception rows, group-rank PNGs, one report page, and
the same as Prefect Markdown and table artifacts. The report reads stores and fits
nothing."""

from __future__ import annotations

import math
from pathlib import Path

from prefect import flow, get_run_logger
from prefect.artifacts import create_markdown_artifact, create_table_artifact

from cavebank.report import table as report
from cavebank.settings import local_folder


@flow(name="report")
def write_report(models: str, identification: dict[str, str], out: str) -> dict:
    """Write ``out/report.md`` (Table 1 as Markdown and CSV, group-rank histograms).

    Parameters
    ----------
    identification : dict
        Table 1 row name -> identification store (e.g. ``CavePerception``).
    """
    models, out = local_folder(models, "models folder"), local_folder(out, "report folder")
    figures = report.write_report(models, identification, out)
    page = Path(figures["report"])
    create_markdown_artifact(key="cave-perception-report", markdown=page.read_text(),
                             description=f"report page: {page}")
    create_table_artifact(key="table1-f1", table=[
        {"row": k, "weighted_f1": None if math.isnan(v) else round(v, 4)}
        for k, v in figures["table1"].items()])
    get_run_logger().info("report: %s", page)
    return figures
