"""The motion vector and H_real's scenarios."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cavebank.hypotheses import RealHypothesis
from cavebank.motion import estimate_motion, lateral_from_ratio

CFG = {"min_along_sensors": 6, "min_kendall_tau": 0.8, "max_angle_ci_deg": 4.0}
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


@given(frac=st.floats(-0.95, 0.95), h=st.floats(0.5, 1.5), m=st.floats(0.5, 50))
def test_lateral_from_the_field_of_a_vertical_dipole(frac, h, m):
    # a dipole pointing down at height h and lateral offset rho above the sensor, within
    # the ratio's range |rho| < sqrt(2) h
    from cavebank.world import dipole_field

    rho = frac * math.sqrt(2) * h
    b = dipole_field(np.array([0.0, -rho, -h]), np.array([0.0, 0.0, -m]))
    assert lateral_from_ratio(b[1] / b[2], h) == pytest.approx(rho, abs=1e-9)


def test_unknown_when_onsets_are_not_ordered():
    rng = np.random.default_rng(1)
    m = estimate_motion(X, rng.permutation(X.size).astype(float), np.full(X.size, np.nan), CFG)
    assert m.direction == 0 and math.isnan(m.speed) and not m.known
    assert not estimate_motion(X[:3], X[:3], np.zeros(3), CFG).known


@pytest.mark.parametrize("cls,direction,speed,scenario", [
    ("A320", 1, 5.0, "i"), ("A320", 0, float("nan"), "ii"), (None, -1, 3.0, "iii"),
    (None, 0, float("nan"), "iv"), ("A320", 1, float("nan"), "ii")])
def test_real_hypothesis_scenarios(cls, direction, speed, scenario):
    h = RealHypothesis.from_estimates(cls, direction, speed, float("nan"))
    assert h.scenario == scenario and h.angle is None
