"""The per-class share against hand-made cases and its definition."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.shares import per_class_share


def test_the_per_class_share_by_hand():
    """Class a: 3 of 4 events hit; class b: 0 of 1; c: 1 of 1. The plain share is 4/6,
    the per-class one (3/4 + 0 + 1) / 3; no events give NaN."""
    hit = np.array([1, 1, 0, 1, 0, 1], bool)
    truth = np.array(["a", "a", "a", "a", "b", "c"])
    assert per_class_share(hit, truth) == (0.75 + 0.0 + 1.0) / 3
    assert np.isnan(per_class_share(np.array([], bool), np.array([], str)))


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.sampled_from("abcde")), min_size=1, max_size=40))
def test_the_per_class_share_is_the_mean_of_each_class_share(events):
    """Against its definition, class by class; and equal to the plain share when every
    class has as many events."""
    hit = np.array([h for h, _ in events], bool)
    truth = np.array([c for _, c in events])
    classes = sorted(set(truth.tolist()))
    expect = sum(hit[truth == c].mean() for c in classes) / len(classes)
    assert per_class_share(hit, truth) == pytest.approx(expect)
    doubled = per_class_share(np.concatenate([hit, hit]), np.concatenate([truth, truth]))
    assert doubled == pytest.approx(expect)
    even = np.repeat(np.array(classes), 2)
    flags = np.resize(hit, even.size)
    assert per_class_share(flags, even) == pytest.approx(flags.mean())
