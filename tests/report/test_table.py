"""The scoring path of Table 1 and the group ranks on small hand-made tables, with the
expectations worked by hand."""

import math

import numpy as np
import pandas as pd
import pytest

from cavebank.classify import models
from cavebank.report import table as report

CLASSES = {"type": ["A320", "B738", "Unknown"], "cat17": ["3", "5"], "arc": ["C", "D"]}


def _table(**cols):
    return pd.DataFrame(cols)


def test_rows_are_weighted_precision_recall_f1_by_hand():
    truth = _table(type=["A320", "A320", "B738", "Unknown"], cat17=["3", "3", "3", "5"],
                   arc=["C", "C", "C", "D"])
    answers = _table(type=["A320", "B738", "B738", "Unknown"], cat17=["3", "3", "5", "5"],
                     arc=["C", "C", "C", "D"])
    rows = {r["task"]: r for r in report.score("M", truth, answers, CLASSES)}
    # type: A320 P 1/1 R 1/2 F 2/3 (support 2); B738 P 1/2 R 1 F 2/3 (1); Unknown 1 1 1 (1)
    assert rows["type"]["precision"] == pytest.approx((2 * 1 + 0.5 + 1) / 4)
    assert rows["type"]["recall"] == pytest.approx((2 * 0.5 + 1 + 1) / 4)
    assert rows["type"]["f1"] == pytest.approx((2 * 2 / 3 + 2 / 3 + 1) / 4)
    # cat17: "3" P 2/2 R 2/3 F 0.8 (support 3); "5" P 1/2 R 1 F 2/3 (1)
    assert rows["cat17"]["f1"] == pytest.approx((3 * 0.8 + 2 / 3) / 4)
    assert rows["arc"]["f1"] == 1.0 and rows["arc"]["scored"]


def test_the_unknown_rule_uses_the_classifiers_classes_not_the_test_labels():
    # C172 is not a type class: predicted, it is Unknown (and right on an Unknown event);
    # an empty answer (H_red empty) is Unknown too
    got = report.as_type_classes(np.array(["C172", "A320", "", "B738"]), CLASSES["type"])
    assert got.tolist() == ["Unknown", "A320", "Unknown", "B738"]
    truth = _table(type=["Unknown", "A320"], cat17=["3", "5"], arc=["C", "D"])
    answers = _table(type=["C172", "A320"], cat17=["3", "5"], arc=["C", "D"])
    rows = {r["task"]: r for r in report.score("M", truth, answers, CLASSES)}
    assert rows["type"]["f1"] == 1.0
    # a type class missing from the test split stays a wrong answer, never Unknown
    answers = _table(type=["B738", "A320"], cat17=["3", "5"], arc=["C", "D"])
    rows = {r["task"]: r for r in report.score("M", truth, answers, CLASSES)}
    # Unknown: P 0 (nothing predicted Unknown) -> F 0; A320 F 1; B738 no support
    assert rows["type"]["f1"] == pytest.approx(0.5)


def test_a_task_with_one_class_is_not_scored():
    truth = _table(type=["Unknown"] * 3, cat17=["3", "5", "5"], arc=["C", "C", "C"])
    answers = _table(type=["Unknown"] * 3, cat17=["3", "3", "5"], arc=["C", "C", "D"])
    rows = report.score("Random", truth, answers, {**CLASSES, "type": ["Unknown"]})
    by = {r["task"]: r for r in rows}
    assert not by["type"]["scored"] and math.isnan(by["type"]["f1"])
    assert not by["arc"]["scored"]          # one class in the test split
    assert by["cat17"]["scored"]
    md = report.table1_markdown(models.table1(rows))
    assert md.count(report.NOT_SCORED) == 2 and "1.000" not in md


def test_only_the_best_value_of_a_column_is_bold():
    rows = []
    for name, f in (("A", 0.5), ("B", 0.7), ("C", 0.7001), ("D", 0.2)):
        rows += [{"model": name, "task": t, "precision": f, "recall": f / 2, "f1": f}
                 for t in ("arc", "cat17", "type")]
    rows[0]["recall"] = 0.9                 # A's arc recall is that column's best
    md = report.table1_markdown(models.table1(rows)).splitlines()
    row = {line.split("|")[1].strip(): line for line in md[2:]}
    # B and C show the same three decimals: both bold; A only for its arc recall
    assert row["B"].count("**0.700**") == 6 and row["C"].count("**0.700**") == 6
    assert row["B"].count("**0.350**") == 2          # not the arc recall: A's 0.900
    assert row["A"].count("**") == 2 and "**0.900**" in row["A"]
    assert "**" not in row["D"]


def test_group_rank_histogram_and_share_by_hand():
    ranks = np.array([1, 1, 2, 3, 4, 25, 0, 0, -1, -1])   # -1: truth unknown, left out
    counts, share = report.rank_counts(ranks)
    assert len(counts) == report.MAX_RANK + 2
    assert counts[:4] == [2, 1, 1, 1] and sum(counts[4:report.MAX_RANK]) == 0
    assert counts[-2] == 1 and counts[-1] == 2       # beyond 20; not in H_red
    assert share == pytest.approx(4 / 8)
    assert math.isnan(report.rank_counts(np.array([-1]))[1])


def test_the_trivial_ranking_is_the_training_splits_three_most_frequent_by_hand():
    # training: A x3, B x2, C x2, D x1 -> top three A, B, C (the B-C tie by label)
    train = _table(true_type=list("AAABBCCD"), cat17=list("55533333"), arc=list("CCCCCCCC"))
    test = _table(true_type=list("ABDDE"), cat17=list("55559"), arc=list("CCCDD"))
    f = report.frequent_classes(train, test)
    assert f["top3_type"] == pytest.approx(2 / 5)
    # per class: A 1, B 1, D 0 (two events, once), E 0 -> 2 / 4
    assert f["per_class_top3_type"] == pytest.approx(2 / 4)
    assert f["top3_cat17"] == pytest.approx(4 / 5) and f["top3_arc"] == pytest.approx(3 / 5)


def test_days_since_training_are_counted_apart():
    import datetime as dt

    d = [dt.date(2025, 1, k) for k in (1, 2, 3, 3)]
    ident = _table(event_id=["a", "b", "c", "d"], day=d, type=["A320", "B738", "B738", "C172"],
                   cat17=["3", "3", "3", "5"], arc=["C", "C", "C", "B"],
                   phi_type=["A320", "B738", "A320", "C172"], phi_cat17=["3"] * 4,
                   phi_arc=["C"] * 4)
    ranked = _table(event_id=["a", "b", "c", "d"], true_type=["A320", "", "B738", "C172"],
                    true_cat17=["3", "", "3", "5"], true_arc=["C", "", "C", "B"])
    s = report.since_training(ident, ranked, dt.date(2025, 1, 2), CLASSES["type"])
    assert s["events"] == 2 and s["days"] == 1 and s["labelled"] == 2
    assert s["agreement_with_phi"] == {"type": 0.5, "cat17": 0.5, "arc": 0.5}
    # the log's C172 is Unknown for the type classes, the answer C172 too: both wrong/right
    # by the same rule as Table 1 (answer C172 is not Unknown here, so wrong)
    assert s["f1"]["arc"] == 1.0 and s["arc_mix"] == {"C": 0.5, "B": 0.5}


def test_every_type_scores_the_true_type_by_training_support_by_hand():
    test = _table(true_type=["A320", "A320", "P180", "SF50"])
    counts = pd.Series({"A320": 25, "P180": 3})           # SF50: no training event
    t = report.every_type(test, counts, {"phi": ["A320", "A320", "Unknown", "Unknown"],
                                         "open": ["A320", "B738", "P180", "P180"]})
    t = t.set_index(["model", "group"])
    assert t.loc[("phi", "all"), "events"] == 4 and t.loc[("phi", "1-19"), "events"] == 1
    # phi: A320 P 1 R 1 (support 2); P180, SF50 recall 0: weighted F1 2/4
    assert t.loc[("phi", "all"), "f1"] == pytest.approx(0.5)
    assert t.loc[("phi", "none"), "accuracy"] == 0.0
    # open: A320 P 1 R 1/2 F 2/3 (2); P180 P 1/2 R 1 F 2/3 (1); SF50 0 (1)
    assert t.loc[("open", "all"), "f1"] == pytest.approx((2 * 2 / 3 + 2 / 3) / 4)
    assert t.loc[("open", "1-19"), "accuracy"] == 1.0
    assert t.loc[("open", "20 or more"), "accuracy"] == 0.5
    md = report.every_type_markdown(t.reset_index())
    assert "| open | 0.500 (50.0%) |" in md and "none (1 events)" in md


def test_every_type_gain_is_the_f1_difference_with_an_interval_around_it():
    """The same four events: the open row's F1 (2 * 2/3 + 2/3) / 4 = 0.5 against phi's
    0.5: a gain of 0; the interval holds it."""
    test = _table(true_type=["A320", "A320", "P180", "SF50"], day=["d1", "d1", "d2", "d3"])
    answers = {"phi(E)": ["A320", "A320", "Unknown", "Unknown"],
               "CP, open vocabulary": ["A320", "B738", "P180", "P180"],
               "CP: matching alone": ["B738", "B738", "B738", "B738"]}
    (g,) = report.every_type_gains(test, answers, n_replicates=300)
    assert g["model"] == "CP, open vocabulary" and g["over"] == "phi(E)"
    assert g["gain"] == pytest.approx(0.0) and g["low"] <= 0.0 <= g["high"]


def test_the_hub_is_the_most_often_nearest_type_by_hand():
    """Ten events: P180 nearest for 5 (true for 1), A320 for 3 (true for 6: a ratio of
    0.56), one empty H_red left out; B738 nearest for 1 (true for 3). Shares are
    of the 9 events with a nearest type for the nearest side, of all 10 for the truth."""
    nearest = ["P180"] * 5 + ["A320"] * 3 + ["B738", ""]
    truth = ["A320"] * 6 + ["P180"] + ["B738"] * 3
    h = report.hub(np.array(nearest), np.array(truth))
    assert h["type"] == "P180" and h["rate"] == pytest.approx(5 / 9)
    assert h["true_share"] == pytest.approx(0.1)
    assert h["worst"] == "P180" and h["worst_ratio"] == pytest.approx((5 / 9) / 0.1)
    # over 3 times its share: P180 alone (5.6); A320 0.56, B738 0.37
    assert h["n_over"] == 1 and h["over_share"] == pytest.approx(5 / 9)
    never = report.hub(np.array(["SF50", "A320"]), np.array(["A320", "A320"]))
    assert never["worst"] == "SF50" and never["worst_ratio"] == np.inf
    assert never["n_over"] == 1 and never["over_share"] == pytest.approx(0.5)
    # a type nearest for less than the floor is not counted, however rare it is as truth
    rare = report.hub(np.array(["A320"] * 199 + ["LNP4"]), np.array(["A320"] * 200))
    assert rare["n_over"] == 0 and rare["over_share"] == 0.0


def test_a_bank_fitted_on_another_archive_is_said_so(tmp_path, monkeypatch):
    import json

    from cavebank.forward import bank
    from cavebank.report.table import bank_provenance

    here, there = tmp_path / "archive", tmp_path / "elsewhere"
    matches = tmp_path / "matches"
    matches.mkdir()
    (matches / "matches.json").write_text(json.dumps({"bank": "B", "archive": str(here)}))
    records = {"prior": None, "own": {"fingerprint": "f", "site": {"archive": str(here)}},
               "other": {"fingerprint": "f", "site": {"archive": str(there)}}}
    said = {}
    for kind, record in records.items():
        monkeypatch.setattr(bank, "read_calibration_record", lambda url, r=record: r)
        said[kind] = bank_provenance("CP", str(matches))
    assert said["own"] is None
    assert "prior geometry" in said["prior"]
    assert "fitted elsewhere" in said["other"] and str(there) in said["other"]


def test_a_bank_fitted_on_a_copy_of_this_archive_is_this_sites(tmp_path, monkeypatch, paper):
    """A calibration fitted on the archive at another path (copied, or moved to a
    cluster's storage) whose movement log's digest is this archive's is not another
    site's; another digest, or none (a calibration before the digest was kept), is."""
    import json
    import shutil

    from cavebank.forward import bank
    from cavebank.readings import archive
    from cavebank.report.table import bank_provenance
    from tests.conftest import archive_with_log

    there, here = tmp_path / "fitted", tmp_path / "archive"
    archive_with_log(paper, str(there), ["A320"])
    shutil.copytree(there, here)
    matches = tmp_path / "matches"
    matches.mkdir()
    (matches / "matches.json").write_text(json.dumps({"bank": "B", "archive": str(here)}))
    digest = archive.movements_digest(str(there))
    said = {}
    for kind, moved in (("copy", digest), ("other", "0" * 64), ("none", None)):
        site = {"archive": str(there)} | ({"movements": moved} if moved else {})
        monkeypatch.setattr(bank, "read_calibration_record",
                            lambda url, s=site: {"fingerprint": "f", "site": s})
        said[kind] = bank_provenance("CP", str(matches))
    assert said["copy"] is None
    assert "fitted elsewhere" in said["other"] and "fitted elsewhere" in said["none"]


def test_training_support_counts_the_true_types_training_events_by_hand():
    """The log's true type where the split keeps it (a type scored Unknown counted as
    itself), else the scored type; a type training never saw has 0."""
    labels = pd.DataFrame({
        "split": ["train", "train", "train", "validation", "test", "test", "test"],
        "type": ["A320", "Unknown", "A320", "B738", "A320", "Unknown", "B738"],
        "true_type": ["A320", "C172", "A320", "B738", "A320", "C172", "B738"]})
    test = labels[labels["split"] == "test"]
    assert report.training_support(labels, test).tolist() == [2, 1, 0]
    plain = labels.drop(columns="true_type")
    assert report.training_support(plain, plain[plain["split"] == "test"]).tolist() == \
        [2, 1, 0]
