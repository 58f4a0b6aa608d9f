"""Normalised scores of an event against simulations from their shifted overlap: the
binary Tanimoto and Dice distances and the signal distance of the held deviations.

sdist (:mod:`cavebank.match.sdist`) slides the shorter matrix along the longer one and
counts only the rows it faces: a short or nearly empty simulation leaves most of a long
event's ones uncounted, so the lightest types sit close to every event (the hubs that
docs/measurements.md reports). The scores here compare the two matrices over every time
shift with any overlap and count every cell of both, as set and vector similarities do
(zero rows pad both sides):

    C(o) = sum_r sum_j A[r, j] B[r - o, j]        (o = -(n_B - 1) .. n_A - 1)

the cross-correlation of the event A with the simulation B summed over sensors, and
C* = max_o C(o) the best alignment. With |X| the sum of X's cells (its ones for a
binary matrix) and ||X||^2 the sum of their squares,

- ``tanimoto``: 1 - C* / (|A| + |B| - C*), the Jaccard distance of the shifted sets;
- ``dice``: 1 - 2 C* / (|A| + |B|);
- ``signal``: 1 - 2 C* / (||A||^2 + ||B||^2) of the log-deviations
  x = ln(1 + |s| / ``scale_nT``) of the held deviations |s| (nT) of the activated cells:
  the squared Euclidean distance of the two log-deviation images at their best shift
  divided by its value with nothing overlapping, so a simulation that is empty, or right
  in shape but off by a factor a in amplitude, stays away from the event (2 a / (1 + a^2)
  of the overlap for a pure scale) -- the matched filter of signature fitting on a
  logarithmic amplitude axis, where the deviations span 40-4000 nT.

Every score lies in [0, 1]; 0 is identity up to a time shift, 1 no overlap (two empty
matrices are identical: 0). The binary scores are Tanimoto's and Dice's coefficients as
Bajusz et al. compare them for sparse binary patterns (J. Cheminform. 7:20, 2015), the
signal one the continuous Dice (Sorensen) coefficient.

:func:`overlap_literal` is the definition: every shift, every cell of the zero-padded
matrices. :func:`overlap_many` is the compiled kernel over the nonzero cells only (per
sensor, every pair of nonzero rows adds its product at its shift), on a
:class:`CellSet` of simulations prepared once; it must equal the literal one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numba
import numpy as np

SCORES = ("tanimoto", "dice", "signal")


def log_deviation(deviation_nT: np.ndarray, scale_nT: float) -> np.ndarray:
    """x = ln(1 + |s| / ``scale_nT``) of held deviations |s| (nT; 0 where not activated),
    the amplitude axis of the ``signal`` score (dimensionless)."""
    if scale_nT <= 0:
        raise ValueError(f"scale_nT must be positive, got {scale_nT}")
    return np.log1p(np.asarray(deviation_nT, dtype=np.float64) / scale_nT)


def overlap_literal(a: np.ndarray, b: np.ndarray) -> float:
    """C* = max over every shift o with any overlap of sum_r sum_j A[r, j] B[r - o, j]:
    both matrices zero-padded, every cell multiplied (float (n_rows, n_sensors) each).
    0 when either has no rows."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"different sensors: {a.shape[1]} and {b.shape[1]} columns")
    na, nb = a.shape[0], b.shape[0]
    if na == 0 or nb == 0:
        return 0.0
    best = -np.inf
    for o in range(-(nb - 1), na):
        padded = np.zeros((na + 2 * nb, a.shape[1]))
        padded[nb + o:nb + o + nb] = b                   # B shifted by o against A
        best = max(best, float(np.sum(a * padded[nb:nb + na])))
    return best


def score(kind: str, overlap: float, a_total: float, b_total: float) -> float:
    """The distance ``kind`` (:data:`SCORES`) of two matrices from their best overlap C*
    and their totals (|A|, |B| for the binary scores; ||A||^2, ||B||^2 for ``signal``)."""
    if kind not in SCORES:
        raise ValueError(f"unknown score {kind!r}; expected one of {', '.join(SCORES)}")
    if kind == "tanimoto":
        union = a_total + b_total - overlap
        return 0.0 if union <= 0 else 1.0 - overlap / union
    total = a_total + b_total
    return 0.0 if total <= 0 else 1.0 - 2.0 * overlap / total


def score_literal(kind: str, a: np.ndarray, b: np.ndarray) -> float:
    """The distance ``kind`` of event ``a`` and simulation ``b`` by its definition: the
    binary scores on ``a > 0`` and ``b > 0`` as sets at every shift (the smallest
    Tanimoto or Dice distance over the shifts), ``signal`` on the matrices as given
    (already log-deviations) at every shift."""
    if kind == "signal":
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        return score(kind, overlap_literal(a, b), float((a * a).sum()), float((b * b).sum()))
    sa, sb = np.asarray(a) > 0, np.asarray(b) > 0
    na, nb = sa.shape[0], sb.shape[0]
    ones_a, ones_b = int(sa.sum()), int(sb.sum())
    best = score(kind, 0.0, ones_a, ones_b)
    for o in range(-(nb - 1), na):
        common = 0
        for r in range(max(0, o), min(na, o + nb)):
            common += int(np.sum(sa[r] & sb[r - o]))
        best = min(best, score(kind, float(common), ones_a, ones_b))
    return best


@dataclass(frozen=True)
class CellSet:
    """Nonzero cells of many matrices over the same sensors, grouped by matrix and by
    sensor: matrix k's cells of sensor j are ``row[start[k, j]:start[k, j + 1]]`` with
    values ``value[...]`` (``start`` is (n, n_sensors + 1)).

    Attributes
    ----------
    row, value : the cells' rows (int32) and values (float64)
    start : (n, n_sensors + 1) int64 offsets into ``row``
    n_rows : (n,) rows of each matrix
    square : (n,) sum of squared values of each matrix
    total : (n,) sum of values
    """

    row: np.ndarray
    value: np.ndarray
    start: np.ndarray
    n_rows: np.ndarray
    square: np.ndarray
    total: np.ndarray

    def __len__(self) -> int:
        return self.n_rows.size

    @classmethod
    def from_matrices(cls, matrices: Sequence[np.ndarray], n_sensors: int) -> CellSet:
        """The cells of float (or bool) matrices (n_rows, n_sensors)."""
        rows, values, starts = [], [], []
        offset = 0
        for m in matrices:
            m = np.asarray(m, dtype=np.float64)
            if m.ndim != 2 or m.shape[1] != n_sensors:
                raise ValueError(f"a matrix of shape {m.shape}: expected (rows, {n_sensors})")
            col, r = np.nonzero(m.T)                          # by sensor, then row
            rows.append(r.astype(np.int32))
            values.append(m[r, col])
            starts.append(offset + np.searchsorted(col, np.arange(n_sensors + 1)))
            offset += r.size
        value = np.concatenate(values) if values else np.zeros(0)
        square = np.array([float(np.dot(v, v)) for v in values])
        total = np.array([float(v.sum()) for v in values])
        return cls(np.concatenate(rows) if rows else np.zeros(0, np.int32), value,
                   np.array(starts, dtype=np.int64).reshape(len(matrices), n_sensors + 1),
                   np.array([np.asarray(m).shape[0] for m in matrices], dtype=np.int64),
                   square, total)


    @classmethod
    def from_padded(cls, padded: np.ndarray, n_rows: np.ndarray,
                    decode: Callable[[np.ndarray], np.ndarray] | None = None,
                    which: np.ndarray | None = None, columns: np.ndarray | None = None
                    ) -> CellSet:
        """The cells of padded matrices (n, max_rows, n_sensors), rows past each
        ``n_rows`` zero: :meth:`from_matrices` of each cut to its rows, in one compiled
        pass that reads only each matrix's own rows. ``decode`` turns the nonzero entries
        (codes, any dtype) into the cells' values (float64); without it the values are the
        entries themselves.

        Parameters
        ----------
        which : positions of the matrices to take, in the set's order (default all)
        columns : sensor indices to keep, in order (default all): the set's sensors
        """
        n, _, n_sensors = padded.shape
        which = np.arange(n) if which is None else np.asarray(which, dtype=np.int64)
        columns = np.arange(n_sensors) if columns is None else np.asarray(columns, np.int64)
        mine = np.minimum(np.asarray(n_rows, dtype=np.int64)[which], padded.shape[1])
        flat, row, raw = _cells_of_padded(np.ascontiguousarray(padded), which, mine, columns)
        value = np.asarray(decode(raw) if decode is not None else raw, dtype=np.float64)
        m = columns.size
        start = flat[np.arange(which.size)[:, None] * m + np.arange(m + 1)[None, :]]
        k = np.repeat(np.arange(which.size), np.diff(flat[::m]) if m else 0)
        return cls(row, value, start, np.asarray(n_rows, dtype=np.int64)[which],
                   np.bincount(k, weights=value * value, minlength=which.size),
                   np.bincount(k, weights=value, minlength=which.size))

    def take(self, which: np.ndarray) -> CellSet:
        """The set of the matrices at positions ``which``, in that order."""
        which = np.asarray(which, dtype=np.int64)
        first, last = self.start[which, 0], self.start[which, -1]
        size = last - first
        ends = np.cumsum(size)
        cell = np.arange(ends[-1] if size.size else 0) - np.repeat(ends - size - first, size)
        return CellSet(self.row[cell], self.value[cell],
                       self.start[which] - first[:, None] + (ends - size)[:, None],
                       self.n_rows[which], self.square[which], self.total[which])

    @classmethod
    def concat(cls, parts: Sequence[CellSet]) -> CellSet:
        """One set of the matrices of ``parts`` in their order (all over the same
        sensors)."""
        offsets = np.cumsum([0] + [p.row.size for p in parts])
        return cls(np.concatenate([p.row for p in parts]),
                   np.concatenate([p.value for p in parts]),
                   np.concatenate([p.start + o for p, o in zip(parts, offsets, strict=False)]),
                   np.concatenate([p.n_rows for p in parts]),
                   np.concatenate([p.square for p in parts]),
                   np.concatenate([p.total for p in parts]))


def _cells_of_padded(padded, which, n_rows, columns):
    """The nonzero entries of matrices ``which`` of ``padded`` (rows below their
    ``n_rows``, sensors ``columns``) by matrix, sensor, row: (flat offsets of each
    (matrix, sensor) into the cells, n * len(columns) + 1), the cells' rows and entries.
    Two passes: one counts, the other fills."""
    flat = _scan_cells(padded, which, n_rows, columns, np.zeros(0, np.int32),
                       np.zeros(0, padded.dtype), False)
    row, raw = np.empty(flat[-1], np.int32), np.empty(flat[-1], padded.dtype)
    _scan_cells(padded, which, n_rows, columns, row, raw, True)
    return flat, row, raw


@numba.njit(cache=True, nogil=True)
def _scan_cells(padded, which, n_rows, columns, row, raw, fill):
    """The flat offsets of :func:`_cells_of_padded`; with ``fill`` the cells too."""
    n, m = which.size, columns.size
    flat = np.zeros(n * m + 1, np.int64)
    p = 0
    for a in range(n):
        k = which[a]
        for b in range(m):
            j = columns[b]
            for r in range(n_rows[a]):
                v = padded[k, r, j]
                if v != 0:
                    if fill:
                        row[p] = r
                        raw[p] = v
                    p += 1
            flat[a * m + b + 1] = p
    return flat


@numba.njit(cache=True, nogil=True)
def _overlaps(e_row, e_value, e_start, e_rows, row, value, start, n_rows, which, out):
    """C* of the event (its cells grouped by sensor) against each matrix in ``which``."""
    n_sensors = e_start.size - 1
    for n in range(which.size):
        k = which[n]
        nb = n_rows[k]
        if e_rows == 0 or nb == 0:
            out[n] = 0.0
            continue
        c = np.zeros(e_rows + nb - 1)                 # index o + nb - 1
        for j in range(n_sensors):
            a0, a1 = e_start[j], e_start[j + 1]
            b0, b1 = start[k, j], start[k, j + 1]
            if a0 == a1 or b0 == b1:
                continue
            for p in range(a0, a1):
                ra, va = e_row[p], e_value[p]
                for q in range(b0, b1):
                    c[ra - row[q] + nb - 1] += va * value[q]
        out[n] = c.max()


def overlap_many(event: np.ndarray, sims: CellSet | Sequence[np.ndarray],
                 which: np.ndarray | None = None) -> np.ndarray:
    """C* of ``event`` against every simulation (or those indexed by ``which``), equal to
    :func:`overlap_literal` (float64, summed in the same cell order per shift up to
    rounding)."""
    event = np.asarray(event, dtype=np.float64)
    if not isinstance(sims, CellSet):
        sims = CellSet.from_matrices(sims, event.shape[1])
    if sims.start.shape[1] - 1 != event.shape[1] and len(sims):
        raise ValueError(f"different sensors: {event.shape[1]} and "
                         f"{sims.start.shape[1] - 1} columns")
    e = CellSet.from_matrices([event], event.shape[1])
    idx = np.arange(len(sims)) if which is None else np.asarray(which, dtype=np.int64)
    out = np.empty(idx.size)
    _overlaps(e.row, e.value, e.start[0], int(event.shape[0]), sims.row, sims.value,
              sims.start, sims.n_rows, idx, out)
    return out


def score_many(kind: str, event: np.ndarray, sims: CellSet | Sequence[np.ndarray],
               which: np.ndarray | None = None) -> np.ndarray:
    """The distance ``kind`` (:data:`SCORES`) of ``event`` against every simulation (or
    those in ``which``): for ``signal`` both sides are log-deviations
    (:func:`log_deviation`), for the binary scores any matrices whose nonzero cells are
    the ones (bool activation matrices)."""
    if kind not in SCORES:
        raise ValueError(f"unknown score {kind!r}; expected one of {', '.join(SCORES)}")
    event = np.asarray(event, dtype=np.float64)
    if kind != "signal":
        event = (event > 0).astype(np.float64)
        if not isinstance(sims, CellSet):
            sims = [np.asarray(s) > 0 for s in sims]
    if not isinstance(sims, CellSet):
        sims = CellSet.from_matrices(sims, event.shape[1])
    if kind != "signal" and np.any(sims.value != 1.0):
        raise ValueError(f"{kind} needs binary simulations (a CellSet of 0/1 values)")
    idx = np.arange(len(sims)) if which is None else np.asarray(which, dtype=np.int64)
    c = overlap_many(event, sims, idx)
    a_total = float((event * event).sum()) if kind == "signal" else float(event.sum())
    b_total = sims.square[idx] if kind == "signal" else sims.total[idx]
    return np.array([score(kind, float(ci), a_total, float(bi))
                     for ci, bi in zip(c, b_total, strict=True)])
