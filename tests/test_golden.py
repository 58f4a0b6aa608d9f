"""Golden digests: each stage's output on a tiny fixed input against the digest recorded
for the stage's current algorithm version (``VERSION`` of its package).

A change of output without a version bump fails here, so that no store keeps a
fingerprint that no longer says what made it (:mod:`cavebank.versioning`); a refactor
that keeps the outputs passes. After a deliberate change, bump the stage's ``VERSION``
and record its digest::

    .venv/bin/python -m tests.test_golden --record

The fixed input: day 0 of the demo world (for the stages after the world, with the rule
geometry of the world's ``geometry.rules`` and every sensor at the nominal depth, so
that a change of the world's geometry is the world's alone), the demo space's bank (at
the forward calibration of ``tests/golden-geometry.yaml``, so that a recalibration of
``catalog/geometry.yaml`` is data, not a change of the forward stage), the
inverse settings of ``catalog/inverse.yaml`` and small classifiers fitted on that day's
events. Floats
are rounded before they are hashed (the order of floating-point sums is the code's own,
so equal code gives equal bits; the rounding keeps a digest from hanging on the last
bit of a library's BLAS).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import cavebank.classify
import cavebank.forward
import cavebank.identify
import cavebank.inverse
import cavebank.match
import cavebank.world
from cavebank.bits import pack
from cavebank.classify.dataset import EventInputs
from cavebank.classify.estimators import BoostClassifier, ForestClassifier, TransformerClassifier
from cavebank.forward.bank import plan_bank, simulate_chunk
from cavebank.forward.hypotheses import load_space
from cavebank.identify import combination, evidence
from cavebank.inverse.events import detect_events, event_rows, features, motion_of, tokens
from cavebank.match.ranking import rank_event
from cavebank.match.sdist import sdist_many
from cavebank.scene.field import load_layout
from cavebank.scene.objects import CATALOG, load_objects
from cavebank.settings import inverse_settings
from cavebank.world.generation import generate_day, load_world

RECORDED = Path(__file__).with_name("golden.json")
STAGES = {"world": cavebank.world, "forward": cavebank.forward, "inverse": cavebank.inverse,
          "match": cavebank.match, "classify": cavebank.classify,
          "identify": cavebank.identify}


def digest(*parts) -> str:
    """sha256 over arrays (dtype, shape and bytes; floats rounded to 6 significant
    decimals) and strings."""
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, str):
            h.update(p.encode())
            continue
        a = np.ascontiguousarray(p)
        if a.dtype.kind == "f":
            a = np.round(a.astype(np.float64), 6)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def outputs() -> dict[str, str]:
    """Each stage's digest on the fixed input."""
    objects = load_objects()
    world = load_world(CATALOG / "worlds" / "demo.yaml")
    layout = load_layout(world.layout)
    readings, log = generate_day(world, objects, layout, 0)
    out = {"world": digest(readings.time, readings.sensor.astype(np.int64), readings.xyz,
                           log.to_csv(index=False, float_format="%.6g"))}
    fixed = dataclasses.replace(world, geometry={**world.geometry, "model": "rules"},
                                sensors={**world.sensors, "burial_depth_sd_m": 0.0})
    readings, _ = generate_day(fixed, objects, layout, 0)

    fixed_geometry = Path(__file__).with_name("golden-geometry.yaml")
    calibrated = load_objects(geometry_yaml=fixed_geometry)
    plan = plan_bank(load_space(CATALOG / "spaces" / "demo.yaml", calibrated), calibrated,
                     geometry_yaml=fixed_geometry)
    chunks = [simulate_chunk(plan, c) for c in range(plan.n_chunks)]
    bits = np.concatenate([b for b, _ in chunks])
    n_rows = np.concatenate([n for _, n in chunks])
    out["forward"] = digest(bits, n_rows.astype(np.int64), plan.fingerprint_parts["space"])

    o = np.lexsort((readings.sensor, readings.time))
    t, s, xyz = readings.time[o], readings.sensor[o], readings.xyz[o]
    cfg = inverse_settings()
    found = detect_events(t, s, xyz, layout, cfg)
    mats = [event_rows(e, t, s, layout.n_sensors, cfg.detection.dt_s) for e in found.events]
    motion = np.array([(m.direction, m.speed, m.angle) for m in (
        motion_of(e, t, s, xyz, found.baseline, layout, cfg) for e in found.events)])
    feats = np.array([features(b, e, s, xyz, layout, found.deviation)
                      for b, e in zip(mats, found.events, strict=True)], np.float32)
    toks = [tokens(e, t, s, xyz, found.baseline, found.deviation, layout,
                   cfg.sequence.max_tokens) for e in found.events]
    assert len(mats) >= 6, "the fixed day has too few events to say anything"
    out["inverse"] = digest(*(pack(b, 16) for b in mats), motion, feats, *toks)

    sims = [np.unpackbits(b[:n], axis=1, count=layout.n_sensors, bitorder="little")
            .astype(bool) for b, n in zip(bits, n_rows, strict=True)]
    labels = {k: plan.hypotheses[k].astype(str).to_numpy() for k in ("type", "cat17", "arc")}
    ids = np.arange(len(sims), dtype=np.int64)
    ranked = []
    for b in mats:
        d = sdist_many(b, sims).astype(np.int64)
        r = rank_event(ids, d, labels, {"type": "A320", "cat17": "", "arc": "C"}, top_k=5)
        ranked += [d, r.top_hypotheses, np.array([r.group_rank[k] for k in sorted(labels)])]
    out["match"] = digest(*ranked)

    y = np.array(["A", "B", "C"])[np.arange(len(mats)) % 3]
    inputs = EventInputs(feats, toks)
    proba = [m.fit(inputs, y).predict_proba(inputs) for m in (
        ForestClassifier(n_estimators=20, seed=0),
        BoostClassifier(max_depth=3, n_estimators=10, seed=0),
        TransformerClassifier(d_model=16, n_layers=1, max_len=16, epochs=2, seed=0))]
    out["classify"] = digest(*proba)

    dist = np.stack([[d[labels["type"] == c].min() for c in ("A320", "B738", "DH8D")]
                     for d in ranked[0::3]]).astype(float)
    truth = np.arange(len(dist)) % 3
    ev = evidence.fit(dist, truth, 3)
    log_ev = ev.log_proba(dist)
    out["identify"] = digest(log_ev, combination.posterior(proba[0], log_ev, 0.5),
                             combination.combine(proba[0], log_ev, 0.5))
    return out


@pytest.fixture(scope="module")
def computed() -> dict[str, str]:
    return outputs()


@pytest.mark.parametrize("stage", STAGES)
def test_output_matches_the_digest_of_its_version(computed, stage):
    version = str(STAGES[stage].VERSION)
    recorded = json.loads(RECORDED.read_text()).get(stage, {})
    assert version in recorded, (
        f"no golden digest for {stage} version {version}: record it with "
        f"`python -m tests.test_golden --record`")
    assert computed[stage] == recorded[version], (
        f"the output of {stage} changed without a version bump: bump VERSION in "
        f"cavebank/{stage}/__init__.py and record the digest (python -m tests.test_golden "
        f"--record), or restore the output")


def record() -> None:
    """Write the digests of the current versions (older versions' digests are kept)."""
    doc = json.loads(RECORDED.read_text()) if RECORDED.exists() else {}
    for stage, d in outputs().items():
        doc.setdefault(stage, {})[str(STAGES[stage].VERSION)] = d
    RECORDED.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    print(pd.DataFrame(doc).to_string())


if __name__ == "__main__" and "--record" in sys.argv:
    record()
