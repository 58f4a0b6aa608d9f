"""Chunk integrity of the Zarr stores (bank, archive readings, events).

Every array is written compressed, then with a CRC32C checksum of the compressed bytes
(:data:`COMPRESSORS`). A chunk that does not decode (truncated, corrupted, its checksum
wrong) is reported by :func:`read` as :class:`cavebank.errors.CorruptChunk`, naming the
store, the array and the chunk's key, and is never returned as data. Stores written
before the checksum was added still read. Their truncated chunks are caught, but a
flipped bit may decode unnoticed; rebuild them to get the checksum.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import zarr
from zarr.codecs import Crc32cCodec, ZstdCodec

from cavebank.errors import CorruptChunk

#: compression, then the checksum of what was compressed
COMPRESSORS = (ZstdCodec(level=3), Crc32cCodec())


def read(array: zarr.Array, selection: Any = Ellipsis, store: str = "") -> np.ndarray:
    """``array[selection]``, or :class:`CorruptChunk` naming the first chunk of the
    selection that does not decode.

    Parameters
    ----------
    array : zarr.Array
    selection : a basic selection (ints, slices, Ellipsis)
    store : str
        The store's URL, for the message.
    """
    try:
        return array[selection]
    except (KeyboardInterrupt, MemoryError):
        raise
    except Exception as err:
        for coords in _chunks_of(array, selection):
            try:
                array.blocks[coords]
            except Exception as bad:  # noqa: BLE001 - any decode failure names the chunk
                key = array.metadata.encode_chunk_key(coords)
                raise CorruptChunk(store or str(array.store), array.path, key,
                                   f"{type(bad).__name__}: {bad}") from err
        raise


def _chunks_of(array: zarr.Array, selection: Any) -> itertools.product:
    """Chunk coordinates a basic selection touches (every chunk when it is not basic)."""
    sel = selection if isinstance(selection, tuple) else (selection,)
    if any(s is Ellipsis for s in sel):
        i = next(k for k, s in enumerate(sel) if s is Ellipsis)
        sel = sel[:i] + (slice(None),) * (array.ndim - len(sel) + 1) + sel[i + 1:]
    sel = sel + (slice(None),) * (array.ndim - len(sel))
    ranges = []
    for s, n, c in zip(sel, array.shape, array.chunks, strict=True):
        if isinstance(s, (int, np.integer)):
            k = (int(s) % n) // c
            ranges.append(range(k, k + 1))
        elif isinstance(s, slice) and (s.step in (None, 1)):
            lo, hi, _ = s.indices(n)
            ranges.append(range(lo // c, (max(hi, lo + 1) - 1) // c + 1))
        else:
            ranges.append(range(-(-n // c)))
    return itertools.product(*ranges)
