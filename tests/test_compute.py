"""Where Dask work runs: the workers' allocator (cavebank.compute)."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import textwrap

import pytest
from distributed import Client, LocalCluster

from cavebank import compute

PAGE = os.sysconf("SC_PAGE_SIZE")
BLOCK = 2**20                       # bytes: 8 times glibc's fixed mmap threshold


def faults_per_block(n: int = 40, size: int = BLOCK) -> float:
    """Minor page faults per allocation of ``size`` bytes written whole and freed."""
    import resource

    import numpy as np

    np.ones(size // 8)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(n):
        a = np.ones(size // 8)
        del a
    return (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / n


needs_glibc = pytest.mark.skipif(
    platform.system() != "Linux" or platform.libc_ver()[0] != "glibc",
    reason="mallopt is glibc's")


def _faults_in_subprocess(tune: bool) -> float:
    """Faults per block in a fresh interpreter started as a Dask nanny starts a worker
    (``MALLOC_TRIM_THRESHOLD_=65536``), with or without :func:`compute.tune_allocator`."""
    code = textwrap.dedent(f"""
        from cavebank import compute
        from tests.test_compute import faults_per_block
        assert compute.tune_allocator() if {tune} else True
        print(faults_per_block())
    """)
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True, cwd=os.path.dirname(os.path.dirname(__file__)))
    return float(out.stdout.strip().splitlines()[-1])


@needs_glibc
def test_the_trim_threshold_of_a_nanny_makes_every_block_fault_in_and_tuning_undoes_it():
    pages = BLOCK / PAGE
    assert _faults_in_subprocess(tune=False) >= 0.9 * pages     # a fresh mmap each time
    assert _faults_in_subprocess(tune=True) < 0.05 * pages       # the heap's pages reused


@needs_glibc
def test_workers_of_dask_client_reuse_their_pages_and_dask_defaults_do_not():
    pages = BLOCK / PAGE
    with compute.dask_client(n_workers=1) as client:
        tuned = list(client.run(faults_per_block).values())
        client.restart()                                        # a new worker process
        restarted = list(client.run(faults_per_block).values())
    assert tuned and max(tuned) < 0.05 * pages
    assert restarted and max(restarted) < 0.05 * pages
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0") as cluster, Client(cluster) as client:
        default = list(client.run(faults_per_block).values())
    assert default and min(default) >= 0.9 * pages


class Plan:
    """What a flow shares with every task (a stand-in for a stage's plan)."""

    def __init__(self, folder: str) -> None:
        self.folder = folder


def _write_item(item: int, plan: Plan) -> int:
    """One item, written whole: a file per run of it (so the test counts reruns)."""
    import time
    import uuid
    time.sleep(0.1)
    with open(os.path.join(plan.folder, f"{item}-{uuid.uuid4().hex}"), "w") as f:
        f.write(str(item))
    return 1


def _lose_the_shared_data(address: str, folder: str) -> None:
    """After the first item is written, cancel the scattered plan on the scheduler, as
    a worker's death with it does (dask/distributed#3149): its dependents are cancelled."""
    import time

    from distributed import Future
    while not os.listdir(folder):
        time.sleep(0.01)
    with Client(address) as other:
        keys = [k for k in other.who_has() if str(k).startswith("Plan-")]
        assert keys
        other.cancel([Future(k, other) for k in keys], force=True)


@pytest.mark.parametrize("resubmits", [3, 0])
def test_items_cancelled_with_their_shared_data_are_resubmitted(tmp_path, resubmits):
    import threading

    from distributed.client import FutureCancelledError
    folder = str(tmp_path)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, \
            Client(cluster) as client:
        loser = threading.Thread(target=_lose_the_shared_data,
                                 args=(cluster.scheduler_address, folder))
        loser.start()
        items = list(range(20))
        try:
            if resubmits:
                n = compute.map_with_progress(client, _write_item, items, Plan(folder),
                                              desc="items", total=20, resubmits=resubmits)
                assert n == 20
            else:
                with pytest.raises(FutureCancelledError):
                    compute.map_with_progress(client, _write_item, items, Plan(folder),
                                              desc="items", total=20, resubmits=0)
        finally:
            loser.join(timeout=30)
    written = {int(name.split("-")[0]) for name in os.listdir(folder)}
    if resubmits:
        assert written == set(items)          # every item, some of them twice
