"""The world's own geometry of each object type: where its wheels and engines are, and
how strongly each is magnetised.

The forward model (:mod:`cavebank.scene.objects` with ``catalog/geometry.yaml``) derives
every tyre, bogie and height from a few rules; no real aircraft follows them. This
module knows none of those rules and shares none of their constants. With ``model:
drawn`` each type's geometry is drawn once per (world seed, type) around its catalog
record, from the ranges real aircraft show:

- **Tyres from the gear load.** The static load per main wheel is the maximum take-off
  mass times a main-gear share, over the main wheel count. Transport aircraft carry
  88-95 % of their weight on the main gear at the aft centre-of-gravity limit (the
  manufacturers' airport planning documents, section 7, "percent of weight on main
  gear"). Outer diameter and section width follow power laws of that load, fitted on
  the tyre table ``catalog/world/tyres.csv``. Each type's tyre is drawn about the laws
  with the table's own residual spread.
- **Axle height** is the static loaded radius: half the outer diameter less the rated
  deflection, 30-35 % of the section height. The Tire and Rim Association rates aircraft
  tyres at about a third of section height; the rim diameter is the table's share of
  the outer diameter.
- **Spacings.** Dual wheels are 0.75-1.1 tyre diameters apart, centre to centre, and
  tandem axles 1.05-1.45. These are the ranges of the gear footprints in the airport
  planning documents: A320 0.93 m at 1.17 m tyres, B737-800 0.86 m at 1.13 m, B777
  1.40 m and 1.45 m at 1.32 m, B767 1.14 m and 1.42 m at 1.17 m, A330 1.98 m axles at
  1.40 m.
- **Body gears** sit 12-25 % of the gear width off the centreline (B747-400, A380), and
  0.6-1.4 bogie lengths behind the wing gear.
- **Nose gear.** It carries 6-12 % of the weight (the same documents). It has twin
  wheels above the CS-23 commuter mass limit, 8,618 kg (EASA CS-23 Amendment 4, 1.1):
  transport-category types have twin nose wheels and light ones a single wheel.
- **The FAA table rounds** wheelbase and gear width to 0.1 ft; the true value lies
  anywhere in that interval.
- **Engines** are off the catalog's placement rule (``catalog/acd.yaml``). A type's
  engines shift fore or aft together (sd ``engine_shift_sd_m``) and their lateral
  position and height scale (log-normal). Nacelle ground clearance is kept at least
  0.3 m: the B737-800's CFM56 has about 0.46 m (Boeing D6-58325-6, section 2).
- **Moments scale with steel.** A main wheel's induced moment is that of its brake,
  axle and wheel steel: ``wheel_moment_Am2`` for a tyre of ``reference_tyre_diameter_m``,
  scaled by (D / D_ref)^3. A type's brakes (steel or carbon) and axles set one
  log-normal factor for all its wheels. A nose wheel has no brake (a share of a braked
  wheel's moment). An engine's moment is ``engine_moment_Am2_2m`` scaled by its
  nacelle diameter cubed, times a factor of its type. These magnitudes are knobs; no
  cited figure exists.

``held`` (in the ``drawn`` section) names groups of these draws (:data:`DRAW_GROUPS`)
that every type takes at their centre: the types then follow the world's laws there,
and only the other groups differ from type to type. `cavebank fidelity --world` on such a
world measures how much of a forward model's distance to the world's own physics is each
type's own draw, which no law of the catalog record can give.

With ``model: rules`` the world uses rules of the old kind instead, with constants from
its own ``rules`` section. A sweep sets them equal to the forward model's to measure
what the geometry error costs.

Units: metres, kilograms, A m^2. Frame: x forward of the main gear, y left, z up.
"""

from __future__ import annotations

import csv
import functools
import math
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import get_args

import numpy as np

from cavebank.scene.acd import parse_gear_config
from cavebank.scene.objects import ObjectType
from cavebank.settings import CATALOG, DrawGroup

TYRES = CATALOG / "world" / "tyres.csv"
INCH = 0.0254  # metres per inch
CS23_COMMUTER_MAX_KG = 8618.0  # EASA CS-23 (Amendment 4) commuter category maximum mass


@dataclass(frozen=True)
class TypeGeometry:
    """The true wheels and engines of one object type in one world.

    Attributes
    ----------
    wheels : (W, 3) m, centre of each wheel (its brake and axle steel)
    wheel_moment : (W,) A m^2, induced moment of each wheel
    engines : (E, 3) m, centre of each engine
    engine_moment : (E,) A m^2
    wheelbase_m : float
        The nose gear's (or front axle's) distance ahead of the main gear.
    """

    wheels: np.ndarray
    wheel_moment: np.ndarray
    engines: np.ndarray
    engine_moment: np.ndarray
    wheelbase_m: float


@dataclass(frozen=True)
class TyreLaw:
    """Outer diameter and section width as power laws of the static load per wheel,
    ``D = exp(a) L^b`` (L in kg, D in m), with the log residual spread of the fit.

    Attributes
    ----------
    diameter, width : (a, b)
    diameter_sd, width_sd : float, log residual sd
    rim_share : float, mean rim diameter over outer diameter
    """

    diameter: tuple[float, float]
    width: tuple[float, float]
    diameter_sd: float
    width_sd: float
    rim_share: float

    def size(self, load_kg: float, z_diameter: float = 0.0, z_width: float = 0.0
             ) -> tuple[float, float]:
        """Outer diameter and section width (m) for ``load_kg`` per wheel, ``z_*``
        standard deviations off the law."""
        ll = math.log(max(load_kg, 1.0))
        d = math.exp(self.diameter[0] + self.diameter[1] * ll + z_diameter * self.diameter_sd)
        w = math.exp(self.width[0] + self.width[1] * ll + z_width * self.width_sd)
        return d, w


def main_gear_wheels(config: str) -> int:
    """Main wheels of a FAA gear code (both sides, body gears included)."""
    groups = parse_gear_config(config)
    return sum(2 * g.count * g.n_axles * g.wheels_per_axle if i == 0 else
               (1 if g.count == 1 else 2) * g.n_axles * g.wheels_per_axle
               for i, g in enumerate(groups))


@functools.lru_cache(maxsize=16)
def fit_tyre_law(main_share: float, tyres: Path = TYRES,
                 aircraft: Path = CATALOG / "aircraft.csv") -> TyreLaw:
    """Fit :class:`TyreLaw` on the tyre table against the catalog's loads (once per
    process for each share and pair of files).

    Parameters
    ----------
    main_share : float
        Share of the mass on the main gear used for the loads of the table's types.
    tyres, aircraft : Path
        The tyre table, and the catalog with each tabled type's ``mtow_kg`` and gear.
    """
    with open(aircraft, newline="") as fh:
        records = {r["type"]: r for r in csv.DictReader(fh)}
    loads, dias, widths, rims = [], [], [], []
    with open(tyres, newline="") as fh:
        for row in csv.DictReader(fh):
            rec = records[row["type"]]
            loads.append(main_share * float(rec["mtow_kg"]) / main_gear_wheels(
                rec["main_gear_config"]))
            dias.append(float(row["outer_diameter_in"]) * INCH)
            widths.append(float(row["section_width_in"]) * INCH)
            rims.append(float(row["rim_diameter_in"]) / float(row["outer_diameter_in"]))
    ll = np.log(loads)

    def fit(y: list[float]) -> tuple[tuple[float, float], float]:
        b, a = np.polyfit(ll, np.log(y), 1)
        resid = np.log(y) - (a + b * ll)
        return (float(a), float(b)), float(np.sqrt(np.sum(resid ** 2) / (len(y) - 2)))

    (d_ab, d_sd), (w_ab, w_sd) = fit(dias), fit(widths)
    return TyreLaw(d_ab, w_ab, d_sd, w_sd, float(np.mean(rims)))


def type_geometry(obj: ObjectType, geometry: dict, magnetics: dict, seed: int
                  ) -> TypeGeometry:
    """The world's geometry of one type (the same for every movement of it in a world).

    Parameters
    ----------
    obj : ObjectType
        Its catalog record is read; its forward-model parts are not.
    geometry : dict
        The world's ``geometry`` section (``model`` ``drawn`` or ``rules``).
    magnetics : dict
        The world's ``magnetics`` section (moments).
    seed : int
        The world seed: the draw is keyed by (seed, type).
    """
    if geometry["model"] == "rules":
        return _rule_geometry(obj, geometry["rules"], magnetics)
    c = geometry["drawn"]
    law = fit_tyre_law(float(np.mean(c["main_gear_load_share"])))
    rng = np.random.default_rng([seed, 11, zlib.crc32(obj.type.encode())])
    return _drawn_geometry(obj, c, magnetics, law, rng)


def _rule_geometry(obj: ObjectType, rules: dict, mag: dict) -> TypeGeometry:
    """Tyres, spacings and heights from fixed rules of the gear width."""
    rec = obj.record
    w = float(rec["main_gear_width_m"])
    tw = rules["tyre_width_m"]["intercept"] + rules["tyre_width_m"]["per_gear_width"] * w
    ds, axs = rules["dual_spacing_per_tyre_width"] * tw, rules["axle_spacing_per_tyre_width"] * tw
    groups = parse_gear_config(rec["main_gear_config"])
    wing = groups[0]
    bl = (wing.n_axles - 1) * axs + rules["bogie_length_per_tyre_width"] * tw
    wheels = _gear_wheels(groups, w, tw, ds, axs, bl, bl + tw,
                          rules["body_gear_lateral_per_gear_width"] * w, bl,
                          rules["wheel_height_m"])
    moment = [mag["wheel_moment_Am2"]] * len(wheels)
    x_nose = float(rec["wheelbase_m"])
    if obj.kind == "vehicle":
        front = [(x_nose, s * (w / 2 - tw / 2), rules["wheel_height_m"]) for s in (1, -1)]
        nose_moment = mag["wheel_moment_Am2"]
    else:
        n_nose = 2 if 2 * wing.count * wing.n_axles * wing.wheels_per_axle > 2 else 1
        front = [(x_nose, (j - (n_nose - 1) / 2) * ds * rules["nose_tyre_width_fraction"],
                  rules["wheel_height_m"]) for j in range(n_nose)]
        nose_moment = mag["wheel_moment_Am2"] * rules["nose_wheel_share"]
    engines = _catalog_engines(rec)
    nd = float(rec["nacelle_diameter_m"])
    return TypeGeometry(np.array(wheels + front), np.array(moment + [nose_moment] * len(front)),
                        engines, np.full(len(engines), mag["engine_moment_Am2_2m"] * (nd / 2) ** 3),
                        x_nose)


#: the groups of a type's draws that a world may hold (``held``; what each holds:
#: :data:`cavebank.settings.DrawGroup`)
DRAW_GROUPS: tuple[str, ...] = get_args(DrawGroup)


class _Draws:
    """A type's draws, each in a group of :data:`DRAW_GROUPS`: a draw of a ``held``
    group returns its centre (the range's middle, the normal's mean), and every draw
    still takes its number from ``rng``, so that the others are those of a world that
    holds none."""

    def __init__(self, rng: np.random.Generator, held: frozenset[str]) -> None:
        self.rng, self.held = rng, held

    def uniform(self, group: str, low: float, high: float) -> float:
        value = self.rng.uniform(low, high)
        return (low + high) / 2 if group in self.held else float(value)

    def normal(self, group: str, sd: float = 1.0) -> float:
        value = self.rng.normal(0.0, sd)
        return 0.0 if group in self.held else float(value)


def _drawn_geometry(obj: ObjectType, c: dict, mag: dict, law: TyreLaw,
                    rng: np.random.Generator) -> TypeGeometry:
    """Tyres from the gear load, spacings, heights and engines drawn about the record."""
    rec = obj.record
    rounding = c["table_rounding_ft"] * 0.3048
    r = _Draws(rng, frozenset(c["held"]))
    w = float(rec["main_gear_width_m"]) + r.uniform("gear", -rounding / 2, rounding / 2)
    x_nose = float(rec["wheelbase_m"]) + r.uniform("gear", -rounding / 2, rounding / 2)
    mass = float(rec["mtow_kg"])
    groups = parse_gear_config(rec["main_gear_config"])
    main_share = r.uniform("gear", *c["main_gear_load_share"])
    d, tw = law.size(main_share * mass / main_gear_wheels(rec["main_gear_config"]),
                     r.normal("tyre"), r.normal("tyre"))
    deflection = r.uniform("gear", *c["deflection_of_section_height"])
    z = d / 2 - deflection * (d - law.rim_share * d) / 2
    ds = r.uniform("gear", *c["dual_spacing_per_diameter"]) * d
    axs = r.uniform("gear", *c["axle_spacing_per_diameter"]) * d
    wing = groups[0]
    bl = (wing.n_axles - 1) * axs + d
    leg_pitch = bl + r.uniform("gear", *c["leg_gap_m"])
    body_y = r.uniform("gear", *c["body_gear_lateral_per_gear_width"]) * w
    body_aft = r.uniform("gear", *c["body_gear_aft_per_bogie_length"]) * bl
    wheels = _gear_wheels(groups, w, tw, ds, axs, bl, leg_pitch, body_y, body_aft, z)
    type_factor = math.exp(r.normal("moment", c["type_moment_sd"]))
    ref = mag["reference_tyre_diameter_m"]
    moment = [mag["wheel_moment_Am2"] * type_factor * (d / ref) ** 3] * len(wheels)
    if obj.kind == "vehicle":   # a steered front axle as wide as the rear track, braked
        front = [(x_nose, s * (w / 2 - tw / 2), z) for s in (1, -1)]
        nose_moment = moment[0]
    else:
        twin = mass > CS23_COMMUTER_MAX_KG
        n_nose = 2 if twin else 1
        nose_share = r.uniform("gear", *c["nose_load_share"])
        dn, _ = law.size(nose_share * mass / n_nose, r.normal("gear"), 0.0)
        zn = dn / 2 - deflection * (dn - law.rim_share * dn) / 2
        sn = r.uniform("gear", *c["dual_spacing_per_diameter"]) * dn
        front = [(x_nose, (j - (n_nose - 1) / 2) * sn, zn) for j in range(n_nose)]
        nose_moment = (mag["wheel_moment_Am2"] * type_factor * (dn / ref) ** 3
                       * r.uniform("gear", *c["unbraked_wheel_share"]))
    engines = _catalog_engines(rec)
    nd = float(rec["nacelle_diameter_m"])
    engines[:, 0] += r.normal("engines", c["engine_shift_sd_m"])
    engines[:, 1] *= math.exp(r.normal("engines", c["engine_lateral_sd"]))
    engines[:, 2] = np.maximum(engines[:, 2] * math.exp(r.normal("engines",
                                                                 c["engine_height_sd"])),
                               nd / 2 + c["min_nacelle_clearance_m"])
    engine_moment = (mag["engine_moment_Am2_2m"] * (nd / 2) ** 3
                     * math.exp(r.normal("moment", c["type_moment_sd"])))
    return TypeGeometry(np.array(wheels + front), np.array(moment + [nose_moment] * len(front)),
                        engines, np.full(len(engines), engine_moment), x_nose)


def _catalog_engines(rec: dict) -> np.ndarray:
    return np.array([tuple(map(float, xyz)) for xyz in zip(
        *(rec[k].split(";") for k in ("engine_x_m", "engine_y_m", "engine_z_m")), strict=True)])


def _gear_wheels(groups: list, w: float, tw: float, ds: float, axs: float, bl: float,
                 leg_pitch: float, body_y: float, body_aft: float, z: float
                 ) -> list[tuple[float, float, float]]:
    """Every main and body gear wheel at height ``z``: the wing legs with the outer edge
    of their outer tyre at +-w/2, ``leg_pitch`` apart along x; the body gears
    ``body_aft`` behind, on the centreline (one) or with their inner edge at
    +-``body_y`` (two)."""
    out: list[tuple[float, float, float]] = []

    def bogie(x0: float, y_outer: float, side: int, g) -> None:
        for a in range(g.n_axles):
            for j in range(g.wheels_per_axle):
                out.append((x0 + (a - (g.n_axles - 1) / 2) * axs,
                            side * (y_outer - tw / 2 - j * ds), z))

    wing = groups[0]
    for leg in range(wing.count):
        for side in (1, -1):
            bogie((leg - (wing.count - 1) / 2) * leg_pitch, w / 2, side, wing)
    for g in groups[1:]:
        width = (g.wheels_per_axle - 1) * ds + tw
        sides = [(width / 2, 1)] if g.count == 1 else [(body_y + width / 2, 1),
                                                        (body_y + width / 2, -1)]
        for y_outer, side in sides:
            bogie(-body_aft, y_outer, side, g)
    return out
