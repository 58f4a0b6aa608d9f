"""The cold start's learning curve: hand-computed points, the bank alone at no history,
the refusal of a store whose H_red a classifier cut."""

import json

import numpy as np
import pandas as pd
import pytest

from cavebank.report import coldstart


def _bank(distances: list[list[float]], types=("X", "Y", "Z"), votes=None,
          labels=None) -> coldstart.BankAnswers:
    d = np.array(distances, dtype=float)
    v = np.zeros_like(d) if votes is None else np.array(votes, dtype=float)
    return coldstart.BankAnswers(np.array([f"e{i}" for i in range(len(d))], dtype=object),
                                 list(types), d, v,
                                 {"type": np.array(labels or types, dtype=object)},
                                 np.zeros(len(d), bool))


def test_class_votes_are_the_sums_of_their_types():
    """By hand: types X and Y are class A, Z is a class the classifier lacks (Unknown)."""
    b = _bank([[1, 2, 3], [4, 5, 6]], votes=[[2, 3, 5], [0, 1, 0]], labels=("A", "A", "Z"))
    got = b.votes_of_classes("type", ["A", "Unknown"])
    np.testing.assert_array_equal(got, [[5, 5], [1, 0]])


def test_with_no_history_the_bank_alone_answers_its_nearest_type():
    """Nearest type by raw distance, the first on a tie, '' for an empty H_red; phi(E)
    has nothing to say."""
    inf = np.inf
    b = _bank([[5, 3, inf], [inf, inf, inf], [2, 2, 9], [7, 1, 0]])
    rows = np.array([0, 1, 2, 3])
    assert list(coldstart.nearest_types(b, rows)) == ["Y", "", "X", "Z"]
    got = coldstart.point_answers(b, rows[1:], None, None)
    assert list(got["CavePerception"]) == list(got["matching alone"]) == ["", "X", "Z"]
    assert list(got["phi(E)"]) == ["", "", ""]


def test_a_point_is_scored_against_the_true_type():
    """By hand: CavePerception A A B D against A A B C is right on A (2) and B (1), wrong
    on C: weighted F1 (2 * 1 + 1 * 1 + 1 * 0) / 4 = 0.75. phi(E) A - B - finds one A of
    two (precision 1, recall 1/2: F1 2/3): (2 * 2/3 + 1) / 4 = 7/12."""
    truth = np.array(["A", "A", "B", "C"])
    days = np.array(["d1", "d2", "d3", "d4"])
    answers = {"phi(E)": np.array(["A", "", "B", ""], dtype=object),
               "CavePerception": np.array(["A", "A", "B", "D"], dtype=object),
               "matching alone": np.array(["B", "A", "B", "C"], dtype=object)}
    row = coldstart.score_point(7, truth, days, answers, 10, 3, n_replicates=200)
    assert row["CavePerception f1"] == pytest.approx(0.75)
    assert row["phi(E) f1"] == pytest.approx(7 / 12)
    assert row["CavePerception accuracy"] == 0.75 and row["phi(E) accuracy"] == 0.5
    assert row["matching alone accuracy"] == 0.75
    assert row["gain"] == pytest.approx(0.75 - 7 / 12)
    assert row["gain_lo"] <= row["gain"] <= row["gain_hi"]
    assert (row["days"], row["train_events"], row["validation_events"]) == (7, 10, 3)


def _table() -> pd.DataFrame:
    return pd.DataFrame({
        "days": [0, 7, 30, 90], "train_events": [0, 100, 400, 1200],
        "validation_events": [0, 30, 100, 300],
        "phi(E) f1": [0.0, 0.10, 0.40, 0.60], "phi(E) accuracy": [0.0, 0.1, 0.4, 0.6],
        "CavePerception f1": [0.20, 0.30, 0.45, 0.61],
        "CavePerception accuracy": [0.2, 0.3, 0.45, 0.61],
        "matching alone f1": [0.20, 0.25, 0.30, 0.30],
        "matching alone accuracy": [0.2, 0.25, 0.3, 0.3],
        "gain": [0.20, 0.20, 0.05, 0.01], "gain_lo": [0.15, 0.12, 0.01, -0.01],
        "gain_hi": [0.25, 0.28, 0.09, 0.03]})


def test_the_catch_up_days_are_read_off_the_curve(tmp_path):
    """phi(E) first reaches the matching alone at 30 days (0.40 >= 0.30); the gain's
    interval first reaches 0 at 90 days."""
    t = _table()
    assert coldstart.catch_up(t) == {"phi_reaches_bank": 30, "gain_ends": 90}
    late = t.assign(**{"phi(E) f1": 0.0, "gain_lo": 0.1})
    assert coldstart.catch_up(late) == {"phi_reaches_bank": None, "gain_ends": None}
    md = coldstart.markdown(t, ["a caveat"])
    assert "| 7 | 100 / 30 | 0.100 (10.0%) | 0.300 (30.0%) | 0.250 (25.0%) | " \
           "+0.200 [+0.120, +0.280] |" in md
    assert "at 30 days" in md and "at 90 days" in md and "a caveat" in md
    png = coldstart.plot(t, tmp_path / "curve.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_a_store_whose_hred_a_classifier_cut_is_refused(tmp_path):
    """The classifier that cut it was trained on the whole history."""
    (tmp_path / "matches.json").write_text(json.dumps({
        "settings": {"reduction": {"category": "cat17"}}, "bank": str(tmp_path / "b")}))
    with pytest.raises(ValueError, match="motion-only"):
        coldstart.bank_answers(str(tmp_path), ["e0"])
