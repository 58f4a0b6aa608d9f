"""ST-DBSCAN against scikit-learn's DBSCAN on a precomputed space-time distance, at small
and large sizes, and the fusion rules on hand-built cases."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from sklearn.cluster import DBSCAN

from cavebank.inverse.cluster import st_dbscan
from cavebank.inverse.events import Event, _fuse_clusters, fuse_events
from cavebank.settings import EventFusion


def neighbour_matrix(t, xy, eps1, eps2):
    space = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    return (space <= eps1) & (np.abs(t[:, None] - t[None]) <= eps2)


@st.composite
def points(draw, max_n=60):
    n = draw(st.integers(0, max_n))
    grid = draw(st.sampled_from([0.5, 1.0]))
    t = np.array(draw(st.lists(st.integers(0, 40), min_size=n, max_size=n)), float) / 10
    xy = np.array(draw(st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)),
                                min_size=n, max_size=n)), float).reshape(n, 2) * grid
    return t, xy


@settings(max_examples=300, deadline=None)
@given(p=points(), eps1=st.sampled_from([0.5, 1.0, 1.5, 2.5]),
       eps2=st.sampled_from([0.1, 0.3, 1.0]), min_samples=st.integers(1, 6))
def test_equals_sklearn_on_precomputed_distance(p, eps1, eps2, min_samples):
    t, xy = p
    got = st_dbscan(t, xy, eps1, eps2, min_samples)
    if len(t) == 0:
        assert got.size == 0
        return
    d = np.where(neighbour_matrix(t, xy, eps1, eps2), 0.0, 2.0)
    ref = DBSCAN(eps=1.0, min_samples=min_samples, metric="precomputed").fit(d).labels_
    assert np.array_equal(got, ref)


def test_large_input_keeps_zero_distance_neighbours():
    # 24,000 samples of 40 sensors: one sensor at many times is at zero distance from
    # itself, which the st-dbscan package loses from 20,000 points on
    rng = np.random.default_rng(7)
    n = 24_000
    sensor = rng.integers(0, 40, n)
    xy = np.column_stack([sensor % 8, sensor // 8]).astype(float)
    t = np.sort(rng.uniform(0, 600, n))
    eps1, eps2, ms = 1.0, 0.25, 5
    got = st_dbscan(t, xy, eps1, eps2, ms)
    # the reference graph, brute force in blocks, as scikit-learn's sparse precomputed input
    # (t is sorted: a block of rows only meets columns within eps2 of its time range)
    rows, cols = [], []
    for a in range(0, n, 500):
        b = min(a + 500, n)
        lo, hi = np.searchsorted(t, t[a] - 1.0), np.searchsorted(t, t[b - 1] + 1.0)
        blk = neighbour_matrix_block(t, xy, a, b, lo, hi, eps1, eps2)
        r, c = np.nonzero(blk)
        rows.append(r + a)
        cols.append(c + lo)
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = csr_matrix((np.full(r.size, 0.5), (r, c)), shape=(n, n))
    graph.sort_indices()
    ref = DBSCAN(eps=1.0, min_samples=ms, metric="precomputed").fit(graph).labels_
    assert (ref >= 0).sum() > n // 4 and ref.max() > 10     # the case is not trivial
    assert np.array_equal(got, ref)


def neighbour_matrix_block(t, xy, a, b, lo, hi, eps1, eps2):
    space = np.linalg.norm(xy[a:b, None] - xy[None, lo:hi], axis=2)
    return (space <= eps1) & (np.abs(t[a:b, None] - t[None, lo:hi]) <= eps2)


def test_by_hand():
    # three samples of one sensor 0.1 s apart form a cluster (zero distance); a far one is
    # noise
    t = np.array([0.0, 0.1, 0.2, 0.1])
    xy = np.array([[0, 0], [0, 0], [0, 0], [9, 9]], float)
    assert st_dbscan(t, xy, 1.0, 0.15, 3).tolist() == [0, 0, 0, -1]


def test_cluster_fusion_by_hand():
    t = np.array([0.0, 1.0, 1.5, 3.0, 10.0, 11.0, 0.5])
    labels = np.array([0, 0, 1, 1, 2, 2, -1])
    groups = _fuse_clusters(t, labels, gap_s=2.0)
    assert [g.tolist() for g in groups] == [[0, 1, 2, 3], [4, 5]]   # noise dropped


FUSION = EventFusion(cluster_gap_s=2.0, event_gap_s=75.0, edge_window_s=2.0,
                     fragment_gap_s=30.0)


@pytest.mark.parametrize("shared,fused", [(True, True), (False, False)])
def test_event_fusion_by_hand(shared, fused):
    s = 10**9
    time = np.array([0, 5 * s, 10 * s, 40 * s, 45 * s], dtype=np.int64)
    sensor = np.array([1, 2, 3, 3 if shared else 9, 4])
    a = Event(0, 10 * s, np.array([0, 1, 2]))
    b = Event(40 * s, 45 * s, np.array([3, 4]))
    crossing = np.ones(10, bool)             # every sensor on the perpendicular line
    out = fuse_events([a, b], time, sensor, FUSION, crossing)
    assert len(out) == (1 if fused else 2)
    if fused:
        assert (out[0].t_start, out[0].t_end) == (0, 45 * s)


# sensors 0-4 along the guiding line, 5-9 on the perpendicular line
CROSSING = np.arange(10) >= 5


@pytest.mark.parametrize("gap_s,fragment_first,fused", [
    (29.0, False, True), (29.0, True, True), (31.0, False, False), (31.0, True, False),
    (-2.0, False, True)])
def test_fragment_fusion_by_hand(gap_s, fragment_first, fused):
    """A pass (perpendicular-line samples) and a fragment (along-line samples only, no
    sensor shared at the edges) fuse when at most fragment_gap_s apart, on either side."""
    s = 10**9
    first_end = 10 * s
    second_start = first_end + int(gap_s * s)
    time = np.array([0, 5 * s, first_end, second_start, second_start + 2 * s], np.int64)
    # the pass: sensors 6, 7, 8; the fragment: 0, 1 (no sensor shared at the edges)
    sensor = np.array([0, 1, 1, 6, 7] if fragment_first else [6, 7, 8, 0, 1])
    a = Event(0, first_end, np.array([0, 1, 2]))
    b = Event(second_start, second_start + 2 * s, np.array([3, 4]))
    out = fuse_events([a, b], time, sensor, FUSION, CROSSING)
    assert len(out) == (1 if fused else 2)
    if fused:
        assert (out[0].t_start, out[0].t_end) == (0, max(first_end, second_start + 2 * s))
        assert out[0].points.tolist() == [0, 1, 2, 3, 4]


def test_two_passes_never_fuse_as_fragments():
    """Two events that both cross the perpendicular line stay apart however near, unless
    they share an edge sensor (a stop); two fragments fuse with each other."""
    s = 10**9
    time = np.array([0, 1 * s, 3 * s, 4 * s], np.int64)
    a, b = Event(0, 1 * s, np.array([0, 1])), Event(3 * s, 4 * s, np.array([2, 3]))
    passes = fuse_events([a, b], time, np.array([5, 6, 8, 9]), FUSION, CROSSING)
    fragments = fuse_events([a, b], time, np.array([0, 1, 3, 4]), FUSION, CROSSING)
    assert len(passes) == 2 and len(fragments) == 1


def test_fragment_gap_longer_than_the_live_wait_refused():
    with pytest.raises(ValueError, match="fragment_gap_s"):
        EventFusion(cluster_gap_s=2.0, event_gap_s=20.0, edge_window_s=2.0,
                    fragment_gap_s=30.0)
