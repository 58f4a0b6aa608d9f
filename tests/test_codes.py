"""The byte code of held deviations (cavebank.codes) against its definition."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cavebank import codes


@given(arrays(np.float64, st.integers(1, 50), elements=st.floats(0.0, 100_000.0)),
       arrays(np.bool_, 1))
def test_a_code_reads_back_within_half_a_step(dev, flag):
    active = np.resize(flag, dev.shape) | (dev > 1.0)
    q = codes.encode(dev, active)
    x = codes.log_deviation(q)
    want = np.log1p(dev / 40.0)
    assert q.dtype == np.uint8
    assert np.all(q[~active] == 0) and np.all(q[active] >= 1)
    # within half a step where the code is not lifted to 1 (a deviation under 0.63 nT)
    exact = active & (want * 32 >= 0.5)
    assert np.all(np.abs(x[exact] - want[exact]) <= 0.5 / 32 + 1e-12)


def test_codes_by_hand():
    # 40 nT: ln 2 * 32 = 22.18 -> 22; 4000 nT: ln 101 * 32 = 147.7 -> 148; the cap 255
    q = codes.encode(np.array([40.0, 4000.0, 1e9, 0.1, 500.0]),
                     np.array([True, True, True, True, False]))
    assert q.tolist() == [22, 148, 255, 1, 0]
