"""A compiled run's sensors, odometry and messages for every sample at once.

``rrrobot_bringup.offline._Outputs`` makes them one sample at a time (the step-by-step run
needs that); given a whole :class:`~rrrobot_bringup.closed_loop.Trajectory` the same values
come from array arithmetic: the IMU's noise for every sample in one draw (the same stream,
:meth:`rrrobot_sim.imu.ImuNoise.sample_many`), eq. (5) in one compiled pass
(:mod:`rrrobot_estimator.batch`), and each topic's messages encoded together
(:mod:`rrrobot_msgs_py.bulk`) and written into the bag together
(:meth:`rrrobot_bags.BagWriter.write_rows`). The same formulas in the same order as the
per-sample code give the same bits (the tests compare whole bags). The rolling-contact
estimator and a second odometry still go sample by sample through
:class:`~rrrobot_estimator.odometry.Odometry`: as exact, only slower.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rrrobot_bags.writer import TopicRows
from rrrobot_bringup.closed_loop import Trajectory
from rrrobot_bringup.config import RunConfig
from rrrobot_estimator import batch
from rrrobot_estimator import configure as estimator_configure
from rrrobot_estimator.odometry import ImuSample
from rrrobot_estimator.rolling import RollingState
from rrrobot_estimator.unicycle import OdometryState
from rrrobot_msgs_py import conversions, names
from rrrobot_msgs_py.bulk import encode_rows
from rrrobot_msgs_py.conversions import SIMULATED_SENSOR_VARIANCE
from rrrobot_msgs_py.messages import ClockMsg
from rrrobot_msgs_py.timing import RateLimiter
from rrrobot_sim.imu import ImuSensor
from rrrobot_sim.rolling import RollingModel
from rrrobot_sim.simulation import NANOSECONDS

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Samples:
    """SimulationState's values for every sample, as columns (SI units; the pinned models'
    pitch and pitch rate are 0)."""

    time_ns: NDArray[np.int64]
    legs: Array
    leg_rates: Array
    effort: Array
    roll: Array
    pitch: Array
    yaw: Array
    roll_rate: Array
    pitch_rate: Array
    yaw_rate: Array
    angular_velocity: Array
    """Exact, in base_link (n, 3), rad/s."""
    position: Array | None
    """The rolling model's B in ``world`` (n, 3), m."""
    linear_velocity: Array | None
    """The rolling model's B velocity in base_link (n, 3), m/s."""


def samples_of(trajectory: Trajectory) -> Samples:
    """The columns of :class:`rrrobot_sim.simulation.SimulationState` for every sample."""
    model, x = trajectory.model, trajectory.states
    count = len(x)
    if isinstance(model, RollingModel):
        roll, pitch, yaw = x[:, 2], x[:, 3], x[:, 4]
        roll_rate, pitch_rate, yaw_rate = x[:, 7], x[:, 8], x[:, 9]
        cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
        # rrrobot_sim.rolling.body_angular_velocity.
        omega = np.column_stack([roll_rate - yaw_rate * sp, pitch_rate * cr + yaw_rate * sr * cp,
                                 -pitch_rate * sr + yaw_rate * cr * cp])
        # RollingModel.velocity through world_angular_velocity, then rotate_to_body.
        cy, sy = np.cos(yaw), np.sin(yaw)
        world_x = roll_rate * cp * cy - pitch_rate * sy
        world_y = roll_rate * cp * sy + pitch_rate * cy
        radius = model.parameters.radius
        vx, vy = radius * world_y, -radius * world_x
        a0, a1, a2 = cy * vx + sy * vy, -sy * vx + cy * vy, np.zeros(count)
        b0, b2 = cp * a0 - sp * a2, sp * a0 + cp * a2
        linear = np.column_stack([b0, cr * a1 + sr * b2, -sr * a1 + cr * b2])
        position = np.column_stack([x[:, 0], x[:, 1], np.full(count, radius)])
        return Samples(trajectory.time_ns, x[:, 5:7], x[:, 10:12], trajectory.efforts, roll, pitch, yaw,
                       roll_rate, pitch_rate, yaw_rate, omega, position, linear)
    n = model.dof
    zeros = np.zeros(count)
    if model.name == "roll_yaw":
        roll, yaw, roll_rate, yaw_rate = x[:, 0], x[:, 1], x[:, n], x[:, n + 1]
    else:
        roll, yaw, roll_rate, yaw_rate = zeros, x[:, 0], zeros, x[:, n]
    # rrrobot_sim.models.body_angular_velocity.
    omega = np.column_stack([roll_rate, yaw_rate * np.sin(roll), yaw_rate * np.cos(roll)])
    return Samples(trajectory.time_ns, x[:, n - 2:n], x[:, n + n - 2:], trajectory.efforts, roll, zeros,
                   yaw, roll_rate, zeros, yaw_rate, omega, None, None)


def quaternions(roll: Array, yaw: Array, pitch: Array) -> Array:
    """:func:`rrrobot_msgs_py.conversions.quaternion` of every sample, (n, 4)."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    pinned = np.column_stack([sr * cy, sr * sy, cr * sy, cr * cy])
    full = np.column_stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])
    return np.where((pitch == 0.0)[:, None], pinned, full)


def _diagonals(values: list[Array | float], count: int) -> Array:
    """Row-major n x n matrices with ``values`` on the diagonal, one per sample (n, n*n)."""
    size = len(values)
    out = np.zeros((count, size * size))
    for i, v in enumerate(values):
        out[:, i * size + i] = v
    return out


@dataclass(frozen=True)
class RunOutputs:
    """What a run's samples gave: the odometry's x, y per sample (n, 2), and the messages."""

    odom: Array
    messages: list[TopicRows]


def run_outputs(config: RunConfig, trajectory: Trajectory, *, with_messages: bool,
                second_odometry: str | None = None) -> RunOutputs:
    """The IMU, the odometry and (``with_messages``) every topic's messages of every sample,
    in the order each sample writes them (rrrobot_bringup.offline.RECORDED_TOPICS)."""
    s = samples_of(trajectory)
    count = len(s.time_ns)
    times = s.time_ns / NANOSECONDS
    sensor = ImuSensor.from_values(config.simulator)
    rolling_model = s.position is not None
    forces = trajectory.specific_forces if trajectory.specific_forces is not None else np.zeros((count, 3))
    gyro, accel = sensor.noise.sample_many(s.angular_velocity, forces)
    orientation = (quaternions(s.roll, s.yaw, s.pitch) if sensor.orientation
                   else np.tile([0.0, 0.0, 0.0, 1.0], (count, 1)))
    imu_template = conversions.imu(
        0, 0.0, 0.0, (0.0, 0.0, 0.0), specific_force=(0.0, 0.0, 0.0) if rolling_model else None,
        orientation_provided=sensor.orientation,
        angular_velocity_variance=sensor.noise.angular_velocity_variance,
        linear_acceleration_variance=sensor.noise.linear_acceleration_variance)
    sample = estimator_configure.sample(imu_template)
    odometry = config.make_odometry()
    odom_params = config.odometry
    frames = (odom_params["odom_frame"], odom_params["base_frame"])
    published = np.zeros(count, dtype=bool)
    if with_messages:
        limiter = RateLimiter(odom_params["publish_rate"])
        published[:] = [limiter.accept(t) for t in s.time_ns.tolist()]
    odom_rows: NDArray[np.uint8] | None = None
    imu_samples: list[ImuSample] | None = None
    if odometry.method == "unicycle" and sample.orientation is not None:
        # Odometry.update's unicycle branch: the attitude of the message's quaternion.
        qx, qy, qz, qw = orientation.T
        roll = np.arctan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
        yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        track = batch.unicycle_track(odometry.unicycle, times, yaw, gyro[:, 0],
                                     sample.angular_velocity_variance)
        planar = track[:, :2]
        if with_messages:
            odom_rows = _unicycle_messages(s.time_ns[published], roll[published], track[published],
                                           gyro[published], frames)
    else:
        imu_samples = _imu_samples(sample, times, orientation, gyro, accel)
        estimates = [odometry.update(imu) for imu in imu_samples]
        planar = np.array([_planar(e) for e in estimates])
        if with_messages:
            odom_rows = _messages(s.time_ns, estimates, gyro, published, frames)
    if not with_messages:
        return RunOutputs(planar, [])
    assert odom_rows is not None
    indices = np.arange(count, dtype=np.int64)
    stamps = s.time_ns

    def rows(topic: str, data: NDArray[np.uint8], where: NDArray[np.bool_] | None = None) -> TopicRows:
        chosen = indices if where is None else indices[where]
        return TopicRows(names.resolve(topic), chosen, stamps[chosen], data)

    body = {"yaw": [s.yaw], "roll_yaw": [s.roll, s.yaw], "rolling": [s.roll, s.pitch, s.yaw]}
    rates = {"yaw": [s.yaw_rate], "roll_yaw": [s.roll_rate, s.yaw_rate],
             "rolling": [s.roll_rate, s.pitch_rate, s.yaw_rate]}
    model_name = trajectory.model.name
    zeros = np.zeros(count)
    state_rows = encode_rows(
        conversions.joint_state(0, model_name, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0.0, 0.0, 0.0, 0.0),
        stamps, [np.column_stack([s.legs, *body[model_name]]),
                 np.column_stack([s.leg_rates, *rates[model_name]]),
                 np.column_stack([s.effort, *(zeros for _ in body[model_name])])])
    imu_rows = encode_rows(imu_template, stamps, [orientation, None, gyro, None,
                                                  accel if rolling_model else None, None])
    messages = [rows(names.CLOCK, encode_rows(ClockMsg(0), stamps, [])),
                rows(names.JOINT_STATES, state_rows), rows(names.IMU, imu_rows)]
    if s.position is not None and s.linear_velocity is not None:
        truth = conversions.ground_truth(0, (0.0, 0.0, 0.0), 0.0, 0.0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        messages.append(rows(names.GROUND_TRUTH, encode_rows(
            truth, stamps, [s.position, quaternions(s.roll, s.yaw, s.pitch), None, s.linear_velocity,
                            s.angular_velocity, None])))
    messages.append(rows(names.ODOM, odom_rows, published))
    if second_odometry is not None:
        second = estimator_configure.odometry({**odom_params, "method": second_odometry})
        samples = imu_samples or _imu_samples(sample, times, orientation, gyro, accel)
        messages.append(TopicRows(names.resolve(names.SECOND_ODOM[second_odometry]), indices[published],
                                  stamps[published],
                                  _messages(s.time_ns, [second.update(imu) for imu in samples], gyro,
                                            published, frames)))
    reference = trajectory.reference
    messages.append(rows(names.JOINT_COMMANDS, encode_rows(
        conversions.leg_command(0, (0.0, 0.0)), stamps, [trajectory.commands])))
    messages.append(rows(names.GAIT_REFERENCE, encode_rows(
        conversions.leg_reference(0, (0.0, 0.0), (0.0, 0.0)), stamps, [reference[:, :2], reference[:, 2:4]])))
    return RunOutputs(planar, messages)


def _planar(estimate: OdometryState | RollingState) -> tuple[float, float]:
    if isinstance(estimate, RollingState):
        return estimate.position[0], estimate.position[1]
    return estimate.x, estimate.y


def _imu_samples(template: ImuSample, times: Array, orientation: Array, gyro: Array,
                 accel: Array) -> list[ImuSample]:
    """Each sample as the odometry reads it from its message (estimator_configure.sample)."""
    quaternion = orientation.tolist() if template.orientation is not None else None
    force = accel.tolist() if template.specific_force is not None else None
    rates = gyro.tolist()
    return [ImuSample(time=t, orientation=None if quaternion is None else (*quaternion[k],),
                      angular_velocity=(rates[k][0], rates[k][1], rates[k][2]),
                      specific_force=None if force is None else (force[k][0], force[k][1], force[k][2]),
                      orientation_variance=template.orientation_variance,
                      angular_velocity_variance=template.angular_velocity_variance,
                      linear_acceleration_variance=template.linear_acceleration_variance)
            for k, t in enumerate(times.tolist())]


def _messages(time_ns: NDArray[np.int64], estimates: list[OdometryState | RollingState], gyro: Array,
              published: NDArray[np.bool_], frames: tuple[str, str]) -> NDArray[np.uint8]:
    """The published estimates' messages, each encoded by itself (any estimator)."""
    rates = gyro.tolist()
    data = [estimator_configure.message(int(time_ns[k]), estimates[k], rates[k], *frames).encode()
            for k in np.flatnonzero(published).tolist()]
    if not data:
        return np.zeros((0, 0), dtype=np.uint8)
    return np.frombuffer(b"".join(data), dtype=np.uint8).reshape(len(data), -1)


def _unicycle_messages(time_ns: NDArray[np.int64], roll: Array, track: Array, gyro: Array,
                       frames: tuple[str, str]) -> NDArray[np.uint8]:
    """:func:`rrrobot_msgs_py.conversions.odometry` of eq. (5)'s estimates, all at once."""
    count = len(time_ns)
    template = conversions.odometry(0, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0, *frames)
    if not count:
        return np.zeros((0, len(template.encode())), dtype=np.uint8)
    x, y, yaw, vx, vy, position_variance, yaw_variance = track.T
    cr, sr, cy, sy = np.cos(roll), np.sin(roll), np.cos(yaw), np.sin(yaw)
    heading0, heading1 = cy * vx + sy * vy, -sy * vx + cy * vy
    tiny = SIMULATED_SENSOR_VARIANCE
    return encode_rows(template, time_ns, [
        np.column_stack([x, y, np.zeros(count)]), quaternions(roll, yaw, np.zeros(count)),
        _diagonals([position_variance, position_variance, tiny, tiny, tiny, yaw_variance], count),
        np.column_stack([heading0, cr * heading1, -sr * heading1]), gyro, None])

