"""The historical world: realistic three-axis magnetometer readings of a day of traffic.

Physically richer than the forward model (cavebank.forward.simulate), on purpose: every wheel,
engine and stretch of fuselage (or vehicle chassis) is a point dipole whose moment is
induced by the Earth's field, varies per airframe and carries a permanent part; each
sensor, buried at a depth, measures the vector sum of the Earth's field and the dipole
fields (falling off as 1/r^3) through its own gain, offset and orientation errors, with a
temperature drift, white noise and spikes; it samples at ``sample_hz`` while something is
near and reports, over a lossy radio, only when its reading moved beyond a deadband from
the last report or a heartbeat is due, with its own clock error and jitter.

Units: metres, seconds, nT, A m^2. Frames: x along the guiding line, y to its left, z up.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from cavebank import versioning
from cavebank.errors import CatalogError
from cavebank.readings.archive import UNKNOWN_TYPE
from cavebank.scene.field import Layout
from cavebank.scene.objects import CATALOG, ObjectType, load_objects
from cavebank.settings import WorldSettings, load
from cavebank.world import VERSION
from cavebank.world.geometry import TYRES, type_geometry
from cavebank.world.traffic import Movement, schedule_day, type_weights

MU0_4PI_NT = 100.0  # mu0 / 4 pi in nT m^3 / (A m^2)
_SECTIONS = ("traffic", "magnetics", "geometry", "sensors")


@dataclass(frozen=True)
class World:
    """A world configuration (``catalog/worlds/NAME.yaml``).

    Attributes
    ----------
    name, layout : str
    start_date : datetime.date
    days : int
    seed : int
    traffic, magnetics, geometry, sensors : dict
        The knobs of each model.
    path : str
        The file it was read from.
    """

    name: str
    layout: str
    start_date: dt.date
    days: int
    seed: int
    traffic: dict
    magnetics: dict
    geometry: dict
    sensors: dict
    path: str

    def day(self, index: int) -> dt.date:
        """The date of day ``index``."""
        return self.start_date + dt.timedelta(days=index)

    def fingerprint(self) -> str:
        """What makes a day (:mod:`cavebank.versioning`): the world stage's version, the
        configuration less its span (``days``, so that a longer span appends to an
        archive) and the catalog it draws its objects from. A geometry that holds no
        draw (``held`` empty, the default) reads as one written before ``held`` was."""
        doc = {k: getattr(self, k) for k in ("name", "layout", "seed", *_SECTIONS)}
        if not self.geometry["drawn"]["held"]:   # holding no draw is the world it was
            drawn = {k: v for k, v in self.geometry["drawn"].items() if k != "held"}
            doc["geometry"] = {**self.geometry, "drawn": drawn}
        doc["start_date"] = self.start_date.isoformat()
        catalog = hashlib.sha256(b"".join(f.read_bytes() for f in (
            CATALOG / "aircraft.csv", CATALOG / "vehicles.csv", TYRES))).hexdigest()
        return versioning.fingerprint("world", VERSION, doc, {"catalog": catalog})


def load_world(path: str | Path) -> World:
    """Read a world YAML (``base: OTHER.yaml`` inherits and overrides another), validated
    by :class:`cavebank.settings.WorldSettings`; its three sections are kept as the
    validated mappings.

    Raises
    ------
    CatalogError
        Naming the file and the key that is unknown, missing or wrong.
    """
    w = load(path, WorldSettings)
    try:
        type_weights(load_objects(), w.traffic.model_dump())
    except ValueError as err:
        key, _, reason = str(err).partition(": ")
        raise CatalogError(str(path), "traffic", key, reason) from None
    return World(w.name, w.layout, w.start_date, w.days, w.seed, w.traffic.model_dump(),
                 w.magnetics.model_dump(), w.geometry.model_dump(), w.sensors.model_dump(),
                 str(path))


# --- sensors ---------------------------------------------------------------------------

@dataclass(frozen=True)
class SensorErrors:
    """Fixed errors of each sensor (drawn once per world).

    Attributes
    ----------
    gain : (S, 3) per-axis gain
    offset : (S, 3) nT
    rotation : (S, 3, 3) field frame to sensor frame
    drift : (S, 3) nT per kelvin
    phase : (S,) s, the sensor's sampling phase
    depth : (S,) m, the sensor's own burial depth
    """

    gain: np.ndarray
    offset: np.ndarray
    rotation: np.ndarray
    drift: np.ndarray
    phase: np.ndarray
    depth: np.ndarray


def _rotation(angles: np.ndarray) -> np.ndarray:
    """Rotation matrices from small (roll, pitch, yaw) angles in radians, (S, 3, 3)."""
    r, p, y = angles.T
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    m = np.empty((len(r), 3, 3))
    m[:, 0] = np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=1)
    m[:, 1] = np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=1)
    m[:, 2] = np.stack([-sp, cp * sr, cp * cr], axis=1)
    return m


def sensor_errors(world: World, n_sensors: int) -> SensorErrors:
    """Draw every sensor's gain, offset, orientation, drift, phase and burial depth from
    the world seed (the depth is the nominal one plus a construction tolerance, at least
    5 cm)."""
    c = world.sensors
    rng = np.random.default_rng([world.seed, 0])
    lo, hi = c["drift_nT_per_K"]
    direction = rng.normal(size=(n_sensors, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return SensorErrors(
        gain=1.0 + rng.normal(0.0, c["gain_sd"], (n_sensors, 3)),
        offset=rng.normal(0.0, c["offset_sd_nT"], (n_sensors, 3)),
        rotation=_rotation(np.radians(rng.normal(0.0, c["orientation_sd_deg"], (n_sensors, 3)))),
        drift=direction * rng.uniform(lo, hi, (n_sensors, 1)),
        phase=rng.uniform(0.0, 1.0 / c["sample_hz"], n_sensors),
        depth=np.maximum(c["burial_depth_m"] + rng.normal(0.0, c["burial_depth_sd_m"], n_sensors),
                         0.05))


def to_sensor_frame(field_nT: np.ndarray, errors: SensorErrors) -> np.ndarray:
    """A field-frame vector per sensor, (..., S, 3), in each sensor's (rotated) frame."""
    return np.matmul(field_nT[..., None, :], errors.rotation)[..., 0, :]


def measure(field_nT: np.ndarray, errors: SensorErrors, temperature_K: np.ndarray) -> np.ndarray:
    """What the sensors read of a true field: gain (R^T B) + offset + drift dT.

    Parameters
    ----------
    field_nT : (..., S, 3) true field at the sensors, field frame
    errors : SensorErrors
    temperature_K : (...) temperature anomaly, broadcast over sensors
    """
    return (errors.gain * to_sensor_frame(field_nT, errors) + errors.offset
            + errors.drift * np.asarray(temperature_K)[..., None, None])


def temperature_anomaly(world: World, day_index: int, seconds: np.ndarray) -> np.ndarray:
    """Surface temperature anomaly (K): a seasonal and a diurnal cosine."""
    c = world.sensors
    doy = world.day(day_index).timetuple().tm_yday + seconds / 86400.0
    return (c["seasonal_amplitude_K"] * np.cos(2 * np.pi * (doy - 196.0) / 365.25)
            + c["diurnal_amplitude_K"] * np.cos(2 * np.pi * (seconds / 3600.0 - 15.0) / 24.0))


# --- objects as dipoles ----------------------------------------------------------------

def dipole_field(r: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Field (nT) of point dipoles m (A m^2) at offsets r (m) from them, (..., 3)."""
    d = np.linalg.norm(r, axis=-1, keepdims=True)
    rhat = r / d
    return MU0_4PI_NT * (3.0 * np.sum(m * rhat, axis=-1, keepdims=True) * rhat - m) / d ** 3


def dipoles(obj: ObjectType, world: World, rng: np.random.Generator
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One airframe's dipoles in the body frame (x forward of the main gear, y left, z up):
    the wheels and engines of its type's world geometry (:mod:`.geometry`), the fuselage
    (or a vehicle's chassis) as a line of dipoles, and this airframe's own spread.

    Returns
    -------
    position : (D, 3) m
    induced : (D,) A m^2, magnitude of the moment induced along the Earth's field
    permanent : (D, 3) A m^2, body-frame permanent moment (turns with the heading)
    """
    mag, rec = world.magnetics, obj.record
    g = type_geometry(obj, world.geometry, mag, world.seed)
    z_wheel = float(g.wheels[:, 2].max())
    if obj.kind == "vehicle":
        per_m, z_body = mag["vehicle_chassis_Am2_per_m"], z_wheel + 0.3
    else:
        per_m, z_body = mag["fuselage_moment_Am2_per_m"], mag["fuselage_height_m"]
    front = float(rec["cockpit_to_main_gear_m"])
    rear = front - float(rec["length_m"])
    n_body = max(2, int(round((front - rear) / 2.0)))
    body = np.column_stack([np.linspace(rear, front, n_body), np.zeros(n_body),
                            np.full(n_body, z_body)])
    position = np.vstack([g.wheels, body, g.engines])
    moment = np.concatenate([g.wheel_moment, np.full(n_body, per_m * (front - rear) / n_body),
                             g.engine_moment])
    induced = moment * math.exp(rng.normal(0.0, mag["airframe_variation_sd"]))
    induced *= np.exp(rng.normal(0.0, mag["airframe_variation_sd"] / 2, len(induced)))
    perm_dir = rng.normal(size=(len(induced), 3))
    perm_dir /= np.linalg.norm(perm_dir, axis=1, keepdims=True)
    permanent = perm_dir * (mag["permanent_share"] * induced)[:, None]
    return position, induced, permanent


# --- motion ----------------------------------------------------------------------------

def kinematics(m: Movement, s_start: float, s_end: float, step: float = 0.05
               ) -> tuple[np.ndarray, np.ndarray]:
    """Time (s after midnight) and track position (m, 0 at the crossing) of a movement.

    Constant acceleration ``m.accel`` (speed kept in [0.5, 15] m/s), or a stop at
    ``m.stop_at``: braking at 1.0 m/s^2, ``m.stop_s`` at rest, accelerating at 0.5 m/s^2
    back to the speed. Times are shifted so that s = 0 at ``m.t_cross``.
    """
    v_min, v_max, brake, pull = 0.5, 15.0, 1.0, 0.5
    v = math.sqrt(max(m.speed ** 2 - 2 * m.accel * (0.0 - s_start), v_min ** 2))
    t, s = 0.0, s_start
    ts, ss = [t], [s]
    waited, stopped = 0.0, m.stop_at is None
    while s < s_end:
        if not stopped:
            if v <= 1e-3 and waited < m.stop_s:
                waited += step
                t += step
                ts.append(t)
                ss.append(s)
                continue
            if waited >= m.stop_s > 0:
                stopped = True
            elif m.stop_at - s <= v * v / (2 * brake) + 1e-9:
                v = max(v - brake * step, 0.0)
                if v == 0.0:
                    t += step
                    ts.append(t)
                    ss.append(s)
                    continue
        if stopped and m.stop_at is not None and v < m.speed:
            v = min(v + pull * step, m.speed)
        elif m.stop_at is None:
            v = min(max(v + m.accel * step, v_min), v_max)
        s += v * step
        t += step
        ts.append(t)
        ss.append(s)
    ts_a, ss_a = np.array(ts), np.array(ss)
    i = int(np.searchsorted(ss_a, 0.0))
    t0 = ts_a[i - 1] + (0.0 - ss_a[i - 1]) / (ss_a[i] - ss_a[i - 1]) * (ts_a[i] - ts_a[i - 1]) \
        if 0 < i < len(ss_a) else 0.0
    return ts_a - t0 + m.t_cross, ss_a


def speed_at_crossing(t: np.ndarray, s: np.ndarray) -> float:
    """Speed (m/s) where the track position passes 0."""
    i = int(np.clip(np.searchsorted(s, 0.0), 1, len(s) - 1))
    return float((s[i] - s[i - 1]) / (t[i] - t[i - 1]))


# --- a day -----------------------------------------------------------------------------

@dataclass(frozen=True)
class DayReadings:
    """The sparse readings of one day, sorted by time.

    Attributes
    ----------
    time : (N,) int64, ns since the Unix epoch (UTC), as the sensors stamped them
    sensor : (N,) int16, index into the layout
    xyz : (N, 3) float64, nT, in each sensor's own frame
    """

    time: np.ndarray
    sensor: np.ndarray
    xyz: np.ndarray


def _object_dipoles(m: Movement, objects: dict[str, ObjectType], world: World,
                    rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    pos, ind, perm = dipoles(objects[m.object_type], world, rng)
    if m.towed_by:
        tug_pos, tug_ind, tug_perm = dipoles(objects[m.towed_by], world, rng)
        ahead = float(objects[m.object_type].record["wheelbase_m"]) + world.traffic["tow_bar_m"]
        pos = np.vstack([pos, tug_pos + np.array([ahead, 0.0, 0.0])])
        ind, perm = np.concatenate([ind, tug_ind]), np.vstack([perm, tug_perm])
    return pos, ind, perm


def movement_field(m: Movement, pos: np.ndarray, induced: np.ndarray, permanent: np.ndarray,
                    layout: Layout, world: World, errors: SensorErrors, cutoff_nT: float = 5.0
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The window (16 Hz steps) of one movement and the dipole field it adds there.

    Returns
    -------
    ticks : (K,) int, sample ticks (``sample_hz`` per second after midnight)
    field : (K, S, 3) nT added to the Earth's field, field frame
    t_table, s_table : kinematics of the movement
    """
    c = world.sensors
    theta = math.radians(m.angle) + (0.0 if m.direction > 0 else math.pi)
    e, n = np.array([math.cos(theta), math.sin(theta)]), np.array([-math.sin(theta),
                                                                   math.cos(theta)])
    rel = layout.xy - np.array([0.0, m.offset])
    u_s, w_s = rel @ e, rel @ n                              # sensors in the track frame
    reach = np.cbrt(2 * MU0_4PI_NT * induced * (1 + world.magnetics["permanent_share"])
                    / cutoff_nT)                             # beyond this a dipole is < cutoff
    margin = reach.max()
    t_tab, s_tab = kinematics(m, u_s.min() - pos[:, 0].max() - margin,
                              u_s.max() - pos[:, 0].min() + margin)
    hz = c["sample_hz"]
    # sampling stays 1 s clear of midnight, so that no clock error stamps a reading
    # into the neighbouring day
    ticks = np.arange(max(math.ceil(t_tab[0] * hz), hz),
                      min(math.floor(t_tab[-1] * hz), (86400 - 1) * hz) + 1)
    steps = ticks / hz
    field = np.zeros((steps.size, layout.n_sensors, 3))
    if steps.size == 0:
        return ticks, field, t_tab, s_tab
    s_at = np.interp(steps[:, None] + errors.phase[None, :], t_tab, s_tab)   # (K, S)
    b_earth = np.asarray(world.magnetics["earth_field_nT"], dtype=float)
    b_hat = b_earth / np.linalg.norm(b_earth)
    rot = np.array([[e[0], n[0], 0.0], [e[1], n[1], 0.0], [0.0, 0.0, 1.0]])
    moments = induced[:, None] * b_hat[None, :] + permanent @ rot.T           # (D, 3)
    ks, ss, ds = [], [], []
    for s in range(layout.n_sensors):
        near = np.abs(w_s[s] - pos[:, 1]) <= reach
        if not near.any():
            continue
        d_idx = np.flatnonzero(near)
        a = u_s[s] - pos[d_idx, 0]               # track position at which dipole d is abeam
        lo = np.searchsorted(s_at[:, s], a - reach[d_idx], side="left")
        hi = np.searchsorted(s_at[:, s], a + reach[d_idx], side="right")
        cnt = hi - lo
        keep = cnt > 0
        if not keep.any():
            continue
        lo, cnt, d_idx = lo[keep], cnt[keep], d_idx[keep]
        k = np.repeat(lo, cnt) + (np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt))
        ks.append(k)
        ss.append(np.full(k.size, s))
        ds.append(np.repeat(d_idx, cnt))
    if not ks:
        return ticks, field, t_tab, s_tab
    k, s, d = np.concatenate(ks), np.concatenate(ss), np.concatenate(ds)
    along = s_at[k, s] + pos[d, 0]
    dipole_xy = np.array([0.0, m.offset]) + along[:, None] * e + pos[d, 1][:, None] * n
    r = np.column_stack([layout.xy[s] - dipole_xy, -errors.depth[s] - pos[d, 2]])
    b = dipole_field(r, moments[d])
    flat = k * layout.n_sensors + s
    for axis in range(3):
        field[..., axis] += np.bincount(flat, weights=b[:, axis],
                                        minlength=field.shape[0] * field.shape[1]
                                        ).reshape(field.shape[:2])
    return ticks, field, t_tab, s_tab


def _deadband_reports(values: np.ndarray, times: np.ndarray, deadband: float,
                      heartbeat: float, heartbeat_phase: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Steps and sensors at which a report is sent: every sensor at the first step, then
    when its reading moved more than ``deadband`` from its last report, or ``heartbeat``
    seconds passed since it (each sensor's heartbeat timer runs with its own phase)."""
    last = values[0].copy()
    t_last = times[0] - heartbeat_phase
    ks, ss = [np.zeros(values.shape[1], dtype=np.int64)], [np.arange(values.shape[1])]
    db2 = deadband * deadband
    for k in range(1, len(times)):
        diff = values[k] - last
        diff *= diff
        rep = np.flatnonzero((diff.sum(axis=1) > db2) | (times[k] - t_last >= heartbeat))
        if rep.size:
            last[rep] = values[k, rep]
            t_last[rep] = times[k]
            ks.append(np.full(rep.size, k))
            ss.append(rep)
    return np.concatenate(ks), np.concatenate(ss)


def generate_day(world: World, objects: dict[str, ObjectType], layout: Layout,
                 day_index: int) -> tuple[DayReadings, pd.DataFrame]:
    """Simulate the readings and the movement log of one day.

    Deterministic for (world, day_index). Each day starts with every sensor reporting
    (the archive holds days independently, so no state crosses midnight).

    Returns
    -------
    DayReadings
    pandas.DataFrame
        The movement log of the day (see :data:`cavebank.readings.archive.MOVEMENT_COLUMNS`).
    """
    c = world.sensors
    day = world.day(day_index)
    errors = sensor_errors(world, layout.n_sensors)
    moves = schedule_day(world.traffic, objects, day_index, day.weekday(), world.seed)
    windows, log = [], []
    for j, m in enumerate(moves):
        rng = np.random.default_rng([world.seed, day_index, 2, j])
        pos, ind, perm = _object_dipoles(m, objects, world, rng)
        steps, field, t_tab, s_tab = movement_field(m, pos, ind, perm, layout, world, errors)
        windows.append((steps, field))
        log.append(_log_row(m, objects[m.object_type], layout, pos, t_tab, s_tab, day))
    hz = c["sample_hz"]
    busy_ticks = np.unique(np.concatenate([w[0] for w in windows] or [np.zeros(0, int)]))
    quiet = np.arange(1.0, 86399.0, c["quiet_step_s"])
    busy = np.zeros(quiet.size, dtype=bool)
    for ticks, _ in windows:
        if ticks.size:
            busy |= (quiet >= ticks[0] / hz) & (quiet <= ticks[-1] / hz)
    times = np.concatenate([quiet[~busy], busy_ticks / hz])
    order = np.argsort(times, kind="stable")
    times = times[order]
    is_busy = order >= int((~busy).sum())
    errors_earth = to_sensor_frame(np.asarray(world.magnetics["earth_field_nT"], float),
                                   errors)                           # (S, 3), constant
    local = np.broadcast_to(errors_earth, (times.size, layout.n_sensors, 3)).copy()
    row_of_tick = np.flatnonzero(is_busy)                            # busy ticks in order
    for ticks, f in windows:                 # overlapping windows add up on shared ticks
        rows = row_of_tick[np.searchsorted(busy_ticks, ticks)]
        local[rows] += to_sensor_frame(f, errors)
    rng = np.random.default_rng([world.seed, day_index, 3])
    values = errors.gain * local + errors.offset \
        + errors.drift * temperature_anomaly(world, day_index, times)[:, None, None]
    del local
    values += rng.normal(0.0, c["noise_nT"], values.shape)
    n_spikes = rng.poisson(c["spike_rate_per_day"] * layout.n_sensors)
    sk, ssn = rng.integers(0, times.size, n_spikes), rng.integers(0, layout.n_sensors, n_spikes)
    sign = rng.choice([-1.0, 1.0], (n_spikes, 3))
    values[sk, ssn] += sign * rng.uniform(*c["spike_nT"], (n_spikes, 1)) * rng.dirichlet(
        np.ones(3), n_spikes) ** 0.5
    k, s = _deadband_reports(values, times, c["deadband_nT"], c["heartbeat_s"],
                             rng.uniform(0.0, c["heartbeat_s"], layout.n_sensors))
    sent = rng.random(k.size) >= c["packet_loss"]
    k, s = k[sent], s[sent]
    clock = rng.normal(0.0, c["clock_offset_sd_s"], layout.n_sensors)
    stamp = times[k] + errors.phase[s] + clock[s] + rng.normal(0.0, c["clock_jitter_s"], k.size)
    midnight = np.datetime64(day.isoformat(), "ns").astype(np.int64)
    t_ns = midnight + np.round(stamp * 1e9).astype(np.int64)
    o = np.lexsort((s, t_ns))
    readings = DayReadings(t_ns[o], s[o].astype(np.int16), values[k[o], s[o]])
    return readings, pd.DataFrame(log)


def _log_row(m: Movement, obj: ObjectType, layout: Layout, pos: np.ndarray, t_tab: np.ndarray,
             s_tab: np.ndarray, day: dt.date) -> dict:
    theta = math.radians(m.angle) + (0.0 if m.direction > 0 else math.pi)
    e = np.array([math.cos(theta), math.sin(theta)])
    u = (layout.xy - np.array([0.0, m.offset])) @ e
    # the front enters the field at the first sensor, the rear leaves it after the last
    t_enter = np.interp(u.min() - pos[:, 0].max(), s_tab, t_tab)
    t_exit = np.interp(u.max() - pos[:, 0].min(), s_tab, t_tab)
    midnight = pd.Timestamp(day.isoformat(), tz="UTC")
    known = m.label_known
    return {
        "movement_id": m.movement_id,
        "t_enter": midnight + pd.to_timedelta(float(t_enter), "s"),
        "t_exit": midnight + pd.to_timedelta(float(t_exit), "s"),
        "object": m.object_type if known else UNKNOWN_TYPE,
        "kind": obj.kind, "towed_by": m.towed_by,
        "arc": obj.arc if known and obj.kind == "aircraft" else None,
        "cat17": obj.cat17 if known and obj.kind == "aircraft" else None,
        "direction": m.direction, "speed": speed_at_crossing(t_tab, s_tab),
        "angle": m.angle, "offset": m.offset, "stopped": m.stop_at is not None,
    }
