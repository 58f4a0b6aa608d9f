"""Build the aircraft catalog from the FAA Aircraft Characteristics Database.

The FAA table (AC 150/5300-13B, 2023 release) gives, in feet, the wingspan, length,
wheelbase, cockpit-to-main-gear distance, main gear width (outer tyre to outer tyre),
main gear configuration, engine count and class, and the US IFR operations of
2021-2022. This module converts it to metres, keeps the types an apron sees, estimates
engine positions by the documented rule in ``catalog/acd.yaml``, and derives the ARC
letter and the 17 geometric categories (cat17). ``cavebank catalog build`` runs it.
"""

from __future__ import annotations

import csv
import logging
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy.cluster.hierarchy import fcluster, linkage

from cavebank.errors import CatalogError

log = logging.getLogger(__name__)

FT = 0.3048  # metres per international foot
LB = 0.45359237  # kilograms per avoirdupois pound

#: The columns of ``catalog/aircraft.csv``, in order.
AIRCRAFT_COLUMNS = [
    "type", "manufacturer", "model", "engine_class", "n_engines", "engine_mount",
    "wingspan_m", "length_m", "tail_height_m", "wheelbase_m", "cockpit_to_main_gear_m",
    "main_gear_width_m", "main_gear_config", "engine_x_m", "engine_y_m", "engine_z_m",
    "nacelle_diameter_m", "nacelle_length_m", "mtow_kg", "ifr_operations", "arc", "cat17",
]

_REQUIRED_FT = {
    "length_m": "Length_ft",
    "tail_height_m": "Tail_Height_at_OEW_ft",
    "wheelbase_m": "Wheelbase_ft",
    "cockpit_to_main_gear_m": "Cockpit_to_Main_Gear_ft",
    "main_gear_width_m": "Main_Gear_Width_ft",
}
_GEAR_GROUP = re.compile(r"^(\d*)([SDTQ])(\d*)$")
_WHEELS_PER_AXLE = {"S": 1, "D": 2, "T": 3, "Q": 4}


@dataclass(frozen=True)
class GearGroup:
    """One group of main gears parsed from an FAA gear-configuration code.

    Attributes
    ----------
    n_axles : int
        Axles in tandem on one gear leg.
    wheels_per_axle : int
        Wheels side by side on one axle.
    count : int
        For the wing group: gear legs in tandem on each side (usually 1). For a body
        group: how many body gears (2 = one pair, 1 = one on the centreline).
    """

    n_axles: int
    wheels_per_axle: int
    count: int


def parse_gear_config(code: str) -> list[GearGroup]:
    """Parse an FAA main-gear code (FAA Order 5300.7 naming) into gear groups.

    ``"2D"`` is dual tandem, ``"3D"`` triple dual tandem, ``"2D/2D2"`` a 2D wing gear
    pair plus two 2D body gears (B747), ``"2D/D1"`` plus one dual centreline gear.

    Parameters
    ----------
    code : str
        The ``Main_Gear_Config`` value.

    Returns
    -------
    list of GearGroup
        The wing group first, then body groups.

    Raises
    ------
    ValueError
        If a part of the code is not of the form ``[n]{S,D,T,Q}[m]``.
    """
    groups = []
    for part in code.strip().split("/"):
        m = _GEAR_GROUP.match(part.strip())
        if not m:
            raise ValueError(f"unknown main gear configuration {code!r}")
        groups.append(GearGroup(int(m.group(1) or 1), _WHEELS_PER_AXLE[m.group(2)],
                                int(m.group(3) or 1)))
    return groups


def main_wheel_count(code: str) -> int:
    """Number of main-gear wheels of a configuration code (both sides, body gears too)."""
    groups = parse_gear_config(code)
    wing = groups[0]
    n = 2 * wing.count * wing.n_axles * wing.wheels_per_axle
    for g in groups[1:]:
        n += g.count * g.n_axles * g.wheels_per_axle
    return n


def arc_letter(wingspan_m: float, upper: dict[str, float]) -> str:
    """ICAO Aerodrome Reference Code letter of a wingspan in metres (A..F)."""
    for letter, bound in upper.items():
        if wingspan_m < bound:
            return letter
    raise ValueError(f"wingspan {wingspan_m:.1f} m exceeds code F")


def _feet(row: dict, column: str, path: str, record: str) -> float:
    text = (row.get(column) or "").strip()
    if not text:
        raise CatalogError(path, record, column, "missing value")
    value = float(text) * FT
    if not value > 0:
        raise CatalogError(path, record, column, f"must be positive, got {text} ft")
    return value


def nacelle_diameter(rec: dict, rules: dict) -> float:
    """Nacelle diameter in metres: a fraction of the wingspan, within limits."""
    return float(np.clip(rules["nacelle_diameter_per_span"][rec["engine_class"]]
                         * rec["wingspan_m"], *rules["nacelle_diameter_limits_m"]))


def engine_layout(rec: dict, rules: dict) -> tuple[str, list[tuple[float, float, float]]]:
    """Estimate engine positions (the FAA table has none) by the documented rule.

    Parameters
    ----------
    rec : dict
        A catalog record with ``type``, ``engine_class``, ``n_engines``, ``wingspan_m``,
        ``length_m``, ``tail_height_m``, ``wheelbase_m``, ``cockpit_to_main_gear_m``.
    rules : dict
        The ``engines`` section of ``catalog/acd.yaml``.

    Returns
    -------
    mount : str
        ``wing``, ``rear``, ``nose`` or ``fuselage``.
    positions : list of (x, y, z)
        Engine centres in metres in the body frame: x forward of the main gear,
        y to the left of the centreline, z above the ground.
    """
    n = int(rec["n_engines"])
    semi = rec["wingspan_m"] / 2
    tail = rec["tail_height_m"]
    aft = rec["length_m"] - rec["cockpit_to_main_gear_m"]
    heights = rules["height_per_tail_height"]
    ahead = rules["ahead_of_main_gear_per_wheelbase"]

    def wing(fracs: list[float], kind: str) -> list[tuple[float, float, float]]:
        if kind == "turboprop":
            x, z = ahead["turboprop"] * rec["wheelbase_m"], heights["turboprop"] * tail
        else:
            x = ahead["jet_wing"] * rec["wheelbase_m"]
            z = rules["jet_wing_clearance_m"] + nacelle_diameter(rec, rules) / 2
        out = []
        for f in fracs:
            out += [(x, f * semi, z), (x, -f * semi, z)]
        return out

    def rear_pair() -> list[tuple[float, float, float]]:
        x = -rules["rear_aft_fraction"] * aft
        y = rules["rear_lateral_per_length"] * rec["length_m"]
        return [(x, y, heights["rear"] * tail), (x, -y, heights["rear"] * tail)]

    tail_engine = (-0.9 * aft, 0.0, heights["tail"] * tail)
    if rec["engine_class"] == "Turboprop":
        if n == 1:
            return "nose", [(rec["wheelbase_m"] + 1.0, 0.0, heights["nose"] * tail)]
        key = f"turboprop_{n}"
        if key not in rules["lateral_fraction"]:
            raise ValueError(f"no turboprop rule for {n} engines")
        return "wing", wing(rules["lateral_fraction"][key], "turboprop")
    if n == 1:
        return "fuselage", [(-rules["rear_aft_fraction"] * aft, 0.0, heights["rear"] * tail)]
    rear = rec["type"] in rules["rear_mounted"]
    on_wing = not rear and (n == 4 or rec["type"] in rules["wing_mounted"]
                            or rec["wingspan_m"] >= rules["wing_mount_min_span_m"])
    if n == 4:
        return ("wing", wing(rules["lateral_fraction"]["jet_wing_4"], "jet")) if on_wing \
            else ("rear", rear_pair() + [(x - 2.5, y, z) for x, y, z in rear_pair()])
    if n in (2, 3):
        base = wing(rules["lateral_fraction"]["jet_wing_2"], "jet") if on_wing else rear_pair()
        return ("wing" if on_wing else "rear"), base + ([tail_engine] if n == 3 else [])
    raise ValueError(f"no jet rule for {n} engines")


def _cat17_features(rows: list[dict], names: list[str]) -> np.ndarray:
    cols = {
        "log_main_gear_width": [math.log(r["main_gear_width_m"]) for r in rows],
        "log_wheelbase": [math.log(r["wheelbase_m"]) for r in rows],
        "log_wingspan": [math.log(r["wingspan_m"]) for r in rows],
        "log_main_wheels": [math.log2(main_wheel_count(r["main_gear_config"])) for r in rows],
        "n_engines": [float(r["n_engines"]) for r in rows],
        "rear_mounted": [1.0 if r["engine_mount"] in ("rear", "fuselage") else 0.0
                         for r in rows],
        "log_engine_spread": [
            math.log1p(max(abs(float(y)) for y in r["engine_y_m"].split(";"))) for r in rows
        ],
    }
    x = np.array([cols[n] for n in names], dtype=float).T
    return (x - x.mean(axis=0)) / np.where(x.std(axis=0) > 0, x.std(axis=0), 1.0)


def assign_cat17(rows: list[dict], n_categories: int, features: list[str]) -> list[int]:
    """Cluster types into geometric categories numbered 1..n by mean wingspan.

    Ward linkage is deterministic (no seed), so the same table gives the same
    categories every time.
    """
    labels = fcluster(linkage(_cat17_features(rows, features), method="ward"),
                      t=n_categories, criterion="maxclust")
    span = np.array([r["wingspan_m"] for r in rows])
    order = sorted(set(labels), key=lambda c: (span[labels == c].mean(), c))
    renumber = {c: i + 1 for i, c in enumerate(order)}
    return [renumber[c] for c in labels]


def build_aircraft_catalog(config_path: Path) -> list[dict]:
    """Read the FAA table named in ``config_path`` and return the catalog records.

    Parameters
    ----------
    config_path : Path
        ``catalog/acd.yaml``; its ``source`` is resolved relative to the repository
        root (the folder above ``catalog/``).

    Returns
    -------
    list of dict
        One record per kept type with the columns of :data:`AIRCRAFT_COLUMNS`.
    """
    cfg = yaml.safe_load(Path(config_path).read_text())
    root = Path(config_path).resolve().parent.parent
    src = (root / cfg["source"]).resolve()
    excluded = {t for group in cfg["exclude"].values() for t in group}
    out: list[dict] = []
    with open(src, newline="", encoding="utf-8-sig") as fh:
        for lineno, row in enumerate(csv.DictReader(fh), start=2):
            code = row["ICAO_Code"].strip()
            if (row["Physical_Class_Engine"] not in cfg["engine_classes"]
                    or row["Class"] != cfg["aircraft_class"] or code in excluded):
                continue
            row = {**row, **{k: str(v) for k, v in cfg["corrections"].get(code, {}).items()}}
            record = f"line {lineno} ({code})"
            spans = [float(v) for v in (row["Wingspan_ft_without_winglets_sharklets"],
                                        row["Wingspan_ft_with_winglets_sharklets"]) if v.strip()]
            if not spans or not (row["Main_Gear_Config"].strip() and row["Num_Engines"].strip()
                                 and row["MTOW_lb"].strip()):
                log.info("skip %s: incomplete geometry", record)
                continue
            try:
                rec = {k: _feet(row, c, str(src), record) for k, c in _REQUIRED_FT.items()}
            except CatalogError as err:
                log.info("skip %s: %s", record, err.reason)
                continue
            rec.update(
                type=code, manufacturer=row["Manufacturer"].strip(),
                model=row["Model_FAA"].strip(), engine_class=row["Physical_Class_Engine"],
                n_engines=int(row["Num_Engines"]), wingspan_m=max(spans) * FT,
                main_gear_config=row["Main_Gear_Config"].strip(),
                mtow_kg=round(float(row["MTOW_lb"]) * LB),
                ifr_operations=int(float(row["Total_IFR_Operations_2021_2022"] or 0)),
            )
            parse_gear_config(rec["main_gear_config"])
            mount, engines = engine_layout(rec, cfg["engines"])
            eng = cfg["engines"]
            d = nacelle_diameter(rec, eng)
            rec.update(
                engine_mount=mount,
                engine_x_m=";".join(f"{p[0]:.2f}" for p in engines),
                engine_y_m=";".join(f"{p[1]:.2f}" for p in engines),
                engine_z_m=";".join(f"{p[2]:.2f}" for p in engines),
                nacelle_diameter_m=d,
                nacelle_length_m=d * eng["nacelle_length_per_diameter"][rec["engine_class"]],
                arc=arc_letter(rec["wingspan_m"], cfg["arc_upper_span_m"]),
            )
            out.append(rec)
    c17 = cfg["cat17"]
    for rec, cat in zip(out, assign_cat17(out, c17["n_categories"], c17["features"]),
                        strict=True):
        rec["cat17"] = cat
    return sorted(out, key=lambda r: r["type"])


def write_catalog(rows: list[dict], path: Path) -> None:
    """Write catalog records to CSV, lengths rounded to centimetres."""
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=AIRCRAFT_COLUMNS, lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.2f}" if isinstance(r[k], float) else r[k])
                        for k in AIRCRAFT_COLUMNS})
