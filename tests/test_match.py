"""sdist against a brute-force transcription of the paper's equations, and the fast
kernel against sdist."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cavebank.match import sdist, sdist_many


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
       kernel=st.sampled_from(["runs", "bits"]))
def test_kernels_equal_sdist(p, more, seed, kernel):
    e, s = p
    rng = np.random.default_rng(seed)
    sims = [s] + [rng.random((n, e.shape[1])) < 0.3 for n in more]
    assert sdist_many(e, sims, kernel).tolist() == [sdist(e, x) for x in sims]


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
