"""Retries of the idempotent tasks, through Prefect: a transient error is run again and
the run ends as an uninterrupted one; a permanent error fails at once."""

import pandas as pd
import pytest
from prefect.states import Failed

from cavebank.inverse import eventstore
from cavebank.inverse import run as inverse
from flows.retries import transient
from tests.conftest import demo_world_archive

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("exc, retried", [
    (OSError("stale NFS file handle"), True), (TimeoutError("worker"), True),
    (FileNotFoundError("no archive"), False), (PermissionError("read-only"), False),
    (ValueError("bad settings"), False)])
def test_only_transient_errors_are_retried(exc, retried):
    assert transient(None, None, Failed(data=exc)) is retried


def test_a_transient_failure_is_retried_and_the_store_is_whole(prefect_api, tmp_path,
                                                                monkeypatch):
    from flows.inverse import run_inverse

    archive_url, _ = demo_world_archive(tmp_path, "retry", 2, (6, 8))
    reference = str(tmp_path / "reference.zarr")
    plan = inverse.plan_inverse(archive_url, reference)
    for d in plan.pending:
        inverse.process_day(d, plan)
    calls = []
    real = inverse.plan_inverse

    def flaky(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise OSError("the archive's file system went away for a moment")
        return real(*args, **kwargs)
    monkeypatch.setattr(inverse, "plan_inverse", flaky)
    events = str(tmp_path / "events.zarr")
    run_inverse(archive=archive_url, events=events)
    assert len(calls) == 2
    pd.testing.assert_frame_equal(eventstore.read_events(events),
                                  eventstore.read_events(reference))


def test_a_permanent_failure_is_not_retried(prefect_api, tmp_path, monkeypatch):
    from flows.inverse import run_inverse

    calls = []

    def missing(*args, **kwargs):
        calls.append(1)
        raise FileNotFoundError("no archive at /nowhere")
    monkeypatch.setattr(inverse, "plan_inverse", missing)
    with pytest.raises(FileNotFoundError, match="no archive"):
        run_inverse(archive="/nowhere", events=str(tmp_path / "e.zarr"))
    assert len(calls) == 1
