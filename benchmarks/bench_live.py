"""Latency and throughput of ``cavebank live`` with the default bank (107,360
hypotheses), against the batch path on the same readings.

    python benchmarks/bench_live.py [--config catalog/pipelines/live.yaml] [--day D]
        [--hours 1] [--speed 10] [--out data/live-bench]

Needs the pipeline's stores (``cavebank pipeline run --config catalog/pipelines/live.yaml``,
which ``make bench-live`` runs first). Two runs, each in a fresh inbox and live folder:

1. **Real time.** The busiest ``--hours`` of the day (the archive's busiest day unless
   ``--day``) written into the inbox by a second process at ``--speed`` times real time,
   in batches every 50 ms, as a gateway appends lines. For every event: the time from the
   write of its last reading to its first identification row (provisional while fusion
   waits) and to its final row, p50, p95 and max, the final one split into the wait for
   its segment to close (rule 2), for fusion and the motion's readings (rules 5 and 6) and
   the identification itself; the largest lag of the live path's reading behind the
   writer (the queue).
2. **As fast as it can be written.** The whole day, closed by the next day's first
   heartbeat: wall time to the last identification, the speed against real time, and
   whether the rows equal the batch path's rows of that day.

The literal baseline, in this process: the batch path's detection of the same day
(``cavebank.inverse.run.process_day`` into a scratch events store), the first stage of
the nightly flow, which runs after midnight. Peak memory: this process (the live path;
the writer is another process).
"""

from __future__ import annotations

import argparse
import datetime as dt
import multiprocessing as mp
import resource
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from cavebank.identify.identification import read_identification, read_live
from cavebank.inverse import run as inverse
from cavebank.live.replay import day_readings, replay
from cavebank.live.service import Live
from cavebank.readings import archive
from cavebank.settings import inverse_settings, pipeline_settings


def busiest(archive_url: str) -> dt.date:
    """The archive day with the most readings."""
    days = archive.days(archive_url)
    return max(days, key=lambda d: archive.read_day(archive_url, d)[0].size)


def window(t: np.ndarray, hours: float) -> tuple[int, int]:
    """Index range of the ``hours`` with the most readings."""
    span = int(hours * 3600e9)
    ends = np.searchsorted(t, t + span)
    i = int(np.argmax(ends - np.arange(t.size)))
    return i, int(ends[i])


def _writer(time_ns, lines, target, speed, log_path) -> None:
    log: list = []
    replay(time_ns, lines, target, speed, log=log)
    pd.DataFrame(log, columns=["t_ns", "wall"]).to_csv(log_path, index=False)


def run_once(cfg: str, t: np.ndarray, lines: list[str], speed: float | None, folder: Path
             ) -> dict:
    """One replay into a fresh inbox, the live path in this process."""
    c = pipeline_settings(cfg)
    for p in (Path(c.identification) / "live", Path(c.data) / "live"):
        shutil.rmtree(p, ignore_errors=True)
    inbox = folder / "inbox"
    shutil.rmtree(inbox, ignore_errors=True)
    inbox.mkdir(parents=True)
    t0 = time.perf_counter()
    live = Live(cfg, inbox, echo=False)
    load_s = time.perf_counter() - t0
    log_path = folder / "writer.csv"
    w = mp.get_context("spawn").Process(target=_writer, args=(
        t, lines, inbox / "gateway.csv", speed, log_path))
    start = time.time()
    w.start()
    reads = []
    while True:
        alive = w.is_alive()
        if live.step():
            reads.append((live.stream.watermark[0], time.time()))
        elif not alive:
            break
        else:
            time.sleep(0.02)
    w.join()
    end = time.time()
    writes = pd.read_csv(log_path)
    lat = pd.read_csv(Path(c.data) / "live" / "latency.csv")
    # each event's last reading was written with the first batch reaching its time
    k = np.searchsorted(writes["t_ns"].to_numpy(), lat["t_end_ns"].to_numpy())
    ok = k < len(writes)
    lat = lat[ok].assign(wrote=writes["wall"].to_numpy()[k[ok]])
    final = lat[lat["kind"] == "final"].set_index("event_id")
    first = lat.sort_values("written").groupby("event_id").first()
    rd = pd.DataFrame(reads, columns=["t_ns", "wall"])
    kk = np.minimum(np.searchsorted(writes["t_ns"].to_numpy(), rd["t_ns"].to_numpy()),
                    len(writes) - 1)
    queue = (rd["wall"] - writes["wall"].to_numpy()[kk]).clip(lower=0)
    early = lat[lat["kind"] == "provisional"]

    def q(x: pd.Series, p: float) -> float:
        return float(x.quantile(p)) if len(x) else float("nan")

    total = final["written"] - final["wrote"]
    answer = first["written"] - first["wrote"]
    return {"events": len(final), "load_s": load_s, "wall_s": end - start,
            "span_s": (t[-1] - t[0]) / 1e9, "provisional": len(early),
            "first_p50": q(answer, 0.5), "first_p95": q(answer, 0.95),
            "first_max": float(answer.max()) if len(answer) else float("nan"),
            "p50": q(total, 0.5), "p95": q(total, 0.95),
            "max": float(total.max()) if len(total) else float("nan"),
            "segment_p95": q(final["closed"] - final["wrote"], 0.95),
            "fusion_p50": q(final["given"] - final["closed"], 0.5),
            "fusion_p95": q(final["given"] - final["closed"], 0.95),
            "identify_p50": q(lat["written"] - lat["given"], 0.5),
            "identify_p95": q(lat["written"] - lat["given"], 0.95),
            "queue_max_s": float(queue.max()) if len(queue) else 0.0,
            "last_row": float(final["written"].max() - start) if len(final) else float("nan")}


def batch_detection_s(cfg: str, day: dt.date) -> tuple[float, int]:
    """The literal baseline: the batch path's detection of the day, in this process."""
    c = pipeline_settings(cfg)
    with tempfile.TemporaryDirectory() as tmp:
        plan = inverse.plan_inverse(c.archive, f"{tmp}/events.zarr",
                                    settings=inverse_settings(c.inverse))
        t0 = time.perf_counter()
        n = inverse.process_day(day, plan)
        return time.perf_counter() - t0, n


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", default="catalog/pipelines/live.yaml")
    p.add_argument("--day", type=dt.date.fromisoformat)
    p.add_argument("--hours", type=float, default=1.0)
    p.add_argument("--speed", type=float, default=10.0)
    p.add_argument("--out", default="data/live-bench")
    a = p.parse_args()
    c = pipeline_settings(a.config)
    day = a.day or busiest(c.archive)
    folder = Path(a.out)
    folder.mkdir(parents=True, exist_ok=True)
    t, lines = day_readings(c.archive, day)
    base_s, n_events = batch_detection_s(a.config, day)
    print(f"{day}: {len(lines):,} readings, {n_events} events; batch detection of the day "
          f"(literal baseline, this process): {base_s:.1f} s")
    lo, hi = window(t[:-1], a.hours)
    r = run_once(a.config, t[lo:hi], lines[lo:hi], a.speed, folder)
    print(f"\n{a.speed:g}x real time, the busiest {a.hours:g} h ({hi - lo:,} readings, "
          f"{r['events']} events), bank loaded in {r['load_s']:.1f} s:")
    print(f"  last reading written -> first identification row (provisional where fusion "
          f"still waits, {r['provisional']} rows): p50 {r['first_p50']:.2f} s, p95 "
          f"{r['first_p95']:.2f} s, max {r['first_max']:.2f} s")
    print(f"  last reading written -> final identification row: p50 {r['p50']:.2f} s, "
          f"p95 {r['p95']:.2f} s, max {r['max']:.2f} s")
    print(f"  of which: segment closed (rule 2) p95 {r['segment_p95']:.2f} s; fusion and "
          f"motion readings (rules 5-6) p50 {r['fusion_p50']:.2f} s, p95 "
          f"{r['fusion_p95']:.2f} s; identifying a row p50 {r['identify_p50'] * 1e3:.0f} ms, "
          f"p95 {r['identify_p95'] * 1e3:.0f} ms")
    print(f"  the live path's reading behind the writer: at most {r['queue_max_s']:.2f} s")
    whole = run_once(a.config, t, lines, None, folder)
    rows = read_live(c.identification, day)
    batch = read_identification(c.identification)
    batch = batch[[pd.Timestamp(x).date() == day for x in batch["day"]]]
    same = list(rows["event_id"]) == list(batch["event_id"]) and all(
        [str(x) for x in rows[k]] == [str(x) for x in batch[k]]
        for k in ("type", "cat17", "arc", "top_hypotheses", "top_distances"))
    print(f"\nthe whole day as fast as it can be written: {whole['events']} events "
          f"identified {whole['last_row']:.1f} s after the first write "
          f"({whole['span_s'] / whole['last_row']:.0f}x real time; the batch detection "
          f"alone took {base_s:.1f} s, {whole['last_row'] / base_s:.2f}x of it); reading "
          f"behind the writer at most {whole['queue_max_s']:.1f} s; rows equal the batch "
          f"path's: {same}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory of the live path (this process): {peak:,.0f} MB")


if __name__ == "__main__":
    main()
