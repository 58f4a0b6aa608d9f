"""Errors for bad input: each names the file, the record and the field."""

from __future__ import annotations


class CatalogError(ValueError):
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
