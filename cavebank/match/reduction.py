"""Hypothesis reduction: H_red = H_sim ∩ H_real, through the bank's coordinates.

What inverse modeling found of an event (:class:`cavebank.forward.hypotheses.RealHypothesis`)
selects bank entries:

- class: a type selects that type; ``cat17:N`` every type of geometric category N;
  ``arc:X`` every type of ARC letter X; a tuple of classes their union (probabilistic
  reduction); None (unclassified) every type.
- direction: equal, or either when unknown.
- speed and angle: the bank's grid values within the tolerance of the estimate, or the
  nearest grid value when none is that close (an estimate beyond the grid); every value
  when unknown.
- offset: never estimated, always a wildcard.

Only the coordinates are read (a few MB for 100,000 hypotheses), never the activation
matrices; selections repeat for many events, so a :class:`BankIndex` keeps one mask per
coordinate value and answers an event with a few ANDs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from cavebank.errors import RefusedInput
from cavebank.forward.hypotheses import RealHypothesis


@dataclass(frozen=True)
class Tolerances:
    """How far from an estimate a bank value may lie and still be selected.

    Attributes
    ----------
    speed_mps : float
        m/s.
    angle_deg : float
        Degrees.
    """

    speed_mps: float = 1.0
    angle_deg: float = 2.0


class UnknownClass(RefusedInput, ValueError):
    """A class name that is neither a type nor ``cat17:N`` nor ``arc:X``."""


def _grid_near(values: np.ndarray, x: float, tol: float) -> np.ndarray:
    """Grid values within ``tol`` of ``x``, or the nearest ones when none is."""
    near = values[np.abs(values - x) <= tol + 1e-9]
    if near.size:
        return near
    gap = np.abs(values - x)
    return values[gap == gap.min()]


class BankIndex:
    """One boolean mask per coordinate value of a bank, for fast H_red selection.

    Parameters
    ----------
    coords : DataFrame
        :func:`cavebank.forward.bank.read_coordinates` of the bank.
    """

    def __init__(self, coords: pd.DataFrame) -> None:
        self.coords = coords
        self.n = len(coords)
        self._masks: dict[tuple[str, object], np.ndarray] = {}
        self.speeds = np.unique(coords["speed"].to_numpy())
        self.angles = np.unique(coords["angle"].to_numpy())
        self.labels = {"type": coords["type"].to_numpy(),
                       "cat17": coords["cat17"].astype(int).astype(str).to_numpy(),
                       "arc": coords["arc"].to_numpy()}

    def clear(self) -> None:
        """Forget the cached masks (before sending the index to other processes)."""
        self._masks.clear()

    def _mask(self, column: str, value: object) -> np.ndarray:
        key = (column, value)
        if key not in self._masks:
            if column in self.labels:
                self._masks[key] = self.labels[column] == value
            else:
                self._masks[key] = self.coords[column].to_numpy() == value
        return self._masks[key]

    def class_mask(self, object_class: str) -> np.ndarray:
        """Hypotheses of a class: a type, ``cat17:N`` or ``arc:X`` (none at all when the
        bank holds no such class: H_sim ∩ H_real is then empty)."""
        column, _, value = object_class.rpartition(":")
        column = column or "type"
        if column not in self.labels:
            raise UnknownClass(f"class {object_class!r}: prefix must be cat17: or arc:")
        return self._mask(column, value)

    def select(self, real: RealHypothesis, tol: Tolerances) -> np.ndarray:
        """H_red of one event: sorted hypothesis indices."""
        keep = np.ones(self.n, bool)
        classes = real.object_class
        if classes is not None:
            classes = (classes,) if isinstance(classes, str) else tuple(classes)
            union = np.zeros(self.n, bool)
            for c in classes:
                union |= self.class_mask(c)
            keep &= union
        if real.direction is not None:
            keep &= self._mask("direction", int(real.direction))
        for column, grid, x, t in (("speed", self.speeds, real.speed, tol.speed_mps),
                                   ("angle", self.angles, real.angle, tol.angle_deg)):
            if x is None:
                continue
            near = np.zeros(self.n, bool)
            for v in _grid_near(grid, x, t):
                near |= self._mask(column, v.item())
            keep &= near
        return np.flatnonzero(keep)
