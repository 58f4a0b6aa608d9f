"""Held deviations as one byte per cell, shared by the events store and the bank: the
amplitude axis of the ``signal`` score (:mod:`cavebank.overlap`) quantised.

A cell's code is q = round(STEPS x ln(1 + |s| / SCALE_NT)), at least 1 where the cell is
activated and 0 where it is not, at most 255. The score reads x = q / STEPS back: within
1 / (2 STEPS) = 1.6 % of ln(1 + |s| / 40 nT) for deviations up to
SCALE_NT (e^(255 / STEPS) - 1) = 115 uT, far above any the sensors report (their range is
a few thousand nT around the Earth's field). 40 nT is the sensors' reporting deadband,
the smallest deviation a report can carry.
"""

from __future__ import annotations

import numpy as np

SCALE_NT = 40.0   # nT: the deadband, where the logarithmic axis bends
STEPS = 32        # codes per unit of ln(1 + |s| / SCALE_NT)


def encode(deviation_nT: np.ndarray, active: np.ndarray) -> np.ndarray:
    """The codes (uint8, the shape of ``deviation_nT``) of held deviations (nT) where
    ``active``, 0 elsewhere."""
    q = np.rint(STEPS * np.log1p(np.abs(np.asarray(deviation_nT, np.float64)) / SCALE_NT))
    return np.where(np.asarray(active, bool), np.clip(q, 1, 255), 0).astype(np.uint8)


def log_deviation(codes: np.ndarray) -> np.ndarray:
    """x = ln(1 + |s| / SCALE_NT) of coded cells (float64; 0 where the code is 0)."""
    return np.asarray(codes, np.float64) / STEPS
