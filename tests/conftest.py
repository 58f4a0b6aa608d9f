"""Shared fixtures: the catalog, layouts, small spaces, an isolated Prefect."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import yaml

# Prefect keeps its database under PREFECT_HOME: never the user's, never shared.
os.environ.setdefault("PREFECT_HOME", tempfile.mkdtemp(prefix="cavebank-prefect-"))
os.environ["DO_NOT_TRACK"] = "1"
os.environ["PREFECT_SERVER_ANALYTICS_ENABLED"] = "false"
os.environ.pop("CAVEBANK_DASK_SCHEDULER", None)

from cavebank.scene.field import load_layout  # noqa: E402
from cavebank.scene.objects import load_objects  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


#: the files that take longest (docs/measurements.md, "Set-up"), to start first: under
#: ``--dist loadfile`` each file goes whole to one worker, and the longest started last
#: kept the other worker idle for its last 12 min (longest processing time first).
#: ``make test`` passes ``--no-loadscope-reorder``: xdist would otherwise hand the files
#: out by their number of tests, the one-test end-to-end file last.
LONGEST_FIRST = ("tests/flows/test_pipeline.py", "tests/flows/test_sweep.py")


def pytest_collection_modifyitems(config, items):
    """The longest files first, then the other end-to-end (``slow``) ones, then the rest,
    each in its collection order."""
    def rank(item) -> int:
        path = Path(str(item.fspath)).resolve().relative_to(ROOT).as_posix()
        if path in LONGEST_FIRST:
            return LONGEST_FIRST.index(path)
        return len(LONGEST_FIRST) + (0 if item.get_closest_marker("slow") else 1)

    items.sort(key=rank)


@pytest.fixture(scope="session")
def objects():
    return load_objects()


@pytest.fixture(scope="session")
def paper():
    return load_layout("paper")


@pytest.fixture(scope="session")
def prefect_api():
    """One Prefect test API for the whole session; yields its URL."""
    from prefect.settings import PREFECT_API_URL
    from prefect.testing.utilities import prefect_test_harness

    with prefect_test_harness(server_startup_timeout=120):
        yield PREFECT_API_URL.value()
        drain_prefect_workers(timeout_s=30.0)


def drain_prefect_workers(timeout_s: float) -> None:
    """Prefect's log and event workers stopped, waiting at most ``timeout_s`` each, before
    the harness drains them without a bound. An events worker is memoized without its API
    URL, so one made while a test ran its own server keeps sending there after that
    server is gone, a client timeout per event (opsmill/infrahub#10541): the session's
    teardown then hung with every test passed. ``drain_all`` evicts the instances first,
    so the harness's own drain finds none left to wait for."""
    from prefect.events.worker import EventsWorker
    from prefect.logging.handlers import APILogWorker

    for worker in (APILogWorker, EventsWorker):
        worker.drain_all(timeout=timeout_s)


SMALL_SPACE = {
    "name": "small", "layout": "paper",
    "objects": {"types": ["A320", "CRJ9", "A388"], "vehicles": ["TUG"]},
    "directions": [1, -1], "speeds_mps": [4, 9], "angles_deg": [0, 3],
    "offsets_m": [0.0, 1.0], "start_position_m": 120, "detection_range_m": 1.2,
    "noise_level": 0.05, "dt_s": 0.1, "seed": 3, "chunk_size": 8,
}


@pytest.fixture
def write_space(tmp_path):
    """Write a space YAML from SMALL_SPACE with overrides; returns its path."""

    def write(name: str = "space.yaml", **overrides) -> Path:
        doc = {**SMALL_SPACE, **overrides}
        doc = {k: v for k, v in doc.items() if v is not None}
        path = tmp_path / name
        path.write_text(yaml.safe_dump(doc))
        return path

    return write


def assert_same_store(a: str, b: str) -> None:
    """Two Zarr groups hold the same arrays (names, dtypes, chunks, values) and attributes."""
    import numpy as np
    import zarr

    ga, gb = zarr.open_group(a, mode="r"), zarr.open_group(b, mode="r")
    assert dict(ga.attrs) == dict(gb.attrs)
    names = sorted(k for k, _ in ga.arrays())
    assert names == sorted(k for k, _ in gb.arrays())
    for name in names:
        x, y = ga[name], gb[name]
        assert (x.dtype, x.shape, x.chunks) == (y.dtype, y.shape, y.chunks), name
        assert dict(x.attrs) == dict(y.attrs), name
        assert np.array_equal(x[...], y[...]), name


def run_and_kill(cmd: list[str], env: dict, progress, at_least: int,
                 timeout_s: float = 240.0) -> None:
    """Start ``cmd`` in its own process group and SIGKILL the whole group as soon as
    ``progress()`` (a count read from the store it writes) reaches ``at_least``. A command
    that ends before that fails the test with its exit status and the end of its stderr."""
    import os
    import signal
    import subprocess
    import tempfile
    import time

    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(cmd, env=env, start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=err)
        deadline = time.monotonic() + timeout_s
        reached = False
        try:
            while time.monotonic() < deadline and proc.poll() is None:
                try:
                    reached = progress() >= at_least
                except Exception:  # noqa: BLE001 - the store may not exist yet
                    pass
                if reached:
                    break
                time.sleep(0.05)
        finally:
            ended = proc.poll()
            if ended is None:
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        if ended is not None and not reached:
            err.seek(0)
            tail = err.read().decode(errors="replace")[-3000:]
            raise AssertionError(f"{' '.join(cmd[:4])} ended (status {ended}) before it "
                                 f"was killed:\n{tail}")


def demo_world_archive(tmp: Path, name: str, days: int, movements: tuple[int, int],
                       generate: int | None = None):
    """A world derived from the demo world (``days`` long, ``movements`` a day) and an
    archive holding its first ``generate`` days (all by default); returns (url, plan)."""
    from cavebank.world import history

    world = tmp / f"{name}.yaml"
    world.write_text(yaml.safe_dump({
        "base": str(ROOT / "catalog" / "worlds" / "demo.yaml"), "name": name, "days": days,
        "traffic": {"movements_per_day": {"min": movements[0], "max": movements[1]}}}))
    url = str(tmp / f"{name}-archive")
    plan = history.plan_history(str(world), url)
    for i in plan.pending[:generate]:
        history.generate_and_write_day(i, plan)
    return url, plan


def demo_world_events(tmp: Path, name: str, days: int, movements: tuple[int, int],
                      settings=None) -> tuple[str, str]:
    """A world of :func:`demo_world_archive` and the inverse run over all its days (with
    ``settings``, default ``catalog/inverse.yaml``); returns (archive url, events url)."""
    from cavebank.inverse import run as inverse

    archive_url, _ = demo_world_archive(tmp, name, days, movements)
    events_url = str(tmp / f"{name}-events.zarr")
    plan = inverse.plan_inverse(archive_url, events_url, settings=settings)
    for d in plan.pending:
        inverse.process_day(d, plan)
    return archive_url, events_url


def archive_with_log(layout, url: str, objects: list[str]) -> None:
    """An archive of ``layout`` at ``url`` holding one day (2025-06-02) of 20 seeded
    readings and a movement log of ``objects``, one movement a minute from 10:00 UTC."""
    import datetime as dt

    import numpy as np
    import pandas as pd

    from cavebank.readings import archive
    archive.create_archive(url, layout)
    log = pd.DataFrame([{c: None for c in archive.MOVEMENT_COLUMNS}] * len(objects))
    log["movement_id"] = [f"m{i}" for i in range(len(objects))]
    log["t_enter"] = pd.to_datetime(["2025-06-02T10:00Z"] * len(objects)) + \
        pd.to_timedelta(np.arange(len(objects)), unit="min")
    log["object"] = objects
    rng = np.random.default_rng(0)
    t = np.sort(np.datetime64("2025-06-02", "ns").astype(np.int64)
                + rng.integers(0, 86400 * 10**9, 20))
    archive.write_batch(url, dt.date(2025, 6, 2), "world", t,
                        rng.integers(0, 121, 20).astype(np.int16), rng.normal(0, 3e4, (20, 3)),
                        {}, log)


def small_calibration(path: Path, **over) -> Path:
    """Calibration settings for a small test world (few passes and cells), written to
    ``path`` with ``over`` replacing keys."""
    doc = {"max_per_type": 4, "max_events": 40, "seed": 0, "margin_s": 2.0, "row_step": 3,
           "max_cells": 100_000, "scale_nT": 40.0, "gear_height_m": {"min": 0.2, "max": 1.0},
           "earth_field": {"inclination_deg": 66.0, "declination_deg": 0.0},
           "type_factors": "one",
           "type_geometry": {"method": "passes", "min_passes": 3, "rounds": 1,
                             "log_step": 0.2, "engine_step_m": 1.0,
                             "engine_height_log_step": 0.2, "engine_lateral_log_step": 0.1,
                             "workers": 1,
                             "ranking": {"events": 40, "seed": 0, "min_events": 2, "top": 3,
                                         "objective": "graded", "thieves": 2,
                                         "lines": None, "folds": 2}}}
    path.write_text(yaml.safe_dump({**doc, **over}))
    return path


def saved_split(events_url: str, archive_url: str, models: Path,
                min_type_count: int = 2) -> Path:
    """A models folder holding only the split that ``cavebank train`` saves (the
    labelled events, by day), for the stages that read it."""
    from cavebank.classify.dataset import label_events, save_labels
    from cavebank.inverse import eventstore
    from cavebank.readings import archive

    models.mkdir(parents=True, exist_ok=True)
    _, labels = label_events(eventstore.read_events(events_url),
                             archive.read_movements(archive_url), min_type_count)
    save_labels(labels, models)
    return models


@pytest.fixture(scope="session")
def demo_bank(objects, tmp_path_factory):
    """The demo bank (catalog/spaces/demo.yaml), built in process; yields its URL."""
    from cavebank.forward import bank
    from cavebank.forward.hypotheses import load_space

    plan = bank.plan_bank(load_space(ROOT / "catalog" / "spaces" / "demo.yaml", objects),
                          objects)
    url = str(tmp_path_factory.mktemp("bank") / "demo-bank.zarr")
    bank.create_store(url, plan)
    for c in range(plan.n_chunks):
        bank.build_chunk(c, url, plan)
    bank.consolidate(url)                 # as the flow finishes it
    return url


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_worker_processes():
    """A real ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1; yields
    the address and the worker processes (a test may kill one)."""
    from distributed import Client

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    bindir = os.path.dirname(sys.executable)
    scheduler = subprocess.Popen([os.path.join(bindir, "dask"), "scheduler", "--host",
                                  "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers = [subprocess.Popen(
        [os.path.join(bindir, "dask"), "worker", address, "--nthreads", "1",
         "--host", "127.0.0.1", "--no-dashboard", "--no-nanny"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for _ in range(2)]
    try:
        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        for p in [*workers, scheduler]:
            if p.poll() is None:
                p.terminate()
        deadline = time.monotonic() + 5      # a worker still closing after 5 s: stop it
        for p in [*workers, scheduler]:
            try:
                p.wait(timeout=max(deadline - time.monotonic(), 0.1))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture
def dask_processes(dask_worker_processes):
    """The address of a real ``dask scheduler`` with two ``dask worker`` processes."""
    return dask_worker_processes[0]
