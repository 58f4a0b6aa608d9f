"""The matching-evidence model: its features by hand, maximum likelihood on data drawn
from a known conditional logit, and its fallbacks."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.identify import evidence

INF = np.inf


def test_features_by_hand():
    d = np.array([[10.0, 12.0, INF], [INF, INF, INF], [20.0, 5.0, 5.0]])
    finite, x = evidence.features(d)
    assert finite.tolist() == [[True, True, False], [False] * 3, [True, True, True]]
    np.testing.assert_allclose(x[..., 0], [[0, 0.2, 0], [0, 0, 0], [3.0, 0, 0]])
    np.testing.assert_allclose(x[..., 1], np.sqrt(x[..., 0]))
    # ranks among the held classes, ties in class order: row 2 is (2, 0, 1)
    np.testing.assert_allclose(x[..., 2], np.log1p([[0, 1, 0], [0, 0, 0], [2, 0, 1]]))


def test_votes_feature_by_hand_and_the_model_asks_for_what_it_was_fit_with():
    d = np.array([[10.0, 12.0, INF], [20.0, 5.0, 5.0]])
    v = np.array([[3.0, 0.0, 0.0], [1.0, 7.0, 2.0]])
    finite, x = evidence.features(d, v)
    np.testing.assert_allclose(x[..., 3], np.log1p([[3, 0, 0], [1, 7, 2]]))
    np.testing.assert_array_equal(x[..., :3], evidence.features(d)[1])
    m = evidence.fit(d, np.array([0, 1]), 3, votes=v)
    assert m.voted and m.weights.size == 4
    with pytest.raises(ValueError, match="give them too"):
        m.log_proba(d)
    with pytest.raises(ValueError, match="give them no votes"):
        evidence.fit(d, np.array([0, 1]), 3).log_proba(d, v)
    # with no usable event: the raw nearest class, the votes weighted 0
    raw = evidence.fit(d, np.array([-1, -1]), 3, votes=v)
    assert raw.weights.tolist() == [0.0, 0.0, 1.0, 0.0]
    np.testing.assert_array_equal(raw.log_proba(d, v), evidence.fit(
        d, np.array([-1, -1]), 3).log_proba(d))


def _loglik(model: evidence.MatchingEvidence, d: np.ndarray, y: np.ndarray) -> float:
    return float(model.log_proba(d)[np.arange(len(y)), y].mean())


def _draw(rng: np.random.Generator, n: int, bias: np.ndarray, w: np.ndarray):
    k = bias.size
    d = 100 + rng.random((n, k)) * 40
    d[rng.random((n, k)) < 0.2] = INF                     # classes outside H_red
    d[np.arange(n), rng.integers(0, k, n)] = 100 + rng.random(n) * 40   # one at least
    truth = evidence.MatchingEvidence(bias, w, 0)
    p = np.exp(truth.log_proba(d))
    y = np.array([rng.choice(k, p=row) for row in p])
    return d, y, truth


def test_fit_recovers_a_known_model_and_beats_it_on_its_data():
    rng = np.random.default_rng(1)
    bias, w = np.array([0.0, 1.0, -1.0, 0.5]), np.array([4.0, 2.0, 0.5])
    d, y, truth = _draw(rng, 20_000, bias, w)
    fitted = evidence.fit(d, y, 4, l2=0.0)
    assert fitted.n_fit == int((np.isfinite(d).sum(1) >= 2).sum())
    # maximum likelihood: no worse than the generating model on the events it was fit on
    keep = np.isfinite(d).sum(1) >= 2
    assert _loglik(fitted, d[keep], y[keep]) >= _loglik(truth, d[keep], y[keep]) - 1e-9
    np.testing.assert_allclose(fitted.bias - fitted.bias[0], bias - bias[0], atol=0.1)
    # the excess and its square root are nearly collinear: compare what they predict
    gap = np.abs(np.exp(fitted.log_proba(d)) - np.exp(truth.log_proba(d)))
    assert gap.mean() < 0.01 and gap.max() < 0.1


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 6))
def test_probabilities_are_a_distribution_over_h_red(seed, k):
    rng = np.random.default_rng(seed)
    d, y, _ = _draw(rng, 200, rng.normal(size=k), np.abs(rng.normal(size=3)))
    m = evidence.fit(d, y, k)
    p = np.exp(m.log_proba(d))
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    assert (p[~np.isfinite(d)] == 0).all()


def test_without_usable_events_it_is_the_nearest_class():
    d = np.array([[7.0, 3.0, INF], [INF, INF, INF]])
    m = evidence.fit(d, np.array([-1, 0]), 3)     # no truth inside an H_red of 2 classes
    assert m.n_fit == 0
    lp = m.log_proba(d)
    assert np.argmax(lp[0]) == 1 and np.isneginf(lp[1]).all()


def test_a_class_never_true_keeps_bias_zero():
    """A class that is always near but never the true one is not learnt away: its bias
    stays exactly 0, while the seen classes' biases move (here class 2 is the nearest in
    every event and never the answer)."""
    rng = np.random.default_rng(3)
    n = 400
    d = 100 + rng.random((n, 3)) * 40
    d[:, 2] = d[:, :2].min(axis=1) - 5                    # always the nearest
    y = rng.integers(0, 2, n)
    y[rng.random(n) < 0.7] = 0                            # class 0 more often than 1
    m = evidence.fit(d, y, 3)
    assert m.bias[2] == 0.0
    assert m.bias[0] > m.bias[1]
    # without the rule the likelihood would push it down: the same data with one event of
    # class 2 gives it a bias far below the others
    y2 = y.copy()
    y2[0] = 2
    assert evidence.fit(d, y2, 3).bias[2] < min(m.bias[:2]) - 1
