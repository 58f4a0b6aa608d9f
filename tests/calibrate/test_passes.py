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


@pytest.mark.parametrize("t", ["A320", "B77W", "C208"])
def test_unit_bases_of_some_sensors_are_those_columns_of_the_whole_layout(objects, paper, t):
    """What the calibration's cells take (the selected sensors only) is the whole
    layout's unit fields in those columns, exactly: steps outside the subset's window
    hold nothing in those columns."""
    import dataclasses

    from cavebank.calibrate.passes import unit_bases
    from cavebank.forward.emulation import ReportingModel
    from cavebank.forward.simulate import Motion, SensorModel

    model = SensorModel(detection_range=6.0, noise_level=0.0, earth_field=(64.0, 8.0),
                        reporting=ReportingModel(1400.0, 40.0, 3.0, 10, 3.0, 0.3))
    motion = Motion(1, 5.0, 1.5, 0.4, 120.0)
    obj = objects[t]
    far = dataclasses.replace(obj, parts=tuple(dataclasses.replace(p, moment=3 * p.moment)
                                               for p in obj.parts))
    k0, whole = unit_bases(obj, paper, motion, model, 1400.0, far)
    some = np.flatnonzero(paper.line == "perpendicular")[::3]
    k1, part = unit_bases(obj, paper.subset(some), motion, model, 1400.0, far)
    assert part.shape[3] == some.size and part.shape[2] > 0
    lo = k1 - k0
    assert np.array_equal(whole[:, :, lo:lo + part.shape[2]][:, :, :, some], part)
    outside = np.ones(whole.shape[2], bool)
    outside[lo:lo + part.shape[2]] = False
    assert not whole[:, :, outside][:, :, :, some].any()
