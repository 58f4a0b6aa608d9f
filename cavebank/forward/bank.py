"""The hypothesis bank: a Zarr v3 store of simulated activation matrices.

Layout of the store (one group, Zarr v3, readable by ``xarray.open_zarr``):

- ``bits`` (hypothesis, row, byte) uint8: B(D_S) bit-packed along sensors
  (``numpy.packbits(..., bitorder="little")``, sensors in layout order, each row padded
  to a multiple of 64 bits so that it reads as uint64 words); rows past ``n_rows`` are 0.
  Chunked (chunk_size, max_rows, n_bytes): one chunk per task, never shared.
- coordinates on ``hypothesis``: ``type``, ``arc``, ``cat17``, ``direction``, ``speed``
  (m/s), ``angle`` (degrees), ``offset`` (m), ``n_rows``.
- ``deviation`` (hypothesis, row, sensor) uint8, only in a bank whose sensor model has a
  reporting model (nT): the held deviation of each activated cell of B(D_S), coded
  (:mod:`cavebank.codes`; 0 where not activated), the simulated side of the ``signal``
  score; chunked like ``bits``.
- ``sensor`` (sensor) ids with ``sensor_x``, ``sensor_y`` (m) and ``sensor_line``.
- ``chunk_done`` (bank_chunk) uint8: 1 once a chunk's bits, deviations and n_rows are written
  (written last, so a killed build knows which chunks to redo).
- Every variable but ``bits`` is a coordinate (the group's ``coordinates`` attribute, as
  xarray reads it); those written once at creation are one chunk each, ``n_rows`` and
  ``chunk_done`` are chunked like the tasks that write them.
- A complete store carries consolidated metadata (:func:`consolidate`), so that a plain
  ``xarray.open_zarr`` opens it without a warning.
- attributes: ``fingerprint`` (the forward stage's version, catalog, space and sensor model;
  :mod:`cavebank.versioning`) and its parts,
  the space, the sensor model, the packing.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr
import yaml
import zarr

import cavebank
from cavebank import codes, integrity, stores, versioning
from cavebank.bits import pack, unpack
from cavebank.errors import CatalogError, RefusedInput
from cavebank.forward import VERSION
from cavebank.forward.emulation import ReportingModel
from cavebank.forward.hypotheses import HypothesisSpace, object_key
from cavebank.forward.simulate import Motion, SensorModel, _pairs, simulate, simulate_with_deviation
from cavebank.overlap import CellSet
from cavebank.scene.field import Layout, load_layout
from cavebank.scene.objects import CATALOG, ObjectType
from cavebank.settings import inverse_settings

FORMAT = "cavebank-bank/1"
REBUILD = "cavebank bank build --space SPACE --out URL --overwrite"
COORDS = ("type", "arc", "cat17", "direction", "speed", "angle", "offset", "n_rows")
#: The coordinate of a bank whose space tows (the towing vehicle, '' where not towed).
TOWED = "towed_by"


class BankMismatch(RefusedInput, RuntimeError):
    """An existing store was made from another catalog, space or forward version."""


class BankIncomplete(RefusedInput, RuntimeError):
    """A store whose build has not finished."""


@dataclass(frozen=True, eq=False)
class BankPlan:
    """Everything a build needs, fixed before the first simulation.

    Attributes
    ----------
    space : HypothesisSpace
    layout : Layout
    objects : dict of ObjectType
        The objects the space simulates, by
        :func:`cavebank.forward.hypotheses.object_key` (its types, and its towed types
        with their towing vehicle).
    model : SensorModel
    hypotheses : pandas.DataFrame
        The grid (see :meth:`HypothesisSpace.grid`).
    max_rows : int
        Upper bound of n_rows over the grid (padding of ``bits``).
    fingerprint : str
        :func:`cavebank.versioning.fingerprint` of ``fingerprint_parts``.
    fingerprint_parts : dict
        sha256 of the catalog files, of the space and the sensor model, and the version
        (and the calibration's fingerprint, if any).
    calibration : dict or None
        The calibration the forward model was fitted by (its ``fingerprint`` and
        ``site``: the archive and layout whose recordings fitted it); None: the prior.
    """

    space: HypothesisSpace
    layout: Layout
    objects: dict[str, ObjectType]
    model: SensorModel
    hypotheses: pd.DataFrame
    max_rows: int
    fingerprint: str
    fingerprint_parts: dict[str, str]
    calibration: dict | None = None

    @property
    def n_bytes(self) -> int:
        """Bytes per packed row (a multiple of 8)."""
        return 8 * math.ceil(self.layout.n_sensors / 64)

    @property
    def n_chunks(self) -> int:
        """Number of hypothesis chunks."""
        return math.ceil(len(self.hypotheses) / self.space.chunk_size)

    def chunk_slice(self, c: int) -> slice:
        """Hypothesis indices of chunk ``c``."""
        cs = self.space.chunk_size
        return slice(c * cs, min((c + 1) * cs, len(self.hypotheses)))


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sensor_model(space: HypothesisSpace, geometry_yaml: Path = CATALOG / "geometry.yaml",
                 inverse_yaml: Path = CATALOG / "inverse.yaml") -> SensorModel:
    """The sensor model of a space with the burial depth and gear height of the catalog;
    a space with a ``reporting`` section emulates the detection of
    ``catalog/inverse.yaml`` (its smoothed z-score) on the simulated readings, and a
    geometry whose ``magnetics`` name an ``earth_field`` (``inclination_deg``,
    ``declination_deg``) uses the vector field model (:mod:`cavebank.forward.simulate`)."""
    g = yaml.safe_load(Path(geometry_yaml).read_text())
    emulation = None
    if space.reporting is not None:
        z = inverse_settings(inverse_yaml).detection
        emulation = ReportingModel(**dict(space.reporting), lag=z.lag, threshold=z.threshold,
                                   influence=z.influence)
    field = g["magnetics"].get("earth_field")
    return SensorModel(detection_range=space.detection_range, noise_level=space.noise_level,
                       burial_depth=g["sensor"]["burial_depth_m"],
                       gear_height=g["magnetics"]["gear_height_m"], dt=space.dt,
                       reporting=emulation,
                       earth_field=None if field is None else
                       (float(field["inclination_deg"]), float(field["declination_deg"])))


def catalog_files(layout: Layout, geometry_yaml: Path = CATALOG / "geometry.yaml"
                  ) -> list[Path]:
    """The catalog files a bank depends on: objects, geometry and the layout."""
    return [CATALOG / "aircraft.csv", CATALOG / "vehicles.csv", Path(geometry_yaml),
            layout.path]


def plan_bank(space: HypothesisSpace, objects: dict[str, ObjectType],
              files: list[Path] | None = None, space_file: str = "space",
              geometry_yaml: Path = CATALOG / "geometry.yaml",
              calibration: dict | None = None) -> BankPlan:
    """Fix the grid, the padding and the fingerprint of a bank.

    Parameters
    ----------
    space : HypothesisSpace
    objects : dict
        The full object catalog.
    files : list of Path, optional
        Files whose content the bank depends on; :func:`catalog_files` by default.
    space_file : str
        Name of the space file, for errors.
    geometry_yaml : Path
        The forward model's geometry and magnetics (the sensor model's part of it; the
        objects carry the rest): a calibration's ``geometry.yaml`` for a calibrated bank.
    calibration : dict, optional
        That calibration's ``fingerprint`` and ``site`` (recorded in the bank).

    Raises
    ------
    cavebank.errors.CatalogError
        If the start position puts some type in range at t = 0.
    """
    layout = load_layout(space.layout)
    model = sensor_model(space, geometry_yaml)
    used = space.simulated_objects(objects)
    extent = 0.0
    for t, obj in used.items():
        for d in space.directions:
            for a in space.angles:
                for off in space.offsets:
                    m = Motion(d, 1.0, a, off, space.start_position)
                    s_idx, _, rel, _, reach, *_ = _pairs(obj, layout, m, model)
                    if s_idx.size == 0:
                        continue
                    lead = (rel - reach).min()
                    if lead <= 0:
                        raise CatalogError(
                            space_file, "start_position_m", "start_position_m",
                            f"{space.start_position} m puts {t} (direction {d}, angle {a}, "
                            f"offset {off}) in range at t = 0; it needs more than "
                            f"{space.start_position - lead:.1f} m")
                    extent = max(extent, float((rel + reach).max() - lead))
    catalog = catalog_files(layout, Path(geometry_yaml)) if files is None else files
    max_rows = math.floor(extent / (min(space.speeds + space.towed_speeds) * space.dt)) + 2
    files = sorted(map(Path, catalog), key=lambda f: f.name)
    parts = {"catalog": _sha(b"".join(f.name.encode() + f.read_bytes() for f in files)),
             "space": _sha(space.canonical().encode()),
             "sensor_model": _sha(json.dumps(asdict(model), sort_keys=True).encode()),
             "version": f"forward {VERSION}"}
    if calibration is not None:
        parts["calibration"] = str(calibration["fingerprint"])
    fp = versioning.fingerprint("forward", VERSION, parts)
    return BankPlan(space, layout, used, model, space.grid(objects), max_rows, fp, parts,
                    calibration)


def simulate_chunk(plan: BankPlan, c: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Simulate the hypotheses of chunk ``c``.

    Returns
    -------
    bits : np.ndarray
        (n, max_rows, n_bytes) uint8, packed and zero-padded.
    n_rows : np.ndarray
        (n,) int32.
    deviation : np.ndarray or None
        (n, max_rows, n_sensors) uint8, the coded held deviations (:mod:`cavebank.codes`),
        zero-padded; None without a reporting model.
    """
    sl = plan.chunk_slice(c)
    h = plan.hypotheses.iloc[sl]
    bits = np.zeros((len(h), plan.max_rows, plan.n_bytes), dtype=np.uint8)
    n_rows = np.zeros(len(h), dtype=np.int32)
    coded = plan.model.reporting is not None
    deviation = np.zeros((len(h), plan.max_rows, plan.layout.n_sensors), np.uint8) \
        if coded else None
    for j, (i, row) in enumerate(zip(range(sl.start, sl.stop), h.itertuples(index=False),
                                     strict=True)):
        motion = Motion(int(row.direction), float(row.speed), float(row.angle),
                        float(row.offset), plan.space.start_position)
        rng = np.random.default_rng([plan.space.seed, i])
        obj = plan.objects[object_key(row.type, row.towed_by)]
        if coded:
            b, dev = simulate_with_deviation(obj, plan.layout, motion, plan.model, rng)
            deviation[j, :dev.shape[0]] = codes.encode(dev, dev > 0)
        else:
            b = simulate(obj, plan.layout, motion, plan.model, rng)
        n_rows[j] = b.shape[0]
        bits[j, :b.shape[0]] = pack(b, plan.n_bytes)
    return bits, n_rows, deviation


def create_store(url: str, plan: BankPlan, overwrite: bool = False,
                 storage_options: dict | None = None) -> None:
    """Create the store's arrays, coordinates and attributes (no simulations).

    An existing store with the same fingerprint is left as it is (a resumed build);
    one with another fingerprint raises :class:`BankMismatch`, or is replaced when
    ``overwrite``.
    """
    try:
        existing = stores.open_group(url, "r", storage_options)
    except (FileNotFoundError, zarr.errors.GroupNotFoundError):
        existing = None
    if existing is not None:
        fp = existing.attrs.get("fingerprint")
        if not overwrite:
            versioning.check_scheme(existing.attrs, url, REBUILD)
        if fp == plan.fingerprint and "chunk_done" in existing:
            return
        if not overwrite:
            raise BankMismatch(f"{url} holds a bank with fingerprint {fp}, not {plan.fingerprint} "
                           f"(other catalog, space or version); pass overwrite to rebuild it")
    h = plan.hypotheses
    n, cs = len(h), plan.space.chunk_size
    root = stores.open_group(url, "w", storage_options)
    root.attrs.update({
        "format": FORMAT, "fingerprint": plan.fingerprint,
        "fingerprint_scheme": versioning.SCHEME,
        "fingerprint_parts": plan.fingerprint_parts, "space": json.loads(plan.space.canonical()),
        "sensor_model": asdict(plan.model), "layout": plan.layout.name,
        "packing": "numpy.packbits(bitorder='little') along sensors in layout order; "
                   "rows padded to 64-bit words; rows past n_rows are zero",
        "dt_s": plan.space.dt, "cavebank_version": cavebank.__version__,
        "calibration": plan.calibration,
        "coordinates": " ".join((*_coords(plan.space), "sensor_x", "sensor_y",
                                 "sensor_line", "chunk_done")),
    })

    def coord(name: str, values: np.ndarray, dim: str, attrs: dict) -> None:
        """A coordinate written once, here: one chunk."""
        a = root.create_array(name, shape=values.shape, chunks=(max(len(values), 1),),
                              dtype=values.dtype,
                              dimension_names=[dim], attributes=attrs,
                              compressors=integrity.COMPRESSORS)
        a[:] = values

    strings = np.dtypes.StringDType()
    coord("hypothesis", np.arange(n, dtype=np.int64), "hypothesis", {})
    coord("type", h["type"].to_numpy(dtype=strings), "hypothesis",
          {"long_name": "object type (ICAO designator or vehicle class)"})
    coord("arc", h["arc"].to_numpy(dtype=strings), "hypothesis",
          {"long_name": "ICAO Aerodrome Reference Code letter"})
    coord("cat17", h["cat17"].to_numpy(), "hypothesis", {"long_name": "geometric category"})
    coord("direction", h["direction"].to_numpy(), "hypothesis",
          {"long_name": "+1 towards +x, -1 towards -x"})
    coord("speed", h["speed"].to_numpy(), "hypothesis", {"units": "m/s"})
    coord("angle", h["angle"].to_numpy(), "hypothesis", {"units": "degrees"})
    coord("offset", h["offset"].to_numpy(), "hypothesis", {"units": "m"})
    if plan.space.towed_by is not None:
        coord(TOWED, h[TOWED].to_numpy(dtype=strings), "hypothesis",
              {"long_name": "the vehicle towing the aircraft ('' where not towed)",
               "tow_bar_m": plan.space.tow_bar_m})
    root.create_array("n_rows", shape=(n,), chunks=(cs,), dtype=np.int32, fill_value=0,
                      dimension_names=["hypothesis"], attributes={"long_name": "rows of B"},
                      compressors=integrity.COMPRESSORS)
    lay = plan.layout
    coord("sensor", lay.sensor_id.astype(strings), "sensor", {})
    coord("sensor_x", lay.xy[:, 0], "sensor", {"units": "m"})
    coord("sensor_y", lay.xy[:, 1], "sensor", {"units": "m"})
    coord("sensor_line", lay.line.astype(strings), "sensor", {})
    root.create_array("bits", shape=(n, plan.max_rows, plan.n_bytes),
                      chunks=(cs, plan.max_rows, plan.n_bytes), dtype=np.uint8, fill_value=0,
                      dimension_names=["hypothesis", "row", "byte"],
                      compressors=integrity.COMPRESSORS,
                      attributes={"coordinates": " ".join(_coords(plan.space)),
                                  "long_name": "bit-packed activation matrix B(D_S)"})
    if plan.model.reporting is not None:
        root.create_array("deviation", shape=(n, plan.max_rows, lay.n_sensors),
                          chunks=(cs, plan.max_rows, lay.n_sensors), dtype=np.uint8,
                          fill_value=0, dimension_names=["hypothesis", "row", "sensor"],
                          compressors=integrity.COMPRESSORS,
                          attributes={"coordinates": " ".join(_coords(plan.space)),
                                      "long_name": "coded held deviation of B(D_S)'s cells "
                                                   "(cavebank.codes)"})
    root.create_array("chunk_done", shape=(plan.n_chunks,), chunks=(1,), dtype=np.uint8,
                      fill_value=0, dimension_names=["bank_chunk"],
                      compressors=integrity.COMPRESSORS,
                      attributes={"long_name": "1 when the chunk is written"})


def _coords(space: HypothesisSpace) -> tuple[str, ...]:
    """The hypothesis coordinates of a bank of ``space``."""
    return COORDS if space.towed_by is None else (*COORDS, TOWED)


def pending_chunks(url: str, storage_options: dict | None = None) -> list[int]:
    """Chunks of a store that are not yet written."""
    done = integrity.read(stores.open_group(url, "r", storage_options)["chunk_done"], store=url)
    return [int(c) for c in np.flatnonzero(done == 0)]


def write_chunk(url: str, plan: BankPlan, c: int, bits: np.ndarray, n_rows: np.ndarray,
                deviation: np.ndarray | None, storage_options: dict | None = None) -> None:
    """Write one chunk's bits, deviations and n_rows, then mark it done (the only writer
    of chunk c)."""
    root = stores.open_group(url, "r+", storage_options)
    sl = plan.chunk_slice(c)
    # A chunk is written whole and is never all fill value, so zarr's test of it (to
    # skip writing an empty chunk) only costs: 0.10-0.20 s a deviation chunk of 512
    # hypotheses x 708 rows x 121 sensors, against 0.02 s for the whole write without it.
    whole = {"write_empty_chunks": True}
    root["bits"].with_config(whole)[sl] = bits
    if deviation is not None:
        root["deviation"].with_config(whole)[sl] = deviation
    root["n_rows"][sl] = n_rows
    root["chunk_done"][c] = 1


def consolidate(url: str, storage_options: dict | None = None) -> None:
    """Write the consolidated metadata of a complete store (its arrays' shapes, chunks
    and attributes in the root's ``zarr.json``), so that readers open it in one read and
    a plain ``xarray.open_zarr`` without a warning.

    Raises
    ------
    BankIncomplete
        If some chunk is not written (a partial store is never consolidated: its
        metadata would say nothing false, but a reader should see it is partial).
    """
    missing = len(pending_chunks(url, storage_options))
    if missing:
        raise BankIncomplete(f"{url}: {missing} chunks not built; not consolidated")
    stores.consolidate(url, storage_options)


def build_chunk(c: int, url: str, plan: BankPlan, storage_options: dict | None = None) -> int:
    """Simulate and write chunk ``c``; returns the number of hypotheses written."""
    bits, n_rows, deviation = simulate_chunk(plan, c)
    write_chunk(url, plan, c, bits, n_rows, deviation, storage_options)
    return len(n_rows)


def open_bank(url: str, allow_partial: bool = False,
              storage_options: dict | None = None) -> xr.Dataset:
    """Open a bank as a lazy, Dask-backed xarray Dataset.

    The coordinates are small and loaded into memory, so selecting hypotheses by them
    computes nothing; ``bits`` stays a Dask array chunked like the store.

    Raises
    ------
    BankIncomplete
        If some chunk is not written, unless ``allow_partial``.
    """
    root = stores.open_group(url, "r", storage_options)
    if root.attrs.get("format") != FORMAT:
        raise ValueError(f"{url} is not a cavebank bank (format {root.attrs.get('format')!r})")
    versioning.check_scheme(root.attrs, url, REBUILD)
    done = integrity.read(root["chunk_done"], store=url)
    missing = int((done == 0).sum())
    if missing and not allow_partial:
        raise BankIncomplete(f"{url}: {missing} of {done.size} chunks not built; "
                             f"resume the build or pass allow_partial")
    ds = xr.open_zarr(url, consolidated=False, chunks={}, storage_options=storage_options)
    loaded = {}
    towing = (TOWED,) if TOWED in root else ()
    for c in (*COORDS, *towing, "hypothesis", "sensor", "sensor_x", "sensor_y",
              "sensor_line"):
        v = integrity.read(root[c], store=url)     # small: with zarr, no Dask computation
        if v.dtype.kind in "OT":      # zarr's variable-length strings as fixed-width numpy
            v = np.array(v.tolist(), dtype=str)
        loaded[c] = (ds[c].dims, v, ds[c].attrs)
    return ds.assign_coords(loaded)


def activation(ds: xr.Dataset, i: int) -> np.ndarray:
    """The bool activation matrix (n_rows, n_sensors) of hypothesis ``i``."""
    n = int(ds["n_rows"].values[i])
    bits = np.asarray(ds["bits"][i, :n].values)
    return unpack(bits, ds.sizes["sensor"])


def _coordinates(root: zarr.Group) -> pd.DataFrame:
    cols = {}
    for c in COORDS:
        v = root[c][:]
        cols[c] = np.array(v.tolist(), dtype=str) if v.dtype.kind in "OT" else v
    cols[TOWED] = np.array(root[TOWED][:].tolist(), dtype=str) if TOWED in root \
        else np.full(len(cols["type"]), "", dtype=str)
    return pd.DataFrame(cols)


def read_coordinates(url: str, storage_options: dict | None = None) -> pd.DataFrame:
    """The bank's hypothesis coordinates (``type``, ``arc``, ``cat17``, ``direction``,
    ``speed`` m/s, ``angle`` degrees, ``offset`` m, ``n_rows``, ``towed_by``: '' where
    not towed, and everywhere in a bank whose space tows nothing), one row per
    hypothesis in store order; reads no activation matrix."""
    return _coordinates(stores.open_group(url, "r", storage_options))


@dataclass(frozen=True, eq=False)
class BankHeader:
    """What a reader of a bank needs besides its matrices, read with the store opened once.

    Attributes
    ----------
    fingerprint : str
    coordinates : pandas.DataFrame, as :func:`read_coordinates`
    chunk_size : int, hypotheses per store chunk
    layout : Layout, the sensor layout it was simulated on
    n_sensors : int, columns of B
    """

    fingerprint: str
    coordinates: pd.DataFrame
    chunk_size: int
    layout: Layout
    n_sensors: int


def read_header(url: str, storage_options: dict | None = None) -> BankHeader:
    """A complete bank's :class:`BankHeader`.

    Raises
    ------
    cavebank.versioning.OutdatedStore
        If the bank was written by an older fingerprint scheme.
    """
    root = stores.open_group(url, "r", storage_options)
    versioning.check_scheme(root.attrs, url, REBUILD)
    return BankHeader(str(root.attrs["fingerprint"]), _coordinates(root),
                      int(root["bits"].chunks[0]), load_layout(str(root.attrs["layout"])),
                      int(root["sensor"].shape[0]))


def read_calibration_record(url: str, storage_options: dict | None = None) -> dict | None:
    """The calibration a bank was built from (its ``fingerprint`` and ``site``), None for a
    bank of the prior geometry (``catalog/geometry.yaml``, fitted on no labels)."""
    return stores.open_group(url, "r", storage_options).attrs.get("calibration")


def read_rows(url: str, hypotheses: np.ndarray, storage_options: dict | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """The padded bits (hypothesis, max_rows, bytes) and n_rows of some hypotheses
    (sorted indices), reading only the store chunks that hold them."""
    root = stores.open_group(url, "r", storage_options)
    bits, n_rows = root["bits"], root["n_rows"]
    cs = bits.chunks[0]
    hypotheses = np.asarray(hypotheses, dtype=np.int64)
    out = np.zeros((hypotheses.size, *bits.shape[1:]), np.uint8)
    rows = np.zeros(hypotheses.size, np.int32)
    chunk_of = hypotheses // cs
    for c in np.unique(chunk_of):
        mine = np.flatnonzero(chunk_of == c)
        lo = int(c) * cs
        hi = min(lo + cs, bits.shape[0])
        out[mine] = integrity.read(bits, slice(lo, hi), url)[hypotheses[mine] - lo]
        rows[mine] = integrity.read(n_rows, slice(lo, hi), url)[hypotheses[mine] - lo]
    return out, rows


def _deviations(url: str, sensors: np.ndarray | None, storage_options: dict | None):
    """A bank's root group, its deviation array and the sensor indices of ``sensors`` (a
    bool mask or indices; None: all); :class:`BankMismatch` without deviations."""
    root = stores.open_group(url, "r", storage_options)
    if "deviation" not in root:
        raise BankMismatch(f"{url}: the bank holds no deviations (a sensor model without "
                           "a reporting section); the signal score needs one in nT")
    dev = root["deviation"]
    cols = np.arange(dev.shape[2]) if sensors is None else np.asarray(sensors)
    return root, dev, np.flatnonzero(cols) if cols.dtype == bool else cols


def read_deviation_rows(url: str, hypotheses: np.ndarray, sensors: np.ndarray | None = None,
                        storage_options: dict | None = None) -> np.ndarray:
    """The coded held deviations (hypothesis, max_rows, sensor) uint8 of some hypotheses
    (sorted indices) and sensors (a bool mask or indices; None: all), reading only the
    store chunks that hold them.

    Raises
    ------
    BankMismatch
        If the bank holds no deviations (its sensor model has no reporting model).
    """
    root, dev, cols = _deviations(url, sensors, storage_options)
    cs = dev.chunks[0]
    hypotheses = np.asarray(hypotheses, dtype=np.int64)
    out = np.zeros((hypotheses.size, dev.shape[1], cols.size), np.uint8)
    chunk_of = hypotheses // cs
    for c in np.unique(chunk_of):
        mine = np.flatnonzero(chunk_of == c)
        lo = int(c) * cs
        block = integrity.read(dev, slice(lo, min(lo + cs, dev.shape[0])), url)
        out[mine] = block[hypotheses[mine] - lo][:, :, cols]
    return out


def read_deviation_cells(url: str, hypotheses: np.ndarray, sensors: np.ndarray | None = None,
                         decode: Callable[[np.ndarray], np.ndarray] | None = None,
                         storage_options: dict | None = None) -> CellSet:
    """The activated cells of some hypotheses (sorted indices) on some sensors (a bool mask
    or indices; None: all) with their coded held deviations, or ``decode`` of them: the
    :class:`cavebank.overlap.CellSet` of :func:`read_deviation_rows`' matrices cut to
    their rows, made chunk by chunk without the padded copy (a bank chunk holds every
    hypothesis at the bank's longest rows, most of them zero).

    Raises
    ------
    BankMismatch
        If the bank holds no deviations (its sensor model has no reporting model).
    """
    root, dev, cols = _deviations(url, sensors, storage_options)
    n_rows = root["n_rows"]
    cs = dev.chunks[0]
    hypotheses = np.asarray(hypotheses, dtype=np.int64)
    chunk_of = hypotheses // cs
    parts = []
    for c in np.unique(chunk_of):
        lo = int(c) * cs
        hi = min(lo + cs, dev.shape[0])
        parts.append(CellSet.from_padded(integrity.read(dev, slice(lo, hi), url),
                                         integrity.read(n_rows, slice(lo, hi), url), decode,
                                         which=hypotheses[chunk_of == c] - lo, columns=cols))
    if not parts:
        return CellSet.from_matrices([], cols.size)
    return CellSet.concat(parts)


def read_fingerprint(url: str, storage_options: dict | None = None) -> str:
    """The fingerprint a bank was built with."""
    return str(stores.open_group(url, "r", storage_options).attrs["fingerprint"])


def read_chunk_size(url: str, storage_options: dict | None = None) -> int:
    """Hypotheses per store chunk (one build task each)."""
    return int(stores.open_group(url, "r", storage_options)["bits"].chunks[0])


def read_layout(url: str, storage_options: dict | None = None) -> Layout:
    """The sensor layout a bank was simulated on."""
    return load_layout(str(stores.open_group(url, "r", storage_options).attrs["layout"]))


def read_n_sensors(url: str, storage_options: dict | None = None) -> int:
    """Sensors (columns of B) of a bank."""
    return int(stores.open_group(url, "r", storage_options)["sensor"].shape[0])
