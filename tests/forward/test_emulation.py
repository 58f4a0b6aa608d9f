"""Detection emulation (cavebank.forward.emulation) against a case worked by hand and its
literal reference."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.forward.emulation import (
    ReportingModel,
    deviation_literal,
    emulate,
    emulate_deviation,
    emulate_literal,
    noise,
)


def test_deadband_reports_zscore_and_hold_by_hand():
    # lag 2, threshold 3, influence 0.5, no noise, 1 nT per unit, deadband 10 nT.
    m = ReportingModel(nT_per_unit=1.0, deadband_nT=10.0, noise_nT=0.0, lag=2,
                       threshold=3.0, influence=0.5)
    sig = np.zeros((9, 2))
    sig[:, 0] = [0, 5, 15, 30, 30, 18, 5, 0, 0]     # sensor 0; sensor 1 reads its baseline
    eps = np.zeros((2 + 9, 2, 3), np.float32)
    # Reports (moved > 10 nT from the last, which starts at the quiet 0): steps 2 (15),
    # 3 (30), 5 (18), 6 (5). z-score over y = [0, 0, 15, 30, 18, 5]:
    #   i=2: mean 0, std 0 -> 15 signals +1, filtered 7.5 -> window [0, 7.5]: 3.75 +- 3.75
    #   i=3: |30 - 3.75| > 11.25 -> +1, filtered 18.75 -> [7.5, 18.75]: 13.125 +- 5.625
    #   i=4: |18 - 13.125| < 16.875 -> 0, filtered 18 -> [18.75, 18]: 18.375 +- 0.375
    #   i=5: 5 < 18.375 - 1.125 -> -1 (below the band: not activated)
    # Step 2 holds to step 3, step 3 to step 5 (steps 3, 4); rows run from the first to
    # the last signalled report (steps 2..3): nothing is held past it.
    expected = np.array([[True, False], [True, False]])
    # levels: the held report's deviation, 15 then 30 nT; above 20 nT only step 3
    coded = np.array([[True, False, False, False], [True, False, True, False]])
    for run in (emulate, emulate_literal):
        assert np.array_equal(run(sig, eps, m), expected)
        assert np.array_equal(run(sig, eps, m, (20.0,)), coded)
    # the held deviation of the activated cells: 15 nT, then 30 nT; sensor 1 quiet
    for run in (emulate_deviation, deviation_literal):
        assert np.array_equal(run(sig, eps, m), [[15.0, 0.0], [30.0, 0.0]])


def test_nothing_above_the_deadband_gives_no_rows():
    m = ReportingModel(1000.0, 40.0, 3.0, 10, 3.0, 0.3)
    sig = np.full((20, 3), 0.01)                          # 10 nT: within the deadband
    eps = noise(np.random.default_rng(0), 20, 3, m)
    assert emulate(sig, eps, m).shape == (0, 3)
    assert emulate(sig, eps, m, (100.0, 200.0)).shape == (0, 9)


def test_a_stronger_source_activates_a_sensor_that_a_weak_one_leaves_quiet():
    m = ReportingModel(1000.0, 40.0, 0.0, 10, 3.0, 0.3)
    bump = np.exp(-0.5 * ((np.arange(40) - 20) / 4.0) ** 2)[:, None]
    eps = np.zeros((50, 1, 3), np.float32)
    assert emulate(0.03 * bump, eps, m).shape[0] == 0      # peak 30 nT
    assert emulate(0.3 * bump, eps, m).any()               # peak 300 nT


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 60), sensors=st.integers(1, 5), seed=st.integers(0, 2**16),
       scale=st.floats(0.0, 3.0), lag=st.integers(1, 12), threshold=st.floats(0.5, 5.0),
       influence=st.floats(0.0, 1.0), sd=st.sampled_from([0.0, 3.0, 20.0]))
def test_compiled_equals_literal(n, sensors, seed, scale, lag, threshold, influence, sd):
    rng = np.random.default_rng(seed)
    sig = scale * rng.random((n, sensors)) ** 3
    m = ReportingModel(400.0, 40.0, sd, lag, threshold, influence)
    eps = noise(rng, n, sensors, m)
    assert np.array_equal(emulate(sig, eps, m), emulate_literal(sig, eps, m))
    levels = (60.0, 150.0, 500.0)
    assert np.array_equal(emulate(sig, eps, m, levels),
                          emulate_literal(sig, eps, m, levels))


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 60), sensors=st.integers(1, 5), seed=st.integers(0, 2**16),
       scale=st.floats(0.0, 3.0), lag=st.integers(1, 12), threshold=st.floats(0.5, 5.0),
       influence=st.floats(0.0, 1.0), sd=st.sampled_from([0.0, 3.0, 20.0]))
def test_deviation_is_literal_and_nonzero_on_the_ones_only(n, sensors, seed, scale, lag,
                                                            threshold, influence, sd):
    rng = np.random.default_rng(seed)
    sig = scale * rng.random((n, sensors)) ** 3
    m = ReportingModel(400.0, 40.0, sd, lag, threshold, influence)
    eps = noise(rng, n, sensors, m)
    dev = emulate_deviation(sig, eps, m)
    assert np.array_equal(dev, deviation_literal(sig, eps, m))
    assert np.array_equal(dev > 0, emulate(sig, eps, m))
