"""Golden outputs: each stage's output on a tiny fixed input against what was recorded
for the stage's current algorithm version (``VERSION`` of its package).

A change of output without a version bump fails here, so that no store keeps a
fingerprint that no longer says what made it (:mod:`cavebank.versioning`); a refactor
that keeps the outputs passes. After a deliberate change, bump the stage's ``VERSION``
and record its output::

    .venv/bin/python -m tests.test_golden --record

Two kinds of record, by what the output is:

- **Exact** (world, forward, inverse, match): a sha256 digest. Their outputs are bits,
  integers and ranks, or world readings drawn from a seed by the code's own arithmetic
  (numpy's element-wise float64 kernels, correctly rounded on every x86-64 CPU this was
  run on); floats are rounded to 6 decimals before hashing.
- **Fitted** (classify, identify): the values themselves. Fitted models' probabilities
  depend on the order of floating-point sums inside libraries (XGBoost's histograms,
  torch's float32 GEMMs and their SIMD width, the thread count), which moves with the
  CPU and the library build while the models are the same. They are compared within
  :data:`TOLERANCE`, and their class decisions (each event's argmax; the combination's
  chosen class) exactly, wherever the recorded decision is not a near tie.

The fixed input: day 0 of the demo world (for the stages after the world, with the rule
geometry of the world's ``geometry.rules`` and every sensor at the nominal depth, so
that a change of the world's geometry is the world's alone), the demo space's bank (at
the forward calibration of ``tests/golden-geometry.yaml``, so that a recalibration of
``catalog/geometry.yaml`` is data, not a change of the forward stage), the
inverse settings of ``catalog/inverse.yaml`` and small classifiers fitted on that day's
events.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import cavebank.classify
import cavebank.forward
import cavebank.identify
import cavebank.inverse
import cavebank.match
import cavebank.world
from cavebank import codes
from cavebank.bits import pack
from cavebank.classify.dataset import EventInputs
from cavebank.classify.estimators import BoostClassifier, ForestClassifier, TransformerClassifier
from cavebank.forward.bank import plan_bank, simulate_chunk
from cavebank.forward.hypotheses import load_space
from cavebank.identify import combination, evidence, vocabulary
from cavebank.inverse.events import (
    detect_events,
    event_levels,
    event_rows,
    features,
    motion_of,
    tokens,
)
from cavebank.match.ranking import rank_event
from cavebank.match.sdist import sdist_many
from cavebank.scene.field import load_layout
from cavebank.scene.objects import CATALOG, load_objects
from cavebank.settings import inverse_settings
from cavebank.world.generation import generate_day, load_world

RECORDED = Path(__file__).with_name("golden.json")
#: Fitted outputs' tolerance, absolute on probabilities and log-probabilities (with a
#: relative 1e-5 for log-evidences of large magnitude). Measured (python -m
#: tests.test_golden --deviation, docs/measurements.md "Golden outputs"): with 1 thread
#: instead of 2, torch's and numpy's generic kernels instead of AVX2/FMA, the
#: Transformer's probabilities move by at most 7e-8 and nothing else moves; another
#: CPU's wider SIMD reorders the same float32 sums, so 1e-4 leaves three orders of
#: magnitude. A change of library version is no such noise (it refits other trees: the
#: lock pins the versions); nor is a change of model, which moves decisions.
TOLERANCE = 1e-4
FITTED = ("classify", "identify")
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
    bits = np.concatenate([b for b, _, _ in chunks])
    n_rows = np.concatenate([n for _, n, _ in chunks])
    coded = np.concatenate([c for _, _, c in chunks])
    out["forward"] = digest(bits, n_rows.astype(np.int64), coded,
                            plan.fingerprint_parts["space"])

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
    levels = [codes.encode(event_levels(e, t, s, found.deviation, layout.n_sensors,
                                        cfg.detection.dt_s), b)
              for b, e in zip(mats, found.events, strict=True)]
    out["inverse"] = digest(*(pack(b, 16) for b in mats), motion, feats, *toks, *levels)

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
    out["classify"] = {"forest": proba[0], "boost": proba[1], "transformer": proba[2]}

    dist = np.stack([[d[labels["type"] == c].min() for c in ("A320", "B738", "DH8D")]
                     for d in ranked[0::3]]).astype(float)
    # each event's votes: the three types among its top-5 hypotheses
    votes = np.stack([[np.sum(labels["type"][top] == c) for c in ("A320", "B738", "DH8D")]
                      for top in ranked[1::3]]).astype(float)
    truth = np.arange(len(dist)) % 3
    ev = evidence.fit(dist, truth, 3, votes=votes)
    log_ev = ev.log_proba(dist, votes)
    q = combination.posterior(proba[0], log_ev, 0.5)
    # the open vocabulary (its evidence reads no votes): DH8D a bank type the classifier
    # (A320, B738, Unknown) lacks
    names = ["A320", "B738", "Unknown", "DH8D"]
    opened = vocabulary.OpenVocabulary(["A320", "B738", "DH8D"], names[:2],
                                       evidence.fit(dist, truth, 3), 0.3).answer(
        q, names[:3], dist)
    # the weight of best validation log-likelihood, on the same events' classes
    mu, _ = combination.choose_weight(proba[0], log_ev, y, ["A", "B", "C"])
    out["identify"] = {"log_evidence": log_ev, "posterior": q, "weight": np.array([mu]),
                       "combined": combination.combine(proba[0], log_ev, 0.5),
                       "open_p": opened.proba[:, 0],
                       "open": np.array([names.index(a) for a in opened.names[:, 0]])}
    return out


def decisions(stage: str, values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A fitted stage's class decisions: each classifier's argmax per event, and the
    combination's chosen class."""
    if stage == "classify":
        return {k: np.argmax(v, axis=1) for k, v in values.items()}
    return {k: np.asarray(values[k]) for k in ("combined", "open")}


def clear(values: np.ndarray) -> np.ndarray:
    """Events whose recorded top two probabilities differ by more than twice the
    tolerance (elsewhere the decision is a tie within what the tolerance allows)."""
    top2 = np.sort(values, axis=1)[:, -2:]
    return top2[:, 1] - top2[:, 0] > 2 * TOLERANCE


def compare_fitted(stage: str, computed: dict[str, np.ndarray], recorded: dict) -> None:
    """Assert a fitted stage's values within :data:`TOLERANCE` and its decisions exact."""
    rec = {k: np.array(v, dtype=float) for k, v in recorded.items()}
    assert sorted(rec) == sorted(computed), f"{stage}: other outputs than recorded"
    for k, v in computed.items():
        assert v.shape == rec[k].shape, f"{stage} {k}: shape {v.shape}, recorded {rec[k].shape}"
        assert np.allclose(v, rec[k], rtol=1e-5, atol=TOLERANCE, equal_nan=True), (
            f"{stage} {k} moved by up to {np.nanmax(np.abs(v - rec[k])):.3g} (tolerance "
            f"{TOLERANCE}): bump VERSION in cavebank/{stage}/__init__.py and record "
            f"(python -m tests.test_golden --record), or restore the output")
    got, want = decisions(stage, computed), decisions(stage, rec)
    for k in got:
        rows = clear(rec[k]) if stage == "classify" else np.ones(len(got[k]), bool)
        assert rows.mean() >= 0.5, f"{stage} {k}: most recorded decisions are near ties"
        assert np.array_equal(got[k][rows], want[k][rows].astype(got[k].dtype)), (
            f"{stage} {k}: a class decision changed")


@pytest.fixture(scope="module")
def computed() -> dict:
    return outputs()


@pytest.mark.parametrize("stage", STAGES)
def test_output_matches_the_record_of_its_version(computed, stage):
    version = str(STAGES[stage].VERSION)
    recorded = json.loads(RECORDED.read_text()).get(stage, {})
    assert version in recorded, (
        f"no golden output for {stage} version {version}: record it with "
        f"`python -m tests.test_golden --record`")
    if stage in FITTED:
        compare_fitted(stage, computed[stage], recorded[version])
        return
    assert computed[stage] == recorded[version], (
        f"the output of {stage} changed without a version bump: bump VERSION in "
        f"cavebank/{stage}/__init__.py and record the digest (python -m tests.test_golden "
        f"--record), or restore the output")


def test_the_fitted_comparison_refuses_another_model_and_passes_noise(computed):
    """The tolerance is no blanket: probabilities of another model (each event's
    classes rotated) are refused, a shift of half the tolerance passes."""
    record = json.loads(RECORDED.read_text())["classify"][str(STAGES["classify"].VERSION)]
    other = {k: np.roll(v, 1, axis=1) for k, v in computed["classify"].items()}
    with pytest.raises(AssertionError, match="moved by"):
        compare_fitted("classify", other, record)
    compare_fitted("classify", {k: v + TOLERANCE / 2 for k, v in computed["classify"].items()},
                   record)


def record() -> None:
    """Write the records of the current versions (older versions' records are kept)."""
    doc = json.loads(RECORDED.read_text()) if RECORDED.exists() else {}
    for stage, out in outputs().items():
        if stage in FITTED:
            out = {k: np.asarray(v, dtype=float).tolist() for k, v in out.items()}
        doc.setdefault(stage, {})[str(STAGES[stage].VERSION)] = out
    text = json.dumps(doc, indent=1, sort_keys=True)
    # an event's row of values on one line
    text = re.sub(r"\[\s+([-+0-9.eE,\s]+?)\s+\]",
                  lambda m: "[" + ", ".join(v.strip() for v in m.group(1).split(",")) + "]",
                  text)
    RECORDED.write_text(text + "\n")
    for stage, versions in doc.items():
        print(stage, {v: r if isinstance(r, str) else sorted(r) for v, r in versions.items()})


def deviation() -> None:
    """Print how far this process's outputs are from the records of the current versions:
    the largest difference of each fitted output, whether each exact digest is equal.
    Run under other thread counts or CPU kernels (docs/measurements.md, "Golden
    outputs") to measure the spread :data:`TOLERANCE` must cover."""
    doc = json.loads(RECORDED.read_text())
    for stage, out in outputs().items():
        rec = doc[stage][str(STAGES[stage].VERSION)]
        if stage in FITTED:
            for k, v in out.items():
                d = np.abs(np.asarray(v, dtype=float) - np.array(rec[k], dtype=float))
                print(f"{stage} {k}: max |difference| {np.nanmax(d):.3g}")
        else:
            print(f"{stage}: digest {'equal' if out == rec else 'DIFFERENT'}")


if __name__ == "__main__" and "--record" in sys.argv:
    record()
elif __name__ == "__main__" and "--deviation" in sys.argv:
    deviation()
