"""The data-folder lock against real processes: a live holder refuses a second run,
a killed one's lock is taken over, and the lock goes with its run."""

import json
import os
import subprocess
import sys

import pytest

from cavebank.lock import LOCK, FolderBusy, data_lock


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
