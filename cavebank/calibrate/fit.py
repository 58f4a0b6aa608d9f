"""The fit: the forward model's moment laws, Earth-field direction, gear height and
per-type factors, on the recorded signals of the passes (:mod:`cavebank.calibrate.passes`).

The forward model's field (its vector model, :mod:`cavebank.forward.simulate`) of a type
t at a cell (sensor, time step) is linear in its parts' moments and in the direction b of
the Earth's field that magnetises them; the deviation a sensor reports is its magnitude:

    v = W_t (G_main b + n G_nose b) + E_t G_engine b,      s = |v|              (nT)
    W_t = c_w (L_t / L_ref)^a_w          one main wheel, L_t its load (kg)
    E_t = c_e[class] (D_t / 2 m)^a_e     one engine, D_t its nacelle diameter (m)
    b = (cos I cos D, cos I sin D, -sin I)

with G the unit fields of the pass at the gear height h (per axis of b). The parameters
are c_w (the scale: nT per unit of the reporting model times the wheel's moment), the
exponents a_w and a_e, the nose share n, one c_e per engine class of the passes, the
field's inclination I and declination D (from the guiding line), and h. They are fitted
by robust least squares (soft-L1, scipy's ``least_squares``) on the residuals

    r = ln(1 + clip(s, lo, hi) / scale) - ln(1 + s / scale)

of every selected cell: a logarithmic amplitude axis, since the deviations span
40-4000 nT and a moment error is a factor, and a censored one, since the sensors report
on a deadband. A cell that holds a report made in its row knows the deviation, x (nT):
lo = hi = x. Any other cell holds an older report x and knows only that the deviation
moved less than the deadband d since (the report is sent on the change of the field
vector, so its magnitude moved less too): lo = x - d, hi = x + d. Read as exact values,
the held cells would pull the model toward the lag of the reports. The Jacobian is
analytic (d|v| = v . dv / |v|); h enters through the unit fields and is profiled (a
bounded scalar search of the least-squares cost, each step re-simulating them).

Per type, the log-factor b that best scales each of its passes (Gauss-Newton on the same
residuals) is averaged and shrunk toward the law (b = 0) by empirical Bayes (below). With
``type_factors: per_part`` each pass has two, one for its wheels (main and nose) and one
for its engines, each shrunk on its own: a type's brakes and axles and its engines'
steel need not differ from the laws by the same factor. The
laws are then fitted again with each pass's type factor held, and the factors again under
them (one backfitting step), so that types far off the law do not bend it. Shrinkage: with the
within-type variance sigma^2 of the passes' b and the between-type variance tau^2 of the
types' means beyond their noise, a type of n_t passes keeps
tau^2 / (tau^2 + sigma^2 / n_t) of its mean (a normal-normal model, James and Stein's
shrinkage; Efron and Morris, JASA 70:311, 1975). A type without passes keeps the law.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from scipy.optimize import least_squares
from tqdm import tqdm

from cavebank.calibrate.passes import PART_CLASSES, UNIT_MAGNETICS, Pass, align, aligned, unit_bases
from cavebank.forward.simulate import SensorModel, field_direction, unit_signal
from cavebank.scene.field import Layout
from cavebank.scene.objects import ObjectType, load_objects


@dataclass(frozen=True)
class Signals:
    """The cells the fit reads, every pass's concatenated.

    Attributes
    ----------
    low, high : (N,) the interval the recorded deviation lies in, nT (float32): the
        report where the cell holds one made in its row, else the held value within the
        deadband
    bases : (3, 3, 3, N) unit fields, nT per unit moment (float32): part class (main,
        nose, engine), field-frame axis of the moment, component
    passes : (N,) the pass of each cell (index into the pass list)
    load_ratio, diameter_ratio : per pass, L_t / L_ref and D_t / 2 m
    engine_class : per pass, index into ``classes``
    classes : the engine classes of the passes
    """

    low: np.ndarray
    high: np.ndarray
    bases: np.ndarray
    passes: np.ndarray
    load_ratio: np.ndarray
    diameter_ratio: np.ndarray
    engine_class: np.ndarray
    classes: tuple[str, ...]


@dataclass(frozen=True)
class Selection:
    """Per pass: the shift that aligns it (rows: recorded row r faces step
    ``first[i]`` + r - shift of the simulation) and the sensors and rows it contributes
    (fixed once, under the prior, so that every step of the fit reads the same cells)."""

    first: np.ndarray
    shifts: np.ndarray
    sensors: list[np.ndarray]
    rows: list[np.ndarray]


# the fit evaluates each part as far as a part of this many times the prior's moment
# reaches (cavebank.forward.simulate.reach): the fitted moments are not known beforehand,
# and the bases must not cut off a field the recordings hold
REACH_MARGIN = 4.0


def reach_objects(geometry_yaml) -> dict[str, ObjectType]:
    prior = yaml.safe_load(Path(geometry_yaml).read_text())["magnetics"]
    return load_objects(geometry_yaml=geometry_yaml, magnetics={
        "moment_per_wheel": REACH_MARGIN * prior["moment_per_wheel"],
        "engine_moment_2m": {k: REACH_MARGIN * v for k, v in prior["engine_moment_2m"].items()}})


def unit_magnetics(geometry_yaml, gear_height_m: float) -> dict:
    """The geometry's magnetics under :data:`UNIT_MAGNETICS` (every engine class's
    moment 1) at gear height ``gear_height_m`` (m)."""
    prior = yaml.safe_load(Path(geometry_yaml).read_text())["magnetics"]
    return {**prior, **UNIT_MAGNETICS, "engine_moment_2m": dict.fromkeys(
        prior["engine_moment_2m"], 1.0), "gear_height_m": gear_height_m}


def unit_objects(geometry_yaml, gear_height_m: float,
                  type_geometry: dict | None = None) -> dict[str, ObjectType]:
    """The catalog under :func:`unit_magnetics`, with each type's own ``type_geometry``
    where given."""
    return load_objects(geometry_yaml=geometry_yaml,
                        magnetics=unit_magnetics(geometry_yaml, gear_height_m),
                        type_geometry=type_geometry)


def select(passes: list[Pass], prior: dict[str, ObjectType], layout: Layout,
           model: SensorModel, nT_per_unit: float, scale_nT: float, deadband_nT: float,
           row_step: int) -> Selection:
    """Align every pass to the prior forward model and choose its cells: the sensors
    whose recorded or prior deviation exceeds the deadband, every ``row_step``-th row."""
    first, shifts, sensors, rows = [], [], [], []
    for p in tqdm(passes, desc="aligning passes", unit="pass"):
        k_lo, sig = unit_signal(prior[p.type], layout, p.motion, model)
        first.append(k_lo)
        pred = nT_per_unit * sig
        o = align(p.recorded, pred, scale_nT)
        on = aligned(pred, p.recorded.shape[0], o)
        shifts.append(o)
        sensors.append(np.flatnonzero((p.recorded.max(axis=0, initial=0) > deadband_nT)
                                      | (on.max(axis=0, initial=0) > deadband_nT)))
        rows.append(np.arange(0, p.recorded.shape[0], row_step))
    return Selection(np.array(first, dtype=np.int64), np.array(shifts, dtype=np.int64),
                     sensors, rows)


def signals(passes: list[Pass], selection: Selection, geometry_yaml, layout: Layout,
            model: SensorModel, nT_per_unit: float, gear_height_m: float,
            deadband_nT: float, type_geometry: dict | None = None) -> Signals:
    """The selected cells' recorded deviation intervals and unit signals at gear height
    ``gear_height_m`` (m), each type in its own ``type_geometry`` where given."""
    return cell_signals(passes, selection, unit_objects(geometry_yaml, gear_height_m,
                                                         type_geometry),
                        reach_objects(geometry_yaml),
                        dataclasses.replace(model, gear_height=gear_height_m), layout,
                        nT_per_unit, deadband_nT)


def cell_signals(passes: list[Pass], selection: Selection, unit: dict[str, ObjectType],
                 far: dict[str, ObjectType], model: SensorModel, layout: Layout,
                 nT_per_unit: float, deadband_nT: float) -> Signals:
    """The selected cells' recorded deviation intervals and the unit signals of the
    passes' types in ``unit`` (built with :data:`UNIT_MAGNETICS`), each part evaluated as
    far as in ``far`` (:data:`REACH_MARGIN` times the prior's moments)."""
    sizes = [len(r) * len(j) for r, j in zip(selection.rows, selection.sensors, strict=True)]
    ends = np.cumsum([0, *sizes])
    bases = np.zeros((len(PART_CLASSES), 3, 3, int(ends[-1])), np.float32)  # filled in place
    low, high, which = [], [], []
    load, diam, eclass = [], [], []
    for i, p in enumerate(passes):
        obj = unit[p.type]
        rows, sensors = selection.rows[i], selection.sensors[i]
        # only the selected sensors' fields: a sensor's field is its own sum over the
        # parts, and steps outside their window are zero
        k_lo, b = unit_bases(obj, layout.subset(sensors), p.motion, model, nT_per_unit,
                             far[p.type])
        shift = int(selection.shifts[i]) + k_lo - int(selection.first[i])   # b's first step
        r, j = np.meshgrid(rows, sensors, indexing="ij")
        x, exact = p.recorded[r, j].ravel(), p.reported[r, j].ravel()
        low.append(np.where(exact, x, np.maximum(x - deadband_nT, 0.0)).astype(np.float32))
        high.append(np.where(exact, x, x + deadband_nT).astype(np.float32))
        # recorded row r faces step r - shift of b (:func:`aligned`), zero outside b
        step = rows - shift
        inside = (step >= 0) & (step < b.shape[2])
        cells = np.zeros((len(PART_CLASSES), 3, len(rows), len(sensors), 3), np.float32)
        cells[:, :, inside] = b[:, :, step[inside]]
        bases[..., ends[i]:ends[i + 1]] = np.moveaxis(cells, 4, 2).reshape(
            len(PART_CLASSES), 3, 3, -1)
        which.append(np.full(r.size, i, dtype=np.int64))
        wheels = sum(q.moment for q in obj.parts if q.name.startswith(("main_gear", "body_gear")))
        rec = obj.record
        load.append(float(rec["mtow_kg"]) / max(wheels, 1.0))
        diam.append(float(rec["nacelle_diameter_m"]) / 2.0)
        eclass.append(str(rec.get("engine_class", "")).strip())
    classes = tuple(sorted(set(eclass)))
    return Signals(np.concatenate(low), np.concatenate(high), bases, np.concatenate(which),
                   np.array(load), np.array(diam),
                   np.array([classes.index(c) for c in eclass], dtype=np.int64), classes)


@dataclass(frozen=True)
class Laws:
    """The fitted moment laws (the ``magnetics`` of a calibrated geometry).

    Attributes
    ----------
    moment_per_wheel : c_w, one main wheel at the reference load, in the reporting
        model's units (a main wheel of 1 gives ``nT_per_unit`` nT right above a sensor)
    wheel_load_exponent : a_w
    nose_moment_per_wheel : n, a nose wheel's share of a main wheel
    engine_moment_2m : c_e per engine class, for a 2 m nacelle
    engine_diameter_exponent : a_e
    gear_height_m : h, m
    earth_field : (I, D), the field's inclination below the horizontal and the
        declination of its horizontal part from the guiding line, degrees
    """

    moment_per_wheel: float
    wheel_load_exponent: float
    nose_moment_per_wheel: float
    engine_moment_2m: dict[str, float]
    engine_diameter_exponent: float
    gear_height_m: float
    earth_field: tuple[float, float]

    def magnetics(self) -> dict:
        """The geometry's ``magnetics`` values these laws replace."""
        return {"moment_per_wheel": self.moment_per_wheel,
                "wheel_load_exponent": self.wheel_load_exponent,
                "nose_moment_per_wheel": self.nose_moment_per_wheel,
                "engine_moment_2m": dict(self.engine_moment_2m),
                "engine_diameter_exponent": self.engine_diameter_exponent,
                "gear_height_m": self.gear_height_m,
                "earth_field": {"inclination_deg": self.earth_field[0],
                                "declination_deg": self.earth_field[1]}}


def prior_theta(prior: dict, s: Signals, field: tuple[float, float]) -> np.ndarray:
    """theta of the prior magnetics and Earth field (degrees); an engine class the prior
    lacks starts at 10."""
    return np.array([np.log(prior["moment_per_wheel"]), prior["wheel_load_exponent"],
                     np.log(prior["nose_moment_per_wheel"]), prior["engine_diameter_exponent"],
                     np.radians(field[0]), np.radians(field[1]),
                     *[np.log(prior["engine_moment_2m"].get(c, 10.0)) for c in s.classes]])


N_LAW = 6   # theta's entries before the engine classes' ln c_e
# the soft-L1 loss's scale on the censored log-residuals: a cell off by more than a
# factor e^0.3 (35 %) counts as an outlier (a part the model lacks, a sensor's fault)
F_SCALE = 0.3


def load_ratios(prior: dict, s: Signals) -> np.ndarray:
    """Per pass, L_t / L_ref: the load one main wheel carries (``wheel_load_share`` of
    the maximum take-off mass over the main wheels) over the prior's reference load."""
    return prior["wheel_load_share"] * s.load_ratio / prior["wheel_load_ref_kg"]


def _direction(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """b and its derivatives by I and D (theta[4], theta[5], radians)."""
    i, d = theta[4], theta[5]
    b = field_direction(np.degrees(i), np.degrees(d))
    db_di = np.array([-np.sin(i) * np.cos(d), -np.sin(i) * np.sin(d), -np.cos(i)])
    db_dd = np.array([-np.cos(i) * np.sin(d), np.cos(i) * np.cos(d), 0.0])
    return b, db_di, db_dd


def _field(theta: np.ndarray, s: Signals, load_ratio: np.ndarray, b: np.ndarray,
           scale: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """The field v (3, N) for moments along b, and its wheel and engine parts; ``scale``:
    per pass, a factor on every moment (P,) or on its wheels' and its engines' (P, 2)."""
    g = np.einsum("j,kjcn->kcn", b.astype(s.bases.dtype), s.bases)  # (class, component, N)
    w = np.exp(theta[0]) * load_ratio ** theta[1]
    e = np.exp(theta[N_LAW + s.engine_class]) * s.diameter_ratio ** theta[3]
    if scale is not None:
        per_part = np.asarray(scale).reshape(len(w), -1)
        w, e = w * per_part[:, 0], e * per_part[:, -1]
    wc, ec = w[s.passes], e[s.passes]
    nose = np.exp(theta[2])
    wheel = wc * (g[0] + nose * g[1])
    engine = ec * g[2]
    return wheel + engine, wheel, engine, wc * nose * g[1]


def predicted(theta: np.ndarray, s: Signals, load_ratio: np.ndarray,
              scale: np.ndarray | None = None) -> np.ndarray:
    """The model's deviation |v| per cell (nT); ``scale``: per pass, a factor (P,) or a
    wheels' and an engines' factor (P, 2)."""
    v, *_ = _field(theta, s, load_ratio, _direction(theta)[0], scale)
    return np.sqrt(np.sum(v * v, axis=0))


def fit_laws(s: Signals, prior: dict, field: tuple[float, float], scale_nT: float,
             max_cells: int, seed: int, scale: np.ndarray | None = None,
             start: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """The law parameters theta = [ln c_w, a_w, ln n, a_e, I, D, ln c_e...] (I, D in
    radians) that minimise the robust cost over (at most ``max_cells`` of) the cells,
    starting from ``start`` or the prior and the Earth field ``field`` (degrees), and
    that cost; ``scale``: a fixed factor per pass on its moments (its type's)."""
    load_ratio = load_ratios(prior, s)
    pick = np.arange(s.low.size)
    if pick.size > max_cells:
        pick = np.sort(np.random.default_rng(seed).choice(pick.size, max_cells, replace=False))
    sub = Signals(s.low[pick].astype(np.float64), s.high[pick].astype(np.float64),
                  s.bases[..., pick].astype(np.float64), s.passes[pick], s.load_ratio,
                  s.diameter_ratio, s.engine_class, s.classes)
    ln_load = np.log(load_ratio)[sub.passes]
    ln_diam = np.log(s.diameter_ratio)[sub.passes]

    def residual(theta):
        return censored(predicted(theta, sub, load_ratio, scale), sub, scale_nT)

    def jacobian(theta):
        b, db_di, db_dd = _direction(theta)
        v, wheel, engine, nose_part = _field(theta, sub, load_ratio, b, scale)
        pred = np.sqrt(np.sum(v * v, axis=0))
        outside = (pred < sub.low) | (pred > sub.high)
        g = np.where(outside, -1.0 / (scale_nT + pred), 0.0) / np.maximum(pred, 1e-9)

        def d(dv):                                   # d residual from d v
            return g * np.sum(v * dv, axis=0)

        cols = [d(wheel), d(wheel * ln_load), d(nose_part), d(engine * ln_diam),
                d(_field(theta, sub, load_ratio, db_di, scale)[0]),
                d(_field(theta, sub, load_ratio, db_dd, scale)[0])]
        cols += [d(engine * (sub.engine_class[sub.passes] == k)) for k in range(len(s.classes))]
        return np.stack(cols, axis=1)

    theta0 = prior_theta(prior, s, field) if start is None else start
    fit = least_squares(residual, theta0, jac=jacobian, loss="soft_l1", f_scale=F_SCALE,
                        x_scale="jac", max_nfev=200, bounds=_bounds(prior_theta(prior, s, field)))
    return fit.x, float(fit.cost)


def _bounds(prior: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where theta may go: every moment within a factor e^6 (400) of the prior's, the
    exponents within [-1, 3] (wheels) and [0, 5] (engines), the nose share within
    [0.01, 3] of a main wheel, the field's inclination within +-90 degrees and its
    declination within +-180. A few passes of one type cannot then send a moment, and
    with it the reach of its field, off the scale."""
    lo, hi = prior - 6.0, prior + 6.0
    lo[1], hi[1] = -1.0, 3.0
    lo[2], hi[2] = np.log(0.01), np.log(3.0)
    lo[3], hi[3] = 0.0, 5.0
    lo[4], hi[4] = -np.pi / 2, np.pi / 2
    lo[5], hi[5] = -np.pi, np.pi
    return lo, hi


def censored(pred: np.ndarray, s: Signals, scale_nT: float) -> np.ndarray:
    """The residuals ln(1 + clip(pred, lo, hi) / scale) - ln(1 + pred / scale): 0 where
    the model lies in the cell's interval."""
    return np.log1p(np.clip(pred, s.low, s.high) / scale_nT) - np.log1p(pred / scale_nT)


def pass_scales(theta: np.ndarray, s: Signals, prior: dict, scale_nT: float,
                iterations: int = 20, parts: str = "one") -> np.ndarray:
    """Each pass's log-factors b (Gauss-Newton on its cells' censored residuals, within
    +-3; a pass the model already explains everywhere keeps 0): one on every moment
    (``parts`` ``one``, shape (P,)), or one on its wheels and one on its engines
    (``per_part``, (P, 2)); a part whose field no cell of the pass sees keeps 0."""
    load_ratio = load_ratios(prior, s)
    _, wheel, engine, _ = _field(theta, s, load_ratio, _direction(theta)[0])
    comps = [wheel + engine] if parts == "one" else [wheel, engine]
    k, n_pass = len(comps), s.load_ratio.size
    # |sum_a f_a C_a|^2 = sum_ab f_a f_b (C_a . C_b): the Gram terms per cell, once
    gram = np.array([[np.sum(comps[a] * comps[c], axis=0) for c in range(k)]
                     for a in range(k)])                                        # (K, K, N)
    del wheel, engine, comps
    b = np.zeros((n_pass, k))
    for _ in range(iterations):
        f = np.exp(b)[s.passes].T                                               # (K, N)
        fg = np.einsum("cn,acn->an", f, gram)                                   # C_a . v
        q = np.sqrt(np.maximum(np.einsum("an,an->n", f, fg), 0.0))
        r = np.log1p(np.clip(q, s.low, s.high) / scale_nT) - np.log1p(q / scale_nT)
        g = np.where((q < s.low) | (q > s.high), -1.0 / (scale_nT + q), 0.0) / np.maximum(q, 1e-9)
        jac = g * f * fg                                                        # (K, N)
        jtj = np.stack([[np.bincount(s.passes, weights=jac[a] * jac[c], minlength=n_pass)
                         for c in range(k)] for a in range(k)]).transpose(2, 0, 1)
        jtr = np.stack([np.bincount(s.passes, weights=jac[a] * r, minlength=n_pass)
                        for a in range(k)], axis=1)
        # a part no cell sees has a zero row: the tiny ridge keeps its step at 0
        ridge = 1e-9 * np.trace(jtj, axis1=1, axis2=2)[:, None, None] + 1e-300
        step = np.linalg.solve(jtj + ridge * np.eye(k), -jtr[..., None])[..., 0]
        b = np.clip(b + step, -3.0, 3.0)
    return b[:, 0] if parts == "one" else b


def type_factors(types: list[str], b: np.ndarray) -> pd.DataFrame:
    """Per type: its passes, their mean log-factor, the empirical-Bayes weight and the
    shrunk factor exp(weight x mean) (see the module docstring), for its wheels and its
    engines: ``b`` (P,) is one log-factor per pass for both, (P, 2) one for each.

    Returns
    -------
    DataFrame with ``type``, ``n_passes``, ``mean_log_factor``, ``weight``, ``factor``
    (the wheels'), ``engine_mean_log_factor``, ``engine_weight``, ``engine_factor``, and
    the attrs ``within_var``, ``between_var`` (the wheels') and ``engine_within_var``,
    ``engine_between_var``
    """
    b = np.asarray(b, dtype=float).reshape(len(types), -1)
    wheels = _shrunk(types, b[:, 0])
    engines = wheels if b.shape[1] == 1 else _shrunk(types, b[:, 1])
    out = wheels.assign(engine_mean_log_factor=engines["mean_log_factor"],
                        engine_weight=engines["weight"], engine_factor=engines["factor"])
    out.attrs.update(wheels.attrs, **{f"engine_{k}": v for k, v in engines.attrs.items()})
    return out


def _shrunk(types: list[str], b: np.ndarray) -> pd.DataFrame:
    """One log-factor per pass, averaged per type and shrunk (normal-normal model)."""
    t = pd.DataFrame({"type": types, "b": b})
    g = t.groupby("type")["b"]
    n, mean = g.size(), g.mean()
    resid = t["b"] - t["type"].map(mean)
    dof = int((n - 1).clip(lower=0).sum())
    within = float((resid ** 2).sum() / dof) if dof else float(t["b"].var() or 0.0)
    between = max(float(mean.var(ddof=1) if mean.size > 1 else 0.0)
                  - float((within / n).mean()), 1e-6)
    weight = between / (between + within / n)
    out = pd.DataFrame({"type": n.index, "n_passes": n.to_numpy(),
                        "mean_log_factor": mean.to_numpy(), "weight": weight.to_numpy(),
                        "factor": np.exp(weight * mean).to_numpy()})
    out.attrs.update(within_var=within, between_var=between)
    return out.reset_index(drop=True)


def degrees_of(theta: np.ndarray) -> tuple[float, float]:
    """(I, D) of theta in degrees, I in [-90, 90] and D in (-180, 180]."""
    b = field_direction(np.degrees(theta[4]), np.degrees(theta[5]))
    return (float(np.degrees(np.arcsin(-b[2]))),
            float(np.degrees(np.arctan2(b[1], b[0]))))
