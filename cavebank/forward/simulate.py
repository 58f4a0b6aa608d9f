"""The forward model: simulated activation matrices B(D_S) of objects crossing the field.

An object's parts (shapely rectangles in the body frame, cavebank.scene.objects) move with
constant velocity along the hypothesis' heading. Each sensor's signal is the sum over the
parts within the detection range r of a dipole-like falloff,

    s(t) = sum_p m_p * (z0 / sqrt(d_p(t)^2 + (h + z_p)^2))^3,      d_p(t) <= r,

with d_p the horizontal distance from the sensor to part p (metres), h the burial depth,
z_p the part's height, m_p its relative magnetic moment and z0 = h + gear height (so a
unit gear part right above a sensor gives 1). Gaussian noise of standard deviation
noise_level * tau is added where a part is in range (a sensor out of range of every part
reads its baseline). A sensor is activated when s >= tau, with tau the signal of a unit
gear part at exactly the detection range: this is the steady-state meaning of the
inverse side's z-score threshold (a reading that stands out of a quiet baseline by more
than the threshold), expressed in signal units. Rows run from the first to the last
activated time step (dt apart).

With a reporting model (cavebank.forward.emulation) the activations are instead those the
inverse side would find in the simulated readings: the signal, with the falloff of a
vertical dipole's field magnitude (:func:`dipole_factor`) and scaled to nT, through the
sensors' deadband reporting and the smoothed z-score, activated reports held to the next
report; the detection range then only bounds where the signal is evaluated.

With an Earth field direction (``SensorModel.earth_field``) the signal is instead the
magnitude of the vector sum of point-dipole fields: each part's steel is a set of point
dipoles (its wheels' centres, an engine's centre; ``Part.points``) sharing its moment,
magnetised along the Earth's field (induced magnetisation, m = chi V H, points along the
inducing field; Blakely, *Potential Theory in Gravity and Magnetic Applications*, 1995,
ch. 4), and a three-axis sensor's deviation is the magnitude of the field they add,

    s(t) = z0^3 / 2 * | sum_q m_q (3 (b . r_q) r_q / |r_q|^5 - b / |r_q|^3) |,

with b the unit vector of the Earth's field and r_q the offset from dipole q to the
sensor; z0^3 / 2 makes a single unit part right above a sensor give the scalar model's
value when the field is vertical. Fields of parts on either side of a sensor then cancel
in part, as they do in the recordings.

The fast path uses that every part is a rectangle aligned with the body axes and that,
in the body frame, every sensor moves on a straight line parallel to the x axis: the
lateral gap to each part is constant in time, so only (sensor, part) pairs within range
laterally are evaluated, and only over the time window in which any part can be in range.
:func:`simulate_literal` is the literal reference: shapely distances per step, sensor and
part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from shapely import Point
from shapely.affinity import rotate, translate

from cavebank.forward import emulation
from cavebank.forward.emulation import ReportingModel
from cavebank.scene.field import Layout
from cavebank.scene.objects import ObjectType

# A part exactly at the detection range is within it: distances that equal the range up
# to rounding (metres) count as within it, on the fast path and the literal one alike.
EDGE_M = 1e-9


@dataclass(frozen=True)
class Motion:
    """The motion of one hypothesis.

    Attributes
    ----------
    direction : int
        +1 towards +x along the guiding line, -1 towards -x.
    speed : float
        m/s.
    angle : float
        Heading off the guiding line, degrees, counter-clockwise positive.
    offset : float
        Lateral offset (y) of the main gear centre at x = 0, metres.
    start_position : float
        Distance of the main gear centre before the crossing point at t = 0, metres.
    """

    direction: int
    speed: float
    angle: float
    offset: float
    start_position: float

    @property
    def heading(self) -> float:
        """Heading in radians, counter-clockwise from +x."""
        return math.radians(self.angle) + (0.0 if self.direction > 0 else math.pi)


@dataclass(frozen=True)
class SensorModel:
    """How a buried magnetometer turns nearby parts into an activation.

    Attributes
    ----------
    detection_range : float
        Horizontal range within which a part is seen, metres.
    noise_level : float
        Noise standard deviation as a fraction of the threshold.
    burial_depth : float
        Depth of the sensors below the surface, metres.
    gear_height : float
        Height of gear steel above the surface (the reference part), metres.
    dt : float
        Time step, seconds.
    reporting : ReportingModel or None
        None: a sensor is activated where the signal reaches the threshold tau. Given:
        the signal goes through the detection emulation (cavebank.forward.emulation) and the
        detection range is only where the signal is evaluated.
    earth_field : (inclination, declination) in degrees, or None
        None: the scalar model (each part's falloff added). Given: the vector model of
        point dipoles magnetised along the Earth's field, inclined this far below the
        horizontal, its horizontal part this far counter-clockwise from +x (the guiding
        line); needs a reporting model.
    """

    detection_range: float
    noise_level: float
    burial_depth: float = 0.3
    gear_height: float = 0.5
    dt: float = 0.1
    reporting: ReportingModel | None = None
    earth_field: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.earth_field is not None and self.reporting is None:
            raise ValueError("the vector field model needs a reporting model (nT)")

    @property
    def z0(self) -> float:
        """Vertical distance from a sensor to a gear part, metres."""
        return self.burial_depth + self.gear_height

    @property
    def threshold(self) -> float:
        """tau: the signal of a unit gear part at the detection range."""
        return (self.z0 / math.hypot(self.detection_range, self.z0)) ** 3

    def response(self, d: np.ndarray, height: np.ndarray, moment: np.ndarray) -> np.ndarray:
        """Signal of parts at horizontal distance ``d`` (m), zero beyond the range: the
        falloff (z0 / r)^3, times :func:`dipole_factor` with a reporting model."""
        zz = self.burial_depth + height
        r2 = d * d + zz ** 2
        r3 = (self.z0 / np.sqrt(r2)) ** 3
        if self.reporting is not None:
            r3 = r3 * dipole_factor(zz, r2)
        return np.where(d <= self.detection_range + EDGE_M, moment * r3, 0.0)


def dipole_factor(zz: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """|B| of a vertical dipole relative to its value right above (or below) it:
    sqrt(1 + 3 cos^2 psi) / 2 with cos psi = zz / r (zz the vertical gap, r^2 = ``r2``,
    metres); 1 right above the sensor, 1/2 far to the side. The induced moment of steel
    points along the Earth's field, steeply down at mid latitudes (66 degrees at 50 N),
    and the deviation the sensors report is the magnitude of the dipole's field."""
    return np.sqrt(1 + 3 * zz ** 2 / r2) / 2


def field_direction(inclination_deg: float, declination_deg: float) -> np.ndarray:
    """Unit vector of the Earth's field in the field frame (x along the guiding line, y
    to its left, z up): inclined ``inclination_deg`` below the horizontal, its horizontal
    part ``declination_deg`` counter-clockwise from +x."""
    i, d = math.radians(inclination_deg), math.radians(declination_deg)
    return np.array([math.cos(i) * math.cos(d), math.cos(i) * math.sin(d), -math.sin(i)])


REACH_SHARE = 0.25   # the vector model evaluates a dipole out to a quarter of the deadband
MAX_REACH_M = 40.0   # and never beyond this (the default layout spans 68 m)


def reach(model: SensorModel, moment: np.ndarray) -> np.ndarray:
    """How far (m, horizontally) the field of parts of ``moment`` is evaluated: the
    detection range; in the vector model at least as far as a dipole's field can exceed
    REACH_SHARE of the deadband, r = z0 (nT_per_unit m / (share x deadband))^(1/3) (its
    field is at most z0^3 m / r^3 units, right below or above it), so that a large
    engine's field is not cut off where it still moves the sensors; at most MAX_REACH_M."""
    moment = np.asarray(moment, dtype=float)
    out = np.full(moment.shape, float(model.detection_range))
    if model.earth_field is None:
        return out
    rm = model.reporting
    far = model.z0 * np.cbrt(rm.nT_per_unit * np.maximum(moment, 0.0)
                             / (REACH_SHARE * rm.deadband_nT))
    return np.maximum(out, np.minimum(far, MAX_REACH_M))


def _parts(obj: ObjectType, model: SensorModel, reach_from: ObjectType | None = None
           ) -> tuple[np.ndarray, ...]:
    """Centre (P, 2), half size (P, 2), height, moment and range (m) of what radiates:
    the parts' rectangles (scalar model), or their point dipoles with half size 0
    (vector model), each with :func:`reach` of its moment, or of the moment of the same
    part of ``reach_from`` (an object of the same parts)."""
    if model.earth_field is None:
        b = np.array([p.polygon.bounds for p in obj.parts])  # minx, miny, maxx, maxy
        centre = (b[:, :2] + b[:, 2:]) / 2
        half = (b[:, 2:] - b[:, :2]) / 2
        height = np.array([p.height_m for p in obj.parts])
        moment = np.array([p.moment for p in obj.parts])
        return centre, half, height, moment, reach(model, moment)
    points = [p.points or (tuple(p.polygon.centroid.coords[0]),) for p in obj.parts]
    centre = np.array([xy for q in points for xy in q], dtype=float).reshape(-1, 2)
    pairs = list(zip(obj.parts, points, strict=True))
    height = np.array([p.height_m for p, q in pairs for _ in q])
    moment = np.array([p.moment / len(q) for p, q in pairs for _ in q])
    ref = obj if reach_from is None else reach_from
    if [p.name for p in ref.parts] != [p.name for p in obj.parts]:
        raise ValueError(f"{obj.type}: reach_from has other parts")
    ref_moment = np.array([p.moment / len(q)
                           for p, q in zip(ref.parts, points, strict=True) for _ in q])
    return centre, np.zeros_like(centre), height, moment, reach(model, ref_moment)


def _sensor_tracks(layout: Layout, motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame sensor coordinates: u at t = 0 (forward, m) and w (left, m)."""
    th = motion.heading
    e = np.array([math.cos(th), math.sin(th)])
    n = np.array([-math.sin(th), math.cos(th)])
    rel = layout.xy - np.array([0.0, motion.offset])
    return rel @ e + motion.start_position, rel @ n


def _pairs(obj: ObjectType, layout: Layout, motion: Motion, model: SensorModel,
           reach_from: ObjectType | None = None):
    centre, half, height, moment, ranges = _parts(obj, model, reach_from)
    u0, w = _sensor_tracks(layout, motion)
    dy = np.maximum(np.abs(w[:, None] - centre[None, :, 1]) - half[None, :, 1], 0.0)
    s_idx, p_idx = np.nonzero(dy <= ranges[None, :] + EDGE_M)
    along = half[p_idx, 0] + np.sqrt(np.maximum(
        ranges[p_idx] ** 2 - dy[s_idx, p_idx] ** 2, 0.0)) + EDGE_M
    rel = u0[s_idx] - centre[p_idx, 0]          # u - x_p at t = 0
    lateral = w[s_idx] - centre[p_idx, 1]       # signed, sensor left of the part > 0
    return (s_idx, p_idx, rel, dy[s_idx, p_idx], along, half, height, moment, lateral,
            ranges)


def window(obj: ObjectType, layout: Layout, motion: Motion,
           model: SensorModel, reach_from: ObjectType | None = None) -> tuple[int, int] | None:
    """Time steps [k_lo, k_hi] outside of which no part is within range of any sensor.

    Returns
    -------
    (int, int) or None
        None if the object never comes within range of a sensor.

    Raises
    ------
    ValueError
        If a part is already within range at t = 0 (the start position is too short).
    """
    s_idx, _, rel, _, reach, *_ = _pairs(obj, layout, motion, model, reach_from)
    if s_idx.size == 0:
        return None
    v, dt = motion.speed, model.dt
    t_lo = (rel - reach).min() / v
    if t_lo <= 0:
        raise ValueError(f"{obj.type}: start position {motion.start_position} m puts a part "
                         f"in range at t = 0; it needs at least "
                         f"{motion.start_position - t_lo * v:.1f} m")
    return math.ceil(t_lo / dt - 1e-9), math.floor((rel + reach).max() / v / dt + 1e-9)


def noise(rng: np.random.Generator, n_steps: int, n_sensors: int) -> np.ndarray:
    """Standard normal noise for the time window, (n_steps, n_sensors) float32."""
    return rng.standard_normal((n_steps, n_sensors), dtype=np.float32)


def _trim(active: np.ndarray) -> np.ndarray:
    rows = np.flatnonzero(active.any(axis=1))
    if rows.size == 0:
        return np.zeros((0, active.shape[1]), dtype=bool)
    return active[rows[0]:rows[-1] + 1]


def _spans(obj: ObjectType, layout: Layout, motion: Motion, model: SensorModel,
           k_lo: int, k_hi: int, reach_from: ObjectType | None = None):
    """Every (sensor, part) pair within range laterally and the time steps [first, last]
    within [k_lo, k_hi] in which it may be within range."""
    s_idx, p_idx, rel, dy, reach, half, height, moment, lateral, ranges = _pairs(
        obj, layout, motion, model, reach_from)
    step = motion.speed * model.dt                      # metres per time step
    first = np.maximum(np.ceil((rel - reach) / step - 1e-9).astype(np.int64), k_lo)
    last = np.minimum(np.floor((rel + reach) / step + 1e-9).astype(np.int64), k_hi)
    return s_idx, p_idx, rel, dy, half, height, moment, lateral, ranges, step, first, last


def _steps(obj: ObjectType, layout: Layout, motion: Motion, model: SensorModel,
           k_lo: int, k_hi: int):
    """Every (sensor, part, time step) within range over [k_lo, k_hi]: the pair arrays
    and, per contribution, its pair, step and horizontal distance to the part (m)."""
    s_idx, p_idx, rel, dy, half, height, moment, _, _, step, first, last = _spans(
        obj, layout, motion, model, k_lo, k_hi)
    count = np.maximum(last - first + 1, 0)
    pair = np.repeat(np.arange(s_idx.size), count)
    k = first[pair] + (np.arange(pair.size) - np.repeat(np.cumsum(count) - count, count))
    dx = np.maximum(np.abs(rel[pair] - step * k) - half[p_idx[pair], 0], 0.0)
    return (s_idx, p_idx, height, moment), pair, k, np.sqrt(dx * dx + dy[pair] ** 2)


@numba.njit(cache=True, nogil=True)
def _dipole_sums(s_idx, p_idx, rel, lateral, first, last, height, moment, ranges, step,
                 burial, z0, b, k_lo, out, seen):
    """Add the field of every dipole within range, pair by pair and step by step (the
    compiled body of :func:`_field`)."""
    scale = 0.5 * z0 ** 3
    for q in range(s_idx.size):
        j, p = s_idx[q], p_idx[q]
        rz = -(burial + height[p])
        ly = lateral[q]
        limit = (ranges[p] + EDGE_M) ** 2
        for k in range(first[q], last[q] + 1):
            rx = rel[q] - step * k
            h2 = rx * rx + ly * ly
            if h2 > limit:
                continue
            r2 = h2 + rz * rz
            w = scale * moment[p] / (r2 * math.sqrt(r2))
            row = k - k_lo
            seen[row, j] = True
            for i in range(b.shape[0]):
                br = 3.0 * (b[i, 0] * rx + b[i, 1] * ly + b[i, 2] * rz) / r2
                out[i, row, j, 0] += w * (br * rx - b[i, 0])
                out[i, row, j, 1] += w * (br * ly - b[i, 1])
                out[i, row, j, 2] += w * (br * rz - b[i, 2])


def _signal(obj: ObjectType, layout: Layout, motion: Motion, model: SensorModel,
            k_lo: int, k_hi: int) -> tuple[np.ndarray, np.ndarray]:
    """Signal (n_steps, n_sensors) over time steps [k_lo, k_hi] and where a part is in
    range (the fast path)."""
    if model.earth_field is not None:
        f, in_range = _field(obj, layout, motion, model, k_lo, k_hi,
                             field_direction(*model.earth_field)[None])
        v = f[0]
        # the components written out: numpy's reduction over an axis of 3 costs 5 times
        # more, and sums them in the same order
        return np.sqrt(v[..., 0] ** 2 + v[..., 1] ** 2 + v[..., 2] ** 2), in_range
    n_steps, n_sensors = k_hi - k_lo + 1, layout.n_sensors
    (s_idx, p_idx, height, moment), pair, k, d = _steps(obj, layout, motion, model, k_lo, k_hi)
    contrib = model.response(d, height[p_idx[pair]], moment[p_idx[pair]])
    cell = (k - k_lo) * n_sensors + s_idx[pair]
    size = n_steps * n_sensors
    sig = np.bincount(cell, weights=contrib, minlength=size).reshape(n_steps, n_sensors)
    in_range = np.bincount(cell, weights=contrib > 0, minlength=size).reshape(sig.shape) > 0
    return sig, in_range


def _field(obj: ObjectType, layout: Layout, motion: Motion, model: SensorModel,
           k_lo: int, k_hi: int, directions: np.ndarray,
           reach_from: ObjectType | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The vector model's field over time steps [k_lo, k_hi] for moments along each of
    ``directions`` ((n_dir, 3) field-frame vectors), in the unit of the signal.

    Returns
    -------
    field : (n_dir, n_steps, n_sensors, 3), body-frame components (their magnitude is
        the frame's)
    in_range : (n_steps, n_sensors) bool
    """
    n_steps, n_sensors = k_hi - k_lo + 1, layout.n_sensors
    s_idx, p_idx, rel, _, _, height, moment, lateral, ranges, step, first, last = _spans(
        obj, layout, motion, model, k_lo, k_hi, reach_from)
    th = motion.heading
    to_body = np.array([[math.cos(th), math.sin(th), 0.0],
                        [-math.sin(th), math.cos(th), 0.0], [0.0, 0.0, 1.0]])
    b = np.ascontiguousarray(np.asarray(directions, dtype=float) @ to_body.T)   # (n_dir, 3)
    out = np.zeros((len(b), n_steps, n_sensors, 3))
    seen = np.zeros((n_steps, n_sensors), dtype=bool)
    _dipole_sums(s_idx.astype(np.int64), p_idx.astype(np.int64), rel, lateral, first, last,
                 height.astype(float), moment.astype(float), ranges, float(step),
                 float(model.burial_depth), float(model.z0), b, int(k_lo), out, seen)
    return out, seen


def _activated(sig: np.ndarray, in_range: np.ndarray, model: SensorModel,
               rng: np.random.Generator, levels_nT: tuple[float, ...]) -> np.ndarray:
    """The activation matrix of a signal: the threshold model, or the detection emulation
    when the sensor model has a reporting model (the fast path)."""
    n_steps, n_sensors = sig.shape
    if model.reporting is not None:
        eps = emulation.noise(rng, n_steps, n_sensors, model.reporting)
        return emulation.emulate(sig, eps, model.reporting, levels_nT)
    if levels_nT:
        raise ValueError("levels_nT need a sensor model with a reporting section (nT)")
    eps = noise(rng, n_steps, n_sensors).astype(np.float64)   # the literal sums in float64
    tau = model.threshold
    return _trim(np.where(in_range, sig + model.noise_level * tau * eps, 0.0) >= tau)


def simulate(obj: ObjectType, layout: Layout, motion: Motion, model: SensorModel,
             rng: np.random.Generator, levels_nT: tuple[float, ...] = ()) -> np.ndarray:
    """The activation matrix B(D_S) of one hypothesis.

    Parameters
    ----------
    obj : ObjectType
    layout : Layout
    motion : Motion
    model : SensorModel
    rng : numpy.random.Generator
        Source of the noise (one draw of :func:`noise`, or of
        :func:`cavebank.forward.emulation.noise` with a reporting model, over the window).
    levels_nT : thresholds of a thermometer-coded matrix (:mod:`cavebank.levels`), nT;
        only with a reporting model

    Returns
    -------
    np.ndarray
        bool (n_rows, n_sensors x (1 + len(levels_nT))), rows from the first to the last
        activated time step (0 rows if nothing is activated).
    """
    win = window(obj, layout, motion, model)
    if win is None:
        return np.zeros((0, layout.n_sensors * (1 + len(levels_nT))), dtype=bool)
    sig, in_range = _signal(obj, layout, motion, model, *win)
    return _activated(sig, in_range, model, rng, levels_nT)


def simulate_literal(obj: ObjectType, layout: Layout, motion: Motion, model: SensorModel,
                     rng: np.random.Generator) -> np.ndarray:
    """Reference forward model: shapely distance per time step, sensor and part.

    Moves each part's polygon to its world position at every step of the window and
    measures ``Point(sensor).distance(polygon)``; same signal, noise and threshold (or
    :func:`cavebank.forward.emulation.emulate_literal`) as :func:`simulate`, which must
    equal it.
    """
    win = window(obj, layout, motion, model)
    if win is None:
        return np.zeros((0, layout.n_sensors), dtype=bool)
    steps = range(win[0], win[1] + 1)
    if model.earth_field is not None:
        sig = _vector_literal(obj, layout, motion, model, steps)
        eps = emulation.noise(rng, len(steps), layout.n_sensors, model.reporting)
        return emulation.emulate_literal(sig, eps, model.reporting)
    th = motion.heading
    body = [rotate(p.polygon, th, origin=(0, 0), use_radians=True) for p in obj.parts]
    points = [Point(x, y) for x, y in layout.xy]
    sig = np.zeros((len(steps), layout.n_sensors))
    seen = np.zeros(sig.shape, dtype=bool)
    for row, k in enumerate(steps):
        along = motion.speed * model.dt * k - motion.start_position
        cx, cy = along * math.cos(th), motion.offset + along * math.sin(th)
        world = [translate(b, cx, cy) for b in body]
        for j, pt in enumerate(points):
            for part, poly in zip(obj.parts, world, strict=True):
                d = pt.distance(poly)
                if d <= model.detection_range + EDGE_M:
                    seen[row, j] = True
                    zz = model.burial_depth + part.height_m
                    r2 = d * d + zz ** 2
                    r3 = (model.z0 / math.sqrt(r2)) ** 3
                    if model.reporting is not None:
                        r3 = r3 * (math.sqrt(1 + 3 * zz ** 2 / r2) / 2)
                    sig[row, j] += part.moment * r3
    if model.reporting is not None:
        eps = emulation.noise(rng, len(steps), layout.n_sensors, model.reporting)
        return emulation.emulate_literal(sig, eps, model.reporting)
    eps = noise(rng, len(steps), layout.n_sensors)
    tau = model.threshold
    out = np.zeros(sig.shape, dtype=bool)
    for row in range(sig.shape[0]):
        for j in range(sig.shape[1]):
            if seen[row, j]:
                noisy = float(sig[row, j]) + model.noise_level * tau * float(eps[row, j])
                out[row, j] = noisy >= tau
    return _trim(out)


def _vector_literal(obj: ObjectType, layout: Layout, motion: Motion, model: SensorModel,
                    steps: range) -> np.ndarray:
    """Reference of the vector model's signal: every point dipole moved to its world
    position by shapely per time step, its field (field frame) added per sensor within
    the detection range, the magnitude taken."""
    th = motion.heading
    b = field_direction(*model.earth_field)
    dipoles = [(Point(x, y), part) for part in obj.parts
               for x, y in (part.points or (part.polygon.centroid.coords[0],))]
    body = [(rotate(pt, th, origin=(0, 0), use_radians=True), part) for pt, part in dipoles]
    sig = np.zeros((len(steps), layout.n_sensors))
    for row, k in enumerate(steps):
        along = motion.speed * model.dt * k - motion.start_position
        cx, cy = along * math.cos(th), motion.offset + along * math.sin(th)
        world = [(translate(pt, cx, cy), part) for pt, part in body]
        for j, (sx, sy) in enumerate(layout.xy):
            total = np.zeros(3)
            for pt, part in world:
                n = len(part.points) or 1
                if math.hypot(sx - pt.x, sy - pt.y) > float(reach(model, part.moment / n)) \
                        + EDGE_M:
                    continue
                r = np.array([sx - pt.x, sy - pt.y, -(model.burial_depth + part.height_m)])
                d = math.sqrt(float(r @ r))
                total += part.moment / n * (3.0 * float(b @ r) * r / d ** 5 - b / d ** 3)
            sig[row, j] = 0.5 * model.z0 ** 3 * math.sqrt(float(total @ total))
    return sig


def simulate_deviation(obj: ObjectType, layout: Layout, motion: Motion, model: SensorModel,
                       rng: np.random.Generator) -> np.ndarray:
    """The held deviation |s| (nT) of every activated cell of B(D_S), 0 elsewhere: the
    simulated side of the ``signal`` score (:mod:`cavebank.overlap`). Its nonzero
    cells are :func:`simulate`'s ones from the same ``rng`` state.

    Raises
    ------
    ValueError
        If the sensor model has no reporting model (the deviation is in nT).
    """
    if model.reporting is None:
        raise ValueError("simulate_deviation needs a sensor model with a reporting section")
    win = window(obj, layout, motion, model)
    if win is None:
        return np.zeros((0, layout.n_sensors))
    sig, _ = _signal(obj, layout, motion, model, *win)
    eps = emulation.noise(rng, *sig.shape, model.reporting)
    return emulation.emulate_deviation(sig, eps, model.reporting)


def simulate_with_deviation(obj: ObjectType, layout: Layout, motion: Motion,
                            model: SensorModel, rng: np.random.Generator
                            ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`simulate` and :func:`simulate_deviation` from one signal and one emulation
    (what the bank stores): B(D_S) and the held deviation (nT) of its cells, equal to
    the two called apart from the same ``rng`` state.

    Raises
    ------
    ValueError
        If the sensor model has no reporting model.
    """
    if model.reporting is None:
        raise ValueError("simulate_with_deviation needs a sensor model with a reporting "
                         "section")
    win = window(obj, layout, motion, model)
    if win is None:
        return (np.zeros((0, layout.n_sensors), dtype=bool), np.zeros((0, layout.n_sensors)))
    sig, _ = _signal(obj, layout, motion, model, *win)
    eps = emulation.noise(rng, *sig.shape, model.reporting)
    return emulation.emulate_with_deviation(sig, eps, model.reporting)


def unit_signal(obj: ObjectType, layout: Layout, motion: Motion, model: SensorModel
                ) -> tuple[int, np.ndarray]:
    """The forward model's noiseless signal of ``obj`` over its window (the unit: a gear
    part of moment 1 right above a sensor; times the reporting model's ``nT_per_unit``
    it is the field in nT).

    Returns
    -------
    k_lo : the window's first time step (``motion``'s t = 0 at step 0)
    signal : float (n_steps, n_sensors); (0, n_sensors) if no part comes within range
    """
    win = window(obj, layout, motion, model)
    if win is None:
        return 0, np.zeros((0, layout.n_sensors))
    return win[0], _signal(obj, layout, motion, model, *win)[0]


def unit_field(obj: ObjectType, layout: Layout, motion: Motion, model: SensorModel,
               reach_from: ObjectType | None = None) -> tuple[int, np.ndarray]:
    """The vector model's noiseless field of ``obj`` over its window for moments along
    each axis of the field frame: the field of any Earth-field direction b is
    ``sum_j b_j field[j]``, its magnitude :func:`unit_signal`'s signal (the dipole field
    is linear in the moment). ``reach_from``: an object of the same parts whose moments
    set how far each is evaluated (:func:`reach`; the calibration's unit moments would
    cut a large engine off too near).

    Returns
    -------
    k_lo : the window's first time step
    field : float (3, n_steps, n_sensors, 3), body-frame components; (3, 0, n_sensors, 3)
        if no part comes within range

    Raises
    ------
    ValueError
        If the sensor model has no Earth field (the scalar model).
    """
    if model.earth_field is None:
        raise ValueError("unit_field needs the vector model (a sensor model with earth_field)")
    win = window(obj, layout, motion, model, reach_from)
    if win is None:
        return 0, np.zeros((3, 0, layout.n_sensors, 3))
    return win[0], _field(obj, layout, motion, model, *win, np.eye(3), reach_from)[0]
