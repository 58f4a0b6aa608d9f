"""Time-invariant matching of an event against simulations (the paper's sdist).

For an event B(E) (n_k rows) and a simulation B(D_S) (n_l rows), both over the same
sensors, H[i, j] is the Hamming distance between row i of the event and row j of the
simulation. When the event has more rows, the roles swap (H is transposed), so that the
shorter matrix slides along the longer one; sdist is the smallest sum along a
full-length diagonal (of length min(n_k, n_l)):

    sdist = min over o in 0..|n_l - n_k| of sum_i H'[i, i + o]

with H' the (short x long) Hamming matrix. :func:`sdist` is that definition literally.

Partial matching (``min_overlap`` = m rows): the shorter matrix may also hang over
either end of the longer one as long as at least m of its rows face rows of the longer
one. The rule that keeps scores comparable: rows that hang over are compared against
silence (all-zero rows), i.e. the longer matrix is padded with n_short - m zero rows on
each side and the full-length definition applies. Every score is then still a sum over
the same n_short rows, a partial score is never above the full one, and m >= n_short is
the full definition.

:func:`sdist_many` scores one event against many simulations with one of three kernels,
each equal to :func:`sdist` on every input:

- ``runs`` (default): over offsets o the diagonal sum is |short| + |long in the window
  at o| - 2 C(o), C(o) the overlap of the two matrices' ones summed over sensors. A
  sensor of a real crossing is active in one or a few runs of rows; the overlap of two
  runs as a function of o is a trapezoid, i.e. four ramps, so C over all offsets is a
  double prefix sum of four impulses per pair of runs on the same sensor, and the window
  counts are prefix sums of the row counts: O(run pairs + offsets) per pair of matrices.
- ``bits``: bit-packed rows (a 121-sensor row is two 64-bit words), XOR and hardware
  popcount per diagonal, a diagonal abandoned once it cannot win: the CPU limit on dense
  matrices.
- ``torch``: C(o) for a batch of simulations as one ``conv1d`` (torch's conv1d is a
  cross-correlation), the accelerator path (``device="cuda"`` where there is one).

Simulations are prepared once (:class:`SimulationSet`: packed words, runs, row-count
prefix sums) and scored against many events; a bank block is prepared straight from its
packed bits.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from cavebank.bits import pack

KERNELS = ("runs", "bits", "torch")


def _slack(n_short: int, min_overlap: int | None) -> int:
    """Zero rows padded on each side of the longer matrix for partial matching."""
    if min_overlap is None:
        return 0
    if min_overlap < 1:
        raise ValueError(f"min_overlap must be at least 1 row, got {min_overlap}")
    return max(n_short - min_overlap, 0)


def sdist(event: np.ndarray, sim: np.ndarray, min_overlap: int | None = None) -> int:
    """The paper's distance between two bool matrices (rows: time, columns: sensors).

    Parameters
    ----------
    event, sim : bool (n_rows, n_sensors)
    min_overlap : int, optional
        Partial matching: rows of the shorter matrix that must face rows of the longer
        one (see the module docstring); None is the paper's full-length definition.

    An empty matrix has only the empty diagonal, whose sum is 0.
    """
    e = np.asarray(event, dtype=bool)
    s = np.asarray(sim, dtype=bool)
    if e.shape[1] != s.shape[1]:
        raise ValueError(f"different sensors: {e.shape[1]} and {s.shape[1]} columns")
    short, long = (e, s) if e.shape[0] <= s.shape[0] else (s, e)
    z = _slack(short.shape[0], min_overlap)
    if z:
        pad = np.zeros((z, long.shape[1]), bool)
        long = np.concatenate([pad, long, pad])
        e, s = (short, long) if short is e else (long, short)
    h = (e[:, None, :] != s[None, :, :]).sum(axis=2)        # (n_k, n_l) Hamming matrix
    if h.shape[0] > h.shape[1]:
        h = h.T
    n_short, n_long = h.shape
    if n_short == 0:
        return 0
    return int(min(np.trace(h, offset=o) for o in range(n_long - n_short + 1)))


# --- bit-packed rows -----------------------------------------------------------------

@intrinsic
def _ctpop(typingctx, x):
    """LLVM's ctpop: the CPU's popcount instruction where it has one."""
    def codegen(context, builder, signature, args):
        return builder.ctpop(args[0])
    return types.uint64(types.uint64), codegen


_BLOCK = 64                                          # words between early-exit checks


@numba.njit(cache=True, nogil=True)
def _sdist_words(a: np.ndarray, b: np.ndarray, words: int, z: int) -> int:
    """sdist of two packed matrices given as flat word streams (rows x ``words``), ``a``
    no longer than ``b``, with ``z`` virtual zero rows on each side of ``b``.

    A diagonal at offset o is one XOR-popcount reduction over two contiguous streams
    (rows follow each other in memory), in blocks of _BLOCK words that the compiler can
    vectorise; a diagonal is abandoned once it cannot win.
    """
    n_short, n_long = a.size // words, b.size // words
    if n_short == 0:
        return 0
    pop = np.zeros(n_short + 1, np.int64)            # prefix of a's row popcounts
    for i in range(n_short):
        c = 0
        for w in range(words):
            c += _ctpop(a[i * words + w])
        pop[i + 1] = pop[i] + c
    best = -1
    for o in range(-z, n_long - n_short + z + 1):
        lo = max(0, -o)
        hi = min(n_short, n_long - o)
        total = pop[lo] + pop[n_short] - pop[hi]     # rows facing the padding
        k, end, shift = lo * words, hi * words, o * words
        while k < end:
            stop = min(k + _BLOCK, end)
            block = np.uint64(0)
            for m in range(k, stop):
                block += _ctpop(a[m] ^ b[m + shift])
            total += np.int64(block)
            k = stop
            if best >= 0 and total >= best:
                break                                   # this diagonal cannot win
        if best < 0 or total < best:
            best = total
    return best


@numba.njit(cache=True, nogil=True)
def _sdist_bits(event: np.ndarray, words: np.ndarray, offsets: np.ndarray,
                lengths: np.ndarray, which: np.ndarray, min_overlap: int) -> np.ndarray:
    out = np.empty(which.size, dtype=np.int64)
    n_words = event.shape[1]
    e = event.ravel()
    flat = words.ravel()
    for n, k in enumerate(which):
        s = flat[offsets[k] * n_words:(offsets[k] + lengths[k]) * n_words]
        a, b = (e, s) if event.shape[0] <= lengths[k] else (s, e)
        z = 0 if min_overlap <= 0 else max(a.size // n_words - min_overlap, 0)
        out[n] = _sdist_words(a, b, n_words, z)
    return out


# --- runs ----------------------------------------------------------------------------

@numba.njit(cache=True, nogil=True)
def _runs_of(words: np.ndarray, offsets: np.ndarray, lengths: np.ndarray, n_sensors: int):
    """Runs of ones per sensor of every packed matrix, and prefix sums of row counts.

    Returns run_sensor, run_start, run_stop (rows, stop exclusive; per matrix sorted by
    sensor then start), run_offset (n + 1), prefix (sum(lengths + 1)) and prefix_offset.
    """
    n = lengths.size
    any_on = np.zeros(words.shape[1], np.uint64)      # sensors never on have no runs
    for r in range(words.shape[0]):
        for w in range(words.shape[1]):
            any_on[w] |= words[r, w]
    active = np.array([s for s in range(n_sensors)
                       if (any_on[s // 64] >> np.uint64(s % 64)) & np.uint64(1)], np.int64)
    counts = np.zeros(n, np.int64)
    for k in range(n):
        base = offsets[k]
        c = 0
        for s in active:
            w, bit = s // 64, np.uint64(s % 64)
            prev = False
            for r in range(lengths[k]):
                on = (words[base + r, w] >> bit) & np.uint64(1) == np.uint64(1)
                if on and not prev:
                    c += 1
                prev = on
        counts[k] = c
    run_offset = np.zeros(n + 1, np.int64)
    for k in range(n):
        run_offset[k + 1] = run_offset[k] + counts[k]
    total = run_offset[n]
    sensor = np.empty(total, np.int32)
    start = np.empty(total, np.int32)
    stop = np.empty(total, np.int32)
    prefix_offset = np.zeros(n + 1, np.int64)
    for k in range(n):
        prefix_offset[k + 1] = prefix_offset[k] + lengths[k] + 1
    prefix = np.zeros(prefix_offset[n], np.int64)
    for k in range(n):
        base, j = offsets[k], run_offset[k]
        for s in active:
            w, bit = s // 64, np.uint64(s % 64)
            prev = False
            for r in range(lengths[k]):
                on = (words[base + r, w] >> bit) & np.uint64(1) == np.uint64(1)
                if on and not prev:
                    sensor[j] = s
                    start[j] = r
                if prev and not on:
                    stop[j] = r
                    j += 1
                prev = on
            if prev:
                stop[j] = lengths[k]
                j += 1
        p = prefix_offset[k]
        for r in range(lengths[k]):
            c = 0
            for w in range(words.shape[1]):
                c += _ctpop(words[base + r, w])
            prefix[p + r + 1] = prefix[p + r] + c
    return sensor, start, stop, run_offset, prefix, prefix_offset


@numba.njit(cache=True, nogil=True, inline="always")
def _sdist_runs_pair(sensor, start, stop, r0: int, r1: int, prefix, p0: int, s_rows: int,
                     e_start, e_stop, e_ptr, e_prefix, z: int, d: np.ndarray) -> int:
    """sdist of a simulation and an event from their runs.

    The simulation's runs are ``sensor/start/stop[r0:r1]`` (walked in order), its row
    prefix ``prefix[p0:p0 + s_rows + 1]``; the event's runs of sensor s are
    ``e_ptr[s]:e_ptr[s + 1]``. ``z`` zero rows pad the longer matrix on each side; ``d``
    is scratch of at least n_short + n_long + z + 2 entries. C(o) is accumulated as second
    differences over x = o + n_short (every ramp of a run pair starts at some
    o >= -n_short, so no impulse falls below index 0 and the loop has no branch).
    """
    e_rows = e_prefix.size - 1
    event_short = e_rows <= s_rows
    a_rows, b_rows = (e_rows, s_rows) if event_short else (s_rows, e_rows)
    if a_rows == 0:
        return 0
    n_off = b_rows - a_rows + 2 * z + 1                 # offsets o = -z .. b - a + z
    d[:a_rows + b_rows + z + 2] = 0
    base = a_rows + 1                                   # ramp(o - u) starts at d[u + base]
    # short run [p, q) against long run [r, t) at offset o:
    # |[p, q) & [r - o, t - o)| = ramp(o-(r-q)) - ramp(o-(r-p)) - ramp(o-(t-q)) + ramp(o-(t-p))
    if event_short:
        for j in range(r0, r1):
            r, t = start[j] + base, stop[j] + base
            for i in range(e_ptr[sensor[j]], e_ptr[sensor[j] + 1]):
                p, q = e_start[i], e_stop[i]
                d[r - q] += 1
                d[r - p] -= 1
                d[t - q] -= 1
                d[t - p] += 1
    else:
        for j in range(r0, r1):
            p, q = start[j], stop[j]
            for i in range(e_ptr[sensor[j]], e_ptr[sensor[j] + 1]):
                r, t = e_start[i] + base, e_stop[i] + base
                d[r - q] += 1
                d[r - p] -= 1
                d[t - q] -= 1
                d[t - p] += 1
    slope = 0
    cross = 0
    for x in range(a_rows - z):                         # offsets below -z
        slope += d[x]
        cross += slope
    if event_short:
        a_total = e_prefix[a_rows]
    else:
        a_total = prefix[p0 + a_rows]
    b_prefix = prefix[p0:p0 + s_rows + 1] if event_short else e_prefix
    best = -1
    if z == 0:                  # full-length diagonals: every window lies inside b
        for x in range(n_off):
            slope += d[x + a_rows]
            cross += slope
            total = a_total + b_prefix[x + a_rows] - b_prefix[x] - 2 * cross
            if best < 0 or total < best:
                best = total
        return best
    for x in range(n_off):
        slope += d[x + a_rows - z]
        cross += slope
        o = x - z
        lo = min(max(o, 0), b_rows)
        hi = min(max(o + a_rows, 0), b_rows)
        total = a_total + b_prefix[hi] - b_prefix[lo] - 2 * cross
        if best < 0 or total < best:
            best = total
    return best


@numba.njit(cache=True, nogil=True)
def _sdist_runs(e_sensor, e_start, e_stop, e_prefix, sensor, start, stop, run_offset,
                prefix, prefix_offset, which, n_sensors: int, min_overlap: int) -> np.ndarray:
    out = np.empty(which.size, np.int64)
    e_ptr = np.zeros(n_sensors + 1, np.int64)          # the event's runs of each sensor
    for i in range(e_sensor.size):
        e_ptr[e_sensor[i] + 1] += 1
    for sn in range(n_sensors):
        e_ptr[sn + 1] += e_ptr[sn]
    longest = e_prefix.size
    for k in which:
        longest = max(longest, prefix_offset[k + 1] - prefix_offset[k])
    d = np.zeros(3 * longest + 2, np.int64)
    e_rows = e_prefix.size - 1
    for n, k in enumerate(which):
        s_rows = prefix_offset[k + 1] - prefix_offset[k] - 1
        n_short = min(e_rows, s_rows)
        z = 0 if min_overlap <= 0 else max(n_short - min_overlap, 0)
        out[n] = _sdist_runs_pair(sensor, start, stop, run_offset[k], run_offset[k + 1],
                                  prefix, prefix_offset[k], s_rows, e_start, e_stop, e_ptr,
                                  e_prefix, z, d)
    return out


@numba.njit(cache=True, nogil=True)
def _runs_of_matrix(m: np.ndarray):
    """Runs of ones per column of one bool matrix (sorted by sensor, then start) and the
    prefix sums of its row counts: the event's side of the ``runs`` kernel."""
    n_rows, n_sensors = m.shape
    count = 0
    for s in range(n_sensors):
        prev = False
        for r in range(n_rows):
            if m[r, s] and not prev:
                count += 1
            prev = m[r, s]
    sensor = np.empty(count, np.int32)
    start = np.empty(count, np.int32)
    stop = np.empty(count, np.int32)
    j = 0
    for s in range(n_sensors):
        prev = False
        for r in range(n_rows):
            on = m[r, s]
            if on and not prev:
                sensor[j] = s
                start[j] = r
            if prev and not on:
                stop[j] = r
                j += 1
            prev = on
        if prev:
            stop[j] = n_rows
            j += 1
    prefix = np.zeros(n_rows + 1, np.int64)
    for r in range(n_rows):
        c = 0
        for s in range(n_sensors):
            c += m[r, s]
        prefix[r + 1] = prefix[r] + c
    return sensor, start, stop, prefix


# --- prepared simulations ------------------------------------------------------------

def packed_mask(columns: np.ndarray, n_bytes: int) -> np.ndarray:
    """A bool mask over the sensors as the bytes of a packed row (bank packing)."""
    return np.packbits(np.pad(columns, (0, n_bytes * 8 - columns.size)), bitorder="little")


def packed_words(matrix: np.ndarray) -> np.ndarray:
    """A bool (rows, sensors) matrix as (rows, words) uint64 (bank packing)."""
    n_bytes = 8 * -(-matrix.shape[1] // 64) if matrix.shape[1] else 8
    return pack(np.asarray(matrix, dtype=bool), n_bytes).view("<u8")


@dataclass(frozen=True, eq=False)
class SimulationSet:
    """Simulations prepared for scoring: their rows stacked as packed 64-bit words, their
    runs of ones per sensor and the prefix sums of their row counts.

    Attributes
    ----------
    n_sensors : int
    words : uint64 (total rows, words)
    offsets, lengths : int64 (n,)
        First row in ``words`` and number of rows of each simulation.
    run_sensor, run_start, run_stop : int32 (total runs,)
    run_offset : int64 (n + 1,)
    prefix : int64, prefix_offset : int64 (n + 1,)
        Ones in the first r rows of simulation k: ``prefix[prefix_offset[k] + r]``.
    """

    n_sensors: int
    words: np.ndarray
    offsets: np.ndarray
    lengths: np.ndarray
    run_sensor: np.ndarray
    run_start: np.ndarray
    run_stop: np.ndarray
    run_offset: np.ndarray
    prefix: np.ndarray
    prefix_offset: np.ndarray

    def __len__(self) -> int:
        return int(self.lengths.size)

    @classmethod
    def from_words(cls, words: np.ndarray, lengths: np.ndarray, n_sensors: int
                   ) -> SimulationSet:
        """From stacked packed rows (total rows, words) and the rows of each simulation."""
        words = np.ascontiguousarray(words, dtype=np.uint64)
        lengths = np.asarray(lengths, dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64) \
            if lengths.size else np.zeros(0, np.int64)
        if words.shape[0] != lengths.sum():
            raise ValueError(f"{words.shape[0]} packed rows for {lengths.sum()} rows")
        runs = _runs_of(words, offsets, lengths, n_sensors)
        return cls(n_sensors, words, offsets, lengths, *runs)

    @classmethod
    def from_padded(cls, bits: np.ndarray, n_rows: np.ndarray, n_sensors: int,
                    columns: np.ndarray | None = None) -> SimulationSet:
        """From a bank block: ``bits`` (hypothesis, max_rows, bytes) uint8 padded rows and
        ``n_rows`` per hypothesis; with ``columns`` (bool over the sensors) the sensors
        outside it cleared (after the padding is dropped: the block's rows only)."""
        n_rows = np.asarray(n_rows, dtype=np.int64)
        keep = np.arange(bits.shape[1])[None, :] < n_rows[:, None]
        rows = np.ascontiguousarray(bits[keep])                 # rows in hypothesis order
        if columns is not None:
            rows &= packed_mask(columns, bits.shape[2])
        return cls.from_words(rows.view("<u8").reshape(rows.shape[0], bits.shape[2] // 8),
                              n_rows, n_sensors)

    @classmethod
    def concat(cls, parts: Sequence[SimulationSet]) -> SimulationSet:
        """One set of the simulations of ``parts`` in their order (at least one part, all
        over the same sensors)."""
        def shifted(name: str, size: np.ndarray) -> np.ndarray:
            """Per-simulation offsets (n + 1 each) shifted by the parts before."""
            base = np.cumsum([0] + [int(x) for x in size])
            return np.concatenate([getattr(p, name)[:-1] + b
                                   for p, b in zip(parts, base, strict=False)]
                                  + [np.array([base[-1]], np.int64)])

        rows = np.cumsum([0] + [p.words.shape[0] for p in parts])
        return cls(parts[0].n_sensors, np.concatenate([p.words for p in parts]),
                   np.concatenate([p.offsets + r for p, r in zip(parts, rows, strict=False)]),
                   np.concatenate([p.lengths for p in parts]),
                   *(np.concatenate([getattr(p, a) for p in parts])
                     for a in ("run_sensor", "run_start", "run_stop")),
                   shifted("run_offset", [p.run_sensor.size for p in parts]),
                   np.concatenate([p.prefix for p in parts]),
                   shifted("prefix_offset", [p.prefix.size for p in parts]))

    @classmethod
    def from_matrices(cls, sims: Sequence[np.ndarray], n_sensors: int) -> SimulationSet:
        """From bool (n_rows, n_sensors) matrices."""
        words = max(1, -(-n_sensors // 64))
        for s in sims:
            if s.shape[1] != n_sensors:
                raise ValueError(f"different sensors: {n_sensors} and {s.shape[1]} columns")
        lengths = np.array([s.shape[0] for s in sims], dtype=np.int64)
        stacked = packed_words(np.concatenate(sims)) if lengths.sum() else \
            np.zeros((0, words), np.uint64)
        return cls.from_words(stacked, lengths, n_sensors)

    def matrix(self, k: int) -> np.ndarray:
        """Simulation k as a bool (n_rows, n_sensors) matrix."""
        rows = self.words[self.offsets[k]:self.offsets[k] + self.lengths[k]]
        bits = np.unpackbits(rows.view(np.uint8), axis=1, bitorder="little")
        return bits[:, :self.n_sensors].astype(bool)


# --- torch ---------------------------------------------------------------------------

def _sdist_torch(event: np.ndarray, sims: SimulationSet, which: np.ndarray,
                 min_overlap: int, device: str, batch: int = 256) -> np.ndarray:
    """sdist by conv1d: C(o) of a batch of simulations against the event at once."""
    import torch
    out = np.zeros(which.size, np.int64)            # an empty matrix is at distance 0
    if event.shape[0] == 0:
        return out
    e = torch.as_tensor(event.T.astype(np.float32), device=device)      # (sensors, n_k)
    n_k = event.shape[0]
    e_total = int(event.sum())
    e_prefix = np.concatenate([[0], np.cumsum(event.sum(axis=1))])
    for group_longer in (True, False):
        lk = sims.lengths[which]
        ks = np.flatnonzero(((lk >= n_k) == group_longer) & (lk > 0))   # positions in which
        for lo in range(0, ks.size, batch):
            part = ks[lo:lo + batch]
            lengths = lk[part]
            width = int(lengths.max()) if part.size else 0
            dense = np.zeros((part.size, sims.n_sensors, width), np.float32)
            for j, k in enumerate(part):
                dense[j, :, :lengths[j]] = sims.matrix(int(which[k])).T
            s = torch.as_tensor(dense, device=device)
            n_short = np.full(part.size, n_k) if group_longer else lengths
            z = np.zeros(part.size, np.int64) if min_overlap <= 0 else \
                np.maximum(n_short - min_overlap, 0)
            zmax = int(z.max()) if part.size else 0
            if group_longer:        # the event slides along each (padded) simulation
                x = torch.nn.functional.pad(s, (zmax, zmax))
                cross = torch.nn.functional.conv1d(x, e[None]).squeeze(1)
            else:                   # each simulation slides along the event
                x = torch.nn.functional.pad(e[None], (zmax, zmax + width))
                cross = torch.nn.functional.conv1d(x, s).squeeze(0)
            cross = cross.round().to(torch.int64).cpu().numpy()
            for j, k in enumerate(part):
                n_s, n_l = (n_k, lengths[j]) if group_longer else (lengths[j], n_k)
                o = np.arange(-z[j], n_l - n_s + z[j] + 1)
                c = cross[j, o + zmax]
                h = which[k]
                if group_longer:
                    pk = sims.prefix[sims.prefix_offset[h]:sims.prefix_offset[h + 1]]
                    short_total = e_total
                else:
                    pk = e_prefix
                    short_total = int(sims.prefix[sims.prefix_offset[h + 1] - 1])
                window = pk[np.clip(o + n_s, 0, n_l)] - pk[np.clip(o, 0, n_l)]
                out[k] = int((short_total + window - 2 * c).min())
    return out


# --- public --------------------------------------------------------------------------

def sdist_many(event: np.ndarray, sims: Sequence[np.ndarray] | SimulationSet,
               kernel: str = "runs", min_overlap: int | None = None,
               device: str = "cpu", which: np.ndarray | None = None) -> np.ndarray:
    """sdist of one event against many simulations.

    Parameters
    ----------
    event : bool (n_rows, n_sensors)
    sims : sequence of bool (n_rows_i, n_sensors) matrices, or a :class:`SimulationSet`
    kernel : ``"runs"`` (default), ``"bits"`` or ``"torch"``
    min_overlap : int, optional
        Partial matching (rows), as in :func:`sdist`.
    device : str
        torch device of the ``torch`` kernel.
    which : int array, optional
        Positions in ``sims`` to score (default: all).

    Returns
    -------
    np.ndarray
        int64 distances, equal to ``[sdist(event, sims[k], min_overlap) for k in which]``.
    """
    if kernel not in KERNELS:
        raise ValueError(f"unknown kernel {kernel!r}; one of {', '.join(KERNELS)}")
    event = np.asarray(event, dtype=bool)
    if not isinstance(sims, SimulationSet):
        sims = SimulationSet.from_matrices([np.asarray(s, dtype=bool) for s in sims],
                                           event.shape[1])
    if sims.n_sensors != event.shape[1]:
        raise ValueError(f"different sensors: {event.shape[1]} and {sims.n_sensors} columns")
    which = np.arange(len(sims), dtype=np.int64) if which is None else \
        np.asarray(which, dtype=np.int64)
    if which.size and (which.min() < 0 or which.max() >= len(sims)):
        raise IndexError(f"which: positions must lie in 0..{len(sims) - 1}")
    if which.size == 0:
        return np.zeros(0, dtype=np.int64)
    m = 0 if min_overlap is None else int(min_overlap)
    if min_overlap is not None and m < 1:
        raise ValueError(f"min_overlap must be at least 1 row, got {min_overlap}")
    if kernel == "torch":
        return _sdist_torch(event, sims, which, m, device)
    if kernel == "bits":
        return _sdist_bits(packed_words(event), sims.words, sims.offsets, sims.lengths, which,
                           m)
    e_sensor, e_start, e_stop, e_prefix = _runs_of_matrix(np.ascontiguousarray(event))
    return _sdist_runs(e_sensor, e_start, e_stop, e_prefix, sims.run_sensor, sims.run_start,
                       sims.run_stop, sims.run_offset, sims.prefix, sims.prefix_offset, which,
                       sims.n_sensors, m)
