"""Two runs of one test split paired event by event, on hand-made events worked by hand,
the intervals against the literal bootstrap."""

import numpy as np
import pandas as pd
import pytest

from cavebank.report import comparison
from cavebank.report.bootstrap import day_bootstrap_literal, interval
from cavebank.settings import TASKS


def _run(cp_type, rank_type, name="CP", arc=("C", "C", "C", "D")):
    """Four test events of days d1, d1, d2, d3; true types A, A, B, C with 400, 400, 50
    and 0 training events; every other answer and rank right."""
    truth = {"type": ["A", "A", "B", "C"], "cat17": ["3", "3", "3", "5"], "arc": list(arc)}
    ev = {"results": name, "event_id": [10, 11, 12, 13], "day": ["d1", "d1", "d2", "d3"],
          "support": [400, 400, 50, 0]}
    for t in TASKS:
        ev[f"true_{t}"] = truth[t]
        for p in comparison.ANSWERS:
            ev[f"{p}_{t}"] = truth[t]
        for p in comparison.RANKS:
            ev[f"{p}_{t}"] = [1, 1, 1, 1]
    ev["cavebank_type"] = list(cp_type)
    ev["rank_type"] = list(rank_type)
    return pd.DataFrame(ev)[list(comparison.COLUMNS)]


def _figure(table, task, figure):
    (row,) = table[(table["task"] == task) & (table["figure"] == figure)].to_dict("records")
    return row


def test_each_figure_beside_the_other_runs_by_hand():
    this = _run(["A", "A", "B", "B"], [1, 2, 5, -1])
    other = _run(["A", "B", "B", "B"], [1, 4, 3, -1])
    t = comparison.paired_runs(this, other, n_replicates=400)
    f1 = _figure(t, "type", "CavePerception")
    # this: A P 1 R 1 (support 2), B P 1/2 R 1 F 2/3 (1), C 0 (1): (2 + 2/3) / 4
    # other: A P 1 R 1/2 F 2/3 (2), B P 1/3 R 1 F 1/2 (1), C 0 (1): (4/3 + 1/2) / 4
    assert f1["value"] == pytest.approx(2 / 3) and f1["base"] == pytest.approx(11 / 24)
    assert f1["difference"] == pytest.approx(5 / 24) and f1["events"] == 4
    # the interval is the literal bootstrap's of the same draws
    lo, hi = interval(day_bootstrap_literal(this["true_type"], this["cavebank_type"],
                                            other["cavebank_type"], this["day"], 400))
    assert (f1["lo"], f1["hi"]) == pytest.approx((lo, hi))
    # group ranks: the rank -1 event (truth unknown) is not counted; 2 of 3 in both
    g = _figure(t, "type", "group ranks 1-3")
    assert (g["events"], g["value"], g["base"], g["difference"]) == (3, 2 / 3, 2 / 3, 0.0)
    frequent = _figure(t, "type", "group ranks 1-3, true type with 300 or more training "
                                  "events")
    assert (frequent["events"], frequent["value"], frequent["base"]) == (2, 1.0, 0.5)
    middle = _figure(t, "type", "group ranks 1-3, true type with 30-299 training events")
    assert (middle["value"], middle["base"], middle["difference"]) == (0.0, 1.0, -1.0)
    rare = _figure(t, "type", "group ranks 1-3, true type with fewer than 30 training "
                              "events")
    assert rare["events"] == 0 and np.isnan(rare["value"])
    # every other answer is right in both runs: F1 1, a difference of 0
    same = t[(t["task"] != "type") | (t["figure"] != "CavePerception")].dropna()
    same = same[~same["figure"].str.startswith("group ranks")]
    assert (same["difference"] == 0).all() and (same["lo"] == 0).all()


def test_a_run_against_itself_differs_by_nothing():
    this = _run(["A", "B", "C", "B"], [2, 7, 1, 3])
    t = comparison.paired_runs(this, this.copy(), n_replicates=200)
    assert set(t["task"]) == set(TASKS)
    n = t.dropna()
    assert (n["difference"] == 0).all() and (n["lo"] == 0).all() and (n["hi"] == 0).all()
    md = comparison.paired_markdown(t, "other/report")
    # A: P 1 R 1/2 F 2/3 (support 2); B and C never right: (4/3) / 4
    assert "| CP | type | CavePerception | 4 | 0.333 | 0.333 | +0.000 [+0.000, +0.000] |" \
        in md and "+0.0 [+0.0, +0.0]" in md


def test_a_task_of_one_class_is_left_out():
    t = comparison.paired_runs(_run("AABC", [1] * 4, arc="CCCC"),
                               _run("AABC", [1] * 4, arc="CCCC"), n_replicates=50)
    assert "arc" not in set(t["task"]) and {"type", "cat17"} <= set(t["task"])


def test_other_events_or_names_are_refused():
    this = _run("AABC", [1] * 4)
    other = this.copy()
    other.loc[3, "event_id"] = 99
    with pytest.raises(ValueError, match="results CP: field event_id"):
        comparison.paired_runs(this, other)
    truth = this.copy()
    truth.loc[0, "true_cat17"] = "5"
    with pytest.raises(ValueError, match="other truth"):
        comparison.paired_runs(this, truth)
    with pytest.raises(ValueError, match=r"no results store of this report \(CP\) is in "
                                         r"the other \(CP2\)"):
        comparison.paired_runs(this, _run("AABC", [1] * 4, name="CP2"))


def test_event_answers_takes_the_ranks_of_each_event_and_minus_one_where_none():
    test = pd.DataFrame({"event_id": [5, 3], "day": ["d1", "d2"], "type": ["A", "B"],
                         "cat17": ["3", "5"], "arc": ["C", "D"]})
    answers = pd.DataFrame({c: ["x", "y"] for t in TASKS
                            for c in (t, f"restricted_{t}", f"matching_{t}", f"alone_{t}")})
    ranked = pd.DataFrame({"event_id": [3, 8], **{f"{p}_{t}": [4, 9] for p in
                                                   comparison.RANKS for t in TASKS}})
    e = comparison.event_answers("CP", test, answers, ranked, pd.Series([12, 0]))
    assert list(e.columns) == list(comparison.COLUMNS)
    assert e["rank_type"].tolist() == [-1, 4] and e["class_rank_arc"].tolist() == [-1, 4]
    assert e["true_cat17"].tolist() == ["3", "5"] and e["support"].tolist() == [12, 0]
    assert e["cavebank_type"].tolist() == ["x", "y"]


def test_the_differences_are_drawn(tmp_path):
    t = comparison.paired_runs(_run(["A", "A", "B", "B"], [1, 2, 5, -1]),
                               _run(["A", "B", "B", "B"], [1, 4, 3, -1]), n_replicates=100)
    png = comparison.plot_paired(t, tmp_path / "against.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10000
