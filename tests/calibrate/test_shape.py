"""Each type's shape (cavebank.calibrate.shape): the search finds a known shape on the
recordings of a forward model that has it, keeps the rules where they are the truth,
and the leave-one-out acceptance is the hand-computed one."""

import dataclasses
import datetime as dt

import numpy as np
import pytest
import yaml

from cavebank.calibrate.fit import N_LAW, Selection, reach_objects, unit_magnetics, unit_objects
from cavebank.calibrate.passes import Pass
from cavebank.calibrate.shape import fit_shapes, leave_one_out, section_of, type_geometry
from cavebank.forward.bank import sensor_model
from cavebank.forward.hypotheses import load_space
from cavebank.forward.simulate import Motion, unit_signal
from cavebank.scene.field import load_layout
from cavebank.scene.objects import CATALOG, load_objects
from cavebank.settings import RankingShapes, TypeGeometrySearch

GEOMETRY = CATALOG / "geometry.yaml"
TRUTH = {"moment_per_wheel": 1.3, "wheel_load_exponent": 0.6, "nose_moment_per_wheel": 0.3,
         "engine_moment_2m": {"Jet": 6.0, "Turboprop": 12.0, "Diesel": 15.0, "Petrol": 10.0},
         "engine_diameter_exponent": 2.5, "gear_height_m": 0.6}
FIELD = (58.0, 12.0)
# the A320's own shape: a point of the search's first round (u, v, w) = (-0.2, 0.2, 1.0)
SHAPE = section_of((-0.2, 0.2, 1.0, 0.0, 0.0, 0.0), TRUTH["gear_height_m"])
SEARCH = TypeGeometrySearch(method="passes", min_passes=3, rounds=2, log_step=0.2,
                            engine_step_m=1.0, engine_height_log_step=0.2,
                            engine_lateral_log_step=0.1, workers=1,
                            ranking=RankingShapes(events=10, seed=0, min_events=2, top=3,
                                                  objective="hits", thieves=0,
                                                  lines=None, folds=2))


def test_leave_one_out_by_hand():
    """Candidates (rules, a noisy one, a steady one) over three passes: passes 0 and 1
    are each scored at the steady candidate (0.5 less than the rules), pass 2 at the
    noisy one that the others favour (4 more): -3 in all."""
    costs = np.array([[1.0, 1.0, 1.0], [0.0, 0.0, 5.0], [0.5, 0.5, 0.5]])
    assert leave_one_out(costs, 0) == pytest.approx(0.5 + 0.5 - 4.0)
    assert leave_one_out(costs[[0, 2]], 0) == pytest.approx(1.5)


@pytest.fixture(scope="module")
def searched():
    """Noise-free recordings of A320s built in ``SHAPE`` (each with a moment factor of
    its own) and B738s at the rules, under known laws; the search with those laws."""
    objects = load_objects()
    space = load_space(CATALOG / "spaces" / "default.yaml", objects)
    layout, model = load_layout(space.layout), sensor_model(space)
    model = dataclasses.replace(model, gear_height=TRUTH["gear_height_m"], earth_field=FIELD,
                                detection_range=40.0)
    true = load_objects(magnetics=TRUTH, type_geometry={"A320": SHAPE})
    rng = np.random.default_rng(0)
    passes, first, shifts = [], [], []
    for i in range(10):
        t = "A320" if i < 5 else "B738"
        m = Motion(1 if i % 2 else -1, float(rng.uniform(3, 8)), float(rng.normal(0, 1.5)),
                   float(rng.normal(0, 0.5)), space.start_position)
        k_lo, sig = unit_signal(true[t], layout, m, model)
        lead = int(rng.integers(5, 30))
        rec = float(np.exp(rng.normal(0, 0.3))) * model.reporting.nT_per_unit * sig
        rec = np.concatenate([np.zeros((lead, rec.shape[1])), rec, np.zeros((20, rec.shape[1]))])
        passes.append(Pass(f"e{i}", dt.date(2024, 1, 1), t, m, "log", rec, rec > 40.0))
        first.append(k_lo)
        shifts.append(lead)
    selection = Selection(np.array(first), np.array(shifts),
                          [np.arange(layout.n_sensors)] * len(passes),
                          [np.arange(0, p.recorded.shape[0], 2) for p in passes])
    h = TRUTH["gear_height_m"]
    geometry = yaml.safe_load(GEOMETRY.read_text())
    geometry["magnetics"] = unit_magnetics(GEOMETRY, h)
    classes = ("Jet",)
    theta = np.array([np.log(1.3), 0.6, np.log(0.3), 2.5, *np.radians(FIELD), np.log(6.0)])
    assert theta.size == N_LAW + len(classes)
    prior = yaml.safe_load(GEOMETRY.read_text())["magnetics"]
    return fit_shapes(passes, selection, unit_objects(GEOMETRY, h), reach_objects(GEOMETRY),
                      geometry, model, layout, theta, classes, prior, 40.0, SEARCH)


def test_a_known_shape_is_found_and_kept(searched):
    """The A320's height, tyre factor and engine shift are found exactly, with a positive
    leave-one-out gain; the section it writes is what the recordings were built with."""
    a320 = searched.set_index("type").loc["A320"]
    assert bool(a320["accepted"]) and a320["loo_gain"] > 0
    assert a320["cost_best"] == pytest.approx(0.0, abs=1e-6)
    assert a320["cost_rules"] > 1.0
    assert type_geometry(searched) == {"A320": pytest.approx(SHAPE)}


def test_the_rules_stay_where_they_are_true(searched):
    """The B738s were built by the rules: the search ends there and keeps them."""
    b738 = searched.set_index("type").loc["B738"]
    assert not bool(b738["accepted"])
    assert (b738["gear_height_m"], b738["tyre_factor"], b738["engine_shift_m"]) == (
        TRUTH["gear_height_m"], 1.0, 0.0)
    assert b738["cost_rules"] == pytest.approx(0.0, abs=1e-6)
