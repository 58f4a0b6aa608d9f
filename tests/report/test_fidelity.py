"""Forward-model fidelity against independent expectations: the true type's distance is
the literal sdist of the literal forward model at the logged motion, and the group ranks
follow from the distances by their definition."""

import dataclasses
import datetime as dt
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cavebank.forward import emulation
from cavebank.forward.bank import sensor_model
from cavebank.forward.hypotheses import load_space
from cavebank.forward.simulate import Motion, simulate_deviation, simulate_literal
from cavebank.inverse import eventstore
from cavebank.inverse.evaluation import labelled_aircraft
from cavebank.match.sdist import sdist
from cavebank.overlap import log_deviation, score_literal
from cavebank.readings import archive
from cavebank.report.fidelity import (
    Distances,
    hub_radii,
    nearest_grid_motion,
    ranks_of,
    recorded_deviation,
    recorded_levels,
    summary,
    true_motion_distances,
    true_motion_ranks,
    world_movement,
    world_simulation,
)
from cavebank.scene.field import load_layout
from cavebank.scene.objects import CATALOG
from cavebank.world import generation as world
from cavebank.world.traffic import Movement
from tests.conftest import demo_world_events

SPACE = CATALOG / "spaces" / "demo.yaml"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fidelity")
    return demo_world_events(tmp, "fidworld", 2, (24, 28))


def test_ranks_follow_the_literal_forward_model(recorded, objects):
    archive_url, events_url = recorded
    ranks = true_motion_ranks(events_url, archive_url, SPACE, n=4, seed=3)
    ev, mv = labelled_aircraft(events_url, archive_url, 4, 3, set(load_space(SPACE,
                                                                           objects).types))
    assert len(ranks) == len(ev) >= 2
    assert (ranks["event_id"] == ev["event_id"]).all() and (ranks["type"] == mv["object"]).all()
    space = load_space(SPACE, objects)
    layout, model = load_layout(space.layout), sensor_model(space)
    types = list(space.types)
    for k in range(len(ranks)):
        m = mv.iloc[k]
        e = eventstore.read_activation(events_url, ev["event_id"][k])
        motion = Motion(int(m.direction), float(m.speed), float(m.angle), float(m.offset),
                        space.start_position)
        d = np.array([sdist(e, simulate_literal(objects[t], layout, motion, model,
                                                np.random.default_rng([space.seed, i])))
                      for i, t in enumerate(types)])
        d_true = d[types.index(m.object)]
        assert ranks["d_true"][k] == d_true and ranks["d_min"][k] == d.min()
        assert ranks["n_ones"][k] == e.sum()
        # group rank: one more than the number of distinct distances below the truth's
        assert ranks["rank_type"][k] == 1 + len({x for x in d if x < d_true})
        arc = np.array([objects[t].record.get("arc", "") for t in types])   # vehicles: ""
        d_arc = d[arc == objects[m.object].record["arc"]].min()
        assert ranks["rank_arc"][k] == 1 + len({x for x in d if x < d_arc})
        assert ranks["rank_arc"][k] <= ranks["rank_type"][k]
    s = summary(ranks).iloc[0]
    assert (s["score"], s["hubness"]) == ("sdist", "none")
    assert s["top3_type"] == np.mean((ranks["rank_type"] >= 1) & (ranks["rank_type"] <= 3))
    own = [g["rank_type"].between(1, 3).mean() for _, g in ranks.groupby("type")]
    assert s["per_type_top3"] == pytest.approx(np.mean(own))
    counts = ranks["nearest"].value_counts()
    assert s["hub_rate"] == counts.iloc[0] / len(ranks)


def test_the_sample_keeps_to_the_days_before(recorded):
    archive_url, events_url = recorded
    days = sorted(set(eventstore.read_events(events_url)["day"]))
    ev, mv = labelled_aircraft(events_url, archive_url, 1000, 0, before=days[1])
    assert len(ev) > 0 and (ev["day"] == days[0]).all() and len(mv) == len(ev)
    everything, _ = labelled_aircraft(events_url, archive_url, 1000, 0)
    assert set(ev["event_id"]) < set(everything["event_id"])
    some = set(everything["event_id"][::2])
    within, moves = labelled_aircraft(events_url, archive_url, 1000, 0, ids=some)
    assert set(within["event_id"]) == some and len(moves) == len(within)


def test_a_minimum_overlap_beyond_every_matrix_is_the_full_definition(recorded):
    archive_url, events_url = recorded
    full = true_motion_ranks(events_url, archive_url, SPACE, n=3, seed=5)
    long = true_motion_ranks(events_url, archive_url, SPACE, n=3, seed=5, min_overlap=10**6)
    short = true_motion_ranks(events_url, archive_url, SPACE, n=3, seed=5, min_overlap=5)
    assert full.equals(long)
    assert (short["d_min"] <= full["d_min"]).all()      # partial matching never scores worse


@pytest.mark.parametrize("type_, motion", [("A320", (1, 5.0, 1.0, 0.3)),
                                           ("TUG", (-1, 3.5, -2.0, -0.8))])
def test_world_simulation_is_the_world_physics_literally(objects, type_, motion):
    """Every tick, sensor and dipole written out: the world's mean dipoles (moments along
    the Earth's field) at constant speed, each counted where the world counts it (within
    its reach of the sensor along and across the track), |B| per sensor through the
    literal detection emulation."""
    w = world.load_world(CATALOG / "worlds" / "default.yaml")
    space = load_space(SPACE, objects)
    layout, model = load_layout(space.layout), sensor_model(space)
    direction, speed, angle, offset = motion
    got = world_simulation(w, objects[type_], layout,
                           Motion(direction, speed, angle, offset, space.start_position), model)
    mag = {**w.magnetics, "airframe_variation_sd": 0.0, "permanent_share": 0.0}
    pos, induced, _ = world.dipoles(objects[type_], dataclasses.replace(w, magnetics=mag),
                                    np.random.default_rng(5))
    b = np.asarray(mag["earth_field_nT"], float)
    moments = induced[:, None] * (b / np.linalg.norm(b))[None, :]
    reach = np.cbrt(2 * world.MU0_4PI_NT * induced / 5.0)       # the world's 5 nT cutoff
    th = math.radians(angle) + (0.0 if direction > 0 else math.pi)
    e, n = np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)])
    rel = layout.xy - np.array([0.0, offset])
    u, v = rel @ e, rel @ n
    t_cross, hz, depth = 1000.0, w.sensors["sample_hz"], w.sensors["burial_depth_m"]
    span = (np.abs(u).max() + np.abs(pos[:, 0]).max() + reach.max() + 1.0) / speed
    ticks = np.arange(math.floor((t_cross - span) * hz), math.ceil((t_cross + span) * hz))
    sig = np.zeros((ticks.size, layout.n_sensors))
    for row, k in enumerate(ticks):
        along = speed * (k / hz - t_cross)
        for s in range(layout.n_sensors):
            near = (np.abs(v[s] - pos[:, 1]) <= reach) & (np.abs(u[s] - along - pos[:, 0])
                                                          <= reach)
            if near.any():
                xy = np.array([0.0, offset]) + (along + pos[near, 0])[:, None] * e \
                    + pos[near, 1][:, None] * n
                r = np.column_stack([layout.xy[s] - xy, -depth - pos[near, 2]])
                sig[row, s] = np.linalg.norm(world.dipole_field(r, moments[near]).sum(axis=0))
    rm = dataclasses.replace(model.reporting, nT_per_unit=1.0, noise_nT=0.0)
    want = emulation.emulate_literal(sig, np.zeros((rm.lag + ticks.size,
                                                        layout.n_sensors, 3)), rm)
    assert got.any() and np.array_equal(got, want)


def test_world_simulation_needs_the_emulation_and_the_world_rate(objects):
    w = world.load_world(CATALOG / "worlds" / "default.yaml")
    space = load_space(SPACE, objects)
    layout, model = load_layout(space.layout), sensor_model(space)
    motion = Motion(1, 5.0, 0.0, 0.0, space.start_position)
    with pytest.raises(ValueError, match="reporting"):
        world_simulation(w, objects["A320"], layout, motion,
                         dataclasses.replace(model, reporting=None))
    with pytest.raises(ValueError, match="sample_hz 10 does not match"):
        world_simulation(w, objects["A320"], layout, motion,
                         dataclasses.replace(model, dt=0.2))


def test_ranks_with_the_world_physics_use_world_simulation(recorded, objects):
    archive_url, events_url = recorded
    world_yaml = CATALOG / "worlds" / "demo.yaml"
    ranks = true_motion_ranks(events_url, archive_url, SPACE, n=2, seed=3,
                              world_path=world_yaml)
    ev, mv = labelled_aircraft(events_url, archive_url, 2, 3, set(load_space(SPACE,
                                                                           objects).types))
    space = load_space(SPACE, objects)
    layout, model = load_layout(space.layout), sensor_model(space)
    w = world.load_world(world_yaml)
    for k in range(len(ranks)):
        m = mv.iloc[k]
        motion = Motion(int(m.direction), float(m.speed), float(m.angle), float(m.offset),
                        space.start_position)
        sim = world_simulation(w, objects[m.object], layout, motion, model)
        event = eventstore.read_activation(events_url, ev["event_id"][k])
        assert ranks["d_true"][k] == sdist(event, sim)


def test_a_stop_on_the_field_lengthens_the_world_simulation(objects):
    """The world's kinematics: a movement that stops 20 s on the field is seen for at
    least 20 s (200 rows of 0.1 s) longer than the same crossing at constant speed; one
    without speed change or stop is the constant-speed simulation."""
    w = world.load_world(CATALOG / "worlds" / "default.yaml")
    space = load_space(SPACE, objects)
    layout, model = load_layout(space.layout), sensor_model(space)
    motion = Motion(1, 5.0, 0.0, 0.2, space.start_position)
    steady = world_simulation(w, objects["A320"], layout, motion, model)
    same = Movement("00000-000", 5000.0, "B738", "TUG", 1, 5.0, 0.0, None, 0.0, 0.0, 0.2,
                    True)
    assert np.array_equal(world_simulation(w, objects["A320"], layout, motion, model, same),
                          steady)
    stop = dataclasses.replace(same, stop_at=0.0, stop_s=20.0)
    stopped = world_simulation(w, objects["A320"], layout, motion, model, stop)
    assert stopped.shape[0] >= steady.shape[0] + 200


def test_world_movement_is_the_logged_movement(recorded, objects):
    archive_url, _ = recorded
    from cavebank.readings import archive as archive_mod

    log = archive_mod.read_movements(archive_url)
    w = world.load_world(Path(archive_url).parent / "fidworld.yaml")   # the fixture's world
    days = {}
    for row in log.sample(5, random_state=0).itertuples(index=False):
        m = world_movement(w, row.movement_id, objects, days)
        assert (m.direction, m.angle, m.offset) == (row.direction, row.angle, row.offset)
        assert (m.stop_at is not None) == row.stopped
    with pytest.raises(KeyError, match="no movement 00000-999"):
        world_movement(w, "00000-999", objects, days)


def test_recorded_levels_code_the_held_deviation_of_the_readings(recorded):
    archive_url, events_url = recorded
    ev, _ = labelled_aircraft(events_url, archive_url, 3, 0)
    mats = [eventstore.read_activation(events_url, e) for e in ev["event_id"]]
    coded = recorded_levels(archive_url, ev, mats, 0.1, (200.0, 800.0))
    for k, (b, c) in enumerate(zip(mats, coded, strict=True)):
        n = b.shape[1]
        assert c.shape == (b.shape[0], 3 * n)
        assert np.array_equal(c[:, :n], b)                   # plane 0 is B(E)
        assert not (c[:, 2 * n:] & ~c[:, n:2 * n]).any()     # each plane within the last
        # a cell literally: the sensor's latest reading at or before the row, its
        # distance from the sensor's per-axis median reading of the day
        t, s, xyz = archive.read_day(archive_url, ev["day"][k])
        rows, cols = np.nonzero(b)
        for r, j in list(zip(rows, cols, strict=True))[:: max(1, len(rows) // 8)]:
            mine = s == j
            at = ev["t_start"][k] + r * 10**8
            last = np.flatnonzero(mine & (t <= at))[-1]
            dev = np.linalg.norm(xyz[last] - np.median(xyz[mine], axis=0))
            assert c[r, n + j] == (dev > 200.0) and c[r, 2 * n + j] == (dev > 800.0)


def test_levels_only_add_to_the_binary_distance(recorded):
    archive_url, events_url = recorded
    binary = true_motion_ranks(events_url, archive_url, SPACE, n=3, seed=3)
    coded = true_motion_ranks(events_url, archive_url, SPACE, n=3, seed=3,
                              levels_nT=(200.0, 800.0))
    assert (coded["event_id"] == binary["event_id"]).all()
    # every plane adds its own Hamming distance at each shift
    assert (coded["d_true"] >= binary["d_true"]).all()
    assert (coded["n_ones"] >= binary["n_ones"]).all()
    assert (coded["d_true"] > binary["d_true"]).any()


def test_normalised_and_signal_scores_follow_their_definitions(recorded, objects):
    """Each score of each type is its literal definition on the recorded event (its
    held deviations from the readings) and the type's simulation at the true motion."""
    archive_url, events_url = recorded
    dist = true_motion_distances(events_url, archive_url, SPACE, n=2, seed=3,
                                 scores=("sdist", "tanimoto", "signal"), scale_nT=40.0)
    space = load_space(SPACE, objects)
    layout, model = load_layout(space.layout), sensor_model(space)
    ev, mv = labelled_aircraft(events_url, archive_url, 2, 3, set(space.types))
    mats = [eventstore.read_activation(events_url, e) for e in ev["event_id"]]
    devs = recorded_deviation(archive_url, ev, mats, model.dt)
    types = list(space.types)
    for k in range(len(ev)):
        m = mv.iloc[k]
        motion = Motion(int(m.direction), float(m.speed), float(m.angle), float(m.offset),
                        space.start_position)
        assert np.array_equal(devs[k] > 0, mats[k])
        for i in (types.index(m.object), 0, len(types) - 1):
            sim = simulate_deviation(objects[types[i]], layout, motion, model,
                                     np.random.default_rng([space.seed, i]))
            assert dist.scores["sdist"][k, i] == sdist(mats[k], sim > 0)
            assert dist.scores["tanimoto"][k, i] == pytest.approx(
                score_literal("tanimoto", mats[k], sim > 0))
            assert dist.scores["signal"][k, i] == pytest.approx(score_literal(
                "signal", log_deviation(devs[k], 40.0), log_deviation(sim, 40.0)))
    ranks = ranks_of(dist)
    assert set(ranks["score"]) == {"sdist", "tanimoto", "signal"}
    assert (ranks["hubness"] == "none").all() and len(ranks) == 3 * len(ev)


def _distances(d: np.ndarray, truth: list[str]) -> Distances:
    types = np.array(["A", "B", "H"])
    labels = {"type": types, "cat17": np.array(["x", "y", "z"]),
              "arc": np.array(["C", "C", "B"])}
    events = pd.DataFrame({"event_id": [f"e{i}" for i in range(len(truth))],
                           "day": dt.date(2024, 1, 1), "type": truth, "n_ones": 10})
    return Distances(events, types, labels, {"tanimoto": d})


def test_csls_removes_a_hub_by_hand():
    # H is a hub, 0.40 from every event; A and B are near their own events only
    d = np.array([[0.30, 0.90, 0.40], [0.90, 0.30, 0.40], [0.45, 0.90, 0.40],
                  [0.90, 0.46, 0.40]])
    dist = _distances(d, ["A", "B", "A", "B"])
    radii = hub_radii(dist, k=3).set_index("type")["radius"]
    # the 3 smallest per type: A (0.30, 0.45, 0.90), B (0.30, 0.46, 0.90), H (0.40 x 3)
    assert radii.to_dict() == pytest.approx({"A": 0.55, "B": 1.66 / 3, "H": 0.40})
    ranks = ranks_of(dist, hub_radii(dist, k=3))
    plain = ranks[ranks["hubness"] == "none"]
    csls = ranks[ranks["hubness"] == "csls"]
    # d' = d - r / 2: event 2 (an A): A 0.45 - 0.275 = 0.175 below H 0.40 - 0.20 = 0.20;
    # event 3 (a B): B 0.46 - 0.2767 = 0.1833 below H's 0.20
    assert list(plain["nearest"]) == ["A", "B", "H", "H"]
    assert list(csls["nearest"]) == ["A", "B", "A", "B"]
    assert csls["d_true"].tolist() == pytest.approx([0.025, 0.30 - 0.83 / 3, 0.175,
                                                     0.46 - 0.83 / 3])
    assert plain["rank_type"].tolist() == [1, 1, 2, 2]
    assert csls["rank_type"].tolist() == [1, 1, 1, 1]
    assert plain["n_top3"].tolist() == [3, 3, 3, 3]
    s = summary(ranks).set_index("hubness")
    # plain: H nearest for 2 of 4 events and the truth of none; CSLS: A and B for 2 each
    assert s.loc["none", "hub_rate"] == 0.5
    assert (s.loc["none", "hub_type"], s.loc["none", "hub_ratio"]) == ("H", 2.0)
    assert s.loc["csls", "hub_ratio"] == 1.0
    assert s.loc["none", "top3_type"] == 1.0            # three types: every rank <= 3
    with pytest.raises(ValueError, match="lack type H"):
        ranks_of(dist, hub_radii(dist).query("type != 'H'"))


def test_the_nearest_grid_motion_by_hand():
    m = Motion(1, 4.6, 1.2, -0.4, 120.0)
    g = nearest_grid_motion(m, (2.0, 4.0, 5.0, 6.0), (-2.0, 0.0, 2.0), (-0.5, 0.5))
    assert (g.direction, g.speed, g.angle, g.offset, g.start_position) == \
        (1, 5.0, 2.0, -0.5, 120.0)


def test_an_event_that_tells_no_type_apart_is_a_miss():
    """All types at one distance (no counted cell): rank 0 and no nearest type, a miss in
    the top-3 shares, left out of the hub rate; not a tie of every type in group 1."""
    d = np.array([[0.2, 0.9, 0.5], [1.0, 1.0, 1.0]])
    ranks = ranks_of(_distances(d, ["A", "B"]))
    assert ranks["rank_type"].tolist() == [1, 0] and ranks["nearest"].tolist() == ["A", ""]
    s = summary(ranks).iloc[0]
    assert s["top3_type"] == 0.5 and s["n_uninformative"] == 1 and s["hub_rate"] == 1.0
    # per type: A's one event a hit, B's one a miss
    assert s["per_type_top3"] == 0.5


def test_a_towed_movement_meets_every_aircraft_towed(recorded, objects, tmp_path, monkeypatch):
    import yaml

    from cavebank.report import fidelity
    from cavebank.scene.objects import towed

    archive_url, events_url = recorded
    doc = yaml.safe_load(SPACE.read_text())
    doc["towed"] = {"by": "TUG", "speeds_mps": [2.0], "tow_bar_m": 5.0}
    space_path = tmp_path / "towing.yaml"
    space_path.write_text(yaml.safe_dump(doc))
    real = fidelity.labelled_aircraft

    def first_towed(*args, **kwargs):
        ev, mv = real(*args, **kwargs)
        mv = mv.copy()
        mv["towed_by"] = [None] * len(mv)
        mv.loc[0, "towed_by"] = "TUG"            # the log says the first one was towed
        return ev, mv

    monkeypatch.setattr(fidelity, "labelled_aircraft", first_towed)
    d = fidelity.true_motion_distances(events_url, archive_url, space_path, n=2, seed=3)
    ev, mv = real(events_url, archive_url, 2, 3, set(load_space(space_path, objects).types))
    space = load_space(space_path, objects)
    layout, model = load_layout(space.layout), sensor_model(space)
    for k in range(2):
        m = mv.iloc[k]
        motion = Motion(int(m.direction), float(m.speed), float(m.angle), float(m.offset),
                        space.start_position)
        e = eventstore.read_activation(events_url, ev["event_id"][k])
        for i, t in enumerate(space.types):
            obj = towed(objects[t], objects["TUG"], 5.0) \
                if k == 0 and objects[t].kind == "aircraft" else objects[t]
            sim = simulate_literal(obj, layout, motion, model,
                                   np.random.default_rng([space.seed, i]))
            assert d.scores["sdist"][k, i] == sdist(e, sim), (k, t)


def _ranks(score, hits, days):
    """Ranks rows of one score: rank 1 where hit, 5 otherwise, every task alike."""
    return pd.DataFrame({"event_id": [f"e{k}" for k in range(len(hits))], "day": days,
                         "score": score, "hubness": "none",
                         **{f"rank_{t}": [1 if h else 5 for h in hits]
                            for t in ("type", "cat17", "arc")}})


def test_paired_against_another_model_by_hand():
    from cavebank.report.fidelity import paired_against

    base = _ranks("signal", [1, 0, 0, 1], ["d1", "d1", "d2", "d2"])
    other = _ranks("signal", [1, 1, 0, 1], ["d1", "d1", "d2", "d2"]).iloc[::-1]
    out = paired_against(other, pd.concat([base, _ranks("sdist", [0] * 4, ["d1"] * 4)]))
    assert sorted(out["task"]) == ["arc", "cat17", "type"] and set(out["score"]) == {"signal"}
    row = out.set_index("task").loc["type"]
    assert (row["share"], row["base_share"], row["difference"]) == (0.75, 0.5, 0.25)
    # the gain lies on day d1 alone: replicates gain 0 (d2 twice) to 0.5 (d1 twice)
    assert 0.0 <= row["lo"] <= 0.25 <= row["hi"] <= 0.5


def test_paired_against_other_events_or_scores_is_refused():
    from cavebank.report.fidelity import paired_against

    base = _ranks("signal", [1, 0], ["d1", "d2"])
    with pytest.raises(ValueError, match="other events"):
        paired_against(_ranks("signal", [1, 0, 1], ["d1", "d2", "d2"]), base)
    with pytest.raises(ValueError, match="share no score"):
        paired_against(_ranks("sdist", [1, 0], ["d1", "d2"]), base)
