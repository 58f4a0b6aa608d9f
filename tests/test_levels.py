"""Thermometer-coded levels (cavebank.levels): the coded Hamming distance is the L1
distance of the levels, and sdist over the planes is the smallest L1 distance over the
time shifts, both against a literal computation on the levels themselves."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.levels import thermometer
from cavebank.match.sdist import sdist

LEVELS = (100.0, 300.0, 1000.0)


def level_of(active: np.ndarray, dev: np.ndarray) -> np.ndarray:
    """The literal level: 0 quiet, else 1 + the thresholds the deviation exceeds."""
    return np.where(active, 1 + sum((dev > t).astype(int) for t in LEVELS), 0)


def test_by_hand():
    active = np.array([[True, False], [True, True]])
    dev = np.array([[50.0, 900.0], [350.0, 5000.0]])
    code = thermometer(active, dev, (100.0, 300.0))
    # plane 0: active; plane 1: active & > 100; plane 2: active & > 300
    assert code.tolist() == [[1, 0, 0, 0, 0, 0], [1, 1, 1, 1, 1, 1]]
    assert thermometer(active, dev, ()) is active


def matrices(rows: int, cols: int):
    return st.tuples(
        st.lists(st.booleans(), min_size=rows * cols, max_size=rows * cols),
        st.lists(st.floats(0.0, 3000.0), min_size=rows * cols, max_size=rows * cols))


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 6), st.integers(1, 6), st.integers(1, 4), st.data())
def test_sdist_of_codes_is_the_smallest_l1_of_levels(n_a, n_b, cols, data):
    (a, da), (b, db) = data.draw(matrices(n_a, cols)), data.draw(matrices(n_b, cols))
    a, b = np.array(a).reshape(n_a, cols), np.array(b).reshape(n_b, cols)
    da, db = np.array(da).reshape(n_a, cols), np.array(db).reshape(n_b, cols)
    la, lb = level_of(a, da), level_of(b, db)
    short, long = (la, lb) if n_a <= n_b else (lb, la)
    # the paper's full-length definition on the levels: the short matrix slides along
    # the long one, the L1 distance of the facing rows, the smallest over the shifts
    expected = min(np.abs(long[o:o + len(short)] - short).sum()
                   for o in range(len(long) - len(short) + 1))
    ca, cb = thermometer(a, da, LEVELS), thermometer(b, db, LEVELS)
    assert ca.shape == (n_a, cols * (1 + len(LEVELS)))
    assert sdist(ca, cb) == expected
    if n_a == n_b:
        assert (ca != cb).sum() == np.abs(la - lb).sum()


def test_bad_input():
    with pytest.raises(ValueError, match="positive increasing"):
        thermometer(np.zeros((1, 1), bool), np.zeros((1, 1)), (300.0, 100.0))
    with pytest.raises(ValueError, match="positive increasing"):
        thermometer(np.zeros((1, 1), bool), np.zeros((1, 1)), (0.0, 100.0))
    with pytest.raises(ValueError, match="shape"):
        thermometer(np.zeros((1, 2), bool), np.zeros((1, 1)), (100.0,))
