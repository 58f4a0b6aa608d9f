"""Prefect flows: thin wiring of cavebank functions into tasks and subflows."""

import os

# Prefect's telemetry and analytics would reach beyond this machine: off unless asked for.
os.environ.setdefault("DO_NOT_TRACK", "1")
os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
# The library's own log lines (training progress, cluster start, identification) reach
# the flow-run logs in the Prefect UI, not only the terminal: set before Prefect loads.
os.environ.setdefault("PREFECT_LOGGING_EXTRA_LOGGERS", "cavebank")
# ... and a library call outside any flow run (a notebook, a Dask worker) stays quiet.
os.environ.setdefault("PREFECT_LOGGING_TO_API_WHEN_MISSING_FLOW", "ignore")
