"""The traffic mix: shares fixed by letter and by type, and the paper's condition."""

from __future__ import annotations

import collections

import pytest

from cavebank.errors import CatalogError
from cavebank.scene.objects import CATALOG, load_objects
from cavebank.world.generation import load_world
from cavebank.world.traffic import schedule_day, type_weights

# the paper's Random row: weighted recall is the majority class's share
PAPER_MAJORITY = {"arc": 0.70, "cat17": 0.59, "type": 0.21}


@pytest.fixture(scope="module")
def objects():
    return load_objects()


@pytest.fixture(scope="module")
def default():
    return load_world(CATALOG / "worlds" / "default.yaml").traffic


def _by(objects, types, probs, key):
    out = collections.Counter()
    for t, p in zip(types, probs, strict=True):
        out[getattr(objects[t], key)] += p
    return out


def test_without_fixed_shares_the_mix_is_the_prior(objects, default):
    types, probs = type_weights(objects, default)
    ops = {t: max(objects[t].ifr_operations, default["rare_type_floor_operations"])
           for t in types}
    total = sum(ops.values())
    assert len(types) == sum(o.kind == "aircraft" for o in objects.values())
    assert probs == pytest.approx([ops[t] / total for t in types], rel=1e-12)


def test_letter_and_type_shares_are_kept_and_the_rest_follows_the_prior(objects, default):
    cfg = {**default, "arc_share": {"C": 0.6, "E": 0.4}, "type_share": {"B738": 0.3}}
    types, probs = type_weights(objects, cfg)
    p = dict(zip(types, probs, strict=True))
    assert _by(objects, types, probs, "arc") == pytest.approx({"C": 0.6, "E": 0.4})
    assert p["B738"] == pytest.approx(0.3)
    # two other C types keep the ratio of their operations
    assert p["A320"] / p["A321"] == pytest.approx(
        objects["A320"].ifr_operations / objects["A321"].ifr_operations)
    assert all(objects[t].arc in "CE" for t in types)


@pytest.mark.parametrize("change, key", [
    ({"arc_share": {"C": 0.6, "E": 0.3}}, "arc_share"),
    ({"type_share": {"XXXX": 0.1}}, "type_share"),
    ({"arc_share": {"C": 0.2, "E": 0.8}, "type_share": {"B738": 0.3}}, "type_share"),
    ({"arc_share": {"C": 1.0}, "type_share": {"B77W": 0.1}}, "type_share"),
])
def test_a_bad_mix_is_refused_naming_the_key(tmp_path, change, key):
    import yaml
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"base": str(CATALOG / "worlds" / "default.yaml"),
                                    "traffic": change}))
    with pytest.raises(CatalogError) as err:
        load_world(path)
    assert err.value.field == key and str(path) in str(err.value)


def test_the_paper_apron_mix_has_the_papers_majority_shares(objects):
    world = load_world(CATALOG / "worlds" / "paper-apron.yaml")
    types, probs = type_weights(objects, world.traffic)
    expected = {"arc": max(_by(objects, types, probs, "arc").values()),
                "cat17": max(_by(objects, types, probs, "cat17").values()),
                "type": max(probs)}
    assert expected == pytest.approx(PAPER_MAJORITY, abs=0.03)
    assert {objects[t].arc for t in types} == {"C", "D", "E"}
    assert {objects[t].record["engine_class"] for t in types} == {"Jet"}
    # and the drawn traffic of 60 days has them too (aircraft movements)
    seen = collections.Counter()
    for day in range(60):
        for m in schedule_day(world.traffic, objects, day, day % 7, world.seed):
            if objects[m.object_type].kind == "aircraft":
                seen[m.object_type] += 1
    n = sum(seen.values())
    drawn = {"arc": max(collections.Counter({a: sum(v for t, v in seen.items()
                                                    if objects[t].arc == a)
                                             for a in "CDE"}).values()) / n,
             "cat17": max(collections.Counter(
                 {c: sum(v for t, v in seen.items() if objects[t].cat17 == c)
                  for c in {objects[t].cat17 for t in seen}}).values()) / n,
             "type": max(seen.values()) / n}
    assert n > 2000 and drawn == pytest.approx(PAPER_MAJORITY, abs=0.03)
