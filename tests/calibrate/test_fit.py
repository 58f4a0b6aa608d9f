"""The fit (cavebank.calibrate.fit) recovers a forward model's own magnetics and Earth
field from its signals, and shrinks per-type factors as the normal-normal model does by
hand."""

import dataclasses
import datetime as dt

import numpy as np
import pytest
import yaml

from cavebank.calibrate.calibration import calibrate_passes
from cavebank.calibrate.fit import Signals, pass_scales, type_factors
from cavebank.calibrate.passes import Pass
from cavebank.forward.bank import sensor_model
from cavebank.forward.hypotheses import load_space
from cavebank.forward.simulate import Motion, unit_signal
from cavebank.scene.field import load_layout
from cavebank.scene.objects import CATALOG, load_objects

TRUTH = {"moment_per_wheel": 1.3, "wheel_load_exponent": 0.6, "nose_moment_per_wheel": 0.3,
         "engine_moment_2m": {"Jet": 6.0, "Turboprop": 12.0, "Diesel": 15.0, "Petrol": 10.0},
         "engine_diameter_exponent": 2.5, "gear_height_m": 0.6}
FIELD = (58.0, 12.0)        # the recordings' Earth field (inclination, declination), deg
START = (66.0, 0.0)         # where the fit starts (catalog/calibrate.yaml's)
FACTORS = {"B744": 0.7, "A320": 1.25}
TYPES = ["A320", "B738", "B77W", "E75L", "AT76", "A333", "DH8D", "B744", "C208", "CRJ9"]


def _passes(magnetics: dict, factors: dict[str, float], n: int, seed: int,
            engine_factors: dict[str, float] | None = None):
    """Passes whose recordings are the forward model's own field (nT) under
    ``magnetics`` and a factor per type (and one on its engines), each at a random
    motion and row offset."""
    objects = load_objects()
    space = load_space(CATALOG / "spaces" / "default.yaml", objects)
    layout, model = load_layout(space.layout), sensor_model(space)
    true = load_objects(magnetics={**magnetics, "type_factor": factors,
                                   "type_engine_factor": engine_factors or {}})
    # the recordings' field reaches every sensor (a field is not cut off anywhere)
    at_h = dataclasses.replace(model, gear_height=magnetics["gear_height_m"], earth_field=FIELD,
                               detection_range=40.0)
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
        # a deviation within the deadband of the quiet baseline is never reported
        out.append(Pass(f"e{i}", dt.date(2024, 1, 1), t, m, "log", rec, rec > 40.0))
    return out, layout, model


@pytest.fixture(scope="module")
def recovered():
    passes, layout, model = _passes(TRUTH, FACTORS, 60, 0)
    prior = yaml.safe_load((CATALOG / "geometry.yaml").read_text())["magnetics"]
    return calibrate_passes(passes, CATALOG / "geometry.yaml", layout, model, prior, START,
                            40.0, 2, 400_000, (0.2, 1.2), 0)


def test_a_known_forward_model_is_recovered(recovered):
    """Noise-free recordings made by the forward model itself (its vector model) under
    other magnetics, another Earth field and two types' factors: the fit finds the
    field's direction, the gear height (within the profile's 0.02 m), the nose share and
    the engine exponent, and every type's wheel and engine moment
    (the law times its factor: how the two share a type's moment is free), and explains
    the cells far better than the prior."""
    laws = recovered.laws
    # within a few degrees: the rows are aligned once, at whole rows, under the prior, and
    # the fit's fields end where a part of REACH_MARGIN times the prior's moment fades
    assert laws.earth_field == pytest.approx(FIELD, abs=4.0)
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


def test_per_part_factors_recover_a_types_engines_apart():
    """Recordings in which two types of like nacelles differ in their engines' steel
    (the A320's engines 1.8 times what its wheels' factor gives, the B738's 0.6, so that
    no engine law can take it up): with ``per_part`` each type's engines-to-wheels ratio
    of moments is found. One factor per type keeps every type's ratio at the laws', which
    cannot be right for both. (The common level of all moments trades against the gear
    height and is checked by the test above.)"""
    engines = {"A320": 1.8 * FACTORS["A320"], "B738": 0.6}
    passes, layout, model = _passes(TRUTH, FACTORS, 60, 3, engines)
    prior = yaml.safe_load((CATALOG / "geometry.yaml").read_text())["magnetics"]
    fit = calibrate_passes(passes, CATALOG / "geometry.yaml", layout, model, prior,
                           START, 40.0, 2, 400_000, (0.2, 1.2), 0, "per_part")
    assert fit.parts == "per_part"
    f = fit.factors.set_index("type")
    fitted = load_objects(magnetics={**fit.laws.magnetics(),
                                     "type_factor": f["factor"].to_dict(),
                                     "type_engine_factor": f["engine_factor"].to_dict()})
    true = load_objects(magnetics={**TRUTH, "type_factor": FACTORS,
                                   "type_engine_factor": engines})

    def ratio(o):
        m = {p.name: p.moment for p in o.parts}
        return m["engine_0"] / m["main_gear_l0"]

    for t in ("A320", "B738", "A333", "E75L"):
        assert ratio(fitted[t]) == pytest.approx(ratio(true[t]), rel=0.05), t


def test_the_laws_and_field_are_exact_on_their_own_model():
    """Recordings that are the fit's own model (the unit fields of each pass weighted by
    known laws and magnetised along a known field, magnitude taken): the least squares
    lands on those laws and that field from the prior's start."""
    from cavebank.calibrate.fit import N_LAW, Selection, degrees_of, fit_laws, predicted, signals

    passes, layout, model = _passes(TRUTH, {}, 30, 2)
    prior = yaml.safe_load((CATALOG / "geometry.yaml").read_text())["magnetics"]
    everything = Selection(np.zeros(len(passes), np.int64), np.zeros(len(passes), np.int64),
                           [np.arange(layout.n_sensors)] * len(passes),
                           [np.arange(0, p.recorded.shape[0], 2) for p in passes])
    s = signals(passes, everything, CATALOG / "geometry.yaml", layout,
                dataclasses.replace(model, earth_field=START), model.reporting.nT_per_unit,
                TRUTH["gear_height_m"], 40.0)
    truth = np.array([np.log(1.3), 0.6, np.log(0.3), 2.5, *np.radians(FIELD),
                      *[np.log(TRUTH["engine_moment_2m"][c]) for c in s.classes]])
    load = prior["wheel_load_share"] * s.load_ratio / prior["wheel_load_ref_kg"]
    x = predicted(truth, s, load)
    s = dataclasses.replace(s, low=x, high=x)
    theta, cost = fit_laws(s, prior, START, 40.0, 400_000, 0)
    assert cost < 1e-8
    assert degrees_of(theta) == pytest.approx(FIELD, abs=1e-4)
    assert np.exp(theta[[0, 2]]) == pytest.approx([1.3, 0.3], rel=1e-5)
    assert theta[[1, 3]] == pytest.approx([0.6, 2.5], abs=1e-5)
    assert np.exp(theta[N_LAW:]) == pytest.approx(np.exp(truth[N_LAW:]), rel=1e-5)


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
    unit = np.abs(rng.normal(0, 300, (3, 400)))          # each class's vertical field
    bases = np.zeros((3, 3, 3, 400))
    bases[:, 2, 2] = -unit                     # moments along -z give fields along +z
    passes = np.repeat([0, 1], 200)
    s = Signals(np.zeros(400), np.zeros(400), bases, passes, np.array([1.0, 1.0]),
                np.array([1.0, 1.0]), np.array([0, 0]), ("Jet",))
    prior = {"wheel_load_share": 1.0, "wheel_load_ref_kg": 1.0}
    # every moment 1, the field straight down (inclination 90 degrees)
    theta = np.array([0.0, 0.0, 0.0, 0.0, np.pi / 2, 0.0, 0.0])
    pred = unit[0] + unit[1] + unit[2]
    exact = pred * np.where(passes == 0, 1.5, 0.8)
    s = dataclasses.replace(s, low=exact, high=exact)
    assert pass_scales(theta, s, prior, 40.0) == pytest.approx(np.log([1.5, 0.8]), abs=1e-6)
    # held cells (within the deadband of a report): any factor inside explains them
    wide = dataclasses.replace(s, low=pred * 0.5, high=pred * 2.0)
    assert pass_scales(theta, wide, prior, 40.0) == pytest.approx([0.0, 0.0])


def test_pass_scales_per_part_find_a_wheel_and_an_engine_factor():
    """Recordings whose wheels and engines differ from the laws by two known factors per
    pass: the per-part Gauss-Newton finds both; a pass with no engine field keeps its
    engine factor at 0 (the law)."""
    rng = np.random.default_rng(2)
    n = 600
    bases = np.zeros((3, 3, 3, n))
    bases[:, 2] = rng.normal(0, 300, (3, 3, n))          # moments along z, any component
    passes = np.repeat([0, 1, 2], 200)
    bases[2, :, :, passes == 2] = 0.0                    # pass 2: no engine in range
    s = Signals(np.zeros(n), np.zeros(n), bases, passes, np.ones(3), np.ones(3),
                np.zeros(3, int), ("Jet",))
    prior = {"wheel_load_share": 1.0, "wheel_load_ref_kg": 1.0}
    theta = np.array([0.0, 0.0, 0.0, 0.0, np.pi / 2, 0.0, 0.0])
    want = np.log([[1.4, 0.6], [0.7, 2.0], [1.2, 1.0]])
    f = np.exp(want)[passes]
    wheel = -(bases[0, 2] + bases[1, 2])                 # (component, N), the field down
    engine = -bases[2, 2]
    exact = np.linalg.norm(f[:, 0] * wheel + f[:, 1] * engine, axis=0)
    s = dataclasses.replace(s, low=exact, high=exact)
    got = pass_scales(theta, s, prior, 40.0, parts="per_part")
    assert got == pytest.approx(want, abs=1e-6)
    # one factor on every part: recordings 1.3 times the laws' field give ln 1.3 a pass
    whole = 1.3 * np.linalg.norm(wheel + engine, axis=0)
    one = pass_scales(theta, dataclasses.replace(s, low=whole, high=whole), prior, 40.0)
    assert one == pytest.approx(np.full(3, np.log(1.3)), abs=1e-6)


def test_per_part_type_factors_shrink_each_part_alone():
    """Each column of (P, 2) log-factors is shrunk as one column alone would be."""
    types = ["A", "A", "B", "B", "C"]
    b = np.array([[0.1, 0.9], [0.3, 0.5], [-0.2, -0.1], [-0.4, 0.3], [0.5, -0.6]])
    both = type_factors(types, b).set_index("type")
    wheels = type_factors(types, b[:, 0]).set_index("type")
    engines = type_factors(types, b[:, 1]).set_index("type")
    assert both["factor"].to_numpy() == pytest.approx(wheels["factor"].to_numpy())
    assert both["engine_factor"].to_numpy() == pytest.approx(engines["factor"].to_numpy())
    assert both["engine_weight"].to_numpy() == pytest.approx(engines["weight"].to_numpy())
    assert both.attrs["engine_within_var"] == pytest.approx(engines.attrs["within_var"])
    # one column: the engines share the wheels' factor
    assert wheels["engine_factor"].to_numpy() == pytest.approx(wheels["factor"].to_numpy())


def test_a_held_cell_counts_only_outside_the_deadband():
    """The censored residual by hand: a reported cell of 200 nT is exact; a held cell of
    200 nT with a 40 nT deadband holds anything in 160-240 nT."""
    from cavebank.calibrate.fit import censored

    s = Signals(np.array([200.0, 160.0]), np.array([200.0, 240.0]), np.zeros((3, 3, 3, 2)),
                np.array([0, 0]), np.ones(1), np.ones(1), np.zeros(1, int), ("Jet",))
    r = censored(np.array([230.0, 230.0]), s, 40.0)
    assert r[0] == pytest.approx(np.log1p(200 / 40) - np.log1p(230 / 40))
    assert r[1] == 0.0
    assert censored(np.array([100.0, 100.0]), s, 40.0)[1] == pytest.approx(
        np.log1p(160 / 40) - np.log1p(100 / 40))
