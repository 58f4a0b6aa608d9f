"""The history flow: a killed generation resumes to the same archive; a longer span
appends; a changed world is refused."""

import os
import subprocess
import sys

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
