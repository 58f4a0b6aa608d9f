"""Pairs per second of a whole matching's units: the chunk-cached path of ``cavebank match
run`` against the per-unit reads it replaced, in this process, on the same plan.

    python benchmarks/bench_units.py --events EVENTS --bank BANK \
        [--settings catalog/match-motion-signal.yaml] [--days-per-batch 28]

The baseline is the unit as it was written before the bank's chunks were kept: every
unit reads its hypotheses' padded bits and, for the signal score, their padded coded
deviations (``read_deviation_rows``: every sensor, the bank's longest rows), then finds
their cells (``CellSet.from_padded`` over the padded copy) and their runs
(``SimulationSet.from_padded``). The cached path is :func:`cavebank.match.matching.score_unit`
in the plan's block-by-block order, its chunk caches cleared first. Both give every
unit's distances; they must be equal. A batch of ``--days-per-batch`` days is what the
bank's chunks are read once per; the two-year world has 27 of 28 days.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np
import pyarrow.parquet as pq

from cavebank import codes
from cavebank.forward import bank
from cavebank.inverse import eventstore
from cavebank.match import matching
from cavebank.match.sdist import SimulationSet
from cavebank.overlap import CellSet
from cavebank.settings import match_settings


def baseline_unit(plan: matching.MatchPlan, batch: str, block: int) -> np.ndarray:
    """One unit's distances (event order, then hypothesis order) by per-unit reads."""
    events = plan.events[plan.events["batch"] == batch]
    lo, hi = plan.blocks[block]
    hred = [h[(h >= lo) & (h < hi)] for h in plan.hred(events)]
    need = np.unique(np.concatenate(hred))
    bits, n_rows = bank.read_rows(plan.bank_url, need)
    sims = SimulationSet.from_padded(bits, n_rows, plan.n_sensors, plan.columns)
    matrices, coded = {}, {}
    for day in sorted(set(events["day"])):
        ids, mats = eventstore.read_day_activations(plan.events_url, day)
        matrices.update(zip(ids, mats, strict=True))
        ids, devs = eventstore.read_day_deviations(plan.events_url, day)
        coded.update(zip(ids, devs, strict=True))
    names = events["event_id"].to_numpy().astype(str)
    signal = plan.settings.rerank is not None and plan.settings.rerank.score == "signal"
    found = matching.block_distances(
        [matrices[e] for e in names], [coded[e] for e in names] if signal else None,
        [np.searchsorted(need, h) for h in hred], sims, plan.settings, plan.columns,
        lambda union: CellSet.from_padded(
            bank.read_deviation_rows(plan.bank_url, need[union], plan.columns),
            n_rows[union], codes.log_deviation),
        matching.speed_priors(plan.settings, events["speed"].to_numpy(), hred,
                              plan.index.coords["speed"].to_numpy()))
    return np.concatenate([d for h, d in zip(hred, found, strict=True) if h.size])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--events", required=True)
    p.add_argument("--bank", required=True)
    p.add_argument("--settings", default="catalog/match-motion-signal.yaml")
    p.add_argument("--days-per-batch", type=int, default=28)
    a = p.parse_args()
    s = match_settings(a.settings).model_copy(update={"days_per_batch": a.days_per_batch})
    if s.rerank is None or s.rerank.score != "signal":
        raise SystemExit(f"{a.settings}: the benchmark times the signal re-rank's reads")
    with tempfile.TemporaryDirectory() as tmp:
        plan = matching.plan_matching(a.events, a.bank, tmp, None, s)
        pairs = sum(plan.unit_pairs.values())
        print(f"{len(plan.events):,} events in {len(plan.batches)} batches x "
              f"{len(plan.blocks)} bank blocks: {len(plan.units)} units, {pairs:,} pairs "
              f"({a.settings}, {a.days_per_batch} days a batch)")
        first = plan.units[0]                       # compile the kernels outside the clock
        baseline_unit(plan, *first)
        matching.score_unit(plan, *first)
        t0 = time.perf_counter()
        want = [baseline_unit(plan, b, k) for b, k in plan.units]
        t_base = time.perf_counter() - t0
        for cache in (matching._chunk_simulations, matching._chunk_cells,
                      matching._batch_matrices, matching._batch_deviations):
            cache.cache_clear()
        t0 = time.perf_counter()
        for b, k in plan.units:
            matching.score_unit(plan, b, k)
        t_new = time.perf_counter() - t0
        for (b, k), w in zip(plan.units, want, strict=True):
            got = pq.read_table(matching._unit_path(tmp, b, k)).column("distance").to_numpy()
            if not np.array_equal(got, w):
                raise SystemExit(f"unit {b} block {k}: the cached path's distances differ")
    print(f"  per-unit reads (baseline) {pairs / t_base:12,.0f} pairs/s ({t_base:.1f} s)")
    print(f"  chunks read once          {pairs / t_new:12,.0f} pairs/s ({t_new:.1f} s, "
          f"{t_base / t_new:.1f}x; distances equal)")


if __name__ == "__main__":
    main()
