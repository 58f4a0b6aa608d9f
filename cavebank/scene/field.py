"""The sensor field: a 2-D layout of magnetometers on bus lines."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from cavebank.errors import CatalogError
from cavebank.settings import CATALOG

LAYOUTS = CATALOG / "layouts"
_COLUMNS = ("sensor_id", "x_m", "y_m", "line")


@dataclass(frozen=True, eq=False)
class Layout:
    """A sensor layout.

    Attributes
    ----------
    name : str
        The layout's name (its file stem).
    sensor_id : np.ndarray
        Sensor ids (str), in column order of every activation matrix.
    xy : np.ndarray
        (n_sensors, 2) positions in metres: x along the guiding line, y to its left.
    line : np.ndarray
        Bus line of each sensor (str).
    path : Path
        The file it was read from.
    """

    name: str
    sensor_id: np.ndarray
    xy: np.ndarray
    line: np.ndarray
    path: Path

    @property
    def n_sensors(self) -> int:
        """Number of sensors."""
        return len(self.sensor_id)

    def subset(self, sensors: np.ndarray) -> Layout:
        """The layout of only ``sensors`` (indices, or a bool mask over the columns), in
        their order: what a computation that needs some sensors' fields evaluates."""
        return Layout(self.name, self.sensor_id[sensors], self.xy[sensors], self.line[sensors],
                      self.path)


def load_layout(path: str | Path) -> Layout:
    """Read a layout CSV (``sensor_id,x_m,y_m,line``), validated.

    Parameters
    ----------
    path : str or Path
        A file, or a layout name under ``catalog/layouts`` (``paper``).

    Raises
    ------
    CatalogError
        On a missing column, a duplicate or empty sensor id, a coordinate that is not a
        finite number, two sensors at one position, or an empty layout.
    """
    p = Path(path)
    if not p.suffix:
        p = LAYOUTS / f"{p}.csv"
    ids: list[str] = []
    xy: list[tuple[float, float]] = []
    lines: list[str] = []
    seen: dict[str, int] = {}
    with open(p, newline="") as fh:
        reader = csv.DictReader(fh)
        for col in _COLUMNS:
            if col not in (reader.fieldnames or []):
                raise CatalogError(str(p), "header", col, "column missing")
        for lineno, row in enumerate(reader, start=2):
            sid = (row["sensor_id"] or "").strip()
            record = f"line {lineno} ({sid or '?'})"
            if not sid:
                raise CatalogError(str(p), record, "sensor_id", "missing value")
            if sid in seen:
                raise CatalogError(str(p), record, "sensor_id",
                                   f"duplicate sensor id, first on line {seen[sid]}")
            seen[sid] = lineno
            coords = []
            for col in ("x_m", "y_m"):
                try:
                    value = float(row[col])
                except (TypeError, ValueError):
                    raise CatalogError(str(p), record, col, f"not a number: {row[col]!r}") from None
                if not np.isfinite(value):
                    raise CatalogError(str(p), record, col, f"not finite: {row[col]!r}")
                coords.append(value)
            if not (row["line"] or "").strip():
                raise CatalogError(str(p), record, "line", "missing value")
            ids.append(sid)
            xy.append((coords[0], coords[1]))
            lines.append(row["line"].strip())
    if not ids:
        raise CatalogError(str(p), "-", "sensor_id", "layout has no sensors")
    pos = np.asarray(xy, dtype=float)
    if len(ids) > 1:
        d, j = cKDTree(pos).query(pos, k=2)
        clash = np.flatnonzero(d[:, 1] == 0)
        if clash.size:
            i = clash[0]
            raise CatalogError(str(p), f"line {i + 2} ({ids[i]})", "x_m",
                               f"same position as sensor {ids[j[i, 1]]}")
    return Layout(p.stem, np.asarray(ids), pos, np.asarray(lines), p.resolve())


def line_columns(layout: Layout, lines: list[str] | None) -> np.ndarray | None:
    """The sensors (a bool mask over the columns of B) on the bus lines the distance
    counts; None for every sensor.

    Raises
    ------
    ValueError
        If a line is not in the layout.
    """
    if lines is None:
        return None
    unknown = sorted(set(lines) - set(layout.line))
    if unknown:
        raise ValueError(f"layout {layout.name} has no bus line {unknown[0]!r} "
                         f"(it has {sorted(set(layout.line))})")
    return np.isin(layout.line, lines)


def cleared(deviation: np.ndarray, columns: np.ndarray | None) -> np.ndarray:
    """A matrix of held deviations (nT, or their log-deviations) with the sensors outside
    ``columns`` (:func:`line_columns`) set to 0."""
    return deviation if columns is None else np.where(columns[None, :], deviation, 0.0)
