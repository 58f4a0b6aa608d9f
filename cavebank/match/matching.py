"""Matching an events store against a bank: H_red, sdist over work units, ranking.

The work is cut into units (event batch, bank block): an event batch is the events of a
fixed window of ``days_per_batch`` calendar days (windows counted from 1970-01-01, so an
appended day reopens only the last window), a bank block ``bank_block_chunks``
consecutive chunks of the bank. A unit scores every event of its batch against the part
of the event's H_red that lies in its block; only units with such pairs exist. When all
units of a batch are written, the batch is ranked.

The results store (a folder; Parquet, one writer per file, each written to a temporary
name and renamed, so a killed task leaves nothing half-written)::

    matches/
      matches.json                  format, fingerprint, settings, bank, events
      scores/<batch>/block-NNNN.parquet
          event_id (string), hypothesis (int32, bank index), distance (int32: sdist, or
          with ``rerank`` the second score's distance in millionths for sdist's nearest
          ``candidates`` of the block and 10^6 + 1 + sdist for the others; see
          :func:`rerank`)
      ranked/<batch>.parquet        one row per event, see RANKED_COLUMNS

``<batch>`` is the window's first day and a digest of the event ids it holds and the
classes that restrict their H_red (``2024-01-01-1a2b3c4d``): a window whose events or
classification changed (an appended day, a retrained classifier) gets a new name and the
old files are removed. A rerun skips what is written, so a killed run resumes and ends with
the files an uninterrupted run writes.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from cavebank import codes, versioning
from cavebank.bits import unpack
from cavebank.classify.dataset import truth
from cavebank.errors import RefusedInput
from cavebank.forward import bank
from cavebank.forward.hypotheses import RealHypothesis
from cavebank.inverse import eventstore
from cavebank.match import VERSION
from cavebank.match.ranking import Ranker
from cavebank.match.reduction import BankIndex, Tolerances
from cavebank.match.sdist import SimulationSet, packed_mask, sdist_many
from cavebank.overlap import CellSet, score_many
from cavebank.readings import archive
from cavebank.scene.field import line_columns
from cavebank.settings import TASKS, MatchSettings, match_settings

FORMAT = "cavebank-matches/1"
REBUILD = "cavebank match run --events EVENTS --bank BANK --out FOLDER --overwrite"
NOT_CLASSIFIED = ("", "unclassified", "Unknown")
RERANK_UNIT = 10**6   # a re-ranked distance in millionths (int32 like sdist's cells)
RANKED_COLUMNS = {
    "event_id": "string", "day": "date", "scenario": "i..iv, the paper's four scenarios",
    "hred_class": "the class that restricted H_red ('' = every type)",
    "n_hred": "size of H_red",
    "d_min": "sdist of H̃ (-1: H_red empty, or the event has no cell on the counted sensors)",
    "n_htilde": "size of H̃", "htilde": "list of bank indices of H̃",
    "top_hypotheses": "list of the top-k bank indices", "top_distances": "their sdist",
    "n_groups": "dissimilarity groups", "predicted_<task>": "type, cat17, arc (tie rule: "
    "cavebank.match.ranking)", "true_<task>": "from the movement log ('' unknown)",
    "rank_<task>": "group rank of the true class (0 not in H_red or not matchable, -1 "
    "truth unknown)",
    "class_rank_<task>": "class rank of the true class (cavebank.match.ranking; 0 and -1 "
    "as rank_<task>)",
}


class MatchMismatch(RefusedInput, RuntimeError):
    """A results store made with other settings, bank, events or version."""


def masked(matrix: np.ndarray, columns: np.ndarray | None) -> np.ndarray:
    """An activation matrix with the sensors outside ``columns`` cleared (rows kept, so
    that the time alignment of the sliding match is that of the whole matrix)."""
    return matrix if columns is None else matrix & columns[None, :]


def masked_bits(bits: np.ndarray, columns: np.ndarray | None) -> np.ndarray:
    """Padded bank rows (hypothesis, rows, bytes; little-endian bit order) with the
    sensors outside ``columns`` cleared."""
    if columns is None:
        return bits
    return bits & packed_mask(columns, bits.shape[2])[None, None, :]


@dataclass(frozen=True, eq=False)
class MatchPlan:
    """A matching run: inputs, settings, the events and their H_real, the units."""

    events_url: str
    bank_url: str
    out: str
    settings: MatchSettings
    fingerprint: str
    n_sensors: int
    columns: np.ndarray | None      # sensors the distance counts (settings' lines)
    index: BankIndex
    events: pd.DataFrame            # event_id, day, batch, hred_class, motion, truth
    batches: list[str]
    blocks: list[tuple[int, int]]
    chunk_size: int                 # hypotheses per bank chunk
    units: list[tuple[str, int]]
    unit_pairs: dict[tuple[str, int], int] = field(default_factory=dict)
    pending_units: list[tuple[str, int]] = field(default_factory=list)
    pending_batches: list[str] = field(default_factory=list)

    @property
    def tolerances(self) -> Tolerances:
        r = self.settings.reduction
        return Tolerances(r.speed_tolerance_mps, r.angle_tolerance_deg)

    def real(self, row) -> RealHypothesis:
        """H_real of one row of ``events`` (``hred_class``: classes joined by ``|``)."""
        classes = tuple(row.hred_class.split("|")) if row.hred_class else None
        if classes is not None and len(classes) == 1:
            classes = classes[0]
        return RealHypothesis.from_estimates(classes, int(row.direction), float(row.speed),
                                             float(row.angle))

    def hred(self, events: pd.DataFrame) -> list[np.ndarray]:
        """H_red of each event (sorted bank indices); equal H_real computed once."""
        cache: dict[tuple, np.ndarray] = {}
        out = []
        for row in events.itertuples(index=False):
            real = self.real(row)
            key = (real.object_class, real.direction, real.speed, real.angle)
            if key not in cache:
                cache[key] = self.index.select(real, self.tolerances)
            out.append(cache[key])
        return out


def _digest(parts: list[str]) -> str:
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def fingerprint(settings: MatchSettings, bank_fingerprint: str, events_fingerprint: str
                ) -> str:
    """The matching stage's version, its settings and the bank's and the events store's
    fingerprints (the classes of the events enter each batch's name)."""
    dumped = settings.model_dump(mode="json")
    if dumped["rerank"] is not None and not dumped["rerank"]["speed_weight"]:
        # no speed prior: the settings as they were before it, whose stores keep their
        # fingerprint
        del dumped["rerank"]["speed_weight"]
    return _fingerprint(dumped, bank_fingerprint, events_fingerprint)


def _fingerprint(settings: dict, bank_fingerprint: str, events_fingerprint: str) -> str:
    return versioning.fingerprint("match", VERSION, settings,
                                  {"bank": bank_fingerprint, "events": events_fingerprint})


def bank_of(out: str, events_url: str, bank_url: str | None = None) -> str:
    """The bank a results store was matched against: ``bank_url`` when given (the bank at
    a new place, after a data folder moved), checked to be that bank; else the URL the
    store recorded when it was written.

    Raises
    ------
    MatchMismatch
        If the store's matches were not made from ``bank_url`` and ``events_url``.
    """
    meta = read_meta(out)
    if bank_url is None:
        return meta["bank"]
    fp = _fingerprint(meta["settings"], bank.read_header(bank_url).fingerprint,
                      eventstore.fingerprint_of(events_url))
    if fp != meta["fingerprint"]:
        raise MatchMismatch(f"{out} holds matches of another bank or events than {bank_url} "
                            f"and {events_url} (recorded: {meta['bank']}, {meta['events']})")
    return bank_url


def hred_classes(events_url: str, category: str, mass: float | None) -> np.ndarray:
    """The class(es) that restrict H_red of every event of a store, joined by ``|`` ('' =
    every type): :func:`reduction_classes` of its stored classification."""
    if category is None:
        return np.full(len(eventstore.read_events(events_url)), "", dtype=object)
    answer = eventstore.read_classification(events_url, (category,))[f"class_{category}"]
    names, proba = eventstore.read_probabilities(events_url, category) if mass is not None \
        else ([], np.zeros((0, 0)))
    return reduction_classes(answer.astype(str).to_numpy(), names, proba, category, mass)


def reduction_classes(answer: np.ndarray, names: list[str], proba: np.ndarray,
                      category: str | None, mass: float | None) -> np.ndarray:
    """The class(es) that restrict H_red of each event, joined by ``|`` ('' = every type).

    Without ``mass`` the classifier's answer (unclassified: every type). With it, the
    probabilistic reduction: the most probable classes until their probability reaches
    ``mass`` (at least one; ``Unknown`` dropped, only ``Unknown`` = every type); events
    without probabilities (NaN) keep the classifier's answer. ``category`` None: H_red
    from the motion only (every type for every event).

    Parameters
    ----------
    answer : phi(E)'s class of each event (``class_<category>`` of the events store)
    names, proba : its classes and (n_events, n_classes) probabilities, as stored
    """
    if category is None:
        return np.full(len(answer), "", dtype=object)
    prefix = "" if category == "type" else f"{category}:"
    c = np.asarray(answer).astype(str)
    out = np.where(np.isin(c, NOT_CLASSIFIED), "", np.char.add(prefix, c)).astype(object)
    if mass is None:
        return out
    names = np.array(names, dtype=object)
    for i in np.flatnonzero(np.isfinite(proba).all(axis=1)) if proba.size else []:
        order = np.argsort(-proba[i], kind="stable")
        n = int(np.searchsorted(np.cumsum(proba[i][order]), mass) + 1)
        top = [f"{prefix}{x}" for x in names[order[:n]] if x not in NOT_CLASSIFIED]
        out[i] = "|".join(top)
    return out


def plan_matching(events_url: str, bank_url: str, out: str, archive_url: str | None = None,
                  settings: MatchSettings | None = None, overwrite: bool = False) -> MatchPlan:
    """Check or create the results store, find H_red of every event and list the work.

    Parameters
    ----------
    events_url, bank_url : the events store and the bank
    out : folder of the results store
    archive_url : archive whose movement log gives the true classes (optional)
    settings : matching settings (default ``catalog/match.yaml``)
    overwrite : replace a results store made with other settings, inputs or version
    """
    settings = settings or match_settings()
    header = bank.read_header(bank_url)
    fp = fingerprint(settings, header.fingerprint, eventstore.fingerprint_of(events_url))
    root = Path(out)
    meta = root / "matches.json"
    if meta.exists():
        old = json.loads(meta.read_text())
        if not overwrite:
            versioning.check_scheme(old, out, REBUILD)
        if old.get("fingerprint") != fp:
            if not overwrite:
                raise MatchMismatch(f"{out} holds matches of other settings, bank, events or "
                                    f"code (fingerprint {old.get('fingerprint')}); pass "
                                    f"overwrite to replace them")
            shutil.rmtree(root)
    root.mkdir(parents=True, exist_ok=True)
    if not meta.exists() or json.loads(meta.read_text()).get("columns") != RANKED_COLUMNS:
        _atomic_write_text(meta, json.dumps({
            "format": FORMAT, "fingerprint": fp, "fingerprint_scheme": versioning.SCHEME,
            "settings": settings.model_dump(mode="json"), "bank": bank_url,
            "events": events_url, "archive": archive_url, "columns": RANKED_COLUMNS},
            indent=1))
    events = eventstore.read_events(events_url)
    r = settings.reduction
    events["hred_class"] = hred_classes(events_url, r.category, r.probability_mass)
    known = truth(events, archive.read_movements(archive_url)) if archive_url else \
        pd.DataFrame({t: "" for t in TASKS}, index=events.index)
    for t in TASKS:
        events[f"true_{t}"] = known[t].to_numpy()
    window = settings.days_per_batch
    epoch = dt.date(1970, 1, 1)
    start = [epoch + dt.timedelta(days=(d - epoch).days // window * window)
             for d in events["day"]]
    events["batch"] = ""
    start = np.array(start)
    for s in sorted(set(start)):
        mine = start == s
        digest = _digest(list(events.loc[mine, "event_id"] + "\t"
                              + events.loc[mine, "hred_class"]))[:8]
        events.loc[mine, "batch"] = f"{s.isoformat()}-{digest}"
    coords, chunk = header.coordinates, header.chunk_size
    block = chunk * settings.bank_block_chunks
    blocks = [(lo, min(lo + block, len(coords))) for lo in range(0, len(coords), block)]
    columns = line_columns(header.layout, settings.lines)
    plan = MatchPlan(events_url, bank_url, out, settings, fp, header.n_sensors,
                     columns, BankIndex(coords), events,
                     sorted(set(events["batch"])), blocks, chunk, [])
    pairs: dict[tuple[str, int], int] = {}
    for b in plan.batches:
        count = np.zeros(len(blocks), np.int64)
        for h in plan.hred(events[events["batch"] == b]):
            count += np.bincount(h // block, minlength=len(blocks))
        pairs.update({(b, int(k)): int(count[k]) for k in np.flatnonzero(count)})
    # block by block, so that a process scores a block's units one after another and
    # reads the block's chunks once (_chunk_simulations, _chunk_cells)
    units = sorted(pairs, key=lambda u: (u[1], u[0]))
    _remove_stale(root, set(plan.batches))
    pending_units = [u for u in units if not _unit_path(out, *u).exists()]
    pending_batches = [b for b in plan.batches if not _ranked_current(_ranked_path(out, b))]
    plan.index.clear()
    return MatchPlan(**{**plan.__dict__, "units": units, "unit_pairs": pairs,
                        "pending_units": pending_units,
                        "pending_batches": pending_batches})


def _unit_path(out: str, batch: str, block: int) -> Path:
    return Path(out) / "scores" / batch / f"block-{block:04d}.parquet"


def _ranked_path(out: str, batch: str) -> Path:
    return Path(out) / "ranked" / f"{batch}.parquet"


def _ranked_current(path: Path) -> bool:
    """Whether a batch's ranked file exists with today's columns: one written before a
    column was added is ranked again from its kept scores (the scores are the same)."""
    return path.exists() and pq.read_schema(path).names == _SCHEMA.names


def _remove_stale(root: Path, batches: set[str]) -> None:
    """Files of batches whose events changed (an appended day reopens its window)."""
    for p in (root / "scores").glob("*") if (root / "scores").exists() else []:
        if p.name not in batches:
            shutil.rmtree(p)
    for p in (root / "ranked").glob("*.parquet") if (root / "ranked").exists() else []:
        if p.stem not in batches:
            p.unlink()


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _atomic_write_table(path: Path, table: pa.Table) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table, tmp, compression="zstd")
    os.replace(tmp, path)


@lru_cache(maxsize=2)
def _batch_matrices(events_url: str, fingerprint: str, batch: str,
                    days: tuple[dt.date, ...]) -> dict[str, np.ndarray]:
    """B(E) of every event of the batch's days, read once per batch and process: the
    units of a batch (one per bank block) reuse it. The run's fingerprint (which holds the
    events store's) and ``batch`` (its events and their H_red classes) make the key, so
    other events are never served from the cache."""
    out: dict[str, np.ndarray] = {}
    for day in days:
        ids, mats = eventstore.read_day_activations(events_url, day)
        out.update(zip(ids, mats, strict=True))
    return out


@lru_cache(maxsize=2)
def _batch_deviations(events_url: str, fingerprint: str, batch: str,
                      days: tuple[dt.date, ...]) -> dict[str, np.ndarray]:
    """The coded held deviations of every event of the batch's days (as
    :func:`_batch_matrices`)."""
    out: dict[str, np.ndarray] = {}
    for day in days:
        ids, devs = eventstore.read_day_deviations(events_url, day)
        out.update(zip(ids, devs, strict=True))
    return out


@dataclass(frozen=True)
class ChunkSpan:
    """The bank chunks that hold some hypotheses, in order: their hypothesis ranges and the
    position of each one's first hypothesis in a set made of them one after another."""

    ranges: list[tuple[int, int]]
    first: np.ndarray

    @classmethod
    def of(cls, hypotheses: np.ndarray, chunk_size: int, n_hypotheses: int) -> ChunkSpan:
        """The chunks (``chunk_size`` hypotheses each, of a bank of ``n_hypotheses``)
        holding ``hypotheses``."""
        ranges = [(int(c) * chunk_size, min((int(c) + 1) * chunk_size, n_hypotheses))
                  for c in np.unique(np.asarray(hypotheses) // chunk_size)]
        return cls(ranges, np.cumsum([0] + [hi - lo for lo, hi in ranges])[:-1])

    def positions(self, hypotheses: np.ndarray) -> np.ndarray:
        """Positions of some hypotheses (all inside the span) in the span's set."""
        lows = np.array([lo for lo, _ in self.ranges], dtype=np.int64)
        k = np.searchsorted(lows, hypotheses, side="right") - 1
        return self.first[k] + np.asarray(hypotheses, dtype=np.int64) - lows[k]

    def take(self, positions: np.ndarray, cells: Callable[[int, int], CellSet]) -> CellSet:
        """The cells of the span's set at ``positions`` (sorted), from ``cells`` of the
        ranges of the chunks that hold them (the first chunk's, empty, if none does)."""
        parts = []
        for (lo, hi), f in zip(self.ranges, self.first, strict=True):
            mine = positions[(positions >= f) & (positions < f + hi - lo)] - f
            if mine.size:
                parts.append(cells(lo, hi).take(mine))
        return CellSet.concat(parts or [cells(*self.ranges[0]).take(positions[:0])])


# A bank chunk is read once per process and kept while the run's units of its block follow
# one another (plan_matching orders them block by block): the run then decompresses each
# chunk once instead of once per event batch. 64 chunks (4 blocks of the default 16) hold
# about 100-600 MB of simulations and cells. The run's fingerprint (which holds the bank's)
# makes the key, so another bank at the same URL is never served.
@lru_cache(maxsize=64)
def _chunk_simulations(bank_url: str, fingerprint: str, n_sensors: int,
                       columns: tuple[int, ...] | None, lo: int, hi: int) -> SimulationSet:
    """The simulations of the bank's hypotheses lo..hi-1 on the counted sensors."""
    bits, n_rows = bank.read_rows(bank_url, np.arange(lo, hi))
    mask = None if columns is None else np.isin(np.arange(n_sensors), columns)
    return SimulationSet.from_padded(bits, n_rows, n_sensors, mask)


@lru_cache(maxsize=64)
def _chunk_cells(bank_url: str, fingerprint: str, n_sensors: int,
                 columns: tuple[int, ...] | None, lo: int, hi: int, kind: str) -> CellSet:
    """The cells of the hypotheses lo..hi-1 on the counted sensors for the second score
    ``kind``: their log-deviations (``signal``), else their B(D_S)."""
    hypotheses = np.arange(lo, hi)
    bits, n_rows = (None, None) if kind == "signal" else bank.read_rows(bank_url, hypotheses)
    mask = None if columns is None else np.isin(np.arange(n_sensors), columns)
    return candidate_cells(bank_url, kind, hypotheses, bits, n_rows, n_sensors, mask)


def nearest(sdist: np.ndarray, candidates: int) -> np.ndarray:
    """Positions of the ``candidates`` smallest sdist (ties broken by position)."""
    return np.argsort(np.asarray(sdist), kind="stable")[:candidates]


def speed_prior(weight: float, speed: float, speeds: np.ndarray) -> np.ndarray:
    """The speed prior's term of each hypothesis's re-ranked distance: ``weight`` (score
    units per (m/s)^2) times (v_h - v)^2, the hypotheses' speeds ``speeds`` less the
    event's estimated ``speed`` (m/s); zeros where the speed is unknown (NaN: H_real
    then holds every speed).

    The negative log of a Gaussian prior on the true speed about its estimate, in the
    score's units: H_red holds every speed within the reduction's tolerance alike, and
    without it a wrong type at a wrong speed (a longer wheelbase passing faster) can fit
    the event's timing better than the true type at the nearest speed of the grid.
    """
    speeds = np.asarray(speeds, dtype=np.float64)
    if not weight or not np.isfinite(speed):
        return np.zeros(speeds.shape)
    return weight * (speeds - speed) ** 2


def rerank(kind: str, event: np.ndarray, cells: CellSet, index: np.ndarray,
           sdist: np.ndarray, candidates: int, prior: np.ndarray | None = None
           ) -> np.ndarray:
    """Distances of one event to hypotheses after re-ranking sdist's nearest.

    The ``candidates`` hypotheses nearest by sdist (:func:`nearest`) get the score
    ``kind``'s distance plus their ``prior`` term (:func:`speed_prior`; None: none) in
    millionths, at most RERANK_UNIT; every other keeps RERANK_UNIT + 1 + its sdist,
    behind all of them in sdist's order.

    Parameters
    ----------
    event : the event's matrix: log-deviations for ``signal``, B(E) for the binary scores
    cells : the simulations' cells, alike (at least the candidates')
    index : (n,) each hypothesis's position in ``cells`` (read only for the candidates)
    sdist : (n,) int, sdist of each hypothesis
    prior : (n,) the prior term of each hypothesis, in the score's units
    """
    sdist = np.asarray(sdist, dtype=np.int64)
    out = RERANK_UNIT + 1 + sdist
    near = nearest(sdist, candidates)
    if near.size:
        d = score_many(kind, event, cells, which=index[near])
        if prior is not None:
            d = d + np.asarray(prior, dtype=np.float64)[near]
        out[near] = np.minimum(np.rint(d * RERANK_UNIT), RERANK_UNIT).astype(np.int64)
    return out


def candidate_cells(bank_url: str, kind: str, hypotheses: np.ndarray,
                    bits: np.ndarray | None, n_rows: np.ndarray | None, n_sensors: int,
                    columns: np.ndarray | None) -> CellSet:
    """The cells of some bank hypotheses (sorted indices; ``bits``, ``n_rows``: their padded
    rows, read by the binary scores only) for the score ``kind``: their coded deviations as
    log-deviations (``signal``, read from the bank), else their B(D_S); only the sensors of
    the settings' lines (:func:`counted`)."""
    if kind == "signal":
        return bank.read_deviation_cells(bank_url, hypotheses, columns, codes.log_deviation)
    return CellSet.from_padded(unpack(bits, n_sensors), n_rows,
                               columns=None if columns is None else np.flatnonzero(columns))


def counted(matrix: np.ndarray, columns: np.ndarray | None) -> np.ndarray:
    """A matrix cut to the sensors the distance counts (all with ``columns`` None): the
    second scores are sums over cells, which the other sensors' zeros leave unchanged."""
    return matrix if columns is None else matrix[:, columns]


def matchable(matrix: np.ndarray, columns: np.ndarray | None) -> bool:
    """Whether an event's B(E) has an activated cell on the sensors the distance counts.
    One without is no nearer to one simulation than to another (the binary and signal
    scores tie at no overlap; sdist orders the simulations by their own ones), so it is
    ranked without groups (:meth:`cavebank.match.ranking.Ranker.rank`)."""
    return bool(np.any(counted(np.asarray(matrix), columns)))


def score_unit(plan: MatchPlan, batch: str, block: int) -> int:
    """sdist of every event of ``batch`` against its H_red within bank block ``block``
    (re-ranked by the settings' second score, if any); writes the unit's scores file and
    returns the number of pairs scored."""
    path = _unit_path(plan.out, batch, block)
    events = plan.events[plan.events["batch"] == batch]
    lo, hi = plan.blocks[block]
    hred = [h[(h >= lo) & (h < hi)] for h in plan.hred(events)]
    need = np.unique(np.concatenate(hred)) if hred else np.zeros(0, np.int64)
    names = events["event_id"].to_numpy().astype(str)
    ids, hyps, dists = [], [], []
    if need.size:
        span = ChunkSpan.of(need, plan.chunk_size, plan.blocks[-1][1])
        cols = None if plan.columns is None else tuple(int(j) for j in np.flatnonzero(plan.columns))
        chunk = (plan.bank_url, plan.fingerprint, plan.n_sensors, cols)
        sims = SimulationSet.concat([_chunk_simulations(*chunk, lo, hi) for lo, hi in span.ranges])
        days = tuple(sorted(set(events["day"])))
        matrices = _batch_matrices(plan.events_url, plan.fingerprint, batch, days)
        second = plan.settings.rerank
        coded = _batch_deviations(plan.events_url, plan.fingerprint, batch, days) \
            if second is not None and second.score == "signal" else None
        found = block_distances(
            [matrices[e] for e in names], None if coded is None else [coded[e] for e in names],
            [span.positions(h) for h in hred], sims, plan.settings, plan.columns,
            lambda union: span.take(union, lambda lo, hi: _chunk_cells(*chunk, lo, hi,
                                                                       second.score)),
            speed_priors(plan.settings, events["speed"].to_numpy(), hred,
                         plan.index.coords["speed"].to_numpy()))
        for i, (h, d) in enumerate(zip(hred, found, strict=True)):
            if h.size:
                ids.append(np.full(h.size, i, dtype=np.int32))
                hyps.append(h)
                dists.append(d)

    def cat(xs: list[np.ndarray], dtype) -> np.ndarray:
        return np.concatenate(xs).astype(dtype) if xs else np.zeros(0, dtype)

    # rows in event order, each event's id taken from the batch's names
    table = pa.table({"event_id": pa.array(names, pa.string()).take(cat(ids, np.int32)),
                      "hypothesis": pa.array(cat(hyps, np.int32)),
                      "distance": pa.array(cat(dists, np.int32))})
    _atomic_write_table(path, table)
    return table.num_rows


def speed_priors(settings: MatchSettings, speeds: np.ndarray, hred: list[np.ndarray],
                 hypothesis_speeds: np.ndarray) -> list[np.ndarray] | None:
    """Each event's :func:`speed_prior` over its ``hred`` (bank indices), ``speeds`` the
    events' estimated speeds and ``hypothesis_speeds`` the bank's; None where the
    settings hold no speed prior."""
    second = settings.rerank
    if second is None or not second.speed_weight:
        return None
    return [speed_prior(second.speed_weight, float(v), hypothesis_speeds[h])
            for v, h in zip(speeds, hred, strict=True)]


def block_distances(matrices: list[np.ndarray], coded: list[np.ndarray] | None,
                    at: list[np.ndarray], sims: SimulationSet, settings: MatchSettings,
                    columns: np.ndarray | None,
                    candidate_cells: Callable[[np.ndarray], CellSet],
                    priors: list[np.ndarray] | None = None) -> list[np.ndarray]:
    """The distances of some events to their H_red within one bank block: sdist, re-ranked
    by the settings' second score (:func:`rerank`) among each event's nearest of the block.

    Parameters
    ----------
    matrices : each event's B(E)
    coded : each event's coded held deviations (the ``signal`` score), else None
    at : each event's H_red within the block as positions in ``sims``
    sims : the block's simulations (at least those of every ``at``)
    candidate_cells : positions in ``sims`` -> their cells for the second score (called
        once, with the union of every event's candidates)
    priors : each event's speed prior term over its ``at`` (:func:`speed_priors`); None
        when the settings hold none

    Raises
    ------
    ValueError
        Settings with a speed prior and no ``priors``.
    """
    found = [sdist_many(masked(m, columns), sims, settings.kernel, settings.min_overlap_rows,
                        which=a) if a.size else np.zeros(0, np.int64)
             for m, a in zip(matrices, at, strict=True)]
    second = settings.rerank
    if second is None:
        return found
    if second.speed_weight and priors is None:
        raise ValueError("the settings' re-rank has a speed prior: block_distances needs "
                         "each event's priors (speed_priors)")
    # the candidates of every event first, so that the bank's cells are read and laid out
    # once per block
    picked = [a[nearest(d, second.candidates)] for a, d in zip(at, found, strict=True)]
    union = np.unique(np.concatenate(picked)) if picked else np.zeros(0, np.int64)
    cells = candidate_cells(union)
    where = np.full(len(sims), -1, dtype=np.int64)
    where[union] = np.arange(union.size)
    out = []
    for i, (a, d) in enumerate(zip(at, found, strict=True)):
        if a.size:
            event = codes.log_deviation(coded[i]) if second.score == "signal" \
                else matrices[i].astype(np.float64)
            d = rerank(second.score, counted(event, columns), cells, where[a], d,
                       second.candidates, None if priors is None else priors[i])
        out.append(d)
    return out


def grouped_scores(files: list[Path], event_ids: np.ndarray
                    ) -> list[tuple[np.ndarray, np.ndarray]]:
    """The scores of a batch's unit files grouped by event: (hypotheses, distances) of
    ``event_ids[i]`` at position i.

    Raises
    ------
    ValueError
        A scores file naming an event outside ``event_ids``.
    """
    keys = pa.array(event_ids.astype(str), pa.string())
    n = len(keys)
    parts = []
    for f in files:
        t = pq.read_table(f, read_dictionary=["event_id"])
        ids = t.column("event_id").combine_chunks()
        where = pc.index_in(ids.dictionary, value_set=keys)
        if where.null_count:
            raise ValueError(f"{f}: event_id names events outside its batch")
        pos = where.to_numpy()[ids.indices.to_numpy()]
        hyps, dist = t.column("hypothesis").to_numpy(), t.column("distance").to_numpy()
        if pos.size and (np.diff(pos) < 0).any():     # score_unit writes in event order
            order = np.argsort(pos, kind="stable")
            pos, hyps, dist = pos[order], hyps[order], dist[order]
        parts.append((hyps, dist, np.searchsorted(pos, np.arange(n + 1))))
    return [(np.concatenate([h[b[i]:b[i + 1]] for h, _, b in parts] or [np.zeros(0, int)]),
             np.concatenate([d[b[i]:b[i + 1]] for _, d, b in parts] or [np.zeros(0, int)]))
            for i in range(n)]


def rank_batch(plan: MatchPlan, batch: str) -> int:
    """Rank every event of a batch from its units' scores; writes the batch's ranked
    file and returns the number of events."""
    events = plan.events[plan.events["batch"] == batch]
    files = [_unit_path(plan.out, b, k) for b, k in plan.units if b == batch]
    missing = [str(f) for f in files if not f.exists()]
    if missing:
        raise FileNotFoundError(f"batch {batch}: units not scored: {', '.join(missing)}")
    scores = grouped_scores(files, events["event_id"].to_numpy())
    matrices = _batch_matrices(plan.events_url, plan.fingerprint, batch,
                               tuple(sorted(set(events["day"]))))
    ranker = Ranker(plan.index.labels)
    top_k = plan.settings.top_k
    rows = []
    for (hyps, dist), row in zip(scores, events.itertuples(index=False), strict=True):
        rows.append(ranked_record(ranker, plan.real(row), row.event_id, row.day,
                                  row.hred_class, hyps, dist,
                                  {t: getattr(row, f"true_{t}") for t in TASKS}, top_k,
                                  matchable(matrices[row.event_id], plan.columns)))
    _atomic_write_table(_ranked_path(plan.out, batch), pa.Table.from_pylist(rows, _SCHEMA))
    return len(rows)


def ranked_record(ranker: Ranker, real: RealHypothesis, event_id: str, day: dt.date,
                  hred_class: str, hypotheses: np.ndarray, distances: np.ndarray,
                  truth: dict[str, str], top_k: int, matchable: bool = True) -> dict:
    """One event's row of the ranked file (:data:`RANKED_COLUMNS`) from its distances to
    H_red (``truth``: its true class per task, '' unknown; ``matchable``: see
    :func:`matchable`)."""
    r = ranker.rank(hypotheses, distances, truth, top_k, matchable)
    return {
        "event_id": event_id, "day": day, "scenario": real.scenario,
        "hred_class": hred_class, "n_hred": r.n_hred, "d_min": r.d_min,
        "n_htilde": int(r.htilde.size), "htilde": r.htilde.tolist(),
        "top_hypotheses": r.top_hypotheses.tolist(),
        "top_distances": r.top_distances.tolist(), "n_groups": r.n_groups,
        **{f"predicted_{t}": r.predicted[t] for t in TASKS},
        **{f"true_{t}": truth[t] for t in TASKS},
        **{f"rank_{t}": r.group_rank[t] for t in TASKS},
        **{f"class_rank_{t}": r.class_rank[t] for t in TASKS}}


_SCHEMA = pa.schema(
    [("event_id", pa.string()), ("day", pa.date32()), ("scenario", pa.string()),
     ("hred_class", pa.string()), ("n_hred", pa.int64()), ("d_min", pa.int64()),
     ("n_htilde", pa.int64()), ("htilde", pa.list_(pa.int64())),
     ("top_hypotheses", pa.list_(pa.int64())), ("top_distances", pa.list_(pa.int64())),
     ("n_groups", pa.int64())]
    + [(f"predicted_{t}", pa.string()) for t in TASKS]
    + [(f"true_{t}", pa.string()) for t in TASKS]
    + [(f"rank_{t}", pa.int64()) for t in TASKS]
    + [(f"class_rank_{t}", pa.int64()) for t in TASKS])


def run_local(plan: MatchPlan) -> None:
    """Every pending unit and batch in this process, in order (the reference the
    distributed flow must equal)."""
    for b, k in plan.pending_units:
        score_unit(plan, b, k)
    for b in plan.pending_batches:
        rank_batch(plan, b)


def read_meta(out: str) -> dict:
    """``matches.json`` of a results store: format, fingerprint, settings, inputs."""
    return json.loads((Path(out) / "matches.json").read_text())


def read_matches(out: str) -> pd.DataFrame:
    """All ranked events of a results store, in event order."""
    files = sorted((Path(out) / "ranked").glob("*.parquet"))
    if not files:
        return _SCHEMA.empty_table().to_pandas()
    return pd.concat([pd.read_parquet(f) for f in files], ignore_index=True) \
        .sort_values("event_id", ignore_index=True)


def read_scores(out: str) -> pd.DataFrame:
    """Every (event, hypothesis, distance) of a results store, sorted."""
    files = sorted((Path(out) / "scores").glob("*/*.parquet"))
    if not files:
        return pd.DataFrame({"event_id": [], "hypothesis": [], "distance": []})
    return pd.concat([pd.read_parquet(f) for f in files], ignore_index=True) \
        .sort_values(["event_id", "hypothesis"], ignore_index=True)
