"""The historical world: dipole physics by hand, sensor errors, sparse irregular sampling,
and the traffic model."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.readings.archive import UNKNOWN_TYPE
from cavebank.scene.field import Layout
from cavebank.world.generation import (
    dipole_field,
    generate_day,
    load_world,
    measure,
    sensor_errors,
    temperature_anomaly,
)
from cavebank.world.traffic import schedule_day
from tests.conftest import ROOT

DEMO = ROOT / "catalog" / "worlds" / "demo.yaml"
vec = st.tuples(*[st.floats(-5, 5, allow_nan=False)] * 3).map(np.array)


def test_dipole_by_hand():
    # m = 1 A m^2 along z, 1 m above it on the axis: 100 nT (3 - 1) = 200 nT along z;
    # 1 m beside it, in the equatorial plane: -100 nT along z
    m = np.array([0.0, 0.0, 1.0])
    assert np.allclose(dipole_field(np.array([0.0, 0.0, 1.0]), m), [0, 0, 200.0])
    assert np.allclose(dipole_field(np.array([1.0, 0.0, 0.0]), m), [0, 0, -100.0])


@settings(max_examples=100, deadline=None)
@given(r=vec.filter(lambda v: np.linalg.norm(v) > 0.1), m=vec)
def test_dipole_falls_off_as_inverse_cube_and_is_even(r, m):
    b = dipole_field(r, m)
    assert np.allclose(dipole_field(2 * r, m), b / 8, rtol=1e-9, atol=1e-12)
    assert np.allclose(dipole_field(-r, m), b, rtol=1e-9, atol=1e-12)
    # linear in the moment
    assert np.allclose(dipole_field(r, 3 * m), 3 * b, rtol=1e-9, atol=1e-9)


def _quiet_world(**sensors):
    w = load_world(DEMO)
    return dataclasses.replace(w, sensors={**w.sensors, "spike_rate_per_day": 0.0, **sensors})


def _with_far_sensor(paper) -> Layout:
    return Layout("paper+far", np.append(paper.sensor_id, "FAR"),
                  np.vstack([paper.xy, [0.0, 300.0]]), np.append(paper.line, "far"), Path("-"))


def test_far_sensor_reads_only_earth_field_and_its_own_errors(objects, paper):
    world = _quiet_world()
    layout = _with_far_sensor(paper)
    readings, _ = generate_day(world, objects, layout, 0)
    far = layout.n_sensors - 1
    mine = readings.sensor == far
    errors = sensor_errors(world, layout.n_sensors)
    midnight = np.datetime64(world.day(0).isoformat(), "ns").astype(np.int64)
    seconds = (readings.time[mine] - midnight) / 1e9
    earth = np.asarray(world.magnetics["earth_field_nT"], float)
    expected = measure(np.broadcast_to(earth, (mine.sum(), layout.n_sensors, 3)), errors,
                       temperature_anomaly(world, 0, seconds))[:, far]
    # a reading's time is its stamp: within the clock error of when it was sampled, the
    # drift moves far less than the noise
    assert np.abs(readings.xyz[mine] - expected).max() < 5 * world.sensors["noise_nT"] + 1.0
    # and with nothing near, it only sends heartbeats (every 60 s, some lost)
    assert 0.97 * 1440 < mine.sum() < 1440 + 30


def test_sensor_errors_are_real_and_fixed(paper):
    world = load_world(DEMO)
    a, b = sensor_errors(world, 121), sensor_errors(world, 121)
    assert np.array_equal(a.gain, b.gain) and np.array_equal(a.rotation, b.rotation)
    assert np.allclose(np.einsum("sij,sik->sjk", a.rotation, a.rotation), np.eye(3))
    assert a.gain.std() > 0.01 and np.abs(a.offset).max() > 100


@pytest.fixture(scope="module")
def demo_day(objects, paper):
    world = load_world(DEMO)
    return world, *generate_day(world, objects, paper, 0)


def test_sampling_is_sparse_and_irregular(demo_day):
    world, readings, log = demo_day
    per_sensor = np.bincount(readings.sensor, minlength=121)
    dense = 86400 * world.sensors["sample_hz"]
    assert per_sensor.max() < 0.01 * dense          # far fewer reports than samples
    assert per_sensor.min() >= 0.95 * 1440          # but at least the heartbeats
    s34 = np.diff(readings.time[readings.sensor == 34]) / 1e9
    assert s34.min() > 0 and s34.std() > s34.mean()  # irregular: bursts and long gaps
    assert len(np.unique(np.round(s34, 3))) > 100
    # two neighbouring sensors never share a timestamp
    a = readings.time[readings.sensor == 34]
    b = readings.time[readings.sensor == 35]
    assert np.intersect1d(a, b).size == 0
    assert np.all(np.diff(readings.time) >= 0)       # the day is sorted by time


def test_a_crossing_makes_the_sensors_it_passes_report(demo_day):
    world, readings, log = demo_day
    m = log.iloc[len(log) // 2]
    lo, hi = (np.int64(pd_ts.value) for pd_ts in (m.t_enter, m.t_exit))
    during = (readings.time >= lo) & (readings.time <= hi)
    rate_during = during.sum() / ((hi - lo) / 1e9)
    rate_day = len(readings.time) / 86400
    assert rate_during > 20 * rate_day


def test_readings_are_earth_field_magnitude(demo_day):
    _, readings, _ = demo_day
    total = np.linalg.norm(readings.xyz, axis=1)
    assert 40_000 < np.median(total) < 56_000         # |B_earth| = 48 uT, with errors


def test_traffic_is_deterministic_and_realistic(objects):
    world = load_world(ROOT / "catalog" / "worlds" / "default.yaml")
    days = [schedule_day(world.traffic, objects, i, i % 7, world.seed) for i in range(60)]
    again = schedule_day(world.traffic, objects, 5, 5 % 7, world.seed)
    assert again == days[5]
    counts = [len(d) for d in days]
    assert 30 <= np.mean(counts) <= 80 and min(counts) >= 10
    moves = [m for d in days for m in d]
    types = [m.object_type for m in moves]
    kinds = {objects[t].kind for t in types}
    assert kinds == {"aircraft", "vehicle"}
    share = max(types.count(t) for t in set(types)) / len(types)
    assert share > 0.04                                # skewed: B738 / A320 dominate
    assert len({t for t in types if objects[t].kind == "aircraft"}) > 60   # rare ones occur
    assert {m.direction for m in moves} == {1, -1}
    assert any(m.towed_by == "TUG" for m in moves)
    assert any(m.stop_at is not None for m in moves)
    gaps = [b.t_cross - a.t_cross for d in days for a, b in zip(d, d[1:], strict=False)]
    assert min(gaps) < 20                              # objects close in time
    assert 0.03 < np.mean([not m.label_known for m in moves]) < 0.15


def test_movement_log_like_an_airport(demo_day, objects):
    _, _, log = demo_day
    assert list(log.columns)[:4] == ["movement_id", "t_enter", "t_exit", "object"]
    assert (log.t_exit > log.t_enter).all()
    unknown = log.object == UNKNOWN_TYPE
    assert log.loc[unknown, "arc"].isna().all()
    known_aircraft = ~unknown & (log.kind == "aircraft")
    assert (log.loc[known_aircraft, "arc"] == [objects[t].arc
                                              for t in log.loc[known_aircraft, "object"]]).all()
    assert log.speed.between(0.3, 15).all()
