"""Each type's own geometry, fitted on its passes: the height of its wheels, the size of
its tyres and where its engines sit.

The forward model places every type's parts by rules (``catalog/geometry.yaml``): one
gear height for all, a tyre width that grows with the gear width and sets the bogies'
wheel spacings, the engines at the catalog's positions. Real types follow them only
roughly: a wheel's axle sits at its tyre's loaded radius, tyre sizes are chosen for the
load, nacelles hang where the wing's structure allows. The moment factors
(:mod:`cavebank.calibrate.fit`) scale a type's field but cannot move its parts. A
type's shape (:data:`cavebank.scene.objects.TYPE_GEOMETRY_KEYS`) is a point
(u, v, w, a, b, m) (:data:`Point`):

- ``gear_height_m``, its wheels' height (the laws' gear height times e^u),
- ``tyre_factor`` e^v on the rule's tyre width (so on its bogies' width, wheel spacings
  and length; the bogie keeps its outer edge at the gear width),
- ``engine_shift_m`` w, its engines moved forward (m),
- ``engine_height_factor`` e^a and ``engine_lateral_factor`` e^b on its engines' height
  and lateral offset,
- ``moment_factor`` e^m on every part's moment, over the type factor its passes gave.

Here, with the laws held, the first three are searched on the type's passes (the
ranking's candidates, :mod:`.choice`, also move the engines' height and lateral offset
and the moments):

Each candidate's cost is the robust cost of the fit's censored residuals (soft-L1 of
scale :data:`cavebank.calibrate.fit.F_SCALE`) over every sensor of the pass's rows, with
the pass's own moment factor fitted (so the shape is not asked to explain the moment).
The search is a pattern search: a 3 x 3 grid of (u, v) around the current point, then
w one step either way, each round at half the step before.

A type's shape is kept only where it predicts passes it did not see better than the
rules do: leave-one-out over the type's passes, each pass scored at the candidate the
others choose (among the candidates the search visited). A type with fewer than
``min_passes`` passes, or whose leave-one-out gain is not positive, keeps the rules. So
the shrinkage toward the rules is the data's own: a shape that only fits its passes'
noise does not predict the one left out.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np
import pandas as pd
from tqdm import tqdm

from cavebank.calibrate.fit import (
    F_SCALE,
    N_LAW,
    Selection,
    Signals,
    cell_signals,
    censored,
    load_ratios,
    pass_scales,
    predicted,
)
from cavebank.calibrate.passes import Pass
from cavebank.errors import CatalogError
from cavebank.forward.simulate import SensorModel
from cavebank.scene.field import Layout
from cavebank.scene.objects import ObjectType, build_parts
from cavebank.settings import TypeGeometrySearch

SHAPE_KEYS = ("gear_height_m", "tyre_factor", "engine_shift_m", "engine_height_factor",
              "engine_lateral_factor", "moment_factor")
SHAPE_COLUMNS = ("type", "n_passes", *SHAPE_KEYS, "cost_rules", "cost_best", "loo_gain",
                 "accepted", "n_candidates")
# the search's reach: |u|, |v| <= 0.7 (a factor 2 either way), |w| <= 4 m
LOG_LIMIT, SHIFT_LIMIT_M = 0.7, 4.0
# a shape: ln gear-height factor, ln tyre factor, engine shift (m), ln engine height
# factor, ln engine lateral factor, ln moment factor; the rules are the origin
Point = tuple[float, float, float, float, float, float]
RULES: Point = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class TypeShapeFit:
    """One type's search.

    Attributes
    ----------
    type, n_passes
    point : the best candidate (:data:`Point`)
    cost_rules, cost_best : the passes' summed cost at the rules and at ``point``
    loo_gain : the leave-one-out cost at the rules less that at the others' choice
    accepted : whether the type keeps ``point`` (enough passes, ``loo_gain`` > 0)
    n_candidates : candidates evaluated
    """

    type: str
    n_passes: int
    point: Point
    cost_rules: float
    cost_best: float
    loo_gain: float
    accepted: bool
    n_candidates: int


def shaped(obj: ObjectType, geometry: dict, section: dict) -> ObjectType | None:
    """``obj`` rebuilt from its record under ``geometry`` with its own ``type_geometry``
    ``section``; None where that shape is impossible (bogies wider than the gear)."""
    g = {**geometry, "type_geometry": {obj.type: section}}
    try:
        parts = build_parts(obj.record, obj.kind, g, "type geometry", obj.type)
    except CatalogError:
        return None
    return dataclasses.replace(obj, parts=parts)


def section_of(point: Point, gear_height_m: float) -> dict:
    """The ``type_geometry`` entry of a :data:`Point` at the laws' gear height (m)."""
    u, v, w, a, b, m = point
    return {"gear_height_m": round(float(gear_height_m * np.exp(u)), 4),
            "tyre_factor": round(float(np.exp(v)), 4), "engine_shift_m": round(float(w), 3),
            "engine_height_factor": round(float(np.exp(a)), 4),
            "engine_lateral_factor": round(float(np.exp(b)), 4),
            "moment_factor": round(float(np.exp(m)), 4)}


def pass_costs(theta: np.ndarray, s: Signals, prior: dict, scale_nT: float) -> np.ndarray:
    """Each pass's robust cost sum rho(r) (rho the soft-L1 loss of scale
    :data:`F_SCALE`) at its own best moment factor (:func:`pass_scales`)."""
    b = pass_scales(theta, s, prior, scale_nT, iterations=8)
    r = censored(predicted(theta, s, load_ratios(prior, s), np.exp(b)), s, scale_nT)
    rho = 2.0 * F_SCALE**2 * (np.sqrt(1.0 + (r / F_SCALE) ** 2) - 1.0)
    return np.bincount(s.passes, weights=rho, minlength=s.load_ratio.size)


def leave_one_out(costs: np.ndarray, rules: int) -> float:
    """The leave-one-out gain of choosing among candidates: ``costs`` (candidates,
    passes); each pass is scored at the candidate with the least cost on the other
    passes, against the ``rules`` candidate's cost on it. Positive: the choice predicts
    passes it did not see better than the rules."""
    others = costs.sum(axis=1, keepdims=True) - costs              # (K, P)
    chosen = np.argmin(others, axis=0)
    p = np.arange(costs.shape[1])
    return float(np.sum(costs[rules, p] - costs[chosen, p]))


@dataclass(frozen=True)
class _Problem:
    """What one type's search reads (sent whole to a worker process)."""

    passes: list[Pass]
    selection: Selection
    unit: ObjectType
    far: ObjectType
    geometry: dict
    model: SensorModel
    layout: Layout
    nT_per_unit: float
    deadband_nT: float
    theta: np.ndarray
    prior: dict
    scale_nT: float
    search: TypeGeometrySearch


def _search(q: _Problem) -> TypeShapeFit:
    h = q.geometry["magnetics"]["gear_height_m"]
    cache: dict[Point, np.ndarray] = {}

    def cost(point: Point) -> float:
        key = tuple(round(float(x), 6) for x in point)
        if key not in cache:
            obj = None
            if max(abs(key[0]), abs(key[1])) <= LOG_LIMIT + 1e-9 and \
                    abs(key[2]) <= SHIFT_LIMIT_M + 1e-9:
                obj = shaped(q.unit, q.geometry, section_of(key, h))
            if obj is None:
                cache[key] = np.full(len(q.passes), np.inf)
            else:
                s = cell_signals(q.passes, q.selection, {q.unit.type: obj}, {q.unit.type: q.far},
                                 q.model, q.layout, q.nT_per_unit, q.deadband_nT)
                cache[key] = pass_costs(q.theta, s, q.prior, q.scale_nT)
        return float(cache[key].sum())

    rules = RULES
    point, du, dw = rules, q.search.log_step, q.search.engine_step_m
    for _ in range(q.search.rounds):
        grid = [(point[0] + i * du, point[1] + j * du, point[2], 0.0, 0.0, 0.0)
                for i in (-1, 0, 1) for j in (-1, 0, 1)]
        point = min(grid, key=cost)
        point = min([(point[0], point[1], point[2] + k * dw, 0.0, 0.0, 0.0)
                     for k in (-1, 0, 1)], key=cost)
        du, dw = du / 2, dw / 2
    keys = list(cache)
    costs = np.array([cache[k] for k in keys])
    finite = np.all(np.isfinite(costs), axis=1)
    costs, keys = costs[finite], [k for k, f in zip(keys, finite, strict=True) if f]
    gain = leave_one_out(costs, keys.index(rules))
    best = keys[int(np.argmin(costs.sum(axis=1)))]
    return TypeShapeFit(q.unit.type, len(q.passes), best, float(costs[keys.index(rules)].sum()),
                        float(costs.sum(axis=1).min()), gain,
                        len(q.passes) >= q.search.min_passes and gain > 0 and best != rules,
                        len(cache))


def fit_shapes(passes: list[Pass], selection: Selection, unit: dict[str, ObjectType],
               far: dict[str, ObjectType], geometry: dict, model: SensorModel,
               layout: Layout, theta: np.ndarray, classes: tuple[str, ...], prior: dict,
               scale_nT: float, search: TypeGeometrySearch) -> pd.DataFrame:
    """Search every type's shape on its passes (the types with at least
    ``search.min_passes``), with the laws ``theta`` (over the engine ``classes``) held.

    Parameters
    ----------
    selection : the passes' alignment; the search reads every sensor of its rows
    unit, far : the catalog under unit magnetics at the laws' gear height, and the
        reach objects (:func:`cavebank.calibrate.fit.cell_signals`)
    geometry : the prior geometry with the laws' magnetics and the unit moments (the
        rules the shapes depart from)

    Returns
    -------
    DataFrame, one row per type with passes: ``type``, ``n_passes``, the
    :data:`SHAPE_KEYS` of the best candidate, ``cost_rules``, ``cost_best``,
    ``loo_gain``, ``accepted``, ``n_candidates``
    """
    a, deadband = model.reporting.nT_per_unit, model.reporting.deadband_nT
    by_type: dict[str, list[int]] = {}
    for i, p in enumerate(passes):
        by_type.setdefault(p.type, []).append(i)
    problems = []
    for t, idx in sorted(by_type.items()):
        if len(idx) < search.min_passes:
            continue
        sel = Selection(selection.first[idx], selection.shifts[idx],
                        [np.arange(passes[i].recorded.shape[1]) for i in idx],
                        [selection.rows[i] for i in idx])
        ce = str(unit[t].record.get("engine_class", "")).strip()
        theta_t = np.concatenate([theta[:N_LAW], [theta[N_LAW + classes.index(ce)]]])
        problems.append(_Problem([passes[i] for i in idx], sel, unit[t], far[t], geometry,
                                 model, layout, a, deadband, theta_t, prior, scale_nT, search))
    fits: dict[str, TypeShapeFit] = {}
    parallel = search.workers > 1 and len(problems) > 1
    pool = ProcessPoolExecutor(search.workers, mp_context=multiprocessing.get_context("fork")) \
        if parallel else nullcontext()
    with pool as executor, tqdm(total=len(problems), desc="type geometry", unit="type") as bar:
        for f in (executor.map if parallel else map)(_search, problems):
            fits[f.type] = f
            bar.update()
    h = geometry["magnetics"]["gear_height_m"]
    rows = []
    for t, idx in sorted(by_type.items()):
        f = fits.get(t)
        rows.append({"type": t, "n_passes": len(idx),
                     **section_of(f.point if f else RULES, h),
                     "cost_rules": f.cost_rules if f else np.nan,
                     "cost_best": f.cost_best if f else np.nan,
                     "loo_gain": f.loo_gain if f else np.nan,
                     "accepted": bool(f.accepted) if f else False,
                     "n_candidates": f.n_candidates if f else 0})
    return pd.DataFrame(rows, columns=list(SHAPE_COLUMNS))


def type_geometry(shapes: pd.DataFrame) -> dict:
    """The ``type_geometry`` section of the accepted shapes."""
    kept = shapes[shapes["accepted"]]
    return {str(r["type"]): {k: float(r[k]) for k in SHAPE_KEYS} for _, r in kept.iterrows()}
