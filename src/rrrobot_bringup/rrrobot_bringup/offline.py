"""``rrrobot simulate``: the closed loop of the ROS stack, in one process, without DDS.

Each lockstep step does what the nodes do, in the same order: the simulator publishes the
state at t_k (``/clock``, ``joint_states``, ``imu``), the odometry integrates the IMU sample
into ``odom``, the gait controller answers with ``joint_commands`` stamped t_k (and its
``gait_reference``), and the simulator holds that torque until t_k+1.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rrrobot_bags import BagWriter
from rrrobot_bringup.config import RunConfig
from rrrobot_estimator import configure as estimator_configure
from rrrobot_estimator.rolling import RollingState
from rrrobot_estimator.unicycle import OdometryState
from rrrobot_gaits import configure as gait_configure
from rrrobot_gaits.gaits import GaitError
from rrrobot_msgs_py import conversions, names
from rrrobot_msgs_py.messages import ClockMsg
from rrrobot_msgs_py.qos import TOPIC_QOS
from rrrobot_msgs_py.timing import RateLimiter
from rrrobot_sim import configure as sim_configure
from rrrobot_sim.imu import ImuSensor
from rrrobot_sim.simulation import NANOSECONDS, AssumptionError, SimulationState

RECORDED_TOPICS = (names.CLOCK, names.JOINT_STATES, names.IMU, names.JOINT_COMMANDS,
                   names.GAIT_REFERENCE, names.ODOM)
ROLLING_TOPICS = (names.GROUND_TRUTH,)
"""Recorded too when the model has a position."""

Progress = Callable[[float, float], None]
"""progress(sim_seconds_done, sim_seconds_total)."""


@dataclass(frozen=True)
class RunResult:
    """Samples of one run, one row per lockstep step (SI units).

    ``legs``, ``leg_rates``, ``reference``, ``torque`` have two columns (leg 1, leg 2);
    ``odom`` has columns x, y (m). The rolling model adds ``pitch``, ``position`` (B's true
    x, y in ``world``, m) and the peak friction need |F_t|/F_n with the number of episodes
    above ``friction_coefficient``; the pinned models leave them None / NaN / 0.
    """

    config: RunConfig
    time: NDArray[np.float64]
    legs: NDArray[np.float64]
    leg_rates: NDArray[np.float64]
    roll: NDArray[np.float64]
    yaw: NDArray[np.float64]
    reference: NDArray[np.float64]
    torque: NDArray[np.float64]
    odom: NDArray[np.float64]
    wall_seconds: float
    pitch: NDArray[np.float64] | None = None
    position: NDArray[np.float64] | None = None
    peak_friction_ratio: float = float("nan")
    friction_warnings: int = 0
    stopped: str | None = None
    """Why the run ended early (the rolling model's assumptions broke: which and when)."""

    @property
    def rest_position(self) -> NDArray[np.float64] | None:
        """Rest-equivalent x, y of B (:func:`rrrobot_msgs_py.conversions.rest_equivalent_xy`) with
        the initial pitch as reference, m; None without a position."""
        if self.position is None or self.pitch is None:
            return None
        radius = sim_configure.rolling_parameters(self.config.simulator).radius
        x, y = conversions.rest_equivalent_xy(self.position[:, 0], self.position[:, 1], self.roll,
                                              self.pitch, self.yaw, radius, float(self.pitch[0]))
        return np.column_stack([x, y])

    @property
    def real_time_factor(self) -> float:
        return float(self.time[-1] / self.wall_seconds) if self.wall_seconds > 0 else float("inf")

    @property
    def tracking_error(self) -> float:
        """Largest |reference - leg angle| over the run, rad."""
        return float(np.nanmax(np.abs(self.reference - self.legs)))


def default_duration(config: RunConfig, settle: float) -> float:
    """Sim seconds for the configured cycles plus ``settle``; GaitError if the gait never ends."""
    controller = gait_configure.controller(config.gait)
    controller.select(config.gait["gait"], 0.0, config.initial_legs())
    gait = controller.gait
    assert gait is not None
    if gait.duration is None:
        raise GaitError(f"gait {config.gait['gait']!r} with cycles=0 runs forever: "
                         "give --cycles N or --duration SECONDS")
    # gait_time(0) is minus the joining move from the initial legs to the gait's start pose;
    # the first gait also waits start_delay.
    return float(config.gait["start_delay"]) - controller.gait_time(0.0) + gait.duration + settle


def run_offline(
    config: RunConfig,
    duration: float,
    *,
    bag: BagWriter | None = None,
    progress: Progress | None = None,
    second_odometry: str | None = None,
) -> RunResult:
    """Simulate ``duration`` sim seconds; write every message to ``bag`` if given.

    ``second_odometry`` (a method) runs a second odometry beside the first, on
    ``names.SECOND_ODOM[method]``, with the same parameters otherwise.
    """
    sim_params, odom_params = config.simulator, config.odometry
    model_name = sim_params["model"]
    simulation = sim_configure.simulation(sim_params, config.initial_legs())
    controller = gait_configure.controller(config.gait)
    odometry = config.make_odometry()
    imu_sensor = ImuSensor.from_values(sim_params)
    second = None if second_odometry is None else (
        names.resolve(names.SECOND_ODOM[second_odometry]),
        estimator_configure.odometry({**odom_params, "method": second_odometry}))
    odom_limiter = RateLimiter(odom_params["publish_rate"])
    step_ns = config.step_ns
    steps = round(duration * NANOSECONDS / step_ns)
    clock_topic, state_topic, imu_topic, command_topic, reference_topic, odom_topic = (
        names.resolve(t) for t in RECORDED_TOPICS)
    has_position = simulation.state.position is not None
    truth_topic = names.resolve(names.GROUND_TRUTH)
    if bag is not None:
        for topic in RECORDED_TOPICS + (ROLLING_TOPICS if has_position else ()):
            bag.add_topic(names.resolve(topic), names.TOPIC_TYPES[topic], TOPIC_QOS[topic])
        if second_odometry is not None:
            topic = names.SECOND_ODOM[second_odometry]
            bag.add_topic(names.resolve(topic), names.TOPIC_TYPES[topic], TOPIC_QOS[topic])
    columns = np.empty((steps + 1, 16))
    state: SimulationState = simulation.state
    wall_start = time.perf_counter()
    stopped: str | None = None
    report_every = max(1, steps // 100)
    for k in range(steps + 1):
        t_ns = state.time_ns
        t = t_ns / NANOSECONDS
        omega = state.angular_velocity
        imu = sim_configure.imu_message(imu_sensor, state)
        sample = estimator_configure.sample(imu)
        est = odometry.update(sample)
        second_est = None if second is None else second[1].update(sample)
        torques, reference = controller.command(t, state.legs, state.leg_rates)
        position = state.position or (0.0, 0.0, 0.0)
        columns[k] = (t, *state.legs, *state.leg_rates, state.roll, state.yaw,
                      *reference.position, *torques, *_planar(est), state.pitch, position[0], position[1])
        if bag is not None:
            bag.write(clock_topic, t_ns, ClockMsg(t_ns).encode())
            bag.write(state_topic, t_ns, conversions.joint_state(
                t_ns, model_name, state.legs, state.leg_rates, state.effort, state.roll, state.yaw,
                state.roll_rate, state.yaw_rate, state.pitch, state.pitch_rate).encode())
            bag.write(imu_topic, t_ns, imu.encode())
            if state.position is not None and state.linear_velocity is not None:
                bag.write(truth_topic, t_ns, conversions.ground_truth(
                    t_ns, state.position, state.roll, state.pitch, state.yaw, state.linear_velocity,
                    omega).encode())
            if odom_limiter.accept(t_ns):
                bag.write(odom_topic, t_ns, estimator_configure.message(
                    t_ns, est, imu.angular_velocity, odom_params["odom_frame"],
                    odom_params["base_frame"]).encode())
                if second is not None and second_est is not None:
                    bag.write(second[0], t_ns, estimator_configure.message(
                        t_ns, second_est, imu.angular_velocity, odom_params["odom_frame"],
                        odom_params["base_frame"]).encode())
            bag.write(command_topic, t_ns, conversions.leg_command(t_ns, torques).encode())
            bag.write(reference_topic, t_ns, conversions.leg_reference(
                t_ns, reference.position, reference.velocity).encode())
        if k == steps:
            break
        try:
            state = simulation.advance(torques, step_ns)
        except AssumptionError as exc:  # the model no longer holds: the run ends here
            stopped = str(exc)
            columns = columns[:k + 1]
            break
        if progress is not None and k % report_every == 0:
            progress(state.time, steps * step_ns / NANOSECONDS)
    wall = time.perf_counter() - wall_start
    watch = simulation.contact_watch
    return RunResult(
        config=config, time=columns[:, 0], legs=columns[:, 1:3], leg_rates=columns[:, 3:5],
        roll=columns[:, 5], yaw=columns[:, 6], reference=columns[:, 7:9], torque=columns[:, 9:11],
        odom=columns[:, 11:13], wall_seconds=wall,
        pitch=columns[:, 13] if has_position else None,
        position=columns[:, 14:16] if has_position else None,
        peak_friction_ratio=watch.worst_friction_ratio if watch else float("nan"),
        friction_warnings=watch.friction_warnings if watch else 0, stopped=stopped,
    )


def _planar(estimate: OdometryState | RollingState) -> tuple[float, float]:
    """x, y of an estimate, m."""
    if isinstance(estimate, RollingState):
        return estimate.position[0], estimate.position[1]
    return estimate.x, estimate.y


def summary(result: RunResult) -> dict[str, float | str]:
    """Figures a user checks after a run (SI units)."""
    values: dict[str, float | str] = {
        "model": result.config.simulator["model"],
        "gait": result.config.gait["gait"],
        "sim_time_s": float(result.time[-1]),
        "final_roll_rad": float(result.roll[-1]),
        "final_yaw_rad": float(result.yaw[-1]),
        "net_roll_rad": float(result.roll[-1] - result.roll[0]),
        "net_yaw_rad": float(result.yaw[-1] - result.yaw[0]),
        "translation_x_m": float(result.odom[-1, 0]),
        "translation_y_m": float(result.odom[-1, 1]),
        "translation_m": float(np.hypot(*result.odom[-1])),
        "max_tracking_error_rad": result.tracking_error,
        "real_time_factor": result.real_time_factor,
    }
    rest = result.rest_position
    if result.position is not None and rest is not None and result.pitch is not None:
        true = result.position[-1]
        values.update({
            "final_pitch_rad": float(result.pitch[-1]),
            "true_x_m": float(true[0]),
            "true_y_m": float(true[1]),
            "true_translation_m": float(np.hypot(*true)),
            "rest_equivalent_x_m": float(rest[-1, 0]),
            "rest_equivalent_y_m": float(rest[-1, 1]),
            "eq5_error_m": float(np.hypot(*(result.odom[-1] - true))),
            "peak_friction_ratio": result.peak_friction_ratio,
        })
    return values


def format_summary(values: dict[str, float | str]) -> str:
    lines = []
    for key, value in values.items():
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        lines.append(f"  {key:<24} {text}")
    return "\n".join(lines)
