"""The sweep flow: whole pipelines per point on tiny worlds, one shared bank, the table
and the curves, and a rerun that finds every point done."""

from __future__ import annotations

import pandas as pd
import pytest
import yaml

from cavebank.settings import pipeline_settings
from cavebank.world.generation import load_world
from tests.conftest import ROOT
from tests.flows.test_pipeline import TINY_TRAINING

pytestmark = pytest.mark.slow


def test_a_sweep_runs_every_point_and_resumes(prefect_api, tmp_path, write_space):
    from flows.sweep import sweep

    space = write_space(objects={"types": ["A320", "B738", "CRJ9", "E75L", "CRJ2", "E145",
                                           "B763", "B77W", "A388"], "vehicles": ["TUG"]})
    world = tmp_path / "tiny-world.yaml"
    world.write_text(yaml.safe_dump({
        "base": str(ROOT / "catalog" / "worlds" / "demo.yaml"),
        "traffic": {"movements_per_day": {"min": 14, "max": 18}}}))
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text(yaml.safe_dump({
        "name": "tiny", "world": str(world), "start_date": "2025-06-02", "days": 4, "seed": 7,
        "grid": "one-at-a-time", "space": str(space), "bank": str(tmp_path / "bank.zarr"),
        "match": str(ROOT / "catalog" / "match-arc.yaml"),
        "motion_match": str(ROOT / "catalog" / "match-motion.yaml"),
        "train": str(TINY_TRAINING), "data": str(tmp_path / "sweep"),
        "knobs": {"sensor_noise": {"default": "x1", "values": {
            "x1": {}, "x2": {"sensors": {"noise_nT": 6.0}}}}}}))
    out = sweep(config=str(cfg))
    assert out["points"] == ["base", "sensor_noise=x2"]
    table = pd.read_csv(out["csv"])
    assert len(table) == 2 * 3
    for point in out["points"]:
        folder = tmp_path / "sweep" / point
        c = pipeline_settings(folder / "pipeline.yaml")
        assert c.bank == str(tmp_path / "bank.zarr")          # one bank for every point
        assert c.train == str(TINY_TRAINING)                  # the sweep's training
        noise = load_world(c.world).sensors["noise_nT"]
        assert noise == (6.0 if point != "base" else 3.0)
        t1 = pd.read_csv(folder / "report" / "table1.csv", index_col=0)
        rows = table[table["point"] == point].set_index("task")
        for task in ("arc", "cat17"):
            assert rows.loc[task, "caveperception_f1"] == pytest.approx(
                t1.loc["CavePerception", f"{task} f1"], abs=1e-4)
            assert rows.loc[task, "best_classifier_f1"] == pytest.approx(
                t1.loc[["RF", "XGBoost", "Transformer"], f"{task} f1"].max(), abs=1e-4)
            assert rows.loc[task, "majority_share"] == pytest.approx(
                t1.loc["Random", f"{task} recall"], abs=1e-4)
    (png,) = out["pngs"]
    assert png.endswith("sweep-sensor_noise.png")
    assert (tmp_path / "sweep" / "sweep-sensor_noise.png").stat().st_size > 10_000
    # a rerun finds both points done and writes the same table
    before = (tmp_path / "sweep" / "sweep.csv").read_bytes()
    again = sweep(config=str(cfg))
    assert (tmp_path / "sweep" / "sweep.csv").read_bytes() == before
    assert again["wall_s"] < out["wall_s"] / 3
