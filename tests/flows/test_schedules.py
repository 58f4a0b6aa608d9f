"""The scheduled deployments' set (flows.schedules): a pipeline with an inbox adds the
live path, one run at a time. The deployments on a real ``prefect server``:
tests/flows/test_pipeline.py."""

import yaml

from tests.conftest import ROOT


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
