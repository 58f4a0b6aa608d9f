"""A calibration, fitted: the moment laws and the gear height (:mod:`.fit`), each type's
own shape (:mod:`.shape`) and its moment factors, with how well each explains the
recorded cells.

The order: the laws with the gear height profiled, the types' factors under them, the
laws again with the factors held and the factors again (one backfitting step); then,
with those laws, each type's shape searched on its passes, and the types' factors fitted
once more in their own shapes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from scipy.optimize import minimize_scalar
from tqdm import tqdm

from cavebank.calibrate.fit import (
    N_LAW,
    Laws,
    censored,
    degrees_of,
    fit_laws,
    load_ratios,
    pass_scales,
    predicted,
    prior_theta,
    reach_objects,
    select,
    signals,
    type_factors,
    unit_magnetics,
    unit_objects,
)
from cavebank.calibrate.passes import Pass
from cavebank.calibrate.shape import SHAPE_COLUMNS, fit_shapes, type_geometry
from cavebank.forward.simulate import SensorModel
from cavebank.scene.field import Layout
from cavebank.scene.objects import load_objects
from cavebank.settings import TypeGeometrySearch


@dataclass(frozen=True)
class Fit:
    """A calibration's result: the laws, the per-type factors and shapes, and how well
    each explains the cells (``rms``: root mean square censored log-residual at the
    prior, the laws, the laws with the type factors, and with the types' shapes too;
    ``profile``: the gear heights tried and their costs; ``bounds``: the profile's
    interval, m; ``parts``: ``one`` factor per type, or one on its wheels and one on its
    engines, ``per_part``; ``shapes``: each type's search (:func:`.shape.fit_shapes`),
    empty where none was made; ``type_geometry``: the accepted shapes)."""

    laws: Laws
    factors: pd.DataFrame
    rms: dict[str, float]
    profile: list[tuple[float, float]]
    n_cells: int
    bounds: tuple[float, float]
    parts: str = "one"
    shapes: pd.DataFrame = dataclasses.field(
        default_factory=lambda: pd.DataFrame(columns=list(SHAPE_COLUMNS)))
    type_geometry: dict = dataclasses.field(default_factory=dict)

    @property
    def at_bound(self) -> bool:
        """Whether the gear height ended within 2 cm of the profile's interval: the data
        wanted a height beyond it, and the laws compensate."""
        return min(abs(self.laws.gear_height_m - b) for b in self.bounds) < 0.02


def calibrate_passes(passes: list[Pass], geometry_yaml, layout: Layout, model: SensorModel,
                     prior: dict, earth_field: tuple[float, float], scale_nT: float,
                     row_step: int, max_cells: int, gear_height_bounds: tuple[float, float],
                     seed: int, parts: str = "one",
                     shapes: TypeGeometrySearch | None = None) -> Fit:
    """Fit the laws (the gear height profiled within ``gear_height_bounds``, m), the
    per-type factors and, with ``shapes`` of method ``passes``, the types' own shapes on
    the passes (the ranking's, :mod:`.choice`, come after the fit), in the
    vector model: from the sensor model's Earth field, or ``earth_field`` (inclination,
    declination, degrees) where it has none. ``parts``: one factor per type on every
    moment (``one``), or one on its wheels and one on its engines (``per_part``).

    Raises
    ------
    ValueError
        If there are no passes, or the sensor model has no reporting model (nT).
    """
    if not passes:
        raise ValueError("no passes to calibrate on")
    if model.reporting is None:
        raise ValueError("calibration needs a sensor model with a reporting section (nT)")
    a, deadband = model.reporting.nT_per_unit, model.reporting.deadband_nT
    field = model.earth_field or tuple(earth_field)
    model = dataclasses.replace(model, earth_field=field)
    prior_objects = load_objects(geometry_yaml=geometry_yaml)
    selection = select(passes, prior_objects, layout, model, a, scale_nT, deadband, row_step)
    profile: dict[float, tuple[float, np.ndarray]] = {}    # the cells are not kept
    bar = tqdm(desc="gear-height profile", unit="fit")

    def cost(h: float) -> float:
        s = signals(passes, selection, geometry_yaml, layout, model, a, h, deadband)
        # started from the fit at the nearest gear height tried (a continuation: the
        # laws move little between neighbouring heights, and the least squares takes
        # half the iterations); the first from the prior
        near = min(profile, key=lambda k: (abs(k - h), k)) if profile else None
        theta, c = fit_laws(s, prior, field, scale_nT, max_cells, seed,
                            start=None if near is None else profile[near][1])
        profile[h] = (c, theta)
        bar.set_postfix(h_m=f"{h:.3f}", cost=f"{c:.1f}")
        bar.update()
        return c

    lo, hi = gear_height_bounds
    best = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 0.02})
    bar.close()
    h = float(best.x) if float(best.x) in profile else min(profile, key=lambda k: profile[k][0])
    c, theta = profile[h]
    s = signals(passes, selection, geometry_yaml, layout, model, a, h, deadband)
    types = [p.type for p in passes]
    factors = type_factors(types, pass_scales(theta, s, prior, scale_nT, parts=parts))
    # backfitting: the laws again with each pass's type factor held, then the factors
    # again under those laws, so that types far off the law do not bend it
    theta, _ = fit_laws(s, prior, field, scale_nT, max_cells, seed,
                        _per_pass(factors, types), theta)
    factors = type_factors(types, pass_scales(theta, s, prior, scale_nT, parts=parts))
    laws = Laws(float(np.exp(theta[0])), float(theta[1]), float(np.exp(theta[2])),
                {**{k: float(v) * float(np.exp(theta[0])) / prior["moment_per_wheel"]
                    for k, v in prior["engine_moment_2m"].items()},
                 **{k: float(np.exp(theta[N_LAW + i])) for i, k in enumerate(s.classes)}},
                float(theta[3]), h, degrees_of(theta))
    rms = _rms(passes, selection, geometry_yaml, layout, model, prior, field, s, theta,
               factors, scale_nT)
    searched, shaped = pd.DataFrame(columns=list(SHAPE_COLUMNS)), {}
    if shapes is not None and shapes.method == "passes":
        geometry = yaml.safe_load(Path(geometry_yaml).read_text())
        geometry["magnetics"] = unit_magnetics(geometry_yaml, h)
        searched = fit_shapes(passes, selection, unit_objects(geometry_yaml, h),
                              reach_objects(geometry_yaml), geometry,
                              dataclasses.replace(model, gear_height=h), layout, theta,
                              s.classes, prior, scale_nT, shapes)
        shaped = type_geometry(searched)
        s = signals(passes, selection, geometry_yaml, layout, model, a, h, deadband, shaped)
        factors = type_factors(types, pass_scales(theta, s, prior, scale_nT, parts=parts))
        rms["laws_types_and_shapes"] = _rms_of(
            predicted(theta, s, load_ratios(prior, s), _per_pass(factors, types)), s, scale_nT)
    return Fit(laws, factors, rms, sorted((k, v[0]) for k, v in profile.items()),
               int(s.low.size), (lo, hi), parts, searched, shaped)


def _per_pass(factors: pd.DataFrame, types: list[str]) -> np.ndarray:
    """Each pass's type factors on its wheels and its engines, (P, 2) (1 for a type
    without one)."""
    f = factors.set_index("type")[["factor", "engine_factor"]]
    return f.reindex(types).fillna(1.0).to_numpy(dtype=float)


def _rms(passes, selection, geometry_yaml, layout, model, prior, field, s, theta, factors,
         scale_nT) -> dict[str, float]:
    """Root mean square censored log-residual of every cell: at the prior moments and
    Earth field, the laws, and with the type factors."""
    load_ratio = load_ratios(prior, s)
    law = predicted(theta, s, load_ratio)
    per_pass = _per_pass(factors, [p.type for p in passes])
    at_prior = signals(passes, selection, geometry_yaml, layout, model,
                       model.reporting.nT_per_unit, prior["gear_height_m"],
                       model.reporting.deadband_nT)
    prior_pred = predicted(prior_theta(prior, at_prior, field), at_prior, load_ratio)
    return {"prior": _rms_of(prior_pred, at_prior, scale_nT), "laws": _rms_of(law, s, scale_nT),
            "laws_and_types": _rms_of(predicted(theta, s, load_ratio, per_pass), s, scale_nT)}


def _rms_of(pred: np.ndarray, cells, scale_nT: float) -> float:
    """Root mean square censored log-residual of ``pred`` (nT) over ``cells``."""
    return float(np.sqrt(np.mean(censored(pred, cells, scale_nT) ** 2)))
