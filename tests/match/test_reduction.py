"""H_red through the bank's coordinates against a pandas transcription of the rule."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.forward import bank
from cavebank.forward.hypotheses import RealHypothesis
from cavebank.match.reduction import BankIndex, Tolerances, UnknownClass


@pytest.fixture(scope="module")
def coords(demo_bank):
    return bank.read_coordinates(demo_bank)


def by_pandas(coords, real, tol):
    """The rule written out on the table: class, direction, speed and angle."""
    keep = np.ones(len(coords), bool)
    if real.object_class is not None:
        classes = [real.object_class] if isinstance(real.object_class, str) \
            else real.object_class
        hit = np.zeros(len(coords), bool)
        for c in classes:
            if c.startswith("arc:"):
                hit |= (coords["arc"] == c[4:]).to_numpy()
            elif c.startswith("cat17:"):
                hit |= (coords["cat17"] == int(c[6:])).to_numpy()
            else:
                hit |= (coords["type"] == c).to_numpy()
        keep &= hit
    if real.direction is not None:
        keep &= (coords["direction"] == real.direction).to_numpy()
    for col, x, t in (("speed", real.speed, tol.speed_mps), ("angle", real.angle, tol.angle_deg)):
        if x is None:
            continue
        gap = np.abs(coords[col].to_numpy() - x)
        grid_gap = np.abs(np.unique(coords[col]) - x)
        keep &= (gap <= t + 1e-9) if (grid_gap <= t + 1e-9).any() else (gap == grid_gap.min())
    return np.flatnonzero(keep)


def classes(coords):
    return st.one_of(
        st.none(), st.sampled_from(sorted(set(coords["type"]))),
        st.sampled_from([f"arc:{a}" for a in sorted(set(coords["arc"]))]),
        st.sampled_from([f"cat17:{c}" for c in sorted(set(coords["cat17"]))]))


@settings(max_examples=200, deadline=None)
@given(data=st.data(), direction=st.sampled_from([None, 1, -1]),
       speed=st.one_of(st.none(), st.floats(0, 15)), angle=st.one_of(st.none(), st.floats(-6, 6)),
       tol=st.builds(Tolerances, st.floats(0, 3), st.floats(0, 4)))
def test_selection_is_the_rule(coords, data, direction, speed, angle, tol):
    cls = data.draw(st.one_of(classes(coords), st.lists(classes(coords).filter(bool),
                                                        min_size=1, max_size=3).map(tuple)))
    real = RealHypothesis(cls, direction, speed, angle)
    got = BankIndex(coords).select(real, tol)
    np.testing.assert_array_equal(got, by_pandas(coords, real, tol))


def test_unknown_parameters_are_wildcards(coords):
    index = BankIndex(coords)
    assert index.select(RealHypothesis(None, None, None, None), Tolerances()).size == len(coords)
    one = index.select(RealHypothesis("A320", 1, 5.0, 0.0), Tolerances(0.1, 0.1))
    # one type, one direction, one speed, one angle: every offset is left
    assert one.size == coords["offset"].nunique()
    # a category stands for all its types
    arc_c = index.select(RealHypothesis("arc:C", None, None, None), Tolerances())
    assert set(coords["type"].iloc[arc_c]) == set(coords.loc[coords["arc"] == "C", "type"])


def test_estimates_beyond_the_grid_take_the_nearest_value(coords):
    index = BankIndex(coords)
    got = index.select(RealHypothesis(None, None, 40.0, None), Tolerances(1.0, 2.0))
    assert set(coords["speed"].iloc[got]) == {coords["speed"].max()}


def test_a_class_the_bank_lacks_selects_nothing_and_a_bad_name_is_an_error(coords):
    assert BankIndex(coords).select(RealHypothesis("arc:Z", None, None, None),
                                    Tolerances()).size == 0
    with pytest.raises(UnknownClass, match="prefix"):
        BankIndex(coords).select(RealHypothesis("wingspan:3", None, None, None), Tolerances())
