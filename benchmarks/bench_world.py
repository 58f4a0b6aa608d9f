"""Scale of the historical world: wall time, peak memory and store size of a full run.

    python benchmarks/bench_world.py [--world catalog/worlds/default.yaml] [--archive DIR]

Runs the ``generate-history`` flow (Prefect, LocalCluster) on the world and samples the
resident memory of this process and all its children (the Dask workers) every 0.5 s.
Goal for the two-year default world on 2 cores: <= 30 minutes, <= 4 GB peak.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import threading
import time
from pathlib import Path

import psutil


def tree_rss() -> int:
    """Resident bytes of this process and all its descendants."""
    me = psutil.Process()
    total = me.memory_info().rss
    for child in me.children(recursive=True):
        try:
            total += child.memory_info().rss
        except psutil.NoSuchProcess:
            pass
    return total


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--world", default="catalog/worlds/default.yaml")
    p.add_argument("--archive", help="keep the archive here (default: a temporary folder)")
    a = p.parse_args()
    os.environ.setdefault("DO_NOT_TRACK", "1")
    from cavebank.readings import archive
    from flows.history import generate_history

    tmp = None if a.archive else Path(tempfile.mkdtemp(prefix="cavebank-world-"))
    out = a.archive or str(tmp / "archive")
    peak = [0]
    stop = threading.Event()

    def sample() -> None:
        while not stop.is_set():
            peak[0] = max(peak[0], tree_rss())
            time.sleep(0.5)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    t0 = time.perf_counter()
    try:
        summary = generate_history(world=a.world, archive=out)
        wall = time.perf_counter() - t0
        stop.set()
        sampler.join()
        size = sum(f.stat().st_size for f in Path(out).rglob("*") if f.is_file())
        n_days = len(archive.days(out))
        n_moves = len(archive.read_movements(out))
        print(f"world {summary['world']}: {n_days} days, {n_moves:,} movements, "
              f"{summary['generated']} generated in {wall / 60:.1f} min wall; "
              f"peak memory {peak[0] / 2**30:.2f} GiB (all processes); "
              f"store {size / 2**30:.2f} GiB ({size / max(n_days, 1) / 2**20:.1f} MiB/day)")
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
