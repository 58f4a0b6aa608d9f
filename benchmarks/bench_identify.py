"""Best distance and votes of the nearest hypotheses per (event, class), the input of the
combination and the identification, against the literal row-by-row loop.

    python benchmarks/bench_identify.py [--matches DIR --bank BANK] [--literal-rows N]

Both read the same score files of a results store (the first files up to N rows for the
literal loop, which is slow) in this process, with the bank's types, ARC letters and
cat17 categories as classes; outputs compared. Then the fast one over every file, with
the votes and without them.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from cavebank.forward import bank
from cavebank.identify.combination import (
    class_codes,
    class_distances,
    class_distances_reference,
)
from cavebank.identify.evidence import VOTES


def inputs(matches: str, bank_url: str) -> tuple[list[Path], list[str], dict, dict]:
    files = sorted(Path(matches).glob("scores/*/*.parquet"))
    coords = bank.read_coordinates(bank_url)
    labels = {"type": coords["type"].to_numpy().astype(str),
              "arc": coords["arc"].to_numpy().astype(str),
              "cat17": coords["cat17"].astype(int).astype(str).to_numpy()}
    classes = {t: sorted(set(v)) for t, v in labels.items()}
    codes = {t: class_codes(labels[t], classes[t]) for t in labels}
    ids = sorted({e for f in files
                  for e in pq.read_table(f, columns=["event_id"]).column(0).to_pylist()})
    return files, ids, codes, {t: len(c) for t, c in classes.items()}


def rows(files: list[Path]) -> int:
    return sum(pq.read_metadata(f).num_rows for f in files)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--matches", default="data/demo/matches")
    p.add_argument("--bank", default="data/demo/bank.zarr")
    p.add_argument("--literal-rows", type=int, default=300_000)
    a = p.parse_args()
    files, ids, codes, n = inputs(a.matches, a.bank)
    some, total = [], 0
    for f in files:
        if total >= a.literal_rows and some:
            break
        some.append(f)
        total += pq.read_metadata(f).num_rows
    class_distances(some, ids, codes, n, VOTES)               # the files into the page cache
    t0 = time.perf_counter()
    fast = class_distances(some, ids, codes, n, VOTES)
    t_fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = class_distances_reference(some, ids, codes, n, VOTES)
    t_ref = time.perf_counter() - t0
    equal = all(np.array_equal(fast[i][t], ref[i][t]) for t in codes for i in (0, 1))
    print(f"best distance and votes per class, {a.matches}: {len(some)} score files, "
          f"{total:,} rows, {len(ids):,} events, {sum(n.values())} classes over 3 tasks, "
          f"{VOTES} nearest:")
    print(f"  literal loop {total / t_ref:14,.0f} rows/s")
    print(f"  cavebank     {total / t_fast:14,.0f} rows/s")
    print(f"  ratio        {t_ref / t_fast:14.0f} x   (outputs equal: {equal})")
    if not equal:
        raise SystemExit("fast and literal class distances disagree")
    t0 = time.perf_counter()
    class_distances(files, ids, codes, n, VOTES)
    t_all = time.perf_counter() - t0
    t0 = time.perf_counter()
    class_distances(files, ids, codes, n)
    t_plain = time.perf_counter() - t0
    print(f"  every file   {len(files)} files, {rows(files):,} rows in {t_all:.1f} s "
          f"({t_plain:.1f} s without the votes)")


if __name__ == "__main__":
    main()
