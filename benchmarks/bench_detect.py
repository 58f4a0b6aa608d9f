"""Detection throughput against the literal z-score loop, and the whole archive.

    python benchmarks/bench_detect.py [--archive DIR --events OUT]

1. The smoothed z-score of every sensor of one demo-world day (its real irregular
   samples): the compiled loop against the literal Python loop, in this process, same
   inputs, outputs compared.
2. With ``--archive``: the ``inverse`` flow over the whole archive (Prefect, LocalCluster),
   wall time and the evaluation against the movement log.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from cavebank.inverse.detect import deviation
from cavebank.scene.field import load_layout
from cavebank.scene.objects import CATALOG, load_objects
from cavebank.settings import inverse_settings
from cavebank.world.generation import generate_day, load_world
from cavebank.zscore import smoothed_zscore, smoothed_zscore_reference


def zscore_ratio() -> dict:
    layout = load_layout("paper")
    readings, _ = generate_day(load_world(CATALOG / "worlds" / "demo.yaml"), load_objects(),
                               layout, 0)
    det = inverse_settings().detection
    series = []
    for j in range(layout.n_sensors):
        xyz = readings.xyz[readings.sensor == j]
        series.append(deviation(xyz, np.median(xyz, axis=0)))
    n = sum(len(s) for s in series)
    smoothed_zscore(series[0], det.lag, det.threshold, det.influence)   # compile
    t0 = time.perf_counter()
    fast = [smoothed_zscore(s, det.lag, det.threshold, det.influence) for s in series]
    t_fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = [smoothed_zscore_reference(s, det.lag, det.threshold, det.influence) for s in series]
    t_ref = time.perf_counter() - t0
    equal = all(np.array_equal(a, b) for a, b in zip(fast, ref, strict=True))
    return {"samples": n, "fast_per_s": n / t_fast, "literal_per_s": n / t_ref,
            "ratio": t_ref / t_fast, "equal": equal, "lag": det.lag}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--archive")
    p.add_argument("--events")
    a = p.parse_args()
    os.environ.setdefault("DO_NOT_TRACK", "1")
    r = zscore_ratio()
    print(f"smoothed z-score, one demo day: {r['samples']:,} samples of 121 sensors, "
          f"lag {r['lag']}:")
    print(f"  literal loop        {r['literal_per_s']:14,.0f} samples/s")
    print(f"  cavebank (compiled) {r['fast_per_s']:14,.0f} samples/s")
    print(f"  ratio               {r['ratio']:14.0f} x   (outputs equal: {r['equal']})")
    if not r["equal"]:
        raise SystemExit("fast and literal z-score disagree")
    if a.archive:
        from cavebank.inverse.evaluation import text
        from flows.inverse import run_inverse

        t0 = time.perf_counter()
        figures = run_inverse(archive=a.archive, events=a.events or f"{a.archive}-events.zarr")
        print(f"inverse flow over {a.archive}: {(time.perf_counter() - t0) / 60:.1f} min wall")
        print(text(figures))


if __name__ == "__main__":
    main()
