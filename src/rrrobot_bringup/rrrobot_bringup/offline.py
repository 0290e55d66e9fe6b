"""``rrrobot simulate``: the closed loop of the ROS stack, in one process, without DDS.

Each lockstep step does what the nodes do, in the same order: the simulator publishes the
state at t_k (``/clock``, ``joint_states``, ``imu``), the odometry integrates the IMU sample
into ``odom``, the gait controller answers with ``joint_commands`` stamped t_k (and its
``gait_reference``), and the simulator holds that torque until t_k+1.

:func:`run_offline` runs that loop compiled (``rrrobot_bringup.closed_loop``, then every
sample's sensors and messages at once: ``rrrobot_bringup.bulk_outputs``) or, with
``stepwise``, step by step through the same cores as the nodes: the same numbers either way.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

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
from rrrobot_sim import rolling
from rrrobot_sim.imu import ImuSensor
from rrrobot_sim.simulation import NANOSECONDS, AssumptionError, SimulationState

if TYPE_CHECKING:
    from rrrobot_bringup.closed_loop import Trajectory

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
        """Rest-equivalent x, y of B (:func:`rrrobot_sim.rolling.rest_equivalent_xy`) with
        the initial pitch as reference, m; None without a position."""
        if self.position is None or self.pitch is None:
            return None
        radius = sim_configure.rolling_parameters(self.config.simulator).radius
        x, y = rolling.rest_equivalent_xy(self.position[:, 0], self.position[:, 1], self.roll,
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
    stepwise: bool = False,
) -> RunResult:
    """Simulate ``duration`` sim seconds; write every message to ``bag`` if given.

    The gait's reference depends on time only, so by default the closed loop runs in one
    compiled call (:func:`rrrobot_bringup.closed_loop.simulate`), then the sensors, odometry
    and messages of every sample are made at once (:func:`result_of`). ``stepwise`` steps
    the cores in Python one lockstep period at a time instead, as the nodes do: the readable
    reference (the tests hold both to the same numbers and bags), and the loop to build on
    for a control that reads the state.

    ``second_odometry`` (a method) runs a second odometry beside the first, on
    ``names.SECOND_ODOM[method]``, with the same parameters otherwise.
    """
    wall_start = time.perf_counter()
    if not stepwise:
        from rrrobot_bringup import closed_loop

        trajectory = closed_loop.simulate(config, duration)
        result = result_of(config, trajectory, bag=bag, second_odometry=second_odometry,
                           wall_start=wall_start)
        if progress is not None:
            progress(float(result.time[-1]), duration)
        return result
    simulation = sim_configure.simulation(config.simulator, config.initial_legs())
    controller = gait_configure.controller(config.gait)
    step_ns = config.step_ns
    steps = round(duration * NANOSECONDS / step_ns)
    state: SimulationState = simulation.state
    outputs = _Outputs(config, steps + 1, state.position is not None, bag, second_odometry)
    stopped: str | None = None
    report_every = max(1, steps // 100)
    for k in range(steps + 1):
        torques, reference = controller.command(state.time_ns / NANOSECONDS, state.legs, state.leg_rates)
        outputs.sample(k, state, torques, reference.position, reference.velocity)
        if k == steps:
            break
        try:
            state = simulation.advance(torques, step_ns)
        except AssumptionError as exc:  # the model no longer holds: the run ends here
            stopped = str(exc)
            break
        if progress is not None and k % report_every == 0:
            progress(state.time, steps * step_ns / NANOSECONDS)
    watch = simulation.contact_watch
    return outputs.result(time.perf_counter() - wall_start, stopped,
                          watch.worst_friction_ratio if watch else float("nan"),
                          watch.friction_warnings if watch else 0)


def result_of(config: RunConfig, trajectory: Trajectory, *, bag: BagWriter | None = None,
              second_odometry: str | None = None, wall_start: float | None = None) -> RunResult:
    """The RunResult of a compiled run's trajectory: each sample's sensors, odometry and
    messages (into ``bag`` if given), as :func:`run_offline` makes them step by step;
    ``wall_start`` is the perf_counter time the run began (default: now)."""
    from rrrobot_bringup import bulk_outputs

    start = time.perf_counter() if wall_start is None else wall_start
    outputs = bulk_outputs.run_outputs(config, trajectory, with_messages=bag is not None,
                                       second_odometry=second_odometry)
    if bag is not None:
        add_topics(bag, trajectory.model.name == "rolling", second_odometry)
        bag.write_rows(outputs.messages)
    s = bulk_outputs.samples_of(trajectory)
    position = s.position if s.position is not None else np.zeros((len(s.time_ns), 3))
    columns = np.column_stack([s.time_ns / NANOSECONDS, s.legs, s.leg_rates, s.roll, s.yaw,
                               trajectory.reference[:, :2], trajectory.commands, outputs.odom, s.pitch,
                               position[:, :2]])
    ratios = trajectory.friction_ratios
    worst, warnings = float("nan"), 0
    if ratios is not None:
        mu = sim_configure.rolling_parameters(config.simulator).friction_coefficient
        exceeded = ratios > mu
        worst = float(ratios.max())
        warnings = int(np.count_nonzero(exceeded[1:] & ~exceeded[:-1]) + int(exceeded[0]))
    return _result(config, columns, s.position is not None, time.perf_counter() - start, trajectory.stopped,
                   worst, warnings)


def add_topics(bag: BagWriter, has_position: bool, second_odometry: str | None) -> None:
    """Declare what a run records, in the order its messages come."""
    for topic in RECORDED_TOPICS + (ROLLING_TOPICS if has_position else ()):
        bag.add_topic(names.resolve(topic), names.TOPIC_TYPES[topic], TOPIC_QOS[topic])
    if second_odometry is not None:
        topic = names.SECOND_ODOM[second_odometry]
        bag.add_topic(names.resolve(topic), names.TOPIC_TYPES[topic], TOPIC_QOS[topic])


def _result(config: RunConfig, columns: NDArray[np.float64], has_position: bool, wall: float,
            stopped: str | None, peak_friction_ratio: float, friction_warnings: int) -> RunResult:
    return RunResult(
        config=config, time=columns[:, 0], legs=columns[:, 1:3], leg_rates=columns[:, 3:5],
        roll=columns[:, 5], yaw=columns[:, 6], reference=columns[:, 7:9], torque=columns[:, 9:11],
        odom=columns[:, 11:13], wall_seconds=wall,
        pitch=columns[:, 13] if has_position else None,
        position=columns[:, 14:16] if has_position else None,
        peak_friction_ratio=peak_friction_ratio, friction_warnings=friction_warnings, stopped=stopped,
    )


class _Outputs:
    """What every sample publishes (IMU, odometry, the messages into the bag) and the
    columns of the RunResult, shared by the step-by-step and the compiled runs."""

    def __init__(self, config: RunConfig, samples: int, has_position: bool, bag: BagWriter | None,
                 second_odometry: str | None) -> None:
        sim_params, odom_params = config.simulator, config.odometry
        self.config = config
        self.model_name = sim_params["model"]
        self.odom_params = odom_params
        self.odometry = config.make_odometry()
        self.imu_sensor = ImuSensor.from_values(sim_params)
        self.second = None if second_odometry is None else (
            names.resolve(names.SECOND_ODOM[second_odometry]),
            estimator_configure.odometry({**odom_params, "method": second_odometry}))
        self.odom_limiter = RateLimiter(odom_params["publish_rate"])
        (self.clock_topic, self.state_topic, self.imu_topic, self.command_topic, self.reference_topic,
         self.odom_topic) = (names.resolve(t) for t in RECORDED_TOPICS)
        self.truth_topic = names.resolve(names.GROUND_TRUTH)
        self.has_position = has_position
        self.bag = bag
        if bag is not None:
            add_topics(bag, has_position, second_odometry)
        self.columns = np.empty((samples, 16))
        self.filled = 0

    def sample(self, k: int, state: SimulationState, torques: tuple[float, float],
               reference_position: tuple[float, float], reference_velocity: tuple[float, float]) -> None:
        t_ns = state.time_ns
        t = t_ns / NANOSECONDS
        omega = state.angular_velocity
        imu = sim_configure.imu_message(self.imu_sensor, state)
        sample = estimator_configure.sample(imu)
        est = self.odometry.update(sample)
        second = self.second
        second_est = None if second is None else second[1].update(sample)
        position = state.position or (0.0, 0.0, 0.0)
        self.columns[k] = (t, *state.legs, *state.leg_rates, state.roll, state.yaw, *reference_position,
                           *torques, *_planar(est), state.pitch, position[0], position[1])
        self.filled = k + 1
        bag = self.bag
        if bag is None:
            return
        odom_params = self.odom_params
        bag.write(self.clock_topic, t_ns, ClockMsg(t_ns).encode())
        bag.write(self.state_topic, t_ns, conversions.joint_state(
            t_ns, self.model_name, state.legs, state.leg_rates, state.effort, state.roll, state.yaw,
            state.roll_rate, state.yaw_rate, state.pitch, state.pitch_rate).encode())
        bag.write(self.imu_topic, t_ns, imu.encode())
        if state.position is not None and state.linear_velocity is not None:
            bag.write(self.truth_topic, t_ns, conversions.ground_truth(
                t_ns, state.position, state.roll, state.pitch, state.yaw, state.linear_velocity,
                omega).encode())
        if self.odom_limiter.accept(t_ns):
            bag.write(self.odom_topic, t_ns, estimator_configure.message(
                t_ns, est, imu.angular_velocity, odom_params["odom_frame"],
                odom_params["base_frame"]).encode())
            if second is not None and second_est is not None:
                bag.write(second[0], t_ns, estimator_configure.message(
                    t_ns, second_est, imu.angular_velocity, odom_params["odom_frame"],
                    odom_params["base_frame"]).encode())
        bag.write(self.command_topic, t_ns, conversions.leg_command(t_ns, torques).encode())
        bag.write(self.reference_topic, t_ns, conversions.leg_reference(
            t_ns, reference_position, reference_velocity).encode())

    def result(self, wall: float, stopped: str | None, peak_friction_ratio: float,
               friction_warnings: int) -> RunResult:
        return _result(self.config, self.columns[:self.filled], self.has_position, wall, stopped,
                       peak_friction_ratio, friction_warnings)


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
