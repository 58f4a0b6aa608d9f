"""Time-invariant matching of an event against simulations (the paper's sdist).

For an event B(E) (n_k rows) and a simulation B(D_S) (n_l rows), both over the same
sensors, H[i, j] is the Hamming distance between row i of the event and row j of the
simulation. When the event has more rows, the roles swap (H is transposed), so that the
shorter matrix slides along the longer one; sdist is the smallest sum along a
full-length diagonal (of length min(n_k, n_l)):

    sdist = min over o in 0..|n_l - n_k| of sum_i H'[i, i + o]

with H' the (short x long) Hamming matrix. :func:`sdist` is that definition literally;
:func:`sdist_many` the fast kernels, equal to it on every input:

- ``bits`` (default): bit-packed rows, XOR and popcount of 64-bit words, per diagonal.
- ``runs``: over offsets the diagonal sum is |E| + |S in the window| - 2 C(o)
  with C(o) the overlap of the two matrices' ones summed over sensors; a sensor of a real
  crossing is active in one or a few runs of rows, so C(o) is a sum of the overlaps of
  run pairs, each non-zero only on a few offsets, and the window counts come from prefix
  sums. (Its cost here is finding the runs of every simulation at each call; a run index
  stored with the bank would pay that once.)
"""

from __future__ import annotations

import numba
import numpy as np

from cavebank.bank import pack


def sdist(event: np.ndarray, sim: np.ndarray) -> int:
    """The paper's distance between two bool matrices (rows: time, columns: sensors).

    An empty matrix has only the empty diagonal, whose sum is 0.
    """
    e = np.asarray(event, dtype=bool)
    s = np.asarray(sim, dtype=bool)
    if e.shape[1] != s.shape[1]:
        raise ValueError(f"different sensors: {e.shape[1]} and {s.shape[1]} columns")
    h = (e[:, None, :] != s[None, :, :]).sum(axis=2)        # (n_k, n_l) Hamming matrix
    if h.shape[0] > h.shape[1]:
        h = h.T
    n_short, n_long = h.shape
    if n_short == 0:
        return 0
    return int(min(np.trace(h, offset=o) for o in range(n_long - n_short + 1)))


@numba.njit(cache=True, inline="always")
def _popcount(x: np.uint64) -> np.uint64:
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return (x * np.uint64(0x0101010101010101)) >> np.uint64(56)


@numba.njit(cache=True, nogil=True)
def _sdist_words(a: np.ndarray, b: np.ndarray) -> int:
    """sdist of two packed matrices (rows x words), ``a`` no longer than ``b``."""
    n_short, n_long, words = a.shape[0], b.shape[0], a.shape[1]
    if n_short == 0:
        return 0
    best = -1
    for o in range(n_long - n_short + 1):
        total = 0
        for i in range(n_short):
            for w in range(words):
                total += _popcount(a[i, w] ^ b[i + o, w])
            if best >= 0 and total >= best:
                break                                   # this diagonal cannot win
        if best < 0 or total < best:
            best = total
    return best


@numba.njit(cache=True, nogil=True)
def _sdist_batch(event: np.ndarray, sims: np.ndarray, offsets: np.ndarray,
                 lengths: np.ndarray) -> np.ndarray:
    out = np.empty(lengths.size, dtype=np.int64)
    for k in range(lengths.size):
        s = sims[offsets[k]:offsets[k] + lengths[k]]
        if event.shape[0] <= s.shape[0]:
            out[k] = _sdist_words(event, s)
        else:
            out[k] = _sdist_words(s, event)
    return out


def runs(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The runs of ones of each column: (sensor, start row, stop row exclusive), sorted
    by sensor, then start."""
    m = np.asarray(matrix, dtype=np.int8)
    padded = np.zeros((m.shape[0] + 2, m.shape[1]), np.int8)
    padded[1:-1] = m
    d = np.diff(padded, axis=0).T                    # per sensor: +1 at a start, -1 at a stop
    sensor, start = np.nonzero(d == 1)
    _, stop = np.nonzero(d == -1)
    return sensor.astype(np.int64), start.astype(np.int64), stop.astype(np.int64)


@numba.njit(cache=True, nogil=True)
def _sdist_runs(a_sensor, a_start, a_stop, a_rows, a_total,
                b_sensor, b_start, b_stop, b_rows, b_prefix, n_sensors) -> int:
    """sdist from runs; ``a`` (a_rows rows) no longer than ``b`` (b_rows rows).

    b_prefix[j] = ones in b's rows 0..j-1.
    """
    if a_rows == 0:
        return 0
    n_off = b_rows - a_rows + 1
    cross = np.zeros(n_off, dtype=np.int64)
    # runs of each sensor: index ranges into the run arrays (sorted by sensor)
    ai = 0
    bi = 0
    na, nb = a_sensor.size, b_sensor.size
    while ai < na and bi < nb:
        s = a_sensor[ai]
        if b_sensor[bi] < s:
            bi += 1
            continue
        if b_sensor[bi] > s:
            ai += 1
            continue
        a_end = ai
        while a_end < na and a_sensor[a_end] == s:
            a_end += 1
        b_end = bi
        while b_end < nb and b_sensor[b_end] == s:
            b_end += 1
        for x in range(ai, a_end):
            p, q = a_start[x], a_stop[x]
            for y in range(bi, b_end):
                r, t = b_start[y], b_stop[y]
                # row i of a meets row i + o of b: overlap of [p, q) and [r - o, t - o)
                lo = max(r - q + 1, 0)
                hi = min(t - p - 1, n_off - 1)
                for o in range(lo, hi + 1):
                    cross[o] += min(q, t - o) - max(p, r - o)
        ai, bi = a_end, b_end
    best = -1
    for o in range(n_off):
        total = a_total + b_prefix[o + a_rows] - b_prefix[o] - 2 * cross[o]
        if best < 0 or total < best:
            best = total
    return best


def packed_words(matrix: np.ndarray) -> np.ndarray:
    """A bool (rows, sensors) matrix as (rows, words) uint64 (bank packing)."""
    n_bytes = 8 * -(-matrix.shape[1] // 64) if matrix.shape[1] else 8
    return pack(np.asarray(matrix, dtype=bool), n_bytes).view("<u8")


def sdist_many(event: np.ndarray, sims, kernel: str = "bits") -> np.ndarray:
    """sdist of one event against many simulations.

    Parameters
    ----------
    event : bool (n_rows, n_sensors)
    sims : sequence of bool (n_rows_i, n_sensors) matrices
    kernel : ``"bits"`` (default) or ``"runs"``

    Returns
    -------
    np.ndarray
        int64 distances, equal to ``[sdist(event, s) for s in sims]``.
    """
    sims = [np.asarray(s, dtype=bool) for s in sims]
    if not sims:
        return np.zeros(0, dtype=np.int64)
    event = np.asarray(event, dtype=bool)
    n_sensors = event.shape[1]
    for s in sims:
        if s.shape[1] != n_sensors:
            raise ValueError(f"different sensors: {n_sensors} and {s.shape[1]} columns")
    if kernel == "bits":
        lengths = np.array([s.shape[0] for s in sims], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
        stacked = packed_words(np.concatenate(sims)) if lengths.sum() else \
            np.zeros((0, max(1, -(-n_sensors // 64))), np.uint64)
        return _sdist_batch(packed_words(event), np.ascontiguousarray(stacked), offsets,
                            lengths)
    if kernel != "runs":
        raise ValueError(f"unknown kernel {kernel!r}")
    ev = (*runs(event), event.shape[0], int(event.sum()),
          np.concatenate([[0], np.cumsum(event.sum(axis=1))]).astype(np.int64))
    out = np.empty(len(sims), dtype=np.int64)
    for k, s in enumerate(sims):
        sm = (*runs(s), s.shape[0], int(s.sum()),
              np.concatenate([[0], np.cumsum(s.sum(axis=1))]).astype(np.int64))
        short, long = (ev, sm) if ev[3] <= sm[3] else (sm, ev)
        out[k] = _sdist_runs(short[0], short[1], short[2], short[3], short[4],
                             long[0], long[1], long[2], long[3], long[5], n_sensors)
    return out
