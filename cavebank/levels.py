"""Thermometer-coded activation levels: an activation matrix beyond binary that every
sdist kernel reads unchanged.

An activated cell whose held deviation exceeds k of the thresholds ``levels_nT`` has
level k + 1 (a quiet cell level 0). Coded as 1 + len(levels_nT) bit-planes side by side
along the sensor axis (plane 0 the binary matrix, plane k the cells above threshold k),
level k is k ones over the planes, so that the Hamming distance of two coded matrices is
the L1 distance of their levels, and the time-invariant sdist of the coded matrices is
the smallest L1 distance of the levels over the time shifts.
"""

from __future__ import annotations

import numpy as np


def check_levels(levels_nT: tuple[float, ...]) -> tuple[float, ...]:
    """``levels_nT`` as floats, if positive and increasing.

    Raises
    ------
    ValueError
        Naming the thresholds otherwise.
    """
    out = tuple(float(t) for t in levels_nT)
    if any(b <= a for a, b in zip(out, out[1:], strict=False)) or (out and out[0] <= 0):
        raise ValueError(f"levels_nT {list(out)}: expected positive increasing thresholds")
    return out


def thermometer(active: np.ndarray, deviation_nT: np.ndarray,
                levels_nT: tuple[float, ...]) -> np.ndarray:
    """The thermometer code of an activation matrix.

    Parameters
    ----------
    active : bool (n_rows, n_sensors), the binary activation matrix
    deviation_nT : float (n_rows, n_sensors), each cell's held deviation |s|, nT
    levels_nT : increasing thresholds of the deviation, nT (empty: ``active`` itself)

    Returns
    -------
    bool (n_rows, n_sensors x (1 + len(levels_nT))): plane k in columns
    [k n_sensors, (k + 1) n_sensors)

    Raises
    ------
    ValueError
        If the thresholds are not positive and increasing, or the shapes differ.
    """
    if active.shape != deviation_nT.shape:
        raise ValueError(f"activation {active.shape} and deviation {deviation_nT.shape} "
                         "differ in shape")
    check_levels(levels_nT)
    if not levels_nT:
        return active
    return np.concatenate([active, *(active & (deviation_nT > t) for t in levels_nT)],
                          axis=1)
