"""The day bootstrap (cavebank.report.bootstrap) against its literal twin and cases
worked by hand."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.classify.metrics import weighted_prf
from cavebank.report.bootstrap import (
    _draws,
    day_bootstrap,
    day_bootstrap_literal,
    interval,
    share_bootstrap,
)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**16), n=st.integers(1, 60), k=st.integers(1, 4),
       n_days=st.integers(1, 6))
def test_counts_equal_the_literal_replicates(seed, n, k, n_days):
    rng = np.random.default_rng(seed)
    classes = np.array(list("ABCD"[:k]))
    truth, a, b = (classes[rng.integers(0, k, n)] for _ in range(3))
    days = rng.integers(0, n_days, n)
    fast = day_bootstrap(truth, a, b, days, 50, seed)
    assert fast == pytest.approx(day_bootstrap_literal(truth, a, b, days, 50, seed), abs=1e-12)


def test_identical_answers_gain_nothing_and_a_perfect_one_gains_its_gap():
    truth = np.array(["A", "B", "A", "B", "C", "A"])
    days = np.array([1, 1, 2, 2, 3, 3])
    same = day_bootstrap(truth, truth, truth, days, 200)
    assert (same == 0).all()
    wrong = np.array(["B", "A", "A", "B", "A", "C"])
    gains = day_bootstrap(truth, truth, wrong, days, 500)
    # F1(truth) = 1 on every replicate: each gain is 1 - F1(wrong) of that replicate,
    # 0 where only day 2 (answered right by both) was drawn
    assert (gains >= 0).all() and gains.max() <= 1.0
    assert (gains == 0).any() and (gains > 0).mean() > 0.9
    lo, hi = interval(gains)
    full = 1 - weighted_prf(truth, wrong)[2]
    assert lo <= full <= hi


def test_the_interval_is_the_percentiles():
    gains = np.arange(1001) / 1000.0
    assert interval(gains) == pytest.approx((0.025, 0.975))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**16), n=st.integers(1, 60), n_days=st.integers(1, 6))
def test_share_gains_equal_the_literal_replicates(seed, n, n_days):
    rng = np.random.default_rng(seed)
    a, b = rng.random(n) < 0.5, rng.random(n) < 0.4
    days = rng.integers(0, n_days, n)
    labels = np.unique(days)
    literal = []
    for counts in _draws(labels.size, 50, seed):     # each drawn day's events, as drawn
        idx = np.concatenate([np.tile(np.flatnonzero(days == d), c)
                              for d, c in zip(labels, counts, strict=True) if c])
        literal.append(a[idx].mean() - b[idx].mean())
    assert share_bootstrap(a, b, days, 50, seed) == pytest.approx(literal, abs=1e-12)


def test_share_gains_by_hand():
    # day 1: a hits both, b neither; day 2: both hit one of two
    a, b = np.array([1, 1, 1, 0], bool), np.array([0, 0, 1, 0], bool)
    gains = share_bootstrap(a, b, np.array([1, 1, 2, 2]), 400)
    # a replicate of day 1 twice gains 1, of day 2 twice 0, of both days 0.5
    assert set(np.round(gains, 12)) == {0.0, 0.5, 1.0}
    assert (share_bootstrap(a, a, np.array([1, 1, 2, 2]), 50) == 0).all()
