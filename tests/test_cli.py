"""The cavebank command: every stage answers --help, missing inputs are named."""

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import cavebank
from cavebank.cli import main, parser
from cavebank.settings import CATALOG

STAGES = [["catalog", "build"], ["catalog", "check"], ["bank", "build"], ["bank", "info"],
          ["bank", "plot"], ["world", "generate"], ["archive", "import"], ["archive", "info"],
          ["archive", "plot"], ["inverse", "run"], ["inverse", "evaluate"], ["train"],
          ["calibrate"], ["classify"], ["combination", "fit"], ["identify"], ["report"],
          ["pipeline", "run"],
          ["match", "run"], ["match", "show"], ["fidelity"], ["sweep"], ["coldstart"],
          ["live"]]


@pytest.mark.parametrize("argv", STAGES, ids=" ".join)
def test_every_stage_has_help(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main([*argv, "--help"])
    assert e.value.code == 0
    assert "usage: cavebank" in capsys.readouterr().out


def test_the_parser_knows_every_stage():
    sub = next(a for a in parser()._actions if a.dest == "stage")
    assert set(sub.choices) == {a[0] for a in STAGES}


@pytest.mark.parametrize("argv, named", [
    (["match", "run", "--events", "/no/events.zarr", "--bank", "/no/bank.zarr", "--out", "x"],
     "events store /no/events.zarr does not exist"),
    (["classify", "--events", "/no/e.zarr", "--models", "m"], "events store /no/e.zarr"),
    (["sweep", "--config", "/no/sweep.yaml"], "sweep configuration /no/sweep.yaml"),
    (["fidelity", "--events", "/no/e.zarr", "--archive", "a"], "events store /no/e.zarr"),
    (["fidelity", "--events", "e", "--archive", "a", "--true-kinematics"],
     "--true-kinematics needs --world"),
    (["fidelity", "--events", "/no/e.zarr", "--archive", "a", "--world", "w.yaml"],
     "events store /no/e.zarr"),
    (["fidelity", "--events", "e", "--archive", "a", "--levels", "300,100"],
     "'300,100': levels_nT [300.0, 100.0]: expected positive increasing thresholds"),
    (["calibrate", "--events", "/no/e.zarr", "--archive", "a", "--models", "m", "--out", "c"],
     "events store /no/e.zarr"),
    (["fidelity", "--events", "e", "--archive", "a", "--scores", "sdist,cosine"],
     "unknown score 'cosine'"),
    (["fidelity", "--events", "e", "--archive", "a", "--levels", "a,b"],
     "'a,b': could not convert"),
    (["fidelity", "--events", "e", "--archive", "a", "--against", "/no/base.csv"],
     "file /no/base.csv does not exist"),
    (["identify", "--events", "/no/e.zarr", "--models", "m", "--matches", "x", "--out", "o"],
     "events store /no/e.zarr"),
    (["report", "--models", "/no/models", "--identification", "CP=x", "--out", "r"],
     "models folder /no/models does not exist (no labels.parquet)"),
    (["pipeline", "run", "--config", "/no/pipeline.yaml"],
     "pipeline configuration /no/pipeline.yaml does not exist"),
    (["bank", "info", "/no/bank.zarr"], "bank /no/bank.zarr does not exist"),
    (["bank", "plot", "/no/bank.zarr"], "bank /no/bank.zarr does not exist"),
    (["coldstart", "--config", "/no/c.yaml"], "cold-start configuration /no/c.yaml does not"),
    (["train", "--events", "e", "--archive", "a", "--out", "o", "--settings", "/no/t.yaml"],
     "training settings /no/t.yaml does not exist"),
])
def test_missing_inputs_are_named(argv, named, tmp_path, monkeypatch, capsys):
    """In process (the console script itself: the tests below)."""
    monkeypatch.chdir(tmp_path)
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err
    assert code == 2 and named in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err


def test_a_fidelity_base_of_other_columns_is_named(tmp_path, capsys):
    base = tmp_path / "base.csv"
    base.write_text("event_id,day,score,hubness,rank_type\ne1,2025-01-01,signal,none,1\n")
    code = main(["fidelity", "--events", "e", "--archive", "a", "--against", str(base)])
    err = capsys.readouterr().err
    assert code == 2 and f"{base}: no column 'rank_cat17'" in err, err


def test_a_report_base_of_other_columns_is_named_before_the_report_runs(tmp_path, capsys):
    import pandas as pd

    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "labels.parquet").write_bytes(b"")
    (tmp_path / "ident").mkdir()
    (tmp_path / "ident" / "identification.json").write_text("{}")
    (tmp_path / "other").mkdir()
    pd.DataFrame({"results": ["CP"], "event_id": [1]}).to_parquet(
        tmp_path / "other" / "events.parquet")
    code = main(["report", "--models", str(tmp_path / "models"), "--identification",
                 f"CP={tmp_path / 'ident'}", "--out", str(tmp_path / "r"), "--against",
                 str(tmp_path / "other")])
    err = capsys.readouterr().err
    assert code == 2 and f"{tmp_path / 'other' / 'events.parquet'}: no column 'day'" in err
    assert not (tmp_path / "r").exists()


def run(argv, cwd, *options):
    return subprocess.run([sys.executable, "-m", "cavebank.cli", *options, *argv],
                          capture_output=True, text=True, cwd=cwd, timeout=120,
                          env={**os.environ, "PREFECT_HOME": str(cwd / "prefect"),
                               "DO_NOT_TRACK": "1"})


def bad_pipeline(tmp_path, world_edit: str = "", match_edit: str = "") -> Path:
    """A pipeline whose world or matching settings hold the given lines."""
    world = tmp_path / "world.yaml"
    world.write_text(f"base: {CATALOG / 'worlds' / 'demo.yaml'}\n{world_edit}")
    match = tmp_path / "match.yaml"
    match.write_text(f"base: {CATALOG / 'match.yaml'}\n{match_edit}")
    cfg = tmp_path / "pipeline.yaml"
    cfg.write_text(yaml.safe_dump({
        "name": "bad", "space": str(CATALOG / "spaces" / "demo.yaml"), "world": str(world),
        "data": str(tmp_path / "d"), "match": str(match),
        "probabilistic_match": str(CATALOG / "match-probabilistic.yaml")}))
    return cfg


@pytest.mark.parametrize("world_edit, match_edit, named", [
    ("traffic: {speedz_mps: 3}\n", "", "world.yaml: record traffic.speedz_mps, field "
     "'speedz_mps': unknown key"),
    ("days: many\n", "", "world.yaml: record days, field 'days': Input should be a valid "
     "integer"),
    ("", "kernel: fast\n", "match.yaml: record kernel, field 'kernel': Input should be "),
    ("", "top_k: -1\n", "match.yaml: record top_k, field 'top_k': Input should be greater"),
])
def test_bad_settings_stop_the_pipeline_before_anything_starts(tmp_path, world_edit,
                                                              match_edit, named):
    r = run(["pipeline", "run", "--config", str(bad_pipeline(tmp_path, world_edit,
                                                             match_edit))], tmp_path)
    assert r.returncode == 2 and named in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and "prefect" not in r.stderr.lower()
    assert not (tmp_path / "d").exists()                 # nothing was written


def test_verbose_shows_the_traceback_and_version_is_printed(tmp_path):
    r = run(["bank", "info", "/no/bank.zarr"], tmp_path, "-v")
    assert r.returncode != 0 and "Traceback" in r.stderr
    v = run([], tmp_path, "--version")
    assert v.returncode == 0 and v.stdout.strip() == f"cavebank {cavebank.__version__}"


def test_every_argument_has_help():
    def walk(p):
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for sub in a.choices.values():
                    yield from walk(sub)
            elif a.dest not in ("help", "version"):
                yield p.prog, a
    missing = [f"{prog} {'/'.join(a.option_strings) or a.dest}" for prog, a in walk(parser())
               if not a.help]
    assert not missing, missing


def misspelt_space(tmp_path) -> Path:
    """The demo space with ``speeds_mps`` misspelt ``speedz_mps``."""
    doc = yaml.safe_load((CATALOG / "spaces" / "demo.yaml").read_text())
    doc["speedz_mps"] = doc.pop("speeds_mps")
    path = tmp_path / "space.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def misspelt_space_sweep(tmp_path, space: Path) -> Path:
    doc = yaml.safe_load((CATALOG / "sweeps" / "default.yaml").read_text())
    doc.update(space=str(space), data=str(tmp_path / "d"), bank=str(tmp_path / "d" / "b"))
    for key in ("world", "match", "motion_match"):
        if doc.get(key):
            doc[key] = str(CATALOG / doc[key].removeprefix("catalog/"))
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize("command", ["bank build", "pipeline run", "sweep", "fidelity"])
def test_a_misspelt_space_key_is_named_before_anything_starts(tmp_path, command):
    space = misspelt_space(tmp_path)
    pipe = bad_pipeline(tmp_path)
    doc = yaml.safe_load(pipe.read_text())
    pipe.write_text(yaml.safe_dump({**doc, "space": str(space)}))
    argv = {"bank build": ["bank", "build", "--space", str(space), "--out",
                           str(tmp_path / "d" / "bank.zarr")],
            "pipeline run": ["pipeline", "run", "--config", str(pipe)],
            "sweep": ["sweep", "--config", str(misspelt_space_sweep(tmp_path, space))],
            "fidelity": ["fidelity", "--events", str(tmp_path), "--archive", str(tmp_path),
                         "--space", str(space)]}[command]
    (tmp_path / "zarr.json").write_text("{}")        # fidelity's events store is "there"
    r = run(argv, tmp_path)
    assert r.returncode == 2, r.stderr
    assert f"{space}: record speedz_mps, field 'speedz_mps': unknown key" in r.stderr
    assert "speeds_mps" in r.stderr.splitlines()[0]           # named as the likely meaning
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    # no Prefect API started (it would have made its database under PREFECT_HOME) and
    # nothing was written
    assert not [f for f in (tmp_path / "prefect").rglob("*") if f.is_file()]
    # (a sweep writes its points' settings files first, to validate them)
    assert not [f for f in (tmp_path / "d").rglob("*") if f.is_file() and f.suffix != ".yaml"]
    assert command == "sweep" or not (tmp_path / "d").exists()


def test_a_refused_input_is_reported_without_importing_the_stages_it_needs_not(tmp_path):
    """The one-line errors of every stage share a base (cavebank.errors.RefusedInput), so
    the command line catches them without importing torch, scikit-learn or Prefect."""
    code = ("import sys; from cavebank.cli import main; rc = main(['bank', 'info', "
            "'/no/b.zarr']); print(rc, [m for m in ('torch', 'sklearn', 'prefect') "
            "if m in sys.modules])")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=tmp_path, timeout=120)
    assert r.stdout.strip() == "2 []", r.stdout + r.stderr
    assert "bank /no/b.zarr does not exist" in r.stderr


@pytest.mark.parametrize("module, name", [
    ("cavebank.forward.bank", "BankMismatch"), ("cavebank.forward.bank", "BankIncomplete"),
    ("cavebank.readings.archive", "ArchiveMismatch"), ("cavebank.readings.ingest", "ImportRefused"),
    ("cavebank.inverse.eventstore", "EventStoreMismatch"),
    ("cavebank.classify.models", "ModelMismatch"), ("cavebank.match.matching", "MatchMismatch"),
    ("cavebank.match.reduction", "UnknownClass"), ("cavebank.versioning", "OutdatedStore"),
    ("cavebank.lock", "FolderBusy"), ("cavebank.errors", "CatalogError"),
])
def test_every_refused_input_is_one_line_at_the_command_line(module, name):
    import importlib

    from cavebank.errors import RefusedInput

    assert issubclass(getattr(importlib.import_module(module), name), RefusedInput)


def test_a_catalog_space_is_found_from_any_directory(tmp_path, monkeypatch):
    """`bank build --space catalog/spaces/demo.yaml` run outside the checkout validates
    (and then builds) the catalog's own file, as the flow's loader finds it."""
    from cavebank.cli import _validate_space

    monkeypatch.chdir(tmp_path)
    assert _validate_space("catalog/spaces/demo.yaml") == str(CATALOG / "spaces" / "demo.yaml")


@pytest.mark.parametrize("given, waited", [(None, 120), ("45", 45)])
def test_the_temporary_prefect_api_gets_two_minutes_to_start(given, waited):
    """A command's temporary Prefect API may start slowly on busy cores: the CLI gives it
    120 s instead of Prefect's 20, unless the user set the limit."""
    env = {k: v for k, v in os.environ.items()
           if k != "PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS"}
    if given is not None:
        env["PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS"] = given
    out = subprocess.run([sys.executable, "-c", (
        "import cavebank.cli\nfrom prefect.settings import get_current_settings\n"
        "print(get_current_settings().server.ephemeral.startup_timeout_seconds)")],
        env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split()[-1] == str(waited)
