"""The aircraft catalog made from the FAA ACD: units, rules, reproducibility."""

import csv
import math

import pytest

from cavebank.scene.acd import (
    FT,
    arc_letter,
    build_aircraft_catalog,
    main_wheel_count,
    parse_gear_config,
    write_catalog,
)
from tests.conftest import ROOT

UPPER = {"A": 15.0, "B": 24.0, "C": 36.0, "D": 52.0, "E": 65.0, "F": 80.0}


@pytest.fixture(scope="module")
def committed():
    with open(ROOT / "catalog" / "aircraft.csv", newline="") as fh:
        return {r["type"]: r for r in csv.DictReader(fh)}


@pytest.mark.parametrize("span,letter", [(14.99, "A"), (15.0, "B"), (23.9, "B"), (24.0, "C"),
                                         (35.8, "C"), (36.0, "D"), (51.99, "D"), (60.9, "E"),
                                         (64.9, "E"), (65.0, "F"), (79.8, "F")])
def test_arc_letter_bounds(span, letter):
    assert arc_letter(span, UPPER) == letter


def test_arc_letter_refuses_beyond_code_f():
    with pytest.raises(ValueError):
        arc_letter(80.0, UPPER)


@pytest.mark.parametrize("code,wheels", [("S", 2), ("D", 4), ("2D", 8), ("3D", 12),
                                         ("2D/2D2", 16), ("2D/D1", 10), ("2D/3D2", 20),
                                         ("5D", 20), ("2S", 4)])
def test_main_wheel_count(code, wheels):
    # B747: 4 bogies of 4 wheels; MD-11: two 2D bogies and a dual centre gear; A380: 20.
    assert main_wheel_count(code) == wheels


def test_unknown_gear_config_is_refused():
    with pytest.raises(ValueError, match="unknown main gear"):
        parse_gear_config("2X")


def test_committed_catalog_is_what_the_script_makes(tmp_path, committed):
    out = tmp_path / "aircraft.csv"
    write_catalog(build_aircraft_catalog(ROOT / "catalog" / "acd.yaml"), out)
    with open(out, newline="") as fh:
        rebuilt = {r["type"]: r for r in csv.DictReader(fh)}
    assert rebuilt == committed
    # byte for byte, from the copy of the FAA table inside the repository (make catalog)
    assert out.read_bytes() == (ROOT / "catalog" / "aircraft.csv").read_bytes()


def test_units_are_metres(committed):
    # B738: 117.4 ft span with winglets, 129.5 ft long, 23.0 ft main gear width (FAA ACD).
    b738 = committed["B738"]
    assert float(b738["wingspan_m"]) == pytest.approx(117.4 * FT, abs=0.006)
    assert float(b738["length_m"]) == pytest.approx(129.5 * FT, abs=0.006)
    assert float(b738["main_gear_width_m"]) == pytest.approx(23.0 * FT, abs=0.006)


def test_arc_column_follows_wingspan(committed):
    for r in committed.values():
        assert r["arc"] == arc_letter(float(r["wingspan_m"]) - 0.005, UPPER) or \
            r["arc"] == arc_letter(float(r["wingspan_m"]) + 0.005, UPPER)
    assert committed["A388"]["arc"] == "F" and committed["B77W"]["arc"] == "E"
    assert committed["A320"]["arc"] == "C" and committed["CRJ9"]["arc"] == "C"


def test_airport_types_are_present(committed):
    for t in ["A318", "A319", "A320", "A321", "A20N", "A332", "A359", "A388", "B737", "B738",
              "B744", "B748", "B752", "B763", "B77W", "B789", "E170", "E75L", "E190", "CRJ9",
              "AT76", "DH8D", "BCS3"]:
        assert t in committed, t
    assert "F16" not in committed  # combat aircraft are excluded by catalog/acd.yaml


def test_seventeen_categories(committed):
    assert {int(r["cat17"]) for r in committed.values()} == set(range(1, 18))
    # types that differ only slightly share a category
    assert committed["A320"]["cat17"] == committed["A321"]["cat17"]
    assert committed["B744"]["cat17"] == committed["B748"]["cat17"]
    assert committed["A320"]["cat17"] != committed["A388"]["cat17"]


def test_engine_rule(committed):
    a320, crj9, a388 = committed["A320"], committed["CRJ9"], committed["A388"]
    assert a320["engine_mount"] == "wing" and crj9["engine_mount"] == "rear"
    y = [float(v) for v in a320["engine_y_m"].split(";")]
    semi = float(a320["wingspan_m"]) / 2
    assert sorted(y) == pytest.approx([-0.33 * semi, 0.33 * semi], abs=0.01)
    assert len(a388["engine_y_m"].split(";")) == 4
    # rear engines sit behind the main gear, wing engines ahead of it
    assert float(crj9["engine_x_m"].split(";")[0]) < 0 < float(a320["engine_x_m"].split(";")[0])
    assert all(math.isfinite(float(v)) for v in a388["engine_z_m"].split(";"))
