"""The fit: the forward model's moment laws, gear height and per-type factors, on the
recorded signals of the passes (:mod:`cavebank.calibrate.passes`).

The forward model's field of a type t at a cell (sensor, time step) is linear in its
parts' moments (:mod:`cavebank.forward.simulate`):

    s = W_t (G_main + n G_nose) + E_t G_engine                                   (nT)
    W_t = c_w (L_t / L_ref)^a_w          one main wheel, L_t its load (kg)
    E_t = c_e[class] (D_t / 2 m)^a_e     one engine, D_t its nacelle diameter (m)

with G the unit signals of the pass at the gear height h. The parameters are c_w (the
scale: nT per unit of the reporting model times the wheel's moment), the exponents a_w
and a_e, the nose share n, one c_e per engine class of the passes, and h. They are fitted
by robust least squares (soft-L1, scipy's ``least_squares``) on the residuals

    r = ln(1 + clip(s, lo, hi) / scale) - ln(1 + s / scale)

of every selected cell: a logarithmic amplitude axis, since the deviations span
40-4000 nT and a moment error is a factor, and a censored one, since the sensors report
on a deadband. A cell that holds a report made in its row knows the deviation, x (nT):
lo = hi = x. Any other cell holds an older report x and knows only that the deviation
moved less than the deadband d since (the report is sent on the change of the field
vector, so its magnitude moved less too): lo = x - d, hi = x + d. Read as exact values,
the held cells would pull the model toward the lag of the reports. The moments are
linear in the data only through the logarithms, so the Jacobian is analytic; h enters
through the unit signals and is profiled (a bounded scalar search of the least-squares
cost, each step re-simulating the unit signals).

Per type, the log-factor b that best scales each of its passes (Gauss-Newton on the same
residuals) is averaged and shrunk toward the law (b = 0) by empirical Bayes: with the
within-type variance sigma^2 of the passes' b and the between-type variance tau^2 of the
types' means beyond their noise, a type of n_t passes keeps
tau^2 / (tau^2 + sigma^2 / n_t) of its mean (a normal-normal model, James and Stein's
shrinkage; Efron and Morris, JASA 70:311, 1975). A type without passes keeps the law.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import least_squares, minimize_scalar
from tqdm import tqdm

from cavebank.calibrate.passes import PART_CLASSES, UNIT_MAGNETICS, Pass, align, aligned, unit_bases
from cavebank.forward.simulate import SensorModel, unit_signal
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
    bases : (3, N) unit signals (main, nose, engine), nT per unit moment (float32)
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
    """Per pass: the shift that aligns it (rows) and the sensors and rows it
    contributes (fixed once, under the prior, so that every step of the fit reads the
    same cells)."""

    shifts: np.ndarray
    sensors: list[np.ndarray]
    rows: list[np.ndarray]


def _unit_objects(geometry_yaml, gear_height_m: float) -> dict[str, ObjectType]:
    prior = load_objects(geometry_yaml=geometry_yaml)
    classes = {str(o.record.get("engine_class", "")).strip() for o in prior.values()}
    return load_objects(geometry_yaml=geometry_yaml, magnetics={
        **UNIT_MAGNETICS, "engine_moment_2m": dict.fromkeys(classes, 1.0),
        "gear_height_m": gear_height_m})


def select(passes: list[Pass], prior: dict[str, ObjectType], layout: Layout,
           model: SensorModel, nT_per_unit: float, scale_nT: float, deadband_nT: float,
           row_step: int) -> Selection:
    """Align every pass to the prior forward model and choose its cells: the sensors
    whose recorded or prior deviation exceeds the deadband, every ``row_step``-th row."""
    shifts, sensors, rows = [], [], []
    for p in tqdm(passes, desc="aligning passes", unit="pass"):
        _, sig = unit_signal(prior[p.type], layout, p.motion, model)
        pred = nT_per_unit * sig
        o = align(p.recorded, pred, scale_nT)
        on = aligned(pred, p.recorded.shape[0], o)
        shifts.append(o)
        sensors.append(np.flatnonzero((p.recorded.max(axis=0, initial=0) > deadband_nT)
                                      | (on.max(axis=0, initial=0) > deadband_nT)))
        rows.append(np.arange(0, p.recorded.shape[0], row_step))
    return Selection(np.array(shifts, dtype=np.int64), sensors, rows)


def signals(passes: list[Pass], selection: Selection, geometry_yaml, layout: Layout,
            model: SensorModel, nT_per_unit: float, gear_height_m: float,
            deadband_nT: float) -> Signals:
    """The selected cells' recorded deviation intervals and unit signals at gear height
    ``gear_height_m`` (m)."""
    unit = _unit_objects(geometry_yaml, gear_height_m)
    at_h = dataclasses.replace(model, gear_height=gear_height_m)
    low, high, bases, which = [], [], [], []
    load, diam, eclass = [], [], []
    for i, p in enumerate(passes):
        obj = unit[p.type]
        _, b = unit_bases(obj, layout, p.motion, at_h, nT_per_unit)
        on = aligned(np.moveaxis(b, 0, -1), p.recorded.shape[0], int(selection.shifts[i]))
        r, j = np.meshgrid(selection.rows[i], selection.sensors[i], indexing="ij")
        x, exact = p.recorded[r, j].ravel(), p.reported[r, j].ravel()
        low.append(np.where(exact, x, np.maximum(x - deadband_nT, 0.0)))
        high.append(np.where(exact, x, x + deadband_nT))
        bases.append(on[r, j].reshape(-1, len(PART_CLASSES)).T)
        which.append(np.full(r.size, i, dtype=np.int64))
        wheels = sum(q.moment for q in obj.parts if q.name.startswith(("main_gear", "body_gear")))
        rec = obj.record
        load.append(float(rec["mtow_kg"]) / max(wheels, 1.0))
        diam.append(float(rec["nacelle_diameter_m"]) / 2.0)
        eclass.append(str(rec.get("engine_class", "")).strip())
    classes = tuple(sorted(set(eclass)))
    return Signals(np.concatenate(low).astype(np.float32),
                   np.concatenate(high).astype(np.float32),
                   np.concatenate(bases, axis=1).astype(np.float32), np.concatenate(which),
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
    """

    moment_per_wheel: float
    wheel_load_exponent: float
    nose_moment_per_wheel: float
    engine_moment_2m: dict[str, float]
    engine_diameter_exponent: float
    gear_height_m: float

    def magnetics(self) -> dict:
        """The geometry's ``magnetics`` values these laws replace."""
        return {"moment_per_wheel": self.moment_per_wheel,
                "wheel_load_exponent": self.wheel_load_exponent,
                "nose_moment_per_wheel": self.nose_moment_per_wheel,
                "engine_moment_2m": dict(self.engine_moment_2m),
                "engine_diameter_exponent": self.engine_diameter_exponent,
                "gear_height_m": self.gear_height_m}


def _theta0(prior: dict, s: Signals) -> np.ndarray:
    """theta of the prior magnetics (an engine class the prior lacks starts at 10)."""
    return np.array([np.log(prior["moment_per_wheel"]), prior["wheel_load_exponent"],
                     np.log(prior["nose_moment_per_wheel"]), prior["engine_diameter_exponent"],
                     *[np.log(prior["engine_moment_2m"].get(c, 10.0)) for c in s.classes]])


def predicted(theta: np.ndarray, s: Signals, load_ratio: np.ndarray) -> tuple[np.ndarray, ...]:
    """The model's deviation per cell (nT) and its parts: W and E per cell."""
    w = np.exp(theta[0]) * load_ratio ** theta[1]
    e = np.exp(theta[4 + s.engine_class]) * s.diameter_ratio ** theta[3]
    wc, ec = w[s.passes], e[s.passes]
    nose = np.exp(theta[2])
    pred = wc * (s.bases[0] + nose * s.bases[1]) + ec * s.bases[2]
    return pred, wc, ec, nose


def fit_laws(s: Signals, prior: dict, scale_nT: float, max_cells: int, seed: int,
             ) -> tuple[np.ndarray, float]:
    """The law parameters theta = [ln c_w, a_w, ln n, a_e, ln c_e...] that minimise the
    robust cost over (at most ``max_cells`` of) the cells, and that cost."""
    load_ratio = prior["wheel_load_share"] * s.load_ratio / prior["wheel_load_ref_kg"]
    pick = np.arange(s.low.size)
    if pick.size > max_cells:
        pick = np.sort(np.random.default_rng(seed).choice(pick.size, max_cells, replace=False))
    sub = Signals(s.low[pick].astype(np.float64), s.high[pick].astype(np.float64),
                  s.bases[:, pick].astype(np.float64), s.passes[pick], s.load_ratio,
                  s.diameter_ratio, s.engine_class, s.classes)
    ln_load = np.log(load_ratio)[sub.passes]
    ln_diam = np.log(s.diameter_ratio)[sub.passes]

    def residual(theta):
        pred, *_ = predicted(theta, sub, load_ratio)
        return censored(pred, sub, scale_nT)

    def jacobian(theta):
        pred, wc, ec, nose = predicted(theta, sub, load_ratio)
        outside = (pred < sub.low) | (pred > sub.high)
        g = np.where(outside, -1.0 / (scale_nT + pred), 0.0)     # d residual / d pred
        wheel = wc * (sub.bases[0] + nose * sub.bases[1])
        engine = ec * sub.bases[2]
        cols = [g * wheel, g * wheel * ln_load, g * wc * nose * sub.bases[1],
                g * engine * ln_diam]
        cols += [g * engine * (sub.engine_class[sub.passes] == k) for k in range(len(s.classes))]
        return np.stack(cols, axis=1)

    theta0 = _theta0(prior, s)
    fit = least_squares(residual, theta0, jac=jacobian, loss="soft_l1", f_scale=0.3,
                        x_scale="jac", max_nfev=200)
    return fit.x, float(fit.cost)


def censored(pred: np.ndarray, s: Signals, scale_nT: float) -> np.ndarray:
    """The residuals ln(1 + clip(pred, lo, hi) / scale) - ln(1 + pred / scale): 0 where
    the model lies in the cell's interval."""
    return np.log1p(np.clip(pred, s.low, s.high) / scale_nT) - np.log1p(pred / scale_nT)


def pass_scales(theta: np.ndarray, s: Signals, prior: dict, scale_nT: float,
                iterations: int = 20) -> np.ndarray:
    """Each pass's log-factor b (Gauss-Newton on its cells' censored residuals, within
    +-3; a pass the model already explains everywhere keeps 0)."""
    load_ratio = prior["wheel_load_share"] * s.load_ratio / prior["wheel_load_ref_kg"]
    pred, *_ = predicted(theta, s, load_ratio)
    b = np.zeros(s.load_ratio.size)
    for _ in range(iterations):
        q = np.exp(b)[s.passes] * pred
        y = np.log1p(np.clip(q, s.low, s.high) / scale_nT)
        f = np.log1p(q / scale_nT)
        d = np.where((q < s.low) | (q > s.high), q / (scale_nT + q), 0.0)
        num = np.bincount(s.passes, weights=(y - f) * d, minlength=b.size)
        den = np.bincount(s.passes, weights=d * d, minlength=b.size)
        b = np.clip(b + np.where(den > 0, num / np.maximum(den, 1e-12), 0.0), -3.0, 3.0)
    return b


def type_factors(types: list[str], b: np.ndarray) -> pd.DataFrame:
    """Per type: its passes, their mean log-factor, the empirical-Bayes weight and the
    shrunk factor exp(weight x mean); see the module docstring.

    Returns
    -------
    DataFrame with ``type``, ``n_passes``, ``mean_log_factor``, ``weight``, ``factor``,
    and the attrs ``within_var``, ``between_var``
    """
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


@dataclass(frozen=True)
class Fit:
    """A calibration's result: the laws, the per-type factors and how well each
    explains the cells (``rms``: root mean square censored log-residual at the prior, the
    laws, and the laws with the type factors; ``profile``: the gear heights tried and
    their costs; ``bounds``: the profile's interval, m)."""

    laws: Laws
    factors: pd.DataFrame
    rms: dict[str, float]
    profile: list[tuple[float, float]]
    n_cells: int
    bounds: tuple[float, float]

    @property
    def at_bound(self) -> bool:
        """Whether the gear height ended within 2 cm of the profile's interval: the data
        wanted a height beyond it, and the laws compensate."""
        return min(abs(self.laws.gear_height_m - b) for b in self.bounds) < 0.02


def calibrate_passes(passes: list[Pass], geometry_yaml, layout: Layout, model: SensorModel,
                     prior: dict, scale_nT: float, row_step: int, max_cells: int,
                     gear_height_bounds: tuple[float, float], seed: int) -> Fit:
    """Fit the laws (the gear height profiled within ``gear_height_bounds``, m) and the
    per-type factors on the passes.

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
    prior_objects = load_objects(geometry_yaml=geometry_yaml)
    selection = select(passes, prior_objects, layout, model, a, scale_nT, deadband, row_step)
    profile: dict[float, tuple[float, np.ndarray]] = {}    # the cells are not kept
    bar = tqdm(desc="gear-height profile", unit="fit")

    def cost(h: float) -> float:
        s = signals(passes, selection, geometry_yaml, layout, model, a, h, deadband)
        theta, c = fit_laws(s, prior, scale_nT, max_cells, seed)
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
    b = pass_scales(theta, s, prior, scale_nT)
    factors = type_factors([p.type for p in passes], b)
    laws = Laws(float(np.exp(theta[0])), float(theta[1]), float(np.exp(theta[2])),
                {**{k: float(v) * float(np.exp(theta[0])) / prior["moment_per_wheel"]
                    for k, v in prior["engine_moment_2m"].items()},
                 **{k: float(np.exp(theta[4 + i])) for i, k in enumerate(s.classes)}},
                float(theta[3]), h)
    rms = _rms(passes, selection, geometry_yaml, layout, model, prior, s, theta, factors,
               scale_nT)
    return Fit(laws, factors, rms, sorted((k, v[0]) for k, v in profile.items()),
               int(s.low.size), (lo, hi))


def _rms(passes, selection, geometry_yaml, layout, model, prior, s, theta, factors,
         scale_nT) -> dict[str, float]:
    """Root mean square censored log-residual of every cell: at the prior, the laws,
    and with the type factors."""
    load_ratio = prior["wheel_load_share"] * s.load_ratio / prior["wheel_load_ref_kg"]
    law, *_ = predicted(theta, s, load_ratio)
    f = factors.set_index("type")["factor"]
    per_pass = np.array([f.get(p.type, 1.0) for p in passes])
    at_prior = signals(passes, selection, geometry_yaml, layout, model,
                       model.reporting.nT_per_unit, prior["gear_height_m"],
                       model.reporting.deadband_nT)
    prior_pred, *_ = predicted(_theta0(prior, at_prior), at_prior, load_ratio)

    def rms(pred, cells):
        return float(np.sqrt(np.mean(censored(pred, cells, scale_nT) ** 2)))

    return {"prior": rms(prior_pred, at_prior), "laws": rms(law, s),
            "laws_and_types": rms(law * per_pass[s.passes], s)}
