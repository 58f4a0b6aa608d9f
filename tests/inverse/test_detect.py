"""Detection: segmentation of activated samples into events, and the held states of
B(E) by hand."""

import numpy as np

from cavebank.inverse.detect import event_deviation, event_matrix, segment_events


def test_segmentation_by_hand():
    t = (np.array([0.0, 0.5, 1.0, 5.0, 5.2, 9.0]) * 1e9).astype(np.int64)
    assert segment_events(t, 1.5) == [(0, 3), (3, 5), (5, 6)]
    assert segment_events(t, 10.0) == [(0, 6)]
    assert segment_events(np.zeros(0, np.int64), 1.0) == []


def test_event_matrix_holds_states_between_samples():
    ns = 10**8  # 0.1 s
    time = np.array([0, 2 * ns, 35 * ns // 10, 6 * ns], dtype=np.int64)
    sensor = np.array([0, 1, 0, 1])
    active = np.array([True, True, False, True])
    b = event_matrix(0, 6 * ns, time, sensor, active, 3, 0.1)
    assert b.shape == (7, 3)
    # sensor 0: active from t = 0 until its sample at 0.35 s -> rows 0..3
    assert b[:, 0].tolist() == [1, 1, 1, 1, 0, 0, 0]
    # sensor 1: active from 0.2 s on (its later sample is active too)
    assert b[:, 1].tolist() == [0, 0, 1, 1, 1, 1, 1]
    assert not b[:, 2].any()
    dev = np.array([10.0, 20.0, 30.0, 40.0])
    d = event_deviation(0, 6 * ns, time, sensor, dev, 3, 0.1)
    # each cell holds its sensor's latest reading's deviation, 0 before the first
    assert d[:, 0].tolist() == [10, 10, 10, 10, 30, 30, 30]
    assert d[:, 1].tolist() == [0, 0, 20, 20, 20, 20, 40]
    assert not d[:, 2].any()
