"""Forward-model throughput against the literal shapely baseline, and the default bank.

    python benchmarks/bench_simulate.py [--sample 40] [--no-bank]

1. Simulations per second of ``cavebank.forward.simulate.simulate`` and of the literal
   reference ``simulate_literal`` (shapely distance per sensor, part and step) on the
   same random sample of default-space hypotheses, in this process; both must agree.
   Once with the prior's scalar model, once with the vector model that a calibration
   fits (point dipoles along an Earth field 64 degrees below the horizontal, 8 degrees
   off the guiding line; the two-year world's calibrations find 31-66 degrees).
2. The workers' allocator: the first chunks of the default bank simulated and written on
   a 2-worker LocalCluster as Dask starts one (its nanny's ``MALLOC_TRIM_THRESHOLD_``,
   the baseline) and as ``cavebank.compute.dask_client`` starts one (glibc's thresholds
   as a plain process has them, :func:`cavebank.compute.tune_allocator`), in this
   process; the stores must hold the same bits.
3. The wall time of the whole default bank built by the Prefect flow on a LocalCluster
   (what ``make bank`` runs), with its store size.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from cavebank.forward import bank
from cavebank.forward.hypotheses import load_space
from cavebank.forward.simulate import Motion, simulate, simulate_literal
from cavebank.scene.objects import CATALOG, load_objects


def throughput(sample: int, seed: int, earth_field: tuple[float, float] | None) -> dict:
    objects = load_objects()
    space = load_space(CATALOG / "spaces" / "default.yaml", objects)
    plan = bank.plan_bank(space, objects)
    model = dataclasses.replace(plan.model, earth_field=earth_field)
    rows = np.random.default_rng(seed).choice(len(plan.hypotheses), sample, replace=False)
    cases = []
    for i in rows:
        h = plan.hypotheses.iloc[int(i)]
        cases.append((int(i), plan.objects[h.type],
                      Motion(int(h.direction), float(h.speed), float(h.angle), float(h.offset),
                             space.start_position)))

    def run(fn):
        t0 = time.perf_counter()
        out = [fn(o, plan.layout, m, model, np.random.default_rng([space.seed, i]))
               for i, o, m in cases]
        return out, time.perf_counter() - t0

    fast, _ = run(simulate)
    repeats = 20
    t_fast = min(run(simulate)[1] for _ in range(repeats))
    literal, t_lit = run(simulate_literal)
    equal = all(np.array_equal(a, b) for a, b in zip(fast, literal, strict=True))
    return {"sample": sample, "fast_per_s": sample / t_fast, "literal_per_s": sample / t_lit,
            "ratio": t_lit / t_fast, "equal": equal,
            "mean_rows": float(np.mean([b.shape[0] for b in fast]))}


def allocator(n_chunks: int) -> dict:
    """Chunks per second of the default bank's first ``n_chunks`` on Dask's own worker
    allocator and on cavebank's."""
    from distributed import Client, LocalCluster, wait

    from cavebank.compute import dask_client

    objects = load_objects()
    plan = bank.plan_bank(load_space(CATALOG / "spaces" / "default.yaml", objects), objects)
    tmp = Path(tempfile.mkdtemp(prefix="cavebank-bench-"))

    def build(client, name: str) -> float:
        out = str(tmp / name)
        bank.create_store(out, plan)
        shared = client.scatter(plan, broadcast=True)
        wait([client.submit(bank.build_chunk, c, out, shared, pure=False)
              for c in range(2)])                       # compiled and warm on each worker
        t0 = time.perf_counter()
        wait([client.submit(bank.build_chunk, c, out, shared, pure=False)
              for c in range(n_chunks)])
        return time.perf_counter() - t0

    try:
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          host="127.0.0.1", dashboard_address="127.0.0.1:0") as cluster, \
                Client(cluster) as client:
            t_dask = build(client, "dask.zarr")
        with dask_client(n_workers=2) as client:
            t_tuned = build(client, "tuned.zarr")
        import zarr
        equal = all(np.array_equal(zarr.open_group(str(tmp / "dask.zarr"), mode="r")[a][:],
                                   zarr.open_group(str(tmp / "tuned.zarr"), mode="r")[a][:])
                    for a in ("bits", "n_rows"))
        return {"chunks": n_chunks, "hypotheses": n_chunks * plan.space.chunk_size,
                "dask_s": t_dask, "tuned_s": t_tuned, "equal": equal}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def default_bank() -> dict:
    from flows.bank import build_bank

    tmp = Path(tempfile.mkdtemp(prefix="cavebank-bench-"))
    out = str(tmp / "default-bank.zarr")
    try:
        t0 = time.perf_counter()
        summary = build_bank(space=str(CATALOG / "spaces" / "default.yaml"), out=out)
        wall = time.perf_counter() - t0
        size = sum(f.stat().st_size for f in Path(out).rglob("*") if f.is_file())
        return {"hypotheses": summary["hypotheses"], "wall_s": wall,
                "simulate_s": summary["wall_s"], "store_mb": size / 2**20}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--sample", type=int, default=40)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--chunks", type=int, default=40,
                   help="bank chunks of the allocator comparison")
    p.add_argument("--no-bank", action="store_true", help="skip the full default bank")
    a = p.parse_args()
    os.environ.setdefault("DO_NOT_TRACK", "1")
    for name, field in (("scalar model", None), ("vector model", (64.0, 8.0))):
        r = throughput(a.sample, a.seed, field)
        print(f"forward model, {name}, {r['sample']} default-space hypotheses "
              f"(mean {r['mean_rows']:.0f} rows x 121 sensors):")
        print(f"  literal shapely baseline  {r['literal_per_s']:10.1f} simulations/s")
        print(f"  cavebank.forward.simulate {r['fast_per_s']:10.1f} simulations/s")
        print(f"  ratio                     {r['ratio']:10.0f} x   (outputs equal: {r['equal']})")
        if not r["equal"]:
            raise SystemExit(f"fast and literal forward models disagree ({name})")
    r = allocator(a.chunks)
    print(f"bank chunks on a 2-worker LocalCluster, {r['chunks']} chunks "
          f"({r['hypotheses']:,} hypotheses):")
    print(f"  Dask's worker allocator   {r['hypotheses'] / r['dask_s']:10.1f} hypotheses/s")
    print(f"  cavebank.compute's        {r['hypotheses'] / r['tuned_s']:10.1f} hypotheses/s")
    print(f"  ratio                     {r['dask_s'] / r['tuned_s']:10.1f} x   "
          f"(bits equal: {r['equal']})")
    if not r["equal"]:
        raise SystemExit("the allocator changed the bank's bits")
    if not a.no_bank:
        b = default_bank()
        print(f"default bank: {b['hypotheses']:,} hypotheses in {b['wall_s']:.0f} s wall "
              f"({b['hypotheses'] / b['wall_s']:.0f} hypotheses/s including Prefect and "
              f"LocalCluster start-up), store {b['store_mb']:.0f} MiB")


if __name__ == "__main__":
    main()
