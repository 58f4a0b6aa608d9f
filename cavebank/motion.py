"""The motion vector of an event: direction, speed, angle, each possibly unknown.

From the along-line sensors: the onset (first activation) of each sensor moves with the
object's front, so a robust (Theil-Sen) line through onset time against x gives the
velocity along the guiding line: its sign is the direction, its size the speed. From the
perpendicular line: a transverse line of the object (its main gear) crosses x = 0 at
t(y) = t_m + dir (y - offset) tan(angle) / v, so the Theil-Sen slope of each sensor's last
activation against y gives the angle. Fits that are too weak leave a component unknown.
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


def estimate_motion(along_x: np.ndarray, along_onset_s: np.ndarray, perp_y: np.ndarray,
                    perp_last_s: np.ndarray, cfg: dict) -> MotionEstimate:
    """Estimate the motion vector of one event.

    Parameters
    ----------
    along_x : x (m) of the along-line sensors activated in the event
    along_onset_s : their first activation, seconds
    perp_y : y (m) of the perpendicular-line sensors activated in the event
    perp_last_s : their last activation, seconds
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
    if perp_y.size >= cfg["min_perp_sensors"] and np.ptp(perp_y) > 0:
        fit = theilslopes(perp_last_s, perp_y, alpha=0.95)    # s per m across
        to_deg = lambda s: math.degrees(math.atan(direction * speed * s))  # noqa: E731
        lo, hi = sorted((to_deg(fit.low_slope), to_deg(fit.high_slope)))
        if hi - lo <= cfg["max_angle_ci_deg"]:
            angle = to_deg(fit.slope)
    return MotionEstimate(direction, speed, angle)
