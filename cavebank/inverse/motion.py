"""The motion vector of an event: direction, speed, angle, each possibly unknown.

Direction and speed: the onset (first activation) of each along-line sensor moves with
the object's front, so a robust (Theil-Sen) line through onset time against x gives the
velocity along the guiding line: its sign is the direction, its size the speed.

Angle: the lateral path y(x) = a + x tan(angle) of the nose gear (it lies on the track
line whatever the direction) is a robust line through the lateral position
rho(x) of the nose gear relative to each along-line sensor (y = 0), found from the
field of the nose gear's pass over that sensor:

* The pass. Each sensor's nose pass is its strongest reading within ``pass_search_m``
  of travel after its onset (the main gear follows a wheelbase later); the field there
  is integrated, holding each report until the next (the sensors report on a deadband),
  over ``pass_window_m`` of travel either side, giving (Y, Z) = integral (B_y, B_z) dx.
* The field shape. A dipole of moment m at height h above the sensor, at lateral rho,
  passing along x (a = along-track distance, d^2 = a^2 + rho^2 + h^2, s^2 = rho^2 + h^2),
  gives B = mu0/4pi (3 (m.r) r - m d^2) / d^5 with r = (-a, -rho, -h). Integrated over
  |a| <= L, the terms of the moment's along-track part m_x are odd in a and cancel, so
  with m_z the moment's vertical part (induced along the Earth's field: downward here)
  and u = L / sqrt(L^2 + s^2):

      Y = m_z 3 h rho I5,   Z = m_z (3 h^2 I5 - I3),
      I5 = 2 (u - u^3 / 3) / s^4,   I3 = 2 u / s^2.

  (L -> infinity: Y / Z = 2 h rho / (h^2 - rho^2) = tan(2 atan(rho / h)).) The phase
  phi = atan2(-Y, -Z) (the sign of m_z removed) is odd and increasing in rho over the
  whole range, with no fold at rho = sqrt(2) h where the single-sample ratio B_y / B_z of
  the closest approach changes sign (that ratio read a dipole 1.5 m to one side as 0.9 m
  to the other, and its cut at |rho| > 1.1 m dropped the ends of the line where the
  slope is measured: both pulled the angle toward 0).
* The nose gear of an airliner is a pair of wheels at rho +- delta (delta =
  ``nose_half_spacing_m``, 0.75 x the dual spacing / 2, about 0.3 m): its (Y, Z) are the
  sums of the two wheels'. A pair reads as a single wheel nearer the line (0.2 m -> 0.14
  m, 0.5 m -> 0.38 m with h = 0.8 m): ignoring it shrinks the slope by about 0.7.
  rho is the inverse of the pair's phase phi(rho), tabulated.
* The fit. a and tan(angle) from iteratively reweighted (Huber) least squares of rho
  against x, each sensor weighted by min(1, sqrt(Y^2 + Z^2) / ``weight_ref_nT_m``)
  (faint passes, far from the sensor or of the wrong wheel, weigh less). The angle is
  unknown where the 95 % interval, +- 1.96 standard errors of the slope, is wider than
  ``max_angle_ci_deg``, or fewer than ``min_along_sensors`` sensors have a rho.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.stats import kendalltau, theilslopes

from cavebank.settings import MotionRules

# the vertical part of the moment induced along the Earth's field points down (northern
# hemisphere, catalog/worlds/*.yaml: earth_field_nT z < 0); phase = atan2(s Y, s Z)
MOMENT_Z_SIGN = -1.0


@dataclass(frozen=True)
class MotionEstimate:
    """direction (+1, -1, 0 unknown), speed (m/s, NaN unknown), angle (degrees, NaN
    unknown)."""

    direction: int
    speed: float
    angle: float

    @property
    def known(self) -> bool:
        """Whether direction and speed are known."""
        return self.direction != 0 and math.isfinite(self.speed)


UNKNOWN = MotionEstimate(0, math.nan, math.nan)


def pass_phase(rho: np.ndarray, height_m: float, half_spacing_m: float,
               window_m: float) -> np.ndarray:
    """phi (rad) = atan2(-Y, -Z) of the pass of a nose gear (two wheels at rho +- delta)
    at lateral rho (m) over a sensor, (Y, Z) integrated over +- window_m of travel (see
    the module's docstring)."""
    rho = np.asarray(rho, dtype=float)
    y = z = 0.0
    for dy in ((0.0,) if half_spacing_m == 0 else (-half_spacing_m, half_spacing_m)):
        q = rho + dy
        s2 = q * q + height_m * height_m
        u = window_m / np.sqrt(window_m * window_m + s2)
        i5 = 2 * (u - u ** 3 / 3) / (s2 * s2)
        i3 = 2 * u / s2
        y = y + 3 * height_m * q * i5
        z = z + 3 * height_m * height_m * i5 - i3
    # the moment's z part carries the sign: (Y, Z) = m_z (y, z), phase = atan2(-Y, -Z)
    return np.arctan2(y, z)


@lru_cache(maxsize=16)
def _phase_table(height_m: float, half_spacing_m: float, window_m: float,
                 reach_m: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    rho = np.linspace(-reach_m, reach_m, 8001)
    phi = np.unwrap(pass_phase(rho, height_m, half_spacing_m, window_m))
    ok = np.concatenate([[True], np.diff(phi) > 0])   # increasing in rho (checked by tests)
    return phi[ok], rho[ok]


def lateral_from_phase(phase: np.ndarray, cfg: MotionRules) -> np.ndarray:
    """rho (m) of the nose gear from the phase of its pass (NaN beyond 4 m)."""
    phi, rho = _phase_table(float(cfg.dipole_height_m), float(cfg.nose_half_spacing_m),
                            float(cfg.pass_window_m))
    return np.interp(np.asarray(phase, dtype=float), phi, rho, left=np.nan, right=np.nan)


def pass_integral(t_s: np.ndarray, dev: np.ndarray, centre_s: float, half_s: float
                  ) -> np.ndarray:
    """integral of the deviation ``dev`` (N, k) over [centre - half, centre + half] s,
    each report (times ``t_s``, sorted) held until the next; before the first report the
    deviation is 0."""
    lo, hi = centre_s - half_s, centre_s + half_s
    i0 = max(int(np.searchsorted(t_s, lo, side="right")) - 1, 0)
    i1 = int(np.searchsorted(t_s, hi, side="right"))
    tt = np.clip(t_s[i0:i1], lo, hi)
    return (dev[i0:i1] * np.diff(np.append(tt, hi))[:, None]).sum(axis=0)


def velocity(along_x: np.ndarray, along_onset_s: np.ndarray, cfg: MotionRules) -> float:
    """Velocity along x (m/s) from the onsets, NaN where too weak (see the module)."""
    if along_x.size < cfg.min_along_sensors or np.ptp(along_onset_s) <= 0:
        return math.nan
    tau = kendalltau(along_onset_s, along_x).statistic
    if not math.isfinite(tau) or abs(tau) < cfg.min_kendall_tau:
        return math.nan
    return float(theilslopes(along_x, along_onset_s).slope)


def _huber_line(x: np.ndarray, y: np.ndarray, w: np.ndarray, iterations: int = 10
                ) -> tuple[float, float, float]:
    """Intercept, slope and the slope's standard error of a Huber IRLS line."""
    a = np.column_stack([np.ones(x.size), x])
    beta = np.linalg.lstsq(a * w[:, None], y * w, rcond=None)[0]
    ww, scale = w, 0.05
    for _ in range(iterations):
        r = y - a @ beta
        scale = max(1.4826 * float(np.median(np.abs(r))), 0.05)
        ww = w * np.minimum(1.0, 1.345 * scale / np.maximum(np.abs(r), 1e-12))
        beta = np.linalg.lstsq(a * ww[:, None], y * ww, rcond=None)[0]
    aw = a * ww[:, None]
    cov = np.linalg.pinv(aw.T @ a) * scale * scale
    return float(beta[0]), float(beta[1]), float(math.sqrt(max(cov[1, 1], 0.0)))


def estimate_motion(along_x: np.ndarray, along_onset_s: np.ndarray,
                    along_lateral_m: np.ndarray, cfg: MotionRules,
                    along_weight: np.ndarray | None = None) -> MotionEstimate:
    """Estimate the motion vector of one event.

    Parameters
    ----------
    along_x : x (m) of the along-line sensors activated in the event
    along_onset_s : their first activation, seconds
    along_lateral_m : the lateral position (m) of the nose gear where it passed each of
        them (NaN where not known)
    cfg : MotionRules
        The ``motion`` section of ``catalog/inverse.yaml``.
    along_weight : weight of each lateral position (default 1)
    """
    slope = velocity(along_x, along_onset_s, cfg)
    if not math.isfinite(slope):
        return UNKNOWN
    direction = 1 if slope > 0 else -1
    speed = abs(slope)
    angle = math.nan
    w = np.ones(along_x.size) if along_weight is None else np.asarray(along_weight, float)
    ok = np.isfinite(along_lateral_m) & (w > 0)
    if ok.sum() >= cfg.min_along_sensors and np.ptp(along_x[ok]) > 0:
        _, b, se = _huber_line(along_x[ok], along_lateral_m[ok], w[ok])
        lo, hi = math.degrees(math.atan(b - 1.96 * se)), math.degrees(math.atan(b + 1.96 * se))
        if hi - lo <= cfg.max_angle_ci_deg:
            angle = math.degrees(math.atan(b))
    return MotionEstimate(direction, speed, angle)
