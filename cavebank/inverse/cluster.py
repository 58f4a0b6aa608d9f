"""ST-DBSCAN (Birant and Kut 2007) with scikit-learn's DBSCAN semantics, and the fusion
of clusters and events that belong to one object.

Two points are neighbours when they lie within ``eps1`` metres in space **and** ``eps2``
seconds in time; a point is a core point when it has at least ``min_samples`` neighbours,
itself included; clusters grow from core points in index order exactly as
``sklearn.cluster.DBSCAN`` does (so labels, including those of border points, are the
same); everything else is noise (-1). Neighbours are found through the time order (a
window of +-eps2) without any n x n matrix, so any size works, and points at zero
distance (one sensor at two times) are neighbours like any other.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _is_neighbour(i: int, j: int, t: np.ndarray, x: np.ndarray, y: np.ndarray,
                  eps1sq: float, eps2: float) -> bool:
    dx = x[j] - x[i]
    dy = y[j] - y[i]
    return abs(t[j] - t[i]) <= eps2 and dx * dx + dy * dy <= eps1sq


@numba.njit(cache=True, nogil=True)
def _neighbours(i, pos, order, lo, hi, t, x, y, eps1sq, eps2):
    """Neighbours of point i (original indices, ascending, as scikit-learn lists them)."""
    cand = order[lo[pos[i]]:hi[pos[i]]]
    keep = np.empty(cand.size, dtype=np.int64)
    n = 0
    for j in cand:
        if _is_neighbour(i, j, t, x, y, eps1sq, eps2):
            keep[n] = j
            n += 1
    return np.sort(keep[:n])


@numba.njit(cache=True, nogil=True)
def _st_dbscan(order, lo, hi, t, x, y, eps1sq, eps2, min_samples):
    n = x.size
    pos = np.empty(n, dtype=np.int64)
    pos[order] = np.arange(n)
    core = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        count = 0
        for j in order[lo[pos[i]]:hi[pos[i]]]:
            if _is_neighbour(i, j, t, x, y, eps1sq, eps2):
                count += 1
        core[i] = count >= min_samples
    # scikit-learn's dbscan_inner: grow clusters from core points in index order, with a
    # stack, labelling border points by the first cluster that reaches them. (The order
    # within one cluster's growth changes no label, so a point is stacked at most once.)
    labels = np.full(n, -1, dtype=np.int64)
    stacked = np.zeros(n, dtype=np.bool_)
    stack = np.empty(n, dtype=np.int64)
    label = 0
    for start in range(n):
        if labels[start] != -1 or not core[start]:
            continue
        top = 0
        i = start
        while True:
            if labels[i] == -1:
                labels[i] = label
                if core[i]:
                    for j in _neighbours(i, pos, order, lo, hi, t, x, y, eps1sq, eps2):
                        if labels[j] == -1 and not stacked[j]:
                            stacked[j] = True
                            stack[top] = j
                            top += 1
            if top == 0:
                break
            top -= 1
            i = stack[top]
        label += 1
    return labels


def st_dbscan(t: np.ndarray, xy: np.ndarray, eps1: float, eps2: float,
              min_samples: int) -> np.ndarray:
    """Cluster space-time points.

    Parameters
    ----------
    t : (n,) float
        Times, seconds.
    xy : (n, 2) float
        Positions, metres.
    eps1 : float
        Spatial neighbourhood radius, metres (inclusive).
    eps2 : float
        Temporal neighbourhood radius, seconds (inclusive).
    min_samples : int
        Neighbours (the point itself included) that make a core point.

    Returns
    -------
    np.ndarray
        int64 labels 0, 1, ... in order of each cluster's first core point; -1 for noise.
    """
    t = np.ascontiguousarray(t, dtype=np.float64)
    xy = np.ascontiguousarray(xy, dtype=np.float64).reshape(-1, 2)
    if t.size == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.argsort(t, kind="stable")
    ts = t[order]
    # candidate windows in time order, a little wider than eps2 against the rounding of
    # t +- eps2; the exact test |t_j - t_i| <= eps2 decides
    tol = 1e-9 * max(1.0, float(eps2), float(np.abs(ts).max()))
    lo = np.searchsorted(ts, ts - eps2 - tol, side="left")
    hi = np.searchsorted(ts, ts + eps2 + tol, side="right")
    return _st_dbscan(order, lo, hi, t, xy[:, 0].copy(), xy[:, 1].copy(), float(eps1) ** 2,
                      float(eps2), int(min_samples))
