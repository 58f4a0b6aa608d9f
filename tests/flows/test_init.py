"""flows/__init__.py: the library's loggers reach Prefect's flow-run logs, and nothing is
reported beyond this machine (checked in a fresh interpreter, where flows loads before
Prefect as it does for the CLI and the deployments)."""

import json
import os
import subprocess
import sys

from tests.conftest import ROOT


def test_library_logs_reach_the_flow_run_logs():
    code = ("import flows.pipeline, json, logging, os; print(json.dumps({"
            "'handlers': [type(h).__name__ for h in logging.getLogger('cavebank').handlers],"
            "'track': os.environ.get('DO_NOT_TRACK')}))")
    env = {k: v for k, v in os.environ.items()
           if k not in ("PREFECT_LOGGING_EXTRA_LOGGERS", "DO_NOT_TRACK")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=ROOT, env=env, timeout=120)
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert "APILogHandler" in got["handlers"] and got["track"] == "1"
