"""The motion vector of an event: direction, speed, angle, each possibly unknown.

From the along-line sensors: the onset (first activation) of each sensor moves with the
object's front, so a robust (Theil-Sen) line through onset time against x gives the
velocity along the guiding line: its sign is the direction, its size the speed.

The angle comes from where the nose gear passes each along-line sensor. At its closest
approach a dipole at height h above the sensor and lateral distance rho, with a moment
along the (steep) Earth field, gives a field whose lateral and vertical deviations have
the ratio k = B_y / B_z = 3 h rho / (2 h^2 - rho^2) (from B = mu0/4pi (3 (m.r) r - m) / r^3
with m nearly vertical), so rho = 4 h k / (3 + sqrt(9 + 8 k^2)). The lateral
path y(x) = offset + x tan(angle) of the nose gear is then a Theil-Sen line through the
sensors' y + rho against x, whatever the direction. Fits that are too weak leave a
component unknown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import kendalltau, theilslopes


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


def lateral_from_ratio(k: np.ndarray, height_m: float) -> np.ndarray:
    """rho (m): lateral position of a dipole relative to the sensor from k = B_y / B_z.

    The root of k rho^2 + 3 h rho - 2 k h^2 = 0 near 0 (valid for |rho| < sqrt(2) h).
    """
    k = np.asarray(k, dtype=float)
    # (sqrt(9 h^2 + 8 k^2 h^2) - 3 h) / (2 k), rationalised: exact at k = 0, no cancellation
    return 4 * height_m * k / (np.sqrt(9 + 8 * k * k) + 3)


def estimate_motion(along_x: np.ndarray, along_onset_s: np.ndarray,
                    along_lateral_m: np.ndarray, cfg: dict) -> MotionEstimate:
    """Estimate the motion vector of one event.

    Parameters
    ----------
    along_x : x (m) of the along-line sensors activated in the event
    along_onset_s : their first activation, seconds
    along_lateral_m : the lateral position (m) of what passed closest to each of them
        (NaN where not known)
    cfg : dict
        The ``motion`` section of ``catalog/inverse.yaml``.
    """
    if along_x.size < cfg["min_along_sensors"] or np.ptp(along_onset_s) <= 0:
        return UNKNOWN
    tau = kendalltau(along_onset_s, along_x).statistic
    if not math.isfinite(tau) or abs(tau) < cfg["min_kendall_tau"]:
        return UNKNOWN
    slope = theilslopes(along_x, along_onset_s).slope          # m/s along x
    direction = 1 if slope > 0 else -1
    speed = abs(float(slope))
    angle = math.nan
    ok = np.isfinite(along_lateral_m)
    if ok.sum() >= cfg["min_along_sensors"] and np.ptp(along_x[ok]) > 0:
        fit = theilslopes(along_lateral_m[ok], along_x[ok], alpha=0.95)
        lo, hi = math.degrees(math.atan(fit.low_slope)), math.degrees(math.atan(fit.high_slope))
        if hi - lo <= cfg["max_angle_ci_deg"]:
            angle = math.degrees(math.atan(fit.slope))
    return MotionEstimate(direction, speed, angle)
