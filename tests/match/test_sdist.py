"""sdist against a brute-force transcription of the paper's equations, and the fast
kernel against sdist."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cavebank.bits import pack
from cavebank.match import matching
from cavebank.match.sdist import SimulationSet, sdist, sdist_many
from cavebank.scene.field import line_columns


def brute_force(e, s):
    """The paper, loop by loop: Hamming matrix, transpose if the event is longer, the
    minimum over full-length diagonals of the diagonal sum."""
    h = [[sum(int(a != b) for a, b in zip(ei, sj, strict=True)) for sj in s] for ei in e]
    if len(e) > len(s):
        h = [list(col) for col in zip(*h, strict=True)] if h else []
    n_short = min(len(e), len(s))
    n_long = max(len(e), len(s))
    if n_short == 0:
        return 0
    return min(sum(h[i][i + o] for i in range(n_short)) for o in range(n_long - n_short + 1))


def matrices(n_sensors):
    return st.one_of(
        arrays(np.bool_, st.tuples(st.integers(0, 12), st.just(n_sensors))),
        st.integers(0, 12).map(lambda n: np.zeros((n, n_sensors), bool)),
        st.integers(0, 12).map(lambda n: np.ones((n, n_sensors), bool)))


@st.composite
def pair(draw):
    n = draw(st.sampled_from([1, 3, 64, 65, 121, 130]))
    return draw(matrices(n)), draw(matrices(n))


@settings(max_examples=300, deadline=None)
@given(pair())
def test_sdist_is_the_papers_definition(p):
    e, s = p
    assert sdist(e, s) == brute_force(e.tolist(), s.tolist())


@settings(max_examples=300, deadline=None)
@given(p=pair(), more=st.lists(st.integers(0, 15), max_size=6), seed=st.integers(0, 99),
       kernel=st.sampled_from(["runs", "bits", "torch"]),
       min_overlap=st.one_of(st.none(), st.integers(1, 14)))
def test_kernels_equal_sdist(p, more, seed, kernel, min_overlap):
    e, s = p
    rng = np.random.default_rng(seed)
    sims = [s] + [rng.random((n, e.shape[1])) < 0.3 for n in more]
    assert sdist_many(e, sims, kernel, min_overlap).tolist() == \
        [sdist(e, x, min_overlap) for x in sims]


def brute_force_partial(e, s, m):
    """Partial matching loop by loop: every shift of the shorter matrix against the longer
    one with at least m facing rows; rows facing nothing count their own ones."""
    short, long = (e, s) if len(e) <= len(s) else (s, e)
    if not short:
        return 0
    best = None
    for o in range(-len(short), len(long) + 1):
        facing = [i for i in range(len(short)) if 0 <= i + o < len(long)]
        if len(facing) < min(m, len(short)):
            continue
        total = sum(sum(int(a != b) for a, b in zip(short[i], long[i + o], strict=True))
                    if i in facing else sum(short[i]) for i in range(len(short)))
        best = total if best is None else min(best, total)
    return best


@settings(max_examples=200, deadline=None)
@given(pair(), st.integers(1, 14))
def test_partial_matching_is_its_rule(p, m):
    e, s = p
    assert sdist(e, s, m) == brute_force_partial(e.tolist(), s.tolist(), m)
    assert sdist(e, s, m) <= sdist(e, s)
    assert sdist(e, s, max(len(e), len(s), 1)) == sdist(e, s)


@settings(max_examples=50, deadline=None)
@given(lengths=st.lists(st.integers(0, 20), min_size=1, max_size=8), seed=st.integers(0, 99),
       n=st.sampled_from([3, 121]))
def test_a_bank_block_prepares_like_its_matrices(lengths, seed, n):
    rng = np.random.default_rng(seed)
    mats = [rng.random((k, n)) < 0.2 for k in lengths]
    width = max(lengths)
    n_bytes = 8 * -(-n // 64)
    padded = np.zeros((len(mats), width, n_bytes), np.uint8)
    for i, m in enumerate(mats):
        padded[i, :len(m)] = pack(m, n_bytes)
    block = SimulationSet.from_padded(padded, np.array(lengths), n)
    for i, m in enumerate(mats):
        np.testing.assert_array_equal(block.matrix(i), m)
    event = rng.random((7, n)) < 0.2
    which = rng.permutation(len(mats))[:max(1, len(mats) // 2)]
    for kernel in ("runs", "bits", "torch"):
        assert sdist_many(event, block, kernel).tolist() == [sdist(event, m) for m in mats]
        assert sdist_many(event, block, kernel, which=which).tolist() == \
            [sdist(event, mats[k]) for k in which]


@settings(max_examples=50, deadline=None)
@given(lengths=st.lists(st.integers(0, 20), min_size=2, max_size=9), cut=st.integers(1, 8),
       seed=st.integers(0, 99))
def test_sets_of_consecutive_parts_concatenate_to_the_set_of_all(lengths, cut, seed):
    """A bank block's set made of its chunks' sets, one after another, is the set of the
    whole block: every array equal, and so every sdist."""
    rng = np.random.default_rng(seed)
    n = 70
    mats = [rng.random((k, n)) < 0.2 for k in lengths]
    cut = min(cut, len(mats) - 1)
    whole = SimulationSet.from_matrices(mats, n)
    joined = SimulationSet.concat([SimulationSet.from_matrices(mats[:cut], n),
                                   SimulationSet.from_matrices(mats[cut:], n)])
    for name in ("words", "offsets", "lengths", "run_sensor", "run_start", "run_stop",
                 "run_offset", "prefix", "prefix_offset"):
        np.testing.assert_array_equal(getattr(joined, name), getattr(whole, name), name)
    event = rng.random((6, n)) < 0.2
    assert sdist_many(event, joined).tolist() == [sdist(event, m) for m in mats]


def test_real_crossings_have_few_runs(demo_bank):
    """The structure the runs kernel relies on: a simulated crossing's sensors are
    active in one or a few runs of rows."""
    from cavebank.forward.bank import activation, open_bank
    ds = open_bank(demo_bank)
    idx = np.flatnonzero(ds["n_rows"].values > 0)[::25]
    block = SimulationSet.from_matrices([activation(ds, int(i)) for i in idx],
                                        ds.sizes["sensor"])
    per_sensor = np.diff(block.run_offset) / np.maximum(
        [np.unique(block.run_sensor[a:b]).size for a, b in
         zip(block.run_offset[:-1], block.run_offset[1:], strict=True)], 1)
    assert np.median(per_sensor) <= 3


def test_by_hand():
    e = np.array([[1, 0], [0, 1]], bool)
    s = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], bool)
    # offsets 0, 1, 2 give 1 + 2, 0 + 0, 1 + 1: the event sits at offset 1
    assert sdist(e, s) == 0 and sdist(s, e) == 0
    assert sdist(np.array([[1, 1]], bool), s) == 0
    assert sdist(np.array([[0, 0]], bool), np.array([[1, 1], [1, 0]], bool)) == 1
    assert sdist_many(e, []).size == 0


def test_shapes_must_agree():
    with pytest.raises(ValueError, match="different sensors"):
        sdist(np.zeros((2, 3), bool), np.zeros((2, 4), bool))
    with pytest.raises(ValueError, match="different sensors"):
        sdist_many(np.zeros((2, 3), bool), [np.zeros((2, 4), bool)])
    with pytest.raises(ValueError, match="unknown kernel"):
        sdist_many(np.zeros((2, 3), bool), [np.zeros((2, 3), bool)], kernel="fft")
    with pytest.raises(ValueError, match="min_overlap"):
        sdist(np.zeros((2, 3), bool), np.zeros((2, 3), bool), min_overlap=0)


@settings(max_examples=40, deadline=None)
@given(rows=st.integers(0, 6), sensors=st.integers(1, 130), seed=st.integers(0, 2**16))
def test_masked_bank_bits_are_the_packed_masked_matrices(rows, sensors, seed):
    rng = np.random.default_rng(seed)
    matrix = rng.random((rows, sensors)) < 0.5
    columns = rng.random(sensors) < 0.5
    bits = pack(matrix, -(-sensors // 64) * 8)[None]
    expected = np.packbits(matrix & columns, axis=1, bitorder="little")
    got = matching.masked_bits(bits, columns)[0]
    assert np.array_equal(got[:, :expected.shape[1]], expected)
    assert not got[:, expected.shape[1]:].any()
    assert np.array_equal(matching.masked(matrix, columns), matrix & columns)


def test_line_columns_name_the_missing_line(paper):
    assert line_columns(paper, None) is None
    assert line_columns(paper, ["perpendicular"]).sum() == 53
    with pytest.raises(ValueError, match="no bus line 'diagonal'"):
        line_columns(paper, ["diagonal"])
