"""Retries of the idempotent tasks: every stage writes its outputs whole or not at all
and a rerun skips what is written, so a task that failed on a transient error (a file
system or network hiccup, a lost Dask worker or connection) is simply run again. Errors
that would fail again the same way (a missing input, a refused store, bad settings) end
the run at once."""

from __future__ import annotations

from distributed import KilledWorker
from distributed.comm.core import CommClosedError

#: errors worth a second try
TRANSIENT = (OSError, TimeoutError, CommClosedError, KilledWorker)
#: ... except these, which a retry cannot mend
PERMANENT = (FileNotFoundError, NotADirectoryError, IsADirectoryError, PermissionError,
             FileExistsError)


def transient(task, task_run, state) -> bool:
    """Prefect's ``retry_condition_fn``: retry only a transient exception."""
    exc = state.data
    return isinstance(exc, TRANSIENT) and not isinstance(exc, PERMANENT)


#: keyword arguments of ``@task`` for an idempotent task
RETRIES = {"retries": 2, "retry_delay_seconds": 2, "retry_condition_fn": transient}
