"""Where Dask work runs: a LocalCluster by default, or an existing scheduler.

Set ``CAVEBANK_DASK_SCHEDULER`` (or pass ``address``), e.g. ``tcp://127.0.0.1:8786``, to
use a running ``dask scheduler``; otherwise a LocalCluster of one single-threaded worker
process per core starts on 127.0.0.1 and stops afterwards. Either way every worker gets
:class:`WorkerAllocator`: glibc's allocator as a plain process has it.
"""

from __future__ import annotations

import ctypes
import logging
import os
import platform
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from typing import Any

from distributed import Client, LocalCluster, as_completed
from distributed.client import FutureCancelledError
from distributed.diagnostics.plugin import WorkerPlugin
from tqdm import tqdm

SCHEDULER_ENV = "CAVEBANK_DASK_SCHEDULER"
#: One thread per worker for BLAS / OpenMP / torch: the workers are the parallelism.
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                     "MKL_NUM_THREADS": "1", "NUMEXPR_NUM_THREADS": "1"}

#: glibc's mallopt parameters (malloc.h).
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
#: Blocks below this come from the heap, not from a fresh mmap (bytes): the upper bound of
#: glibc's own dynamic threshold on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX, 32 MiB), which a
#: plain process reaches once it frees blocks of that size.
MMAP_THRESHOLD = 32 * 2**20
#: Free memory kept at the top of the heap before it is given back (bytes): twice the
#: mmap threshold, the ratio glibc's dynamic rule keeps.
TRIM_THRESHOLD = 2 * MMAP_THRESHOLD

log = logging.getLogger(__name__)


def tune_allocator() -> bool:
    """Set glibc's mmap and trim thresholds of this process to :data:`MMAP_THRESHOLD`
    and :data:`TRIM_THRESHOLD`.

    A Dask nanny starts its worker with ``MALLOC_TRIM_THRESHOLD_=65536`` (distributed's
    ``distributed.nanny.pre-spawn-environ``, to give freed memory back to the system).
    Setting it turns off glibc's dynamic mmap threshold, which then stays at 128 KiB
    (mallopt(3)): every array above that is a fresh mmap whose pages fault in one by one
    and go back when it is freed. The forward model and the matching allocate such arrays
    (a simulation's rows x sensors, a candidate set) thousands of times a second: a bank
    chunk of the default space simulated 3 times slower in such a worker than in a plain
    process (0.61 s against 0.20 s). Memory above the trim threshold is still given back.

    Returns
    -------
    bool
        True if set; False where the C library is not glibc (nothing changed).
    """
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    libc = ctypes.CDLL(None)
    return bool(libc.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)
                and libc.mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD))


class WorkerAllocator(WorkerPlugin):
    """Runs :func:`tune_allocator` on every worker of a cluster, those that join or
    restart later included (a worker plugin the scheduler keeps)."""

    name = "cavebank-allocator"

    def setup(self, worker: Any) -> None:
        if not tune_allocator():
            log.info("worker %s: allocator left as it is (no glibc)", worker.address)


@contextmanager
def dask_client(address: str | None = None, n_workers: int | None = None) -> Iterator[Client]:
    """A Dask client for the duration of a block.

    Parameters
    ----------
    address : str, optional
        Scheduler address; ``$CAVEBANK_DASK_SCHEDULER`` when not given; a new
        LocalCluster when neither is set.
    n_workers : int, optional
        Workers of the LocalCluster (default: the number of cores).
    """
    address = address or os.environ.get(SCHEDULER_ENV) or None
    with ExitStack() as stack:
        if address:
            log.info("connecting to Dask scheduler %s", address)
        target = address or stack.enter_context(_local_cluster(n_workers))
        client = stack.enter_context(Client(target))
        client.register_plugin(WorkerAllocator())
        yield client


@contextmanager
def _local_cluster(n_workers: int | None) -> Iterator[LocalCluster]:
    n = n_workers or os.cpu_count() or 1
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", env=SINGLE_THREAD_ENV) as cluster:
        log.info("started LocalCluster with %d workers at %s", n, cluster.scheduler_address)
        yield cluster


@contextmanager
def flow_cluster(address: str | None = None, n_workers: int | None = None) -> Iterator[str]:
    """One Dask cluster for a whole flow run; yields the scheduler address that every
    stage of the run connects to.

    Parameters
    ----------
    address : str, optional
        A running scheduler (or ``$CAVEBANK_DASK_SCHEDULER``): yielded as it is.
        Otherwise a LocalCluster on 127.0.0.1 starts for the block.
    n_workers : int, optional
        Workers of the LocalCluster (default: the number of cores).
    """
    address = address or os.environ.get(SCHEDULER_ENV) or None
    if address:
        yield address
        return
    with _local_cluster(n_workers) as cluster:
        yield cluster.scheduler_address


def map_with_progress(client: Client, fn: Callable[..., int], items: Sequence[Any],
                      *shared: Any, desc: str, total: int, initial: int = 0,
                      unit: str = "item", resubmits: int = 3) -> int:
    """Run ``fn(item, *shared)`` for every item on the cluster, showing progress.

    ``fn`` returns how many units it did (e.g. hypotheses); the bar shows the running
    count, the rate and the ETA. ``shared`` (a plan, say) is sent to every worker once
    (scattered, broadcast). Dask reruns the task of a worker that dies; but where the
    dead worker held scattered data, the scheduler may cancel the tasks that need it
    (dask/distributed#3149). A cancelled item is then resubmitted, with ``shared``
    scattered again once per such loss, up to ``resubmits`` times an item: every ``fn``
    here writes its item whole or not at all, so a second run of one is harmless.

    Returns
    -------
    int
        Units done by this call.
    """
    generation, scattered = 0, _broadcast(client, shared)
    submitted = {}
    for i, item in enumerate(items):
        submitted[client.submit(fn, item, *scattered, pure=False)] = (i, generation)
    tries = [0] * len(items)
    done = 0
    t0 = time.perf_counter()
    prefect = PrefectProgress(desc)
    with tqdm(total=total, initial=initial, desc=desc, unit=unit, unit_scale=True,
              smoothing=0.1, mininterval=1.0) as bar:
        running = as_completed(list(submitted))
        for fut in running:
            i, gen = submitted.pop(fut)
            try:
                n = fut.result()
            except FutureCancelledError:
                tries[i] += 1
                if tries[i] > resubmits:
                    raise
                if gen == generation:                  # the first loss of this scatter
                    generation, scattered = generation + 1, _broadcast(client, shared)
                    log.warning("%s: a task was cancelled (a worker lost with the shared "
                                "data?); resubmitting with the data scattered again", desc)
                again = client.submit(fn, items[i], *scattered, pure=False)
                submitted[again] = (i, generation)
                running.add(again)
                continue
            done += n
            bar.update(n)
            fut.release()
            prefect.update(initial + done, total, done / max(time.perf_counter() - t0, 1e-9),
                           unit)
    prefect.update(initial + done, total, 0.0, unit, final=True)
    log.info("%s: %d %s in %.1f s", desc, done, unit, time.perf_counter() - t0)
    return done


def _broadcast(client: Client, shared: tuple[Any, ...]) -> list[Any]:
    """``shared`` on every worker, each under a new key (``hash=False``: a second scatter
    of the same object must not reuse a key the scheduler is forgetting)."""
    return [client.scatter(x, broadcast=True, hash=False) for x in shared]


class PrefectProgress:
    """The progress of a long stage in Prefect as well as on the terminal: a progress
    artifact of the flow run (percent done, updated at most every ``every_s`` seconds)
    and a log line with the running count, rate and ETA every ``log_every_s`` seconds
    (the library's logs reach the flow-run logs). Nothing outside a flow run; a failing
    API call is logged and the work goes on."""

    def __init__(self, desc: str, every_s: float = 5.0, log_every_s: float = 60.0) -> None:
        self.desc, self.every_s, self.log_every_s = desc, every_s, log_every_s
        self.artifact = None
        self.last = self.last_log = time.perf_counter()
        try:
            from prefect.context import FlowRunContext
            if FlowRunContext.get() is None:
                return
            from prefect.artifacts import create_progress_artifact
            self.artifact = create_progress_artifact(0.0, description=desc)
        except Exception as err:  # noqa: BLE001 - progress never stops the work
            log.warning("%s: no progress artifact (%s)", desc, err)

    def update(self, done: int, total: int, rate: float, unit: str,
               final: bool = False) -> None:
        """Report ``done`` of ``total`` units at ``rate`` units per second."""
        if self.artifact is None:
            return
        now = time.perf_counter()
        if now - self.last_log >= self.log_every_s and not final:
            eta = (total - done) / rate if rate > 0 else float("nan")
            log.info("%s: %d/%d %s (%.1f %s/s, ETA %.0f s)", self.desc, done, total, unit,
                     rate, unit, eta)
            self.last_log = now
        if now - self.last < self.every_s and not final:
            return
        self.last = now
        try:
            from prefect.artifacts import update_progress_artifact
            update_progress_artifact(self.artifact, 100.0 * done / max(total, 1))
        except Exception as err:  # noqa: BLE001
            log.warning("%s: progress not updated (%s)", self.desc, err)
            self.artifact = None
