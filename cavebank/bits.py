"""Bit packing of activation matrices, shared by the bank and the events store: bits
in sensor order, little-endian within a byte (``numpy.packbits(bitorder='little')``)."""

from __future__ import annotations

import numpy as np


def pack(matrix: np.ndarray, n_bytes: int) -> np.ndarray:
    """Bit-pack a bool (n_rows, n_sensors) matrix into (n_rows, n_bytes) uint8."""
    packed = np.packbits(matrix, axis=1, bitorder="little")
    out = np.zeros((matrix.shape[0], n_bytes), dtype=np.uint8)
    out[:, :packed.shape[1]] = packed
    return out


def unpack(bits: np.ndarray, n_sensors: int) -> np.ndarray:
    """Inverse of :func:`pack`: (n_rows, n_bytes) uint8 to bool (n_rows, n_sensors)."""
    return np.unpackbits(bits, axis=-1, count=n_sensors, bitorder="little").astype(bool)
