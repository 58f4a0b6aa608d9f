"""The motion vector and H_real's scenarios."""

import math

import numpy as np
import pytest

from cavebank.forward.hypotheses import RealHypothesis
from cavebank.inverse.motion import (
    MOMENT_Z_SIGN,
    estimate_motion,
    lateral_from_phase,
    pass_integral,
    pass_phase,
)
from cavebank.settings import MotionRules

CFG = MotionRules(min_along_sensors=6, min_kendall_tau=0.8, max_angle_ci_deg=4.0,
                  dipole_height_m=0.8, nose_half_spacing_m=0.3, pass_search_m=2.5,
                  pass_window_m=3.0, weight_ref_nT_m=300.0)
X = np.arange(-30.0, 31.0, 2.0)


@pytest.mark.parametrize("direction,speed", [(1, 5.0), (-1, 2.5), (1, 11.0)])
def test_direction_and_speed_from_onsets(direction, speed):
    onset = (direction * X + 30) / speed            # the front reaches x at this time
    rng = np.random.default_rng(0)
    onset[::7] += rng.uniform(-2, 2, onset[::7].size)  # a few outliers
    m = estimate_motion(X, onset, np.full(X.size, np.nan), CFG)
    assert m.direction == direction and m.speed == pytest.approx(speed, rel=0.02)


@pytest.mark.parametrize("direction", [1, -1])
def test_angle_by_hand(direction):
    # the nose gear's path y = 0.4 + x tan(3 deg), whichever way it goes
    lateral = 0.4 + X * math.tan(math.radians(3.0))
    m = estimate_motion(X, (direction * X + 30) / 5.0, lateral, CFG)
    assert m.angle == pytest.approx(3.0, abs=1e-6) and m.direction == direction


def test_unknown_when_onsets_are_not_ordered():
    rng = np.random.default_rng(1)
    m = estimate_motion(X, rng.permutation(X.size).astype(float), np.full(X.size, np.nan), CFG)
    assert m.direction == 0 and math.isnan(m.speed) and not m.known
    assert not estimate_motion(X[:3], X[:3], np.zeros(3), CFG).known


def _nose_pass(x_s, y_path, direction, h=0.8, delta=0.3, window=3.0, speed=5.0):
    """(Y, Z) nT m of a twin nose gear (3 A m^2 per wheel along the Earth's field of the
    default world) passing the sensor at (x_s, 0) with its path at lateral y_path there,
    by the literal dipole formula B = 100 (3 (m.r) r / d^2 - m) / d^3, sampled at 100 Hz
    and integrated (held) over +- window m of travel around the strongest sample."""
    b = np.array([19000.0, 1500.0, -44000.0])
    m = 3.0 * b / np.linalg.norm(b)
    t = np.arange(-4.0, 4.0, 0.01)
    a = direction * speed * t                       # along-track, 0 abeam the sensor
    field = np.zeros((t.size, 3))
    for dy in (-delta, delta):
        r = np.column_stack([-a, np.full(t.size, -(y_path + dy)), np.full(t.size, -h)])
        d = np.linalg.norm(r, axis=1)[:, None]
        field += 100.0 * (3 * (r @ m)[:, None] * r / d**2 - m) / d**3
    peak = int(np.argmax(np.linalg.norm(field[:, 1:], axis=1)))
    return pass_integral(t, field[:, 1:], t[peak], window / speed) * speed


@pytest.mark.parametrize("direction,angle,offset", [(1, 3.0, 0.3), (-1, 3.0, 0.3),
                                                    (1, -2.5, -0.4), (-1, 1.0, 0.8)])
def test_angle_of_a_synthetic_dipole_path(direction, angle, offset):
    # the path y = offset + x tan(angle) runs out to |y| = 1.9 m, beyond sqrt(2) h where
    # the closest-approach ratio B_y / B_z changes sign
    x = np.arange(-30.0, 31.0, 1.0)
    y = offset + x * math.tan(math.radians(angle))
    yz = np.array([_nose_pass(xi, yi, direction) for xi, yi in zip(x, y, strict=True)])
    phase = np.arctan2(MOMENT_Z_SIGN * yz[:, 0], MOMENT_Z_SIGN * yz[:, 1])
    lateral = lateral_from_phase(phase, CFG)
    assert np.allclose(lateral, y, atol=0.12)
    weight = np.minimum(1.0, np.hypot(yz[:, 0], yz[:, 1]) / CFG.weight_ref_nT_m)
    m = estimate_motion(x, (direction * x + 30) / 5.0, lateral, CFG, weight)
    assert m.direction == direction and m.angle == pytest.approx(angle, abs=0.05)


def test_phase_of_a_single_wheel_by_hand():
    # one wheel, the whole pass: Y / Z = 2 h rho / (h^2 - rho^2), so phi = 2 atan(rho / h)
    rho = np.linspace(-3.0, 3.0, 13)
    got = pass_phase(rho, 0.8, 0.0, 1e6)
    assert np.allclose(got, 2 * np.arctan(rho / 0.8), atol=1e-6)


def test_a_pair_of_wheels_reads_nearer_the_line():
    # the pair at rho +- 0.3 m has a smaller phase than one wheel at rho, and the phase
    # is increasing over +- 4 m (its inverse is unique)
    rho = np.linspace(-4.0, 4.0, 801)
    pair, single = pass_phase(rho, 0.8, 0.3, 3.0), pass_phase(rho, 0.8, 0.0, 3.0)
    assert np.all(np.diff(np.unwrap(pair)) > 0)
    assert np.all(np.abs(pair[rho > 0]) < np.abs(single[rho > 0]))
    cfg = CFG.model_copy(update={"nose_half_spacing_m": 0.3})
    assert np.allclose(lateral_from_phase(pair[100:-100], cfg), rho[100:-100], atol=1e-3)


def test_pass_integral_holds_each_report():
    # reports 0 at t=0, 10 at t=1, 20 at t=2; over [0.5, 2.5]: 0*0.5 + 10*1 + 20*0.5
    t = np.array([0.0, 1.0, 2.0])
    dev = np.array([[0.0], [10.0], [20.0]])
    assert pass_integral(t, dev, 1.5, 1.0)[0] == pytest.approx(20.0)
    # nothing before the first report: over [-1, 1.5] only 0*1 + 10*0.5
    assert pass_integral(t, dev, 0.25, 1.25)[0] == pytest.approx(5.0)


def test_angle_unknown_with_too_few_lateral_positions():
    lateral = np.full(X.size, np.nan)
    lateral[:5] = 0.1 * X[:5]
    m = estimate_motion(X, (X + 30) / 5.0, lateral, CFG)
    assert m.known and math.isnan(m.angle)
    # weight 0 counts as missing
    m = estimate_motion(X, (X + 30) / 5.0, 0.05 * X, CFG, np.where(X < -20, 1.0, 0.0))
    assert m.known and math.isnan(m.angle)


def test_faint_outliers_weigh_less():
    lateral = 0.2 + X * math.tan(math.radians(-2.0))
    w = np.ones(X.size)
    lateral[::5] = -lateral[::5]                    # the wrong wheel, a faint pass
    w[::5] = 0.05
    m = estimate_motion(X, (30 - X) / 4.0, lateral, CFG, w)
    assert m.direction == -1 and m.angle == pytest.approx(-2.0, abs=0.05)


@pytest.mark.parametrize("cls,direction,speed,scenario", [
    ("A320", 1, 5.0, "i"), ("A320", 0, float("nan"), "ii"), (None, -1, 3.0, "iii"),
    (None, 0, float("nan"), "iv"), ("A320", 1, float("nan"), "ii")])
def test_real_hypothesis_scenarios(cls, direction, speed, scenario):
    h = RealHypothesis.from_estimates(cls, direction, speed, float("nan"))
    assert h.scenario == scenario and h.angle is None
