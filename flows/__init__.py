"""Prefect flows: thin wiring of cavebank functions into tasks and subflows."""
