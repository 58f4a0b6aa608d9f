"""Hypothesis spaces: the default and demo grids, validation, order, pruning."""

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.errors import CatalogError
from cavebank.forward.hypotheses import load_space
from cavebank.scene.objects import CATALOG


def test_default_space_covers_every_type(objects):
    space = load_space(CATALOG / "spaces" / "default.yaml", objects)
    assert space.size >= 100_000
    assert set(space.types) == set(objects)


def test_demo_space_is_small(objects):
    assert load_space(CATALOG / "spaces" / "demo.yaml", objects).size < 2000


def test_grid_order_and_labels(objects, write_space):
    space = load_space(write_space(), objects)
    grid = space.grid(objects)
    expected = list(itertools.product(space.types, space.directions, space.speeds,
                                      space.angles, space.offsets))
    got = list(grid[["type", "direction", "speed", "angle", "offset"]]
               .itertuples(index=False, name=None))
    assert [(t, d, float(s), float(a), float(o)) for t, d, s, a, o in got] == expected
    a388 = grid[grid["type"] == "A388"]
    assert set(a388["arc"]) == {"F"} and set(a388["cat17"]) == {objects["A388"].cat17}
    assert set(grid.loc[grid["type"] == "TUG", "arc"]) == {"-"}


REPORTING = {"nT_per_unit": 1000.0, "deadband_nT": 40.0, "noise_nT": 3.0}


def test_reporting_section_makes_the_detection_emulation(objects, write_space):
    from cavebank.forward.bank import sensor_model
    from cavebank.settings import inverse_settings
    space = load_space(write_space(noise_level=None, reporting=REPORTING), objects)
    model = sensor_model(space)
    z = inverse_settings().detection
    assert space.noise_level == 0.0
    assert (model.reporting.nT_per_unit, model.reporting.deadband_nT,
            model.reporting.noise_nT) == (1000.0, 40.0, 3.0)
    assert (model.reporting.lag, model.reporting.threshold, model.reporting.influence) == \
        (z.lag, z.threshold, z.influence)
    assert sensor_model(load_space(write_space(), objects)).reporting is None


def test_filters_select_by_arc_and_traffic(objects, write_space):
    space = load_space(write_space(objects={"arc": ["F"], "min_ifr_operations": 100_000}),
                       objects)
    assert set(space.types) == {t for t, o in objects.items()
                                if o.arc == "F" and o.ifr_operations >= 100_000}
    assert "B748" in space.types


def test_range_axis(objects, write_space):
    space = load_space(write_space(speeds_mps={"start": 2, "stop": 4, "step": 0.5}), objects)
    assert space.speeds == (2.0, 2.5, 3.0, 3.5, 4.0)


@pytest.mark.parametrize("override,record,field", [
    ({"objects": {"types": ["A320", "XXXX"]}}, "objects.types[1]", "types"),
    ({"speeds_mps": [3, -2]}, "speeds_mps[1]", "speeds_mps"),
    ({"speeds_mps": [0]}, "speeds_mps[0]", "speeds_mps"),
    ({"speeds_mps": {"start": 2, "stop": 4, "step": 0}}, "speeds_mps", "speeds_mps"),
    ({"speeds_mps": {"start": 2, "stop": 4}}, "speeds_mps", "speeds_mps"),
    ({"directions": [1, 0]}, "directions[1]", "directions"),
    ({"angles_deg": [0, "left"]}, "angles_deg[1]", "angles_deg"),
    ({"angles_deg": [0, 50]}, "angles_deg[1]", "angles_deg"),
    ({"detection_range_m": -1}, "detection_range_m", "detection_range_m"),
    ({"noise_level": -0.1}, "noise_level", "noise_level"),
    ({"offsets_m": []}, "offsets_m", "offsets_m"),
    ({"objects": {"vehicles": ["BIKE"]}}, "objects.vehicles[0]", "vehicles"),
    ({"objects": {"typez": ["A320"]}}, "objects.typez", "typez"),
    ({"dt_s": None}, "dt_s", "dt_s"),
    ({"noise_level": None}, "reporting", "reporting"),
    ({"reporting": REPORTING}, "reporting", "reporting"),
    ({"noise_level": None, "reporting": {**REPORTING, "deadband_nT": -1}},
     "reporting.deadband_nT", "deadband_nT"),
    ({"noise_level": None, "reporting": {"nT_per_unit": 1000.0, "noise_nT": 0.0}},
     "reporting.deadband_nT", "deadband_nT"),
    ({"noise_level": None, "reporting": {**REPORTING, "gain": 2}}, "reporting.gain", "gain"),
])
def test_bad_space_names_file_record_field(objects, write_space, override, record, field):
    path = write_space(**override)
    with pytest.raises(CatalogError) as err:
        load_space(path, objects)
    assert (err.value.path, err.value.record, err.value.field) == (str(path), record, field)


def test_a_misspelt_key_is_named_unknown_not_its_right_name_missing(objects, write_space):
    path = write_space(speeds_mps=None, speedz_mps=[3, 5])
    with pytest.raises(CatalogError) as err:
        load_space(path, objects)
    assert (err.value.record, err.value.field) == ("speedz_mps", "speedz_mps")
    assert "unknown key" in err.value.reason and "'speeds_mps'" in err.value.reason


def test_a_space_may_base_another(objects, write_space, tmp_path):
    base = write_space("base.yaml")
    child = tmp_path / "child.yaml"
    child.write_text(f"base: {base}\nspeeds_mps: [6]\n")
    a, b = load_space(base, objects), load_space(child, objects)
    assert b.speeds == (6.0,) and b.types == a.types and b.offsets == a.offsets


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-50, 50, allow_nan=False), min_size=1, max_size=6))
def test_a_speed_axis_loads_exactly_when_every_speed_is_positive(objects, tmp_path_factory,
                                                                 speeds):
    """Property: the speeds load as written where all are > 0, else the first one that
    is not is named by its index."""
    import yaml

    from tests.conftest import SMALL_SPACE

    path = tmp_path_factory.mktemp("space") / "s.yaml"
    path.write_text(yaml.safe_dump({**SMALL_SPACE, "speeds_mps": speeds}))
    bad = [i for i, v in enumerate(speeds) if not v > 0]
    if not bad:
        assert load_space(path, objects).speeds == tuple(speeds)
        return
    with pytest.raises(CatalogError) as err:
        load_space(path, objects)
    assert err.value.record == f"speeds_mps[{bad[0]}]"


TOWING = {"by": "TUG", "speeds_mps": [1.5, 2.5], "tow_bar_m": 5.0}


def test_a_towing_space_adds_its_aircraft_towed_after_the_untowed_grid(objects, write_space):
    plain = load_space(write_space("plain.yaml"), objects)
    space = load_space(write_space("towing.yaml", towed=TOWING), objects)
    grid, before = space.grid(objects), plain.grid(objects)
    aircraft = ("A320", "CRJ9", "A388")                 # SMALL_SPACE's, not its TUG
    assert space.towed_types == aircraft and space.towed_by == "TUG"
    per_speed = 2 * 2 * 2                               # directions x angles x offsets
    assert space.size == len(grid) == plain.size + 3 * 2 * per_speed == 4 * 2 * 8 + 48
    # the untowed hypotheses keep their indices and values
    assert grid.iloc[:plain.size].reset_index(drop=True).equals(before)
    assert (before["towed_by"] == "").all()
    towed = grid.iloc[plain.size:]
    assert (towed["towed_by"] == "TUG").all()
    assert list(dict.fromkeys(towed["type"])) == list(aircraft)
    assert sorted(set(towed["speed"].astype(float))) == [1.5, 2.5]
    expected = list(itertools.product(aircraft, space.directions, (1.5, 2.5), space.angles,
                                      space.offsets))
    assert list(towed[["type", "direction", "speed", "angle", "offset"]]
                .itertuples(index=False, name=None)) == expected


def test_a_space_that_tows_nothing_keeps_its_canonical_text(objects, write_space):
    import json
    from dataclasses import asdict

    from cavebank.forward.hypotheses import TOWING_FIELDS

    plain = load_space(write_space("plain.yaml"), objects)
    doc = asdict(plain)
    for f in TOWING_FIELDS:
        del doc[f]
    assert plain.canonical() == json.dumps(doc, sort_keys=True, separators=(",", ":"))
    towing = load_space(write_space("towing.yaml", towed=TOWING), objects)
    assert json.loads(towing.canonical())["tow_bar_m"] == 5.0
    longer = load_space(write_space("longer.yaml", towed={**TOWING, "tow_bar_m": 6.0}), objects)
    assert longer.canonical() != towing.canonical()


@pytest.mark.parametrize("towed, field", [
    ({**TOWING, "by": "A320"}, "by"),                 # an aircraft does not tow
    ({**TOWING, "by": "TRACTOR"}, "by"),              # not in the catalog
    ({**TOWING, "tow_bar_m": 0}, "tow_bar_m"),
    ({**TOWING, "speeds_mps": []}, "speeds_mps"),
    ({"by": "TUG", "speeds_mps": [2]}, "tow_bar_m"),   # missing
])
def test_a_bad_towing_section_is_refused_naming_its_field(objects, write_space, towed, field):
    path = write_space("bad.yaml", towed=towed)
    with pytest.raises(CatalogError) as err:
        load_space(path, objects)
    assert str(path) in str(err.value) and field in str(err.value)
