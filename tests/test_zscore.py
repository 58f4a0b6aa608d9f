"""The smoothed z-score: the compiled loop against the literal published loop, and by hand."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cavebank.zscore import ZScoreStream, smoothed_zscore, smoothed_zscore_reference

floats = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
series = st.one_of(
    arrays(np.float64, st.integers(0, 120), elements=floats),
    arrays(np.float64, st.integers(0, 120), elements=st.sampled_from([0.0, 1.0, 5.0, -3.0])),
    arrays(np.float64, st.integers(0, 60),
           elements=st.floats(allow_nan=True, allow_infinity=True)),
)


@settings(max_examples=400, deadline=None)
@given(y=series, lag=st.integers(1, 30), threshold=st.floats(0.0, 10.0),
       influence=st.floats(0.0, 1.0))
def test_fast_equals_literal_loop(y, lag, threshold, influence):
    fast = smoothed_zscore(y, lag, threshold, influence)
    ref = smoothed_zscore_reference(y, lag, threshold, influence)
    assert fast.dtype == np.int8 and np.array_equal(fast, ref)


def test_by_hand():
    # window [1, 2, 1, 2] (lag 4): mean 1.5, population std 0.5; threshold 2 -> band 1..
    # |10 - 1.5| = 8.5 > 1 -> +1; then influence 0 keeps 2 (the last filtered) in the window
    y = np.array([1, 2, 1, 2, 10, 1.5, -5], dtype=float)
    assert smoothed_zscore(y, 4, 2.0, 0.0).tolist() == [0, 0, 0, 0, 1, 0, -1]
    # the first lag samples never signal, whatever they are
    assert smoothed_zscore(np.array([0, 100, 0, 1.0]), 3, 0.1, 0.0).tolist()[:3] == [0, 0, 0]
    assert smoothed_zscore(np.array([1.0, 2.0]), 5, 1.0, 0.0).tolist() == [0, 0]


@pytest.mark.parametrize("n", [0, 1, 7])
def test_short_series_have_no_signal(n):
    assert not smoothed_zscore(np.arange(n, dtype=float), 8, 1.0, 0.5).any()


@settings(max_examples=300, deadline=None)
@given(y=series, lag=st.integers(1, 30), threshold=st.floats(0.0, 10.0),
       influence=st.floats(0.0, 1.0), cuts=st.lists(st.integers(0, 120), max_size=6),
       restart=st.booleans())
def test_fed_in_pieces_equals_the_whole_series(y, lag, threshold, influence, cuts, restart):
    """Any split of the series into pieces (empty ones included), and a state that goes
    through JSON between pieces (a restart), gives the whole series' signals bit for
    bit."""
    stream = ZScoreStream(lag, threshold, influence)
    pieces, start = [], 0
    for c in sorted(min(c, y.size) for c in cuts) + [y.size]:
        pieces.append(stream.push(y[start:c]))
        start = c
        if restart:
            stream = ZScoreStream.from_dict(json.loads(json.dumps(stream.to_dict())))
    got = np.concatenate(pieces) if pieces else np.zeros(0, np.int8)
    assert got.dtype == np.int8
    assert np.array_equal(got, smoothed_zscore(y, lag, threshold, influence))
    assert stream.n_seen == y.size
