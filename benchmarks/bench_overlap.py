"""Pair scores per second of the normalised scores (cavebank.overlap) against their
literal definitions, and against sdist's kernel on the same pairs.

    python benchmarks/bench_overlap.py [--space catalog/spaces/default.yaml] [--types 240]

Realistic matrices: every type of the space (or the first ``--types``) simulated with its
held deviations (:func:`cavebank.forward.simulate.simulate_deviation`) at a typical
crossing (5 m/s, 1 degree, 0.3 m off the line), with only the sensors of the matching
settings' bus lines; the event is one type's simulation at another motion (4.6 m/s,
-0.5 degree, 0.1 m), so no pair is an identity. Each score of
:func:`cavebank.overlap.score_many` scores every simulation (their cells prepared
once, timed apart, as a bank block would be); :func:`score_literal` scores the first
``--literal`` of them, in this process; both must agree.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cavebank.forward.bank import sensor_model
from cavebank.forward.hypotheses import load_space
from cavebank.forward.simulate import Motion, simulate_deviation
from cavebank.match.sdist import SimulationSet, sdist_many
from cavebank.overlap import SCORES, CellSet, log_deviation, score_literal, score_many
from cavebank.scene.field import line_columns, load_layout
from cavebank.scene.objects import load_objects
from cavebank.settings import match_settings


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--space", default="catalog/spaces/default.yaml")
    p.add_argument("--settings", default="catalog/match.yaml")
    p.add_argument("--types", type=int, default=240)
    p.add_argument("--literal", type=int, default=20)
    p.add_argument("--scale-nt", type=float, default=40.0)
    a = p.parse_args()
    objects = load_objects()
    space = load_space(a.space, objects)
    layout, model = load_layout(space.layout), sensor_model(space)
    columns = line_columns(layout, match_settings(a.settings).lines)
    keep = np.ones(layout.n_sensors, bool) if columns is None else columns
    types = list(space.types)[:a.types]
    crossing = Motion(1, 5.0, 1.0, 0.3, space.start_position)
    devs = [np.where(keep, simulate_deviation(objects[t], layout, crossing, model,
                                              np.random.default_rng(i)), 0.0)
            for i, t in enumerate(types)]
    other = Motion(1, 4.6, -0.5, 0.1, space.start_position)
    event = np.where(keep, simulate_deviation(objects[types[len(types) // 2]], layout, other,
                                              model, np.random.default_rng(99)), 0.0)
    print(f"event {event.shape[0]} rows against {len(devs)} simulations of "
          f"{np.mean([d.shape[0] for d in devs]):.0f} rows on average, "
          f"{int(keep.sum())} sensors counted")
    sims = SimulationSet.from_matrices([d > 0 for d in devs], layout.n_sensors)
    sdist_many(event > 0, sims)
    t0 = time.perf_counter()
    sdist_many(event > 0, sims)
    t_sdist = (time.perf_counter() - t0) / len(devs)
    print(f"  sdist (runs)          {1 / t_sdist:12,.0f} pairs/s")
    for kind in SCORES:
        inputs = [log_deviation(d, a.scale_nt) for d in devs] if kind == "signal" \
            else [d > 0 for d in devs]
        e = log_deviation(event, a.scale_nt) if kind == "signal" else event > 0
        t0 = time.perf_counter()
        cells = CellSet.from_matrices(inputs, layout.n_sensors)
        t_prep = time.perf_counter() - t0
        score_many(kind, e, CellSet.from_matrices(inputs[:2], layout.n_sensors))   # compile
        t0 = time.perf_counter()
        got = score_many(kind, e, cells)
        t_fast = (time.perf_counter() - t0) / len(devs)
        n = min(a.literal, len(devs))
        t0 = time.perf_counter()
        ref = np.array([score_literal(kind, e, s) for s in inputs[:n]])
        t_lit = (time.perf_counter() - t0) / n
        same = bool(np.allclose(got[:n], ref, rtol=1e-12, atol=1e-12))
        print(f"  {kind:<9} literal {1 / t_lit:10,.0f} pairs/s, compiled {1 / t_fast:10,.0f} "
              f"pairs/s: {t_lit / t_fast:7,.0f} x (equal: {same}); "
              f"{t_fast / t_sdist:4.1f} x sdist's time; prepared at {len(devs) / t_prep:,.0f}/s")
        if not same:
            raise SystemExit(f"score {kind} disagrees with its definition")


if __name__ == "__main__":
    main()
