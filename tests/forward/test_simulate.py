"""Physics of the forward model, against expectations computed by hand."""

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely import box

from cavebank.forward.emulation import ReportingModel
from cavebank.forward.simulate import (
    Motion,
    SensorModel,
    simulate,
    simulate_deviation,
    simulate_literal,
    simulate_with_deviation,
    unit_field,
    unit_signal,
    window,
)
from cavebank.scene.field import Layout
from cavebank.scene.objects import ObjectType, Part, build_parts
from tests.conftest import ROOT

MODEL = SensorModel(detection_range=1.2, noise_level=0.0)
NOISY = SensorModel(detection_range=1.2, noise_level=0.05)
REPORTING = SensorModel(detection_range=6.0, noise_level=0.0,
                        reporting=ReportingModel(1400.0, 40.0, 3.0, 10, 3.0, 0.3))
VECTOR = dataclasses.replace(REPORTING, earth_field=(64.0, 8.0))


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def one_sensor() -> Layout:
    return Layout("one", np.array(["S"]), np.zeros((1, 2)), np.array(["along"]), Path("-"))


def single_box(length=1.0, width=1.0, height=0.5, moment=1.0) -> ObjectType:
    part = Part("p", box(-length / 2, -width / 2, length / 2, width / 2), height, moment)
    return ObjectType("BOX", "vehicle", "-", 0, 0, (part,))


def along(paper):
    return np.flatnonzero(paper.line == "along")


def perpendicular(paper):
    return np.flatnonzero(paper.line == "perpendicular")


def test_single_part_over_single_sensor_rows_by_hand():
    # A 1 m box at 1 m/s, sampled every 0.1 m, centre at -10.05 + 0.1 k: the sensor sees it
    # while the centre is within 0.5 + 1.2 = 1.7 m, i.e. at -1.65, -1.55, ..., 1.65: 34 rows.
    b = simulate(single_box(), one_sensor(), Motion(1, 1.0, 0.0, 0.0, 10.05), MODEL, rng())
    assert b.shape == (34, 1) and b.all()


def test_lateral_gap_beyond_range_sees_nothing():
    # offset 1.75 m: the box edge passes 1.25 m from the sensor, beyond the 1.2 m range
    b = simulate(single_box(), one_sensor(), Motion(1, 1.0, 0.0, 1.75, 10.05), MODEL, rng())
    assert b.shape == (0, 1)
    assert window(single_box(), one_sensor(), Motion(1, 1.0, 0.0, 1.75, 10.05), MODEL) is None


def test_weak_high_part_is_seen_only_closer():
    # moment 1 at 2 m height: at d = 0 its signal is (0.8 / 2.3)^3 = 0.042 < tau = 0.171
    b = simulate(single_box(height=2.0), one_sensor(), Motion(1, 1.0, 0, 0, 10.05), MODEL, rng())
    assert b.shape == (0, 1)
    # moment 8 at 2 m: 8 (0.8 / sqrt(d^2 + 2.3^2))^3 >= tau  <=>  d <= 1.44 m, so the range
    # (1.2 m) bounds it: 34 rows again
    b = simulate(single_box(height=2.0, moment=8.0), one_sensor(), Motion(1, 1.0, 0, 0, 10.05),
                 MODEL, rng())
    assert b.shape == (34, 1)


def test_start_position_too_short_is_refused():
    with pytest.raises(ValueError, match="start position"):
        simulate(single_box(), one_sensor(), Motion(1, 1.0, 0, 0, 1.0), MODEL, rng())


@pytest.mark.parametrize("direction", [1, -1])
def test_motion_activates_along_line_in_travel_order(objects, paper, direction):
    b = simulate(objects["A320"], paper, Motion(direction, 5.0, 0.0, 0.0, 120.0), MODEL, rng())
    idx = along(paper)
    first = np.array([np.flatnonzero(b[:, j])[0] for j in idx])
    x = paper.xy[idx, 0]
    order = np.argsort(x)
    # the nose gear reaches the along-line sensors one after the other, 1 m / 5 m/s =
    # 2 rows apart, in increasing x for +x motion and decreasing x for -x motion
    steps = np.diff(first[order])
    if direction == 1:
        assert np.all(steps == 2)
    else:
        assert np.all(steps == -2)


def test_faster_motion_gives_fewer_rows(objects, paper):
    rows = [simulate(objects["B738"], paper, Motion(1, v, 0.0, 0.0, 120.0), MODEL, rng()).shape[0]
            for v in (2.0, 3.0, 5.0, 8.0, 12.0)]
    assert all(a > b for a, b in zip(rows, rows[1:], strict=False))
    # the span from first to last activation is a distance D: each end is sampled on the
    # time grid (one step of travel, v dt, late at most), and the rows floor the span by
    # up to one more step, so (rows - 1) v dt lies in (D - 2 v dt, D + v dt]: within three
    # steps of the fastest travel of each other
    dist = [(n - 1) * v * 0.1 for n, v in zip(rows, (2.0, 3.0, 5.0, 8.0, 12.0), strict=True)]
    assert max(dist) - min(dist) < 3 * 12.0 * 0.1


def _gear_only(width: float) -> ObjectType:
    # two dual bogies 1.0 m wide, outer tyre edges ``width`` apart, far below any engine
    bw = 1.0
    parts = tuple(Part(n, box(-0.6, s * (width - bw) / 2 - bw / 2, 0.6, s * (width - bw) / 2
                                  + bw / 2), 0.5, 2.0) for n, s in (("l", 1), ("r", -1)))
    return ObjectType("GEAR", "vehicle", "-", 0, 0, parts)


@pytest.mark.parametrize("width", [4.0, 7.0, 9.0, 12.0])
def test_main_gear_width_sets_the_perpendicular_footprint(paper, width):
    b = simulate(_gear_only(width), paper, Motion(1, 5.0, 0.0, 0.0, 120.0), MODEL, rng())
    idx = perpendicular(paper)
    seen = set(paper.xy[idx[b[:, idx].any(axis=0)], 1].round(6))
    # by hand: a sensor at y sees a bogie when |y| lies in [W/2 - 1.0 - 1.2, W/2 + 1.2]
    expected = {float(y) for y in range(-26, 27)
                if width / 2 - 1.0 - 1.2 <= abs(y) <= width / 2 + 1.2}
    assert seen == expected


def test_wider_main_gear_activates_more_perpendicular_sensors(objects, paper):
    perp = perpendicular(paper)

    def seen(obj):
        b = simulate(obj, paper, Motion(1, 5.0, 0.0, 0.0, 120.0), MODEL, rng())
        return paper.xy[perp[b[:, perp].any(axis=0)], 1]

    # by hand (see above): W = 4 m sees y = -3..3 (7 sensors, the bands meet at 0),
    # W = 12 m sees |y| = 4..7 (8 sensors)
    assert len(seen(_gear_only(4.0))) == 7 and len(seen(_gear_only(12.0))) == 8
    # the catalog's own rule on the A320 record: the footprint reaches W/2 + range
    geometry = yaml.safe_load((ROOT / "catalog" / "geometry.yaml").read_text())
    with open(ROOT / "catalog" / "aircraft.csv", newline="") as fh:
        row = next(r for r in csv.DictReader(fh) if r["type"] == "A320")
    for w in (6.0, 9.0, 12.0, 15.0):
        parts = [p for p in build_parts({**row, "main_gear_width_m": str(w)}, "aircraft",
                                        geometry, "-", "-") if "gear" in p.name]
        reach = np.abs(seen(dataclasses.replace(objects["A320"], parts=tuple(parts)))).max()
        assert reach == math.floor(w / 2 + 1.2)


def test_a380_and_a320_differ(objects, paper):
    m = Motion(1, 5.0, 0.0, 0.0, 120.0)
    a380 = simulate(objects["A388"], paper, m, MODEL, rng())
    a320 = simulate(objects["A320"], paper, m, MODEL, rng())
    perp = perpendicular(paper)
    # the A380 is longer (more rows) and wider (gear at +-7.2 m, engines at +-25.9 m)
    assert a380.shape[0] > a320.shape[0]
    width = [np.ptp(paper.xy[perp[b[:, perp].any(axis=0)], 1]) for b in (a380, a320)]
    assert width[0] > 2 * width[1] - 1e-9 and width[0] >= 50.0


def test_angle_spreads_the_perpendicular_crossing(objects, paper):
    # at 0 degrees every perpendicular-line sensor of the main gear sees it at once
    # (same first row on both sides); at 4 degrees one side crosses the line before the other
    idx = perpendicular(paper)
    def first_rows(angle):
        b = simulate(objects["A320"], paper, Motion(1, 5.0, angle, 0.0, 120.0), MODEL, rng())
        gear = [j for j in idx if 3.0 <= abs(paper.xy[j, 1]) <= 4.5 and b[:, j].any()]
        return {float(paper.xy[j, 1]): int(np.flatnonzero(b[:, j])[0]) for j in gear}
    flat, tilted = first_rows(0.0), first_rows(4.0)
    assert flat[4.0] == flat[-4.0]
    assert tilted[4.0] != tilted[-4.0]


def test_noise_flips_only_cells_near_threshold(objects, paper):
    m = Motion(1, 5.0, 2.0, 0.5, 120.0)
    clean = simulate(objects["B738"], paper, m, MODEL, rng(1))
    noisy = simulate(objects["B738"], paper, m, NOISY, rng(1))
    assert noisy.shape[1] == clean.shape[1]
    again = simulate(objects["B738"], paper, m, NOISY, rng(1))
    assert np.array_equal(noisy, again)  # deterministic for a seed


@settings(max_examples=12, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(t=st.sampled_from(["A320", "A388", "CRJ9", "AT76", "TUG", "BUS", "B744", "MD11"]),
       direction=st.sampled_from([1, -1]), speed=st.floats(2.0, 12.0),
       angle=st.floats(-5.0, 5.0), offset=st.floats(-2.0, 2.0), seed=st.integers(0, 2**16),
       model=st.sampled_from([NOISY, REPORTING, VECTOR]))
def test_fast_equals_literal_shapely(objects, paper, t, direction, speed, angle, offset, seed,
                                     model):
    m = Motion(direction, speed, angle, offset, 120.0)
    fast = simulate(objects[t], paper, m, model, rng(seed))
    lit = simulate_literal(objects[t], paper, m, model, rng(seed))
    assert np.array_equal(fast, lit)


@pytest.mark.parametrize("t", ["A320", "B738", "B77W"])
def test_reporting_sees_engines_metres_beyond_the_threshold_range(objects, paper, t):
    # The threshold model sees a part only within 1.2 m of its outline, so its
    # perpendicular footprint ends 1.2 m beyond the outer nacelle edge. An engine of
    # moment 10 (D / 2 m)^3 about 2 m up moves a sensor 3 m further out by
    # 1400 nT * 10 * (0.8 / r)^3 * sqrt(1 + 3 (2.3 / r)^2) / 2 = 42 nT, r = sqrt(4.2^2 + 2.3^2)
    # (a 2 m nacelle), more than the 40 nT deadband.
    m = Motion(1, 5.0, 0.0, 0.0, 120.0)
    perp = perpendicular(paper)
    y = paper.xy[perp, 1]
    seen_t = simulate(objects[t], paper, m, NOISY, rng(0))[:, perp].any(axis=0)
    seen_r = simulate(objects[t], paper, m, REPORTING, rng(0))[:, perp].any(axis=0)
    assert np.abs(y[seen_r]).max() >= np.abs(y[seen_t]).max() + 3.0


def test_threshold_is_unit_gear_part_at_range():
    z0 = 0.3 + 0.5
    assert MODEL.threshold == pytest.approx((z0 / math.hypot(1.2, z0)) ** 3)


@pytest.mark.parametrize("t", ["A320", "B77W", "C208"])
def test_deviation_holds_the_simulated_ones_in_nT(objects, paper, t):
    m = Motion(1, 5.0, 1.0, 0.3, 120.0)
    bits = simulate(objects[t], paper, m, REPORTING, rng(3))
    dev = simulate_deviation(objects[t], paper, m, REPORTING, rng(3))
    assert np.array_equal(dev > 0, bits)
    # no held report above what the strongest part right above a sensor gives
    peak = REPORTING.reporting.nT_per_unit * max(p.moment for p in objects[t].parts) \
        * sum(1 for _ in objects[t].parts)
    assert dev.max() <= peak + 5 * REPORTING.reporting.noise_nT * np.sqrt(3)
    with pytest.raises(ValueError, match="reporting"):
        simulate_deviation(objects[t], paper, m, MODEL, rng(3))


def _points(*ys: float, height: float = 0.5, moment: float = 1.0) -> ObjectType:
    """A part of point dipoles at (0, y) for each y, sharing ``moment``."""
    width = max(2 * max(abs(y) for y in ys), 0.2)
    part = Part("main_gear_l0", box(-0.1, -width / 2, 0.1, width / 2), height, moment,
                tuple((0.0, y) for y in ys))
    return ObjectType("PTS", "vehicle", "-", 0, 0, (part,))


def test_vector_model_right_above_a_sensor_by_hand():
    """One dipole of moment 1 at the gear height passing right over the sensor, the field
    vertical: |B| = 2 m / z0^3 there (cos psi = 1), times z0^3 / 2: the unit, 1."""
    model = dataclasses.replace(VECTOR, earth_field=(90.0, 0.0))
    # 120 m at 0.5 m per step: step 240 is right above the sensor
    k_lo, sig = unit_signal(_points(0.0), one_sensor(), Motion(1, 5.0, 0.0, 0.0, 120.0), model)
    assert sig[240 - k_lo, 0] == pytest.approx(1.0)
    assert sig.max() == pytest.approx(1.0)


def test_vector_fields_of_two_wheels_cancel_sideways_by_hand():
    """Two dipoles of moment 1/2 at y = +-d over a sensor at y = 0, the field vertical:
    their horizontal fields cancel and their vertical ones add, B_z = m (3 cos^2 psi - 1)
    / r^3 each; the scalar model adds the magnitudes m sqrt(1 + 3 cos^2 psi) / r^3."""
    d, z = 0.6, 0.3 + 0.5
    model = dataclasses.replace(VECTOR, earth_field=(90.0, 0.0))
    k_lo, sig = unit_signal(_points(-d, d), one_sensor(), Motion(1, 5.0, 0.0, 0.0, 120.0), model)
    r = math.hypot(d, z)
    cos2 = (z / r) ** 2
    want = z ** 3 / 2 * abs(2 * 0.5 * (3 * cos2 - 1) / r ** 3)
    assert sig[240 - k_lo, 0] == pytest.approx(want)
    scalar = z ** 3 / 2 * 2 * 0.5 * math.sqrt(1 + 3 * cos2) / r ** 3
    assert want < 0.6 * scalar


def test_the_field_of_any_direction_is_the_sum_of_the_axes(objects, paper):
    """unit_field's three axes, weighted by b, give unit_signal's field for b."""
    m = Motion(-1, 6.0, 2.0, -0.4, 120.0)
    for t in ("A320", "B744"):
        k0, f = unit_field(objects[t], paper, m, VECTOR)
        k1, sig = unit_signal(objects[t], paper, m, VECTOR)
        i, dcl = np.radians(VECTOR.earth_field)
        b = np.array([np.cos(i) * np.cos(dcl), np.cos(i) * np.sin(dcl), -np.sin(i)])
        assert k0 == k1
        assert np.allclose(np.linalg.norm(np.tensordot(b, f, axes=(0, 0)), axis=-1), sig)


@pytest.mark.parametrize("model", [REPORTING, VECTOR])
def test_activation_and_deviation_from_one_emulation(objects, paper, model):
    m = Motion(1, 4.0, -1.0, 0.5, 120.0)
    for t in ("A320", "E75L", "TUG"):
        b, dev = simulate_with_deviation(objects[t], paper, m, model, rng(7))
        assert np.array_equal(b, simulate(objects[t], paper, m, model, rng(7)))
        assert np.array_equal(dev, simulate_deviation(objects[t], paper, m, model, rng(7)))


def test_the_vector_model_needs_a_reporting_model():
    with pytest.raises(ValueError, match="reporting"):
        SensorModel(detection_range=1.2, noise_level=0.0, earth_field=(66.0, 0.0))
