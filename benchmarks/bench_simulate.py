"""Forward-model throughput against the literal shapely baseline, and the default bank.

    python benchmarks/bench_simulate.py [--sample 40] [--no-bank]

1. Simulations per second of ``cavebank.forward.simulate.simulate`` and of the literal
   reference ``simulate_literal`` (shapely distance per sensor, part and step) on the
   same random sample of default-space hypotheses, in this process; both must agree.
   Once with the prior's scalar model, once with the vector model that a calibration
   fits (point dipoles along an Earth field 64 degrees below the horizontal, 8 degrees
   off the guiding line; the two-year world's calibrations find 31-66 degrees).
2. The wall time of the whole default bank built by the Prefect flow on a LocalCluster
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
    if not a.no_bank:
        b = default_bank()
        print(f"default bank: {b['hypotheses']:,} hypotheses in {b['wall_s']:.0f} s wall "
              f"({b['hypotheses'] / b['wall_s']:.0f} hypotheses/s including Prefect and "
              f"LocalCluster start-up), store {b['store_mb']:.0f} MiB")


if __name__ == "__main__":
    main()
