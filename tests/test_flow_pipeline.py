"""The whole pipeline on a tiny world through Prefect, and the scheduled deployments on
a real ``prefect server`` on 127.0.0.1."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml

from cavebank import bank, matching
from cavebank.pipeline import load_pipeline
from cavebank.prefect_server import prefect_server
from tests.conftest import ROOT, _free_port

pytestmark = pytest.mark.slow


def tiny_pipeline(tmp_path, write_space, days=4):
    world = tmp_path / "tiny-world.yaml"
    world.write_text(yaml.safe_dump({
        "base": str(ROOT / "catalog" / "worlds" / "demo.yaml"), "name": "tiny", "days": days,
        "traffic": {"movements_per_day": {"min": 14, "max": 18}}}))
    space = write_space(objects={"types": ["A320", "B738", "CRJ9", "E75L", "A388"],
                                 "vehicles": ["TUG"]})
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump({
        "name": "tiny", "space": str(space), "world": str(world), "data": str(tmp_path / "d"),
        "match": str(ROOT / "catalog" / "match-arc.yaml"),
        "probabilistic_match": str(ROOT / "catalog" / "match-probabilistic.yaml")}))
    return str(cfg)


def test_pipeline_end_to_end(prefect_api, tmp_path, write_space):
    from flows.pipeline import pipeline

    cfg = tiny_pipeline(tmp_path, write_space)
    figures = pipeline(config=cfg)
    c = load_pipeline(cfg)
    page = Path(figures["report"])
    assert page.exists() and "CavePerception (probabilistic H_red)" in page.read_text()
    table = pd.read_csv(Path(c.report) / "table1.csv", index_col=0)
    assert list(table.index) == ["Random", "RF", "XGBoost", "Transformer", "CavePerception",
                                 "CavePerception (probabilistic H_red)",
                                 "CavePerception: matching alone",
                                 "CavePerception: matching alone, calibrated"]
    assert ((table >= 0) & (table <= 1)).all().all()
    for png in page.parent.glob("group-rank-*.png"):
        assert png.stat().st_size > 5000
    assert len(list(page.parent.glob("group-rank-*.png"))) == 6
    m = matching.read_matches(c.matches)
    events = pd.read_parquet(next(Path(c.matches).glob("ranked/*.parquet")))
    assert len(m) >= len(events) > 0 and (m["n_hred"] > 0).mean() > 0.9
    for name, f in figures["stores"].items():
        assert all(0 <= f[f"top3_{t}"] <= 1 for t in ("type", "cat17", "arc")), name
    # a second run finds every stage done and changes nothing
    before = matching.read_matches(c.matches)
    pipeline(config=cfg)
    pd.testing.assert_frame_equal(matching.read_matches(c.matches), before)


def test_deployments_on_a_real_prefect_server(tmp_path, write_space):
    from prefect.deployments import run_deployment
    from prefect.settings import PREFECT_API_URL, temporary_settings

    cfg = tiny_pipeline(tmp_path, write_space)
    home = tmp_path / "prefect-home"
    home.mkdir()
    with prefect_server(_free_port(), home=str(home)) as url:
        env = {**os.environ, "PREFECT_API_URL": url, "PREFECT_HOME": str(home),
               "DO_NOT_TRACK": "1"}
        served = subprocess.Popen([sys.executable, "-m", "flows.schedules", "--config", cfg],
                                  env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            with temporary_settings({PREFECT_API_URL: url}):
                names = wait_for_deployments(url, 3, served)
                assert names == {"nightly/nightly", "weekly/weekly",
                                 "bank-refresh/bank-refresh"}
                run = run_deployment("bank-refresh/bank-refresh", timeout=300)
                assert run.state.is_completed(), run.state
                c = load_pipeline(cfg)
                assert not bank.pending_chunks(c.bank)
                built = Path(c.bank, "zarr.json").stat().st_mtime
                again = run_deployment("bank-refresh/bank-refresh", timeout=300)
                assert again.state.is_completed()
                assert Path(c.bank, "zarr.json").stat().st_mtime == built   # up to date
        finally:
            os.killpg(served.pid, 15)
            served.wait(timeout=60)


def wait_for_deployments(url, n, served, timeout_s=180):
    import asyncio

    from prefect.client.orchestration import get_client

    async def names():
        async with get_client() as client:
            ds = await client.read_deployments()
            flows = {f.id: f.name for f in await client.read_flows()}
            return {f"{flows[d.flow_id]}/{d.name}" for d in ds}

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert served.poll() is None, "the serve process stopped"
        got = asyncio.run(names())
        if len(got) >= n:
            return got
        time.sleep(1)
    raise AssertionError(f"deployments not registered on {url}")
