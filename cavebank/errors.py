"""Errors for bad input: each names the file, the record and the field."""

from __future__ import annotations


class RefusedInput(Exception):
    """Base of every error that refuses an input as it is (a settings file, a store, a
    folder in use, a command's arguments): the command line prints its message as one
    line and exits 2, without importing the stage that raised it."""


class CatalogError(RefusedInput, ValueError):
    """A catalog, layout or hypothesis-space file holds a bad record.

    Parameters
    ----------
    path : str
        The file that holds the record.
    record : str
        Which record: a row number and key, or a YAML path.
    field : str
        The field (column or key) that is wrong.
    reason : str
        What is wrong with it, in words.
    """

    def __init__(self, path: str, record: str, field: str, reason: str) -> None:
        self.path = str(path)
        self.record = record
        self.field = field
        self.reason = reason
        super().__init__(f"{self.path}: record {record}, field '{field}': {reason}")


class CorruptChunk(ValueError):
    """A chunk of a Zarr store does not decode: truncated, corrupted or its checksum
    wrong (:mod:`cavebank.integrity`).

    Parameters
    ----------
    store, array, chunk : str
        The store's URL, the array's path in it and the chunk's key.
    reason : str
        What the decoder said.
    """

    def __init__(self, store: str, array: str, chunk: str, reason: str) -> None:
        self.store, self.array, self.chunk = store, array, chunk
        super().__init__(f"{store}: array {array}, chunk {chunk} is corrupt ({reason}); "
                         "it was not read. Rebuild the store, or remove the chunk's day or "
                         "bank chunk and rerun the stage that writes it")
