"""Settings: one loader, schemas that refuse unknown keys naming the file and the key,
and one ``base:`` inheritance, against hand-written files."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from cavebank import settings
from cavebank.errors import CatalogError
from cavebank.settings import (
    CATALOG,
    ROOT,
    CalibrationSettings,
    ColdStartSettings,
    InverseSettings,
    MatchSettings,
    PipelineSettings,
    TrainSettings,
    WorldSettings,
    inverse_settings,
    load,
    match_settings,
    pipeline_settings,
    read_yaml,
    resolve,
)


def write(path: Path, doc: dict | str) -> Path:
    path.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize("pattern, schema", [
    ("inverse.yaml", InverseSettings), ("match*.yaml", MatchSettings),
    ("train*.yaml", TrainSettings), ("calibrate.yaml", CalibrationSettings),
    ("worlds/*.yaml", WorldSettings),
    ("pipelines/*.yaml", PipelineSettings), ("coldstart.yaml", ColdStartSettings)])
def test_every_catalog_file_is_valid(pattern, schema):
    files = sorted(CATALOG.glob(pattern))
    assert files
    for f in files:
        load(f, schema)


def test_a_cold_start_needs_rising_days(tmp_path):
    doc = {"pipeline": "catalog/pipelines/demo.yaml", "matches": "m", "data": "d"}
    with pytest.raises(CatalogError, match="days must rise"):
        load(write(tmp_path / "c.yaml", {**doc, "days": [0, 30, 7]}), ColdStartSettings)
    with pytest.raises(CatalogError, match="days"):
        load(write(tmp_path / "c.yaml", {**doc, "days": [-1, 7]}), ColdStartSettings)
    assert load(write(tmp_path / "c.yaml", {**doc, "days": [0, 7]}), ColdStartSettings).days \
        == [0, 7]


def test_base_merges_mappings_at_every_depth(tmp_path):
    write(tmp_path / "a.yaml", {"x": 1, "m": {"p": 1, "q": {"r": 1, "s": 2}}, "l": [1, 2]})
    write(tmp_path / "b.yaml", {"base": "a.yaml", "m": {"q": {"s": 3}}, "l": [9]})
    write(tmp_path / "c.yaml", {"base": "b.yaml", "x": 2})
    assert read_yaml(tmp_path / "c.yaml") == {"x": 2, "m": {"p": 1, "q": {"r": 1, "s": 3}},
                                              "l": [9]}


def test_probabilistic_matching_inherits_the_default():
    base, prob = match_settings(), match_settings(CATALOG / "match-probabilistic.yaml")
    assert prob.reduction.category == "arc" and prob.reduction.probability_mass == 0.9
    assert prob.kernel == base.kernel and prob.lines == base.lines
    assert prob.reduction.speed_tolerance_mps == base.reduction.speed_tolerance_mps


def test_an_unknown_key_is_named_with_its_file(tmp_path):
    doc = yaml.safe_load((CATALOG / "inverse.yaml").read_text())
    doc["detection"]["lagg"] = 3
    f = write(tmp_path / "inv.yaml", doc)
    with pytest.raises(CatalogError) as e:
        inverse_settings(f)
    assert str(f) in str(e.value) and "detection.lagg" in str(e.value)
    assert "unknown key" in str(e.value)


def test_a_misspelt_key_in_a_based_file_is_refused_not_reported_missing(tmp_path):
    f = write(tmp_path / "m.yaml", f"base: {CATALOG / 'match.yaml'}\n"
                                   "reduction: {speedz_tolerance_mps: 2}\n")
    with pytest.raises(CatalogError, match=r"reduction\.speedz_tolerance_mps.*unknown key"):
        match_settings(f)


@pytest.mark.parametrize("edit, key, words", [
    ({"kernel": "fast"}, "kernel", "'runs', 'bits' or 'torch'"),
    ({"lines": "perpendicular"}, "lines", "valid list"),
    ({"top_k": 0}, "top_k", "greater than 0"),
    ({"reduction": {"category": "wingspan"}}, "reduction.category", "'arc', 'cat17'"),
    ({"reduction": {"probability_mass": 1.5}}, "reduction.probability_mass", "less than"),
])
def test_a_wrong_value_names_the_key_and_what_was_expected(tmp_path, edit, key, words):
    f = write(tmp_path / "m.yaml", {"base": str(CATALOG / "match.yaml"), **edit})
    with pytest.raises(CatalogError) as e:
        match_settings(f)
    assert f"record {key}," in str(e.value) and words in str(e.value)


def test_a_missing_key_is_named(tmp_path):
    doc = yaml.safe_load((CATALOG / "match.yaml").read_text())
    del doc["top_k"]
    with pytest.raises(CatalogError, match="record top_k, .*missing key"):
        match_settings(write(tmp_path / "m.yaml", doc))


def test_bad_files(tmp_path):
    with pytest.raises(CatalogError, match="no such file"):
        match_settings(tmp_path / "none.yaml")
    with pytest.raises(CatalogError, match="must be a YAML mapping"):
        match_settings(write(tmp_path / "list.yaml", "- 1\n- 2\n"))
    with pytest.raises(CatalogError, match="not YAML"):
        match_settings(write(tmp_path / "bad.yaml", "a: [1,\n"))
    write(tmp_path / "self.yaml", "base: self.yaml\n")
    with pytest.raises(CatalogError, match="bases itself"):
        match_settings(tmp_path / "self.yaml")
    f = write(tmp_path / "orphan.yaml", "base: gone.yaml\n")
    with pytest.raises(CatalogError, match=f"{f}: record base.*no such file"):
        match_settings(f)


def test_pipeline_paths_are_absolute_and_bank_is_the_shared_bank():
    c = pipeline_settings(CATALOG / "pipelines" / "paper-apron.yaml")
    assert c.shared_bank == str(ROOT / "data" / "default" / "bank.zarr") == c.bank
    assert c.events == str(ROOT / "data" / "paper-apron" / "events.zarr")
    assert Path(c.space).is_absolute() and Path(c.space).is_file()
    # a check world fits its own forward model, so it builds its own bank
    check = pipeline_settings(CATALOG / "pipelines" / "check-seed.yaml")
    assert check.shared_bank is None and check.bank == check.store("bank.zarr")
    assert check.calibrate == str(CATALOG / "calibrate.yaml")
    demo = pipeline_settings(CATALOG / "pipelines" / "demo.yaml")
    assert demo.shared_bank is None and demo.bank == demo.store("bank.zarr")


def test_a_calibrating_pipeline_owns_its_bank(tmp_path):
    base = yaml.safe_load((CATALOG / "pipelines" / "demo.yaml").read_text())
    own = pipeline_settings(write(tmp_path / "own.yaml", {
        **base, "calibrate": "catalog/calibrate.yaml"}))
    assert own.calibrate == str(CATALOG / "calibrate.yaml")
    assert own.calibration == own.store("calibration") and own.bank == own.store("bank.zarr")
    with pytest.raises(CatalogError, match="calibrate and a shared bank exclude each other"):
        pipeline_settings(write(tmp_path / "shared.yaml", {
            **base, "calibrate": "catalog/calibrate.yaml", "bank": "data/default/bank.zarr"}))
    bad = write(tmp_path / "bad.yaml", (CATALOG / "calibrate.yaml").read_text().replace(
        "max: 1.2", "max: 0.1"))
    with pytest.raises(CatalogError, match="must exceed min"):
        settings.calibration_settings(bad)


def test_settings_are_immutable():
    s = match_settings()
    with pytest.raises(ValueError):
        s.top_k = 3


def test_catalog_paths_resolve_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve("catalog/match.yaml") == CATALOG / "match.yaml"
    assert resolve("mine.yaml") == Path("mine.yaml")          # others as named
    assert match_settings("catalog/match.yaml") == match_settings()
    # an installed package (no checkout): the data folder is the working directory's
    monkeypatch.setattr(settings, "CHECKOUT", False)
    c = pipeline_settings("catalog/pipelines/demo.yaml")
    assert c.data == str(tmp_path / "data" / "demo")
    assert c.space == str(ROOT / "catalog" / "spaces" / "demo.yaml")


def test_the_wheel_carries_every_package_and_the_catalog():
    import tomllib

    doc = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    packages = {str(p.parent.relative_to(ROOT)).replace("/", ".")
                for p in (ROOT / "cavebank").rglob("__init__.py")} | {"flows"}
    assert set(doc["packages"]) == packages | {"cavebank.catalog"}
    assert doc["package-dir"]["cavebank.catalog"] == "catalog"
    patterns = doc["package-data"]["cavebank.catalog"]
    files = [f.relative_to(CATALOG) for f in CATALOG.rglob("*") if f.is_file()]
    assert all(any(f.match(p) for p in patterns) for f in files), files


def test_folder_stores_take_paths_and_file_urls_only():
    from cavebank.settings import local_folder

    assert local_folder("/data/matches", "results store") == "/data/matches"
    assert local_folder("file:///data/matches", "results store") == "/data/matches"
    with pytest.raises(ValueError, match=r"results store s3://b/m: a local folder"):
        local_folder("s3://b/m", "results store")


def test_the_coarse_space_doubles_the_default_speed_and_offset_steps():
    """``catalog/spaces/coarse.yaml`` inherits the default space and only doubles its
    speed and offset steps, and tows nothing: the default is 244 types x 2 directions x
    21 speeds x 5 angles x 8 offsets, then its 240 aircraft types towed at 7 speeds,
    the coarse one 11 speeds (a subset of the default's) and 4 offsets."""
    from cavebank.forward.hypotheses import load_space
    from cavebank.scene.objects import load_objects

    objects = load_objects()
    default = load_space(CATALOG / "spaces" / "default.yaml", objects)
    coarse = load_space(CATALOG / "spaces" / "coarse.yaml", objects)
    assert default.size == 244 * 2 * 21 * 5 * 8 + 240 * 2 * 7 * 5 * 8 == 544_320
    assert coarse.size == 244 * 2 * 11 * 5 * 4 == 107_360
    assert default.towed_by == "TUG" and coarse.towed_by is None
    assert set(coarse.speeds) <= set(default.speeds)
    assert np.allclose(np.diff(default.speeds), 0.5) and np.allclose(np.diff(coarse.speeds), 1)
    assert np.allclose(np.diff(default.offsets), 0.5) and np.allclose(np.diff(coarse.offsets), 1)
    assert (coarse.types, coarse.angles, coarse.layout, coarse.reporting) == (
        default.types, default.angles, default.layout, default.reporting)
