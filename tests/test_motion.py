"""The motion vector and H_real's scenarios."""

import math

import numpy as np
import pytest

from cavebank.hypotheses import RealHypothesis
from cavebank.motion import estimate_motion

CFG = {"min_along_sensors": 6, "min_kendall_tau": 0.8, "max_angle_ci_deg": 8.0,
       "min_perp_sensors": 4}
X = np.arange(-30.0, 31.0, 2.0)


@pytest.mark.parametrize("direction,speed", [(1, 5.0), (-1, 2.5), (1, 11.0)])
def test_direction_and_speed_from_onsets(direction, speed):
    onset = (direction * X + 30) / speed            # the front reaches x at this time
    rng = np.random.default_rng(0)
    onset[::7] += rng.uniform(-2, 2, onset[::7].size)  # a few outliers
    m = estimate_motion(X, onset, np.zeros(0), np.zeros(0), CFG)
    assert m.direction == direction and m.speed == pytest.approx(speed, rel=0.02)


def test_angle_by_hand():
    # dir +1 at 5 m/s, 3 degrees: the main gear crosses x = 0 at t = (y tan a) / v
    y = np.arange(-6.0, 7.0)
    last = 10 + y * math.tan(math.radians(3.0)) / 5.0
    m = estimate_motion(X, (X + 30) / 5.0, y, last, CFG)
    assert m.angle == pytest.approx(3.0, abs=1e-6)


def test_unknown_when_onsets_are_not_ordered():
    rng = np.random.default_rng(1)
    m = estimate_motion(X, rng.permutation(X.size).astype(float), np.zeros(0), np.zeros(0),
                        CFG)
    assert m.direction == 0 and math.isnan(m.speed) and not m.known
    assert not estimate_motion(X[:3], X[:3], np.zeros(0), np.zeros(0), CFG).known


@pytest.mark.parametrize("cls,direction,speed,scenario", [
    ("A320", 1, 5.0, "i"), ("A320", 0, float("nan"), "ii"), (None, -1, 3.0, "iii"),
    (None, 0, float("nan"), "iv"), ("A320", 1, float("nan"), "ii")])
def test_real_hypothesis_scenarios(cls, direction, speed, scenario):
    h = RealHypothesis.from_estimates(cls, direction, speed, float("nan"))
    assert h.scenario == scenario and h.angle is None
