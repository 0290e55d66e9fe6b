"""Eq. (5) over a whole run's IMU samples in one compiled call: the same arithmetic as
:meth:`rrrobot_estimator.unicycle.UnicycleOdometry.update` (it compiles that module's
:func:`~rrrobot_estimator.unicycle.unicycle_step`), for runs whose samples are all known."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rrrobot_estimator import unicycle
from rrrobot_estimator.unicycle import UnicycleOdometry
from rrrobot_msgs_py.numba_cache import drop_stale, njit

drop_stale(__file__, [unicycle.__file__])
_step = njit(cache=True)(unicycle.unicycle_step)
_velocity = njit(cache=True)(unicycle.unicycle_velocity)

COLUMNS = ("x", "y", "yaw", "vx", "vy", "position_variance", "yaw_variance")
"""The columns of :func:`unicycle_track`'s result: m, m, rad (unwrapped), m/s, m/s, m^2, rad^2."""


@njit(cache=True)
def _track(radius: float, position_per_metre: float, yaw_per_second: float, turn_on: float, walk: float,
           floor: float, times: NDArray[np.float64], yaw: NDArray[np.float64],
           roll_rate: NDArray[np.float64], gyro_variance: float, out: NDArray[np.float64]) -> None:
    vx, vy = _velocity(radius, roll_rate[0], yaw[0])
    out[0, 0] = 0.0
    out[0, 1] = 0.0
    out[0, 2] = yaw[0]
    out[0, 3] = vx
    out[0, 4] = vy
    out[0, 5] = floor
    out[0, 6] = floor
    distance, slip, white = 0.0, floor, 0.0
    for k in range(1, times.shape[0]):
        (x, y, yaw_unwrapped, vx, vy, distance, slip, white, position_variance,
         yaw_variance) = _step(radius, position_per_metre, yaw_per_second, turn_on, walk, times[0],
                               times[k - 1], out[k - 1, 0], out[k - 1, 1], out[k - 1, 2], out[k - 1, 3],
                               out[k - 1, 4], distance, slip, white, out[k - 1, 6], times[k], yaw[k],
                               roll_rate[k], gyro_variance)
        out[k, 0] = x
        out[k, 1] = y
        out[k, 2] = yaw_unwrapped
        out[k, 3] = vx
        out[k, 4] = vy
        out[k, 5] = position_variance
        out[k, 6] = yaw_variance


def unicycle_track(odometry: UnicycleOdometry, times: NDArray[np.float64], yaw: NDArray[np.float64],
                   roll_rate: NDArray[np.float64], gyro_variance: float) -> NDArray[np.float64]:
    """The estimates a fresh ``odometry`` gives for these samples (s, rad, rad/s; the gyro's
    per-sample variance), one row each (:data:`COLUMNS`). Time must not go backwards."""
    if len(times) and np.any(np.diff(times) < 0.0):
        raise unicycle.OdometryError("IMU time went backwards")
    out = np.empty((len(times), len(COLUMNS)))
    if len(times):
        noise = odometry.noise
        _track(odometry.radius, noise.position_per_metre, noise.yaw_per_second, noise.imu.gyro_turn_on,
               noise.imu.gyro_random_walk, noise.floor, np.ascontiguousarray(times, dtype=np.float64),
               np.ascontiguousarray(yaw, dtype=np.float64), np.ascontiguousarray(roll_rate, dtype=np.float64),
               float(gyro_variance), out)
    return out
