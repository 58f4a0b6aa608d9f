"""Shapes chosen by the ranking (cavebank.calibrate.choice): the greedy choice and its
held-out check against cases worked by hand, ranks against their definition, and a known
shape chosen, exactly, on events that a forward model in that shape recorded."""

import dataclasses
import datetime as dt

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cavebank import codes
from cavebank.calibrate.choice import (
    RankingSample,
    candidates,
    choose_shapes,
    cross_fitted,
    eligible,
    greedy_choice,
    points_of,
    ranks,
    thieves,
    tried,
)
from cavebank.calibrate.shape import RULES, section_of, shaped
from cavebank.forward.bank import sensor_model
from cavebank.forward.hypotheses import HypothesisSpace, load_space
from cavebank.forward.simulate import Motion, simulate_deviation
from cavebank.scene.field import Layout, load_layout
from cavebank.scene.objects import CATALOG, ObjectType, load_objects
from cavebank.settings import RankingShapes, TypeGeometrySearch


def test_the_candidates_are_one_first_step_from_the_rules():
    points = candidates(0.2, 1.0, 0.15, 0.1)
    assert len(points) == 14 and len(set(points)) == 14 and RULES not in points
    assert all(len(p) == len(RULES) and p[5] == 0.0 for p in points)
    # each candidate moves one thing, or the gear height and tyre together
    assert {(u, v) for u, v, w, a, b, m in points if (w, a, b) == (0.0, 0.0, 0.0)} == {
        (u, v) for u in (-0.2, 0.0, 0.2) for v in (-0.2, 0.0, 0.2)} - {(0.0, 0.0)}
    moved = [p for p in points if p[:2] == (0.0, 0.0)]
    assert moved == [(0.0, 0.0, -1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
                     (0.0, 0.0, 0.0, -0.15, 0.0, 0.0), (0.0, 0.0, 0.0, 0.15, 0.0, 0.0),
                     (0.0, 0.0, 0.0, 0.0, -0.1, 0.0), (0.0, 0.0, 0.0, 0.0, 0.1, 0.0)]
    # a step of 0 leaves its pair out: the candidates before the engines' height
    assert candidates(0.2, 1.0, 0.0, 0.0) == points[:10]
    assert candidates(0.2, 1.0, 0.0, 0.1) == points[:10] + points[12:]
    # the finer engine shift comes next, fore and aft, then the moments down and up
    fine = [(0.0, 0.0, -0.5, 0.0, 0.0, 0.0), (0.0, 0.0, 0.5, 0.0, 0.0, 0.0)]
    assert candidates(0.2, 1.0, 0.15, 0.1, 0.5) == points + fine
    assert candidates(0.2, 1.0, 0.15, 0.1, 0.5, 0.3) == points + fine + [
        (0.0, 0.0, 0.0, 0.0, 0.0, -0.3), (0.0, 0.0, 0.0, 0.0, 0.0, 0.3)]
    assert candidates(0.2, 1.0, 0.15, 0.1, 0.0, 0.3) == points + [
        (0.0, 0.0, 0.0, 0.0, 0.0, -0.3), (0.0, 0.0, 0.0, 0.0, 0.0, 0.3)]


@pytest.mark.parametrize(("key", "step"), [("engine_fine_step_m", 0.5),
                                           ("moment_log_step", 0.3)])
def test_a_later_step_of_0_keeps_the_fingerprint_of_before(key, step):
    from cavebank.calibrate.store import fingerprinted
    from cavebank.settings import calibration_settings
    s = calibration_settings()

    def with_step(value):
        return s.model_copy(update={"type_geometry": s.type_geometry.model_copy(
            update={key: value})})
    # at 0 the settings dump as they did before the field existed; otherwise it is held
    before = with_step(0.0).model_dump()
    for k in ("engine_fine_step_m", "moment_log_step"):
        if not before["type_geometry"][k]:
            del before["type_geometry"][k]
    assert key not in before["type_geometry"]
    assert fingerprinted(with_step(0.0)) == before
    assert fingerprinted(with_step(step))["type_geometry"][key] == step
    assert fingerprinted(with_step(step)) != fingerprinted(with_step(0.0))


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 6), st.integers(1, 5)),
              elements=st.sampled_from([0.0, 0.25, 0.5, 0.75, 1.0])), st.data())
def test_ranks_are_one_plus_the_types_strictly_nearer(d, data):
    truth = np.array(data.draw(st.lists(st.integers(0, d.shape[1] - 1), min_size=d.shape[0],
                                        max_size=d.shape[0])))
    expect = [1 + sum(d[k, j] < d[k, truth[k]] for j in range(d.shape[1]))
              for k in range(d.shape[0])]
    assert ranks(d, truth).tolist() == expect


def test_the_greedy_choice_by_hand():
    """Four events, three types, top 1; events 0 and 1 are type 0's, event 2 type 1's,
    event 3 type 2's. At the rules only event 0 is a hit (each other event has a type
    nearer than its own)."""
    base = np.array([[0.2, 0.6, 0.7],
                     [0.5, 0.3, 0.8],
                     [0.1, 0.2, 0.9],
                     [0.4, 0.9, 0.5]])
    truth = np.array([0, 0, 1, 2])
    columns = {0: np.array([
        [0.1, 0.2, 0.3, 0.6],    # every event a hit: 4, own 2
        [0.9, 0.1, 0.5, 0.9],    # event 0 lost, 1, 2, 3 hit: 3, own 1
        [0.9, 0.9, 0.9, 0.9],    # events 2, 3 hit: 2, own 0
    ])}
    assert (ranks(base, truth) <= 1).tolist() == [True, False, False, False]
    chosen, trace = greedy_choice(base, truth, columns, [0], top=1)
    assert chosen == {0: 0}
    assert trace.iloc[0][["score_before", "score_after", "own_before", "own_after"]].tolist() \
        == [1, 4, 1, 2]
    # without the best candidate the next is chosen; the first of equals wins
    chosen, _ = greedy_choice(base, truth, {0: columns[0][[1, 1, 2]]}, [0], top=1)
    assert chosen == {0: 0}


def test_a_candidate_that_costs_its_own_events_is_refused():
    """Pushing type 0 away wins events 1 and 2 (type 1's) but loses event 0, its own."""
    base = np.array([[0.1, 0.5], [0.2, 0.3], [0.2, 0.3]])
    truth = np.array([0, 1, 1])
    columns = {0: np.array([[0.9, 0.9, 0.9]])}
    assert (ranks(base, truth) <= 1).sum() == 1
    assert (ranks(np.column_stack([columns[0][0], base[:, 1]]), truth) <= 1).sum() == 2
    chosen, trace = greedy_choice(base, truth, columns, [0], top=1)
    assert chosen == {} and trace["candidate"].tolist() == [-1]


def test_the_graded_objective_by_hand():
    """Top 3, ranks 1, 2, 3, 4 and 7 score 3, 2, 1, 0 and 0 (with top 1 it is the hits).
    Two events of type 0 at ranks 2 and 2 (graded 4), a candidate that takes one to rank
    1 and the other to rank 3 (graded 4 too, hits unchanged) is not kept; one that takes
    both to rank 1 (graded 6) is."""
    r = np.array([1, 2, 3, 4, 7])
    assert points_of(r, 3, "graded").tolist() == [3, 2, 1, 0, 0]
    assert points_of(r, 1, "graded").tolist() == points_of(r, 1, "hits").tolist()
    assert points_of(r, 3, "hits").tolist() == [1, 1, 1, 0, 0]
    with pytest.raises(ValueError, match="objective"):
        points_of(r, 3, "mean")
    base = np.array([[0.5, 0.4, 0.6, 0.9],     # type 0 at rank 2
                     [0.5, 0.9, 0.4, 0.6]])    # type 0 at rank 2
    truth = np.array([0, 0])
    columns = {0: np.array([[0.3, 0.65],       # ranks 1 and 3
                            [0.3, 0.3]])}      # ranks 1 and 1
    chosen, trace = greedy_choice(base, truth, {0: columns[0][:1]}, [0], 3, "graded")
    assert chosen == {} and trace.iloc[0][["score_before", "score_after"]].tolist() == [4, 4]
    chosen, trace = greedy_choice(base, truth, columns, [0], 3, "graded")
    assert chosen == {0: 1} and trace.iloc[0]["score_after"] == 6
    # by the hits neither candidate gains: both events are hits at the rules
    assert greedy_choice(base, truth, columns, [0], 3, "hits")[0] == {}


def test_thieves_by_hand():
    """Top 1. Events 0-2 are type 0's, event 3 type 1's. Type 2 is nearest for events 0
    and 1 (misses), type 3 for event 2 (a miss) and type 0 for event 3 (a miss). So the
    thieves are 2 (twice), then 0 and 3 (once each, by column); a type not allowed is
    left out, and the eligible types come first in what is tried."""
    base = np.array([[0.5, 0.9, 0.1, 0.8],
                     [0.5, 0.9, 0.2, 0.8],
                     [0.5, 0.9, 0.8, 0.3],
                     [0.1, 0.5, 0.9, 0.9]])
    truth = np.array([0, 0, 0, 1])
    every = np.ones(4, bool)
    assert thieves(base, truth, 1, 5, every) == [2, 0, 3]
    assert thieves(base, truth, 1, 1, every) == [2]
    assert thieves(base, truth, 1, 5, np.array([True, True, False, True])) == [0, 3]
    assert tried(base, truth, 2, 1, 5, every) == [0, 2, 3]
    # a thief with no events of its own is tried, and pushed away where that gains
    columns = {2: np.array([[0.9, 0.9, 0.9, 0.9]])}
    chosen, trace = greedy_choice(base, truth, columns, [2], top=1)
    assert chosen == {2: 0} and trace.iloc[0][["score_before", "score_after"]].tolist() == [0, 2]


def test_eligible_types_the_most_frequent_first():
    assert eligible(np.array([2, 1, 1, 3, 3, 2, 0]), 2) == [1, 2, 3]
    assert eligible(np.array([2, 2, 1, 1, 1]), 1) == [1, 2]


def test_the_held_out_ranks_use_the_choice_made_without_the_fold():
    """Type 0's one candidate helps the fold-0 events and hurts none: chosen on fold 0,
    it ranks fold 1's events; chosen on fold 1, where it does nothing, it is not."""
    base = np.array([[0.5, 0.3],      # fold 0, type 0: miss; the candidate's 0.1 hits
                     [0.5, 0.3],      # fold 0, type 0: miss; hits
                     [0.5, 0.3],      # fold 1, type 0: miss at the rules; 0.1 hits
                     [0.2, 0.3]])     # fold 1, type 0: hit either way
    truth = np.array([0, 0, 0, 0])
    columns = {0: np.array([[0.1, 0.1, 0.1, 0.1]])}
    fold = np.array([0, 0, 1, 1])
    held = cross_fitted(base, truth, columns, fold, min_events=1, top=1)
    # fold 1 held out: chosen on fold 0 (2 more hits) -> events 2, 3 at the candidate
    # fold 0 held out: on fold 1 the candidate gains event 2 -> chosen too
    assert held.tolist() == [1, 1, 1, 1]
    columns = {0: np.array([[0.1, 0.1, 0.5, 0.5]])}
    held = cross_fitted(base, truth, columns, fold, min_events=1, top=1)
    # fold 1 held out: chosen on fold 0 -> event 2 stays at 0.5 > 0.3 (rank 2), event 3
    # at 0.5 > 0.3 (rank 2); fold 0 held out: on fold 1 the candidate loses event 3 -> not
    # chosen, events 0, 1 at the rules (rank 2)
    assert held.tolist() == [2, 2, 2, 2]


def _search(workers: int, moment_log_step: float = 0.0) -> TypeGeometrySearch:
    return TypeGeometrySearch(method="ranking", min_passes=3, rounds=1, log_step=0.2,
                              engine_step_m=1.0, engine_height_log_step=0.0,
                              engine_lateral_log_step=0.0, moment_log_step=moment_log_step,
                              workers=workers,
                              ranking=RankingShapes(events=12, seed=0, min_events=2, top=1,
                                                    objective="hits", thieves=0, lines=None,
                                                    folds=2))


def _recorded(tmp_path_factory, truth: dict[str, ObjectType]
              ) -> tuple[RankingSample, HypothesisSpace, Layout]:
    """Twelve events of the A320 and the B738, alternately, recorded by ``truth``'s objects
    at seeded motions (with the noise the choice draws for their columns), on a space of
    the A320, its twin the A20N, and four other types."""
    doc = yaml.safe_load((CATALOG / "spaces" / "demo.yaml").read_text())
    doc["objects"]["types"] = ["A320", "A20N", "A319", "A321", "B738", "CRJ9"]
    space_yaml = tmp_path_factory.mktemp("choice") / "space.yaml"
    space_yaml.write_text(yaml.safe_dump(doc))
    space = load_space(space_yaml, load_objects())
    layout, model = load_layout(space.layout), sensor_model(space)
    types = list(space.types)
    rng = np.random.default_rng(1)
    rows, motions, x = [], [], []
    for k in range(12):
        t = "A320" if k % 2 == 0 else "B738"
        m = Motion(1 if k % 3 else -1, float(rng.uniform(3, 9)), float(rng.normal(0, 1.5)),
                   float(rng.normal(0, 1.0)), space.start_position)
        dev = simulate_deviation(truth[t], layout, m, model,
                                 np.random.default_rng([space.seed, types.index(t)]))
        rows.append({"event_id": f"e{k}", "day": dt.date(2024, 1, 1 + k), "type": t,
                     "motion_source": "log"})
        motions.append(m)
        x.append(codes.log_deviation(codes.encode(dev, dev > 0)))
    return RankingSample(pd.DataFrame(rows), motions, x), space, layout


@pytest.fixture(scope="module")
def known_shape(tmp_path_factory):
    """Events that a forward model recorded with the A320 in a known shape (lower wheels,
    narrower tyres: a candidate) and the B738 by the rules, and the choice made on them.

    The geometry gives the A20N (the A320's twin but for 1 t of take-off mass) that shape
    too, so that at the rules the A20N, not the A320, is nearest to the A320's events:
    only the A320 in its own shape comes nearer still."""
    geometry = yaml.safe_load((CATALOG / "geometry.yaml").read_text())
    h = geometry["magnetics"]["gear_height_m"]
    section = section_of((-0.2, -0.2, 0.0, 0.0, 0.0, 0.0), h)
    geometry["type_geometry"] = {"A20N": section}
    objects = load_objects()
    truth = {"A320": shaped(objects["A320"], geometry, section), "B738": objects["B738"]}
    sample, space, layout = _recorded(tmp_path_factory, truth)
    args = (sample, geometry, space, layout)
    return choose_shapes(*args, _search(1)), section, args


def test_a_type_factor_that_takes_a_type_from_its_events_is_undone(tmp_path_factory):
    """The calibrated geometry doubles the A320's moments (a type factor of 2) while its
    events were recorded at the laws: its twin the A20N, at the laws, is nearest to them.
    With the moments' candidates one ln 2 either way, the ranking gives the A320 the
    factor 1/2 (so back to the laws) and its events rank it first; without them it
    cannot."""
    geometry = yaml.safe_load((CATALOG / "geometry.yaml").read_text())
    h = geometry["magnetics"]["gear_height_m"]
    objects = load_objects()
    sample, space, layout = _recorded(tmp_path_factory,
                                      {"A320": objects["A320"], "B738": objects["B738"]})
    geometry["magnetics"]["type_factor"] = {"A320": 2.0}
    args = (sample, geometry, space, layout)
    choice = choose_shapes(*args, _search(1, moment_log_step=float(np.log(2.0))))
    s = choice.sample.set_index("event_id")
    a320 = s[s["type"] == "A320"]
    assert (a320["rank_rules"] > 1).all() and (a320["rank_chosen"] == 1).all()
    assert choice.type_geometry == {"A320": section_of((0.0,) * 5 + (-np.log(2.0),), h)}
    assert choice.type_geometry["A320"]["moment_factor"] == 0.5
    assert "A320" not in choose_shapes(*args, _search(1)).type_geometry


def test_a_known_shape_is_chosen_exactly(known_shape):
    choice, section, _ = known_shape
    s = choice.sample.set_index("event_id")
    a320 = s[s["type"] == "A320"]
    # at the rules the A20N in the A320's shape is nearer to its events
    assert (a320["rank_rules"] > 1).all()
    assert choice.type_geometry == {"A320": section}
    assert choice.accepted and choice.share["held_out"] > choice.share["rules"]
    assert (a320["rank_chosen"] == 1).all()
    # the B738s were recorded by the rules: they keep them
    assert not bool(choice.table.set_index("type").loc["B738", "chosen"])
    assert choice.share["chosen"] == pytest.approx(np.mean(s["rank_chosen"] <= 1))
    assert choice.share["rules"] == pytest.approx(np.mean(s["rank_rules"] <= 1))


def test_an_event_that_tells_no_type_apart_is_a_miss(known_shape):
    """An event without a counted cell ties every type: rank 0 in every column and a miss
    in the shares (as cavebank fidelity counts it), and the choice is the same."""
    choice, _, (sample, geometry, space, layout) = known_shape
    empty = dataclasses.replace(sample, events=pd.concat(
        [sample.events, pd.DataFrame([{"event_id": "empty", "day": dt.date(2024, 2, 1),
                                       "type": "B738", "motion_source": "log"}])],
        ignore_index=True), motions=[*sample.motions, sample.motions[1]],
        deviations=[*sample.deviations, np.zeros_like(sample.deviations[1])])
    more = choose_shapes(empty, geometry, space, layout, _search(1))
    row = more.sample.set_index("event_id").loc["empty"]
    assert (row["rank_rules"], row["rank_chosen"], row["rank_held_out"]) == (0, 0, 0)
    n = len(sample.motions)
    assert more.share["rules"] == pytest.approx(choice.share["rules"] * n / (n + 1))
    assert more.type_geometry == choice.type_geometry


def test_the_process_pool_chooses_as_one_process_does(known_shape):
    choice, _, args = known_shape
    pooled = choose_shapes(*args, _search(2))
    assert pooled.type_geometry == choice.type_geometry
    pd.testing.assert_frame_equal(pooled.table, choice.table)
    pd.testing.assert_frame_equal(pooled.sample, choice.sample)
