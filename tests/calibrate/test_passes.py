"""Passes (cavebank.calibrate.passes): alignment and report cells by hand."""

import numpy as np
import pytest

from cavebank.calibrate.passes import align, aligned, part_class, report_cells


def test_align_finds_the_shift_of_a_shifted_copy():
    rng = np.random.default_rng(0)
    sim = np.where(rng.random((30, 6)) < 0.3, rng.uniform(50, 900, (30, 6)), 0.0)
    recorded = np.zeros((50, 6))
    recorded[12:42] = sim                                  # row 12 holds step 0
    assert align(recorded, sim, 40.0) == 12
    assert np.array_equal(aligned(sim, 50, 12), recorded)
    late = aligned(sim, 10, -25)                           # row r holds step r + 25
    assert np.array_equal(late[:5], sim[25:30]) and not late[5:].any()


def test_report_cells_mark_the_first_row_holding_a_reading():
    # rows every 0.1 s from t0 = 1 s; readings of sensor 0 at 1.0 s and 1.25 s, sensor 1
    # at 0.9 s (before t0: not in this matrix) and 1.5 s (row 5, beyond 4 rows)
    t = np.array([1.0, 0.9, 1.25, 1.5]) * 1e9
    s = np.array([0, 1, 0, 1])
    cells = report_cells(10**9, t.astype(np.int64), s, (4, 2), 0.1)
    want = np.zeros((4, 2), bool)
    want[0, 0] = want[3, 0] = True                         # ceil(0.25 / 0.1) = 3
    assert np.array_equal(cells, want)


def test_part_classes():
    assert [part_class(n) for n in ("main_gear_l0", "body_gear_01", "nose_gear",
                                    "front_axle_r", "engine_3")] == \
        ["main", "main", "nose", "nose", "engine"]
    with pytest.raises(ValueError, match="no moment law"):
        part_class("tail")
