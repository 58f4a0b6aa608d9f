"""Identification of single events as they become final, with everything loaded once.

:class:`LiveIdentifier` holds what the nightly flow reopens for each run: phi(E)'s saved
models, the saved combination, and the bank (its coordinates, the H_red index and every
block's activation matrices as one :class:`cavebank.match.sdist.SimulationSet`, in
memory). An event then goes through the batch path's own functions in the batch path's
order (classify, H_red, sdist per bank block with its re-ranking, ranking, best distance
per class, the combination), the values cast as the stores cast them (float32
probabilities, speed and angle), so its identification row is the one the nightly flow
writes for it.
"""

from __future__ import annotations

import datetime as dt
import logging
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from cavebank import codes
from cavebank.classify import models
from cavebank.classify.dataset import EventInputs
from cavebank.classify.estimators import ForestClassifier, MixtureClassifier
from cavebank.classify.models import read_phi
from cavebank.classify.training import answers
from cavebank.forward import bank
from cavebank.forward.hypotheses import RealHypothesis
from cavebank.identify import evidence
from cavebank.identify.combination import Combination, class_codes
from cavebank.identify.identification import (
    BANK_TYPES,
    bank_types,
    combination_path,
    hypothesis_labels,
    identification_table,
)
from cavebank.inverse.run import EventDescriptions
from cavebank.match import matching
from cavebank.match.ranking import Ranker
from cavebank.match.reduction import BankIndex, Tolerances
from cavebank.match.sdist import SimulationSet
from cavebank.scene.field import line_columns
from cavebank.settings import TASKS, MatchSettings

log = logging.getLogger(__name__)


def event_class_distances(hypotheses: np.ndarray, distances: np.ndarray,
                          codes_: dict[str, np.ndarray], n_classes: dict[str, int],
                          votes: int = evidence.VOTES
                          ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """One event's best distance per class of every task (inf: no hypothesis of the class
    in H_red) and the classes' votes among its ``votes`` nearest hypotheses (by distance,
    ties by bank index), as :func:`cavebank.identify.combination.class_distances` finds
    them in the score files: (1, n_classes) per task."""
    out, counted = {}, {}
    d = np.asarray(distances, dtype=np.float64)
    h = np.asarray(hypotheses, dtype=np.int64)
    nearest = h[np.lexsort((h, d))[:votes]]
    for task, c in codes_.items():
        row = np.full(n_classes[task], np.inf)
        cl = c[h]
        ok = cl >= 0
        np.minimum.at(row, cl[ok], d[ok])
        out[task] = row[None, :]
        near = c[nearest]
        counted[task] = np.bincount(near[near >= 0], minlength=n_classes[task]
                                    ).astype(np.float64)[None, :]
    return out, counted


def one_event_at_a_time(model):
    """A saved classifier set to predict single events in this thread: a forest's trees
    summed in order instead of by a pool of threads, whose start and polling cost more
    than the trees of one event (the sum's order only moves the last bits of a
    probability)."""
    if isinstance(model, MixtureClassifier):
        for m in model.members.values():
            one_event_at_a_time(m)
    elif isinstance(model, ForestClassifier):
        model.model_.n_jobs = 1
    return model


class LiveIdentifier:
    """The saved phi(E), the saved combination and the bank in memory (see the module).

    Parameters
    ----------
    models_dir : the pipeline's models (phi(E) and ``combination/``)
    matches_dir : the results store whose combination is applied (its settings and
        fingerprint name the matching)
    bank_url : the bank the results store was matched against
    settings : the results store's matching settings
    """

    def __init__(self, models_dir: str | Path, matches_dir: str, bank_url: str,
                 settings: MatchSettings) -> None:
        self.settings = settings
        # phi(E)'s confidence threshold: the one its models were trained with
        self.threshold = models.confidence_threshold(models_dir)
        self.bank_url = bank_url
        self.combination = Combination.load(combination_path(models_dir, matches_dir))
        self.combination.require_votes(combination_path(models_dir, matches_dir))
        phi = read_phi(models_dir)
        wanted = {"models": phi["fingerprint"],
                  "matches": matching.read_meta(matches_dir)["fingerprint"]}
        if self.combination.fingerprints != wanted:
            raise ValueError(f"{combination_path(models_dir, matches_dir)}: fitted for other "
                             f"models or matches; run cavebank combination fit again")
        self.phi = {t: one_event_at_a_time(models.load(Path(models_dir) / t / models.PHI,
                                                       None)) for t in TASKS}
        self.classes = {t: self.phi[t].classes_.astype(str) for t in TASKS}
        for t in TASKS:
            if list(self.classes[t]) != self.combination.tasks[t].classes:
                raise ValueError(f"{models_dir}: phi(E)'s {t} classes differ from the "
                                 f"combination's; run cavebank combination fit again")
        header = bank.read_header(bank_url)
        self.coords = header.coordinates
        if self.combination.open.types != bank_types(self.coords):
            raise ValueError(f"{combination_path(models_dir, matches_dir)}: fitted on a bank "
                             f"of other types; run cavebank combination fit again")
        self.n_sensors = header.n_sensors
        self.layout = header.layout
        self.columns = line_columns(header.layout, settings.lines)
        self.index = BankIndex(self.coords)
        self.ranker = Ranker(self.index.labels)
        self.types = self.coords["type"].to_numpy().astype(str)
        labels = hypothesis_labels(self.coords)
        self.codes = {t: class_codes(labels[t], list(self.classes[t])) for t in TASKS}
        self.codes[BANK_TYPES] = class_codes(labels["type"], bank_types(self.coords))
        self.sizes = {t: len(self.classes[t]) for t in TASKS} | {
            BANK_TYPES: len(bank_types(self.coords))}
        r = settings.reduction
        self.tolerances = Tolerances(r.speed_tolerance_mps, r.angle_tolerance_deg)
        block = header.chunk_size * settings.bank_block_chunks
        n = len(self.coords)
        self.blocks = [(lo, min(lo + block, n)) for lo in range(0, n, block)]
        self.sims = []
        for lo, hi in tqdm(self.blocks, desc="bank into memory", unit="block"):
            bits, n_rows = bank.read_rows(bank_url, np.arange(lo, hi))
            self.sims.append(SimulationSet.from_padded(bits, n_rows, self.n_sensors,
                                                       self.columns))

    @property
    def n_hypotheses(self) -> int:
        return len(self.coords)

    def _candidate_cells(self, lo: int, kind: str):
        def cells(union: np.ndarray):
            hyps = lo + union
            bits, n_rows = bank.read_rows(self.bank_url, hyps)
            return matching.candidate_cells(self.bank_url, kind, hyps, bits, n_rows,
                                            self.n_sensors, self.columns)
        return cells

    def identify(self, day: dt.date, event_ids: list[str], d: EventDescriptions
                 ) -> pd.DataFrame:
        """The identification rows of some events of one day (``d``: their descriptions,
        in order)."""
        n = len(event_ids)
        speed = d.speed.astype(np.float32)
        angle = d.angle.astype(np.float32)
        direction = d.direction.astype(np.int8)
        extra = np.column_stack([np.nan_to_num(speed, nan=-1.0), direction]).astype(np.float32)
        inputs = EventInputs(np.hstack([d.features.astype(np.float32), extra]),
                             [x.astype(np.float32) for x in d.tokens])
        proba, answer, stored = {}, {}, {}
        for t in TASKS:
            with warnings.catch_warnings():
                # a forest run without a pool: sklearn's config has no pool to travel to
                warnings.filterwarnings("ignore", category=UserWarning,
                                        message=".*sklearn.utils.parallel.delayed")
                p = self.phi[t].predict_proba(inputs)
            cls, _, (names, p32) = answers(self.classes[t], p, self.threshold)
            answer[t], stored[t] = cls, p32
            proba[t] = p32.astype(np.float64)
        r = self.settings.reduction
        hred_class = matching.reduction_classes(
            answer[r.category] if r.category else np.full(n, "", object),
            list(self.classes[r.category]) if r.category else [],
            stored[r.category] if r.category else np.zeros((n, 0), np.float32),
            r.category, r.probability_mass)
        coded = [codes.encode(x, m) for x, m in zip(d.deviations, d.matrices, strict=True)]
        ranked, dists, votes = [], {k: [] for k in self.codes}, {k: [] for k in self.codes}
        for i in range(n):
            classes = tuple(hred_class[i].split("|")) if hred_class[i] else None
            if classes is not None and len(classes) == 1:
                classes = classes[0]
            real = RealHypothesis.from_estimates(classes, int(direction[i]), float(speed[i]),
                                                 float(angle[i]))
            h = self.index.select(real, self.tolerances)
            hyps, dist = [], []
            for (lo, hi), sims in zip(self.blocks, self.sims, strict=True):
                mine = h[(h >= lo) & (h < hi)]
                if not mine.size:
                    continue
                second = self.settings.rerank
                found = matching.block_distances(
                    [d.matrices[i]], [coded[i]], [mine - lo], sims, self.settings,
                    self.columns, self._candidate_cells(lo, second.score if second else ""),
                    matching.speed_priors(self.settings, speed[i:i + 1], [mine],
                                          self.index.coords["speed"].to_numpy()))
                hyps.append(mine)
                dist.append(found[0].astype(np.int32))
            hyps = np.concatenate(hyps) if hyps else np.zeros(0, np.int64)
            dist = np.concatenate(dist) if dist else np.zeros(0, np.int32)
            ranked.append(matching.ranked_record(
                self.ranker, real, event_ids[i], day, str(hred_class[i]), hyps, dist,
                {t: "" for t in TASKS}, self.settings.top_k,
                matching.matchable(d.matrices[i], self.columns)))
            best, near = event_class_distances(hyps, dist, self.codes, self.sizes)
            for k in self.codes:
                dists[k].append(best[k])
                votes[k].append(near[k])
        dists, votes = ({k: np.concatenate(v) if v else np.zeros((0, self.sizes[k]))
                         for k, v in x.items()} for x in (dists, votes))
        type_d = dists.pop(BANK_TYPES)
        votes.pop(BANK_TYPES)
        events = pd.DataFrame({"t_start": d.t_start, "t_end": d.t_end, "direction": direction,
                               "speed": speed, "angle": angle})
        return identification_table(pd.DataFrame(ranked), events, proba, dists, votes, type_d,
                                    self.combination, self.types)
