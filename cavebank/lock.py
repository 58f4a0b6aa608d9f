"""The data-folder lock: one pipeline run writes a data folder at a time.

Two runs of the flows that write a pipeline's stores (the pipeline, the nightly, the
weekly, the bank refresh) on one data folder would interleave their writes: a bank
refresh replaces a results store that a nightly is matching into. Each takes the folder's
lock file (``DATA/.cavebank.lock``, created exclusively, holding the process id, host,
flow and start time) for its whole run; a second run refuses, naming the holder. A lock
whose process is gone (a killed run, on this host) is taken over, so a killed run never
blocks the rerun that resumes it.

Inside Prefect, :func:`data_slot` first takes a slot of a global concurrency limit of
one, named after the folder, on the Prefect API: two deployments of one server triggered
together then run one after the other instead of one refusing. Runs under different
Prefect APIs (two CLI runs, each with its temporary API) meet at the lock file. Every
run that held the folder appends its interval to ``DATA/.cavebank-runs.jsonl``.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import hashlib
import json
import os
import socket
from collections.abc import Iterator
from pathlib import Path

from cavebank.errors import RefusedInput

LOCK = ".cavebank.lock"
JOURNAL = ".cavebank-runs.jsonl"


class FolderBusy(RefusedInput, RuntimeError):
    """The data folder is being written by another run."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _holder(path: Path) -> dict:
    """The run a lock file names ({} when it is gone or unreadable)."""
    try:
        return json.loads(path.read_text() or "{}")
    except (OSError, ValueError):
        return {}


def _killed(held: dict) -> bool:
    """Whether a lock's holder was a process of this host that is gone (a killed run)."""
    return bool(held) and held.get("host") == socket.gethostname() \
        and not _alive(int(held.get("pid", -1)))


@contextlib.contextmanager
def data_lock(folder: str | Path, flow: str) -> Iterator[Path]:
    """Hold ``folder``'s lock while the block runs.

    Raises
    ------
    FolderBusy
        If a live process (or one on another host) holds it, naming it.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK
    me = {"pid": os.getpid(), "host": socket.gethostname(), "flow": flow,
          "since": dt.datetime.now(dt.UTC).isoformat(timespec="milliseconds")}
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            held = _holder(path)
            if _killed(held):
                path.unlink(missing_ok=True)            # its run was killed: take over
                continue
            raise FolderBusy(
                f"{folder} is being written by {held.get('flow', 'another run')} (pid "
                f"{held.get('pid', '?')} on {held.get('host', '?')}, since "
                f"{held.get('since', '?')}); wait for it, or remove {path} if that run "
                "is gone") from None
        with os.fdopen(fd, "w") as f:
            f.write(json.dumps(me))
        break
    else:
        raise FolderBusy(f"{path}: could not take the lock")
    try:
        yield path
    finally:
        with contextlib.suppress(OSError, ValueError):
            if json.loads(path.read_text()).get("pid") == me["pid"]:
                path.unlink()
        with open(folder / JOURNAL, "a") as f:
            f.write(json.dumps({**me, "until": dt.datetime.now(dt.UTC).isoformat(
                timespec="milliseconds")}) + "\n")


def slot_name(folder: str | Path) -> str:
    """The Prefect global concurrency limit of a data folder (from its absolute path)."""
    digest = hashlib.sha256(str(Path(folder).resolve()).encode()).hexdigest()[:16]
    return f"cavebank-data-{digest}"


@contextlib.contextmanager
def data_slot(folder: str | Path, flow: str) -> Iterator[Path]:
    """Hold ``folder`` for a flow run: its Prefect concurrency slot (waiting for it), then
    its lock file (:func:`data_lock`).

    The limit (one slot, :func:`slot_name`) is created on the run's Prefect API when
    missing. Its lease is renewed while the block runs, and a crashed run's slot is freed
    when the lease ends. The lease lives in the memory of the API that granted it: a
    temporary API (a CLI run's) dies with the run, and its database keeps the slot taken
    with no lease to end it. So where the folder's lock names a killed run of this host,
    the slot it held is freed first (else the rerun that resumes it would wait forever).
    """
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.actions import GlobalConcurrencyLimitUpdate
    from prefect.concurrency.sync import concurrency
    from prefect.exceptions import ObjectAlreadyExists

    name = slot_name(folder)
    with get_client(sync_client=True) as client:
        with contextlib.suppress(ObjectAlreadyExists):
            client.upsert_global_concurrency_limit_by_name(name, 1)  # two runs may race here
        if _killed(_holder(Path(folder) / LOCK)):
            client.update_global_concurrency_limit(
                name, GlobalConcurrencyLimitUpdate(active_slots=0))
    with concurrency(name, occupy=1, strict=True), data_lock(folder, flow) as path:
        yield path
