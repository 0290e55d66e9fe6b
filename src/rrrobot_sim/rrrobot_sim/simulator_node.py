"""The ``simulator`` node: RRRobot's hardware stand-in on ROS 2.

It owns the simulation clock and publishes ``/clock``, ``joint_states`` (legs, then the passive
body joints) and ``imu``, all stamped with the simulated measurement time, and takes leg
torques on ``joint_commands``. The rolling model also publishes ``ground_truth`` (B's true pose
in ``world`` and its twist) and, once a sim second, its watched assumptions on /diagnostics
(normal force, friction need against ``friction_coefficient``, tilt, leg clearance); a run
that lifts off, tips over the rim or puts a leg through the floor is reported as an error
and the node exits, saying which and when. The pinned models have no position, so they
publish no ``ground_truth``.

Modes (parameter ``lockstep``):

- lockstep: after publishing the state at t_k the simulator waits for the command stamped
  t_k, then holds it for one step (1 / ``publish_rate``) and publishes t_k+1. Deterministic:
  the same parameters give the same state sequence. Unanswered, the state is sent again (a
  controller that joined late, a lost sample); an answer missing for seconds is reported on
  /diagnostics as a stalled lockstep. The mode is chosen at start-up (``lockstep`` is
  read-only).
- realtime: a wall-clock timer steps at ``publish_rate`` with the latest command; a command
  older than ``command_timeout`` (wall time) becomes zero torque, reported on /diagnostics.

It is the one node with ``use_sim_time`` false (fixed): it publishes ``/clock`` and paces
itself by the steady wall clock.

The policies (lockstep, watchdog, loop statistics, command validation) are ROS-free cores in
:mod:`rrrobot_sim.stepping`; the legs' motors and friction are :mod:`rrrobot_sim.actuator`. A
state that diverges anyway is reported and the robot is reset to rest, time running on.

Services: ``~/reset`` (std_srvs/Trigger) puts the robot back at rest at its initial pose while
time keeps running (a clock that jumps back confuses every node on sim time);
``~/pause`` (std_srvs/SetBool) stops and restarts time.
"""

from __future__ import annotations

import math
import time
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.timer import Timer
from std_srvs.srv import SetBool, Trigger

from rrrobot_msgs_py import conversions, names
from rrrobot_msgs_py.cdr import CdrError
from rrrobot_msgs_py.messages import ClockMsg, DiagnosticStatusMsg, JointStateMsg
from rrrobot_msgs_py.parameters import SIMULATOR
from rrrobot_msgs_py.ros import (
    Diagnostics,
    ParameterBinder,
    RawPublisher,
    msg_type,
    spin_node,
    topic_qos,
)
from rrrobot_sim import configure
from rrrobot_sim.imu import ImuSensor
from rrrobot_sim.simulation import (
    NANOSECONDS,
    AssumptionError,
    CommandError,
    DivergenceError,
    SimulationState,
    start_loading_compiled_rk4,
)
from rrrobot_sim.stepping import CommandWatchdog, Lockstep, LoopStatistics, command_torques

REPORT_PERIOD = 5.0
"""Wall seconds between realtime loop statistics on /diagnostics."""
TIMER_PERIOD_LOCKSTEP = 0.05
"""Wall seconds between lockstep's checks for a resend or a stall."""
MATCH_STABLE = 0.25
"""Wall seconds every reader must have stayed matched before time starts."""
MATCH_WAIT = 2.0
"""Wall seconds lockstep waits, when time starts, for DDS to match every discovered reader
before it publishes the first state anyway."""
COMPILED_AFTER = 12_000
"""Steps (60 s of sim time at 200 Hz) after which the simulator loads numba's compiled RK4 in a
thread and steps with it once it is ready; before, it steps on the Python model (the same
bits). Measured on the composed lockstep run (README, Speed): the load costs 0.8-1.5 s of CPU,
held the GIL against the loop (a 20 s run took 4.0-4.4 s instead of 2.5), and the compiled
hold saves about 60 us a step, so it repays itself after about that many steps."""
CONTACT_REPORT_PERIOD_NS = NANOSECONDS
"""Sim time between the rolling model's contact reports on /diagnostics."""


class SimulatorNode(Node):
    PARAMETER_TABLE = SIMULATOR
    SIM_TIME = False

    def __init__(self, cli_args: list[str] | None = None, *, match_stable: float = MATCH_STABLE) -> None:
        """``cli_args`` are this node's own ROS arguments (``--ros-args ...``), as a component
        container passes them; ``match_stable`` is how long every reader must have stayed
        matched before time starts (:data:`MATCH_STABLE`; 0 when composed with the launcher,
        whose view of the graph is this node's own, so it cannot lag)."""
        super().__init__("simulator", cli_args=cli_args)
        self.match_stable = match_stable
        self.params = ParameterBinder(self, SIMULATOR, self._on_parameters, sim_time=self.SIM_TIME)
        v = self.params.values
        # The Python model steps until the run is long enough for numba's kernel (COMPILED_AFTER).
        self.sim = configure.simulation(v, self._initial_legs(v), wait_for_kernel=False)
        self.imu = ImuSensor.from_values(v)
        self.diagnostics = Diagnostics(self, "rrrobot_sim")
        # Lockstep may wait for a slow reader (that is what makes recording lossless); a
        # wall-clock loop must not, so realtime publishes with a deep last-N history.
        self.lockstep_mode = bool(v["lockstep"])
        self._clock_pub, self._state_pub, self._imu_pub = (
            RawPublisher(self, topic, may_block=self.lockstep_mode, diagnostics=self.diagnostics)
            for topic in (names.CLOCK, names.JOINT_STATES, names.IMU))
        self._truth_pub = (RawPublisher(self, names.GROUND_TRUTH, may_block=self.lockstep_mode,
                                        diagnostics=self.diagnostics)
                           if self.sim.state.position is not None else None)
        self._next_contact_report_ns = 0
        self._friction_warnings = 0
        self.exit_reason: str | None = None
        """Set when the run cannot go on (a broken model assumption); spin_node then exits."""
        self.create_subscription(msg_type(names.JOINT_COMMANDS), names.JOINT_COMMANDS, self._on_command,
                                 topic_qos(names.JOINT_COMMANDS), raw=True)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/pause", self._on_pause)
        self.paused = bool(v["start_paused"])
        self.lockstep = Lockstep()
        self.watchdog = CommandWatchdog(v["command_timeout"])
        self.loop = LoopStatistics()
        self._command = (0.0, 0.0)
        self.steps = 0
        self._last_report = time.monotonic()
        self._timer = self._start_timer()
        self._first_state_due: float | None = None
        self._matched_since: float | None = None
        if not self.paused:
            self._publish_state()
        mode = "lockstep" if self.lockstep_mode else "realtime"
        self.get_logger().info(f"{v['model']} model, {mode}, {v['publish_rate']:g} Hz steps, "
                               f"RK4 at {v['physics_rate']:g} Hz")

    # -- parameters ---------------------------------------------------------------------------

    @staticmethod
    def _initial_legs(values: dict[str, Any]) -> tuple[float, float]:
        legs = values["initial_leg_angles"] or [0.0, 0.0]
        return (legs[0], legs[1])

    def _start_timer(self) -> Timer:
        """The loop's timer runs on the steady clock: wall time, immune to the system clock
        being set."""
        period = TIMER_PERIOD_LOCKSTEP if self.lockstep_mode else 1.0 / self.params.values["publish_rate"]
        return self.create_timer(period, self._on_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_parameters(self, changes: dict[str, Any]) -> None:
        merged = {**self.params.values, **changes}
        if (configure.ROBOT_PARAMETERS | configure.ROLLING_PARAMETERS) & changes.keys():
            self.sim.reconfigure(model=configure.model(merged))
        if configure.DRIVE_PARAMETERS.keys() & changes.keys():
            self.sim.reconfigure(drive=configure.leg_drive(merged))
        if "physics_rate" in changes:
            self.sim.reconfigure(physics_rate=merged["physics_rate"])
        if "command_timeout" in changes:
            self.watchdog.timeout = merged["command_timeout"]
        if "initial_leg_angles" in changes:
            self.sim.initial_legs = self._initial_legs(merged)
        if "publish_rate" in changes:  # the IMU's white noise per sample follows its rate
            self.imu = ImuSensor.from_values(merged)
        if "publish_rate" in changes and not self.lockstep_mode:
            self.params.values.update(changes)  # the new timer period depends on it
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = self._start_timer()

    # -- state out ------------------------------------------------------------------------------

    @property
    def step_ns(self) -> int:
        return round(NANOSECONDS / float(self.params.values["publish_rate"]))

    def _joint_states(self, s: SimulationState) -> bytes:
        return conversions.joint_state(s.time_ns, self.sim.model.name, s.legs, s.leg_rates, s.effort,
                                       s.roll, s.yaw, s.roll_rate, s.yaw_rate, s.pitch, s.pitch_rate).encode()

    def _publish_state(self, state: SimulationState | None = None) -> None:
        """Publish ``state`` (the one the last hold returned), else the simulation's now."""
        s = self.sim.state if state is None else state
        t = s.time_ns
        # joint_states first: it is what the controller answers, the lockstep critical path.
        self._state_pub.publish(self._joint_states(s), t)
        if self.params.values["publish_clock"]:
            self._clock_pub.publish(ClockMsg(t).encode(), t)
        self._imu_pub.publish(configure.imu_message(self.imu, s).encode(), t)
        if self._truth_pub is not None and s.position is not None and s.linear_velocity is not None:
            self._truth_pub.publish(conversions.ground_truth(
                t, s.position, s.roll, s.pitch, s.yaw, s.linear_velocity, s.angular_velocity).encode(), t)
            self._report_contact(s)
        if self.lockstep_mode:
            self.lockstep.published(t, time.monotonic())

    def _resend_state(self) -> None:
        """Only ``joint_states`` again: it is what the controller answers; ``/clock`` and
        ``imu`` of the same instant went out already and have not changed."""
        s = self.sim.state
        self._state_pub.publish(self._joint_states(s), s.time_ns)
        self.lockstep.published(s.time_ns, time.monotonic())

    def _publish_first_state(self, now: float) -> None:
        """Time (re)starts: publish once every reader is matched, so none misses this state."""
        assert self._first_state_due is not None
        publishers = [self._clock_pub, self._state_pub, self._imu_pub]
        if self._truth_pub is not None:
            publishers.append(self._truth_pub)
        # Matched for a while, not just once: this node's view of the graph can lag the
        # launcher's, so a reader the launcher saw may not be counted here yet.
        if not all(p.readers_matched() for p in publishers):
            self._matched_since = None
        elif self._matched_since is None:
            self._matched_since = now
        if (self._matched_since is not None and now - self._matched_since >= self.match_stable) \
                or now >= self._first_state_due:
            self._first_state_due = None
            self._matched_since = None
            self._publish_state()

    def _report_contact(self, s: SimulationState) -> None:
        """The rolling model's assumptions at ``s``: a periodic report, a warning per friction
        episode."""
        watch = self.sim.contact_watch
        if s.contact is None or watch is None:
            return
        c = s.contact
        if watch.friction_warnings > self._friction_warnings:
            self._friction_warnings = watch.friction_warnings
            limit = self.params.values["friction_coefficient"]
            self.diagnostics.report(
                DiagnosticStatusMsg.WARN, "friction",
                f"rolling without slip needs a friction ratio of {c.friction_ratio:.3f} at "
                f"t = {c.time:.3f} s, above friction_coefficient {limit:g}: a real floor would let "
                "the hull slip",
                s.time_ns, {"friction_ratio": f"{c.friction_ratio:.4f}"})
        if s.time_ns >= self._next_contact_report_ns:
            self._next_contact_report_ns = s.time_ns + CONTACT_REPORT_PERIOD_NS
            self.diagnostics.report(
                DiagnosticStatusMsg.OK, "contact", "rolling contact within the model's assumptions",
                s.time_ns, {"normal_force_N": f"{c.normal_force:.4f}",
                            "friction_ratio": f"{c.friction_ratio:.4f}",
                            "peak_friction_ratio": f"{watch.worst_friction_ratio:.4f}",
                            "tilt_deg": f"{math.degrees(c.tilt):.3f}",
                            "leg1_clearance_m": f"{c.clearance[0]:.4f}",
                            "leg2_clearance_m": f"{c.clearance[1]:.4f}"}, log=False)

    def _step(self, torques: tuple[float, float]) -> None:
        try:
            state = self.sim.advance(torques, self.step_ns)
        except AssumptionError as exc:
            # The model no longer describes the robot: report it and end the run.
            self.diagnostics.report(DiagnosticStatusMsg.ERROR, "model assumption", str(exc),
                                    self.sim.state.time_ns)
            self.paused = True
            self.exit_reason = f"simulator: {exc}"
            return
        except DivergenceError as exc:
            self.diagnostics.report(DiagnosticStatusMsg.ERROR, "divergence",
                                    f"{exc}; reset to rest at the initial pose, time runs on",
                                    self.sim.state.time_ns)
            self.sim.reset(keep_time=True)
            state = self.sim.advance((0.0, 0.0), self.step_ns)
        self.steps += 1
        if self.steps == COMPILED_AFTER:
            start_loading_compiled_rk4()
        self._publish_state(state)

    # -- commands in ----------------------------------------------------------------------------

    def _on_command(self, data: bytes) -> None:
        try:
            msg = JointStateMsg.decode(data)
            torques = self.sim.limit(command_torques(msg.name, msg.effort))
        except (CdrError, CommandError) as exc:
            self.diagnostics.report(DiagnosticStatusMsg.WARN, "rejected command", str(exc),
                                    self.sim.state.time_ns)
            return
        if self.lockstep_mode:
            if not self.paused and self.lockstep.steps_on(msg.stamp_ns):
                self._step(torques)
        else:
            self.loop.command_received(msg.stamp_ns)
            self._command = torques
            self.watchdog.received(time.monotonic())

    # -- timer: realtime stepping, lockstep resend ---------------------------------------------

    def _on_timer(self) -> None:
        if self.paused:
            return
        now = time.monotonic()
        if self.lockstep_mode:
            if self._first_state_due is not None:
                self._publish_first_state(now)
                return
            if self.lockstep.resend_due(now):
                self._resend_state()
            stalled = self.lockstep.stalled_for(now)
            if stalled is not None:
                self.diagnostics.report(
                    DiagnosticStatusMsg.WARN, "lockstep stalled",
                    f"no command answers the state at t = {self.sim.state.time:.3f} s for "
                    f"{stalled:.1f} s: is a gait_controller running and subscribed?",
                    self.sim.state.time_ns, {"waited_s": f"{stalled:.1f}"})
            return
        self.loop.tick(now, 1.0 / float(self.params.values["publish_rate"]), self.sim.state.time_ns)
        if now - self._last_report >= REPORT_PERIOD:
            self._report_loop()
        torques = self._command
        stale, tripped = self.watchdog.expired(now)
        if tripped:
            age = self.watchdog.age(now)
            self.diagnostics.report(
                DiagnosticStatusMsg.WARN, "command watchdog",
                f"no command for {age:.3f} s (> command_timeout): zero torque",
                self.sim.state.time_ns, {"age_s": f"{age:.3f}"})
        if stale:
            torques = (0.0, 0.0)
        self._step(torques)

    def _report_loop(self) -> None:
        self._last_report = time.monotonic()
        values = {**self.loop.values(), "watchdog_trips": self.watchdog.trips}
        self.diagnostics.report(DiagnosticStatusMsg.OK, "realtime loop", "command loop statistics",
                                self.sim.state.time_ns, values, log=False)

    def on_shutdown(self) -> None:
        if not self.lockstep_mode:
            self._report_loop()

    # -- services -------------------------------------------------------------------------------

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.sim.reset(keep_time=True)
        self._command = (0.0, 0.0)
        self._publish_state()
        response.success = True
        response.message = f"reset to rest at legs {self.sim.initial_legs}; time continues at " \
                           f"{self.sim.state.time:.3f} s"
        return response

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self.paused = bool(request.data)
        if self.paused:
            self.lockstep.pause()
            if not self.lockstep_mode:
                self._report_loop()
        else:
            self.watchdog.rearm(time.monotonic())  # do not trip the watchdog for the pause itself
            if self.lockstep_mode:
                self._first_state_due = time.monotonic() + MATCH_WAIT
                self._publish_first_state(time.monotonic())
        response.success = True
        response.message = "paused" if self.paused else "running"
        return response


def main(args: list[str] | None = None) -> int:
    return spin_node(SimulatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
