"""The world's own geometry: independent of the forward model, and different from it."""

from __future__ import annotations

import ast
import csv
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.errors import CatalogError
from cavebank.scene.objects import CATALOG, load_objects
from cavebank.world import geometry
from cavebank.world.generation import dipoles, load_world, sensor_errors

SOURCE = Path(geometry.__file__)


@pytest.fixture(scope="module")
def objects():
    return load_objects()


@pytest.fixture(scope="module")
def world():
    return load_world(CATALOG / "worlds" / "default.yaml")


def test_the_world_geometry_imports_nothing_of_the_forward_model():
    tree = ast.parse(SOURCE.read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            imported |= {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            imported |= {a.name for a in node.names}
    assert not any(name.startswith("cavebank.forward") for name in imported), imported
    # the forward model's geometry is scene.objects' part builder and its geometry.yaml
    assert not {"cavebank.scene.objects.build_parts", "cavebank.scene.objects.load_objects"
                } & imported
    # nor reads the forward model's geometry file (docstrings aside)
    docstrings = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Expr)}
    literals = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
                and isinstance(n.value, str) and id(n) not in docstrings]
    assert literals and not any("geometry.yaml" in v for v in literals)


def _forward_gear(obj):
    """The forward model's main-gear footprint (y of the outer edge) and nose-to-main
    moment ratio, from its parts."""
    mains = [p for p in obj.parts if p.name.startswith("main_gear_l")]
    nose = [p for p in obj.parts if p.name == "nose_gear"][0]
    wheels_per_part = mains[0].moment
    return mains[0].height_m, nose.moment / wheels_per_part


def test_the_world_and_the_forward_model_differ_on_a_sample_of_types(objects, world):
    rng = np.random.default_rng(3)
    aircraft = sorted(t for t, o in objects.items() if o.kind == "aircraft")
    sample = rng.choice(aircraft, 30, replace=False)
    height_off, ratio_off, engines_off = 0, 0, 0
    for t in sample:
        obj = objects[t]
        g = geometry.type_geometry(obj, world.geometry, world.magnetics, world.seed)
        fwd_height, _ = _forward_gear(obj)
        height_off += abs(g.wheels[:, 2].max() - fwd_height) > 0.02
        nose = g.wheels[:, 0] > 1.0
        ratio_world = g.wheel_moment[nose].mean() / g.wheel_moment[~nose].mean()
        ratio_off += abs(ratio_world - 0.5) > 0.05   # the forward model's nose moment
        fwd_engines = np.array([p.polygon.centroid.coords[0] for p in obj.parts
                                if p.name.startswith("engine_")])
        engines_off += np.abs(g.engines[:, :2] - fwd_engines).max() > 0.05
    # a drawn value may land near the rule's by chance; most do not
    assert height_off >= 20 and ratio_off >= 20 and engines_off >= 20, (
        height_off, ratio_off, engines_off)


def test_the_rule_model_puts_the_a320s_wheels_where_the_rules_say(objects, world):
    obj = objects["A320"]
    g = geometry.type_geometry(obj, {**world.geometry, "model": "rules"}, world.magnetics,
                               world.seed)
    w = float(obj.record["main_gear_width_m"])
    tw = 0.18 + 0.025 * w                        # the rules' tyre width, by hand
    outer = g.wheels[g.wheels[:, 1] > 0, 1].max()
    assert outer == pytest.approx(w / 2 - tw / 2)
    assert np.sort(g.wheels[g.wheels[:, 1] > 0.5, 1]) == pytest.approx(
        [w / 2 - tw / 2 - 2.2 * tw, w / 2 - tw / 2])
    assert np.all(g.wheels[:, 2] == 0.5)
    assert sorted(g.wheel_moment) == pytest.approx([3.0, 3.0, 6.0, 6.0, 6.0, 6.0])


def test_the_tyre_law_fits_its_table_within_its_spread():
    law = geometry.fit_tyre_law(0.915)
    with open(geometry.TYRES, newline="") as fh:
        table = list(csv.DictReader(fh))
    with open(CATALOG / "aircraft.csv", newline="") as fh:
        records = {r["type"]: r for r in csv.DictReader(fh)}
    resid = []
    for row in table:
        rec = records[row["type"]]
        load = 0.915 * float(rec["mtow_kg"]) / geometry.main_gear_wheels(rec["main_gear_config"])
        d, _ = law.size(load)
        resid.append(math.log(float(row["outer_diameter_in"]) * 0.0254 / d))
    # least squares: residuals sum to zero, and their sd is the law's own
    assert abs(sum(resid)) < 1e-9
    assert math.sqrt(sum(r * r for r in resid) / (len(resid) - 2)) == pytest.approx(
        law.diameter_sd)
    assert 0.2 < law.diameter[1] < 0.5          # diameter grows slower than the load


@given(seed=st.integers(0, 2 ** 31), index=st.integers(0, 239))
@settings(max_examples=40, deadline=None)
def test_a_drawn_geometry_stays_inside_its_cited_ranges(seed, index):
    objects, world = _OBJECTS, _WORLD
    obj = objects[sorted(t for t, o in objects.items() if o.kind == "aircraft")[index]]
    c = world.geometry["drawn"]
    g = geometry.type_geometry(obj, world.geometry, world.magnetics, seed)
    mass = float(obj.record["mtow_kg"])
    nose = g.wheels[:, 0] > 0.5 * g.wheelbase_m
    assert nose.sum() == (2 if mass > geometry.CS23_COMMUTER_MAX_KG else 1)
    # the outer tyre's centre lies half a tyre inside the (rounded) gear width
    half = float(obj.record["main_gear_width_m"]) / 2 + c["table_rounding_ft"] * 0.3048 / 4
    assert np.abs(g.wheels[~nose, 1]).max() < half
    # axle height: below the tyre's radius, above its rim
    assert np.all(g.wheels[:, 2] > 0.0) and np.all(g.wheels[:, 2] < 1.0)
    assert np.all(g.engines[:, 2] >= float(obj.record["nacelle_diameter_m"]) / 2
                  + c["min_nacelle_clearance_m"] - 1e-9)
    assert np.all(g.wheel_moment > 0) and np.all(g.engine_moment > 0)


def test_a_type_is_drawn_once_per_world_seed(objects, world):
    a = geometry.type_geometry(objects["B738"], world.geometry, world.magnetics, 1)
    b = geometry.type_geometry(objects["B738"], world.geometry, world.magnetics, 1)
    c = geometry.type_geometry(objects["B738"], world.geometry, world.magnetics, 2)
    assert np.array_equal(a.wheels, b.wheels) and not np.array_equal(a.wheels, c.wheels)
    # every airframe of the type shares the geometry; only its moments spread
    p1, _, _ = dipoles(objects["B738"], world, np.random.default_rng(1))
    p2, _, _ = dipoles(objects["B738"], world, np.random.default_rng(2))
    assert np.array_equal(p1, p2)


def test_each_sensor_has_its_own_burial_depth(world):
    depth = sensor_errors(world, 2000).depth
    assert depth.mean() == pytest.approx(world.sensors["burial_depth_m"], abs=0.003)
    assert depth.std() == pytest.approx(world.sensors["burial_depth_sd_m"], rel=0.1)
    nominal = dataclasses.replace(world, sensors={**world.sensors, "burial_depth_sd_m": 0.0})
    assert np.all(sensor_errors(nominal, 10).depth == world.sensors["burial_depth_m"])


_OBJECTS = load_objects()
_WORLD = load_world(CATALOG / "worlds" / "default.yaml")


def _held(world, *groups):
    drawn = {**world.geometry["drawn"], "held": groups}
    return {**world.geometry, "drawn": drawn}


def test_every_draw_held_gives_the_world_laws_by_hand(objects, world):
    """The A320 with every group held: its tyres, heights, spacings, moments and engines
    from the laws and the ranges' centres, computed here step by step."""
    obj, c, mag = objects["A320"], world.geometry["drawn"], world.magnetics
    g = geometry.type_geometry(obj, _held(world, *geometry.DRAW_GROUPS), mag, world.seed)
    rec, mid = obj.record, (lambda r: (r[0] + r[1]) / 2)
    law = geometry.fit_tyre_law(mid(c["main_gear_load_share"]))
    mass = float(rec["mtow_kg"])
    d, tw = law.size(mid(c["main_gear_load_share"]) * mass / 4)       # 2 x 2 main wheels
    z = d / 2 - mid(c["deflection_of_section_height"]) * (d - law.rim_share * d) / 2
    ds = mid(c["dual_spacing_per_diameter"]) * d
    w = float(rec["main_gear_width_m"])
    main = g.wheels[g.wheels[:, 0] < 1.0]
    assert sorted(main[:, 1]) == pytest.approx(sorted(
        [s * (w / 2 - tw / 2 - j * ds) for s in (1, -1) for j in (0, 1)]))
    assert np.allclose(main[:, 2], z) and np.allclose(main[:, 0], 0.0)
    ref = mag["reference_tyre_diameter_m"]
    assert np.allclose(g.wheel_moment[:4], mag["wheel_moment_Am2"] * (d / ref) ** 3)
    # twin nose wheels at the nose share's centre, spaced by the dual spacing's centre
    dn, _ = law.size(mid(c["nose_load_share"]) * mass / 2)
    nose = g.wheels[g.wheels[:, 0] > 1.0]
    assert g.wheelbase_m == float(rec["wheelbase_m"]) and np.allclose(nose[:, 0], g.wheelbase_m)
    sn = mid(c["dual_spacing_per_diameter"]) * dn
    assert sorted(nose[:, 1]) == pytest.approx([-sn / 2, sn / 2])
    assert np.allclose(nose[:, 2], dn / 2 - mid(c["deflection_of_section_height"])
                       * (dn - law.rim_share * dn) / 2)
    assert np.allclose(g.wheel_moment[4:], mag["wheel_moment_Am2"] * (dn / ref) ** 3
                       * mid(c["unbraked_wheel_share"]))
    nd = float(rec["nacelle_diameter_m"])
    engines = np.array([[float(v) for v in rec[k].split(";")]
                        for k in ("engine_x_m", "engine_y_m", "engine_z_m")]).T
    engines[:, 2] = np.maximum(engines[:, 2], nd / 2 + c["min_nacelle_clearance_m"])
    assert np.allclose(g.engines, engines)
    assert np.allclose(g.engine_moment, mag["engine_moment_Am2_2m"] * (nd / 2) ** 3)


@given(index=st.integers(0, 239), group=st.sampled_from(sorted(geometry.DRAW_GROUPS)))
@settings(max_examples=30, deadline=None)
def test_holding_a_group_leaves_every_other_draw_as_it_was(index, group):
    objects, world = _OBJECTS, _WORLD
    obj = objects[sorted(t for t, o in objects.items() if o.kind == "aircraft")[index]]
    free = geometry.type_geometry(obj, world.geometry, world.magnetics, world.seed)
    held = geometry.type_geometry(obj, _held(world, group), world.magnetics, world.seed)
    same = {"wheels": np.allclose(free.wheels, held.wheels),
            "engines": np.allclose(free.engines, held.engines),
            # the type's moment factor is one number on all its wheels, one on its engines
            "wheel factor": np.allclose(held.wheel_moment[0] / free.wheel_moment[0],
                                        held.wheel_moment / free.wheel_moment),
            "engine moment": np.allclose(free.engine_moment, held.engine_moment)}
    keeps = {"tyre": {"engines", "engine moment"},        # the tyre moves wheels and moments
             "moment": {"wheels", "engines", "wheel factor"},
             "engines": {"wheels", "wheel factor", "engine moment"},
             "gear": {"engine moment"}}[group]
    assert all(same[k] for k in keeps), (obj.type, group, same)


def test_a_world_that_holds_no_draw_keeps_its_fingerprint(world, tmp_path):
    import yaml
    laws = load_world(CATALOG / "worlds" / "default-laws.yaml")
    assert laws.geometry["drawn"]["held"] == tuple(geometry.DRAW_GROUPS)
    assert laws.fingerprint() != world.fingerprint()
    # the default world's fingerprint is the one its archives were written with
    # (docs/measurements.md): stating held: [] changes nothing
    path = tmp_path / "none.yaml"
    path.write_text(yaml.safe_dump({"base": str(CATALOG / "worlds" / "default.yaml"),
                                    "geometry": {"drawn": {"held": []}}}))
    assert load_world(path).fingerprint() == world.fingerprint()
    assert world.fingerprint().startswith("cdba3ff9e0d2")


def test_an_unknown_group_of_draws_is_refused_naming_the_key(tmp_path):
    import yaml
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"base": str(CATALOG / "worlds" / "default.yaml"),
                                    "geometry": {"drawn": {"held": ["tyres"]}}}))
    with pytest.raises(CatalogError) as err:
        load_world(path)
    assert "held" in str(err.value) and str(path) in str(err.value)
