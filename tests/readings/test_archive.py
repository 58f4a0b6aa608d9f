"""The day-partitioned archive: exact batches, completeness, append-only, xarray view."""

import datetime as dt

import numpy as np
import pandas as pd
import pytest

from cavebank.readings import archive
from tests.conftest import archive_with_log

DAY = dt.date(2025, 6, 2)
MIDNIGHT = np.datetime64("2025-06-02", "ns").astype(np.int64)


def _batch(n, seed=0):
    rng = np.random.default_rng(seed)
    t = np.sort(MIDNIGHT + rng.integers(0, 86400 * 10**9, n))
    return t, rng.integers(0, 121, n).astype(np.int16), rng.normal(0, 3e4, (n, 3))


def test_batch_round_trips_exactly(paper, tmp_path):
    url = str(tmp_path / "a")
    archive.create_archive(url, paper)
    t, s, xyz = _batch(5000)
    archive.write_batch(url, DAY, "b1", t, s, xyz, {"source": "test"})
    t2, s2, xyz2 = archive.read_day(url, DAY)
    o = np.lexsort((s, t))
    assert np.array_equal(t2, t[o]) and np.array_equal(s2, s[o])
    assert np.array_equal(xyz2, xyz[o])                      # float64, bit for bit
    assert archive.days(url) == [DAY]
    assert archive.batch_attrs(url, DAY, "b1")["n"] == 5000


def test_day_is_the_union_of_complete_batches(paper, tmp_path):
    url = str(tmp_path / "a")
    archive.create_archive(url, paper)
    a, b = _batch(100, 1), _batch(50, 2)
    archive.write_batch(url, DAY, "a", *a, {})
    archive.write_batch(url, DAY, "b", *b, {})
    t, s, _ = archive.read_day(url, DAY)
    assert len(t) == 150 and np.all(np.diff(t) >= 0)
    with pytest.raises(archive.ArchiveMismatch, match="never rewritten"):
        archive.write_batch(url, DAY, "a", *a, {})


def test_incomplete_batch_is_invisible_and_redone(paper, tmp_path):
    import zarr

    url = str(tmp_path / "a")
    archive.create_archive(url, paper)
    archive.write_batch(url, DAY, "x", *_batch(10), {})
    g = zarr.open_group(f"{url}/readings.zarr", mode="r+")["days/2025-06-02/x"]
    g.attrs["complete"] = False                     # as if killed before the marker
    assert archive.days(url) == [] and len(archive.read_day(url, DAY)[0]) == 0
    archive.write_batch(url, DAY, "x", *_batch(10), {})
    assert len(archive.read_day(url, DAY)[0]) == 10


def test_readings_must_fall_in_their_day(paper, tmp_path):
    url = str(tmp_path / "a")
    archive.create_archive(url, paper)
    t, s, xyz = _batch(3)
    with pytest.raises(ValueError, match="outside"):
        archive.write_batch(url, DAY, "b", t + 86400 * 10**9, s, xyz, {})


def test_other_layout_is_refused(paper, tmp_path):
    from cavebank.scene.field import load_layout

    url = str(tmp_path / "a")
    archive.create_archive(url, paper)
    with pytest.raises(archive.ArchiveMismatch):
        archive.create_archive(url, load_layout("twin-gate"))


def test_xarray_view_and_movements(paper, tmp_path):
    url = str(tmp_path / "a")
    archive.create_archive(url, paper)
    t, s, xyz = _batch(20)
    log = pd.DataFrame([{c: None for c in archive.MOVEMENT_COLUMNS}] * 2)
    log["movement_id"] = ["m1", "m2"]
    log["t_enter"] = pd.to_datetime(["2025-06-02T10:00Z", "2025-06-02T09:00Z"])
    archive.write_batch(url, DAY, "world", t, s, xyz, {}, log)
    ds = archive.open_day(url, DAY)
    assert ds.sizes["reading"] == 20 and ds.time.dtype == np.dtype("datetime64[ns]")
    assert set(ds.data_vars) == {"x", "y", "z"} and ds.x.attrs["units"] == "nT"
    assert ds.sensor.values[0] == paper.sensor_id[ds.sensor_index.values[0]]
    assert archive.read_movements(url).movement_id.tolist() == ["m2", "m1"]


def test_the_movement_digest_follows_the_log_not_the_path(paper, tmp_path):
    """A copy of an archive elsewhere has its digest; one object changed in the log
    changes it; it is SHA-256 hex."""
    import shutil
    a, copy, other = (str(tmp_path / n) for n in ("a", "copy", "other"))
    archive_with_log(paper, a, ["A320", "B738"])
    shutil.copytree(a, copy)
    archive_with_log(paper, other, ["A320", "B739"])
    d = archive.movements_digest(a)
    assert len(d) == 64 and int(d, 16) >= 0
    assert archive.movements_digest(copy) == d
    assert archive.movements_digest(other) != d

