"""The ``simulator`` node: RRRobot's hardware stand-in on ROS 2.

It owns the simulation clock and publishes ``/clock``, ``joint_states`` (legs, then the passive
body joints) and ``imu``, all stamped with the simulated measurement time, and takes leg
torques on ``joint_commands``. The constrained models have no position, so ``ground_truth``
is not published by them.

Modes (parameter ``lockstep``):

- lockstep: after publishing the state at t_k the simulator waits for the command stamped
  t_k, then holds it for one step (1 / ``publish_rate``) and publishes t_k+1. Deterministic:
  the same parameters give the same state sequence. If no answer comes within
  ``LOCKSTEP_RESEND`` s of wall time, the state is sent again (a controller that joined late,
  a lost sample).
- realtime: a wall-clock timer steps at ``publish_rate`` with the latest command; a command
  older than ``command_timeout`` (wall time) becomes zero torque, reported on /diagnostics.

Services: ``~/reset`` (std_srvs/Trigger) puts the robot back at rest at its initial pose while
time keeps running (a clock that jumps back confuses every node on sim time);
``~/pause`` (std_srvs/SetBool) stops and restarts time.
"""

from __future__ import annotations

import math
import time
from typing import Any

from rclpy.node import Node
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
from rrrobot_sim.models import Model
from rrrobot_sim.parameters import RobotParameters
from rrrobot_sim.simulation import NANOSECONDS, CommandError, DivergenceError, Simulation

REPORT_PERIOD = 5.0
"""Wall seconds between realtime loop statistics on /diagnostics."""
LOCKSTEP_RESEND = 0.5
"""Wall seconds without an answer before lockstep publishes the same state again."""
LOCKSTEP_FIRST_RESEND = 0.05
"""The same before the first answer: discovery takes tens of milliseconds."""


class RealtimeLoopStats:
    """Wall-clock period jitter of the realtime loop and the fate of each command.

    A command is *dropped* when a newer one replaces it before any step used it, and a step
    is *late* when the newest command it has answers a state older than the previous one.
    """

    def __init__(self) -> None:
        self._last_tick: float | None = None
        self.jitter: list[float] = []
        self.dropped = 0
        self.late = 0
        self.commands = 0
        self._pending = False
        self._latest_stamp = -1
        self._previous_state_ns = -1

    def command_received(self, stamp_ns: int) -> None:
        self.commands += 1
        if self._pending:
            self.dropped += 1
        self._pending = True
        self._latest_stamp = stamp_ns

    def tick(self, now: float, period: float, state_ns: int) -> None:
        if self._last_tick is not None:
            self.jitter.append(abs(now - self._last_tick - period))
        if self._previous_state_ns >= 0 and self._latest_stamp < self._previous_state_ns:
            self.late += 1
        self._last_tick = now
        self._pending = False
        self._previous_state_ns = state_ns

    def values(self) -> dict[str, str]:
        ordered = sorted(self.jitter)
        p99 = ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))] if ordered else 0.0
        return {"period_jitter_p99_ms": f"{p99 * 1e3:.4f}",
                "period_jitter_max_ms": f"{(ordered[-1] if ordered else 0.0) * 1e3:.4f}",
                "ticks": str(len(ordered) + (1 if self._last_tick is not None else 0)),
                "commands": str(self.commands), "dropped_commands": str(self.dropped),
                "late_steps": str(self.late)}


class SimulatorNode(Node):
    def __init__(self) -> None:
        super().__init__("simulator")
        self.params = ParameterBinder(self, SIMULATOR, self._on_parameters)
        v = self.params.values
        legs = v["initial_leg_angles"] or [0.0, 0.0]
        self.sim = Simulation.from_values(v, (legs[0], legs[1]))
        self.diagnostics = Diagnostics(self, "rrrobot_sim")
        # Lockstep may wait for a slow reader (that is what makes recording lossless); a
        # wall-clock loop must not, so realtime publishes with a deep last-N history.
        lockstep = bool(v["lockstep"])
        self._clock_pub, self._state_pub, self._imu_pub = (
            RawPublisher(self, topic, may_block=lockstep, diagnostics=self.diagnostics)
            for topic in (names.CLOCK, names.JOINT_STATES, names.IMU))
        self.create_subscription(msg_type(names.JOINT_COMMANDS), names.JOINT_COMMANDS, self._on_command,
                                 topic_qos(names.JOINT_COMMANDS), raw=True)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/pause", self._on_pause)
        self.paused = bool(v["start_paused"])
        self._command = (0.0, 0.0)
        self._command_wall = -math.inf
        self._watchdog_tripped = False
        self._last_publish_wall = time.monotonic()
        self.steps = 0
        self.watchdog_trips = 0
        self.loop = RealtimeLoopStats()
        self._last_report = time.monotonic()
        self._timer = self.create_timer(self._timer_period(), self._on_timer)
        if not self.paused:
            self._publish_state()
        mode = "lockstep" if v["lockstep"] else "realtime"
        self.get_logger().info(f"{v['model']} model, {mode}, {v['publish_rate']:g} Hz steps, "
                               f"RK4 at {v['physics_rate']:g} Hz")

    # -- parameters ---------------------------------------------------------------------------

    def _timer_period(self) -> float:
        v = self.params.values
        return LOCKSTEP_FIRST_RESEND if v["lockstep"] else 1.0 / v["publish_rate"]

    def _on_parameters(self, changes: dict[str, Any]) -> None:
        merged = {**self.params.values, **changes}
        if {"roll_damping", "yaw_damping"} & changes.keys():
            self.sim.reconfigure(model=Model(merged["model"], RobotParameters.from_values(merged)))
        if "physics_rate" in changes or "torque_limit" in changes:
            self.sim.reconfigure(physics_rate=merged["physics_rate"], torque_limit=merged["torque_limit"])
        if "initial_leg_angles" in changes:
            legs = merged["initial_leg_angles"] or [0.0, 0.0]
            self.sim.initial_legs = (legs[0], legs[1])
        if {"lockstep", "publish_rate"} & changes.keys():
            self.params.values.update(changes)  # the new timer period depends on them
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(self._timer_period(), self._on_timer)

    # -- state out ------------------------------------------------------------------------------

    @property
    def step_ns(self) -> int:
        return round(NANOSECONDS / float(self.params.values["publish_rate"]))

    def _publish_state(self) -> None:
        s = self.sim.state
        t = s.time_ns
        # joint_states first: it is what the controller answers, the lockstep critical path.
        self._state_pub.publish(conversions.joint_state(
            t, self.sim.model.name, s.legs, s.leg_rates, s.effort, s.roll, s.yaw, s.roll_rate,
            s.yaw_rate).encode(), t)
        if self.params.values["publish_clock"]:
            self._clock_pub.publish(ClockMsg(t).encode(), t)
        self._imu_pub.publish(conversions.imu(t, s.roll, s.yaw, s.angular_velocity).encode(), t)
        self._last_publish_wall = time.monotonic()

    def _step(self, torques: tuple[float, float]) -> None:
        try:
            self.sim.advance(torques, self.step_ns)
        except DivergenceError as exc:
            self.diagnostics.report(DiagnosticStatusMsg.ERROR, "divergence",
                                    f"{exc}; reset to the initial pose", self.sim.state.time_ns)
            self.sim.reset(keep_time=True)
        self.steps += 1
        self._publish_state()

    # -- commands in ----------------------------------------------------------------------------

    def _on_command(self, data: bytes) -> None:
        stamp = self.sim.state.time_ns
        try:
            msg = JointStateMsg.decode(data)
            torques = self._torques(msg)
        except (CdrError, CommandError) as exc:
            self.diagnostics.report(DiagnosticStatusMsg.WARN, "rejected command", str(exc), stamp)
            return
        if self.params.values["lockstep"]:
            if self.paused or msg.stamp_ns != stamp:
                return  # an answer to an older state, or time is stopped
            self._step(torques)
        else:
            self.loop.command_received(msg.stamp_ns)
            self._command = torques
            self._command_wall = time.monotonic()

    def _torques(self, msg: JointStateMsg) -> tuple[float, float]:
        if len(msg.effort) != len(msg.name):
            raise CommandError(f"{len(msg.name)} joint names but {len(msg.effort)} efforts")
        unknown = set(msg.name) - set(names.LEG_JOINTS)
        if unknown:
            raise CommandError(f"unknown joints {sorted(unknown)}; expected {list(names.LEG_JOINTS)}")
        try:
            torques = conversions.legs_of(msg, "effort")
        except KeyError:
            raise CommandError(f"command must set both {list(names.LEG_JOINTS)}, "
                               f"got {list(msg.name)}") from None
        return self.sim.limit(torques)

    # -- timer: realtime stepping, lockstep resend ---------------------------------------------

    def _on_timer(self) -> None:
        if self.paused:
            return
        if self.params.values["lockstep"]:
            resend = LOCKSTEP_RESEND if self.steps else LOCKSTEP_FIRST_RESEND
            if time.monotonic() - self._last_publish_wall >= resend:
                self._publish_state()
            return
        now = time.monotonic()
        self.loop.tick(now, 1.0 / float(self.params.values["publish_rate"]), self.sim.state.time_ns)
        if now - self._last_report >= REPORT_PERIOD:
            self._report_loop()
        torques = self._command
        age = now - self._command_wall
        if age > self.params.values["command_timeout"]:
            if not self._watchdog_tripped and math.isfinite(age):
                self.watchdog_trips += 1
                self.diagnostics.report(
                    DiagnosticStatusMsg.WARN, "command watchdog",
                    f"no command for {age:.3f} s (> command_timeout): zero torque",
                    self.sim.state.time_ns, {"age_s": f"{age:.3f}"})
            self._watchdog_tripped = True
            torques = (0.0, 0.0)
        else:
            self._watchdog_tripped = False
        self._step(torques)

    def _report_loop(self) -> None:
        self._last_report = time.monotonic()
        values = {**self.loop.values(), "watchdog_trips": self.watchdog_trips}
        self.diagnostics.report(DiagnosticStatusMsg.OK, "realtime loop", "command loop statistics",
                                self.sim.state.time_ns, values, log=False)

    def on_shutdown(self) -> None:
        if not self.params.values["lockstep"]:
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
        if self.paused and not self.params.values["lockstep"]:
            self._report_loop()
        if not self.paused:
            self._command_wall = time.monotonic()  # do not trip the watchdog for the pause itself
            if self.params.values["lockstep"]:
                self._publish_state()
        response.success = True
        response.message = "paused" if self.paused else "running"
        return response


def main(args: list[str] | None = None) -> int:
    return spin_node(SimulatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
