"""The bank flow through Prefect and Dask: equal to a single process, resumable after
SIGKILL, and on an existing ``dask scheduler`` with ``dask worker`` processes."""

import os
import subprocess
import sys

import numpy as np
import pytest
import zarr

from cavebank.forward import bank
from cavebank.forward.hypotheses import load_space
from tests.conftest import assert_same_store, run_and_kill

pytestmark = pytest.mark.slow


def reference_store(url, space_file, objects):
    plan = bank.plan_bank(load_space(space_file, objects), objects)
    bank.create_store(url, plan)
    for c in range(plan.n_chunks):
        bank.build_chunk(c, url, plan)
    return plan


def test_flow_equals_single_process(prefect_api, objects, write_space, tmp_path):
    from flows.bank import build_bank

    space = write_space()
    reference_store(str(tmp_path / "ref.zarr"), space, objects)
    out = str(tmp_path / "flow.zarr")
    summary = build_bank(space=str(space), out=out)
    assert summary["hypotheses"] == summary["built"] == 64
    assert_same_store(out, str(tmp_path / "ref.zarr"))
    # a second run finds nothing to do and changes nothing
    assert build_bank(space=str(space), out=out)["built"] == 0
    assert_same_store(out, str(tmp_path / "ref.zarr"))


def _env(prefect_api):
    return {**os.environ, "PREFECT_API_URL": prefect_api, "DO_NOT_TRACK": "1"}


def test_killed_build_resumes_to_the_same_store(prefect_api, objects, write_space, tmp_path):
    space = write_space(objects={"types": ["A320", "A388", "B744", "CRJ9"],
                                 "vehicles": ["TUG", "BUS"]},
                        speeds_mps={"start": 2, "stop": 6, "step": 1},
                        angles_deg=[-2, 0, 2], offsets_m=[-1, 0, 1], chunk_size=1)
    out = str(tmp_path / "killed.zarr")
    cmd = [sys.executable, "-m", "cavebank.cli", "bank", "build", "--space", str(space),
           "--out", out]
    run_and_kill(cmd, _env(prefect_api),
                 lambda: int(zarr.open_group(out, mode="r")["chunk_done"][:].sum()), 40)
    done = int(zarr.open_group(out, mode="r")["chunk_done"][:].sum())
    pending = bank.pending_chunks(out)
    assert done >= 40 and 0 < len(pending) < 540, "the build was not killed mid-run"

    rerun = subprocess.run(cmd, env=_env(prefect_api), capture_output=True, text=True,
                           timeout=300)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert f"{len(pending):,} built now" in rerun.stdout
    reference_store(str(tmp_path / "ref.zarr"), space, objects)
    assert_same_store(out, str(tmp_path / "ref.zarr"))


def test_flow_on_an_existing_scheduler(prefect_api, dask_processes, objects, write_space,
                                       tmp_path, monkeypatch):
    from flows.bank import build_bank

    space = write_space(seed=11)
    reference_store(str(tmp_path / "ref.zarr"), space, objects)
    monkeypatch.setenv("CAVEBANK_DASK_SCHEDULER", dask_processes)  # the environment variable
    out = str(tmp_path / "remote.zarr")
    assert build_bank(space=str(space), out=out)["built"] == 64
    assert_same_store(out, str(tmp_path / "ref.zarr"))
    assert np.all(zarr.open_group(out, mode="r")["chunk_done"][:] == 1)
