"""The fused answer on hand-made cases: the weight moves it from the classifier (within
H_red) to the matching evidence; class distances are per-class minima of the score
files."""

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from cavebank import evidence, fusion

CLASSES = ["A320", "B738", "Unknown"]


def test_weight_moves_from_classifier_to_matching():
    proba = np.array([[0.6, 0.3, 0.1],      # classifier: A320
                      [0.7, 0.2, 0.1],      # A320, but A320 is not in H_red
                      [0.5, 0.4, 0.1]])     # H_red empty
    with np.errstate(divide="ignore"):
        log_ev = np.log(np.array([[0.01, 0.99, 0.0],
                                  [0.0, 0.05, 0.95],
                                  [0.0, 0.0, 0.0]]))
    assert fusion.fuse(proba, log_ev, 0.0).tolist() == [0, 1, 0]
    # mu 1: A320 log 0.6 + log 0.01 = -5.1, B738 log 0.3 + log 0.99 = -1.2; event 1:
    # B738 log 0.2 + log 0.05 = -4.6, Unknown log 0.1 + log 0.95 = -2.4
    assert fusion.fuse(proba, log_ev, 1.0).tolist() == [1, 2, 0]
    # event 1: B738 log 0.2 + mu log 0.05 against Unknown log 0.1 + mu log 0.95:
    # Unknown once mu > log 2 / log 19 = 0.235
    assert fusion.fuse(proba, log_ev, 0.2)[1] == 1 and fusion.fuse(proba, log_ev, 0.3)[1] == 2
    assert fusion.matching_alone(proba, log_ev, CLASSES).tolist() == ["B738", "Unknown", "A320"]


def test_class_distances_are_minima_over_the_score_files(tmp_path):
    codes = fusion.class_codes(np.array(["A320", "A321", "B738", "A320"]), CLASSES)
    assert codes.tolist() == [0, 2, 1, 0]          # A321 is not a class: Unknown
    for k, rows in enumerate([[("e1", 0, 9), ("e1", 1, 4), ("e2", 2, 7)],
                              [("e1", 3, 5), ("e3", 0, 1), ("e2", 0, 8)]]):
        e, h, d = zip(*rows, strict=True)
        pq.write_table(pa.table({"event_id": list(e), "hypothesis": pa.array(h, pa.int32()),
                                 "distance": pa.array(d, pa.int32())}), tmp_path / f"{k}.parquet")
    got = fusion.class_distances(sorted(tmp_path.glob("*.parquet")), ["e1", "e2"],
                                 {"type": codes, "one": np.zeros(4, np.int64)},
                                 {"type": 3, "one": 1})
    np.testing.assert_array_equal(got["type"], [[5, np.inf, 4], [8, 7, np.inf]])
    np.testing.assert_array_equal(got["one"], [[4], [7]])
    assert fusion.truth_index(np.array(["B738", "C172", "Unknown"]), CLASSES).tolist() \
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
    assert (fusion.matching_alone(proba, raw.log_proba(dist), CLASSES) == "Unknown").all()
    model = evidence.fit(dist[:200], truth[:200], 3)       # the bias is learnt away
    log_ev = model.log_proba(dist[200:])
    mu, trials = fusion.choose_weight(proba[200:], log_ev, names[truth[200:]], CLASSES)
    assert mu > 0 and max(t["f1"] for t in trials) == next(t["f1"] for t in trials
                                                          if t["mu"] == mu)
    got = fusion.predictions(proba[200:], log_ev, CLASSES, mu)
    assert (got == pd.Series(names[truth[200:]])).mean() > 0.9
