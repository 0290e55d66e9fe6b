"""The odometry core's choice of estimator and attitude, and its refusals; the parameters that
configure it."""

from __future__ import annotations

import numpy as np
import pytest

from rrrobot_estimator import configure
from rrrobot_estimator.odometry import ImuSample, Odometry
from rrrobot_estimator.rolling import RollingState
from rrrobot_estimator.synthetic import Rocking, trajectory
from rrrobot_estimator.unicycle import OdometryError, OdometryState
from rrrobot_msgs_py import parameters
from rrrobot_msgs_py.messages import UNKNOWN_COVARIANCE, ImuMsg

LEVEL = (0.0, 0.0, 0.0, 1.0)
REST = (0.0, 0.0, 0.0)
GRAVITY = (0.0, 0.0, 9.81)


def test_methods_and_attitude_sources() -> None:
    assert isinstance(Odometry("unicycle").update(ImuSample(0.0, LEVEL, REST)), OdometryState)
    assert isinstance(Odometry("rolling").update(ImuSample(0.0, LEVEL, REST)), RollingState)
    raw = ImuSample(0.0, None, REST, GRAVITY)
    assert isinstance(Odometry("rolling").update(raw), RollingState)
    with pytest.raises(OdometryError, match="method:=rolling"):
        Odometry("unicycle").update(raw)
    with pytest.raises(OdometryError, match="attitude:=filter"):
        Odometry("rolling", attitude="imu").update(raw)
    with pytest.raises(OdometryError, match="no linear acceleration"):
        Odometry("rolling", attitude="filter").update(ImuSample(0.0, LEVEL, REST))
    with pytest.raises(OdometryError, match="unknown odometry method 'ekf'"):
        Odometry("ekf")


def test_filter_chosen_over_the_orientation() -> None:
    """attitude:=filter ignores a given orientation: the same as a raw IMU's estimate."""
    tr = trajectory(Rocking(rest=0.5), 3.0)
    with_q, raw = Odometry("rolling", attitude="filter"), Odometry("rolling")
    for k, t in enumerate(tr.time):
        a = with_q.update(ImuSample(t, tuple(tr.quaternion[k]), tuple(tr.angular_velocity[k]),
                                    tuple(tr.specific_force[k])))
        b = raw.update(ImuSample(t, None, tuple(tr.angular_velocity[k]), tuple(tr.specific_force[k])))
    assert a == b
    np.testing.assert_allclose(a.position, tr.position[-1], atol=1e-6)


def test_message_flags_become_none() -> None:
    cov = (1e-6, 0.0, 0.0, 0.0, 2e-6, 0.0, 0.0, 0.0, 3e-6)
    msg = ImuMsg(1_500_000_000, "base_link", LEVEL, (0.1, 0.2, 0.3), UNKNOWN_COVARIANCE, cov, GRAVITY, cov)
    s = configure.sample(msg)
    assert s.time == 1.5 and s.orientation is None and s.specific_force == GRAVITY
    assert s.angular_velocity_variance == pytest.approx(2e-6) and s.orientation_variance == 0.0


def test_parameters_configure_and_contradictions_refused() -> None:
    values = parameters.resolve([("method", "rolling"), ("imu_preset", "consumer"),
                                 ("rest_window", [1.0, 2.0])])
    assert values["simulator"]["imu_preset"] == values["odometry"]["imu_preset"] == "consumer"
    core = configure.odometry(values["odometry"])
    assert core.method == "rolling" and core.rolling.settings.rest == (1.0, 2.0)
    assert core.rolling.settings.noise.gyro_random_walk == 1e-5
    assert parameters.resolve([("imu_orientation", True)])["simulator"]["imu_orientation"] == "true"
    with pytest.raises(parameters.ParameterValueError, match="method:=rolling"):
        parameters.resolve([("imu_orientation", "none")])
    with pytest.raises(parameters.ParameterValueError, match="attitude:=auto or filter"):
        parameters.resolve([("imu_orientation", "none"), ("method", "rolling"), ("attitude", "imu")])
    with pytest.raises(parameters.ParameterValueError, match="method='ekf' is not valid"):
        parameters.resolve([("method", "ekf")])
