"""The scheduled deployments (flows.schedules) on a real ``prefect server`` on 127.0.0.1:
registered, run by deployment, and a nightly and a weekly triggered together run one
after the other in the data folder's concurrency slot."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import yaml

from cavebank.forward import bank
from cavebank.identify import identification as identify
from cavebank.match import matching
from cavebank.prefect_server import prefect_server
from cavebank.settings import pipeline_settings
from tests.conftest import ROOT, _free_port
from tests.flows.test_pipeline import tiny_pipeline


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
                c = pipeline_settings(cfg)
                assert not bank.pending_chunks(c.bank)
                built = Path(c.bank, "zarr.json").stat().st_mtime
                again = run_deployment("bank-refresh/bank-refresh", timeout=300)
                assert again.state.is_completed()
                assert Path(c.bank, "zarr.json").stat().st_mtime == built   # up to date
                # the pipeline's first run, then a nightly and a weekly triggered together:
                # the data folder's concurrency slot runs them one after the other
                from flows.pipeline import pipeline
                pipeline(config=cfg)
                runs = [run_deployment(d, timeout=0) for d in ("nightly/nightly",
                                                               "weekly/weekly")]
                states = wait_for_runs([r.id for r in runs], timeout_s=900)
                assert all(st.is_completed() for st in states), states
                journal = [json.loads(line) for line in
                           Path(c.data, ".cavebank-runs.jsonl").read_text().splitlines()]
                last = sorted(journal[-2:], key=lambda r: r["since"])
                assert {r["flow"] for r in last} == {"nightly", "weekly"}
                assert last[0]["until"] <= last[1]["since"]
                # and the stores are whole: one identification per matched event
                m = matching.read_matches(c.matches)
                ident = identify.read_identification(c.identification)
                assert list(ident["event_id"]) == list(m["event_id"]) and len(m) > 0
        finally:
            os.killpg(served.pid, 15)
            served.wait(timeout=60)


def wait_for_runs(ids, timeout_s):
    """The final states of flow runs, waiting for them."""
    from prefect.client.orchestration import get_client

    deadline = time.monotonic() + timeout_s
    with get_client(sync_client=True) as client:
        while time.monotonic() < deadline:
            states = [client.read_flow_run(i).state for i in ids]
            if all(st.is_final() for st in states):
                return states
            time.sleep(2)
    raise AssertionError(f"flow runs {ids} not finished in {timeout_s} s")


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


def test_a_pipeline_with_an_inbox_serves_the_live_path_one_run_at_a_time(tmp_path):
    from flows.schedules import LIVE_INTERVAL_S, deployments

    doc = yaml.safe_load((ROOT / "catalog" / "pipelines" / "live.yaml").read_text())
    with_inbox = tmp_path / "with.yaml"
    with_inbox.write_text(yaml.safe_dump({**doc, "inbox": str(tmp_path / "inbox")}))
    without = tmp_path / "without.yaml"
    without.write_text(yaml.safe_dump({**doc, "inbox": None}))
    assert [d.name for d in deployments(str(without))] == ["nightly", "weekly",
                                                           "bank-refresh"]
    served = {d.name: d for d in deployments(str(with_inbox))}
    assert set(served) == {"nightly", "weekly", "bank-refresh", "live"}
    live = served["live"]
    assert live.concurrency_limit == 1
    assert live.concurrency_options.collision_strategy.value == "CANCEL_NEW"
    assert live.schedules[0].schedule.interval.total_seconds() == LIVE_INTERVAL_S
