"""Pair scores per second of the sdist kernels against the literal definition.

    python benchmarks/bench_match.py [--bank data/demo-bank.zarr] [--pairs 200]

An event made from a bank matrix with 1 % of its cells flipped is scored against a random
sample of the bank's matrices by ``cavebank.match.sdist`` (the definition: the full
Hamming matrix and its diagonals, numpy) and by each kernel of ``sdist_many``, in this
process; all must agree.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cavebank.bank import activation, open_bank
from cavebank.match import sdist, sdist_many


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--bank", default="data/demo-bank.zarr")
    p.add_argument("--pairs", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    ds = open_bank(a.bank)
    rng = np.random.default_rng(a.seed)
    nonempty = np.flatnonzero(ds["n_rows"].values > 0)
    sims = [activation(ds, int(i)) for i in rng.choice(nonempty, a.pairs, replace=False)]
    event = sims[0] ^ (rng.random(sims[0].shape) < 0.01)
    n_lit = min(40, a.pairs)
    t0 = time.perf_counter()
    ref = [sdist(event, s) for s in sims[:n_lit]]
    t_lit = (time.perf_counter() - t0) / n_lit
    print(f"event {event.shape[0]} rows; {a.pairs} bank matrices, "
          f"{np.mean([s.shape[0] for s in sims]):.0f} rows on average")
    print(f"  literal sdist      {1 / t_lit:12,.0f} pairs/s")
    for kernel in ("bits", "runs"):
        sdist_many(event, sims[:2], kernel)                       # compile
        t0 = time.perf_counter()
        got = sdist_many(event, sims, kernel)
        t = (time.perf_counter() - t0) / a.pairs
        same = got[:n_lit].tolist() == ref
        print(f"  sdist_many {kernel:<6}  {1 / t:12,.0f} pairs/s  {t_lit / t:7.0f} x  "
              f"(equal: {same})")
        if not same:
            raise SystemExit(f"kernel {kernel} disagrees with sdist")


if __name__ == "__main__":
    main()
