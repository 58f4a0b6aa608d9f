"""The fused answer on hand-made cases: the weight moves it from the classifier (within
H_red) to the matching; class distances are per-class minima of the score files."""

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from cavebank import fusion

CLASSES = ["A320", "B738", "Unknown"]


def test_weight_moves_from_classifier_to_matching():
    proba = np.array([[0.6, 0.3, 0.1],      # classifier: A320
                      [0.7, 0.2, 0.1],      # A320, but A320 is not in H_red
                      [0.5, 0.4, 0.1]])     # H_red empty
    dist = np.array([[20.0, 10.0, np.inf],
                     [np.inf, 30.0, 31.0],
                     [np.inf, np.inf, np.inf]])
    assert fusion.fuse(proba, dist, 0.0).tolist() == [0, 1, 0]
    # lam 10: A320 scores log 0.6 - 10 * (20 - 10) / 10 = -10.5, B738 log 0.3
    assert fusion.fuse(proba, dist, 10.0).tolist() == [1, 1, 0]
    # event 2: B738 log 0.2 vs Unknown log 0.1 - lam / 30: B738 at any lam
    assert fusion.fuse(proba, dist, 1000.0)[1] == 1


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


def test_the_weight_is_the_best_on_the_labelled_events():
    rng = np.random.default_rng(0)
    truth = rng.integers(0, 3, 200)
    proba = rng.dirichlet(np.ones(3), 200)                 # uninformative classifier
    dist = 50 + rng.random((200, 3)) * 5
    dist[np.arange(200), truth] -= 20                      # informative matching
    names = np.array(CLASSES)
    lam, trials = fusion.choose_lambda(proba, dist, names[truth], CLASSES)
    assert lam > 0 and max(t["f1"] for t in trials) == next(t["f1"] for t in trials
                                                           if t["lam"] == lam)
    assert (fusion.predictions(proba, dist, CLASSES, lam) == pd.Series(names[truth])).mean() > 0.9
