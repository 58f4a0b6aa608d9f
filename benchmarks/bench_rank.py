"""Events ranked per second (dissimilarity groups, group ranks, the tie rule) against a
literal reading of the rule, on one batch of a results store.

    python benchmarks/bench_rank.py [--matches DIR --bank BANK] [--literal-events N]

The batch with the most score rows is read once, grouped by event as ``rank_batch``
groups it; :class:`cavebank.match.ranking.Ranker` ranks every event of it, the literal
reading (Python sets, counters and sorted lists, written from the docstring of
:mod:`cavebank.match.ranking`) the first N events, in this process; both must agree.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from cavebank.forward import bank
from cavebank.match.matching import grouped_scores, read_meta
from cavebank.match.ranking import Ranker
from cavebank.settings import TASKS


def literal(hyps: list[int], dists: list[int], labels: dict[str, np.ndarray],
            top_k: int) -> tuple:
    """Group count, H̃, top-k and per task the predicted class and every class's group
    rank, by the rule's words."""
    values = sorted(set(dists))
    group = {v: g for g, v in enumerate(values, start=1)}
    pairs = sorted(zip(dists, hyps, strict=True))
    htilde = sorted(h for d, h in pairs if d == values[0])
    out = [len(values), htilde, [h for _, h in pairs[:top_k]]]
    for task in TASKS:
        of = [(str(labels[task][h]), group[d]) for d, h in pairs]
        counts = Counter(of)
        present = {c for c, g in of if g == 1}
        best = min(present, key=lambda c: ([-counts[(c, g)] for g in group.values()], c))
        rank = {}
        for c, g in of:
            rank.setdefault(c, g)
        out.append((best, rank))
    return tuple(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--matches", default="data/demo/matches")
    p.add_argument("--bank", default=None, help="default: the one the store recorded")
    p.add_argument("--literal-events", type=int, default=100)
    a = p.parse_args()
    files = sorted(Path(a.matches).glob("scores/*/*.parquet"))
    batches = {f.parent.name for f in files}
    size = {b: sum(pq.read_metadata(f).num_rows for f in files if f.parent.name == b)
            for b in batches}
    batch = max(sorted(size), key=size.get)
    mine = [f for f in files if f.parent.name == batch]
    ids = np.array(sorted({e for f in mine
                           for e in pq.read_table(f, columns=["event_id"]).column(0)
                           .to_pylist()}))
    coords = bank.read_coordinates(a.bank or read_meta(a.matches)["bank"])
    labels = {"type": coords["type"].to_numpy().astype(str),
              "arc": coords["arc"].to_numpy().astype(str),
              "cat17": coords["cat17"].astype(int).astype(str).to_numpy()}
    scores = grouped_scores(mine, ids)
    print(f"batch {batch}: {len(ids)} events, {size[batch]:,} score rows "
          f"({size[batch] / len(ids):,.0f} per event)")
    truth = dict.fromkeys(TASKS, "")
    t0 = time.perf_counter()
    ranker = Ranker(labels)
    fast = [ranker.rank(h, d, truth, 10) for h, d in scores]
    t_fast = time.perf_counter() - t0
    n = min(a.literal_events, len(scores))
    t0 = time.perf_counter()
    slow = [literal(h.tolist(), d.tolist(), labels, 10) for h, d in scores[:n]]
    t_lit = time.perf_counter() - t0
    for (h, d), r, ref in zip(scores[:n], fast[:n], slow, strict=True):
        groups, htilde, top = ref[:3]
        assert (r.n_groups, r.htilde.tolist(), r.top_hypotheses.tolist()) == \
            (groups, htilde, top)
        for task, (best, rank) in zip(TASKS, ref[3:], strict=True):
            assert r.predicted[task] == best
            some = sorted(rank)[len(rank) // 2]
            assert ranker.rank(h, d, {**truth, task: some}, 10).group_rank[task] == rank[some]
    lit_rate, fast_rate = n / t_lit, len(fast) / t_fast
    print(f"  literal reading {lit_rate:10,.1f} events/s ({n} events)")
    print(f"  Ranker          {fast_rate:10,.1f} events/s ({len(fast)} events, the labels "
          f"coded once), {fast_rate / lit_rate:,.0f}x; outputs equal")


if __name__ == "__main__":
    main()
