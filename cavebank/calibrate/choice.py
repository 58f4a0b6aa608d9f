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
the most frequent first, then the ``thieves``: the aircraft types most often among the
``top`` nearest of the events whose own type is not, at the rules, which have few or no
events of their own and so would never be tried), each candidate (:func:`candidates`:
the gear height and the tyre factor one ``log_step`` either way on a 3 x 3 grid without
its centre, and the engines one ``engine_step_m`` fore or aft, the first steps of
:mod:`.shape`'s search; then the engines' height and lateral offset one
``engine_height_log_step`` and ``engine_lateral_log_step`` up and down, and every part's
moment one ``moment_log_step`` down and up over the type factor its passes gave) replaces
the type's distances, and the one that most raises the sample's score (:func:`points_of`:
its hits, or its graded hits) is kept, provided the type's own events lose none
(:func:`greedy_choice`). The sample's share is then in-sample, so the choice is also
made without each of ``folds`` groups of days and scored on the group left out
(:func:`cross_fitted`); the shapes are kept only where those held-out events gain.

A candidate's distances do not depend on the other types' shapes, so every one is
simulated once, before the greedy pass, in ``workers`` processes, one event at a time
(its simulations scored together): first every type by the rules, then the candidates of
the types tried (the thieves follow from the rules' distances).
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
from cavebank.calibrate.shape import RULES, SHAPE_KEYS, Point, section_of, shaped
from cavebank.forward.bank import sensor_model
from cavebank.forward.hypotheses import HypothesisSpace
from cavebank.forward.simulate import Motion, SensorModel, simulate_deviation
from cavebank.inverse import eventstore
from cavebank.inverse.evaluation import labelled_aircraft
from cavebank.overlap import score_many
from cavebank.scene.field import Layout, cleared, line_columns
from cavebank.scene.objects import ObjectType, load_objects
from cavebank.settings import TypeGeometrySearch
from cavebank.shares import per_class_share

CHOICE_COLUMNS = ("type", "n_events", *SHAPE_KEYS, "score_before", "score_after",
                  "own_before", "own_after", "chosen")
OBJECTIVES = ("hits", "graded")
SAMPLE_COLUMNS = ("event_id", "day", "type", "motion_source", "fold", "rank_rules",
                  "rank_chosen", "rank_held_out")


def candidates(log_step: float, engine_step_m: float, engine_height_log_step: float,
               engine_lateral_log_step: float, engine_fine_step_m: float = 0.0,
               moment_log_step: float = 0.0) -> list[Point]:
    """The shapes tried for a type, as :data:`.shape.Point`: ln gear-height factor and ln
    tyre factor on a 3 x 3 grid of ``log_step`` without its centre (the rules), the
    engines shifted ``engine_step_m`` (m) aft and fore, then their ln height factor
    ``engine_height_log_step`` down and up, their ln lateral factor
    ``engine_lateral_log_step`` in and out, their shift ``engine_fine_step_m`` (m) aft
    and fore, and the ln factor on every moment ``moment_log_step`` down and up (each
    pair left out where its step is 0)."""
    def pair(axis: int, step: float) -> list[Point]:
        out = []
        for k in (-1, 1):
            p = [0.0] * len(RULES)
            p[axis] = k * step
            out.append(tuple(p))
        return out if step > 0 else []

    grid = [(i * log_step, j * log_step, 0.0, 0.0, 0.0, 0.0) for i in (-1, 0, 1)
            for j in (-1, 0, 1) if (i, j) != (0, 0)]
    return (grid + pair(2, engine_step_m) + pair(3, engine_height_log_step)
            + pair(4, engine_lateral_log_step) + pair(2, engine_fine_step_m)
            + pair(5, moment_log_step))


def ranks(distances: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Each event's rank of its true type: 1 + the types strictly nearer than it.

    Parameters
    ----------
    distances : (n_events, n_types)
    truth : (n_events,) the true type's column
    """
    own = distances[np.arange(truth.size), truth]
    return 1 + (distances < own[:, None]).sum(axis=1)


def points_of(rank: np.ndarray, top: int, objective: str) -> np.ndarray:
    """What each event scores for the choice: ``hits``, 1 if its true type is ranked
    ``top`` or better; ``graded``, its hits at every depth 1 .. ``top`` summed,
    max(0, top + 1 - rank) (a rank-1 event scores ``top``)."""
    if objective == "hits":
        return (rank <= top).astype(np.int64)
    if objective == "graded":
        return np.maximum(0, top + 1 - rank)
    raise ValueError(f"unknown objective {objective!r}; expected one of {', '.join(OBJECTIVES)}")


def greedy_choice(base: np.ndarray, truth: np.ndarray, columns: dict[int, np.ndarray],
                  order: list[int], top: int, objective: str = "hits"
                  ) -> tuple[dict[int, int], pd.DataFrame]:
    """Choose one candidate or the rules for each type of ``order``, in that order.

    A type's candidate replaces its column in turn; the one with the highest score (the
    events' :func:`points_of`, summed) is kept if that beats the current score and the
    type's own events' score does not fall (the first of equals wins).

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
    trace : per type tried: ``column``, ``score_before``, ``score_after`` (every event's),
        ``own_before``, ``own_after`` (its own events'), ``candidate`` (-1: the rules)
    """
    d = base.copy()
    chosen: dict[int, int] = {}
    rows = []
    for j in order:
        own = truth == j
        hit = points_of(ranks(d, truth), top, objective)
        best, best_own, pick = int(hit.sum()), int(hit[own].sum()), -1
        before = (best, best_own)
        for c, col in enumerate(columns[j]):
            trial = d.copy()
            trial[:, j] = col
            h = points_of(ranks(trial, truth), top, objective)
            if h.sum() > best and h[own].sum() >= before[1]:
                best, best_own, pick = int(h.sum()), int(h[own].sum()), c
        if pick >= 0:
            d[:, j] = columns[j][pick]
            chosen[j] = pick
        rows.append({"column": j, "score_before": before[0], "score_after": best,
                     "own_before": before[1], "own_after": best_own, "candidate": pick})
    return chosen, pd.DataFrame(rows, columns=["column", "score_before", "score_after",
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


def thieves(base: np.ndarray, truth: np.ndarray, top: int, count: int,
            allowed: np.ndarray) -> list[int]:
    """The types most often among the ``top`` nearest of the events whose true type is
    not (their misses), the most often first (ties by column): at most ``count``, of the
    ``allowed`` columns only (bool per column of ``base``)."""
    missed = np.flatnonzero(ranks(base, truth) > top)
    tally = np.zeros(base.shape[1], dtype=np.int64)
    for e in missed:
        tally[np.argsort(base[e], kind="stable")[:top]] += 1
    found = np.flatnonzero((tally > 0) & allowed)
    return [int(j) for _, j in sorted(zip(-tally[found], found, strict=True))][:count]


def tried(base: np.ndarray, truth: np.ndarray, min_events: int, top: int, count: int,
          allowed: np.ndarray) -> list[int]:
    """The types the choice tries, in its order: :func:`eligible`, then the
    :func:`thieves` that are not."""
    order = eligible(truth, min_events)
    return order + [j for j in thieves(base, truth, top, count, allowed) if j not in order]


def cross_fitted(base: np.ndarray, truth: np.ndarray, columns: dict[int, np.ndarray],
                 fold: np.ndarray, min_events: int, top: int, objective: str = "hits",
                 n_thieves: int = 0, allowed: np.ndarray | None = None) -> np.ndarray:
    """Each event's rank of its true type under the choice made without its fold
    (:func:`greedy_choice` on the other folds' events, the types :func:`tried` on them).

    Parameters
    ----------
    fold : (n_events,) each event's fold (its day's group)
    n_thieves, allowed : as :func:`tried` takes them (``allowed`` None: every column)
    """
    allowed = np.ones(base.shape[1], bool) if allowed is None else allowed
    out = np.zeros(truth.size, dtype=np.int64)
    for f in np.unique(fold):
        train, held = fold != f, fold == f
        order = tried(base[train], truth[train], min_events, top, n_thieves, allowed)
        chosen, _ = greedy_choice(base[train], truth[train],
                                  {j: c[:, train] for j, c in columns.items()},
                                  [j for j in order if j in columns], top, objective)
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
    shapes: list[ObjectType | None]
    column: list[int]
    layout: Layout
    model: SensorModel
    columns: np.ndarray | None
    seed: int


_WORK: _Work | None = None
_BATCH = 64   # simulations scored at once: the score's set-up is paid once per batch


def _event_distances(k: int) -> tuple[int, np.ndarray]:
    """Sampled event ``k`` against every shape of :data:`_WORK` (inf where a shape
    cannot be built): the signal score of each one's coded deviation at the event's
    motion, scored in batches of :data:`_BATCH`."""
    w = _WORK
    motion, x = w.sample.motions[k], w.sample.deviations[k]
    out = np.full(len(w.shapes), np.inf)
    built = [i for i, obj in enumerate(w.shapes) if obj is not None]
    for lo in range(0, len(built), _BATCH):
        batch = built[lo:lo + _BATCH]
        sims = []
        for i in batch:
            dev = simulate_deviation(w.shapes[i], w.layout, motion, w.model,
                                     np.random.default_rng([w.seed, w.column[i]]))
            sims.append(cleared(codes.log_deviation(codes.encode(dev, dev > 0)), w.columns))
        out[batch] = score_many("signal", x, sims)
    return k, out


def _simulated(work: _Work, workers: int, desc: str) -> np.ndarray:
    """:func:`_event_distances` of every sampled event: (n_events, n_shapes), in
    ``workers`` processes forked with ``work``."""
    global _WORK
    n = len(work.sample.motions)
    out = np.zeros((n, len(work.shapes)))
    _WORK = work
    pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) \
        if workers > 1 else nullcontext()
    try:
        with pool as executor, tqdm(total=n, desc=desc, unit="event") as bar:
            run = executor.map(_event_distances, range(n)) if workers > 1 \
                else map(_event_distances, range(n))
            for k, row in run:
                out[k] = row
                bar.update()
    finally:
        _WORK = None
    return out


@dataclass(frozen=True)
class RankingChoice:
    """The ranking's choice.

    Attributes
    ----------
    type_geometry : the kept shapes (the ``type_geometry`` section; empty where the
        held-out events did not gain)
    table : per type tried (:data:`CHOICE_COLUMNS`), on the whole sample
    sample : per event (:data:`SAMPLE_COLUMNS`): its ranks at the rules, under the choice
        on the whole sample, and under the choice made without its fold (0 for an event
        that tells no type apart: every distance equal at the rules)
    share : the sample's share of hits at the rules, chosen (in-sample) and held out,
        and each averaged over the true types (``<key>_per_type``:
        :func:`cavebank.shares.per_class_share`)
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
    r = search.ranking
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "geometry.yaml"
        path.write_text(yaml.safe_dump(geometry, sort_keys=False))
        objects, model = load_objects(geometry_yaml=path), sensor_model(space, path)
    types = list(space.types)
    truth = np.array([types.index(t) for t in sample.events["type"]])
    points = candidates(search.log_step, search.engine_step_m, search.engine_height_log_step,
                        search.engine_lateral_log_step, search.engine_fine_step_m,
                        search.moment_log_step)
    columns_scored = line_columns(layout, r.lines)
    base = _simulated(_Work(sample, [objects[t] for t in types], list(range(len(types))),
                            layout, model, columns_scored, space.seed),
                      search.workers, "ranking the rules")
    days = np.array(sorted(set(sample.events["day"])), dtype=object)
    group = dict(zip(np.random.default_rng(r.seed).permutation(days),
                     np.arange(days.size) % r.folds, strict=True))
    fold = np.array([group[d] for d in sample.events["day"]])
    aircraft = np.array([objects[t].kind == "aircraft" for t in types])
    order = tried(base, truth, r.min_events, r.top, r.thieves, aircraft)
    # the folds' own thieves too, so that the held-out check tries what it would
    every = list(order)
    for f in range(r.folds):
        train = fold != f
        every += [j for j in tried(base[train], truth[train], r.min_events, r.top,
                                   r.thieves, aircraft) if j not in every]
    h = geometry["magnetics"]["gear_height_m"]
    items = [(j, c) for j in every for c in range(len(points))]
    d = _simulated(_Work(sample, [shaped(objects[types[j]], geometry, section_of(points[c], h))
                                  for j, c in items], [j for j, _ in items], layout, model,
                         columns_scored, space.seed), search.workers, "ranking shapes")
    columns = {j: d[:, n * len(points):(n + 1) * len(points)].T for n, j in enumerate(every)}
    chosen, trace = greedy_choice(base, truth, columns, order, r.top, r.objective)
    # an event whose distances to every type are equal at the rules (no counted cell on
    # the lines) tells no type apart: rank 0, a miss, as cavebank fidelity counts it
    told = np.ptp(base, axis=1) > 0
    rank_rules = np.where(told, ranks(base, truth), 0)
    rank_chosen = np.where(told, ranks(substituted(base, columns, chosen), truth), 0)
    rank_held = np.where(told, cross_fitted(base, truth, columns, fold, r.min_events, r.top,
                                            r.objective, r.thieves, aircraft), 0)
    hits = {k: (v >= 1) & (v <= r.top) for k, v in
            (("rules", rank_rules), ("chosen", rank_chosen), ("held_out", rank_held))}
    share = {k: float(np.mean(h)) for k, h in hits.items()}
    share.update({f"{k}_per_type": per_class_share(h, truth) for k, h in hits.items()})
    accepted = share["held_out"] > share["rules"]
    count = np.bincount(truth, minlength=len(types))
    table = pd.DataFrame(
        [{"type": types[t.column], "n_events": int(count[t.column]),
          **section_of(points[t.candidate] if t.candidate >= 0 else RULES, h),
          "score_before": t.score_before, "score_after": t.score_after,
          "own_before": t.own_before, "own_after": t.own_after,
          "chosen": bool(t.candidate >= 0)} for t in trace.itertuples(index=False)],
        columns=list(CHOICE_COLUMNS))
    events = sample.events.assign(fold=fold, rank_rules=rank_rules, rank_chosen=rank_chosen,
                                  rank_held_out=rank_held)[list(SAMPLE_COLUMNS)]
    section = {types[j]: section_of(points[c], h) for j, c in sorted(chosen.items())} \
        if accepted else {}
    return RankingChoice(section, table, events, share, accepted)
