"""Forward-model fidelity against independent expectations: the true type's distance is
the literal sdist of the literal forward model at the logged motion, and the group ranks
follow from the distances by their definition."""

import numpy as np
import pytest

from cavebank import eventstore
from cavebank.bank import sensor_model
from cavebank.fidelity import labelled_aircraft, summary, true_motion_ranks
from cavebank.field import load_layout
from cavebank.hypotheses import load_space
from cavebank.match import sdist
from cavebank.objects import CATALOG
from cavebank.simulate import Motion, simulate_literal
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
        e = eventstore.activation(events_url, ev["event_id"][k])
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
    s = summary(ranks)
    assert s["top3_type"] == np.mean((ranks["rank_type"] >= 1) & (ranks["rank_type"] <= 3))


def test_the_sample_keeps_to_the_days_before(recorded):
    archive_url, events_url = recorded
    days = sorted(set(eventstore.read_events(events_url)["day"]))
    ev, mv = labelled_aircraft(events_url, archive_url, 1000, 0, before=days[1])
    assert len(ev) > 0 and (ev["day"] == days[0]).all() and len(mv) == len(ev)
    everything, _ = labelled_aircraft(events_url, archive_url, 1000, 0)
    assert set(ev["event_id"]) < set(everything["event_id"])


def test_a_minimum_overlap_beyond_every_matrix_is_the_full_definition(recorded):
    archive_url, events_url = recorded
    full = true_motion_ranks(events_url, archive_url, SPACE, n=3, seed=5)
    long = true_motion_ranks(events_url, archive_url, SPACE, n=3, seed=5, min_overlap=10**6)
    short = true_motion_ranks(events_url, archive_url, SPACE, n=3, seed=5, min_overlap=5)
    assert full.equals(long)
    assert (short["d_min"] <= full["d_min"]).all()      # partial matching never scores worse
