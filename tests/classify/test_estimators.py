"""The classifiers: each learns a separable set, metrics equal scikit-learn's, saved
models round-trip and refuse other events, predictions repeat for a seed."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.metrics import precision_recall_fscore_support

from cavebank.classify import models
from cavebank.classify.dataset import EventInputs
from cavebank.classify.estimators import MODELS, UNCLASSIFIED
from cavebank.classify.metrics import weighted_prf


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


def test_the_simplex_grid_holds_every_weighting_once():
    from math import comb

    from cavebank.classify.estimators import simplex_grid

    grid = simplex_grid(["rf", "transformer", "xgboost"], 0.1)
    assert len(grid) == comb(10 + 2, 2) == 66             # stars and bars
    assert all(abs(sum(w.values()) - 1) < 1e-12 for w in grid)
    assert {"rf": 1.0, "transformer": 0.0, "xgboost": 0.0} in grid
    assert len({tuple(sorted(w.items())) for w in grid}) == 66


def test_the_mixture_chosen_on_validation_beats_each_member():
    from cavebank.classify.estimators import choose_mixture

    classes = np.array(["A", "B"])
    y = np.array(["A", "A", "B", "B"])
    # each model is sure and wrong once; their mean is right everywhere
    p1 = np.array([[0.9, 0.1], [0.4, 0.6], [0.2, 0.8], [0.3, 0.7]])
    p2 = np.array([[0.3, 0.7], [0.8, 0.2], [0.2, 0.8], [0.3, 0.7]])
    w, trials = choose_mixture({"rf": p1, "xgboost": p2}, classes, y, step=0.5)
    # by hand: rf alone 3/4 right, xgboost 3/4, 0.5/0.5: event 0 0.6 A, 1 0.6 A -> 4/4
    assert w == {"rf": 0.5, "xgboost": 0.5}
    f1 = {tuple(t["weights"].values()): t["f1"] for t in trials}
    assert f1[(0.5, 0.5)] == 1.0 and f1[(1.0, 0.0)] < 1.0 and f1[(0.0, 1.0)] < 1.0


def test_a_saved_mixture_is_the_weighted_mean_of_its_members(tmp_path):
    from cavebank.classify.estimators import MixtureClassifier

    X, y = separable(seed=2)
    rf = MODELS["rf"](**SMALL["rf"]).fit(X, y)
    xgb = MODELS["xgboost"](**SMALL["xgboost"]).fit(X, y)
    mix = MixtureClassifier({"rf": rf, "xgboost": xgb}, {"rf": 0.3, "xgboost": 0.7})
    want = 0.3 * rf.predict_proba(X) + 0.7 * xgb.predict_proba(X)
    np.testing.assert_allclose(mix.predict_proba(X), want / want.sum(1, keepdims=True),
                               rtol=1e-9)
    for name, m in (("rf", rf), ("xgboost", xgb), ("phi", mix)):
        models.save(m, tmp_path / name, "type", "fp")
    back = models.load(tmp_path / "phi", "fp")
    np.testing.assert_allclose(back.predict_proba(X), mix.predict_proba(X), rtol=1e-6)
    with pytest.raises(models.ModelMismatch):
        models.load(tmp_path / "phi", "other events")
    with pytest.raises(ValueError):
        MixtureClassifier({"rf": rf}, {"rf": 0.0})


def test_transformer_tokens_carry_the_aircraft_frame():
    """Two gears 12 m apart passing along-line sensors at 5 m/s: in the aircraft's frame
    (cavebank.classify.estimators._prepare) each gear keeps one position, the front at 0, whatever
    the direction; an unknown velocity gives zeros and the flag off."""
    from cavebank.classify.estimators import _FRAME_M, _n_token_inputs, _prepare, _velocity

    xs = np.arange(-20.0, 21.0, 4.0)
    for direction in (1, -1):
        rows = []
        for gear in (0.0, 12.0):                      # metres behind the front
            t = (direction * xs + 20 + gear) / 5.0        # when the gear reaches x
            rows += [[0, ti, x, 0, 0, 2, 1, 0, 0] for ti, x in zip(t, xs, strict=True)]
        seq = np.array(sorted(rows, key=lambda r: r[1]), np.float32)
        seq[1:, 0] = np.diff(seq[:, 1])
        v = _velocity(np.array([[5.0, direction]], np.float32))[0]
        out = _prepare(seq, v)
        assert out.shape == (len(seq), _n_token_inputs(9))
        assert sorted(np.unique(np.round(out[:, 10] * _FRAME_M, 4))) == [-12.0, 0.0]
        assert np.all(out[:, 11] == 1) and out[0, 9] == -1 and out[-1, 9] == 1
    unknown = _prepare(seq, float(_velocity(np.array([[-1.0, 0.0]], np.float32))[0]))
    assert np.all(unknown[:, 10:12] == 0)


def test_a_loaded_transformer_scores_exactly_alike(tmp_path):
    X, y = separable(120)
    m = MODELS["transformer"](**{**SMALL["transformer"], "epochs": 2}).fit(X, y)
    models.save(m, tmp_path / "t", "type", "fp")
    back = models.load(tmp_path / "t", "fp")
    assert np.array_equal(back.predict_proba(X), m.predict_proba(X))
