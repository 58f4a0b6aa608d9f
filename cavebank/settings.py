"""Settings: every configuration file of ``catalog/`` read by one loader, validated by a
schema, and passed down as objects.

A file may start with ``base: OTHER.yaml`` (a path relative to it): it inherits the other
file and overrides it key by key, mappings merged at every depth. Unknown keys, missing
keys and values of the wrong type or range are refused with a
:class:`cavebank.errors.CatalogError` naming the file and the key, before anything runs.
The schemas are data only: any stage may import this module.
"""

from __future__ import annotations

import datetime as dt
import difflib
from pathlib import Path
from typing import Annotated, Literal, TypeVar

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from cavebank.errors import CatalogError

_HERE = Path(__file__).resolve().parent


def _find_catalog() -> Path:
    """catalog/: the repository's (a checkout, an editable install), else the copy a
    wheel installs inside the package (``cavebank/catalog``)."""
    for folder in (_HERE.parent / "catalog", _HERE / "catalog"):
        if (folder / "aircraft.csv").is_file():
            return folder
    raise RuntimeError(f"no catalog beside or inside {_HERE}: reinstall cavebank")


CATALOG = _find_catalog()
ROOT = CATALOG.parent          # the repository, or the installed package
CHECKOUT = ROOT == _HERE.parent
TASKS = ("arc", "cat17", "type")   # the paper's three classification tasks, in its order

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Share = Annotated[float, Field(ge=0, le=1)]
Count = Annotated[int, Field(gt=0)]
Range = tuple[float, float]


class Schema(BaseModel):
    """A settings section: unknown keys refused, immutable once read."""

    model_config = ConfigDict(extra="forbid", frozen=True)


# --- inverse modeling (catalog/inverse.yaml) -------------------------------------------

class Detection(Schema):
    """How readings become activations and events.

    Attributes: ``lag`` (z-score window, samples of one sensor), ``threshold`` (moving
    standard deviations), ``influence`` (weight of signals in the baseline),
    ``event_gap_s`` (activated samples closer in time form one event, s), ``dt_s`` (rows
    of B(E), the bank's time step, s), ``baseline`` (each sensor's rest reading that |s^t|
    is taken against: ``day`` the per-axis median of the day itself, which needs the whole
    day first; ``previous_day`` the median of the day before, known when the day starts,
    which the live path needs; see :func:`cavebank.inverse.detect.day_baseline`).
    """

    lag: Count
    threshold: Positive
    influence: Share
    event_gap_s: Positive
    dt_s: Positive
    baseline: Literal["day", "previous_day"] = "day"


class Clustering(Schema):
    """ST-DBSCAN: spatial radius ``eps1_m`` (m), temporal radius ``eps2_s`` (s),
    ``min_samples`` neighbours of a core point, the point included."""

    eps1_m: Positive
    eps2_s: Positive
    min_samples: Count


class EventFusion(Schema):
    """Cluster fusion (``cluster_gap_s``), event fusion of a stopped object
    (``event_gap_s``, ``edge_window_s``) and of a pass's fragments (``fragment_gap_s``:
    events of which one has no activated sample on the perpendicular line), s."""

    cluster_gap_s: NonNegative
    event_gap_s: NonNegative
    edge_window_s: Positive
    fragment_gap_s: NonNegative

    @model_validator(mode="after")
    def _fragments_within_the_wait(self) -> EventFusion:
        # the live path gives an event out once nothing can start within event_gap_s of
        # its end (cavebank.live.stream): a longer fragment gap could still change it
        if self.fragment_gap_s > self.event_gap_s:
            raise ValueError(f"fragment_gap_s ({self.fragment_gap_s}) exceeds event_gap_s "
                             f"({self.event_gap_s}), the live path's wait for a "
                             "continuation")
        return self


class MotionRules(Schema):
    """The motion estimate's rules (:mod:`cavebank.inverse.motion`)."""

    min_along_sensors: Count
    min_kendall_tau: Share
    max_angle_ci_deg: Positive
    dipole_height_m: Positive
    nose_half_spacing_m: NonNegative
    pass_search_m: Positive
    pass_window_m: Positive
    weight_ref_nT_m: Positive


class Sequence(Schema):
    """``max_tokens``: activated samples kept, evenly in time, as the event's sequence."""

    max_tokens: Count


class InverseSettings(Schema):
    """``catalog/inverse.yaml``: detection, clustering, fusion, motion, sequence."""

    detection: Detection
    clustering: Clustering
    fusion: EventFusion
    motion: MotionRules
    sequence: Sequence


# --- matching (catalog/match*.yaml) ----------------------------------------------------

class Reduction(Schema):
    """H_red: the class that cuts it (``category``, None for every type), the share of
    phi(E)'s probability it keeps (``probability_mass``, None: the top class), and the
    motion tolerances (m/s, degrees)."""

    category: Literal["arc", "cat17", "type"] | None
    probability_mass: Annotated[float, Field(gt=0, le=1)] | None = None
    speed_tolerance_mps: NonNegative
    angle_tolerance_deg: NonNegative


class Rerank(Schema):
    """A second score (:mod:`cavebank.overlap`) over the ``candidates`` hypotheses of
    each bank block that sdist puts nearest an event, and the speed prior added to it:
    ``speed_weight`` (score units per (m/s)^2) times the square of the hypothesis's speed
    less the event's estimated one (0: none; :func:`cavebank.match.matching.speed_prior`)."""

    score: Literal["tanimoto", "dice", "signal"]
    candidates: Count
    speed_weight: NonNegative = 0.0


class MatchSettings(Schema):
    """``catalog/match.yaml``: H_red, the sdist kernel, the bus lines it counts, partial
    matching, how many hypotheses are kept, the work units, and a second score that
    re-ranks sdist's nearest (null: sdist alone, the paper's)."""

    reduction: Reduction
    kernel: Literal["runs", "bits", "torch"]
    lines: Annotated[list[str], Field(min_length=1)] | None
    min_overlap_rows: Count | None
    top_k: Count
    days_per_batch: Count
    bank_block_chunks: Count
    rerank: Rerank | None = None


# --- hypothesis spaces (catalog/spaces/*.yaml) -----------------------------------------

Finite = Annotated[float, Field(allow_inf_nan=False)]
PositiveFinite = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegativeFinite = Annotated[float, Field(ge=0, allow_inf_nan=False)]


def _axis_values(raw: object) -> object:
    """An axis as written: a list of values as it is, a ``{start, stop, step}`` mapping
    as the values from start to stop inclusive (rounded to 1e-6)."""
    if not isinstance(raw, dict):
        return raw
    if set(raw) != {"start", "stop", "step"}:
        extra = sorted(set(raw) - {"start", "stop", "step"})
        raise ValueError(f"unknown key {extra[0]!r} in a range" if extra else
                         "a range needs start, stop and step")
    try:
        start, stop, step = (float(raw[k]) for k in ("start", "stop", "step"))
    except (TypeError, ValueError):
        raise ValueError(f"a range of numbers is needed, got {raw!r}") from None
    if not step > 0:
        raise ValueError(f"a range's step must be positive, got {step}")
    return [float(v) for v in np.round(np.arange(start, stop + step / 2, step), 6)]


def _axis(value: type) -> type:
    """A non-empty axis of a hypothesis space whose values are of type ``value``."""
    return Annotated[list[value], Field(min_length=1), BeforeValidator(_axis_values)]


class ObjectSelection(Schema):
    """Which catalog objects a space simulates: ``types`` (None: every aircraft),
    filtered by ``arc`` letters, ``cat17`` categories and ``min_ifr_operations`` (a year's
    IFR operations in the FAA table), then the ground ``vehicles`` added."""

    types: list[str] | None = None
    vehicles: list[str] = []
    arc: list[Literal["A", "B", "C", "D", "E", "F"]] | None = None
    cat17: list[int] | None = None
    min_ifr_operations: NonNegative = 0


class SpaceReporting(Schema):
    """The detection emulation's sensor (:mod:`cavebank.forward.emulation`): field of a
    unit signal (nT), the reporting deadband (nT) and the simulated noise (nT)."""

    nT_per_unit: PositiveFinite
    deadband_nT: NonNegativeFinite
    noise_nT: NonNegativeFinite


class SpaceTowing(Schema):
    """Every aircraft type of a space again, towed nose first by the vehicle ``by`` (a
    catalog vehicle), whose rear axle runs ``tow_bar_m`` ahead of the nose gear (m), at
    the towing speeds ``speeds_mps`` (the other axes as the space's)."""

    by: str
    speeds_mps: _axis(PositiveFinite)
    tow_bar_m: PositiveFinite


class SpaceSettings(Schema):
    """``catalog/spaces/NAME.yaml``: the hypothesis space H0 and its simulations'
    settings (:class:`cavebank.forward.hypotheses.HypothesisSpace` once its types are
    resolved against the object catalog).

    Attributes
    ----------
    directions : +1 / -1
    speeds_mps : m/s, > 0; angles_deg : degrees off the guiding line, within +-45;
    offsets_m : lateral offsets, m; each axis a list or a ``{start, stop, step}`` range
    start_position_m, detection_range_m, dt_s : m, m, s
    noise_level : the threshold model's noise (a share of its threshold), or
    reporting : the detection emulation's sensor; exactly one of the two
    towed : the aircraft types towed as well (:class:`SpaceTowing`), or None
    seed : seed of the simulation noise; chunk_size : hypotheses per bank chunk
    """

    name: str
    layout: str
    objects: ObjectSelection
    directions: _axis(Literal[1, -1])
    speeds_mps: _axis(PositiveFinite)
    angles_deg: _axis(Annotated[float, Field(gt=-45, lt=45, allow_inf_nan=False)])
    offsets_m: _axis(Finite)
    start_position_m: PositiveFinite
    detection_range_m: PositiveFinite
    dt_s: PositiveFinite
    noise_level: NonNegativeFinite | None = None
    reporting: SpaceReporting | None = Field(None, validate_default=True)
    towed: SpaceTowing | None = None
    seed: int = 0
    chunk_size: Count = 512

    @field_validator("reporting")
    @classmethod
    def _one_sensor_model(cls, v: SpaceReporting | None, info: ValidationInfo
                          ) -> SpaceReporting | None:
        noise = info.data.get("noise_level")
        if v is None and noise is None and "noise_level" in info.data:
            raise ValueError("give reporting (the detection emulation) or noise_level "
                             "(the threshold model's noise)")
        if v is not None and noise is not None:
            raise ValueError("noise_level has no meaning beside reporting (its noise is "
                             "reporting.noise_nT)")
        return v


def space_settings(path: str | Path) -> SpaceSettings:
    """A hypothesis-space file validated (its types are resolved by
    :func:`cavebank.forward.hypotheses.load_space`)."""
    return load(path, SpaceSettings)


# --- training (catalog/train.yaml) -----------------------------------------------------

class Split(Schema):
    """By day: the earliest ``train_share`` of the days train, the next ``val_share``
    validate, the rest test."""

    train_share: Annotated[float, Field(gt=0, lt=1)]
    val_share: Annotated[float, Field(gt=0, lt=1)]


class HeldOutTypes(Schema):
    """Types whose events nothing fitted sees (the training and validation events of
    those types are set apart; their test events stay): ``names`` given, or ``count``
    types drawn with ``seed`` across the ARC letters, none among the ``skip_most_frequent``
    most frequent training types."""

    names: list[str] | None = None
    count: Annotated[int, Field(ge=0)] = 0
    seed: int = 0
    skip_most_frequent: Annotated[int, Field(ge=0)] = 10

    @model_validator(mode="after")
    def _names_or_count(self) -> HeldOutTypes:
        if self.names is not None and self.count:
            raise ValueError("held_out_types: give names or a count, not both")
        return self


class TrainSettings(Schema):
    """``catalog/train.yaml``: the split, the type vocabulary's floor, the confidence
    below which an event is unclassified, the seed, the hyper-parameter search and the
    types held out of every fit."""

    split: Split
    min_type_count: Count
    confidence_threshold: Share
    seed: int
    search: dict[Literal["random", "rf", "xgboost", "transformer"],
                 Annotated[list[dict], Field(min_length=1)]]
    search_max_train: Count
    phi_grid_step: Annotated[float, Field(gt=0, le=1)] = 0.1
    held_out_types: HeldOutTypes = HeldOutTypes()


class HeightBounds(Schema):
    """A height interval, m."""

    min: Positive
    max: Positive

    @model_validator(mode="after")
    def _ordered(self) -> HeightBounds:
        if self.max <= self.min:
            raise ValueError(f"max {self.max} must exceed min {self.min}")
        return self


class EarthField(Schema):
    """The direction of the Earth's field at a site: ``inclination_deg`` below the
    horizontal, ``declination_deg`` of its horizontal part counter-clockwise from the
    guiding line."""

    inclination_deg: Annotated[float, Field(ge=-90, le=90)]
    declination_deg: Annotated[float, Field(ge=-180, le=180)]


class RankingShapes(Schema):
    """How :mod:`cavebank.calibrate.choice` chooses shapes by the ranking: on a sample of
    ``events`` labelled training events (by ``seed``, which also groups their days into
    ``folds`` for the held-out check), for the types with at least ``min_events`` of
    them, by the ranks of the true types by the signal score on the bus ``lines`` (the
    matching's; None: every sensor): the ``objective`` counts an event's true type among
    the ``top`` nearest (``hits``), or its hits at every depth 1 .. ``top`` summed
    (``graded``; :func:`cavebank.calibrate.choice.points_of`). After those types, up to
    ``thieves`` aircraft types are tried that are most often among the ``top`` nearest
    of the events whose own type is not (:func:`cavebank.calibrate.choice.thieves`)."""

    events: Count
    seed: int
    min_events: Count
    top: Count
    objective: Literal["hits", "graded"]
    thieves: Annotated[int, Field(ge=0)]
    lines: Annotated[list[str], Field(min_length=1)] | None
    folds: Annotated[int, Field(ge=2)]


class TypeGeometrySearch(Schema):
    """Each type's own geometry: kept at the rules (``method: rules``), fitted to its
    passes (``passes``, :mod:`cavebank.calibrate.shape`: on the types with at least
    ``min_passes`` passes, ``rounds`` rounds of a pattern search whose first steps are
    ``log_step`` on the logarithms of the gear height and the tyre factor and
    ``engine_step_m`` (m) on the engines' shift, halved each round) or chosen by the
    ranking (``ranking``, :mod:`cavebank.calibrate.choice`: among the candidates one
    first step from the rules, as ``ranking`` says, and, where their steps are not 0,
    the engines' height and lateral offset ``engine_height_log_step`` and
    ``engine_lateral_log_step`` up and down on their logarithms, their shift by
    ``engine_fine_step_m`` (m) fore and aft, and the type's moments ``moment_log_step``
    down and up on the logarithm of a factor over its type factor), in ``workers``
    processes."""

    method: Literal["rules", "passes", "ranking"]
    min_passes: Annotated[int, Field(ge=2)]
    rounds: Count
    log_step: Annotated[float, Field(gt=0, le=1)]
    engine_step_m: Positive
    engine_height_log_step: Annotated[float, Field(ge=0, le=1)]
    engine_lateral_log_step: Annotated[float, Field(ge=0, le=1)]
    engine_fine_step_m: Annotated[float, Field(ge=0)] = 0.0
    moment_log_step: Annotated[float, Field(ge=0, le=1)] = 0.0
    workers: Count
    ranking: RankingShapes


class CalibrationSettings(Schema):
    """``catalog/calibrate.yaml``: which training events a calibration reads
    (``max_per_type`` of each type, ``max_events`` in all, by ``seed``), the quiet
    ``margin_s`` recorded on each side (s), every ``row_step``-th row, at most
    ``max_cells`` cells for the laws' least squares, the residuals' log-deviation
    ``scale_nT`` (nT), the ``gear_height_m`` interval the profile searches (m), the
    ``earth_field`` the fit starts from where the prior geometry names none, and
    ``type_factors``: one factor per type on every moment, or one on its wheels and one
    on its engines (``per_part``), and the search of each type's own ``type_geometry``."""

    max_per_type: Count
    max_events: Count
    seed: int
    margin_s: NonNegative
    row_step: Count
    max_cells: Count
    scale_nT: Positive
    gear_height_m: HeightBounds
    earth_field: EarthField
    type_factors: Literal["one", "per_part"]
    type_geometry: TypeGeometrySearch


# --- worlds (catalog/worlds/*.yaml) ----------------------------------------------------

class MinMax(Schema):
    min: NonNegative
    max: NonNegative


class SpeedLaw(Schema):
    """Log-normal speed at the field, m/s: median, sigma, clipped to [min, max]."""

    median: Positive
    sigma: NonNegative
    min: Positive
    max: Positive


class Clipped(Schema):
    """A normal law of standard deviation ``sd`` clipped to +-``max``."""

    sd: NonNegative
    max: NonNegative


class Traffic(Schema):
    """The world's traffic model (:mod:`cavebank.world.traffic`)."""

    movements_per_day: MinMax
    weekday_factor: Annotated[list[NonNegative], Field(min_length=7, max_length=7)]
    banks: list[tuple[float, Positive, Positive]]
    vehicle_share: Share
    vehicles: dict[str, NonNegative]
    towed_share: Share
    tow_bar_m: Positive
    rare_type_floor_operations: NonNegative
    aircraft_engine_classes: Annotated[list[Literal["Jet", "Turboprop"]], Field(min_length=1)]
    arc_share: dict[Literal["A", "B", "C", "D", "E", "F"], Share] | None
    type_share: dict[str, Share]
    speed_mps: SpeedLaw
    towed_speed_mps: Range
    vehicle_speed_mps: Range
    max_accel_mps2: Positive
    speed_change_share: Share
    stop_share: Share
    stop_s: Range
    offset_m: Clipped
    angle_deg: Clipped
    close_pair_share: Share
    close_pair_gap_s: Range
    unknown_label_share: Share


class Magnetics(Schema):
    """The world's magnetic objects (:mod:`cavebank.world.generation`), nT and A m^2."""

    earth_field_nT: tuple[float, float, float]
    wheel_moment_Am2: NonNegative
    reference_tyre_diameter_m: Positive
    engine_moment_Am2_2m: NonNegative
    fuselage_moment_Am2_per_m: NonNegative
    fuselage_height_m: Positive
    vehicle_chassis_Am2_per_m: NonNegative
    airframe_variation_sd: NonNegative
    permanent_share: NonNegative


class TyreWidth(Schema):
    intercept: Positive
    per_gear_width: NonNegative


class GeometryRules(Schema):
    """``model: rules``: every type's gear from fixed rules of its gear width."""

    tyre_width_m: TyreWidth
    dual_spacing_per_tyre_width: Positive
    axle_spacing_per_tyre_width: Positive
    bogie_length_per_tyre_width: Positive
    body_gear_lateral_per_gear_width: NonNegative
    nose_tyre_width_fraction: Positive
    nose_wheel_share: NonNegative
    wheel_height_m: Positive


# The groups of a type's drawn geometry (cavebank.world.geometry) that a world may hold
# at their centre: ``tyre``, the main tyre's diameter and width off the tyre laws;
# ``moment``, the type's factors on its wheels' and its engines' moments; ``engines``,
# the engines' shift, lateral scale and height scale off the catalog; ``gear``, the load
# shares, tyre deflection, wheel and leg spacings, body gear position, the nose tyre and
# wheel share, and the table's rounding.
DrawGroup = Literal["tyre", "moment", "engines", "gear"]


class GeometryDrawn(Schema):
    """``model: drawn``: each type's gear and engines drawn once per (seed, type) about
    its catalog record (:mod:`cavebank.world.geometry`)."""

    main_gear_load_share: Range
    nose_load_share: Range
    deflection_of_section_height: Range
    dual_spacing_per_diameter: Range
    axle_spacing_per_diameter: Range
    leg_gap_m: Range
    body_gear_lateral_per_gear_width: Range
    body_gear_aft_per_bogie_length: Range
    unbraked_wheel_share: Range
    table_rounding_ft: NonNegative
    engine_shift_sd_m: NonNegative
    engine_lateral_sd: NonNegative
    engine_height_sd: NonNegative
    min_nacelle_clearance_m: NonNegative
    type_moment_sd: NonNegative
    # groups of the per-type draws held at their centre (:data:`DrawGroup`): the types
    # then follow the world's laws in those respects
    held: tuple[DrawGroup, ...] = ()


class Geometry(Schema):
    """The world's geometry of each type: drawn about the catalog, or by rules."""

    model: Literal["drawn", "rules"]
    drawn: GeometryDrawn
    rules: GeometryRules


class Sensors(Schema):
    """The world's sensors: burial, sampling, reporting, errors and radio."""

    burial_depth_m: Positive
    burial_depth_sd_m: NonNegative
    sample_hz: Positive
    quiet_step_s: Positive
    near_m: Positive
    deadband_nT: NonNegative
    heartbeat_s: Positive
    noise_nT: NonNegative
    gain_sd: NonNegative
    offset_sd_nT: NonNegative
    orientation_sd_deg: NonNegative
    drift_nT_per_K: Range
    diurnal_amplitude_K: NonNegative
    seasonal_amplitude_K: NonNegative
    spike_rate_per_day: NonNegative
    spike_nT: Range
    packet_loss: Share
    clock_offset_sd_s: NonNegative
    clock_jitter_s: NonNegative


class WorldSettings(Schema):
    """``catalog/worlds/NAME.yaml``: the span and seed of a world and its three models."""

    name: str
    layout: str
    start_date: dt.date
    days: Count
    seed: int
    traffic: Traffic
    magnetics: Magnetics
    geometry: Geometry
    sensors: Sensors


# --- pipelines (catalog/pipelines/*.yaml) ----------------------------------------------

def local_folder(url: str, what: str) -> str:
    """A folder store's local path: a path as it is, a ``file://`` URL as its path.

    The results, models and report stores are folders of files written whole and renamed
    (pathlib); the bank, archive, events and identification stores take any fsspec URL.

    Raises
    ------
    ValueError
        For another scheme, naming the store.
    """
    if url.startswith("file://"):
        return url.removeprefix("file://")
    if "://" in url:
        raise ValueError(f"{what} {url}: a local folder or file:// URL is needed (the bank, "
                         "archive, events and identification stores take any fsspec URL)")
    return url


def _absolute(p: str | None) -> str | None:
    """A settings path made absolute: ``catalog/...`` from the catalog's folder, other
    relative paths from the repository root (an installed package: from the working
    directory)."""
    if p is None or Path(p).is_absolute():
        return p
    base = ROOT if CHECKOUT or Path(p).parts[0] == "catalog" else Path.cwd()
    return str(base / p)


class PipelineSettings(Schema):
    """``catalog/pipelines/NAME.yaml``: which space, world and matching settings, and the
    folder of the run's stores. Paths are made absolute on load: ``catalog/...`` from the
    catalog's folder, other relative paths from the repository root (an installed
    package: from the working directory).

    Attributes
    ----------
    space, world, match : hypothesis space, world and matching settings files
    probabilistic_match : matching settings of the probabilistic H_red (a CavePerception
        row of its own); None: not run
    data : the stores' folder: ``bank.zarr``, ``archive``, ``events.zarr``, ``models``,
        ``matches``, ``matches-probabilistic``, ``matches-motion``, ``identification``,
        ``identification-probabilistic``, ``identification-motion``, ``report``
    inbox : folder whose readings files the nightly schedule imports (None: generate the
        world's next day)
    motion_match : matching settings of H_red from the motion only (a CavePerception row
        of its own and the report's second view of the group ranks); None: not run
    inverse : inverse settings file (default ``catalog/inverse.yaml``)
    train : training settings file of phi(E) (default ``catalog/train.yaml``): the split
        and the searches' budget, for the pipeline's first training and the weekly one
    shared_bank : YAML key ``bank``: a bank store of another pipeline of the same space to
        use instead of ``DATA/bank.zarr`` (several worlds, one bank)
    calibrate : calibration settings (``catalog/calibrate.yaml``): fit the forward model
        on this archive's training split into ``DATA/calibration`` after training, and
        build the bank from it; None: the bank of the catalog's prior geometry, first
    """

    name: str
    space: str
    world: str
    data: str
    match: str
    probabilistic_match: str | None = None
    inbox: str | None = None
    motion_match: str | None = None
    shared_bank: str | None = Field(None, alias="bank")
    calibrate: str | None = None
    inverse: str = Field("catalog/inverse.yaml", validate_default=True)
    train: str = Field("catalog/train.yaml", validate_default=True)

    _paths = field_validator("space", "world", "data", "match", "probabilistic_match",
                             "inbox", "motion_match", "shared_bank", "calibrate",
                             "inverse", "train")(_absolute)

    @model_validator(mode="after")
    def _own_bank_when_calibrated(self) -> PipelineSettings:
        if self.calibrate is not None and self.shared_bank is not None:
            raise ValueError("a calibrated bank belongs to the site whose archive fitted "
                             "it: calibrate and a shared bank exclude each other")
        return self

    @property
    def calibration(self) -> str:
        return self.store("calibration")

    def store(self, name: str) -> str:
        """Path of one store of the run."""
        return str(Path(self.data) / name)

    @property
    def bank(self) -> str:
        return self.shared_bank or self.store("bank.zarr")

    @property
    def archive(self) -> str:
        return self.store("archive")

    @property
    def events(self) -> str:
        return self.store("events.zarr")

    @property
    def models(self) -> str:
        return self.store("models")

    @property
    def matches(self) -> str:
        return self.store("matches")

    @property
    def probabilistic_matches(self) -> str:
        return self.store("matches-probabilistic")

    @property
    def motion_matches(self) -> str:
        return self.store("matches-motion")

    @property
    def identification(self) -> str:
        return self.store("identification")

    @property
    def probabilistic_identification(self) -> str:
        return self.store("identification-probabilistic")

    @property
    def motion_identification(self) -> str:
        return self.store("identification-motion")

    @property
    def report(self) -> str:
        return self.store("report")


# --- the loader ------------------------------------------------------------------------

S = TypeVar("S", bound=Schema)


def resolve(path: str | Path) -> Path:
    """A settings file as named (from the working directory), else, for a relative
    ``catalog/...`` path that is not there, the catalog's own (an installed package run
    from any directory)."""
    p = Path(path)
    if not p.exists() and not p.is_absolute() and p.parts and p.parts[0] == "catalog" \
            and (ROOT / p).exists():
        return ROOT / p
    return p


def merge(base: dict, over: dict) -> dict:
    """``over`` merged into ``base`` at every depth of nested mappings (a new dict)."""
    out = dict(base)
    for k, v in over.items():
        out[k] = merge(base[k], v) if isinstance(v, dict) and isinstance(base.get(k), dict) \
            else v
    return out


def read_yaml(path: str | Path) -> dict:
    """A YAML mapping with its ``base:`` chain resolved (each base relative to the file
    that names it).

    Raises
    ------
    CatalogError
        If a file of the chain is missing, not YAML, not a mapping, or bases itself.
    """
    path = resolve(path)
    chain: list[Path] = []
    raw: dict = {}
    while True:
        if path.resolve() in chain:
            raise CatalogError(str(chain[0]), "base", "base", f"{path} bases itself")
        chain.append(path.resolve())
        if not path.is_file():
            where = str(chain[-2]) if len(chain) > 1 else str(path)
            raise CatalogError(where, "base" if len(chain) > 1 else "-", "-",
                               f"no such file: {path}")
        try:
            doc = yaml.safe_load(path.read_text())
        except yaml.YAMLError as e:
            raise CatalogError(str(path), "-", "-", f"not YAML: {e}") from None
        if not isinstance(doc, dict):
            raise CatalogError(str(path), "-", "-", "must be a YAML mapping")
        raw = merge(doc, raw)
        base = raw.pop("base", None)
        if base is None:
            return raw
        path = path.parent / str(base)


def load(path: str | Path, schema: type[S]) -> S:
    """Read and validate a settings file.

    Raises
    ------
    CatalogError
        Naming the file and the first key that is unknown, missing or wrong.
    """
    raw = read_yaml(path)
    try:
        return schema.model_validate(raw)
    except ValidationError as e:
        raise _catalog_error(str(path), e.errors()) from None


def _catalog_error(path: str, errors: list[dict]) -> CatalogError:
    """The first unknown key of a validation (a misspelt key is also reported missing
    under its right name, which is named as the likely meaning), else the first error."""
    unknown = [e for e in errors if e["type"] == "extra_forbidden"]
    err = (unknown or errors)[0]
    loc = err["loc"]
    if unknown:
        missing = [str(e["loc"][-1]) for e in errors
                   if e["type"] == "missing" and e["loc"][:-1] == loc[:-1]]
        close = difflib.get_close_matches(str(loc[-1]), missing, n=1)
        reason = "unknown key" + (f" (is it {close[0]!r}, which is missing?)" if close else "")
    elif err["type"] == "missing":
        reason = "missing key"
    else:
        reason = f"{err['msg']} (got {err.get('input')!r})"
    return CatalogError(path, _record(loc), _field(loc), reason)


def _record(loc: tuple) -> str:
    """A validation error's place as a YAML path: ``objects.types[1]``."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "-"


def _field(loc: tuple) -> str:
    """The key a validation error is about: the last named key of its place."""
    names = [str(p) for p in loc if not isinstance(p, int)]
    return names[-1] if names else "-"


def inverse_settings(path: str | Path = CATALOG / "inverse.yaml") -> InverseSettings:
    """``catalog/inverse.yaml`` (or another file) validated."""
    return load(path, InverseSettings)


def match_settings(path: str | Path = CATALOG / "match.yaml") -> MatchSettings:
    """``catalog/match.yaml`` (or another file) validated."""
    return load(path, MatchSettings)


def train_settings(path: str | Path = CATALOG / "train.yaml") -> TrainSettings:
    """``catalog/train.yaml`` (or another file) validated."""
    return load(path, TrainSettings)


def calibration_settings(path: str | Path = CATALOG / "calibrate.yaml") -> CalibrationSettings:
    """``catalog/calibrate.yaml`` (or another file) validated."""
    return load(path, CalibrationSettings)


class Knob(Schema):
    """One difficulty knob of a sweep: named values, each a set of world overrides (a
    mapping merged into the world's sections), and the value of the base world."""

    default: str
    values: Annotated[dict[str, dict], Field(min_length=2)]

    @model_validator(mode="after")
    def _default_is_a_value(self) -> Knob:
        if self.default not in self.values:
            raise ValueError(f"default {self.default!r} is not one of the values "
                             f"{sorted(self.values)}")
        return self


class SweepSettings(Schema):
    """``catalog/sweeps/NAME.yaml``: whole pipelines on short worlds over a grid of
    difficulty knobs (:mod:`cavebank.report.sweep`), sharing one bank.

    Attributes
    ----------
    world : the base world; each point overrides its span (``start_date``, ``days``),
        ``seed`` and the sections its knob values name
    grid : ``one-at-a-time`` (the base, then each other value of one knob) or ``full``
        (every combination: a cluster's grid)
    space, bank, match, motion_match, train : as in a pipeline file; ``bank`` is shared
    data : the sweep's folder: one folder per point, ``sweep.csv`` and the PNG curves
    """

    name: str
    world: str
    start_date: dt.date
    days: Count
    seed: int
    grid: Literal["one-at-a-time", "full"]
    space: str
    bank: str
    match: str
    motion_match: str | None = None
    train: str = Field("catalog/train.yaml", validate_default=True)
    data: str
    knobs: Annotated[dict[str, Knob], Field(min_length=1)]

    _paths = field_validator("world", "space", "bank", "match", "motion_match", "train",
                             "data")(_absolute)


class ColdStartSettings(Schema):
    """``catalog/coldstart.yaml``: the learning curve over days of labelled history
    (:mod:`cavebank.report.coldstart`) on one pipeline's stores.

    Attributes
    ----------
    pipeline : the pipeline file whose events, archive and saved split (its test days)
        the curve reads
    matches : a results store of that pipeline's events with a motion-only H_red (no
        classifier cuts it), best over a bank fitted on no labels
    days : each point's days of labelled history before the test days (0: none), rising
    data : the curve's folder: one models folder per point, ``coldstart.csv``,
        ``coldstart.md`` and ``coldstart.png``
    """

    pipeline: str
    matches: str
    days: Annotated[list[Annotated[int, Field(ge=0)]], Field(min_length=2)]
    data: str

    _paths = field_validator("pipeline", "matches", "data")(_absolute)

    @field_validator("days")
    @classmethod
    def _rising(cls, v: list[int]) -> list[int]:
        if any(b <= a for a, b in zip(v, v[1:], strict=False)):
            raise ValueError(f"days must rise, got {v}")
        return v


def coldstart_settings(path: str | Path) -> ColdStartSettings:
    """A cold-start file validated."""
    return load(path, ColdStartSettings)


def sweep_settings(path: str | Path) -> SweepSettings:
    """A sweep file validated."""
    return load(path, SweepSettings)


def pipeline_settings(path: str | Path) -> PipelineSettings:
    """A pipeline file validated."""
    return load(path, PipelineSettings)


def pipeline_files(path: str | Path) -> PipelineSettings:
    """A pipeline file and every settings file it names (space, world, matching) or
    uses (inverse, training), each validated by its schema: what a run checks before it
    starts a Prefect API or a Dask cluster.

    Raises
    ------
    CatalogError
        Naming the first file and key that is unknown, missing or wrong.
    """
    c = pipeline_settings(path)
    space_settings(c.space)
    load(c.world, WorldSettings)
    for m in (c.match, c.probabilistic_match, c.motion_match):
        if m is not None:
            match_settings(m)
    inverse_settings(c.inverse)
    train_settings(c.train)
    if c.calibrate is not None:
        calibration_settings(c.calibrate)
    return c
