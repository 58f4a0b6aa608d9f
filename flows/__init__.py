"""Prefect flows: thin wiring of cavebank functions into tasks and subflows."""

import os

# Prefect's telemetry and analytics would reach beyond this machine: off unless asked for.
os.environ.setdefault("DO_NOT_TRACK", "1")
os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
