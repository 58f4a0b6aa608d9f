"""The live inbox: a file read in pieces, as a gateway appends to it, is judged row for row
as the import judges the whole file."""

import numpy as np
import pandas as pd
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cavebank.live.inbox import Inbox
from cavebank.readings.ingest import _read_raw, validate
from cavebank.scene.field import load_layout

HEADER = "time,sensor_id,x_nT,y_nT,z_nT"
IDS = [str(s) for s in load_layout("paper").sensor_id]


def _lines(draw_rows):
    out = []
    for second, sensor, kind in draw_rows:
        t, s = f"1748944800.{second:03d}", IDS[sensor]
        out.append({"good": f"{t},{s},19000.5,1500,-44000",
                    "nan": f"{t},{s},NaN,1500,-44000",
                    "unknown": f"{t},XXX,1,2,3",
                    "short": f"{t},{s},1,2",
                    "long": f"{t},{s},1,2,3,4",
                    "word": f"later,{s},1,2,3"}[kind])
    return out


rows = st.lists(st.tuples(st.integers(0, 40), st.integers(0, 3),
                          st.sampled_from(["good"] * 6 + ["nan", "unknown", "short", "long",
                                                          "word"])), min_size=1, max_size=60)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rows=rows, cuts=st.lists(st.integers(0, 60), max_size=6))
def test_pieces_are_judged_as_the_whole_file(tmp_path_factory, rows, cuts):
    folder = tmp_path_factory.mktemp("inbox")
    lines = [HEADER, *_lines(rows)]
    whole = folder.parent / f"{folder.name}-whole.csv"
    whole.write_text("\n".join(lines) + "\n")
    raw, parse_bad = _read_raw(whole)
    good, rejected = validate(raw, IDS)
    want_bad = sorted([(ln, why) for ln, why, _, _ in parse_bad]
                      + list(zip(rejected["line"], rejected["reason"], strict=True)))

    inbox = Inbox(folder, IDS, folder.parent / f"{folder.name}-q")
    target = folder / "g.csv"
    got_good, got_bad = [], []
    bounds = sorted({0, len(lines), *[min(c, len(lines)) for c in cuts]})
    for a, b in zip(bounds, bounds[1:], strict=False):
        with open(target, "a") as fh:
            fh.write("\n".join(lines[a:b]) + "\n")
            # half a line: left for the next poll
            fh.write(lines[b][:5] if b < len(lines) else "")
        for p in inbox.poll():
            got_good.append(p.good)
            got_bad += list(zip(p.rejected["line"].astype(int), p.rejected["reason"],
                                strict=True))
        if b < len(lines):      # the gateway finishes the line
            text = target.read_text()
            target.write_text(text[:len(text) - len(lines[b][:5])])
    got = pd.concat(got_good, ignore_index=True) if got_good else good.iloc[:0]
    assert got["line"].tolist() == good["line"].tolist()
    assert np.array_equal(got["time_ns"].to_numpy(), good["time_ns"].to_numpy())
    assert sorted(got_bad) == want_bad
    # every rejected row is in the quarantine with its reason, none twice
    q = folder.parent / f"{folder.name}-q" / "g.csv"
    kept = pd.read_csv(q) if q.exists() else pd.DataFrame(columns=["line", "reason"])
    assert sorted(zip(kept["line"], kept["reason"], strict=True)) == want_bad
