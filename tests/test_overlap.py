"""Normalised scores (cavebank.overlap) against cases worked by hand, their
literal definitions, and the property the scores exist for: a nearly empty simulation
never beats the true object's, where sdist lets it."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.match.sdist import sdist
from cavebank.overlap import (
    SCORES,
    CellSet,
    log_deviation,
    overlap_literal,
    overlap_many,
    score_literal,
    score_many,
)


def test_binary_scores_by_hand():
    # event: 3 rows; simulation: its last two rows plus one stray one
    e = np.array([[1, 0, 0], [1, 1, 0], [0, 1, 1]], bool)
    s = np.array([[1, 1, 0], [0, 1, 1], [0, 0, 1]], bool)
    # best shift: s row 0 on e row 1 -> 4 common ones; |e| = 5, |s| = 5
    assert overlap_literal(e, s) == 4.0
    assert score_literal("tanimoto", e, s) == pytest.approx(1 - 4 / 6)
    assert score_literal("dice", e, s) == pytest.approx(1 - 8 / 10)
    for kind, want in (("tanimoto", 1 - 4 / 6), ("dice", 0.2)):
        assert score_many(kind, e, [s])[0] == pytest.approx(want)


def test_signal_score_by_hand():
    # one sensor: x = [1, 2] against [2, 4] (twice the amplitude), aligned
    a, b = np.array([[1.0], [2.0]]), np.array([[2.0], [4.0]])
    # C* = 1*2 + 2*4 = 10; ||a||^2 = 5, ||b||^2 = 20 -> 1 - 20 / 25
    assert score_literal("signal", a, b) == pytest.approx(0.2)
    assert score_many("signal", a, [b, a])[0] == pytest.approx(0.2)
    assert score_many("signal", a, [b, a])[1] == pytest.approx(0.0)


def test_log_deviation_axis():
    assert np.allclose(log_deviation(np.array([0.0, 40.0, 120.0]), 40.0),
                       [0.0, np.log(2.0), np.log(4.0)])
    with pytest.raises(ValueError, match="scale_nT"):
        log_deviation(np.ones(2), 0.0)


def test_empty_matrices():
    e = np.ones((3, 2), bool)
    empty = np.zeros((0, 2), bool)
    for kind in SCORES:
        assert score_many(kind, e, [empty])[0] == 1.0
        assert score_literal(kind, e, empty) == 1.0
        assert score_many(kind, empty, [empty])[0] == 0.0
    with pytest.raises(ValueError, match="unknown score"):
        score_many("cosine", e, [e])


def test_binary_scores_refuse_levels():
    cells = CellSet.from_matrices([np.full((2, 2), 3.0)], 2)
    with pytest.raises(ValueError, match="binary"):
        score_many("dice", np.ones((2, 2)), cells)


matrices = st.integers(0, 9).flatmap(
    lambda n: st.lists(st.lists(st.sampled_from([0.0, 0.0, 1.0, 2.5, 7.0]), min_size=4,
                                max_size=4), min_size=n, max_size=n))


@settings(max_examples=150, deadline=None)
@given(a=matrices, bs=st.lists(matrices, min_size=1, max_size=4))
def test_compiled_equals_the_definition(a, bs):
    a = np.array(a, float).reshape(-1, 4)
    bs = [np.array(b, float).reshape(-1, 4) for b in bs]
    cells = CellSet.from_matrices(bs, 4)
    assert np.allclose(overlap_many(a, cells), [overlap_literal(a, b) for b in bs])
    for kind in SCORES:
        got = score_many(kind, a, cells if kind == "signal" else bs)
        assert np.allclose(got, [score_literal(kind, a, b) for b in bs], atol=1e-12)
        assert np.all((got >= -1e-12) & (got <= 1 + 1e-12))
    # a subset of the simulations gives their scores
    which = np.arange(len(bs))[::2]
    assert np.allclose(score_many("signal", a, cells, which),
                       score_many("signal", a, cells)[which])


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**16), n_rows=st.integers(8, 40), flips=st.floats(0.0, 0.1),
       shift=st.integers(0, 5), keep=st.floats(0.0, 0.25))
def test_a_nearly_empty_simulation_never_ranks_above_the_true_objects(seed, n_rows, flips,
                                                                      shift, keep):
    """The event is the true object's simulation with up to 10 % of its cells flipped,
    seen shifted in time; the nearly empty simulation keeps at most a quarter of the
    true ones, all of them where the event has its ones (the best a sparse matrix can
    do). Every normalised score ranks the true object first."""
    rng = np.random.default_rng(seed)
    true = rng.random((n_rows, 12)) < 0.3
    true[n_rows // 2, 0] = True                           # at least one one
    noisy = true ^ (rng.random(true.shape) < flips * true.mean())
    event = np.concatenate([np.zeros((shift, 12), bool), noisy])
    if not event.any():
        return
    on = np.argwhere(true & noisy)
    sparse = np.zeros_like(true)
    if on.size:
        pick = on[rng.random(len(on)) < keep]
        sparse[pick[:, 0], pick[:, 1]] = True
    if sparse.sum() > true.sum() / 4:
        return
    dev = {"true": np.where(true, 200.0, 0.0), "sparse": np.where(sparse, 200.0, 0.0)}
    ev = log_deviation(np.where(event, 200.0, 0.0), 40.0)
    for kind in ("tanimoto", "dice"):
        d_true, d_sparse = score_many(kind, event, [true, sparse])
        assert d_true < d_sparse, kind
    d_true, d_sparse = score_many("signal", ev, [log_deviation(dev["true"], 40.0),
                                                 log_deviation(dev["sparse"], 40.0)])
    assert d_true < d_sparse


def test_sdist_prefers_the_nearly_empty_simulation_where_the_scores_do_not():
    """The failure the normalised scores remove: one row of the event, alone, sits at
    sdist 0 (its window ignores the rest), below the true object's noisy simulation."""
    rng = np.random.default_rng(4)
    event = rng.random((30, 10)) < 0.3
    true = event.copy()
    true[5, :3] = ~true[5, :3]                             # three cells off
    one_row = event[10:11]
    assert sdist(event, one_row) == 0 < sdist(event, true)
    for kind in ("tanimoto", "dice"):
        d_true, d_row = score_many(kind, event, [true, one_row])
        assert d_true < d_row


@settings(max_examples=60, deadline=None)
@given(gain=st.floats(1.05, 20.0), seed=st.integers(0, 1000))
def test_the_signal_score_grows_with_an_amplitude_error(gain, seed):
    """Right shape, wrong amplitude: the signal score is 0 at the true amplitude and
    grows with the error (in the log-deviation's units); the binary scores cannot see
    it."""
    rng = np.random.default_rng(seed)
    dev = np.where(rng.random((20, 8)) < 0.3, rng.uniform(50, 2000, (20, 8)), 0.0)
    dev[0, 0] = 300.0
    x = log_deviation(dev, 40.0)
    d = score_many("signal", x, [x, log_deviation(dev * gain, 40.0),
                                 log_deviation(dev * gain ** 2, 40.0)])
    assert d[0] == pytest.approx(0.0, abs=1e-12)
    assert 0 < d[1] < d[2]
    assert score_many("tanimoto", dev > 0, [dev * gain > 0])[0] == 0.0


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 6), st.integers(1, 12), st.integers(1, 5), st.integers(0, 2**16))
def test_cells_of_padded_matrices_equal_those_of_each(n, max_rows, n_sensors, seed):
    """CellSet.from_padded over (n, max_rows, sensors) codes, rows past n_rows zero,
    equals from_matrices of each matrix cut to its rows and decoded."""
    rng = np.random.default_rng(seed)
    n_rows = rng.integers(0, max_rows + 1, n)
    codes = (rng.random((n, max_rows, n_sensors)) < 0.4) * rng.integers(1, 255, (n, max_rows,
                                                                                n_sensors))
    codes = codes.astype(np.uint8)
    codes[np.arange(max_rows)[None, :] >= n_rows[:, None]] = 0

    def decode(q):
        return q / 32.0

    got = CellSet.from_padded(codes, n_rows, decode)
    want = CellSet.from_matrices([decode(codes[k, :n_rows[k]]) for k in range(n)], n_sensors)
    assert_same_cells(got, want)
    # some matrices, in any order, on some sensors: those matrices cut to those sensors
    which = rng.permutation(n)[:rng.integers(0, n + 1)]
    columns = np.flatnonzero(rng.random(n_sensors) < 0.6)
    got = CellSet.from_padded(codes, n_rows, decode, which=which, columns=columns)
    want = CellSet.from_matrices([decode(codes[k, :n_rows[k]][:, columns]) for k in which],
                                 columns.size)
    assert_same_cells(got, want)
    # taken back out of a set, and sets joined: the same cells
    all_cells = CellSet.from_padded(codes, n_rows, decode, columns=columns)
    assert_same_cells(all_cells.take(which), want)
    half = which.size // 2
    assert_same_cells(CellSet.concat([all_cells.take(which[:half]),
                                      all_cells.take(which[half:])]), want)


def assert_same_cells(got: CellSet, want: CellSet) -> None:
    for name in ("row", "value", "start", "n_rows", "square", "total"):
        np.testing.assert_allclose(getattr(got, name), getattr(want, name), err_msg=name)
        assert getattr(got, name).shape == getattr(want, name).shape, name
