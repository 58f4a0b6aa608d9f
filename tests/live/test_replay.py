"""A recorded day written as import-format lines reads back exactly."""

import datetime as dt

import numpy as np

from cavebank.live.replay import day_readings, header, replay
from cavebank.readings import archive
from cavebank.readings.ingest import import_readings
from tests.conftest import demo_world_archive


def test_a_replayed_day_imports_to_the_same_readings(tmp_path):
    url, _ = demo_world_archive(tmp_path, "replay", 1, (4, 6))
    day = archive.days(url)[0]
    t, lines = day_readings(url, day)
    assert t[-1] >= np.datetime64((day + dt.timedelta(days=1)).isoformat(), "ns").astype(
        np.int64)                       # the next day's heartbeat closes the day
    log = []
    target = tmp_path / "inbox.csv"
    replay(t, lines, target, None, log=log)
    assert target.read_text().splitlines()[0] == header()
    assert log[-1][0] == t[-1] and [a for a, _ in log] == sorted(a for a, _ in log)
    summary = import_readings(target, str(tmp_path / "again"))
    assert summary.imported == len(lines) and not summary.quarantined
    got = archive.read_day(str(tmp_path / "again"), day)
    want = archive.read_day(url, day)
    assert all(np.array_equal(x, y) for x, y in zip(got, want, strict=True))
    assert archive.read_day(str(tmp_path / "again"), day + dt.timedelta(days=1))[0].size == 1
