"""The README's ad hoc query runs as written, on a bank and an events store of the tests,
and its count is the coordinates' own."""

import contextlib
import io
import re

from cavebank import bank
from tests.conftest import ROOT, demo_world_events


def test_ad_hoc_query_block_runs(demo_bank, tmp_path):
    archive_url, events_url = demo_world_events(tmp_path, "readme", 1, (6, 8))
    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text[text.index("## Ad hoc queries"):],
                     re.S).group(1)
    code = code.replace("data/demo/bank.zarr", demo_bank) \
        .replace("data/demo/events.zarr", events_url)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    c = bank.read_coordinates(demo_bank)
    expected = int(((c["arc"] == "E") & (c["speed"] >= 5) & (c["speed"] <= 8)).sum())
    assert expected > 0
    assert f"ARC-E hypotheses at 5-8 m/s: {expected}\n" in out.getvalue()
    assert "best:" in out.getvalue()
