"""Importing real readings: every kind of bad row quarantined with its reason, good rows
landing exactly, nothing dropped silently, idempotent re-import."""

import datetime as dt
from decimal import Decimal

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cavebank.readings import archive
from cavebank.readings.ingest import ImportRefused, import_readings

HEADER = "time,sensor_id,x_nT,y_nT,z_nT"


def _write(tmp_path, lines, name="readings.csv"):
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def _quarantine(summary):
    return pd.read_csv(summary.quarantine_file, dtype=str, keep_default_na=False)


GOOD = [
    "2025-06-03T10:00:00.000000001Z,L000,19000.123456789,1500.5,-44000.25",
    "2025-06-03T10:00:00.5+00:00,L000,19100,1500,-44000",
    "1748944800.25,P000,1e3,-2.5e2,3",
    "2025-06-03T12:00:00,P052,0,0,0",
]


@pytest.mark.parametrize("line,reason,field", [
    ("2025-06-03T10:00:01Z,XXX,1,2,3", "unknown sensor", "sensor_id"),
    ("2025-06-03T10:00:01Z,L001,abc,2,3", "bad type: not a number", "x_nT"),
    ("later,L001,1,2,3", "bad type: not a time", "time"),
    ("2025-06-03T10:00:01Z,L001,1,NaN,3", "not finite", "y_nT"),
    ("2025-06-03T10:00:01Z,L001,1,2,inf", "not finite", "z_nT"),
    ("2025-06-03T10:00:01Z,L001,1,2,-5e6", "out of range: beyond +-400,000 nT", "z_nT"),
    ("2025-06-03T09:00:00Z,L000,1,2,3", "out of order: earlier than a previous reading "
     "of this sensor", "time"),
    ("2025-06-03T10:00:00.5Z,L000,1,2,3", "duplicate timestamp: same sensor and time as a "
     "previous row", "time"),
    ("2025-06-03T10:00:01Z,L001,1,2", "truncated row: 4 of 5 fields", "z_nT"),
    ("2025-06-03T10:00:01Z,L001,1,2,3,4", "extra fields: 6 for 5 columns", "-"),
])
def test_each_kind_of_bad_row(paper, tmp_path, line, reason, field):
    path = _write(tmp_path, [HEADER, *GOOD, line])
    url = str(tmp_path / "a")
    s = import_readings(path, url)
    assert s.rows == 5 and s.imported == 4 and sum(s.quarantined.values()) == 1
    q = _quarantine(s)
    assert q.to_dict("records")[0]["line"] == "6"
    assert (q.reason[0], q.field[0]) == (reason, field)
    assert archive.read_day(url, dt.date(2025, 6, 3))[0].size == 4


def test_good_rows_land_exactly(paper, tmp_path):
    url = str(tmp_path / "a")
    import_readings(_write(tmp_path, [HEADER, *GOOD]), url)
    t, s, xyz = archive.read_day(url, dt.date(2025, 6, 3))
    expected_t = [pd.Timestamp("2025-06-03T10:00:00.000000001Z").value,
                  pd.Timestamp("2025-06-03T10:00:00.5Z").value,
                  int(Decimal("1748944800.25") * 10**9),
                  pd.Timestamp("2025-06-03T12:00:00Z").value]
    order = np.argsort(expected_t, kind="stable")
    assert t.tolist() == sorted(expected_t)
    ids = [paper.sensor_id.tolist().index(x) for x in ("L000", "L000", "P000", "P052")]
    assert s.tolist() == [ids[i] for i in order]
    values = [(19000.123456789, 1500.5, -44000.25), (19100, 1500, -44000), (1e3, -2.5e2, 3),
              (0, 0, 0)]
    assert xyz.tolist() == [list(map(float, values[i])) for i in order]


def test_truncated_file(tmp_path):
    path = tmp_path / "cut.csv"
    path.write_text("\n".join([HEADER, *GOOD]) + "\n2025-06-03T13:00:00Z,L00")  # cut mid-row
    s = import_readings(path, str(tmp_path / "a"))
    assert s.imported == 4 and s.quarantined["truncated row"] == 1
    assert _quarantine(s).sensor_id[0] == "L00"


@pytest.mark.parametrize("header", ["time,sensor,x_nT,y_nT,z_nT", "t;sensor_id;x;y;z", ""])
def test_wrong_header_refuses_the_file_and_writes_nothing(tmp_path, header):
    path = _write(tmp_path, [header, *GOOD])
    url = str(tmp_path / "a")
    with pytest.raises(ImportRefused, match=str(path)):
        import_readings(path, url)
    assert not (tmp_path / "a" / "quarantine").exists()


def test_reimport_changes_nothing_and_archived_duplicates_are_caught(tmp_path):
    url = str(tmp_path / "a")
    first = import_readings(_write(tmp_path, [HEADER, *GOOD]), url)
    again = import_readings(_write(tmp_path, [HEADER, *GOOD]), url)
    assert first.imported == 4 and again.imported == 0 and again.already == 4
    other = import_readings(_write(tmp_path, [HEADER, GOOD[0], GOOD[3],
                                              "2025-06-03T14:00:00Z,L005,1,2,3"], "b.csv"), url)
    assert other.imported == 1 and other.quarantined["duplicate of an archived reading"] == 2
    assert archive.read_day(url, dt.date(2025, 6, 3))[0].size == 5


def test_parquet_input(paper, tmp_path):
    df = pd.DataFrame({"time": pd.to_datetime(["2025-06-03T10:00:00Z", "2025-06-03T10:00:01Z",
                                               "2025-06-03T10:00:02Z"]),
                       "sensor_id": ["L000", "L001", "NOPE"], "x_nT": [1.5, np.nan, 2.0],
                       "y_nT": [0.0, 1.0, 2.0], "z_nT": [3.0, 4.0, 5.0]})
    path = tmp_path / "r.parquet"
    df.to_parquet(path)
    s = import_readings(path, str(tmp_path / "a"))
    assert s.imported == 1 and s.quarantined == {"not finite": 1, "unknown sensor": 1}


row = st.tuples(
    st.integers(0, 86399 * 10**6),                        # microseconds of the day
    st.sampled_from(["L000", "L010", "P026", "BAD"]),
    st.one_of(st.floats(-3e5, 3e5, allow_nan=False), st.just(float("nan")),
              st.just(9e9)),
)


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rows=st.lists(row, min_size=1, max_size=40))
def test_nothing_is_lost(paper, tmp_path_factory, rows):
    tmp = tmp_path_factory.mktemp("imp")
    base = pd.Timestamp("2025-06-04T00:00:00Z").value
    lines = [HEADER] + [f"{pd.Timestamp(base + us * 1000).isoformat()},{sid},{v!r},0,0"
                        for us, sid, v in rows]
    url = str(tmp / "a")
    s = import_readings(_write(tmp, lines), url)
    quarantined = sum(s.quarantined.values())
    assert s.imported + quarantined == len(rows) == s.rows
    t, sensor, xyz = archive.read_day(url, dt.date(2025, 6, 4))
    assert len(t) == s.imported
    if quarantined:
        q = _quarantine(s)
        assert sorted(q.line.astype(int)) == sorted(set(q.line.astype(int)))
    # every archived reading is one of the input rows, exactly
    given_rows = {(base + us * 1000, sid, float(v)) for us, sid, v in rows}
    ids = paper.sensor_id
    for ti, si, xi in zip(t, sensor, xyz[:, 0], strict=True):
        assert (int(ti), ids[si], float(xi)) in given_rows
