"""Each type's shape chosen by the ranking: the candidate shapes one step from a type's
rules, kept where they put more training events' true types near the top of the
matching's own ranking.

The shapes that :mod:`.shape` fits to a type's cells do not rank better: the cells'
robust residual and the matching's ``signal`` score weigh the field differently, and a
shape that brings a type nearer to its own events brings it nearer to other types'
events too (docs/measurements.md). So here the criterion is the ranking itself. On a
seeded sample of the training split's labelled events (:func:`ranking_sample`), every
type of the space is simulated at each event's known motion with the calibrated forward
model, and scored against the event by the ``signal`` score (:mod:`cavebank.overlap`) on
the coded deviations (:mod:`cavebank.codes`) that the events store and the bank keep, on
the matching's bus lines: the distances the matching's signal re-rank computes, at the
true motion. An event's hit is its true type among the ``top`` nearest.

Then, one type at a time (the types with at least ``min_events`` events in the sample,
the most frequent first), each candidate (:func:`candidates`: the gear height and the
tyre factor one ``log_step`` either way on a 3 x 3 grid without its centre, and the
engines one ``engine_step_m`` fore or aft, the first steps of :mod:`.shape`'s search)
replaces the type's distances, and the one that most raises the sample's hits is kept,
provided the type's own events lose none (:func:`greedy_choice`). The sample's share is
then in-sample, so the choice is also made without each of ``folds`` groups of days and
scored on the group left out (:func:`cross_fitted`); the shapes are kept only where
those held-out events gain.

A candidate's distances do not depend on the other types' shapes, so every one is
simulated once, before the greedy pass, in ``workers`` processes.
"""

from __future__ import annotations

import multiprocessing
import tempfile
from concurrent.futures import ProcessPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from tqdm import tqdm

from cavebank import codes
from cavebank.calibrate.passes import known_motion, training_ids
from cavebank.calibrate.shape import section_of, shaped
from cavebank.forward.bank import sensor_model
from cavebank.forward.hypotheses import HypothesisSpace
from cavebank.forward.simulate import Motion, SensorModel, simulate_deviation
from cavebank.inverse import eventstore
from cavebank.inverse.evaluation import labelled_aircraft
from cavebank.overlap import score_many
from cavebank.scene.field import Layout, cleared, line_columns
from cavebank.scene.objects import ObjectType, load_objects
from cavebank.settings import TypeGeometrySearch

CHOICE_COLUMNS = ("type", "n_events", "gear_height_m", "tyre_factor", "engine_shift_m",
                  "hits_before", "hits_after", "own_before", "own_after", "chosen")
SAMPLE_COLUMNS = ("event_id", "day", "type", "motion_source", "fold", "rank_rules",
                  "rank_chosen", "rank_held_out")


def candidates(log_step: float, engine_step_m: float) -> list[tuple[float, float, float]]:
    """The shapes tried for a type, as points (u, v, w) of :mod:`.shape`: ln gear-height
    factor and ln tyre factor on a 3 x 3 grid of ``log_step`` without its centre (the
    rules), then the engines shifted ``engine_step_m`` (m) aft and fore."""
    grid = [(i * log_step, j * log_step, 0.0) for i in (-1, 0, 1) for j in (-1, 0, 1)
            if (i, j) != (0, 0)]
    return grid + [(0.0, 0.0, -engine_step_m), (0.0, 0.0, engine_step_m)]


def ranks(distances: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Each event's rank of its true type: 1 + the types strictly nearer than it.

    Parameters
    ----------
    distances : (n_events, n_types)
    truth : (n_events,) the true type's column
    """
    own = distances[np.arange(truth.size), truth]
    return 1 + (distances < own[:, None]).sum(axis=1)


def greedy_choice(base: np.ndarray, truth: np.ndarray, columns: dict[int, np.ndarray],
                  order: list[int], top: int) -> tuple[dict[int, int], pd.DataFrame]:
    """Choose one candidate or the rules for each type of ``order``, in that order.

    A type's candidate replaces its column in turn; the one with the most hits (true
    type ranked ``top`` or better) over every event is kept if that beats the current
    hits and the type's own events' hits do not fall (the first of equals wins).

    Parameters
    ----------
    base : (n_events, n_types) distances at the rules
    truth : (n_events,) each event's true type (a column of ``base``)
    columns : type column -> (n_candidates, n_events) its candidates' distances (inf
        where a candidate cannot be built)
    order : the type columns to try

    Returns
    -------
    chosen : type column -> candidate index, for the types that keep one
    trace : per type tried: ``column``, ``hits_before``, ``hits_after``, ``own_before``,
        ``own_after``, ``candidate`` (-1: the rules)
    """
    d = base.copy()
    chosen: dict[int, int] = {}
    rows = []
    for j in order:
        own = truth == j
        hit = ranks(d, truth) <= top
        best, best_own, pick = int(hit.sum()), int(hit[own].sum()), -1
        before = (best, best_own)
        for c, col in enumerate(columns[j]):
            trial = d.copy()
            trial[:, j] = col
            h = ranks(trial, truth) <= top
            if h.sum() > best and h[own].sum() >= before[1]:
                best, best_own, pick = int(h.sum()), int(h[own].sum()), c
        if pick >= 0:
            d[:, j] = columns[j][pick]
            chosen[j] = pick
        rows.append({"column": j, "hits_before": before[0], "hits_after": best,
                     "own_before": before[1], "own_after": best_own, "candidate": pick})
    return chosen, pd.DataFrame(rows, columns=["column", "hits_before", "hits_after",
                                               "own_before", "own_after", "candidate"])


def eligible(truth: np.ndarray, min_events: int) -> list[int]:
    """The type columns with at least ``min_events`` events, the most frequent first (ties
    by column)."""
    found, count = np.unique(truth, return_counts=True)
    keep = count >= min_events
    return [int(j) for _, j in sorted(zip(-count[keep], found[keep], strict=True))]


def substituted(base: np.ndarray, columns: dict[int, np.ndarray], chosen: dict[int, int]
                ) -> np.ndarray:
    """``base`` with each chosen type's column replaced by its candidate's."""
    d = base.copy()
    for j, c in chosen.items():
        d[:, j] = columns[j][c]
    return d


def cross_fitted(base: np.ndarray, truth: np.ndarray, columns: dict[int, np.ndarray],
                 fold: np.ndarray, min_events: int, top: int) -> np.ndarray:
    """Each event's rank of its true type under the choice made without its fold
    (:func:`greedy_choice` on the other folds' events, their own eligible types).

    Parameters
    ----------
    fold : (n_events,) each event's fold (its day's group)
    """
    out = np.zeros(truth.size, dtype=np.int64)
    for f in np.unique(fold):
        train, held = fold != f, fold == f
        chosen, _ = greedy_choice(base[train], truth[train],
                                  {j: c[:, train] for j, c in columns.items()},
                                  [j for j in eligible(truth[train], min_events)
                                   if j in columns], top)
        d = substituted(base[held], {j: c[:, held] for j, c in columns.items()}, chosen)
        out[held] = ranks(d, truth[held])
    return out


@dataclass(frozen=True)
class RankingSample:
    """The training events the ranking chooses on.

    Attributes
    ----------
    events : ``event_id``, ``day``, ``type`` (the logged type), ``motion_source`` (``log``
        or ``estimate``)
    motions : each event's known motion
    deviations : each event's log-deviations x (:func:`cavebank.codes.log_deviation`) of
        its coded held deviations, 0 outside the matching's lines
    """

    events: pd.DataFrame
    motions: list[Motion]
    deviations: list[np.ndarray]


def ranking_sample(events_url: str, archive_url: str, models_dir: str,
                   space: HypothesisSpace, layout: Layout, n: int, seed: int,
                   lines: list[str] | None) -> RankingSample:
    """A seeded sample of ``n`` labelled events of the training split (the split saved
    with the models) of the space's types, each with its logged motion (the event's own
    estimate, offset 0, where the log has none) and its coded deviations from the events
    store.

    Raises
    ------
    ValueError
        If the training split has no labelled aircraft events of the space's types.
    """
    ev, mv = labelled_aircraft(events_url, archive_url, n, seed, set(space.types),
                               ids=training_ids(models_dir))
    if ev.empty:
        raise ValueError(f"{events_url}: no labelled training events of the space's types "
                         "for the ranking to choose shapes on")
    columns = line_columns(layout, lines)
    x: dict[str, np.ndarray] = {}
    for day in sorted(set(ev["day"])):
        ids, devs = eventstore.read_day_deviations(events_url, day)
        x.update((i, cleared(codes.log_deviation(d), columns)) for i, d in
                 zip(ids, devs, strict=True))
    known = [known_motion(mv.iloc[k], ev.iloc[k], space.start_position) for k in range(len(ev))]
    motions, source = [m for m, _ in known], [s for _, s in known]
    table = pd.DataFrame({"event_id": ev["event_id"].astype(str).to_numpy(),
                          "day": ev["day"].to_numpy(), "type": mv["object"].astype(str).to_numpy(),
                          "motion_source": source})
    return RankingSample(table, motions, [x[str(i)] for i in table["event_id"]])


@dataclass(frozen=True)
class _Work:
    """What each simulation process reads (set before the processes fork)."""

    sample: RankingSample
    objects: dict[str, ObjectType]
    types: list[str]
    geometry: dict
    layout: Layout
    model: SensorModel
    columns: np.ndarray | None
    seed: int
    points: list[tuple[float, float, float]]


_WORK: _Work | None = None


def _distances(item: tuple[int, int]) -> tuple[int, int, np.ndarray]:
    """One type (column ``j``) in one shape (candidate ``c``, -1 the rules) against every
    sampled event: the signal score of its coded deviation at the event's motion."""
    j, c = item
    w = _WORK
    obj = w.objects[w.types[j]]
    if c >= 0:
        obj = shaped(obj, w.geometry, section_of(w.points[c],
                                                 w.geometry["magnetics"]["gear_height_m"]))
        if obj is None:
            return j, c, np.full(len(w.sample.motions), np.inf)
    out = np.empty(len(w.sample.motions))
    for k, (motion, x) in enumerate(zip(w.sample.motions, w.sample.deviations, strict=True)):
        dev = simulate_deviation(obj, w.layout, motion, w.model,
                                 np.random.default_rng([w.seed, j]))
        sim = cleared(codes.log_deviation(codes.encode(dev, dev > 0)), w.columns)
        out[k] = score_many("signal", x, [sim])[0]
    return j, c, out


@dataclass(frozen=True)
class RankingChoice:
    """The ranking's choice.

    Attributes
    ----------
    type_geometry : the kept shapes (the ``type_geometry`` section; empty where the
        held-out events did not gain)
    table : per type tried (:data:`CHOICE_COLUMNS`), on the whole sample
    sample : per event (:data:`SAMPLE_COLUMNS`): its ranks at the rules, under the choice
        on the whole sample, and under the choice made without its fold
    share : the sample's share of hits at the rules, chosen (in-sample) and held out
    accepted : whether the held-out events gained (the shapes are kept)
    """

    type_geometry: dict
    table: pd.DataFrame
    sample: pd.DataFrame
    share: dict[str, float]
    accepted: bool


def choose_shapes(sample: RankingSample, geometry: dict, space: HypothesisSpace,
                  layout: Layout, search: TypeGeometrySearch) -> RankingChoice:
    """Choose the types' shapes by the ranking on ``sample`` (:func:`greedy_choice`),
    with every type simulated by the calibrated ``geometry`` (a geometry document: the
    prior with the fitted magnetics) and the space's sensor model, and check the choice
    on held-out days (:func:`cross_fitted`)."""
    global _WORK
    r = search.ranking
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "geometry.yaml"
        path.write_text(yaml.safe_dump(geometry, sort_keys=False))
        objects, model = load_objects(geometry_yaml=path), sensor_model(space, path)
    types = list(space.types)
    truth = np.array([types.index(t) for t in sample.events["type"]])
    order = eligible(truth, r.min_events)
    points = candidates(search.log_step, search.engine_step_m)
    items = [(j, -1) for j in range(len(types))] + [(j, c) for j in order
                                                    for c in range(len(points))]
    _WORK = _Work(sample, objects, types, geometry, layout, model,
                  line_columns(layout, r.lines), space.seed, points)
    base = np.zeros((truth.size, len(types)))
    columns = {j: np.zeros((len(points), truth.size)) for j in order}
    parallel = search.workers > 1
    pool = ProcessPoolExecutor(search.workers, mp_context=multiprocessing.get_context("fork")) \
        if parallel else nullcontext()
    try:
        with pool as executor, tqdm(total=len(items), desc="ranking shapes",
                                    unit="shape") as bar:
            run = executor.map(_distances, items, chunksize=4) if parallel \
                else map(_distances, items)
            for j, c, d in run:
                if c < 0:
                    base[:, j] = d
                else:
                    columns[j][c] = d
                bar.update()
    finally:
        _WORK = None
    chosen, trace = greedy_choice(base, truth, columns, order, r.top)
    days = np.array(sorted(set(sample.events["day"])), dtype=object)
    group = dict(zip(np.random.default_rng(r.seed).permutation(days),
                     np.arange(days.size) % r.folds, strict=True))
    fold = np.array([group[d] for d in sample.events["day"]])
    rank_rules = ranks(base, truth)
    rank_chosen = ranks(substituted(base, columns, chosen), truth)
    rank_held = cross_fitted(base, truth, columns, fold, r.min_events, r.top)
    share = {"rules": float(np.mean(rank_rules <= r.top)),
             "chosen": float(np.mean(rank_chosen <= r.top)),
             "held_out": float(np.mean(rank_held <= r.top))}
    accepted = share["held_out"] > share["rules"]
    h = geometry["magnetics"]["gear_height_m"]
    count = np.bincount(truth, minlength=len(types))
    table = pd.DataFrame(
        [{"type": types[t.column], "n_events": int(count[t.column]),
          **section_of(points[t.candidate] if t.candidate >= 0 else (0.0, 0.0, 0.0), h),
          "hits_before": t.hits_before, "hits_after": t.hits_after,
          "own_before": t.own_before, "own_after": t.own_after,
          "chosen": bool(t.candidate >= 0)} for t in trace.itertuples(index=False)],
        columns=list(CHOICE_COLUMNS))
    events = sample.events.assign(fold=fold, rank_rules=rank_rules, rank_chosen=rank_chosen,
                                  rank_held_out=rank_held)[list(SAMPLE_COLUMNS)]
    section = {types[j]: section_of(points[c], h) for j, c in sorted(chosen.items())} \
        if accepted else {}
    return RankingChoice(section, table, events, share, accepted)
