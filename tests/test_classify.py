"""The classifiers: each learns a separable set, metrics equal scikit-learn's, saved
models round-trip and refuse other events, predictions repeat for a seed."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.metrics import precision_recall_fscore_support

from cavebank import models
from cavebank.classify import MODELS, UNCLASSIFIED
from cavebank.dataset import EventInputs
from cavebank.metrics import weighted_prf


def separable(n=360, seed=0):
    """Three classes told apart by one feature and by the tokens' positions."""
    rng = np.random.default_rng(seed)
    y = rng.integers(0, 3, n)
    feat = rng.normal(size=(n, 6)).astype(np.float32)
    feat[:, 0] += 4 * y
    toks = []
    for i, k in enumerate(rng.integers(5, 30, n)):
        t = np.sort(rng.uniform(0, 5, k))
        toks.append(np.column_stack([
            np.diff(t, prepend=t[0]), t, rng.normal(size=k) * 10,
            rng.normal(size=k) + 6 * (y[i] - 1), np.zeros(k), 2 + rng.normal(size=k) * 0.1,
            np.ones(k), np.zeros(k), np.zeros(k)]).astype(np.float32))
    return EventInputs(feat, toks), np.array(["A320", "B738", "A388"])[y]


SMALL = {"random": {}, "rf": {"n_estimators": 50}, "xgboost": {"n_estimators": 50},
         "transformer": {"d_model": 16, "epochs": 15, "batch_size": 16, "max_len": 32,
                         "lr": 3e-3}}


@pytest.mark.parametrize("name", ["rf", "xgboost", "transformer"])
def test_each_model_learns_a_separable_set(name):
    X, y = separable()
    m = MODELS[name](**SMALL[name]).fit(X.subset(np.arange(240)), y[:240])
    test = np.arange(240, 360)
    assert np.mean(m.predict(X.subset(test)) == y[test]) >= 0.9
    p = m.predict_proba(X.subset(test))
    assert p.shape == (120, 3) and np.allclose(p.sum(axis=1), 1.0)


@pytest.mark.parametrize("name", list(MODELS))
def test_a_single_class_is_always_predicted(name):
    """A task where every training event has one class (a small world's types, all
    ``Unknown``) still fits and predicts it for every event."""
    X, _ = separable(60)
    m = MODELS[name](**SMALL[name]).fit(X.subset(np.arange(40)), np.array(["Unknown"] * 40))
    test = X.subset(np.arange(40, 60))
    assert m.predict(test).tolist() == ["Unknown"] * 20
    assert m.predict_proba(test).shape == (20, 1)


def test_majority_is_the_most_frequent_class():
    X, y = separable()
    y = y.copy()
    y[:200] = "B738"
    m = MODELS["random"]().fit(X, y)
    assert set(m.predict(X)) == {"B738"}


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 5), st.integers(0, 6)), min_size=1, max_size=80))
def test_weighted_metrics_equal_sklearn(pairs):
    y_true = np.array([a for a, _ in pairs])
    y_pred = np.array([b for _, b in pairs])
    ref = precision_recall_fscore_support(y_true, y_pred, average="weighted", zero_division=0)
    assert weighted_prf(y_true, y_pred) == pytest.approx(ref[:3], abs=1e-12)


@pytest.mark.parametrize("name", list(MODELS))
def test_saved_model_round_trips_and_refuses_other_events(name, tmp_path):
    X, y = separable()
    m = MODELS[name](**SMALL[name]).fit(X.subset(np.arange(240)), y[:240])
    m.calibrate(X.subset(np.arange(240, 300)), y[240:300])
    models.save(m, tmp_path / name, "type", "fp-1")
    back = models.load(tmp_path / name, "fp-1")
    test = X.subset(np.arange(300, 360))
    assert np.allclose(back.predict_proba(test), m.predict_proba(test), atol=1e-6)
    assert back.temperature == m.temperature
    with pytest.raises(models.ModelMismatch, match="other events"):
        models.load(tmp_path / name, "fp-2")


@pytest.mark.parametrize("name", ["rf", "xgboost", "transformer"])
def test_predictions_repeat_for_a_seed(name):
    X, y = separable(seed=3)
    a = MODELS[name](**SMALL[name], seed=5).fit(X, y).predict_proba(X)
    b = MODELS[name](**SMALL[name], seed=5).fit(X, y).predict_proba(X)
    assert np.array_equal(a, b)


def test_unclassified_below_the_threshold():
    X, y = separable()
    m = MODELS["random"]().fit(X, y)              # at best the prior, about 1/3
    assert set(m.predict_or_unclassified(X, 0.5)) == {UNCLASSIFIED}
    assert UNCLASSIFIED not in set(m.predict_or_unclassified(X, 0.1))


def test_calibration_lowers_the_validation_loss():
    X, y = separable(seed=1)
    m = MODELS["rf"](n_estimators=30).fit(X.subset(np.arange(200)), y[:200])
    val = np.arange(200, 360)
    codes = np.searchsorted(m.classes_, y[val])

    def nll():
        p = m.predict_proba(X.subset(val))
        return -np.log(p[np.arange(len(val)), codes]).mean()

    before = nll()
    m.calibrate(X.subset(val), y[val])
    assert nll() <= before + 1e-12
