"""The data-folder lock against real processes: a live holder refuses a second run,
a killed one's lock is taken over, and the lock goes with its run."""

import json
import os
import subprocess
import sys

import pytest

from cavebank.lock import JOURNAL, LOCK, FolderBusy, data_lock, data_slot, slot_name


def test_a_live_holder_refuses_a_second_run(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time\nfrom cavebank.lock import data_lock\n"
        f"with data_lock({str(tmp_path)!r}, 'nightly'):\n"
        "    print('held', flush=True)\n    time.sleep(60)\n")], stdout=subprocess.PIPE,
        text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FolderBusy, match=rf"being written by nightly \(pid {holder.pid}"):
            with data_lock(tmp_path, "pipeline"):
                pass
    finally:
        holder.kill()
        holder.wait()
    # its process is gone (SIGKILL: no cleanup ran), so the next run takes over
    assert (tmp_path / LOCK).exists()
    with data_lock(tmp_path, "pipeline") as path:
        assert json.loads(path.read_text())["pid"] == os.getpid()
    assert not (tmp_path / LOCK).exists()


def test_the_lock_is_released_when_the_run_fails(tmp_path):
    with pytest.raises(RuntimeError, match="a stage failed"):
        with data_lock(tmp_path, "weekly"):
            raise RuntimeError("a stage failed")
    assert not (tmp_path / LOCK).exists()


def test_a_holder_on_another_host_is_never_taken_over(tmp_path):
    (tmp_path / LOCK).write_text(json.dumps({"pid": 1, "host": "elsewhere", "flow": "weekly",
                                             "since": "2026-01-01T00:00:00+00:00"}))
    with pytest.raises(FolderBusy, match="weekly .pid 1 on elsewhere"):
        with data_lock(tmp_path, "pipeline"):
            pass


def _intervals(folder):
    import datetime as dt
    rows = [json.loads(line) for line in (folder / JOURNAL).read_text().splitlines()]
    return [(r["flow"], dt.datetime.fromisoformat(r["since"]),
             dt.datetime.fromisoformat(r["until"])) for r in rows]


def test_two_runs_of_one_folder_take_its_prefect_slot_in_turn(prefect_api, tmp_path):
    import threading
    import time

    errors = []

    def run(flow):
        try:
            with data_slot(tmp_path, flow):
                time.sleep(1.5)
        except Exception as err:  # noqa: BLE001 - reported below
            errors.append(err)

    threads = [threading.Thread(target=run, args=(f,)) for f in ("nightly", "weekly")]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    # the second waited for the slot instead of meeting the lock file and refusing
    assert not errors, errors
    (a, a0, a1), (b, b0, b1) = sorted(_intervals(tmp_path), key=lambda r: r[1])
    assert {a, b} == {"nightly", "weekly"} and a1 <= b0
    assert not (tmp_path / LOCK).exists()
    # another folder has a slot of its own
    assert slot_name(tmp_path) != slot_name(tmp_path / "other")
    assert slot_name(tmp_path) == slot_name(tmp_path / "x" / "..")


def test_a_killed_runs_slot_is_freed_for_the_rerun(prefect_api, tmp_path):
    """The slot of a run killed under a temporary API stays taken in the database with no
    lease to end it (the API that held the lease died with the run); the lock file names
    the killed run, so the rerun frees the slot instead of waiting forever."""
    import threading

    from prefect.client.orchestration import get_client
    from prefect.client.schemas.actions import GlobalConcurrencyLimitUpdate

    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    (tmp_path / LOCK).write_text(json.dumps({"pid": gone.pid, "host": os.uname().nodename,
                                             "flow": "pipeline",
                                             "since": "2026-01-01T00:00:00+00:00"}))
    name = slot_name(tmp_path)
    with get_client(sync_client=True) as client:
        client.upsert_global_concurrency_limit_by_name(name, 1)
        client.update_global_concurrency_limit(name, GlobalConcurrencyLimitUpdate(
            active_slots=1))                        # taken, and no lease anywhere
    done = threading.Event()

    def rerun():
        with data_slot(tmp_path, "pipeline") as path:
            assert json.loads(path.read_text())["pid"] == os.getpid()
        done.set()
    t = threading.Thread(target=rerun, daemon=True)
    t.start()
    t.join(timeout=120)
    assert done.is_set()
    with get_client(sync_client=True) as client:
        assert client.read_global_concurrency_limit_by_name(name).active_slots == 0
