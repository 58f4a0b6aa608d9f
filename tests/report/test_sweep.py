"""The points of a sweep, their settings files, and the rows read from their reports."""

from __future__ import annotations

import math

import pandas as pd
import pytest
import yaml

from cavebank.errors import CatalogError
from cavebank.report.sweep import point_rows, points, write_point
from cavebank.settings import sweep_settings
from cavebank.world.generation import load_world
from tests.conftest import ROOT

KNOBS = {"a": {"default": "1", "values": {"0": {"magnetics": {"airframe_variation_sd": 0.0}},
                                          "1": {}, "2": {"magnetics": {
                                              "airframe_variation_sd": 0.5}}}},
         "b": {"default": "x1", "values": {"x1": {}, "x2": {"sensors": {"noise_nT": 6.0}}}},
         "c": {"default": "on", "values": {"off": {"traffic": {"stop_share": 0.0}},
                                           "on": {}}}}


def _sweep(tmp_path, **over):
    doc = {"name": "t", "world": str(ROOT / "catalog" / "worlds" / "demo.yaml"),
           "start_date": "2024-05-01", "days": 3, "seed": 5, "grid": "one-at-a-time",
           "space": "catalog/spaces/demo.yaml", "bank": str(tmp_path / "bank.zarr"),
           "match": "catalog/match.yaml", "motion_match": "catalog/match-motion.yaml",
           "data": str(tmp_path / "sweep"), "knobs": KNOBS, **over}
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(doc))
    return sweep_settings(path), str(path)


def test_one_knob_at_a_time_and_the_full_grid(tmp_path):
    s, _ = _sweep(tmp_path)
    pts = points(s)
    # the base, then every other value of each knob: 1 + 2 + 1 + 1
    assert [p.name for p in pts] == ["base", "a=0", "a=2", "b=x2", "c=off"]
    assert pts[0].values == {"a": "1", "b": "x1", "c": "on"}
    assert pts[2].values == {"a": "2", "b": "x1", "c": "on"}
    full = points(_sweep(tmp_path, grid="full")[0])
    assert len(full) == 3 * 2 * 2 and full[0].name == "base"
    assert len({p.name for p in full}) == len(full)
    assert "a=0,b=x2,c=off" in {p.name for p in full}


def test_a_point_is_the_base_world_with_its_overrides(tmp_path):
    s, path = _sweep(tmp_path, grid="full")
    base = load_world(ROOT / "catalog" / "worlds" / "demo.yaml")
    p = next(p for p in points(s) if p.name == "a=2,b=x2")
    cfg = write_point(s, p, path)
    w = load_world(cfg.parent / "world.yaml")
    assert (w.days, w.seed, w.start_date.isoformat()) == (3, 5, "2024-05-01")
    assert w.magnetics["airframe_variation_sd"] == 0.5 and w.sensors["noise_nT"] == 6.0
    assert w.traffic == base.traffic and w.geometry == base.geometry
    assert {k: v for k, v in w.sensors.items() if k != "noise_nT"} == {
        k: v for k, v in base.sensors.items() if k != "noise_nT"}
    pipe = yaml.safe_load(cfg.read_text())
    assert pipe["bank"] == s.bank and pipe["data"] == str(cfg.parent)
    # unchanged settings leave the files alone (a finished point stays finished)
    mtime = cfg.stat().st_mtime_ns
    write_point(s, p, path)
    assert cfg.stat().st_mtime_ns == mtime


def test_a_knob_whose_default_is_not_a_value_is_refused(tmp_path):
    knobs = {"a": {"default": "9", "values": {"0": {}, "1": {}}}}
    with pytest.raises(CatalogError, match="knobs"):
        _sweep(tmp_path, knobs=knobs)


def test_rows_take_the_best_single_classifier_and_the_majority_share(tmp_path):
    s, _ = _sweep(tmp_path)
    models = ["Random", "RF", "XGBoost", "Transformer", "phi(E)", "CavePerception"]
    table = pd.DataFrame({"model": models,
                          "arc recall": [0.7, 0.8, 0.8, 0.8, 0.8, 0.9],
                          "arc f1": [0.58, 0.81, 0.86, 0.84, 0.87, 0.9],
                          "cat17 recall": [0.6] * 6, "cat17 f1": [0.4, 0.7, 0.6, 0.75, 0.76, 0.8],
                          "type recall": [0.2] * 6, "type f1": [math.nan] * 6})
    figures = {"n_test": 10, "stores": {"CavePerception": {"top3_arc": 0.9, "top3_cat17": 0.6,
                                                           "top3_type": 0.3}}}
    rows = {r["task"]: r for r in point_rows(s, points(s)[1], table, figures)}
    assert rows["arc"]["best_classifier"] == "XGBoost" and rows["arc"]["best_classifier_f1"] == 0.86
    assert rows["cat17"]["best_classifier"] == "Transformer"
    assert rows["type"]["best_classifier"] is None
    assert rows["arc"]["majority_share"] == 0.7 and rows["arc"]["caveperception_f1"] == 0.9
    assert rows["arc"]["knob"] == "a" and rows["arc"]["value"] == "0"
    assert rows["arc"]["top3_motion_only"] is None and rows["type"]["top3_caveperception"] == 0.3


def test_the_rule_geometry_point_is_the_forward_models_geometry(tmp_path):
    """The default sweep's geometry_deviations=off world builds every type by the forward
    model's own rules (catalog/geometry.yaml), so that point has no geometry error."""
    s = sweep_settings(ROOT / "catalog" / "sweeps" / "default.yaml")
    s = s.model_copy(update={"data": str(tmp_path)})
    p = next(p for p in points(s) if p.name == "geometry_deviations=off")
    w = load_world(write_point(s, p, "default.yaml").parent / "world.yaml")
    fwd = yaml.safe_load((ROOT / "catalog" / "geometry.yaml").read_text())
    rules, tyre, mag = w.geometry["rules"], fwd["tyre"], fwd["magnetics"]
    assert w.geometry["model"] == "rules" and w.sensors["burial_depth_sd_m"] == 0.0
    assert w.sensors["burial_depth_m"] == fwd["sensor"]["burial_depth_m"]
    assert rules["tyre_width_m"] == {"intercept": tyre["width_intercept_m"],
                                     "per_gear_width": tyre["width_per_gear_width"]}
    assert (rules["dual_spacing_per_tyre_width"], rules["axle_spacing_per_tyre_width"],
            rules["bogie_length_per_tyre_width"]) == (
        tyre["dual_spacing_per_width"], tyre["axle_spacing_per_width"],
        tyre["diameter_per_width"])
    assert rules["body_gear_lateral_per_gear_width"] == fwd["body_gear"]["lateral_per_gear_width"]
    assert rules["nose_tyre_width_fraction"] == fwd["nose_gear"]["tyre_width_fraction"]
    assert rules["nose_wheel_share"] == mag["nose_moment_per_wheel"] / mag["moment_per_wheel"]
    assert rules["wheel_height_m"] == mag["gear_height_m"]
    # the engines: the same moment per (D / 2 m)^3 relative to a main wheel
    assert w.magnetics["engine_moment_Am2_2m"] / w.magnetics["wheel_moment_Am2"] == \
        mag["engine_moment_2m"]["Jet"] / mag["moment_per_wheel"]
