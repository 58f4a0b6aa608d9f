"""The cavebank command: every stage answers --help, missing inputs are named."""

import subprocess
import sys

import pytest

from cavebank.cli import main, parser

STAGES = [["catalog", "build"], ["catalog", "check"], ["bank", "build"], ["bank", "info"],
          ["bank", "plot"], ["world", "generate"], ["archive", "import"], ["archive", "info"],
          ["archive", "plot"], ["inverse", "run"], ["inverse", "evaluate"], ["train"],
          ["classify"], ["combination", "fit"], ["identify"], ["report"], ["pipeline", "run"],
          ["match", "run"], ["match", "show"], ["fidelity"]]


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
    (["fidelity", "--events", "/no/e.zarr", "--archive", "a"], "events store /no/e.zarr"),
    (["fidelity", "--events", "e", "--archive", "a", "--true-kinematics"],
     "--true-kinematics needs --world"),
    (["fidelity", "--events", "/no/e.zarr", "--archive", "a", "--world", "w.yaml"],
     "events store /no/e.zarr"),
    (["fidelity", "--events", "e", "--archive", "a", "--levels", "300,100"],
     "'300,100': levels_nT [300.0, 100.0]: expected positive increasing thresholds"),
    (["fidelity", "--events", "e", "--archive", "a", "--levels", "a,b"],
     "'a,b': could not convert"),
    (["identify", "--events", "/no/e.zarr", "--models", "m", "--matches", "x", "--out", "o"],
     "events store /no/e.zarr"),
    (["report", "--models", "/no/models", "--identification", "CP=x", "--out", "r"],
     "models folder /no/models does not exist (no labels.parquet)"),
    (["pipeline", "run", "--config", "/no/pipeline.yaml"],
     "pipeline configuration /no/pipeline.yaml does not exist"),
])
def test_missing_inputs_are_named(argv, named, tmp_path):
    r = subprocess.run([sys.executable, "-m", "cavebank.cli", *argv], capture_output=True,
                       text=True, cwd=tmp_path, timeout=120)
    assert r.returncode != 0 and named in r.stderr
