"""The live path end to end on a tiny pipeline: a recorded day replayed through the inbox
gives the batch path's identification rows for that day, and a killed ``cavebank live``
restarted ends with each event written once, as an uninterrupted run writes it."""

import datetime as dt
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from cavebank.identify.identification import read_identification, read_live, read_provisional
from cavebank.live.replay import day_readings, header
from cavebank.live.service import Live
from cavebank.readings import archive
from cavebank.settings import pipeline_settings
from tests.conftest import ROOT, run_and_kill

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def tiny(prefect_api, tmp_path_factory):
    """A tiny pipeline with the live inverse settings, run through Prefect; yields its
    config and the last day (the test split's)."""
    from flows.pipeline import pipeline

    tmp = tmp_path_factory.mktemp("live")
    world = tmp / "world.yaml"
    world.write_text(yaml.safe_dump({
        "base": str(ROOT / "catalog" / "worlds" / "demo.yaml"), "name": "tiny-live",
        "days": 4, "traffic": {"movements_per_day": {"min": 14, "max": 18}}}))
    space = tmp / "space.yaml"
    space.write_text(yaml.safe_dump({
        "base": str(ROOT / "catalog" / "spaces" / "demo.yaml"),
        "objects": {"types": ["A320", "B738", "CRJ9", "E75L", "CRJ2", "E145", "B763",
                              "B77W", "A388"], "vehicles": ["TUG"]}}))
    cfg = tmp / "tiny.yaml"
    cfg.write_text(yaml.safe_dump({
        "name": "tiny-live", "space": str(space), "world": str(world),
        "data": str(tmp / "d"), "match": str(ROOT / "catalog" / "match-arc.yaml"),
        "inverse": str(ROOT / "catalog" / "inverse-live.yaml")}))
    pipeline(config=str(cfg))
    c = pipeline_settings(cfg)
    return str(cfg), archive.days(c.archive)[-1]


def _batch_rows(cfg: str, day: dt.date) -> pd.DataFrame:
    t = read_identification(pipeline_settings(cfg).identification)
    t = t[[pd.Timestamp(d).date() == day for d in t["day"]]]
    return t.reset_index(drop=True)


def assert_same_rows(live: pd.DataFrame, batch: pd.DataFrame) -> None:
    """Equal rows: every column exactly, probabilities to float32's rounding (phi(E)'s
    Transformer pads a batch of events to its longest, one event to its own length)."""
    assert list(live["event_id"]) == list(batch["event_id"])
    assert list(live.columns) == list(batch.columns)
    for c in batch.columns:
        a, b = live[c].to_numpy(), batch[c].to_numpy()
        if a.dtype.kind == "f":
            tol = 1e-6 if c.endswith("_p") else 0
            assert np.allclose(a, b, rtol=0, atol=tol, equal_nan=True), c
        else:
            assert [str(x) for x in a] == [str(x) for x in b], c


def _inbox(tmp_path: Path, cfg: str, day: dt.date) -> tuple[Path, list[str]]:
    _, lines = day_readings(pipeline_settings(cfg).archive, day)
    inbox = tmp_path / "inbox"
    inbox.mkdir()
    return inbox, lines


def _clear_live(cfg: str) -> None:
    c = pipeline_settings(cfg)
    shutil.rmtree(Path(c.identification) / "live", ignore_errors=True)
    shutil.rmtree(Path(c.data) / "live", ignore_errors=True)


def test_a_replayed_day_gives_the_batch_rows(tiny, tmp_path):
    cfg, day = tiny
    _clear_live(cfg)
    inbox, lines = _inbox(tmp_path, cfg, day)
    live = Live(cfg, inbox, echo=False)
    target = inbox / "gateway.csv"
    target.write_text(header() + "\n")
    # appended in 40 pieces, the last line of each written in two halves
    bounds = np.linspace(0, len(lines), 41).astype(int)
    for a, b in zip(bounds, bounds[1:], strict=False):
        with open(target, "a") as fh:
            fh.write("\n".join(lines[a:b - 1]) + ("\n" if b - 1 > a else "")
                     + lines[b - 1][:7])
        live.step()
        with open(target, "a") as fh:
            fh.write(lines[b - 1][7:] + "\n")
        live.step()
    batch = _batch_rows(cfg, day)
    assert len(batch) >= 5
    got = read_live(pipeline_settings(cfg).identification, day)
    assert_same_rows(got, batch)
    # the latency log holds every event's final row once
    log = pd.read_csv(Path(pipeline_settings(cfg).data) / "live" / "latency.csv")
    assert sorted(log[log["kind"] == "final"]["event_id"]) == list(batch["event_id"])
    # provisional rows came first, and equal the final row unless a continuation joined
    early = read_provisional(pipeline_settings(cfg).identification, day)
    assert len(early) and set(early["event_id"]) <= set(batch["event_id"])
    first = log.groupby("event_id")["written"].min()
    final = log[log["kind"] == "final"].set_index("event_id")["written"]
    assert (first <= final[first.index]).all()
    joined = early["t_end"].to_numpy() != batch.set_index("event_id").loc[
        early["event_id"], "t_end"].to_numpy()
    same = early[~joined].reset_index(drop=True)
    assert_same_rows(same, batch.set_index("event_id").loc[same["event_id"]].reset_index())


def test_a_killed_live_resumes_to_the_same_rows(tiny, tmp_path):
    cfg, day = tiny
    _clear_live(cfg)
    inbox, lines = _inbox(tmp_path, cfg, day)
    target = inbox / "gateway.csv"
    half = len(lines) // 2
    target.write_text(header() + "\n" + "\n".join(lines[:half]) + "\n")
    out = pipeline_settings(cfg).identification
    cmd = [sys.executable, "-m", "cavebank.cli", "live", "--config", cfg, "--inbox",
           str(inbox), "--poll-s", "0.05"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}

    def written() -> int:
        return len(read_live(out, day))

    run_and_kill(cmd, env, written, at_least=2, timeout_s=300)
    first = written()
    assert first >= 2
    # the rest of the day arrives while it is down; it resumes
    with open(target, "a") as fh:
        fh.write("\n".join(lines[half:]) + "\n")
    done = subprocess.run([*cmd, "--stop-when-idle", "3"], env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    rows = read_live(out, day)
    assert rows["event_id"].is_unique
    assert_same_rows(rows, _batch_rows(cfg, day))
    assert "identifications written" in done.stdout


def test_a_restart_after_midnight_judges_the_earlier_day_once(tiny, tmp_path):
    cfg, day = tiny
    _clear_live(cfg)
    c = pipeline_settings(cfg)
    _, before = day_readings(c.archive, day - dt.timedelta(days=1), close=False)
    inbox, lines = _inbox(tmp_path, cfg, day)
    # one file across midnight: the day before's last hour of lines, then the day
    (inbox / "gateway.csv").write_text(header() + "\n" + "\n".join(before[-3000:] + lines)
                                       + "\n")
    first = Live(cfg, inbox, echo=False)
    first.run(0.01, stop_when_idle_s=0.5)
    assert first.stream.day == day + dt.timedelta(days=1)   # the heartbeat ended the day
    rows = read_identification(c.identification)
    again = Live(cfg, inbox, echo=False)                    # a restart: the file read again
    assert again.run(0.01, stop_when_idle_s=0.5) == 0
    pd.testing.assert_frame_equal(read_identification(c.identification), rows)
    assert not list((Path(c.data) / "live" / "quarantine").glob("*.csv"))
