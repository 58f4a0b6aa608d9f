"""The summary artifact every flow leaves in Prefect: a Markdown table of its figures."""

from __future__ import annotations

from prefect.artifacts import create_markdown_artifact


def summary_artifact(key: str, title: str, description: str, figures: dict) -> None:
    """A ``| figure | value |`` Markdown artifact (floats to 4 significant digits)."""
    rows = [f"| {k} | {v:.4g} |" if isinstance(v, float) else f"| {k} | {v} |"
            for k, v in figures.items()]
    create_markdown_artifact(key=key, description=description, markdown="\n".join(
        [f"# {title}", "", "| figure | value |", "|---|---|", *rows]))
