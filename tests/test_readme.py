"""The documented examples run as written: the ad hoc query of docs/api.md, on a bank and
an events store of the tests (its count is the coordinates' own), and the README's
identification example."""

import contextlib
import io
import re

from distributed.deploy.spec import SpecCluster

from cavebank.forward import bank
from tests.conftest import ROOT, demo_world_events


def test_ad_hoc_query_block_runs(demo_bank, tmp_path):
    archive_url, events_url = demo_world_events(tmp_path, "readme", 1, (6, 8))
    text = (ROOT / "docs" / "api.md").read_text()
    code = re.search(r"```python\n(.*?)```", text[text.index("## Ad hoc queries"):],
                     re.S).group(1)
    code = code.replace("data/demo/bank.zarr", demo_bank) \
        .replace("data/demo/events.zarr", events_url)
    out = io.StringIO()
    before = set(SpecCluster._instances)
    with contextlib.redirect_stdout(out):
        exec(compile(code, "docs/api.md", "exec"), {})
    c = bank.read_coordinates(demo_bank)
    expected = int(((c["arc"] == "E") & (c["speed"] >= 5) & (c["speed"] <= 8)).sum())
    assert expected > 0
    assert f"ARC-E hypotheses at 5-8 m/s: {expected}\n" in out.getvalue()
    assert "best:" in out.getvalue()
    # the example closes what it started: no cluster of it is left for the interpreter's
    # exit to close (where its logging would write to closed streams)
    assert all(c.status.name == "closed" for c in SpecCluster._instances - before)


def test_identification_example_runs(tmp_path):
    import datetime as dt

    import pandas as pd

    from cavebank.identify import identification as identify

    table = pd.DataFrame({
        "event_id": ["20250131-0000", "20250201-0000", "20250201-0001"],
        "day": [dt.date(2025, 1, 31), dt.date(2025, 2, 1), dt.date(2025, 2, 1)],
        "t_start": pd.to_datetime(["2025-01-31T08:00:00", "2025-02-01T09:00:00",
                                   "2025-02-01T09:05:00"], utc=True),
        "type": ["A320", "B738", "CRJ9"], "type_p": [0.9, 0.5, 0.4],
        "cat17": ["13", "13", "9"], "arc": ["C", "C", "C"], "arc_p": [0.9, 0.7, 0.8],
        "n_hred": [120, 80, 40]})
    url = str(tmp_path / "identification")
    identify.write_store(table, {"format": identify.FORMAT}, url)
    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text[text.index("### The identification store"):],
                     re.S).group(1).replace("data/demo/identification", url)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    # three C events, mean answer probability (0.9 + 0.7 + 0.8) / 3 = 0.8
    assert re.search(r"C\s+3\s+0\.8\b", out.getvalue()), out.getvalue()
    assert "20250201-0001" in out.getvalue()
