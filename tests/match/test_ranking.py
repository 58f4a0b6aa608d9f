"""Dissimilarity groups, group ranks and the tie rule on hand-made cases."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.match.ranking import rank_event

LABELS = {"type": np.array(["A320", "A321", "B738", "A320", "B738", "E75L"]),
          "cat17": np.array(["5", "5", "6", "5", "6", "2"]),
          "arc": np.array(["C", "C", "C", "C", "C", "C"])}


def test_groups_and_ranks_by_hand():
    hyps = np.array([0, 1, 2, 3, 4, 5])
    dist = np.array([7, 3, 3, 9, 5, 3])
    r = rank_event(hyps, dist, LABELS, {"type": "A320", "cat17": "6", "arc": "D"}, top_k=4)
    # groups: {1, 2, 5} at 3, {4} at 5, {0} at 7, {3} at 9
    assert r.n_groups == 4 and r.d_min == 3
    assert r.htilde.tolist() == [1, 2, 5]
    assert r.top_hypotheses.tolist() == [1, 2, 5, 4] and r.top_distances.tolist() == [3, 3, 3, 5]
    # A320's best hypothesis (0, at 7) lies in group 3; cat17 6 in group 1; ARC D nowhere
    assert r.group_rank == {"type": 3, "cat17": 1, "arc": 0}
    # A321, B738 and E75L each have a hypothesis nearer than A320's best: class rank 4
    assert r.class_rank == {"type": 4, "cat17": 1, "arc": 0}
    # H̃ holds A321, B738 and E75L once each: G_2 (hypothesis 4, B738) breaks the tie
    assert r.predicted["type"] == "B738"
    # cat17: 5 (A321), 6 (B738), 2 (E75L) once each in G_1; G_2 is B738's 6
    assert r.predicted["cat17"] == "6"


def test_one_wrong_type_at_several_motions_takes_one_class_rank():
    """B's three motions all nearer than A's only one: A is in group 4 but B is the one
    class above it."""
    labels = np.array(["B", "B", "B", "A", "C"])
    r = rank_event(np.arange(5), np.array([0.1, 0.2, 0.3, 0.4, 0.4]),
                   dict.fromkeys(LABELS, labels), dict.fromkeys(LABELS, "A"))
    assert r.group_rank["type"] == 4 and r.class_rank["type"] == 2
    # C ties A's best: not strictly nearer, so it shares A's class rank
    c = rank_event(np.arange(5), np.array([0.1, 0.2, 0.3, 0.4, 0.4]),
                   dict.fromkeys(LABELS, labels), dict.fromkeys(LABELS, "C"))
    assert c.class_rank["type"] == 2


def test_unknown_truth_and_empty_hred():
    r = rank_event(np.array([2]), np.array([4]), LABELS, {"type": "", "cat17": "", "arc": ""})
    assert r.group_rank == r.class_rank == {"type": -1, "cat17": -1, "arc": -1}
    e = rank_event(np.zeros(0, np.int64), np.zeros(0, np.int64), LABELS,
                   {"type": "A320", "cat17": "", "arc": "C"})
    assert e.n_hred == 0 and e.d_min == -1
    assert e.group_rank == e.class_rank == {"type": 0, "cat17": -1, "arc": 0}


def test_an_event_that_cannot_be_matched_has_no_groups_and_no_answer():
    """Every hypothesis at one distance (an event with no cell on the counted sensors,
    where each score says "no overlap"): ranked, every true class would sit in group 1;
    unmatchable, it has no groups, predicts nothing and ranks every known class 0."""
    hyps, dist = np.arange(6), np.full(6, 1_000_000)
    truth = {"type": "A320", "cat17": "", "arc": "C"}
    tied = rank_event(hyps, dist, LABELS, truth)
    assert tied.group_rank == {"type": 1, "cat17": -1, "arc": 1}      # the credit refused
    r = rank_event(hyps, dist, LABELS, truth, matchable=False)
    assert r.n_hred == 6 and r.d_min == -1 and r.n_groups == 0
    assert r.htilde.size == r.top_hypotheses.size == r.top_distances.size == 0
    assert r.predicted == {"type": "", "cat17": "", "arc": ""}
    assert r.group_rank == r.class_rank == {"type": 0, "cat17": -1, "arc": 0}


def test_a_tie_through_every_group_goes_to_the_smallest_label():
    labels = np.array(["B", "A", "B", "A"])
    r = rank_event(np.arange(4), np.array([1, 1, 2, 2]), dict.fromkeys(LABELS, labels),
                   dict.fromkeys(LABELS, ""))
    assert r.predicted["type"] == "A"


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from("ABCD"), st.integers(0, 6)), min_size=1,
                max_size=30))
def test_rank_and_prediction_against_a_literal_reading(items):
    labels = np.array([c for c, _ in items])
    dist = np.array([d for _, d in items])
    values = sorted(set(dist.tolist()))
    r = rank_event(np.arange(len(items)), dist,
                   {"type": labels, "cat17": labels, "arc": labels},
                   {"type": "A", "cat17": "A", "arc": "A"}, top_k=3)
    a = [d for c, d in items if c == "A"]
    assert r.group_rank["type"] == (values.index(min(a)) + 1 if a else 0)
    best = {c: min(d for x, d in items if x == c) for c, _ in items}
    assert r.class_rank["type"] == (
        1 + sum(1 for c, d in best.items() if c != "A" and d < best["A"]) if a else 0)
    assert set(r.htilde.tolist()) == {i for i, (_, d) in enumerate(items) if d == values[0]}

    def key(c):      # counts in G_1, G_2, ... then the label, as the rule says
        return [-sum(1 for x, d in items if x == c and d == v) for v in values] + [c]
    present = sorted({c for c, d in items if d == values[0]})
    assert r.predicted["type"] == min(present, key=key)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(st.tuples(st.integers(0, 5), st.integers(0, 50), st.integers(0, 9)),
                         max_size=25), min_size=1, max_size=4),
       st.randoms(use_true_random=False))
def test_a_batch_files_grouped_by_event_as_a_groupby_would(tmp_path_factory, files, rnd):
    """The scores of a batch's unit files, in event order or shuffled, come back per
    event as a pandas groupby of all the files gives them."""
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    from cavebank.match.matching import grouped_scores
    names = np.array([f"e{i}" for i in range(6)])
    tmp = tmp_path_factory.mktemp("units")
    paths = []
    for k, rows in enumerate(files):
        rows = sorted(rows) if k % 2 == 0 else rnd.sample(rows, len(rows))
        paths.append(tmp / f"block-{k:04d}.parquet")
        pq.write_table(pa.table({"event_id": pa.array([names[e] for e, _, _ in rows],
                                                      pa.string()),
                                 "hypothesis": pa.array([h for _, h, _ in rows], pa.int32()),
                                 "distance": pa.array([d for _, _, d in rows], pa.int32())}),
                       paths[-1])
    got = grouped_scores(paths, names)
    every = pd.DataFrame([(names[e], h, d) for rows in files for e, h, d in rows],
                         columns=["event_id", "hypothesis", "distance"])
    for name, (hyps, dist) in zip(names, got, strict=True):
        mine = every[every["event_id"] == name]
        assert sorted(zip(hyps.tolist(), dist.tolist(), strict=True)) == \
            sorted(zip(mine["hypothesis"], mine["distance"], strict=True))


def test_a_scores_file_naming_another_batch_is_refused(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq
    import pytest

    from cavebank.match.matching import grouped_scores
    f = tmp_path / "block-0000.parquet"
    pq.write_table(pa.table({"event_id": ["e9"], "hypothesis": pa.array([1], pa.int32()),
                             "distance": pa.array([2], pa.int32())}), f)
    with pytest.raises(ValueError, match="block-0000.parquet: event_id names events outside"):
        grouped_scores([f], np.array(["e0", "e1"]))
