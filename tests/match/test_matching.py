"""Matching against independent expectations: H_red by the rule, sdist by its literal
definition, the ranking recomputed; resumable; equal on Prefect + Dask, on a real
``dask scheduler`` with two ``dask worker`` processes, and with a worker killed."""

import os
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
import yaml

from cavebank import stores
from cavebank.forward import bank
from cavebank.identify.identification import silent_events
from cavebank.inverse import eventstore
from cavebank.match import matching
from cavebank.match.ranking import rank_event
from cavebank.match.reduction import Tolerances
from cavebank.match.sdist import sdist
from cavebank.settings import TASKS, inverse_settings, match_settings
from tests.conftest import demo_world_events, run_and_kill
from tests.match.test_reduction import by_pandas

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def matched_inputs(tmp_path_factory, demo_bank):
    """Three demo-world days, their events, and a classification written back for half
    of them (the true ARC; the other half unclassified, i.e. wildcards). The inverse
    fuses only overlapping fragments of a pass (``fragment_gap_s`` 0), so that some
    events hold no cell on the perpendicular line: the matching's unmatchable path."""
    tmp = tmp_path_factory.mktemp("match")
    inv = inverse_settings()
    inv = inv.model_copy(update={"fusion": inv.fusion.model_copy(update={"fragment_gap_s": 0.0})})
    archive_url, events_url = demo_world_events(tmp, "matchworld", 3, (10, 14), inv)
    from cavebank.classify.dataset import truth
    from cavebank.readings import archive
    events = eventstore.read_events(events_url)
    known = truth(events, archive.read_movements(archive_url))
    cls = np.where((known["arc"] != "") & (np.arange(len(events)) % 2 == 0), known["arc"],
                   "unclassified").astype(object)
    conf = np.where(cls == "unclassified", 0.3, 0.9)
    names = np.array(["A", "B", "C", "D", "E", "F"])
    proba = np.random.default_rng(1).dirichlet(np.ones(6) * 0.5, len(events)).astype(np.float32)
    eventstore.write_classification(events_url, events["day"].to_numpy(),
                                    {"arc": (cls, conf, (names, proba))}, "test")
    return archive_url, events_url, demo_bank


def test_probabilistic_reduction_takes_classes_up_to_the_mass(matched_inputs):
    _, events_url, _ = matched_inputs
    names, proba = eventstore.read_probabilities(events_url, "arc")
    assert names == ["A", "B", "C", "D", "E", "F"]
    plain = matching.hred_classes(events_url, "arc", None)
    cls = eventstore.read_classification(events_url, ("arc",))["class_arc"]
    assert list(plain) == ["" if c == "unclassified" else f"arc:{c}" for c in cls]
    for mass in (0.3, 0.8, 1.0):
        got = matching.hred_classes(events_url, "arc", mass)
        for p, g in zip(proba, got, strict=True):
            chosen = [c[4:] for c in g.split("|")]
            # the most probable classes, in order, and no fewer than reach the mass
            order = [names[k] for k in np.argsort(-p, kind="stable")]
            assert chosen == order[:len(chosen)]
            mass_taken = sum(p[names.index(c)] for c in chosen)
            assert mass_taken >= min(mass, p.sum()) - 1e-6 or len(chosen) == 6
            assert len(chosen) == 1 or mass_taken - p[names.index(chosen[-1])] < mass


def small_settings(tmp_path, **over):
    """The default settings in small work units, H_red cut by the ARC letter (the class
    the fixture's events carry)."""
    base = match_settings()
    s = base.model_copy(update={"reduction": base.reduction.model_copy(update={"category": "arc"}),
                                "days_per_batch": 1, "bank_block_chunks": 2, **over})
    path = tmp_path / "match.yaml"
    path.write_text(yaml.safe_dump(s.model_dump(mode="json")))
    return s, str(path)


@pytest.mark.parametrize("lines", [None, ["perpendicular"]])
def test_scores_are_sdist_over_hred_and_ranks_follow(matched_inputs, tmp_path, lines):
    archive_url, events_url, bank_url = matched_inputs
    s, _ = small_settings(tmp_path, lines=lines)
    counted = np.isin(bank.read_layout(bank_url).line, lines or ["along", "perpendicular"])

    def on_lines(matrix):                # the sensors off the counted lines read nothing
        out = matrix.copy()
        out[:, ~counted] = False
        return out
    plan = matching.plan_matching(events_url, bank_url, str(tmp_path / "m"), archive_url, s)
    matching.run_local(plan)
    scores = matching.read_scores(str(tmp_path / "m"))
    ranked = matching.read_matches(str(tmp_path / "m"))
    coords = bank.read_coordinates(bank_url)
    events = plan.events
    assert len(ranked) == len(events) and set(ranked["event_id"]) == set(events["event_id"])
    assert sum(plan.unit_pairs.values()) == len(scores)      # the progress bar's total
    assert (events["hred_class"] != "").any() and (events["hred_class"] == "").any()
    rng = np.random.default_rng(0)
    tol = Tolerances(s.reduction.speed_tolerance_mps, s.reduction.angle_tolerance_deg)
    ds = bank.open_bank(bank_url)
    labels = {"type": coords["type"].to_numpy(), "arc": coords["arc"].to_numpy(),
              "cat17": coords["cat17"].astype(str).to_numpy()}
    unmatchable = 0
    for row in events.itertuples(index=False):
        expected = by_pandas(coords, plan.real(row), tol)
        mine = scores[scores["event_id"] == row.event_id]
        assert mine["hypothesis"].tolist() == expected.tolist(), row.event_id
        e = eventstore.read_activation(events_url, row.event_id)
        for k in rng.choice(len(mine), min(6, len(mine)), replace=False) if len(mine) else []:
            h = int(mine["hypothesis"].iloc[k])
            assert mine["distance"].iloc[k] == sdist(on_lines(e),
                                                     on_lines(bank.activation(ds, h)))
        r = ranked[ranked["event_id"] == row.event_id].iloc[0]
        seen = bool(on_lines(e).any())
        unmatchable += not seen
        ref = rank_event(mine["hypothesis"].to_numpy(np.int64),
                         mine["distance"].to_numpy(np.int64), labels,
                         {t: getattr(row, f"true_{t}") for t in TASKS}, s.top_k, seen)
        assert r["n_hred"] == len(expected) and r["d_min"] == ref.d_min
        assert list(r["htilde"]) == ref.htilde.tolist()
        assert [r[f"rank_{t}"] for t in TASKS] == [ref.group_rank[t] for t in TASKS]
        assert [r[f"class_rank_{t}"] for t in TASKS] == [ref.class_rank[t] for t in TASKS]
        if len(mine) and seen:
            assert r["d_min"] == mine["distance"].min()
        if not seen:     # nothing on the counted lines: no groups, no answer, ranks 0
            assert r["n_groups"] == 0 and not len(r["top_hypotheses"]) and r["d_min"] == -1
            assert all(r[f"predicted_{t}"] == "" for t in TASKS)
            assert all(r[f"rank_{t}"] == (0 if getattr(row, f"true_{t}") else -1)
                       for t in TASKS)
    # every event has a cell somewhere; on the perpendicular line alone some have none
    assert (unmatchable > 0) == (lines is not None), unmatchable
    # the identification reads them from the ranked rows (their own evidence model)
    silent = set(ranked.loc[silent_events(ranked), "event_id"])
    assert silent == {row.event_id for row in events.itertuples(index=False)
                      if not on_lines(eventstore.read_activation(events_url, row.event_id)).any()
                      and len(by_pandas(coords, plan.real(row), tol))}


@pytest.mark.parametrize(("score", "speed_weight"),
                         [("signal", 0.0), ("signal", 0.4), ("tanimoto", 0.0)])
def test_a_second_score_reranks_sdists_nearest_by_its_definition(matched_inputs, tmp_path,
                                                                 score, speed_weight):
    """With ``rerank``, the ``candidates`` hypotheses of each bank block nearest by sdist
    carry the second score's distance (score_literal on the event's and the bank's coded
    deviations, or their B) plus the speed prior's w (v_h - v)^2 (v the event's estimated
    speed, none where it is unknown), in millionths and at most 10^6; every other its
    sdist behind them."""
    from cavebank import codes
    from cavebank.overlap import score_literal
    from cavebank.settings import Rerank

    archive_url, events_url, bank_url = matched_inputs
    n = 5
    s, _ = small_settings(tmp_path, lines=["perpendicular"], rerank=Rerank(
        score=score, candidates=n, speed_weight=speed_weight))
    plain, _ = small_settings(tmp_path, lines=["perpendicular"])
    out, ref = str(tmp_path / "r"), str(tmp_path / "p")
    for settings, where in ((s, out), (plain, ref)):
        matching.run_local(matching.plan_matching(events_url, bank_url, where, archive_url,
                                                  settings))
    got, base = matching.read_scores(out), matching.read_scores(ref)
    assert got[["event_id", "hypothesis"]].equals(base[["event_id", "hypothesis"]])
    counted = bank.read_layout(bank_url).line == "perpendicular"
    ds = bank.open_bank(bank_url)
    block = 2 * bank.read_chunk_size(bank_url)
    table = eventstore.read_events(events_url)
    days = dict(zip(table["event_id"].astype(str), table["day"], strict=True))
    speeds = dict(zip(table["event_id"].astype(str), table["speed"], strict=True))
    hyp_speed = bank.read_coordinates(bank_url)["speed"].to_numpy(np.float64)
    unit = matching.RERANK_UNIT
    checked = moved = 0
    for event_id, mine in got.groupby("event_id"):
        sd = base.loc[mine.index, "distance"].to_numpy()
        h = mine["hypothesis"].to_numpy()
        d = mine["distance"].to_numpy()
        ids, devs = eventstore.read_day_deviations(events_url, days[event_id])
        e_dev = codes.log_deviation(devs[ids.index(event_id)]) * counted
        e_bits = eventstore.read_activation(events_url, event_id) * counted
        for b in np.unique(h // block):
            inb = np.flatnonzero(h // block == b)
            near = inb[np.argsort(sd[inb], kind="stable")[:n]]
            rest = np.setdiff1d(inb, near)
            assert (d[rest] == unit + 1 + sd[rest]).all()
            # the literal score (a loop over every shift) on the two nearest of a block,
            # for the first 60 (events in store order; of ~300, whose literal loops cost a
            # minute of the suite with the binary scores)
            for k in near[:2] if checked < 60 else ():
                if score == "signal":
                    sim = codes.log_deviation(bank.read_deviation_rows(
                        bank_url, h[k:k + 1])[0, :int(ds.n_rows[h[k]])]) * counted
                    want = score_literal("signal", e_dev, sim)
                else:
                    want = score_literal(score, e_bits, bank.activation(ds, int(h[k])) * counted)
                want, v = float(want), speeds[event_id]
                if not np.isnan(v):
                    want += speed_weight * (hyp_speed[h[k]] - v) ** 2
                    moved += want > 0 and hyp_speed[h[k]] != v and speed_weight > 0
                assert d[k] == min(round(want * unit), unit), (event_id, h[k])
                checked += 1
    assert checked >= 10
    assert moved >= 10 if speed_weight else moved == 0


def test_the_speed_prior_by_hand_and_without_it_the_fingerprint_of_before():
    """w (v_h - v)^2 by hand, zeros where the speed is unknown or w is 0; settings without
    a prior keep the fingerprint of the settings before it had a field, a prior changes it."""
    from cavebank.settings import Rerank
    got = matching.speed_prior(0.15, 6.0, np.array([5.0, 6.0, 6.5, 8.0]))
    assert np.allclose(got, [0.15, 0.0, 0.0375, 0.6])
    assert not matching.speed_prior(0.15, float("nan"), np.array([5.0, 7.0])).any()
    assert not matching.speed_prior(0.0, 6.0, np.array([5.0, 7.0])).any()
    s = match_settings("catalog/match-motion.yaml").model_copy(
        update={"rerank": Rerank(score="signal", candidates=64)})
    before = s.model_dump(mode="json")
    before["rerank"] = {"score": "signal", "candidates": 64}
    assert matching.fingerprint(s, "b", "e") == matching._fingerprint(before, "b", "e")
    prior = s.model_copy(update={"rerank": Rerank(score="signal", candidates=64,
                                                  speed_weight=0.15)})
    assert matching.fingerprint(prior, "b", "e") != matching.fingerprint(s, "b", "e")
    assert match_settings("catalog/match-motion-signal.yaml").rerank.speed_weight > 0


def test_other_settings_are_refused_then_replaced(matched_inputs, tmp_path):
    archive_url, events_url, bank_url = matched_inputs
    s, _ = small_settings(tmp_path)
    out = str(tmp_path / "m")
    matching.plan_matching(events_url, bank_url, out, archive_url, s)
    other = s.model_copy(update={"top_k": 3})
    with pytest.raises(matching.MatchMismatch, match="overwrite"):
        matching.plan_matching(events_url, bank_url, out, archive_url, other)
    plan = matching.plan_matching(events_url, bank_url, out, archive_url, other, overwrite=True)
    assert len(plan.pending_units) == len(plan.units)


def test_a_ranked_file_of_older_columns_is_ranked_again_from_its_scores(matched_inputs,
                                                                       tmp_path):
    """A batch ranked before the class ranks existed (its file lacks their columns) is
    pending again, its scores are kept and not scored again, and the store ends as an
    uninterrupted run writes it."""
    import pyarrow.parquet as pq
    archive_url, events_url, bank_url = matched_inputs
    s, _ = small_settings(tmp_path)
    out = str(tmp_path / "m")
    matching.run_local(matching.plan_matching(events_url, bank_url, out, archive_url, s))
    whole = matching.read_matches(out)
    old = sorted((tmp_path / "m" / "ranked").glob("*.parquet"))[0]
    table = pq.read_table(old)
    pq.write_table(table.drop([f"class_rank_{t}" for t in TASKS]), old)
    scores = {p: p.stat().st_mtime_ns for p in (tmp_path / "m" / "scores").rglob("*.parquet")}
    plan = matching.plan_matching(events_url, bank_url, out, archive_url, s)
    assert plan.pending_units == [] and plan.pending_batches == [old.stem]
    matching.run_local(plan)
    assert {p: p.stat().st_mtime_ns for p in scores} == scores
    pd.testing.assert_frame_equal(matching.read_matches(out), whole)


def test_a_bank_chunk_is_read_once_and_the_bank_opened_once(matched_inputs, tmp_path,
                                                            monkeypatch):
    """The units run block by block, so that a process reads each bank chunk once however
    many event batches it scores against it, and each unit reads its batch's days."""
    archive_url, events_url, bank_url = matched_inputs
    s, _ = small_settings(tmp_path, bank_block_chunks=1)
    opened, days_read, chunks_read = [], [], []
    real_open, real_read = stores.open_group, eventstore.read_day_activations
    real_rows = bank.read_rows
    monkeypatch.setattr(stores, "open_group",
                        lambda *a, **k: opened.append(a[0]) or real_open(*a, **k))
    monkeypatch.setattr(eventstore, "read_day_activations",
                        lambda url, day: days_read.append(day) or real_read(url, day))
    monkeypatch.setattr(bank, "read_rows",
                        lambda url, h, *a: chunks_read.append(int(h[0])) or real_rows(url, h, *a))
    plan = matching.plan_matching(events_url, bank_url, str(tmp_path / "m"), archive_url, s)
    assert [u for u in opened if u == bank_url] == [bank_url]
    assert plan.units == sorted(plan.units, key=lambda u: (u[1], u[0]))
    batches_per_block = pd.Series([k for _, k in plan.units]).value_counts()
    assert batches_per_block.max() > 1          # several batches share a block's chunks
    matching._batch_matrices.cache_clear()
    matching._chunk_simulations.cache_clear()
    for b, k in plan.units:
        matching.score_unit(plan, b, k)
    touched = sorted({int(h) // plan.chunk_size * plan.chunk_size
                      for b, k in plan.units
                      for h in np.concatenate(plan.hred(plan.events[plan.events["batch"] == b]))
                      if plan.blocks[k][0] <= h < plan.blocks[k][1]})
    assert sorted(chunks_read) == touched
    # a batch's days are read again by its next unit unless another batch came between
    want = [d for (b, _), prev in zip(plan.units, [None] + plan.units[:-1], strict=True)
            if prev is None or prev[0] != b
            for d in sorted(set(plan.events.loc[plan.events["batch"] == b, "day"]))]
    assert len(days_read) <= len(want) and set(days_read) == set(want)


def reference(matched_inputs, tmp_path, settings):
    archive_url, events_url, bank_url = matched_inputs
    out = str(tmp_path / "reference")
    matching.run_local(matching.plan_matching(events_url, bank_url, out, archive_url,
                                              settings))
    return out


def assert_same_results(a, b):
    pd.testing.assert_frame_equal(matching.read_scores(a), matching.read_scores(b))
    pd.testing.assert_frame_equal(matching.read_matches(a), matching.read_matches(b))
    names = lambda p: sorted(str(f.relative_to(p)) for f in p.rglob("*.parquet"))  # noqa: E731
    from pathlib import Path
    assert names(Path(a)) == names(Path(b))


def test_flow_equals_single_process_and_resumes(prefect_api, matched_inputs, tmp_path):
    from flows.match import run_matching

    archive_url, events_url, bank_url = matched_inputs
    s, path = small_settings(tmp_path)
    ref = reference(matched_inputs, tmp_path, s)
    out = str(tmp_path / "flow")
    summary = run_matching(events=events_url, bank=bank_url, out=out, archive=archive_url,
                           settings=path)
    assert summary["events"] == len(matching.read_matches(ref))
    assert_same_results(out, ref)
    assert run_matching(events=events_url, bank=bank_url, out=out, archive=archive_url,
                        settings=path)["scored_units"] == 0


def _env(prefect_api):
    return {**os.environ, "PREFECT_API_URL": prefect_api, "DO_NOT_TRACK": "1"}


def test_killed_run_resumes_to_the_same_results(prefect_api, matched_inputs, tmp_path):
    archive_url, events_url, bank_url = matched_inputs
    s, path = small_settings(tmp_path, bank_block_chunks=1)
    ref = reference(matched_inputs, tmp_path, s)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "cavebank.cli", "match", "run", "--events", events_url,
           "--bank", bank_url, "--out", str(out), "--archive", archive_url, "--settings", path]
    run_and_kill(cmd, _env(prefect_api), lambda: len(list(out.glob("scores/*/*.parquet"))), 4)
    n_units = len(matching.plan_matching(events_url, bank_url, str(out), archive_url, s).units)
    written = len(list(out.glob("scores/*/*.parquet")))
    assert 4 <= written < n_units, "the run was not killed mid-run"
    rerun = subprocess.run(cmd, env=_env(prefect_api), capture_output=True, text=True,
                           timeout=300)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert_same_results(str(out), ref)


def test_on_real_dask_processes_with_a_worker_killed(prefect_api, dask_worker_processes,
                                                     matched_inputs, tmp_path):
    address, workers = dask_worker_processes
    archive_url, events_url, bank_url = matched_inputs
    s, path = small_settings(tmp_path, bank_block_chunks=1)
    ref = reference(matched_inputs, tmp_path, s)
    out = tmp_path / "remote"
    cmd = [sys.executable, "-m", "cavebank.cli", "match", "run", "--events", events_url,
           "--bank", bank_url, "--out", str(out), "--archive", archive_url, "--settings",
           path, "--scheduler", address]
    proc = subprocess.Popen(cmd, env=_env(prefect_api), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 240
    while len(list(out.glob("scores/*/*.parquet"))) < 3 and time.monotonic() < deadline \
            and proc.poll() is None:
        time.sleep(0.02)
    workers[0].kill()                                     # SIGKILL, mid-run
    n_units = len(matching.plan_matching(events_url, bank_url, str(out), archive_url, s).units)
    assert len(list(out.glob("scores/*/*.parquet"))) < n_units, "killed too late"
    stdout, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, stdout[-3000:]
    assert_same_results(str(out), ref)
