"""The identification stage's parts: the combination fitted once and applied unchanged, the
store on any fsspec URL, the vocabulary and split rules of the labels."""

import datetime as dt
import json

import numpy as np
import pandas as pd
import pytest

import cavebank.identify
from cavebank.classify import dataset
from cavebank.identify import combination, vocabulary
from cavebank.identify import identification as identify
from cavebank.settings import HeldOutTypes


def _labelled(n, seed=0):
    """Events whose matching tells the type (classifier uninformative), three splits."""
    rng = np.random.default_rng(seed)
    types = np.array(["A320", "B738", "E190"])
    t = rng.integers(0, 3, n)
    dist = 40 + rng.random((n, 3)) * 5
    dist[np.arange(n), t] -= 15
    arc = np.array(["C", "C", "C"])[t]
    cat = np.array(["3", "3", "5"])[t]
    day = [dt.date(2025, 1, 1) + dt.timedelta(days=int(d)) for d in np.arange(n) * 30 // n]
    labels = pd.DataFrame({"type": types[t], "true_type": types[t], "cat17": cat, "arc": arc,
                           "day": day,
                           "event_id": [f"{d:%Y%m%d}-{i:04d}" for i, d in enumerate(day)],
                           "split": np.array(["train", "validation", "test"])[
                               np.minimum(np.arange(n) * 3 // n, 2)]})
    cd = np.column_stack([dist[:, :2].min(1), dist[:, 2]])      # cat17 3 = A320 | B738
    proba = {"type": rng.dirichlet(np.ones(3), n), "cat17": rng.dirichlet(np.ones(2), n),
             "arc": np.ones((n, 1))}
    dists = {"type": dist, "cat17": cd, "arc": dist.min(1, keepdims=True)}
    classes = {"type": list(types), "cat17": ["3", "5"], "arc": ["C"]}
    return labels, proba, dists, classes


def _fit(proba, dists, classes, labels, fingerprints):
    """fit_combination with the bank's types those of the classifier (no rare type)."""
    return combination.fit_combination(proba, dists, classes, labels, fingerprints,
                                       dists["type"], classes["type"])


def test_the_fusion_is_fitted_on_train_and_validation_and_applied_unchanged(tmp_path):
    labels, proba, dists, classes = _labelled(600)
    f = _fit(proba, dists, classes, labels, {"models": "m", "matches": "x"})
    assert f.tasks["type"].mu > 0                      # the matching carries the type
    # nothing of the test split enters: changing its labels changes nothing
    shuffled = labels.copy()
    test = (labels["split"] == "test").to_numpy()
    for col in ("type", "true_type"):
        shuffled.loc[test, col] = shuffled.loc[test, col].to_numpy()[::-1]
    g = _fit(proba, dists, classes, shuffled, f.fingerprints)
    assert g.tasks["type"].to_dict() == f.tasks["type"].to_dict()
    assert vocabulary.to_dict(g.open) == vocabulary.to_dict(f.open)
    # nor the earlier half of the validation, on which the classifiers chose theirs
    from cavebank.classify.dataset import validation_halves

    choices, weights = validation_halves(labels)
    assert choices.sum() > 50 and weights.sum() > 50
    shuffled = labels.copy()
    for col in ("type", "true_type"):
        shuffled.loc[choices, col] = shuffled.loc[choices, col].to_numpy()[::-1]
    g = _fit(proba, dists, classes, shuffled, f.fingerprints)
    assert g.tasks["type"].to_dict() == f.tasks["type"].to_dict()
    assert vocabulary.to_dict(g.open) == vocabulary.to_dict(f.open)
    back = combination.Combination.load(f.save(tmp_path / "combination" / "m.json"))
    q, q2 = f.posteriors(proba, dists), back.posteriors(proba, dists)
    for t in q:
        np.testing.assert_allclose(q[t], q2[t])
        np.testing.assert_allclose(q[t].sum(1), 1.0)
    # the posterior's argmax is the combined answer of the chosen weights
    tf = f.tasks["type"]
    want = combination.combine(proba["type"], tf.evidence.log_proba(dists["type"]), tf.mu)
    np.testing.assert_array_equal(np.argmax(q["type"], 1), want)
    right = np.array(classes["type"])[np.argmax(q["type"][test], 1)] == labels["type"][test]
    assert right.mean() > 0.9


def test_silent_events_get_an_evidence_model_of_their_own(tmp_path):
    """Events with no cell on the counted sensors, whose distances follow another rule
    (here the true type is the farthest), are told apart by their own evidence model; one
    model for every event learns neither rule as well."""
    labels, proba, dists, classes = _labelled(900, seed=3)
    rng = np.random.default_rng(4)
    silent = rng.random(len(labels)) < 0.3
    t = np.array([classes["type"].index(x) for x in labels["type"]])
    dists["type"][silent, t[silent]] += 30.0               # the true type the farthest
    types = classes["type"]
    both = combination.fit_combination(proba, dists, classes, labels, {}, dists["type"],
                                       types, silent)
    one = combination.fit_combination(proba, dists, classes, labels, {}, dists["type"],
                                      types)
    f = both.tasks["type"]
    train = (labels["split"] == "train").to_numpy()
    assert f.silent.n_fit == (train & silent).sum() and f.evidence.n_fit == (train & ~silent).sum()
    assert one.tasks["type"].evidence.n_fit == train.sum()
    # the silent rows are the silent model's, literally
    log_ev = f.log_evidence(dists["type"], silent)
    np.testing.assert_array_equal(log_ev[silent], f.silent.log_proba(dists["type"][silent]))
    np.testing.assert_array_equal(log_ev[~silent], f.evidence.log_proba(dists["type"][~silent]))
    test, truth = (labels["split"] == "test").to_numpy(), labels["type"].to_numpy()

    def right(c, mask):           # the calibrated matching alone's share right, test days
        alone = c.matching_alone(dists, silent if c is both else None)["type"].to_numpy()
        return (alone[test & mask] == truth[test & mask]).mean()
    assert right(both, silent) > 0.9 and right(both, ~silent) > 0.9
    assert right(one, silent) < 0.5
    back = combination.Combination.load(both.save(tmp_path / "c.json"))
    assert back.tasks["type"].to_dict() == f.to_dict()
    for task, q in both.posteriors(proba, dists, silent).items():
        np.testing.assert_allclose(q, back.posteriors(proba, dists, silent)[task])
    # a combination saved before the silent events' evidence is refused, with the remedy
    doc = json.loads((tmp_path / "c.json").read_text())
    for task in doc["tasks"].values():
        del task["silent_evidence"]
    (tmp_path / "old.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="combination fit"):
        combination.Combination.load(tmp_path / "old.json")
    # so is one whose weights were chosen by weighted F1 (its file names no version)
    doc = json.loads((tmp_path / "c.json").read_text())
    assert doc.pop("identify") == cavebank.identify.VERSION
    (tmp_path / "f1.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="f1.json.*weighted F1.*combination fit"):
        combination.Combination.load(tmp_path / "f1.json")


def test_votes_tell_a_class_that_the_best_distance_does_not(tmp_path):
    """Events whose best distance per type is uninformative but whose nearest hypotheses
    are mostly of the true type: the evidence fit with the votes names the type, the one
    without them does not; a combination fit without votes is refused by the stage that
    gives them, with the remedy."""
    labels, proba, dists, classes = _labelled(900, seed=5)
    rng = np.random.default_rng(6)
    n = len(labels)
    flat = {"type": 40 + rng.random((n, 3)) * 5, "cat17": 40 + rng.random((n, 2)) * 5,
            "arc": np.full((n, 1), 40.0)}
    t = np.array([classes["type"].index(x) for x in labels["type"]])
    votes = {"type": rng.integers(0, 4, (n, 3)).astype(float)}
    votes["type"][np.arange(n), t] += 8
    votes["cat17"] = np.column_stack([votes["type"][:, :2].sum(1), votes["type"][:, 2]])
    votes["arc"] = votes["type"].sum(1, keepdims=True)
    types = classes["type"]
    voted = combination.fit_combination(proba, flat, classes, labels, {}, flat["type"], types,
                                        votes=votes)
    blind = combination.fit_combination(proba, flat, classes, labels, {}, flat["type"], types)
    test, truth = (labels["split"] == "test").to_numpy(), labels["type"].to_numpy()
    assert voted.tasks["type"].evidence.voted and not blind.tasks["type"].evidence.voted
    right = (voted.matching_alone(flat, votes=votes)["type"].to_numpy() == truth)[test].mean()
    chance = (blind.matching_alone(flat)["type"].to_numpy() == truth)[test].mean()
    assert right > 0.9 and chance < 0.5
    # the weights and the votes travel together through a saved combination
    back = combination.Combination.load(voted.save(tmp_path / "v.json"))
    back.require_votes(tmp_path / "v.json")
    for task, q in voted.posteriors(proba, flat, None, votes).items():
        np.testing.assert_allclose(q, back.posteriors(proba, flat, None, votes)[task])
    with pytest.raises(ValueError, match="give them"):
        back.posteriors(proba, flat)
    blind.save(tmp_path / "b.json")
    with pytest.raises(ValueError, match="b.json.*combination fit"):
        combination.Combination.load(tmp_path / "b.json").require_votes(tmp_path / "b.json")


def test_top_classes_and_group_ranks_by_hand():
    names, p = identify._top(np.array([[0.2, 0.5, 0.3]]), ["A", "B", "C"], 3)
    assert names.tolist() == [["B", "C", "A"]] and p.tolist() == [[0.5, 0.3, 0.2]]
    names, p = identify._top(np.array([[1.0]]), ["C"], 3)       # fewer classes than ranks
    assert names.tolist() == [["C", "", ""]] and np.isnan(p[0, 1:]).all()
    assert identify.group_ranks([3, 3, 5, 8, 8, 8]) == [1, 1, 2, 3, 3, 3]
    assert identify.group_ranks([]) == []


def test_the_store_round_trips_on_memory_and_file_urls(tmp_path):
    day = [dt.date(2025, 1, 31), dt.date(2025, 2, 1), dt.date(2025, 2, 1)]
    table = pd.DataFrame({"event_id": ["20250131-0000", "20250201-0000", "20250201-0001"],
                          "day": day, "type": ["A320", "B738", "Unknown"],
                          "type_p": [0.9, 0.5, 0.4],
                          "top_distances": [[1, 1, 2], [4], []]})
    for url in ("memory://ident-test", f"file://{tmp_path}/ident"):
        assert identify.write_store(table, {"format": identify.FORMAT}, url) == 2
        back = identify.read_identification(url)
        pd.testing.assert_frame_equal(back.drop(columns="top_distances"),
                                      table.drop(columns="top_distances"))
        assert back["top_distances"].map(list).tolist() == [[1, 1, 2], [4], []]
        assert identify.read_meta(url)["format"] == identify.FORMAT
        # a month no longer held is removed
        assert identify.write_store(table.iloc[1:], {"format": identify.FORMAT}, url) == 1
        assert len(identify.read_identification(url)) == 2
    assert sorted(p.name for p in (tmp_path / "ident" / "months").iterdir()) == \
        ["2025-02.parquet"]


def test_a_missing_fusion_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="cavebank combination fit"):
        combination.Combination.load(identify.combination_path(tmp_path, "/data/matches"))


def _crossings(days, types):
    """One 20 s event per movement, ten minutes apart within each day, and its log."""
    start = [pd.Timestamp(d) + pd.Timedelta(minutes=10 * i) for i, d in enumerate(days)]
    events = pd.DataFrame({"day": days, "event_id": [f"e{i}" for i in range(len(days))],
                           "t_start": [s.value for s in start],
                           "t_end": [(s + pd.Timedelta(seconds=20)).value for s in start]})
    log = pd.DataFrame({"t_enter": start, "t_exit": [s + pd.Timedelta(seconds=20)
                                                      for s in start],
                        "kind": "aircraft", "object": types, "cat17": 3, "arc": "C"})
    return events, log


def test_the_vocabulary_comes_from_the_training_split_only():
    # days 1-3 train, 4 validation, 5 test (shares 0.6, 0.2); B738 is frequent only in test
    days = [dt.date(2025, 1, d) for d in (1, 1, 2, 3, 3, 4, 5, 5, 5, 5)]
    types = ["A320", "A320", "A320", "B738", "E190", "A320", "B738", "B738", "B738", "A320"]
    events, log = _crossings(days, types)
    _, labels = dataset.label_events(events, log, min_type_count=2, train_share=0.6,
                                     val_share=0.2)
    assert labels["split"].tolist() == ["train"] * 5 + ["validation"] + ["test"] * 4
    # A320: 3 training events; B738 and E190: 1 each, so Unknown, whatever the test holds
    assert labels["type"].tolist() == ["A320"] * 3 + ["Unknown"] * 2 + ["A320"] + \
        ["Unknown"] * 3 + ["A320"]
    assert dataset.vocabulary(np.array(["A", "A", "B"]), 2) == {"A"}
    # the log's type stays beside the vocabulary's
    assert labels["true_type"].tolist() == types


def test_held_out_types_leave_training_and_validation_and_keep_their_test_events():
    days = [dt.date(2025, 1, d) for d in (1, 1, 2, 3, 3, 4, 5, 5, 5, 5)]
    types = ["A320", "A320", "B738", "B738", "E190", "B738", "B738", "E190", "B738", "A320"]
    events, log = _crossings(days, types)
    held = HeldOutTypes(names=["B738"])
    _, labels = dataset.label_events(events, log, min_type_count=1, train_share=0.6,
                                     val_share=0.2, held_out_types=held)
    h = dataset.HELD_OUT
    assert labels["split"].tolist() == ["train", "train", h, h, "train", h] + ["test"] * 4
    # B738 has no training event left: Unknown to the classifiers, its true type kept
    assert set(labels.loc[labels["true_type"] == "B738", "type"]) == {"Unknown"}
    assert labels.loc[labels["true_type"] == "A320", "type"].tolist() == ["A320"] * 3


def test_held_out_types_drawn_across_arc_letters_outside_the_most_frequent():
    rng = np.random.default_rng(0)
    types = np.array([f"T{i:02d}" for i in range(30)])
    arcs = np.array(list("ABCDE"))[np.arange(30) % 5]
    n = np.arange(30, 0, -1)                      # T00 the most frequent
    t = np.repeat(types, n)
    a = np.repeat(arcs, n)
    split = np.where(rng.random(t.size) < 0.8, "train", "test").astype(object)
    s = HeldOutTypes(count=10, seed=4, skip_most_frequent=10)
    chosen = dataset.held_out(t, a, split, s)
    assert len(chosen) == 10 and len(set(chosen)) == 10
    frequent = pd.Series(t[split == "train"]).value_counts().index[:10]
    assert not set(chosen) & set(frequent)
    letters = pd.Series(dict(zip(types, arcs, strict=True)))[chosen]
    assert letters.value_counts().tolist() == [2] * 5        # letter after letter
    assert dataset.held_out(t, a, split, s) == chosen        # the seed decides
    assert dataset.held_out(t, a, split, HeldOutTypes(count=10, seed=5)) != chosen
    with pytest.raises(ValueError, match="only"):
        dataset.held_out(t, a, split, HeldOutTypes(count=25))


def test_held_out_events_enter_no_part_of_the_combination():
    labels, proba, dists, classes = _labelled(600)
    apart = (labels["type"] == "E190").to_numpy() & (labels["split"] != "test").to_numpy()
    labels.loc[apart, "split"] = dataset.HELD_OUT
    f = _fit(proba, dists, classes, labels, {"models": "m", "matches": "x"})
    shuffled = labels.copy()
    for col in ("type", "true_type", "cat17", "arc"):
        shuffled.loc[apart, col] = np.roll(shuffled.loc[apart, col].to_numpy(), 1)
    shuffled.loc[apart, "true_type"] = "A320"
    g = _fit(proba, dists, classes, shuffled, f.fingerprints)
    assert {t: x.to_dict() for t, x in g.tasks.items()} == \
        {t: x.to_dict() for t, x in f.tasks.items()}
    assert vocabulary.to_dict(g.open) == vocabulary.to_dict(f.open)
