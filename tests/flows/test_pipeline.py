"""The whole pipeline on a tiny world through Prefect, on a real ``prefect server`` on
127.0.0.1 serving the scheduled deployments (flows.schedules): registered, run by
deployment, and a nightly and a weekly triggered together run one after the other in the
data folder's concurrency slot. One run of the pipeline serves every check."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from cavebank.classify.dataset import read_labels
from cavebank.forward import bank
from cavebank.identify import identification as identify
from cavebank.identify import vocabulary
from cavebank.match import matching
from cavebank.prefect_server import prefect_server
from cavebank.readings import archive
from cavebank.settings import pipeline_settings, train_settings
from tests.conftest import ROOT, _free_port

pytestmark = pytest.mark.slow

TINY_TRAINING = Path(__file__).with_name("train-tiny.yaml")


def tiny_pipeline(tmp_path, write_space, days=4):
    world = tmp_path / "tiny-world.yaml"
    world.write_text(yaml.safe_dump({
        "base": str(ROOT / "catalog" / "worlds" / "demo.yaml"), "name": "tiny", "days": days,
        "traffic": {"movements_per_day": {"min": 14, "max": 18}}}))
    # every ARC letter of the traffic (B, C, D, E) has a type: phi(E)'s letter cuts H_red
    space = write_space(objects={"types": ["A320", "B738", "CRJ9", "E75L", "CRJ2", "E145",
                                           "B763", "B77W", "A388"], "vehicles": ["TUG"]})
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump({
        "name": "tiny", "space": str(space), "world": str(world), "data": str(tmp_path / "d"),
        "match": str(ROOT / "catalog" / "match-arc.yaml"),
        "probabilistic_match": str(ROOT / "catalog" / "match-probabilistic.yaml"),
        "motion_match": str(ROOT / "catalog" / "match-motion.yaml"),
        "train": str(TINY_TRAINING)}))
    return str(cfg)


def test_pipeline_end_to_end_beside_its_deployments(tmp_path, write_space, monkeypatch,
                                                    capsys):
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
                # the bank by deployment (nothing to match yet), then found up to date
                run = run_deployment("bank-refresh/bank-refresh", timeout=300)
                assert run.state.is_completed(), run.state
                c = pipeline_settings(cfg)
                assert not bank.pending_chunks(c.bank)
                # the run that built it reported its progress to the end: this one, or a
                # scheduled one (hourly at :15) that took the data folder's slot first
                built_by = completed_runs("bank-refresh/bank-refresh")
                assert str(run.id) in built_by
                assert progress_artifacts(*built_by).get("simulating") == 100.0
                built = Path(c.bank, "zarr.json").stat().st_mtime
                again = run_deployment("bank-refresh/bank-refresh", timeout=300)
                assert again.state.is_completed()
                assert Path(c.bank, "zarr.json").stat().st_mtime == built   # up to date
                end_to_end(cfg, c, tmp_path, write_space, monkeypatch, url, capsys)
                # the nightly by deployment adds a day: identified with the saved
                # combination, shown apart from Table 1, which stays on the models' own
                # test split
                table = pd.read_csv(Path(c.report) / "table1.csv", index_col=0)
                combination = (Path(c.models) / "combination" / "matches.json").read_bytes()
                n_identified = len(identify.read_identification(c.identification))
                run = run_deployment("nightly/nightly", timeout=900)
                assert run.state.is_completed(), run.state
                pd.testing.assert_frame_equal(
                    pd.read_csv(Path(c.report) / "table1.csv", index_col=0), table)
                assert (Path(c.models) / "combination" / "matches.json").read_bytes() == \
                    combination
                figures = json.loads((Path(c.report) / "figures.json").read_text())
                new = figures["stores"]["CavePerception"]["since_training"]
                assert new["events"] > 0 and new["days"] == 1
                assert len(identify.read_identification(c.identification)) == \
                    n_identified + new["events"]
                assert "## Days since training" in (Path(c.report) / "report.md").read_text()
                # a weekly and a bank refresh triggered together: the data folder's
                # concurrency slot runs them one after the other (and any scheduled run
                # that falls in the test)
                triggered = pd.Timestamp.now(tz="UTC")
                runs = [run_deployment(d, timeout=0) for d in ("weekly/weekly",
                                                               "bank-refresh/bank-refresh")]
                states = wait_for_runs([r.id for r in runs], timeout_s=900)
                assert all(st.is_completed() for st in states), states
                journal = pd.DataFrame([json.loads(line) for line in Path(
                    c.data, ".cavebank-runs.jsonl").read_text().splitlines()])
                for col in ("since", "until"):
                    journal[col] = pd.to_datetime(journal[col])
                held = journal[journal["since"] >= triggered].sort_values("since")
                assert {"weekly", "bank-refresh"} <= set(held["flow"])
                assert (held["until"].to_numpy()[:-1] <= held["since"].to_numpy()[1:]).all()
                # the weekly retrained phi(E) on every labelled day, the nightly's too
                labels = read_labels(c.models)
                assert len(set(labels["day"])) == len(archive.days(c.archive)) == 5
                # and the stores are whole: one identification per matched event
                m = matching.read_matches(c.matches)
                ident = identify.read_identification(c.identification)
                assert list(ident["event_id"]) == list(m["event_id"]) and len(m) > 0
        finally:
            os.killpg(served.pid, 15)
            served.wait(timeout=60)


def end_to_end(cfg, c, tmp_path, write_space, monkeypatch, api, capsys):
    """The pipeline's first run in this process, its figures and stores, a rerun, and
    what a user does next with the stores."""
    import cavebank.compute
    from flows.pipeline import pipeline

    clusters = []
    local_cluster = cavebank.compute.LocalCluster
    monkeypatch.setattr(cavebank.compute, "LocalCluster",
                        lambda *a, **k: clusters.append(k) or local_cluster(*a, **k))
    figures = pipeline(config=cfg)
    # one Dask cluster for the whole run: every stage on it, on 127.0.0.1
    assert len(clusters) == 1 and clusters[0]["host"] == "127.0.0.1"
    # the long stages reported their progress to Prefect, each to its end
    progress = progress_artifacts(figures["flow_run_id"])
    assert {"world days", "inverse days", "matching"} <= set(progress)
    assert all(v == 100.0 for v in progress.values())
    # phi(E) was trained with the pipeline's own training settings
    rf = json.loads((Path(c.models) / "type" / "rf" / "model.json").read_text())
    assert [rf["params"]] == train_settings(TINY_TRAINING).search["rf"]
    page = Path(figures["report"])
    assert page.exists() and "CavePerception (probabilistic H_red)" in page.read_text()
    table = pd.read_csv(Path(c.report) / "table1.csv", index_col=0)
    restricted = ": phi(E) restricted to H_red"
    assert list(table.index) == ["Random", "RF", "XGBoost", "Transformer", "phi(E)",
                                 "CavePerception", "CavePerception" + restricted,
                                 "CavePerception (probabilistic H_red)",
                                 "CavePerception (probabilistic H_red)" + restricted,
                                 "CavePerception (motion-only H_red)",
                                 "CavePerception (motion-only H_red)" + restricted,
                                 "CavePerception (motion-only H_red): matching alone",
                                 "CavePerception (motion-only H_red): matching alone, "
                                 "calibrated"]
    assert ((table.isna()) | ((table >= 0) & (table <= 1))).all().all()
    # the bank's gain over phi(E) restricted to H_red, with its interval, per scored task
    assert "## What the bank adds" in page.read_text()
    gains = [g for g in figures["gains"] if g["over"] == "phi(E) restricted to H_red"]
    assert gains and all(g["low"] <= g["gain"] <= g["high"] for g in gains)
    for png in page.parent.glob("group-rank-*.png"):
        assert png.stat().st_size > 5000
    assert len(list(page.parent.glob("group-rank-*.png"))) == 9      # 3 stores, 3 tasks
    # one identification per matched event, answers among phi(E)'s classes
    ident = identify.read_identification(c.identification)
    m = matching.read_matches(c.matches)
    assert list(ident["event_id"]) == list(m["event_id"])
    phi_classes = json.loads((Path(c.models) / "arc" / "phi" / "model.json").read_text())
    assert set(ident["arc"]) <= set(phi_classes["classes"])
    assert ((ident["arc_p"] >= ident["arc_2_p"].fillna(0)) & (ident["arc_p"] <= 1)).all()
    assert "identification_sample" in figures and figures["identification_sample"]
    # the open vocabulary: the type is any bank type, scored against the log's true type
    assert set(ident["type_source"]) <= set(vocabulary.SOURCES)
    labels = read_labels(c.models)
    test = labels[labels["split"] == "test"][["event_id", "true_type"]]
    answered = test.merge(ident[["event_id", "type"]], on="event_id", how="left").fillna("")
    every = pd.read_csv(Path(c.report) / "every_type.csv").set_index(["model", "group"])
    assert every.loc[("CavePerception, open vocabulary", "all"), "accuracy"] == \
        pytest.approx((answered["true_type"] == answered["type"]).mean(), abs=1e-3)
    events = pd.read_parquet(next(Path(c.matches).glob("ranked/*.parquet")))
    assert len(m) >= len(events) > 0 and (m["n_hred"] > 0).mean() > 0.9
    for name, f in figures["stores"].items():
        assert all(0 <= f[f"top3_{t}"] <= 1 for t in ("type", "cat17", "arc")), name
    # the per-class share of the type, literally: each true type's share in ranks 1-3
    scored = labels[labels["split"] == "test"][["event_id"]].merge(m, on="event_id")
    scored = scored[scored["rank_type"] >= 0]
    own = [((g["rank_type"] >= 1) & (g["rank_type"] <= 3)).mean()
           for _, g in scored.groupby("true_type")]
    assert figures["stores"]["CavePerception"]["per_class_top3_type"] == pytest.approx(
        np.mean(own))
    # a second run finds every stage done and changes nothing
    before = matching.read_matches(c.matches)
    pipeline(config=cfg)
    pd.testing.assert_frame_equal(matching.read_matches(c.matches), before)
    pd.testing.assert_frame_equal(identify.read_identification(c.identification), ident)
    plain_xarray_opens_the_stores(c)
    killed_identification_resumes(c, tmp_path, api)
    stores_at_file_urls(c, tmp_path)
    report_against_the_pipelines(c, tmp_path, capsys)
    real_readings_end_to_end(c, tmp_path)
    moved_bank(c, tmp_path, write_space)
    cold_start_curve(cfg, c, tmp_path)


def plain_xarray_opens_the_stores(c):
    """The bank, a day of events and a batch of readings, as a user without cavebank
    opens them: ``xarray.open_zarr`` and nothing else, every warning an error."""
    import warnings

    import xarray as xr

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        bank = xr.open_zarr(c.bank)
        day = sorted(p.name for p in (Path(c.events) / "days").iterdir() if p.is_dir())[-1]
        events = xr.open_zarr(f"{c.events}/days/{day}")
        readings = xr.open_zarr(f"{c.archive}/readings.zarr/days/{day}/world")
    assert list(bank.data_vars) == ["bits"]
    assert {"sensor_x", "sensor_y", "sensor_line", "type", "speed", "n_rows"} <= set(
        bank.coords)
    assert "event_id" in events and events.sizes["event"] == events.attrs["n"] > 0
    assert events.attrs["complete"] and "class_type" in events    # classified: refinished
    assert readings.sizes["reading"] == readings.attrs["n"] > 0


def cold_start_curve(cfg, c, tmp_path):
    """The cold start on the tiny pipeline's stores (2 training days, 1 validation, 1 test
    day). At no history the bank alone answers: its nearest type, as the literal loop
    over the motion-only score files finds it. Three days hold the whole history. A second
    run scores nothing again and writes the same table."""
    from cavebank.identify.combination import class_codes, class_distances_reference
    from flows.coldstart import cold_start

    curve = tmp_path / "coldstart.yaml"
    curve.write_text(yaml.safe_dump({"pipeline": cfg, "matches": c.store("matches-motion"),
                                     "days": [0, 3], "data": str(tmp_path / "cold")}))
    out = cold_start(config=str(curve))
    table = pd.read_csv(out["csv"])
    assert list(table["days"]) == [0, 3]
    labels = read_labels(c.models)
    test = labels[labels["split"] == "test"]
    coords = bank.read_coordinates(c.bank)
    types = sorted(set(coords["type"]))
    files = sorted(Path(c.store("matches-motion"), "scores").glob("*/*.parquet"))
    d = class_distances_reference(files, list(test["event_id"]),
                                  {"t": class_codes(coords["type"], types)}, {"t": len(types)}
                                  )[0]
    nearest = np.array([types[int(np.argmin(r))] if np.isfinite(r).any() else ""
                        for r in d["t"]])
    zero, whole = table.iloc[0], table.iloc[1]
    assert zero["phi(E) f1"] == 0 and zero["train_events"] == 0
    assert zero["CavePerception accuracy"] == pytest.approx(
        (nearest == test["true_type"].to_numpy()).mean(), abs=1e-4)
    assert whole["train_events"] > 0 and whole["validation_events"] > 0
    assert 0 <= whole["CavePerception f1"] <= 1 and 0 <= whole["phi(E) f1"] <= 1
    assert Path(out["png"]).stat().st_size > 10_000
    assert "| 0 | 0 / 0 |" in Path(out["md"]).read_text()
    again = cold_start(config=str(curve))
    pd.testing.assert_frame_equal(pd.read_csv(again["csv"]), table)


def moved_bank(c, tmp_path, write_space):
    """A results store whose bank moved after matching: the combination and the
    identification take the bank's new place (checked to be that bank) and write what
    they write at the old one; another bank is refused, naming the store."""
    import shutil

    from flows.bank import build_bank
    from flows.identify import identify_events
    from flows.match import run_matching
    from flows.train import fit_combination

    old, new = tmp_path / "moving" / "bank.zarr", tmp_path / "moved" / "bank.zarr"
    shutil.copytree(c.bank, old)
    matches = tmp_path / "moving" / "matches"     # the name the combination is fitted for
    run_matching(events=c.events, bank=str(old), out=str(matches), archive=c.archive,
                 settings=c.match)
    fitted = Path(fit_combination(events=c.events, models=c.models, matches=str(matches)))
    want = fitted.read_bytes()
    new.parent.mkdir()
    shutil.move(old, new)
    with pytest.raises(FileNotFoundError, match="moving/bank.zarr"):
        fit_combination(events=c.events, models=c.models, matches=str(matches))
    fit_combination(events=c.events, models=c.models, matches=str(matches), bank=str(new))
    assert fitted.read_bytes() == want
    identify_events(events=c.events, models=c.models, matches=str(matches),
                    out=str(tmp_path / "moved" / "identification"), bank=str(new))
    pd.testing.assert_frame_equal(
        identify.read_identification(str(tmp_path / "moved" / "identification")),
        identify.read_identification(c.identification))
    other = tmp_path / "other.zarr"
    build_bank(space=str(write_space("other.yaml", objects={"types": ["A320"],
                                                            "vehicles": ["TUG"]})),
               out=str(other))
    with pytest.raises(matching.MatchMismatch, match=str(matches)):
        identify_events(events=c.events, models=c.models, matches=str(matches),
                        out=str(tmp_path / "refused"), bank=str(other))


def stores_at_file_urls(c, tmp_path):
    """The results, identification and report stores written at file:// URLs, the models
    read from one: the same stores as at plain paths."""
    from flows.identify import identify_events
    from flows.match import run_matching
    from flows.report import write_report

    url = f"file://{tmp_path}/at-urls"
    run_matching(events=c.events, bank=c.bank, out=f"{url}/matches", archive=c.archive,
                 settings=c.match)
    pd.testing.assert_frame_equal(matching.read_matches(f"{tmp_path}/at-urls/matches"),
                                  matching.read_matches(c.matches))
    identify_events(events=c.events, models=f"file://{c.models}", matches=f"{url}/matches",
                    out=f"{url}/identification")
    pd.testing.assert_frame_equal(identify.read_identification(f"{url}/identification"),
                                  identify.read_identification(c.identification))
    write_report(models=f"file://{c.models}",
                 identification={"CavePerception": f"{url}/identification"},
                 out=f"{url}/report")
    got = pd.read_csv(tmp_path / "at-urls" / "report" / "table1.csv", index_col=0)
    want = pd.read_csv(Path(c.report) / "table1.csv", index_col=0)
    pd.testing.assert_series_equal(got.loc["CavePerception"], want.loc["CavePerception"])


def report_against_the_pipelines(c, tmp_path, capsys):
    """`cavebank report --against` the pipeline's own report, on the same stores: every
    figure equals the other run's, and each F1 is Table 1's, from the per-event file."""
    from cavebank.cli import main
    from flows.pipeline import _identification

    out = tmp_path / "report-again"
    named = [f"{n}={u}" for n, u in _identification(c).items()]
    assert main(["report", "--models", c.models, "--identification", *named, "--out",
                 str(out), "--against", c.report]) == 0
    assert "against.md" in capsys.readouterr().out and (out / "against.png").exists()
    paired = pd.read_csv(out / "against.csv")
    assert set(paired["results"]) == set(_identification(c))
    scored = paired.dropna(subset=["value"])
    assert len(scored) and (scored["difference"] == 0).all() and (scored["lo"] == 0).all()
    table = pd.read_csv(Path(c.report) / "table1.csv", index_col=0)
    f1 = paired[paired["figure"] == "CavePerception"].set_index(["results", "task"])["value"]
    for (name, task), v in f1.items():
        assert v == pytest.approx(table.loc[name, f"{task} f1"], abs=5e-4)
    # a folder that is not a report is named with the file it lacks
    code = main(["report", "--models", c.models, "--identification", *named, "--out",
                 str(tmp_path / "r3"), "--against", str(tmp_path)])
    assert code == 2 and f"{tmp_path}/events.parquet does not exist" in capsys.readouterr().err


def killed_identification_resumes(c, tmp_path, api):
    """SIGKILL of `cavebank identify` once it writes, then a rerun: the store of the
    uninterrupted run (the nightly's, from the same events, models and results)."""
    from tests.conftest import run_and_kill

    out = tmp_path / "identification-killed"
    cmd = [sys.executable, "-m", "cavebank.cli", "identify", "--events", c.events,
           "--models", c.models, "--matches", c.matches, "--out", str(out)]
    env = {**os.environ, "PREFECT_API_URL": api, "DO_NOT_TRACK": "1"}
    run_and_kill(cmd, env, lambda: int((out / "months").exists()), 1)
    rerun = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    pd.testing.assert_frame_equal(identify.read_identification(str(out)),
                                  identify.read_identification(c.identification))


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


def completed_runs(deployment: str) -> list[str]:
    """The ids of the completed flow runs of ``deployment`` ("flow/deployment")."""
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import (
        DeploymentFilter,
        DeploymentFilterId,
        FlowRunFilter,
        FlowRunFilterState,
        FlowRunFilterStateType,
    )
    from prefect.client.schemas.objects import StateType

    with get_client(sync_client=True) as client:
        d = client.read_deployment_by_name(deployment)
        runs = client.read_flow_runs(
            deployment_filter=DeploymentFilter(id=DeploymentFilterId(any_=[d.id])),
            flow_run_filter=FlowRunFilter(state=FlowRunFilterState(
                type=FlowRunFilterStateType(any_=[StateType.COMPLETED]))))
    return [str(r.id) for r in runs]


def progress_artifacts(*flow_run_ids: str) -> dict[str, float]:
    """Description -> last percentage of the progress artifacts of flow runs and of their
    subflow runs."""
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import FlowRunFilter, FlowRunFilterParentFlowRunId

    with get_client(sync_client=True) as client:
        runs = list(flow_run_ids) + [str(r.id) for r in client.read_flow_runs(
            flow_run_filter=FlowRunFilter(parent_flow_run_id=FlowRunFilterParentFlowRunId(
                any_=list(flow_run_ids))))]
        arts = [a for a in client.read_artifacts() if a.type == "progress"
                and str(a.flow_run_id) in runs]
    return {a.description.split(":")[0]: float(a.data) for a in arts}


def hand_written_readings(path: Path) -> Path:
    """One quiet quarter of an hour of the paper's field with one crossing, written here
    in the import format from three point dipoles (a nose gear on the guiding line, two
    main gears 3 m either side, 12 m behind) at 5 m/s, 0.8 m above the sensors, in an
    Earth field of (19000, 1500, -44000) nT: no cavebank.world, no movement log."""
    from cavebank.scene.field import load_layout

    layout = load_layout("paper")
    earth = np.array([19000.0, 1500.0, -44000.0])
    m = 30.0 * earth / np.linalg.norm(earth)              # induced moments, A m^2
    parts = np.array([[0.0, 0.0], [-12.0, 3.0], [-12.0, -3.0]])
    t0 = pd.Timestamp("2025-07-01T10:00:00Z")
    rows = []
    rng = np.random.default_rng(5)
    for j, sid in enumerate(layout.sensor_id):
        heartbeats = np.arange(-300.0, 600.0, 60.0) + rng.uniform(0, 60)
        near = np.arange(0.0, 60.0, 0.1)                   # 10 Hz while near
        for t in np.sort(np.concatenate([heartbeats, near])):
            b = earth + rng.normal(0, 3.0, 3)
            x_nose = -120.0 + 5.0 * t                      # crosses x = 0 at t = 24 s
            for px, py in parts:
                r = np.array([x_nose + px - layout.xy[j, 0], py - layout.xy[j, 1], 0.8])
                d = np.linalg.norm(r)
                if d < 12.0:
                    b += 100.0 * (3 * r * (m @ r) / d**2 - m) / d**3
            rows.append((t0 + pd.Timedelta(seconds=float(t)), str(sid), *b))
    df = pd.DataFrame(rows, columns=["time", "sensor_id", "x_nT", "y_nT", "z_nT"])
    df = df.sort_values(["time", "sensor_id"])
    df["time"] = df["time"].dt.strftime("%Y-%m-%dT%H:%M:%S.%fZ")
    df.to_csv(path, index=False)
    return path


def real_readings_end_to_end(c, tmp_path):
    """Readings of a file, no movement log: import, inverse (evaluation skipped), classify
    with the saved models, match, identify with the saved combination, report."""
    from cavebank.inverse import eventstore
    from cavebank.readings.ingest import import_readings
    from flows.identify import identify_events
    from flows.inverse import run_inverse
    from flows.match import run_matching
    from flows.report import write_report
    from flows.train import classify_events

    real = tmp_path / "real"
    summary = import_readings(hand_written_readings(tmp_path / "readings.csv"),
                              str(real / "archive"))
    assert not summary.quarantined and summary.imported == summary.rows > 0
    assert archive.read_movements(str(real / "archive")).empty
    inv = run_inverse(archive=str(real / "archive"), events=str(real / "events.zarr"))
    assert inv["evaluated"] is False
    assert not (real / "events.zarr" / "evaluation.json").exists()
    events = eventstore.read_events(str(real / "events.zarr"))
    assert len(events) >= 1
    classify_events(events=str(real / "events.zarr"), models=c.models)
    # the results folder carries the name the combination was fitted for ("matches")
    run_matching(events=str(real / "events.zarr"), bank=c.bank, out=str(real / "matches"),
                 archive=str(real / "archive"), settings=c.match)
    identify_events(events=str(real / "events.zarr"), models=c.models,
                    matches=str(real / "matches"), out=str(real / "identification"))
    ident = identify.read_identification(str(real / "identification"))
    assert list(ident["event_id"]) == list(events["event_id"])
    figures = write_report(models=c.models,
                           identification={"CavePerception": str(real / "identification")},
                           out=str(real / "report"))
    since = figures["stores"]["CavePerception"]["since_training"]
    assert since["events"] == len(events) and "f1" not in since      # nothing labels them
