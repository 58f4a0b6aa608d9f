"""Inverse modeling of an archive into the events store: exact B(E), resume, append,
evaluation, the Prefect flow."""

import datetime as dt

import numpy as np
import pytest
import zarr

from cavebank.inverse import eventstore
from cavebank.inverse import run as inverse
from cavebank.inverse.events import detect_events, event_rows
from cavebank.readings import archive
from cavebank.world import history
from tests.conftest import assert_same_store, demo_world_archive


@pytest.fixture(scope="module")
def small_archive(tmp_path_factory):
    # two days now, the third later
    return demo_world_archive(tmp_path_factory.mktemp("world"), "small", 3, (12, 16), 2)


def run_all(archive_url, events_url):
    plan = inverse.plan_inverse(archive_url, events_url)
    for d in plan.pending:
        inverse.process_day(d, plan)
    return plan


def test_events_detect_the_movements(small_archive, tmp_path):
    from cavebank.inverse import evaluation

    url, _ = small_archive
    out = str(tmp_path / "events.zarr")
    run_all(url, out)
    events = eventstore.read_events(out)
    log = archive.read_movements(url)
    f = evaluation.evaluate(events, log)
    assert f["aircraft_recall"] >= 0.9 and f["precision"] >= 0.9
    assert f["direction_accuracy"] >= 0.95 and f["speed_mae_mps"] < 1.0
    assert f["angle_mae_deg"] < f["angle_zero_mae_deg"]
    X, names = eventstore.read_features(out)
    assert X.shape == (len(events), len(names)) and np.isfinite(X).all()


def test_stored_matrices_are_exact(small_archive, tmp_path):
    url, _ = small_archive
    out = str(tmp_path / "events.zarr")
    plan = run_all(url, out)
    day = archive.days(url)[0]
    t, s, xyz = archive.read_day(url, day)
    evs = detect_events(t, s, xyz, plan.layout, plan.settings).events
    stored = eventstore.read_events(out)
    stored = stored[stored.day == day].reset_index(drop=True)
    assert len(stored) == len(evs)
    for i, e in enumerate(evs):
        b = event_rows(e, t, s, plan.layout.n_sensors, plan.settings.detection.dt_s)
        got = eventstore.read_activation(out, stored.event_id[i])
        assert np.array_equal(got, b) and stored.n_rows[i] == b.shape[0]
        # the first row samples the first activation; the last row lies within dt of the
        # last activation (which it need not hold: a sensor active only at tk is not)
        assert stored.t_start[i] == e.t_start and b[0].any()
        assert b.shape[0] == (e.t_end - e.t_start) // int(plan.settings.detection.dt_s * 1e9) + 1


def test_stored_deviations_are_the_held_readings(small_archive, tmp_path):
    """Every activated cell's code is that of the magnitude of its sensor's last reading
    at or before the row's time against the sensor's median reading of the day: the
    deviation the cell holds (a literal search per cell)."""
    from cavebank import codes

    url, _ = small_archive
    out = str(tmp_path / "events.zarr")
    plan = run_all(url, out)
    day = archive.days(url)[0]
    t, s, xyz = archive.read_day(url, day)
    median = {j: np.median(xyz[s == j], axis=0) for j in np.unique(s)}
    dt_ns = int(plan.settings.detection.dt_s * 1e9)
    ids, devs = eventstore.read_day_deviations(out, day)
    stored = eventstore.read_events(out).set_index("event_id")
    assert ids
    for event_id, q in zip(ids[:6], devs[:6], strict=True):
        b = eventstore.read_activation(out, event_id)
        assert q.shape == b.shape and np.array_equal(q > 0, b)
        t0 = int(stored.loc[event_id, "t_start"])
        for r, j in zip(*np.nonzero(b), strict=True):
            mine = np.flatnonzero((s == j) & (t <= t0 + r * dt_ns))
            held = float(np.linalg.norm(xyz[mine[-1]] - median[j]))
            assert q[r, j] == codes.encode(np.array([held]), np.array([True]))[0]


def test_incomplete_day_is_redone_to_the_same_store(small_archive, tmp_path):
    url, _ = small_archive
    ref, out = str(tmp_path / "ref.zarr"), str(tmp_path / "out.zarr")
    run_all(url, ref)
    run_all(url, out)
    g = zarr.open_group(out, mode="r+")[f"days/{archive.days(url)[1].isoformat()}"]
    g.attrs["complete"] = False                   # as if killed before the marker
    plan = inverse.plan_inverse(url, out)
    assert plan.pending == [archive.days(url)[1]]
    inverse.process_day(plan.pending[0], plan)
    assert_same_store(out, ref)


def test_new_archive_days_are_appended(small_archive, tmp_path):
    url, world_plan = small_archive
    out = str(tmp_path / "events.zarr")
    run_all(url, out)
    history.generate_and_write_day(2, world_plan)
    try:
        plan = inverse.plan_inverse(url, out)
        assert plan.pending == [world_plan.world.day(2)]
    finally:   # the fixture's archive is shared: leave it with its two days
        root = zarr.open_group(f"{url}/readings.zarr", mode="r+")
        del root[f"days/{world_plan.world.day(2).isoformat()}"]


def test_other_settings_are_refused(small_archive, tmp_path, monkeypatch):
    url, _ = small_archive
    out = str(tmp_path / "events.zarr")
    run_all(url, out)
    monkeypatch.setattr(inverse, "fingerprint", lambda settings: "other")
    with pytest.raises(eventstore.EventStoreMismatch, match="other inverse settings"):
        inverse.plan_inverse(url, out)


@pytest.mark.slow
def test_flow(prefect_api, small_archive, tmp_path):
    import json

    from flows.inverse import run_inverse

    url, _ = small_archive
    out = str(tmp_path / "events.zarr")
    figures = run_inverse(archive=url, events=out)
    assert figures["processed_days"] == 2
    saved = json.loads((tmp_path / "events.zarr" / "evaluation.json").read_text())
    assert saved["events"] == figures["events"] > 0
    assert eventstore.days(out) == archive.days(url)
    assert isinstance(eventstore.days(out)[0], dt.date)


def test_overwrite_replaces_a_store_of_other_settings(small_archive, tmp_path, monkeypatch):
    url, _ = small_archive
    out = str(tmp_path / "events.zarr")
    run_all(url, out)
    monkeypatch.setattr(inverse, "fingerprint", lambda settings: "other")
    plan = inverse.plan_inverse(url, out, overwrite=True)
    assert plan.pending == archive.days(url) and eventstore.days(out) == []


def test_token_sequences(small_archive, tmp_path):
    url, _ = small_archive
    out = str(tmp_path / "events.zarr")
    run_all(url, out)
    toks = eventstore.read_tokens(out)
    events = eventstore.read_events(out)
    assert len(toks) == len(events)
    for seq in toks:
        assert 1 <= len(seq) <= 192 and seq.shape[1] == 9
        assert np.all(seq[:, 0] >= 0) and np.all(np.diff(seq[:, 1]) >= 0)   # time order
        assert np.allclose(np.linalg.norm(seq[:, 6:9], axis=1), 1.0, atol=1e-4)
    # irregular: the time steps between tokens differ
    assert len({round(float(v), 3) for seq in toks for v in seq[1:, 0]}) > 20


def test_evaluation_carries_the_zero_baseline():
    import pandas as pd

    from cavebank.inverse import evaluation

    t0 = pd.Timestamp("2024-01-01", tz="UTC")
    log = pd.DataFrame({
        "t_enter": [t0 + pd.Timedelta(seconds=s) for s in (0, 100, 200)],
        "t_exit": [t0 + pd.Timedelta(seconds=s) for s in (10, 110, 210)],
        "kind": "aircraft", "direction": [1, -1, 1], "speed": 5.0,
        "angle": [2.0, -1.0, 4.0]})
    ns = [(t0 + pd.Timedelta(seconds=s)).value for s in (1, 101, 201)]
    events = pd.DataFrame({"t_start": ns, "t_end": [n + 5 * 10**9 for n in ns],
                           "direction": [1, -1, 1], "speed": 5.0,
                           "angle": [1.5, -1.5, float("nan")]})
    f = evaluation.evaluate(events, log)
    assert f["angle_mae_deg"] == pytest.approx(0.5)
    assert f["angle_zero_mae_deg"] == pytest.approx(1.5)          # |2| and |-1|
    assert f["angle_zero_mae_all_deg"] == pytest.approx(7.0 / 3)  # and |4|
    assert "angle_zero_mae_deg" in evaluation.text(f)


def test_killed_run_resumes_to_the_same_store(prefect_api, tmp_path):
    """SIGKILL of `cavebank inverse run` mid-run, then a rerun: the store an
    uninterrupted run writes."""
    import os
    import subprocess
    import sys

    import pandas as pd

    from tests.conftest import run_and_kill

    archive_url, _ = demo_world_archive(tmp_path, "killed", 5, (10, 14))
    ref = str(tmp_path / "ref.zarr")
    run_all(archive_url, ref)
    out = str(tmp_path / "killed.zarr")
    cmd = [sys.executable, "-m", "cavebank.cli", "inverse", "run", "--archive", archive_url,
           "--events", out]
    env = {**os.environ, "PREFECT_API_URL": prefect_api, "DO_NOT_TRACK": "1"}
    run_and_kill(cmd, env, lambda: len(eventstore.days(out)), 1)
    done = len(eventstore.days(out))
    assert 1 <= done < 5, "the run was not killed mid-run"
    rerun = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert_same_store(out, ref)
    pd.testing.assert_frame_equal(eventstore.read_events(out), eventstore.read_events(ref))
