"""Pair scores per second of the sdist kernels against the literal definition.

    python benchmarks/bench_match.py [--bank data/demo/bank.zarr] [--pairs 2000]

Realistic matrices: a short and a long recorded event (the events store's events at the
10th and 90th percentile of row counts; without a store, bank matrices at those
percentiles with 1 % of their cells flipped) against a random sample of the bank's
matrices, with every sensor and, as ``cavebank match run`` scores them, with only the
sensors of the matching settings' bus lines (``lines``; the others cleared). Dense
matrices: random bits (half ones) of the same shapes. Each kernel
of ``sdist_many`` scores the prepared sample (:class:`cavebank.match.sdist.SimulationSet`, its
preparation timed apart: a bank block is prepared once for all events), the literal
``cavebank.match.sdist.sdist`` (numpy Hamming matrix and its diagonals) scores the first pairs,
in this process; all must agree. The bit-packed limit is one 64-bit word per cycle per
core: ``bits`` on dense matrices is quoted as a share of it, counting the words a full
evaluation of every diagonal needs.
"""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

import numpy as np

from cavebank.forward.bank import activation, open_bank, read_layout
from cavebank.inverse import eventstore
from cavebank.match.matching import masked
from cavebank.match.sdist import KERNELS, SimulationSet, sdist, sdist_many
from cavebank.scene.field import line_columns
from cavebank.settings import match_settings


def clock_hz() -> float:
    """The core clock from /proc/cpuinfo (Hz), 0 if unknown."""
    m = re.search(r"cpu MHz\s*:\s*([\d.]+)", Path("/proc/cpuinfo").read_text())
    return float(m.group(1)) * 1e6 if m else 0.0


def full_words(event: np.ndarray, lengths: np.ndarray, words: int) -> int:
    """64-bit words an evaluation of every full-length diagonal reads."""
    short = np.minimum(event.shape[0], lengths)
    return int((short * (np.abs(lengths - event.shape[0]) + 1) * words).sum())


def measure(name: str, event: np.ndarray, sims: list[np.ndarray], n_lit: int) -> None:
    t0 = time.perf_counter()
    prepared = SimulationSet.from_matrices(sims, event.shape[1])
    t_prep = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = [sdist(event, s) for s in sims[:n_lit]]
    t_lit = (time.perf_counter() - t0) / n_lit
    lengths = prepared.lengths
    print(f"{name}: event {event.shape[0]} rows against {len(sims)} matrices of "
          f"{lengths.mean():.0f} rows on average (prepared at {len(sims) / t_prep:,.0f}/s)")
    print(f"  literal sdist   {1 / t_lit:14,.0f} pairs/s")
    for kernel in KERNELS:
        sdist_many(event, SimulationSet.from_matrices(sims[:2], event.shape[1]), kernel)
        t0 = time.perf_counter()
        got = sdist_many(event, prepared, kernel)
        t = (time.perf_counter() - t0) / len(sims)
        same = got[:n_lit].tolist() == ref
        extra = ""
        if kernel == "bits" and clock_hz():
            words = full_words(event, lengths, prepared.words.shape[1]) / len(sims)
            extra = f"  {words / t / 1e9:5.2f} G words/s = {words / t / clock_hz():4.0%} " \
                    "of 1 word/cycle"
        print(f"  {kernel:<6}          {1 / t:14,.0f} pairs/s {t_lit / t:8,.0f} x"
              f"  (equal: {same}){extra}")
        if not same:
            raise SystemExit(f"kernel {kernel} disagrees with sdist")


def realistic_events(ds, events_url: str, rng: np.random.Generator
                     ) -> list[tuple[str, np.ndarray]]:
    """A short and a long event: recorded ones when there is an events store."""
    qs = (("short event", 0.1), ("long event", 0.9))
    if Path(events_url).exists():
        ev = eventstore.read_events(events_url)
        ev = ev[ev["n_rows"] > 0].sort_values("n_rows", kind="stable")
        return [(f"recorded {name}", eventstore.read_activation(
            events_url, ev["event_id"].iloc[int(q * (len(ev) - 1))])) for name, q in qs]
    n_rows = ds["n_rows"].values
    nonempty = np.flatnonzero(n_rows > 0)
    by_rows = nonempty[np.argsort(n_rows[nonempty], kind="stable")]
    out = []
    for name, q in qs:
        base = activation(ds, int(by_rows[int(q * (by_rows.size - 1))]))
        out.append((f"flipped {name}", base ^ (rng.random(base.shape) < 0.01)))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--bank", default="data/demo/bank.zarr")
    p.add_argument("--events", default="data/demo/events.zarr",
                   help="events store with recorded events (optional)")
    p.add_argument("--pairs", type=int, default=2000)
    p.add_argument("--literal", type=int, default=30, help="pairs scored by the literal sdist")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--settings", default="catalog/match.yaml",
                   help="matching settings whose bus lines the matching counts")
    a = p.parse_args()
    ds = open_bank(a.bank)
    rng = np.random.default_rng(a.seed)
    n_rows = ds["n_rows"].values
    nonempty = np.flatnonzero(n_rows > 0)
    pick = rng.choice(nonempty, min(a.pairs, nonempty.size), replace=False)
    sims = [activation(ds, int(i)) for i in pick]
    lines = match_settings(a.settings).lines
    columns = line_columns(read_layout(a.bank), lines)
    for name, event in realistic_events(ds, a.events, rng):
        measure(f"realistic, {name}", event, sims, a.literal)
        if columns is not None:
            measure(f"realistic, {name}, as matched (lines: {', '.join(lines)})",
                    masked(event, columns), [masked(m, columns) for m in sims], a.literal)
        measure(f"dense, {name}", rng.random(event.shape) < 0.5,
                [rng.random(s.shape) < 0.5 for s in sims], a.literal)


if __name__ == "__main__":
    main()
