"""Where Dask work runs: a LocalCluster by default, or an existing scheduler.

Set ``CAVEBANK_DASK_SCHEDULER`` (or pass ``address``), e.g. ``tcp://127.0.0.1:8786``, to
use a running ``dask scheduler``; otherwise a LocalCluster of one single-threaded worker
process per core starts on 127.0.0.1 and stops afterwards.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from distributed import Client, LocalCluster, as_completed
from tqdm import tqdm

SCHEDULER_ENV = "CAVEBANK_DASK_SCHEDULER"
#: One thread per worker for BLAS / OpenMP / torch: the workers are the parallelism.
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                     "MKL_NUM_THREADS": "1", "NUMEXPR_NUM_THREADS": "1"}

log = logging.getLogger(__name__)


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
    if address:
        log.info("connecting to Dask scheduler %s", address)
        with Client(address) as client:
            yield client
        return
    n = n_workers or os.cpu_count() or 1
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", env=SINGLE_THREAD_ENV) as cluster, \
            Client(cluster) as client:
        log.info("started LocalCluster with %d workers", n)
        yield client


def map_with_progress(client: Client, fn: Callable[..., int], items: Sequence[Any],
                      *args: Any, desc: str, total: int, initial: int = 0,
                      unit: str = "item") -> int:
    """Run ``fn(item, *args)`` for every item on the cluster, showing progress.

    ``fn`` returns how many units it did (e.g. hypotheses); the bar shows the running
    count, the rate and the ETA. Dask reruns the task of a worker that dies.

    Returns
    -------
    int
        Units done by this call.
    """
    futures = [client.submit(fn, item, *args, pure=False) for item in items]
    done = 0
    t0 = time.perf_counter()
    with tqdm(total=total, initial=initial, desc=desc, unit=unit, unit_scale=True,
              smoothing=0.1, mininterval=1.0) as bar:
        for fut in as_completed(futures):
            n = fut.result()
            done += n
            bar.update(n)
            fut.release()
    log.info("%s: %d %s in %.1f s", desc, done, unit, time.perf_counter() - t0)
    return done
