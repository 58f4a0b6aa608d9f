"""The calibration store (cavebank.calibrate.store) end to end on a small world: what it
writes, that a rerun and a killed run end with the same bytes, that other inputs are
refused, that it opens no world file, and that a bank built from it records it."""

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from cavebank.calibrate import store
from cavebank.forward import bank
from cavebank.forward.hypotheses import load_space
from cavebank.readings import archive
from cavebank.scene.objects import CATALOG, load_objects
from tests.conftest import demo_world_events, saved_split, small_calibration

SPACE = str(CATALOG / "spaces" / "demo.yaml")
_OPENED: list[str] | None = None


def _audit(event, args):
    if event == "open" and _OPENED is not None and isinstance(args[0], str | Path):
        _OPENED.append(str(args[0]))


sys.addaudithook(_audit)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("calibrate")
    archive_url, events_url = demo_world_events(tmp, "calworld", 4, (30, 40))
    models = saved_split(events_url, archive_url, tmp / "models")
    settings = small_calibration(tmp / "calibrate.yaml")
    return tmp, archive_url, events_url, str(models), settings


@pytest.fixture(scope="module")
def calibrated(inputs):
    global _OPENED
    tmp, archive_url, events_url, models, settings = inputs
    _OPENED = []
    try:
        cal = store.calibrate(events_url, archive_url, models, SPACE, str(tmp / "cal"), settings)
        opened = list(_OPENED)
    finally:
        _OPENED = None
    return cal, opened


def _bytes(folder: Path) -> dict[str, bytes]:
    return {f.name: f.read_bytes() for f in sorted(folder.iterdir())}


def test_the_store_holds_the_fit_and_its_forward_model(calibrated, inputs):
    cal, _ = calibrated
    assert sorted(f.name for f in cal.path.iterdir()) == [
        "calibration.json", "geometry.yaml", "rejected.csv", "shapes.csv", "types.csv"]
    fit = cal.meta["fit"]
    assert fit["n_passes"] > 0 and fit["n_cells"] > 0
    rms = fit["rms_log_residual"]
    assert rms["laws_and_types"] <= rms["laws"] < rms["prior"]
    assert cal.site["archive"] == str(Path(inputs[1]).resolve())
    # the site also names its movement log by content (a copied archive is the same site)
    assert cal.site["movements"] == archive.movements_digest(inputs[1]) == \
        cal.meta["inputs"]["movements"]
    # the calibrated geometry is a forward model the catalog loads, with the factors
    objects = load_objects(geometry_yaml=cal.geometry_yaml)
    factors = cal.factors.set_index("type")["factor"]
    t = factors.index[0]
    prior = load_objects()
    wheel = next(p for p in objects[t].parts if p.name == "main_gear_l0").moment
    assert wheel != next(p for p in prior[t].parts if p.name == "main_gear_l0").moment
    # every training event is a pass or rejected with its reason
    rejected = cal.path / "rejected.csv"
    assert set(rejected.read_text().splitlines()[0].split(",")) == {"event_id", "reason"}
    assert all(p > 0 for p in factors)
    # the types' shapes: every type with passes has its row, the accepted ones are the
    # calibrated geometry's type_geometry, and the catalog builds them
    shapes = pd.read_csv(cal.path / "shapes.csv")
    assert set(shapes["type"]) == set(cal.factors["type"])
    kept = shapes[shapes["accepted"]]
    section = yaml.safe_load(cal.geometry_yaml.read_text()).get("type_geometry", {})
    assert sorted(section) == sorted(kept["type"])
    assert fit["type_geometry"] == {"method": "passes",
                                    "searched": int((shapes["n_candidates"] > 0).sum()),
                                    "accepted": len(kept)}
    for r in kept.itertuples():
        assert {p.height_m for p in objects[r.type].parts
                if not p.name.startswith("engine")} == {r.gear_height_m}


def test_the_calibration_opens_no_world_file(calibrated, inputs):
    """Its constants come from the recordings: no world configuration (the test world's
    YAML, catalog/worlds, catalog/world) is opened while it fits."""
    _, opened = calibrated
    tmp = inputs[0]
    assert opened, "the audit hook saw no file"
    world_files = [f for f in opened if f.endswith("calworld.yaml") or "/catalog/worlds/" in f
                   or "/catalog/world/" in f]
    assert not world_files
    assert any(f.endswith("geometry.yaml") for f in opened)
    assert str(tmp) in " ".join(opened)


def test_a_rerun_keeps_and_a_killed_run_rewrites_the_same_bytes(calibrated, inputs):
    cal, _ = calibrated
    tmp, archive_url, events_url, models, settings = inputs
    before = _bytes(cal.path)
    again = store.calibrate(events_url, archive_url, models, SPACE, str(cal.path), settings)
    assert again.fingerprint == cal.fingerprint and _bytes(cal.path) == before
    # a run killed before its rename leaves its temporary folder and no store
    fresh = tmp / "killed"
    (tmp / ".killed.tmp-1").mkdir()
    (tmp / ".killed.tmp-1" / "geometry.yaml").write_text("half")
    store.calibrate(events_url, archive_url, models, SPACE, str(fresh), settings)
    assert _bytes(fresh) == before


def test_other_inputs_are_refused_unless_overwritten(calibrated, inputs):
    cal, _ = calibrated
    tmp, archive_url, events_url, models, settings = inputs
    other = tmp / "other.yaml"
    other.write_text(settings.read_text().replace("seed: 0", "seed: 1"))
    target = tmp / "replaced"
    shutil.copytree(cal.path, target)          # the store of the settings, as written
    with pytest.raises(store.CalibrationMismatch, match="--overwrite"):
        store.calibrate(events_url, archive_url, models, SPACE, str(target), other)
    replaced = store.calibrate(events_url, archive_url, models, SPACE, str(target), other,
                               overwrite=True)
    assert replaced.fingerprint != cal.fingerprint
    assert json.loads((target / "calibration.json").read_text())["settings"]["seed"] == 1


def test_a_bank_from_the_calibration_records_it(calibrated, tmp_path):
    cal, _ = calibrated
    objects = load_objects(geometry_yaml=cal.geometry_yaml)
    space = load_space(SPACE, objects)
    fitted = bank.plan_bank(space, objects, geometry_yaml=cal.geometry_yaml,
                            calibration={"fingerprint": cal.fingerprint, "site": cal.site})
    prior = bank.plan_bank(load_space(SPACE, load_objects()), load_objects())
    assert fitted.fingerprint != prior.fingerprint
    assert fitted.model.gear_height == pytest.approx(cal.meta["laws"]["gear_height_m"])
    url = str(tmp_path / "bank.zarr")
    bank.create_store(url, fitted)
    bank.build_chunk(0, url, fitted)
    attrs = bank.stores.open_group(url, "r").attrs
    assert attrs["calibration"]["fingerprint"] == cal.fingerprint
    assert attrs["calibration"]["site"] == cal.site
    # the calibrated forward model simulates with the fitted moments
    assert not np.array_equal(bank.simulate_chunk(fitted, 0)[0], bank.simulate_chunk(prior, 0)[0])


def test_no_passes_is_a_clear_error(inputs, tmp_path):
    tmp, archive_url, events_url, models, settings = inputs
    empty = tmp_path / "models"
    empty.mkdir()
    labels = pd.read_parquet(Path(models) / "labels.parquet")
    labels.assign(split="test").to_parquet(empty / "labels.parquet", index=False)
    with pytest.raises(ValueError, match="no labelled aircraft events"):
        store.calibrate(events_url, archive_url, str(empty), SPACE, str(tmp_path / "c"),
                        settings)


def test_shapes_chosen_by_the_ranking_come_from_training_events(inputs, calibrated):
    """With ``method: ranking`` (in two processes) the store writes the choice and its
    sample: training events only, each with its ranks; the sample's shares are those
    ranks'; the geometry carries the chosen shapes only where the held-out days gained;
    the laws and factors are those of the same fit without the ranking."""
    tmp, archive_url, events_url, models, settings = inputs
    doc = yaml.safe_load(settings.read_text())
    doc["type_geometry"] = {**doc["type_geometry"], "method": "ranking", "workers": 2}
    ranked = tmp / "ranked.yaml"
    ranked.write_text(yaml.safe_dump(doc))
    cal = store.calibrate(events_url, archive_url, models, SPACE, str(tmp / "ranked"), ranked)
    files = sorted(f.name for f in cal.path.iterdir())
    assert "ranking.csv" in files and "ranking-sample.csv" in files
    sample = pd.read_csv(cal.path / "ranking-sample.csv")
    labels = pd.read_parquet(Path(models) / "labels.parquet")
    train = set(labels.loc[labels["split"] == "train", "event_id"])
    assert len(sample) > 0 and set(sample["event_id"]) <= train
    assert len(sample) == min(doc["type_geometry"]["ranking"]["events"], len(sample))
    top = doc["type_geometry"]["ranking"]["top"]
    meta = cal.meta["fit"]["type_geometry"]
    assert meta["method"] == "ranking" and meta["sample_events"] == len(sample)
    for key, column in (("rules", "rank_rules"), ("chosen", "rank_chosen"),
                        ("held_out", "rank_held_out")):
        assert meta["share"][key] == pytest.approx(np.mean(sample[column].between(1, top)))
        # each type's own share, averaged over the types: literally
        own = [np.mean(g[column].between(1, top)) for _, g in sample.groupby("type")]
        assert meta["share"][f"{key}_per_type"] == pytest.approx(np.mean(own))
    assert meta["held_out_gain"] == (meta["share"]["held_out"] > meta["share"]["rules"])
    table = pd.read_csv(cal.path / "ranking.csv")
    section = yaml.safe_load(cal.geometry_yaml.read_text()).get("type_geometry", {})
    chosen = table[table["chosen"]]
    assert sorted(section) == (sorted(chosen["type"]) if meta["held_out_gain"] else [])
    assert meta["chosen"] == len(chosen)
    # the shapes come after the laws, which are those of the other store's fit (whose
    # shapes, fitted to the passes, come after the laws too)
    passes_fit, _ = calibrated
    assert cal.meta["laws"] == passes_fit.meta["laws"]
    assert cal.fingerprint != passes_fit.fingerprint
