"""The combined answer on hand-made cases: the weight moves it from the classifier (within
H_red) to the matching evidence; class distances are per-class minima of the score
files."""

import math

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.identify import combination, evidence

CLASSES = ["A320", "B738", "Unknown"]


def test_weight_moves_from_classifier_to_matching():
    proba = np.array([[0.6, 0.3, 0.1],      # classifier: A320
                      [0.7, 0.2, 0.1],      # A320, but A320 is not in H_red
                      [0.5, 0.4, 0.1]])     # H_red empty
    with np.errstate(divide="ignore"):
        log_ev = np.log(np.array([[0.01, 0.99, 0.0],
                                  [0.0, 0.05, 0.95],
                                  [0.0, 0.0, 0.0]]))
    assert combination.combine(proba, log_ev, 0.0).tolist() == [0, 1, 0]
    # mu 1: A320 log 0.6 + log 0.01 = -5.1, B738 log 0.3 + log 0.99 = -1.2; event 1:
    # B738 log 0.2 + log 0.05 = -4.6, Unknown log 0.1 + log 0.95 = -2.4
    assert combination.combine(proba, log_ev, 1.0).tolist() == [1, 2, 0]
    # event 1: B738 log 0.2 + mu log 0.05 against Unknown log 0.1 + mu log 0.95:
    # Unknown once mu > log 2 / log 19 = 0.235
    assert combination.combine(proba, log_ev, 0.2)[1] == 1
    assert combination.combine(proba, log_ev, 0.3)[1] == 2
    # the matching alone: its own best class, and none where H_red is empty
    assert combination.matching_alone(log_ev, CLASSES).tolist() == ["B738", "Unknown", ""]


def test_class_distances_are_minima_over_the_score_files(tmp_path):
    codes = combination.class_codes(np.array(["A320", "A321", "B738", "A320"]), CLASSES)
    assert codes.tolist() == [0, 2, 1, 0]          # A321 is not a class: Unknown
    for k, rows in enumerate([[("e1", 0, 9), ("e1", 1, 4), ("e2", 2, 7)],
                              [("e1", 3, 5), ("e3", 0, 1), ("e2", 0, 8)]]):
        e, h, d = zip(*rows, strict=True)
        pq.write_table(pa.table({"event_id": list(e), "hypothesis": pa.array(h, pa.int32()),
                                 "distance": pa.array(d, pa.int32())}), tmp_path / f"{k}.parquet")
    got, votes = combination.class_distances(sorted(tmp_path.glob("*.parquet")), ["e1", "e2"],
                                             {"type": codes, "one": np.zeros(4, np.int64)},
                                             {"type": 3, "one": 1}, votes=2)
    np.testing.assert_array_equal(got["type"], [[5, np.inf, 4], [8, 7, np.inf]])
    np.testing.assert_array_equal(got["one"], [[4], [7]])
    # e1's two nearest: hypothesis 1 (4, Unknown) and 3 (5, A320); e2's: 2 (7, B738) and
    # 0 (8, A320); e3 was not asked for
    np.testing.assert_array_equal(votes["type"], [[1, 0, 1], [1, 1, 0]])
    np.testing.assert_array_equal(votes["one"], [[2], [2]])
    assert combination.class_distances(sorted(tmp_path.glob("*.parquet")), ["e1"],
                                       {"one": np.zeros(4, np.int64)}, {"one": 1})[1] == {}
    assert combination.truth_index(np.array(["B738", "C172", "Unknown"]), CLASSES).tolist() \
        == [1, -1, 2]


def test_the_weight_is_the_best_on_the_labelled_events():
    rng = np.random.default_rng(0)
    truth = rng.integers(0, 3, 400)
    proba = rng.dirichlet(np.ones(3), 400)                 # uninformative classifier
    dist = 50 + rng.random((400, 3)) * 5
    dist[np.arange(400), truth] -= 20                      # informative matching
    dist[:, 2] -= 30                                       # ... biased towards class 2
    names = np.array(CLASSES)
    raw = evidence.fit(dist[:0], truth[:0], 3)             # no fit: the nearest class
    assert (combination.matching_alone(raw.log_proba(dist), CLASSES) == "Unknown").all()
    model = evidence.fit(dist[:200], truth[:200], 3)       # the bias is learnt away
    log_ev = model.log_proba(dist[200:])
    mu, _ = combination.choose_weight(proba[200:], log_ev, names[truth[200:]], CLASSES)
    assert mu > 0 and mu == best_by_reference(proba[200:], log_ev, truth[200:], None,
                                              lambda w: (w, 0.0))
    got = combination.predictions(proba[200:], log_ev, CLASSES, mu)
    assert (got == pd.Series(names[truth[200:]])).mean() > 0.9


def test_class_map_is_the_share_of_labelled_events():
    types = np.array(["A320", "A320", "B738", "Unknown", "Unknown", "Unknown"])
    arc = np.array(["C", "C", "C", "C", "B", "ZZ"])       # ZZ is no class: left out
    got = combination.class_map(types, arc, ["A320", "B738", "E190", "Unknown"], ["B", "C"])
    np.testing.assert_array_equal(got, [[0, 1], [0, 1], [0, 0], [0.5, 0.5]])


def test_type_posterior_is_the_fused_type_answer_normalised():
    proba = np.array([[0.5, 0.25, 0.25],
                      [0.2, 0.2, 0.4]])
    with np.errstate(divide="ignore"):
        log_ev = np.log(np.array([[0.5, 0.5, 0.0],         # type 2 not in H_red
                                  [0.0, 0.0, 0.0]]))       # H_red empty
    q = combination.type_posterior(proba, log_ev, 1.0)
    # event 0: scores log 0.25 and log 0.125 -> 2/3, 1/3; event 1: the classifier / 0.8
    np.testing.assert_allclose(q, [[2 / 3, 1 / 3, 0], [0.25, 0.25, 0.5]])


def test_the_type_answer_moves_a_coarse_class_within_hred():
    arc = ["B", "C", "D"]
    proba = np.array([[0.4, 0.5, 0.1]])                    # classifier: C
    with np.errstate(divide="ignore"):
        log_ev = np.log(np.array([[0.5, 0.5, 0.0]]))       # D not in H_red, B = C
    q = np.array([[0.3, 0.1, 0.6]])                        # types CRJ2 (B), A320 (C), B763 (D)
    log_t = combination.log_from_types(q, np.eye(3))
    assert combination.combine(proba, log_ev, 1.0).tolist() == [1]
    # B: log 0.4 + lam log 0.3 against C: log 0.5 + lam log 0.1: B once
    # lam > log 1.25 / log 3 = 0.203; D never (ruled out by H_red)
    assert combination.combine(proba, log_ev, 1.0, log_t, 0.2).tolist() == [1]
    assert combination.combine(proba, log_ev, 1.0, log_t, 0.21).tolist() == [0]
    assert combination.combine(proba, log_ev, 1.0, log_t, 50.0).tolist() == [0]
    assert combination.predictions(proba, log_ev, arc, 1.0, log_t, 1.0).tolist() == ["B"]


def test_lambda_is_the_best_on_the_labelled_events():
    rng = np.random.default_rng(1)
    n = 400
    truth = rng.integers(0, 2, n)
    # an uninformative classifier that says so (about 0.5 each, as phi(E)'s temperatures,
    # fitted on the earlier validation half, make it say): the log-likelihood takes a
    # classifier at its word, so one claiming confidence it lacks would keep its voice
    proba = rng.dirichlet(np.full(2, 50.0), n)
    log_ev = np.full((n, 2), np.log(0.5))                  # uninformative evidence
    q = np.where(rng.random(n) < 0.85, truth, 1 - truth)   # a type answer right 85 %
    log_t = combination.log_from_types(np.eye(2)[q] * 0.8 + 0.1, np.eye(2))
    names = np.array(["B", "C"])
    lam, trials = combination.choose_type_weight(proba, log_ev, 0.5, log_t, names[truth],
                                                 ["B", "C"])
    assert lam > 0 and lam == best_by_reference(proba, log_ev, truth, log_t,
                                                lambda w: (0.5, w))
    got = combination.predictions(proba, log_ev, ["B", "C"], 0.5, log_t, lam)
    assert (got == pd.Series(names[truth])).mean() > 0.8
    zero = next(t["f1"] for t in trials if t["lambda"] == 0.0)
    assert zero < 0.65                                     # lambda 0: the coin of the classifier


def test_the_weight_is_chosen_by_the_log_likelihood_of_the_true_class():
    """Two events the classifier cannot tell apart (0.5, 0.5); the evidence favours class
    0 for both, strongly for the first (true 0: 0.8 / 0.2), weakly for the second (true
    1: 0.6 / 0.4). Every weight then answers class 0 for both (F1 the same at every mu,
    so F1 would keep mu = 0), while the log-likelihood
    -(log(1 + 4^-mu) + log(1 + 1.5^mu)) / 2 is largest near mu = 1.1: on the grid 1.0."""
    proba = np.full((2, 2), 0.5)
    log_ev = np.log(np.array([[0.8, 0.2], [0.6, 0.4]]))
    truth = np.array(["B", "C"])
    mu, trials = combination.choose_weight(proba, log_ev, truth, ["B", "C"])
    assert mu == 1.0
    f1 = {t["f1"] for t in trials}
    assert len(f1) == 1                                    # F1 cannot tell the weights apart
    for t in trials:
        want = -(math.log(1 + 4 ** -t["mu"]) + math.log(1 + 1.5 ** t["mu"])) / 2
        assert t["log_likelihood"] == pytest.approx(want, rel=1e-12)


def test_the_log_likelihood_leaves_out_what_no_weight_moves():
    """An event whose true class H_red lacks, one with an empty H_red and one of a class
    the classifier lacks change nothing; with none left it is NaN and the smallest weight
    is kept."""
    proba = np.array([[0.7, 0.3], [0.6, 0.4], [0.5, 0.5], [0.2, 0.8]])
    with np.errstate(divide="ignore"):
        log_ev = np.log(np.array([[0.9, 0.1], [1.0, 0.0], [0.0, 0.0], [0.5, 0.5]]))
    y = np.array([0, 1, 0, -1])
    first = combination.log_likelihood(proba[:1], log_ev[:1], y[:1], 0.7)
    assert combination.log_likelihood(proba, log_ev, y, 0.7) == first
    # event 0 at mu 0.7: log(0.7 * 0.9^0.7 / (0.7 * 0.9^0.7 + 0.3 * 0.1^0.7))
    a, b = 0.7 * 0.9 ** 0.7, 0.3 * 0.1 ** 0.7
    assert first == pytest.approx(math.log(a / (a + b)), rel=1e-12)
    assert math.isnan(combination.log_likelihood(proba[1:], log_ev[1:], y[1:], 0.7))
    mu, _ = combination.choose_weight(proba[1:], log_ev[1:], np.array(["C", "B", "Z"]),
                                      ["B", "C"])
    assert mu == 0.0


def log_likelihood_reference(proba, log_evidence, truth, mu, log_types, lam):
    """:func:`combination.log_likelihood` written literally: each event's combined score
    over the classes H_red holds, exponentiated and normalised by hand."""
    kept = []
    for i, y in enumerate(truth):
        if y < 0 or not math.isfinite(log_evidence[i, y]):
            continue
        score = {}
        for c in range(proba.shape[1]):
            if math.isfinite(log_evidence[i, c]):
                s = math.log(max(proba[i, c], 1e-12)) + mu * log_evidence[i, c]
                if log_types is not None:
                    s += lam * log_types[i, c]
                score[c] = s
        top = max(score.values())
        total = sum(math.exp(v - top) for v in score.values())
        kept.append(score[y] - top - math.log(total))
    return sum(kept) / len(kept) if kept else math.nan


def best_by_reference(proba, log_evidence, truth, log_types, weights):
    """The grid weight a literal reading of the rule takes: the largest
    :func:`log_likelihood_reference`, the smallest weight within 1e-9 nats of it.
    ``weights(w)`` gives (mu, lambda) for the grid value w."""
    ll = {}
    for w in combination.WEIGHTS:
        mu, lam = weights(w)
        ll[w] = log_likelihood_reference(proba, log_evidence, truth, mu, log_types, lam)
    top = max(ll.values())
    return min(w for w, v in ll.items() if v >= top - 1e-9)


def test_flat_evidence_keeps_the_smallest_weight():
    """Evidence equal over each event's H_red (its level differing by event) leaves the
    posterior the same at every weight: the log-likelihoods differ only by rounding, which
    must not choose (it chose mu 0.05 here)."""
    rng = np.random.default_rng(3)
    n = 300
    proba = rng.dirichlet(np.ones(3), n)
    log_ev = np.log(1 / 3) + rng.normal(0.0, 3.0, (n, 1)) + np.zeros((n, 3))
    truth = np.array(CLASSES)[rng.integers(0, 3, n)]
    mu, trials = combination.choose_weight(proba, log_ev, truth, CLASSES)
    assert mu == 0.0 and len({t["f1"] for t in trials}) == 1
    flat_types = np.full((n, 3), np.log(1 / 3))
    lam, _ = combination.choose_type_weight(proba, log_ev, 0.5, flat_types, truth, CLASSES)
    assert lam == 0.0


def test_a_confident_mistake_is_scored_at_its_full_cost():
    """The true class 400 nats of evidence below the other, at mu 5: its log-probability
    is -2000 - log(1 + e^-2000) = -2000 nats, not a floor (a floor at 1e-300 would give
    -690.8 and favour large weights)."""
    proba = np.array([[0.5, 0.5]])
    log_ev = np.array([[0.0, -400.0]])
    got = combination.log_likelihood(proba, log_ev, np.array([1]), 5.0)
    assert got == pytest.approx(-2000.0, rel=1e-12)


def test_a_trial_where_no_event_counts_never_wins():
    """NaN (no event counts) is the worst log-likelihood, not the best."""
    trials = [{"mu": 0.0, "log_likelihood": float("nan")},
              {"mu": 0.5, "log_likelihood": -3.0}, {"mu": 1.0, "log_likelihood": -2.0}]
    assert combination._best(trials, "mu") == 1.0
    trials[2]["log_likelihood"] = -3.0 + 1e-12                   # a tie within rounding
    assert combination._best(trials, "mu") == 0.5


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), mu=st.sampled_from(combination.WEIGHTS),
       lam=st.sampled_from((0.0, 0.3, 2.0)), scale=st.sampled_from((1.0, 300.0)))
def test_log_likelihood_equals_the_literal_reference(seed, mu, lam, scale):
    """Random probabilities (zeros among them), evidences with classes outside H_red and
    empty H_reds, true classes the classifier lacks, with and without the type answer;
    at ``scale`` 300 the evidence puts true classes hundreds of nats down."""
    rng = np.random.default_rng(seed)
    n, k = int(rng.integers(1, 30)), int(rng.integers(2, 6))
    proba = rng.dirichlet(np.ones(k), n) * (rng.random((n, k)) > 0.1)
    log_ev = scale * np.log(rng.dirichlet(np.ones(k), n))
    log_ev[rng.random((n, k)) < 0.3] = -np.inf
    log_ev[rng.random(n) < 0.1] = -np.inf
    truth = rng.integers(-1, k, n)
    log_t = None if lam == 0.0 else np.log(rng.dirichlet(np.ones(k), n))
    got = combination.log_likelihood(proba, log_ev, truth, mu, log_t, lam)
    want = log_likelihood_reference(proba, log_ev, truth, mu, log_t, lam)
    if math.isnan(want):
        assert math.isnan(got)
    else:
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_class_distances_equal_the_row_by_row_reference(seed, tmp_path_factory):
    """Random score files (events repeated across files, some events not asked for,
    hypotheses of no class, tied distances): the same minima and votes as the literal
    loop, whatever the number of nearest counted."""
    rng = np.random.default_rng(seed)
    tmp = tmp_path_factory.mktemp("scores")
    n_hyp, events = 40, [f"e{i}" for i in range(12)]
    codes = {"type": rng.integers(-1, 5, n_hyp), "arc": rng.integers(0, 3, n_hyp)}
    for k in range(int(rng.integers(1, 4))):
        n = int(rng.integers(0, 60))
        pq.write_table(pa.table({
            "event_id": [events[i] for i in rng.integers(0, len(events), n)],
            "hypothesis": pa.array(rng.integers(0, n_hyp, n), pa.int32()),
            "distance": pa.array(rng.integers(0, 50, n), pa.int32())}),
            tmp / f"{k}.parquet")
    files = sorted(tmp.glob("*.parquet"))
    asked = list(rng.permutation(events)[:int(rng.integers(1, len(events)))])
    k = int(rng.integers(1, 30))
    got, votes = combination.class_distances(files, asked, codes, {"type": 5, "arc": 3}, k)
    want, want_votes = combination.class_distances_reference(files, asked, codes,
                                                             {"type": 5, "arc": 3}, k)
    for task in codes:
        np.testing.assert_array_equal(got[task], want[task])
        np.testing.assert_array_equal(votes[task], want_votes[task])
        # an event counts at most k nearest, and all of its rows when it has fewer
        assert (votes["arc"].sum(axis=1) <= k).all()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_class_distances_from_types_equal_the_reference(seed, tmp_path_factory):
    """The best distance and the votes per class taken from those per bank type are the
    literal loop over the score files with each hypothesis coded by its type's class (a
    type outside the classes counts for Unknown)."""
    rng = np.random.default_rng(seed)
    tmp = tmp_path_factory.mktemp("scores")
    types = ["T0", "T1", "T2", "T3", "T4", "T5"]
    klass = {"T0": "A", "T1": "A", "T2": "B", "T3": "C", "T4": "C", "T5": "D"}
    classes = ["A", "C", combination.UNKNOWN_CLASS]         # B and D: Unknown
    n_hyp, events = 30, [f"e{i}" for i in range(8)]
    hyp_type = rng.integers(0, len(types), n_hyp)
    n = int(rng.integers(1, 80))
    pq.write_table(pa.table({
        "event_id": [events[i] for i in rng.integers(0, len(events), n)],
        "hypothesis": pa.array(rng.integers(0, n_hyp, n), pa.int32()),
        "distance": pa.array(rng.integers(0, 500, n), pa.int32())}), tmp / "0.parquet")
    files = [tmp / "0.parquet"]
    by_type, type_votes = combination.class_distances_reference(
        files, events, {"t": hyp_type}, {"t": len(types)}, votes=5)
    labels = np.array([klass[t] for t in types])
    got = combination.from_types(by_type["t"], labels, classes)
    codes = combination.class_codes(np.array([klass[types[h]] for h in hyp_type]), classes)
    want, want_votes = combination.class_distances_reference(files, events, {"c": codes},
                                                             {"c": len(classes)}, votes=5)
    np.testing.assert_array_equal(got, want["c"])
    np.testing.assert_array_equal(
        combination.votes_from_types(type_votes["t"], labels, classes), want_votes["c"])
