"""Objects as shapely parts, and the errors a bad catalog record gives."""

import csv

import numpy as np
import pytest

from cavebank.errors import CatalogError
from cavebank.scene.objects import CATALOG, load_objects


def test_every_catalog_type_loads(objects):
    aircraft = [o for o in objects.values() if o.kind == "aircraft"]
    vehicles = [o for o in objects.values() if o.kind == "vehicle"]
    assert len(aircraft) >= 200
    assert {v.type for v in vehicles} == {"TUG", "BUS", "CAR", "FUEL"}
    for o in objects.values():
        assert all(p.polygon.is_valid and p.polygon.area > 0 for p in o.parts)


def test_a320_parts_follow_its_geometry(objects):
    a320 = {p.name: p for p in objects["A320"].parts}
    assert set(a320) == {"main_gear_l0", "main_gear_r0", "nose_gear", "engine_0", "engine_1"}
    # outer tyre edges of the main gear are the FAA main gear width apart (8.96 m)
    left, right = a320["main_gear_l0"].polygon.bounds, a320["main_gear_r0"].polygon.bounds
    assert left[3] - right[1] == pytest.approx(8.96, abs=1e-6)
    # the nose gear is one wheelbase (12.65 m) ahead of the main gear
    assert a320["nose_gear"].polygon.centroid.x == pytest.approx(12.65)
    assert a320["main_gear_l0"].moment == 2.0  # two wheels


def test_a380_has_body_gears(objects):
    names = [p.name for p in objects["A388"].parts]
    assert sum(n.startswith("body_gear") for n in names) == 2
    assert sum(n.startswith("engine") for n in names) == 4


def _catalog_with(tmp_path, type_code, **changes):
    src = CATALOG / "aircraft.csv"
    with open(src, newline="") as fh:
        reader = csv.DictReader(fh)
        fields = list(reader.fieldnames)
        rows = list(reader)
    line = 2 + [r["type"] for r in rows].index(type_code)
    for r in rows:
        if r["type"] == type_code:
            r.update(changes)
    drop = [k for k, v in changes.items() if v is None]
    fields = [f for f in fields if f not in drop]
    out = tmp_path / "aircraft.csv"
    with open(out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    return out, f"line {line} ({type_code})"


@pytest.mark.parametrize("changes,field,reason", [
    ({"wheelbase_m": ""}, "wheelbase_m", "missing value"),
    ({"length_m": "-3"}, "length_m", "must be positive"),
    ({"nacelle_diameter_m": "abc"}, "nacelle_diameter_m", "not a number"),
    ({"main_gear_width_m": "0.5"}, "main_gear_width_m", "narrower than two bogies"),
    ({"main_gear_config": "7X"}, "main_gear_config", "unknown main gear"),
    ({"engine_y_m": "1.0"}, "engine_y_m", "1 values for 2 engines"),
    ({"engine_class": "Steam"}, "engine_class", "unknown engine class"),
    ({"arc": "Z"}, "arc", "not a letter"),
    ({"cat17": "18"}, "cat17", "not in 1..17"),
])
def test_bad_record_names_file_record_field(tmp_path, changes, field, reason):
    path, record = _catalog_with(tmp_path, "A320", **changes)
    with pytest.raises(CatalogError) as err:
        load_objects(aircraft_csv=path)
    assert (err.value.path, err.value.record, err.value.field) == (str(path), record, field)
    assert reason in str(err.value)


def test_missing_column_is_named(tmp_path):
    path, _ = _catalog_with(tmp_path, "A320", tail_height_m=None)
    with pytest.raises(CatalogError) as err:
        load_objects(aircraft_csv=path)
    assert err.value.record == "header" and err.value.field == "tail_height_m"


def test_duplicate_type_is_refused(tmp_path):
    path, _ = _catalog_with(tmp_path, "A320", type="A321")
    with pytest.raises(CatalogError, match="duplicate type A321"):
        load_objects(aircraft_csv=path)


def test_type_factors_scale_their_parts(objects):
    """``type_factor`` scales every part of its type; ``type_engine_factor`` replaces it
    on the engines alone; other types keep the laws."""
    def moments(o):
        return {p.name: p.moment for p in o.parts}

    scaled = load_objects(magnetics={"type_factor": {"A320": 2.0},
                                     "type_engine_factor": {"A320": 0.5}})
    base, got = moments(objects["A320"]), moments(scaled["A320"])
    for name, m in base.items():
        assert got[name] == pytest.approx(m * (0.5 if name.startswith("engine") else 2.0))
    assert moments(scaled["B738"]) == moments(objects["B738"])
    one = load_objects(magnetics={"type_factor": {"A320": 2.0}})
    assert moments(one["A320"]) == pytest.approx({k: 2.0 * v for k, v in base.items()})


def test_a_types_own_geometry_moves_its_parts(objects):
    """``type_geometry``: the type's wheels at its height, its tyre width (so its wheel
    spacings and bogie width) times its factor with the bogie's outer edge kept where the
    rule puts it from the gear width, its engines moved forward; the moments unchanged,
    other types as the rules make them."""
    shape = {"A320": {"gear_height_m": 0.8, "tyre_factor": 1.5, "engine_shift_m": 1.2}}
    moved = load_objects(type_geometry=shape)
    base, got = ({p.name: p for p in o.parts} for o in (objects["A320"], moved["A320"]))
    assert all(got[n].moment == pytest.approx(p.moment) for n, p in base.items())
    for n, p in base.items():
        if n.startswith("engine"):
            assert got[n].polygon.centroid.x == pytest.approx(p.polygon.centroid.x + 1.2)
            assert got[n].height_m == p.height_m
        else:
            assert got[n].height_m == 0.8
    # A320: one axle of two wheels per leg; the dual spacing is 2.2 tyre widths
    tw = 0.18 + 0.025 * float(objects["A320"].record["main_gear_width_m"])
    (y0, y1) = sorted(y for _, y in base["main_gear_l0"].points)
    (z0, z1) = sorted(y for _, y in got["main_gear_l0"].points)
    assert y1 - y0 == pytest.approx(2.2 * tw)
    assert z1 - z0 == pytest.approx(2.2 * 1.5 * tw)
    # the bogie's outer edge stays at half the gear width
    assert got["main_gear_l0"].polygon.bounds[3] == pytest.approx(
        base["main_gear_l0"].polygon.bounds[3])
    assert [p.points for p in moved["B738"].parts] == [p.points for p in objects["B738"].parts]


def test_a_types_engine_height_and_lateral_factors_scale_its_catalog_placement(objects):
    """``engine_height_factor`` and ``engine_lateral_factor`` multiply each engine's
    catalog height and lateral offset (the A320's under-wing pair, read from its record);
    its length, width, moment and the wheels stay; a factor that sinks a nacelle into the
    ground is refused, naming the key."""
    rec = objects["A320"].record
    ys = [float(y) for y in rec["engine_y_m"].split(";")]
    zs = [float(z) for z in rec["engine_z_m"].split(";")]
    moved = load_objects(type_geometry={"A320": {"engine_height_factor": 1.3,
                                                 "engine_lateral_factor": 0.9}})
    base, got = ({p.name: p for p in o.parts} for o in (objects["A320"], moved["A320"]))
    for i, (y, z) in enumerate(zip(ys, zs, strict=True)):
        b, g = base[f"engine_{i}"], got[f"engine_{i}"]
        assert g.height_m == pytest.approx(1.3 * z)
        assert g.polygon.centroid.y == pytest.approx(0.9 * y)
        assert g.polygon.centroid.x == pytest.approx(b.polygon.centroid.x)
        assert g.polygon.area == pytest.approx(b.polygon.area)
        assert g.moment == pytest.approx(b.moment)
    assert all(got[n].points == p.points for n, p in base.items() if not n.startswith("engine"))
    # the nacelle's centre below half its diameter
    low = 0.9 * float(rec["nacelle_diameter_m"]) / 2 / min(zs)
    with pytest.raises(CatalogError, match="engine_height_factor.*in the ground"):
        load_objects(type_geometry={"A320": {"engine_height_factor": low}})


def test_a_types_moment_factor_multiplies_every_part_over_its_type_factor(objects):
    """``moment_factor`` scales every part's moment (wheels, nose, engines) of its type
    alone, on top of the magnetics' ``type_factor``; every part keeps its place."""
    base = {p.name: p for p in objects["A320"].parts}
    got = load_objects(type_geometry={"A320": {"moment_factor": 0.8}})
    both = load_objects(type_geometry={"A320": {"moment_factor": 0.8}},
                        magnetics={"type_factor": {"A320": 1.5}})
    for name, b in base.items():
        g, t = ({p.name: p for p in o["A320"].parts}[name] for o in (got, both))
        assert g.moment == pytest.approx(0.8 * b.moment)
        assert t.moment == pytest.approx(1.2 * b.moment)
        assert g.points == b.points and g.height_m == b.height_m
    assert {p.name for p in objects["A320"].parts if p.name.startswith("engine")}
    assert [p.moment for p in got["B738"].parts] == [p.moment for p in objects["B738"].parts]


@pytest.mark.parametrize(("section", "record", "field", "reason"), [
    ({"A320": {"gear_height_m": -0.1}}, "type_geometry.A320", "gear_height_m", "positive"),
    ({"A320": {"tyre_factor": "big"}}, "type_geometry.A320", "tyre_factor", "not a number"),
    ({"A320": {"wheel_size": 1.0}}, "type_geometry.A320", "wheel_size", "unknown key"),
    ({"A320": 1.0}, "type_geometry.A320", "type_geometry", "mapping")])
def test_a_bad_type_geometry_names_type_and_key(tmp_path, section, record, field, reason):
    import yaml
    geometry = yaml.safe_load((CATALOG / "geometry.yaml").read_text())
    path = tmp_path / "geometry.yaml"
    path.write_text(yaml.safe_dump({**geometry, "type_geometry": section}))
    with pytest.raises(CatalogError, match=reason) as err:
        load_objects(geometry_yaml=path)
    assert (err.value.path, err.value.record, err.value.field) == (str(path), record, field)


def test_a_towed_aircraft_carries_the_vehicle_ahead_of_its_nose_gear(objects):
    from cavebank.scene.objects import towed

    a320, tug = objects["A320"], objects["TUG"]
    obj = towed(a320, tug, 5.0)
    assert (obj.type, obj.arc, obj.cat17, obj.kind) == ("A320", a320.arc, a320.cat17,
                                                         "aircraft")
    assert obj.parts[:len(a320.parts)] == a320.parts
    tow = obj.parts[len(a320.parts):]
    assert [p.name for p in tow] == [f"tow_{p.name}" for p in tug.parts]
    dx = float(a320.record["wheelbase_m"]) + 5.0          # nose gear + tow bar, by hand
    for got, part in zip(tow, tug.parts, strict=True):
        x0, y0, x1, y1 = part.polygon.bounds
        assert got.polygon.bounds == pytest.approx((x0 + dx, y0, x1 + dx, y1))
        assert np.allclose(got.points, [(x + dx, y) for x, y in part.points])
        assert (got.height_m, got.moment) == (part.height_m, part.moment)
    nose = next(p for p in a320.parts if p.name == "nose_gear").polygon.centroid.x
    rear = min(p.polygon.centroid.x for p in tow)            # the tug's rear axle
    assert rear - nose == pytest.approx(5.0)


def test_only_a_vehicle_tows_only_an_aircraft(objects):
    from cavebank.scene.objects import towed

    with pytest.raises(ValueError, match="cannot tow"):
        towed(objects["TUG"], objects["A320"], 5.0)
    with pytest.raises(ValueError, match="positive"):
        towed(objects["A320"], objects["TUG"], 0.0)
