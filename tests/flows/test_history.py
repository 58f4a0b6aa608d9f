"""The history flow: a killed generation resumes to the same archive; a terminated one
leaves no temporary Prefect server behind; a longer span appends; a changed world is
refused."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml

from cavebank.readings import archive
from cavebank.readings.archive import ArchiveMismatch
from cavebank.world import history
from tests.conftest import ROOT, assert_same_store, run_and_kill

pytestmark = pytest.mark.slow


def small_world(tmp_path, days=6, **traffic):
    doc = {"base": str(ROOT / "catalog" / "worlds" / "demo.yaml"), "name": "small",
           "days": days, "traffic": {"movements_per_day": {"min": 4, "max": 8}, **traffic}}
    path = tmp_path / f"world-{days}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def reference(world_file, url):
    plan = history.plan_history(str(world_file), url)
    for i in plan.pending:
        history.generate_and_write_day(i, plan)


def assert_same_archive(a, b):
    assert_same_store(f"{a}/readings.zarr", f"{b}/readings.zarr")
    pd.testing.assert_frame_equal(archive.read_movements(a), archive.read_movements(b))


def test_killed_generation_resumes_to_the_same_archive(prefect_api, tmp_path):
    world = small_world(tmp_path)
    out = str(tmp_path / "killed")
    cmd = [sys.executable, "-m", "cavebank.cli", "world", "generate", "--world", str(world),
           "--archive", out]
    env = {**os.environ, "PREFECT_API_URL": prefect_api}
    run_and_kill(cmd, env, lambda: len(archive.days(out)), 1)
    done = len(archive.days(out))
    assert 1 <= done < 6, "the generation was not killed mid-run"
    rerun = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert f"({6 - done} generated now" in rerun.stdout
    reference(world, str(tmp_path / "ref"))
    assert_same_archive(out, str(tmp_path / "ref"))


def _processes_with(env_key: str, value: str) -> list[int]:
    """Live processes whose environment holds ``env_key=value``."""
    found, entry = [], f"{env_key}={value}".encode()
    for d in Path("/proc").iterdir():
        try:
            if d.name.isdigit() and entry in (d / "environ").read_bytes().split(b"\0"):
                found.append(int(d.name))
        except OSError:      # ended meanwhile, or not ours to read
            pass
    return found


def test_a_terminated_run_stops_its_temporary_prefect_server(tmp_path):
    """SIGTERM (a scheduler's or systemd's stop) to a command on Prefect's temporary API:
    it exits 143 and takes the API's server process with it (it used to live on, an
    orphan holding its port and its database)."""
    world = small_world(tmp_path)
    out = str(tmp_path / "terminated")
    home = str(tmp_path / "prefect-home")
    env = {k: v for k, v in os.environ.items() if k != "PREFECT_API_URL"} | {
        "PREFECT_HOME": home, "PREFECT_SERVER_ANALYTICS_ENABLED": "false"}
    proc = subprocess.Popen([sys.executable, "-m", "cavebank.cli", "world", "generate",
                             "--world", str(world), "--archive", out], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 240
    try:
        while proc.poll() is None and time.monotonic() < deadline:
            try:
                if len(archive.days(out)) >= 1:
                    break
            except Exception:  # noqa: BLE001 - the archive may not exist yet
                pass
            time.sleep(0.05)
        assert proc.poll() is None, "the generation ended before it was terminated"
        assert [p for p in _processes_with("PREFECT_HOME", home) if p != proc.pid], \
            "no temporary server was started"
        proc.send_signal(signal.SIGTERM)
        status = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        deadline = time.monotonic() + 15
        while _processes_with("PREFECT_HOME", home) and time.monotonic() < deadline:
            time.sleep(0.2)
        left = _processes_with("PREFECT_HOME", home)
        for p in left:
            os.kill(p, signal.SIGKILL)
    assert not left, f"processes left behind: {left}"
    assert status == 128 + signal.SIGTERM


def test_longer_span_appends_and_other_world_is_refused(tmp_path):
    url = str(tmp_path / "a")
    reference(small_world(tmp_path, days=2), url)
    before = archive.read_day(url, archive.days(url)[0])
    plan = history.plan_history(str(small_world(tmp_path, days=3)), url)
    assert plan.pending == [2]
    for i in plan.pending:
        history.generate_and_write_day(i, plan)
    assert len(archive.days(url)) == 3
    after = archive.read_day(url, archive.days(url)[0])
    assert all((x == y).all() for x, y in zip(before, after, strict=True))
    with pytest.raises(ArchiveMismatch, match="another world"):
        history.plan_history(str(small_world(tmp_path, days=3, towed_share=0.5)), url)


def test_overwrite_replaces_an_archive_of_another_world(tmp_path):
    url = str(tmp_path / "a")
    reference(small_world(tmp_path, days=1), url)
    other = small_world(tmp_path, days=1, towed_share=0.5)
    plan = history.plan_history(str(other), url, overwrite=True)
    assert plan.pending == [0] and archive.days(url) == []
