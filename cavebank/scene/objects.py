"""Objects that cross the field: aircraft and ground vehicles as shapely parts.

Each object is a set of detectable parts (gear bogies, nose gear, engines), each a
rectangle in the body frame: x metres forward of the main gear centre, y metres to the
left of the centreline, with a height above ground (metres) and a relative magnetic
moment. Geometry comes from ``catalog/aircraft.csv`` (FAA ACD, see cavebank.scene.acd),
``catalog/vehicles.csv`` and the rules in ``catalog/geometry.yaml``.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from pathlib import Path

import yaml
from shapely import Polygon, box
from shapely.affinity import translate

from cavebank.errors import CatalogError
from cavebank.scene.acd import AIRCRAFT_COLUMNS, parse_gear_config
from cavebank.settings import CATALOG

VEHICLE_ARC = "-"   # ground vehicles have no Aerodrome Reference Code
VEHICLE_CAT17 = 0   # and sit outside the 17 aircraft categories

_POSITIVE = ["wingspan_m", "length_m", "tail_height_m", "wheelbase_m",
             "cockpit_to_main_gear_m", "main_gear_width_m", "nacelle_diameter_m",
             "nacelle_length_m"]


@dataclass(frozen=True)
class Part:
    """One detectable part of an object.

    Attributes
    ----------
    name : str
        ``main_gear_l``, ``nose_gear``, ``engine_2``, ...
    polygon : shapely.Polygon
        Footprint in the body frame, metres.
    height_m : float
        Height of the part's steel above the ground, metres.
    moment : float
        Magnetic moment relative to one main-gear wheel.
    points : tuple of (x, y)
        Body-frame positions (m) of the part's steel as point dipoles that share its
        moment equally: each wheel's centre on a gear, the centre of an engine (the
        vector field model of :mod:`cavebank.forward.simulate`).
    """

    name: str
    polygon: Polygon
    height_m: float
    moment: float
    points: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class ObjectType:
    """An object type with its labels and its parts.

    Attributes
    ----------
    type : str
        ICAO type designator, or the vehicle class (``TUG``, ``BUS``, ...).
    kind : str
        ``aircraft`` or ``vehicle``.
    arc : str
        ARC letter A..F, ``-`` for vehicles.
    cat17 : int
        Geometric category 1..17, 0 for vehicles.
    ifr_operations : int
        US IFR operations 2021-2022 (traffic prior), 0 for vehicles.
    parts : tuple of Part
    record : dict
        The catalog record it was made from (strings, metres), for other models of
        the same object (the history world).
    """

    type: str
    kind: str
    arc: str
    cat17: int
    ifr_operations: int
    parts: tuple[Part, ...]
    record: dict = dataclass_field(default_factory=dict, repr=False, compare=False)


def _number(row: dict, field: str, path: str, record: str) -> float:
    text = row.get(field)
    if text is None or not str(text).strip():
        raise CatalogError(path, record, field, "missing value")
    try:
        return float(text)
    except ValueError:
        raise CatalogError(path, record, field, f"not a number: {text!r}") from None


def _numbers(row: dict, field: str, path: str, record: str, n: int) -> list[float]:
    text = (row.get(field) or "").strip()
    if not text:
        raise CatalogError(path, record, field, "missing value")
    try:
        values = [float(v) for v in text.split(";")]
    except ValueError:
        raise CatalogError(path, record, field, f"not a ';'-list of numbers: {text!r}") from None
    if len(values) != n:
        raise CatalogError(path, record, field, f"{len(values)} values for {n} engines")
    return values


def _part(name: str, cx: float, cy: float, length: float, width: float, height: float,
          moment: float, path: str, record: str, field: str,
          grid: tuple[int, int, float, float] = (1, 1, 0.0, 0.0)) -> Part:
    """A rectangle part; ``grid`` = (axles, wheels per axle, axle spacing, wheel spacing
    in m) places its point dipoles on a bogie's wheel centres (1 x 1: the centre)."""
    poly = box(cx - length / 2, cy - width / 2, cx + length / 2, cy + width / 2)
    if poly.is_empty or not poly.is_valid or poly.area <= 0:
        raise CatalogError(path, record, field, f"part {name} has an empty or invalid polygon")
    nx, ny, px, py = grid
    points = tuple((cx + (i - (nx - 1) / 2) * px, cy + (j - (ny - 1) / 2) * py)
                   for i in range(nx) for j in range(ny))
    return Part(name, poly, height, moment, points)


def build_parts(row: dict, kind: str, geometry: dict, path: str, record: str) -> tuple[Part, ...]:
    """Make the shapely parts of one catalog record.

    Parameters
    ----------
    row : dict
        A record of ``aircraft.csv`` or ``vehicles.csv`` (strings or numbers).
    kind : str
        ``aircraft`` or ``vehicle`` (a vehicle's front axle spans its track).
    geometry : dict
        ``catalog/geometry.yaml``.
    path, record : str
        Where the record comes from, for errors.

    Returns
    -------
    tuple of Part

    Raises
    ------
    CatalogError
        Naming the field that is missing, not a number, not positive, or that makes
        an empty or invalid polygon.
    """
    v = {f: _number(row, f, path, record) for f in _POSITIVE}
    for f in _POSITIVE:
        if not v[f] > 0:
            raise CatalogError(path, record, f, f"must be positive, got {v[f]}")
    n_eng = int(_number(row, "n_engines", path, record))
    if n_eng < 1:
        raise CatalogError(path, record, "n_engines", f"must be at least 1, got {n_eng}")
    try:
        groups = parse_gear_config(str(row.get("main_gear_config", "")))
    except ValueError as err:
        raise CatalogError(path, record, "main_gear_config", str(err)) from None
    t, mag = geometry["tyre"], geometry["magnetics"]
    code = str(row.get("type", "")).strip()
    shape = {**TYPE_GEOMETRY_RULES, **geometry.get("type_geometry", {}).get(code, {})}
    gear_w = v["main_gear_width_m"]
    tw = shape["tyre_factor"] * (t["width_intercept_m"] + t["width_per_gear_width"] * gear_w)
    z_gear = shape.get("gear_height_m", mag["gear_height_m"])
    # the wing gear's legs come in pairs (left and right); a body gear group is counted
    n_main_wheels = 2 * groups[0].count * groups[0].n_axles * groups[0].wheels_per_axle \
        + sum(g.count * g.n_axles * g.wheels_per_axle for g in groups[1:])
    mtow = _number(row, "mtow_kg", path, record)
    if not mtow > 0:
        raise CatalogError(path, record, "mtow_kg", f"must be positive, got {mtow}")
    factor = float(mag.get("type_factor", {}).get(code, 1.0))
    # one main wheel
    wheel = factor * shape["moment_factor"] * wheel_moment(mtow, n_main_wheels, mag)
    nose_wheel = wheel * mag["nose_moment_per_wheel"]

    def bogie_size(n_axles: int, per_axle: int, tyre_w: float) -> tuple[float, float]:
        width = (per_axle - 1) * t["dual_spacing_per_width"] * tyre_w + tyre_w
        length = (n_axles - 1) * t["axle_spacing_per_width"] * tyre_w + \
            t["diameter_per_width"] * tyre_w
        return length, width

    def wheel_grid(n_axles: int, per_axle: int, tyre_w: float) -> tuple[int, int, float, float]:
        return (n_axles, per_axle, t["axle_spacing_per_width"] * tyre_w,
                t["dual_spacing_per_width"] * tyre_w)

    parts: list[Part] = []
    wing = groups[0]
    bl, bw = bogie_size(wing.n_axles, wing.wheels_per_axle, tw)
    if bw >= gear_w:
        raise CatalogError(path, record, "main_gear_width_m",
                           f"{gear_w} m is narrower than two bogies of {bw:.2f} m")
    wheels = wing.n_axles * wing.wheels_per_axle
    for leg in range(wing.count):
        x = (leg - (wing.count - 1) / 2) * (bl + tw)
        for side, sign in (("l", 1), ("r", -1)):
            parts.append(_part(f"main_gear_{side}{leg}", x, sign * (gear_w - bw) / 2, bl, bw,
                               z_gear, wheels * wheel, path, record,
                               "main_gear_width_m",
                               wheel_grid(wing.n_axles, wing.wheels_per_axle, tw)))
    body = geometry["body_gear"]
    for gi, g in enumerate(groups[1:]):
        gl, gwid = bogie_size(g.n_axles, g.wheels_per_axle, tw)
        ys = [0.0] if g.count == 1 else [body["lateral_per_gear_width"] * gear_w * s
                                         for s in (1, -1)]
        for j, y in enumerate(ys):
            parts.append(_part(f"body_gear_{gi}{j}", -body["aft_per_bogie_length"] * bl, y, gl,
                               gwid, z_gear, g.n_axles * g.wheels_per_axle * wheel,
                               path, record, "main_gear_config",
                               wheel_grid(g.n_axles, g.wheels_per_axle, tw)))
    nose = geometry["nose_gear"]
    if kind == "vehicle":   # a front axle as wide as the rear track
        for side, sign in (("l", 1), ("r", -1)):
            parts.append(_part(f"front_axle_{side}", v["wheelbase_m"], sign * (gear_w - bw) / 2,
                               bl, bw, z_gear, wing.wheels_per_axle * nose_wheel, path,
                               record, "wheelbase_m",
                               wheel_grid(1, wing.wheels_per_axle, tw)))
    else:
        ntw = nose["tyre_width_fraction"] * tw
        n_main = 2 * wing.count * wheels
        per_axle = 2 if n_main > nose["dual_when_main_wheels_over"] else 1
        nl, nw = bogie_size(1, per_axle, ntw)
        parts.append(_part("nose_gear", v["wheelbase_m"], 0.0, nl, nw, z_gear,
                           per_axle * nose_wheel, path, record,
                           "wheelbase_m", wheel_grid(1, per_axle, ntw)))
    engine_factor = float(mag.get("type_engine_factor", {}).get(code, factor)) \
        * shape["moment_factor"]
    return (*parts, *_engine_parts(row, v, n_eng, mag, engine_factor, shape, path, record))


# A type's own geometry where a calibration fitted one (the geometry's ``type_geometry``
# section, by type; cavebank.calibrate.shape): its wheels' height above the ground (m; the
# magnetics' gear_height_m where absent), a factor on the rule's tyre width (so on its
# bogies' width, wheel spacings and length), a fore-aft shift of its engines (m) and
# factors on their height and their lateral offset from the centreline, and a factor on
# every one of its parts' moments over the calibrated type factor (the ranking's, where the
# factor its passes ask for takes the type from its own events). Their rules: the tyre rule
# as it is, the engines at the catalog's positions (catalog/acd.yaml's placement rule, whose
# semi-span fractions differ by 10 % between the A320 and the B777), the moments as the
# laws and the type factor give them.
TYPE_GEOMETRY_RULES = {"tyre_factor": 1.0, "engine_shift_m": 0.0, "engine_height_factor": 1.0,
                       "engine_lateral_factor": 1.0, "moment_factor": 1.0}
TYPE_GEOMETRY_KEYS = ("gear_height_m", *TYPE_GEOMETRY_RULES)


def check_type_geometry(section: dict, path: str) -> None:
    """Validate a geometry's ``type_geometry`` section: per type, a mapping of
    :data:`TYPE_GEOMETRY_KEYS` to numbers, the height and the factors positive.

    Raises
    ------
    CatalogError
        Naming the type and the key that is unknown, not a number or not positive.
    """
    if not isinstance(section, dict):
        raise CatalogError(path, "type_geometry", "type_geometry", "not a mapping of types")
    for code, shape in section.items():
        if not isinstance(shape, dict):
            raise CatalogError(path, f"type_geometry.{code}", "type_geometry",
                               "not a mapping of keys to numbers")
        for key, value in shape.items():
            if key not in TYPE_GEOMETRY_KEYS:
                raise CatalogError(path, f"type_geometry.{code}", key,
                                   f"unknown key (known: {', '.join(TYPE_GEOMETRY_KEYS)})")
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise CatalogError(path, f"type_geometry.{code}", key,
                                   f"not a number: {value!r}")
            if key != "engine_shift_m" and not value > 0:
                raise CatalogError(path, f"type_geometry.{code}", key,
                                   f"must be positive, got {value}")


def wheel_moment(mtow_kg: float, n_main_wheels: int, magnetics: dict) -> float:
    """The moment of one main-gear wheel (axle, brake and wheel steel), relative units:
    ``moment_per_wheel`` x (L / ``wheel_load_ref_kg``)^``wheel_load_exponent``, with L
    the load one main wheel carries at the maximum take-off mass, ``wheel_load_share``
    of it on the main gear. An induced moment is the steel's volume times its
    magnetisation (m = chi V H), and wheels, brakes and axles are sized to the load they
    carry; the exponent is left to the calibration (:mod:`cavebank.calibrate`), 0 in the
    prior (every wheel alike)."""
    load = magnetics["wheel_load_share"] * mtow_kg / max(n_main_wheels, 1)
    return float(magnetics["moment_per_wheel"]
                 * (load / magnetics["wheel_load_ref_kg"]) ** magnetics["wheel_load_exponent"])


def _engine_parts(row: dict, v: dict[str, float], n_eng: int, mag: dict, factor: float,
                  shape: dict, path: str, record: str) -> list[Part]:
    """The nacelles of one record: at their catalog positions moved ``engine_shift_m``
    forward (m), with their height and lateral offset times ``engine_height_factor`` and
    ``engine_lateral_factor`` (the type's ``shape``, :data:`TYPE_GEOMETRY_RULES`), and
    the moment of their engine class scaled by (nacelle diameter / 2 m)^
    ``engine_diameter_exponent`` and the type's factor.

    Raises
    ------
    CatalogError
        Where an engine lies below the ground, or its height factor puts its nacelle
        (half its diameter below its centre) into the ground."""
    ex = _numbers(row, "engine_x_m", path, record, n_eng)
    ey = _numbers(row, "engine_y_m", path, record, n_eng)
    ez = _numbers(row, "engine_z_m", path, record, n_eng)
    eclass = str(row.get("engine_class", "")).strip()
    if eclass not in mag["engine_moment_2m"]:
        raise CatalogError(path, record, "engine_class", f"unknown engine class {eclass!r}")
    engine_moment = factor * mag["engine_moment_2m"][eclass] \
        * (v["nacelle_diameter_m"] / 2.0) ** mag["engine_diameter_exponent"]
    parts = []
    for i, (x, y, z) in enumerate(zip(ex, ey, ez, strict=True)):
        if z < 0:
            raise CatalogError(path, record, "engine_z_m", f"engine {i} below ground: {z} m")
        z_placed = z * shape["engine_height_factor"]
        if shape["engine_height_factor"] != 1.0 and z_placed < v["nacelle_diameter_m"] / 2:
            raise CatalogError(path, record, "engine_height_factor",
                               f"engine {i}'s nacelle in the ground: centre {z_placed:.2f} m, "
                               f"diameter {v['nacelle_diameter_m']} m")
        parts.append(_part(f"engine_{i}", x + shape["engine_shift_m"],
                           y * shape["engine_lateral_factor"], v["nacelle_length_m"],
                           v["nacelle_diameter_m"], z_placed, engine_moment, path, record,
                           "nacelle_diameter_m"))
    return parts


def _read_rows(path: Path, required: list[str]) -> list[tuple[str, dict]]:
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        header = reader.fieldnames or []
        for f in required:
            if f not in header:
                raise CatalogError(str(path), "header", f, "column missing")
        return [(f"line {i} ({(r.get('type') or '').strip() or '?'})", r)
                for i, r in enumerate(reader, start=2)]


def load_objects(aircraft_csv: Path = CATALOG / "aircraft.csv",
                 vehicles_csv: Path = CATALOG / "vehicles.csv",
                 geometry_yaml: Path = CATALOG / "geometry.yaml",
                 magnetics: dict | None = None,
                 type_geometry: dict | None = None) -> dict[str, ObjectType]:
    """Load every object type of the catalog, validated.

    Parameters
    ----------
    magnetics : values that replace those of the geometry's ``magnetics`` section (a
        calibration's, or the unit moments the calibration fits with)
    type_geometry : a ``type_geometry`` section that replaces the geometry's (per type,
        :data:`TYPE_GEOMETRY_KEYS`)

    Returns
    -------
    dict
        Object types by type code, aircraft first then vehicles.

    Raises
    ------
    CatalogError
        On a missing column, a bad value, a duplicate type, or a bad polygon.
    """
    geometry = yaml.safe_load(Path(geometry_yaml).read_text())
    if magnetics:
        geometry["magnetics"] = {**geometry["magnetics"], **magnetics}
    if type_geometry is not None:
        geometry["type_geometry"] = type_geometry
    check_type_geometry(geometry.get("type_geometry", {}), str(geometry_yaml))
    out: dict[str, ObjectType] = {}
    vehicle_cols = [c for c in AIRCRAFT_COLUMNS
                    if c not in ("manufacturer", "ifr_operations", "arc", "cat17")]
    for path, kind, cols in ((aircraft_csv, "aircraft", AIRCRAFT_COLUMNS),
                             (vehicles_csv, "vehicle", vehicle_cols)):
        for record, row in _read_rows(Path(path), cols):
            code = (row.get("type") or "").strip()
            if not code:
                raise CatalogError(str(path), record, "type", "missing value")
            if code in out:
                raise CatalogError(str(path), record, "type", f"duplicate type {code}")
            parts = build_parts(row, kind, geometry, str(path), record)
            if kind == "aircraft":
                arc = row["arc"].strip()
                if arc not in "ABCDEF" or len(arc) != 1:
                    raise CatalogError(str(path), record, "arc", f"not a letter A..F: {arc!r}")
                cat = int(_number(row, "cat17", str(path), record))
                if not 1 <= cat <= 17:
                    raise CatalogError(str(path), record, "cat17", f"not in 1..17: {cat}")
                ops = int(_number(row, "ifr_operations", str(path), record))
                out[code] = ObjectType(code, kind, arc, cat, ops, parts, dict(row))
            else:
                out[code] = ObjectType(code, kind, VEHICLE_ARC, VEHICLE_CAT17, 0, parts,
                                       dict(row))
    return out


def towed(aircraft: ObjectType, vehicle: ObjectType, tow_bar_m: float) -> ObjectType:
    """An aircraft towed nose first: its parts and the towing vehicle's, the vehicle's
    rear axle ``tow_bar_m`` metres ahead of the nose gear (both on the centreline, facing
    the same way). The object keeps the aircraft's type and labels (what a towed
    aircraft's event is labelled with); the vehicle's parts are named ``tow_<part>``.

    Raises
    ------
    ValueError
        If ``aircraft`` is not an aircraft or ``vehicle`` not a vehicle, or the tow bar
        is not positive.
    """
    if aircraft.kind != "aircraft" or vehicle.kind != "vehicle":
        raise ValueError(f"{vehicle.type} ({vehicle.kind}) cannot tow {aircraft.type} "
                         f"({aircraft.kind}): a vehicle tows an aircraft")
    if not tow_bar_m > 0:
        raise ValueError(f"the tow bar must be positive, got {tow_bar_m} m")
    dx = float(aircraft.record["wheelbase_m"]) + tow_bar_m
    tow = tuple(Part(f"tow_{p.name}", translate(p.polygon, dx, 0.0), p.height_m, p.moment,
                     tuple((x + dx, y) for x, y in p.points)) for p in vehicle.parts)
    return ObjectType(aircraft.type, aircraft.kind, aircraft.arc, aircraft.cat17,
                      aircraft.ifr_operations, aircraft.parts + tow, aircraft.record)
