"""Stores versioned by what they mean, not by the bytes of the code that made them.

Each stage declares an algorithm version (``VERSION`` in its package, an integer bumped
whenever the stage's output changes for the same input); a store's fingerprint is the
sha256 of the stage, that version, its configuration and the fingerprints of its input
stores. A refactor that keeps the outputs keeps every fingerprint; a change of output
without a version bump fails the golden tests (``tests/test_golden.py``), which compare a
digest of each stage's output on a tiny fixed input with the digest recorded for the
stage's current version.

Stores written before this scheme (their fingerprints hashed source files) carry no
``fingerprint_scheme`` and are refused with the command that rebuilds them.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from typing import Any

from cavebank.errors import RefusedInput

SCHEME = 2   # the attribute ``fingerprint_scheme`` of every store written by this scheme


class OutdatedStore(RefusedInput, RuntimeError):
    """A store written by an older cavebank, whose fingerprint cannot be compared."""


def fingerprint(stage: str, version: int, config: Any,
                inputs: Mapping[str, str | None] | None = None) -> str:
    """sha256 of a stage's algorithm version, its configuration (JSON-able) and its
    inputs' fingerprints."""
    doc = {"scheme": SCHEME, "stage": stage, "version": int(version), "config": config,
           "inputs": dict(inputs or {})}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def check_scheme(attrs: Mapping, url: str, rebuild: str) -> None:
    """Refuse a store of an older fingerprint scheme.

    Raises
    ------
    OutdatedStore
        Naming the store and the command that rebuilds it.
    """
    if attrs.get("fingerprint_scheme") != SCHEME:
        raise OutdatedStore(f"{url} was written by an older cavebank (its fingerprint hashed "
                            f"source files, scheme {attrs.get('fingerprint_scheme', 1)}, not "
                            f"{SCHEME}); rebuild it: {rebuild}")
