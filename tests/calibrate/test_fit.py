"""The fit (cavebank.calibrate.fit) recovers a forward model's own magnetics from its
signals, and shrinks per-type factors as the normal-normal model does by hand."""

import dataclasses
import datetime as dt

import numpy as np
import pytest
import yaml

from cavebank.calibrate.fit import Signals, calibrate_passes, pass_scales, type_factors
from cavebank.calibrate.passes import Pass
from cavebank.forward.bank import sensor_model
from cavebank.forward.hypotheses import load_space
from cavebank.forward.simulate import Motion, unit_signal
from cavebank.scene.field import load_layout
from cavebank.scene.objects import CATALOG, load_objects

TRUTH = {"moment_per_wheel": 1.3, "wheel_load_exponent": 0.6, "nose_moment_per_wheel": 0.3,
         "engine_moment_2m": {"Jet": 6.0, "Turboprop": 12.0, "Diesel": 15.0, "Petrol": 10.0},
         "engine_diameter_exponent": 2.5, "gear_height_m": 0.6}
FACTORS = {"B744": 0.7, "A320": 1.25}
TYPES = ["A320", "B738", "B77W", "E75L", "AT76", "A333", "DH8D", "B744", "C208", "CRJ9"]


def _passes(magnetics: dict, factors: dict[str, float], n: int, seed: int):
    """Passes whose recordings are the forward model's own field (nT) under
    ``magnetics`` and a factor per type, each at a random motion and row offset."""
    objects = load_objects()
    space = load_space(CATALOG / "spaces" / "default.yaml", objects)
    layout, model = load_layout(space.layout), sensor_model(space)
    true = load_objects(magnetics={**magnetics, "type_factor": factors})
    at_h = dataclasses.replace(model, gear_height=magnetics["gear_height_m"])
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        t = TYPES[i % len(TYPES)]
        m = Motion(1 if i % 2 else -1, float(rng.uniform(3, 8)), float(rng.normal(0, 1.5)),
                   float(rng.normal(0, 0.5)), space.start_position)
        _, sig = unit_signal(true[t], layout, m, at_h)
        rec = model.reporting.nT_per_unit * sig
        rec = np.concatenate([np.zeros((int(rng.integers(5, 30)), rec.shape[1])), rec,
                              np.zeros((20, rec.shape[1]))])
        out.append(Pass(f"e{i}", dt.date(2024, 1, 1), t, m, "log", rec,
                        np.ones(rec.shape, bool)))
    return out, layout, model


@pytest.fixture(scope="module")
def recovered():
    passes, layout, model = _passes(TRUTH, FACTORS, 60, 0)
    prior = yaml.safe_load((CATALOG / "geometry.yaml").read_text())["magnetics"]
    return calibrate_passes(passes, CATALOG / "geometry.yaml", layout, model, prior, 40.0, 2,
                            400_000, (0.2, 1.2), 0)


def test_a_known_forward_model_is_recovered(recovered):
    """Noise-free recordings made by the forward model itself under other magnetics and
    two types' factors: the fit finds the gear height (within the profile's 0.02 m),
    the nose share and the engine exponent, and every type's wheel and engine moment
    (the law times its factor: how the two share a type's moment is free), and explains
    the cells far better than the prior."""
    laws = recovered.laws
    assert laws.gear_height_m == pytest.approx(0.6, abs=0.03)
    assert laws.nose_moment_per_wheel == pytest.approx(0.3, rel=0.15)
    assert laws.engine_diameter_exponent == pytest.approx(2.5, abs=0.25)
    fitted = load_objects(magnetics={
        **laws.magnetics(), "type_factor": recovered.factors.set_index("type")["factor"]
        .to_dict()})
    true = load_objects(magnetics={**TRUTH, "type_factor": FACTORS})
    for t in TYPES:
        for prefix in ("main_gear_l0", "engine_0"):
            got = next(p.moment for p in fitted[t].parts if p.name == prefix)
            want = next(p.moment for p in true[t].parts if p.name == prefix)
            # a turboprop's engine sits high on the wing, 3-4 m over the sensors: its
            # field is a small share of the type's and its moment the least determined
            high = prefix == "engine_0" and fitted[t].record["engine_class"] == "Turboprop"
            assert got == pytest.approx(want, rel=0.25 if high else 0.12), (t, prefix)
    assert recovered.rms["laws_and_types"] < recovered.rms["laws"] < recovered.rms["prior"] / 3


def test_the_type_factors_find_the_types_that_differ(recovered):
    f = recovered.factors.set_index("type")["factor"]
    others = np.exp(np.log(f.drop(list(FACTORS))).mean())
    for t, want in FACTORS.items():
        assert f[t] / others == pytest.approx(want, rel=0.1)


def test_type_factors_shrink_by_hand():
    # two types of 2 passes each: A's b = (0.1, 0.3), B's b = (-0.2, -0.4); C one pass 0.5
    t = type_factors(["A", "A", "B", "B", "C"], np.array([0.1, 0.3, -0.2, -0.4, 0.5]))
    t = t.set_index("type")
    within = (0.1 ** 2 * 2 + 0.1 ** 2 * 2) / 2            # residuals +-0.1, dof 1 + 1 + 0
    means = np.array([0.2, -0.3, 0.5])
    between = np.var(means, ddof=1) - np.mean(within / np.array([2, 2, 1]))
    for k, n, mu in (("A", 2, 0.2), ("B", 2, -0.3), ("C", 1, 0.5)):
        w = between / (between + within / n)
        assert t.loc[k, "weight"] == pytest.approx(w)
        assert t.loc[k, "factor"] == pytest.approx(np.exp(w * mu))
    assert t.loc["C", "weight"] < t.loc["A", "weight"]        # fewer passes, more shrinkage


def test_pass_scales_find_a_known_factor():
    rng = np.random.default_rng(1)
    bases = np.abs(rng.normal(0, 300, (3, 400)))
    passes = np.repeat([0, 1], 200)
    s = Signals(np.zeros(400), np.zeros(400), bases, passes, np.array([1.0, 1.0]),
                np.array([1.0, 1.0]), np.array([0, 0]), ("Jet",))
    prior = {"wheel_load_share": 1.0, "wheel_load_ref_kg": 1.0}
    theta = np.array([0.0, 0.0, 0.0, 0.0, 0.0])              # every moment 1
    pred = bases[0] + bases[1] + bases[2]
    exact = pred * np.where(passes == 0, 1.5, 0.8)
    s = dataclasses.replace(s, low=exact, high=exact)
    assert pass_scales(theta, s, prior, 40.0) == pytest.approx(np.log([1.5, 0.8]), abs=1e-6)
    # held cells (within the deadband of a report): any factor inside explains them
    wide = dataclasses.replace(s, low=pred * 0.5, high=pred * 2.0)
    assert pass_scales(theta, wide, prior, 40.0) == pytest.approx([0.0, 0.0])


def test_a_held_cell_counts_only_outside_the_deadband():
    """The censored residual by hand: a reported cell of 200 nT is exact; a held cell of
    200 nT with a 40 nT deadband holds anything in 160-240 nT."""
    from cavebank.calibrate.fit import censored

    s = Signals(np.array([200.0, 160.0]), np.array([200.0, 240.0]), np.zeros((3, 2)),
                np.array([0, 0]), np.ones(1), np.ones(1), np.zeros(1, int), ("Jet",))
    r = censored(np.array([230.0, 230.0]), s, 40.0)
    assert r[0] == pytest.approx(np.log1p(200 / 40) - np.log1p(230 / 40))
    assert r[1] == 0.0
    assert censored(np.array([100.0, 100.0]), s, 40.0)[1] == pytest.approx(
        np.log1p(160 / 40) - np.log1p(100 / 40))
