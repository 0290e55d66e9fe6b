"""The ``gait_controller`` node: tracks the selected gait with the PD law, on sim time.

It answers ``joint_states`` with ``joint_commands`` stamped with the time of the state it
answers (at most ``control_rate`` answers per sim second, and every state of a simulator in
lockstep: :mod:`rrrobot_gaits.answering`), and publishes the reference on ``gait_reference``.
Time going back (a restarted simulator, a replayed bag) restarts the gait, said once.
The gait changes at runtime through the ``gait`` topic (from latched writers, such as teleop,
and plain ones, such as ``ros2 topic pub``) or the ``gait`` parameter, which always names the
gait that runs; a change starts with a smooth move from the current pose, and naming the gait
that runs already changes nothing. ``leg_targets`` drive the ``manual`` gait; gains and Gait
3's shape are retunable live. Unknown gait names and bad targets are refused with the list of
valid gaits (log and /diagnostics) and the current gait goes on. On shutdown it sends a zero
torque command and waits (at most 0.5 s) until the simulator has acknowledged it.

Steering (:mod:`rrrobot_gaits.steering`) lives here too: ``cmd_vel`` (TwistStamped, or Twist
with ``enable_stamped_cmd_vel`` false) and ``goal_pose`` (or the ``goal`` parameter) choose
among the library's measured gaits, with ``odom`` as the estimate. Go-to-goal is not a separate
node publishing ``cmd_vel`` because the final approach is counted in gait cycles: only the node
that knows the running gait's phase and each gait's step can stop a cycle short of
overshooting, and a velocity stream cannot say "three more cycles". The end of a goal (reached,
or no gait gets closer) is said on /diagnostics (``goal``).
"""

from __future__ import annotations

import math
from typing import Any

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter

from rrrobot_gaits import configure
from rrrobot_gaits.answering import AnswerPolicy
from rrrobot_gaits.gaits import GaitError
from rrrobot_gaits.steering import BodyPose
from rrrobot_msgs_py import conversions, names
from rrrobot_msgs_py.cdr import CdrError
from rrrobot_msgs_py.messages import (
    DiagnosticStatusMsg,
    JointStateMsg,
    OdometryMsg,
    PoseStampedMsg,
    StringMsg,
    TwistMsg,
    TwistStampedMsg,
)
from rrrobot_msgs_py.parameters import GAIT_CONTROLLER
from rrrobot_msgs_py.qos import LATCHED_PLAIN_READER
from rrrobot_msgs_py.ros import (
    Diagnostics,
    ParameterBinder,
    RawPublisher,
    message_class,
    msg_type,
    qos_profile,
    spin_node,
    topic_qos,
)

NANOSECONDS = 1_000_000_000
SHUTDOWN_ACK_TIMEOUT = 0.5
"""Seconds the node waits on its way out for the readers to acknowledge the zero command: a
live reader on the host acknowledges within milliseconds (tenths of a second on a loaded
machine), and a node killed together with the simulator (its launcher died) must still be
gone within a second."""


class GaitControllerNode(Node):
    PARAMETER_TABLE = GAIT_CONTROLLER

    def __init__(self, cli_args: list[str] | None = None) -> None:
        super().__init__("gait_controller", cli_args=cli_args)
        self.params = ParameterBinder(self, GAIT_CONTROLLER, self._on_parameters)
        v = self.params.values
        try:  # an unknown gait or a bad gait file at start-up: one line, exit status 2
            self.controller = configure.controller(v)
            self.steering = configure.steering(v, self.controller.library or configure.library(v))
        except GaitError as exc:
            raise SystemExit(f"gait_controller: {exc}") from exc
        self.answers = AnswerPolicy(v["control_rate"], lockstep=bool(v["lockstep"]))
        self.diagnostics = Diagnostics(self, "rrrobot_gaits")
        # Never keep-all, even in lockstep: a keep-all writer here was seen to stop reaching
        # the launcher's recorder mid-run (1 run in 3) while the simulator went on.
        self._command_pub = RawPublisher(self, names.JOINT_COMMANDS, diagnostics=self.diagnostics)
        self._reference_pub = RawPublisher(self, names.GAIT_REFERENCE, diagnostics=self.diagnostics)
        self.create_subscription(msg_type(names.JOINT_STATES), names.JOINT_STATES, self._on_state,
                                 topic_qos(names.JOINT_STATES), raw=True)
        # Latched writers (teleop, the launcher) and plain ones (`ros2 topic pub`) alike; a
        # latched sample heard by both readers selects its gait once (controller.request).
        self.create_subscription(msg_type(names.GAIT), names.GAIT, self._on_gait_topic,
                                 topic_qos(names.GAIT), raw=True,
                                 event_callbacks=SubscriptionEventCallbacks(incompatible_qos=_plain_writer))
        self.create_subscription(msg_type(names.GAIT), names.GAIT, self._on_gait_topic,
                                 qos_profile(LATCHED_PLAIN_READER), raw=True)
        self.create_subscription(msg_type(names.LEG_TARGETS), names.LEG_TARGETS, self._on_targets,
                                 topic_qos(names.LEG_TARGETS), raw=True)
        self._stamped_cmd_vel = bool(v["enable_stamped_cmd_vel"])
        cmd_vel_type = msg_type(names.CMD_VEL) if self._stamped_cmd_vel else \
            message_class(names.CMD_VEL_UNSTAMPED_TYPE)
        self.create_subscription(cmd_vel_type, names.CMD_VEL, self._on_cmd_vel,
                                 topic_qos(names.CMD_VEL), raw=True)
        self.create_subscription(msg_type(names.GOAL_POSE), names.GOAL_POSE, self._on_goal_pose,
                                 topic_qos(names.GOAL_POSE), raw=True)
        self.create_subscription(msg_type(names.ODOM), names.ODOM, self._on_odom,
                                 topic_qos(names.ODOM), raw=True)
        self._pose: BodyPose | None = None
        self._goal_said = False
        self._future_said = False
        self._last_state: JointStateMsg | None = None
        self.get_logger().info(f"tracking {v['gait']} (kp {v['kp']:g}, kd {v['kd']:g}), "
                               f"at most {v['control_rate']:g} Hz")

    # -- helpers --------------------------------------------------------------------------------

    def _now(self) -> tuple[float, tuple[float, float]]:
        """Time of the latest state (s) and the legs' pose then."""
        if self._last_state is None:
            return self.get_clock().now().nanoseconds / NANOSECONDS, (0.0, 0.0)
        # Only states with both legs are kept, so this cannot miss.
        return (self._last_state.stamp_ns / NANOSECONDS,
                conversions.legs_of(self._last_state, "position"))

    def _reject(self, key: str, message: str) -> None:
        stamp = self._last_state.stamp_ns if self._last_state else 0
        self.diagnostics.report(DiagnosticStatusMsg.WARN, key, message, stamp)

    # -- inputs ---------------------------------------------------------------------------------

    def _on_state(self, data: bytes) -> None:
        try:
            msg = JointStateMsg.decode(data)
        except CdrError as exc:
            self._reject("rejected joint_states", str(exc))
            return
        try:
            legs = conversions.legs_of(msg, "position")
            rates = conversions.legs_of(msg, "velocity")
        except KeyError:
            self._reject("rejected joint_states", f"joint_states lacks {list(names.LEG_JOINTS)}")
            return
        if not all(math.isfinite(x) for x in (*legs, *rates)):
            self._reject("rejected joint_states", "non-finite leg state")
            return
        self._last_state = msg
        decision = self.answers.decide(msg.stamp_ns)
        t = msg.stamp_ns / NANOSECONDS
        if decision.time_went_back:
            self.controller = configure.controller({**self.params.values, "gait": self.controller.gait_name})
            self.steering = configure.steering(self.params.values, configure.library(self.params.values))
            self._pose, self._goal_said = None, False
            self.diagnostics.report(DiagnosticStatusMsg.WARN, "time went back",
                                    f"sim time jumped back to {t:.3f} s (a restarted simulator or a "
                                    f"replayed bag): {self.controller.gait_name} starts afresh", msg.stamp_ns)
        if decision.lockstep_detected:
            self.get_logger().info(f"the simulator resent a state this controller skipped: it is in "
                                   f"lockstep, so every state is answered (control_rate "
                                   f"{self.params.values['control_rate']:g} Hz is below its state rate)")
        if not decision.answer:
            return
        if self.steering is not None:
            self._steer(t, legs, msg.stamp_ns)
        torques, reference = self.controller.command(t, legs, rates)
        self._command_pub.publish(conversions.leg_command(msg.stamp_ns, torques).encode())
        self._reference_pub.publish(conversions.leg_reference(
            msg.stamp_ns, reference.position, reference.velocity).encode())

    def _steer(self, t: float, legs: tuple[float, float], stamp_ns: int) -> None:
        assert self.steering is not None
        said = self.steering.reason
        started = self.steering.update(t, self.controller, legs, self._pose)
        if started is not None or self.steering.reason != said:
            self.get_logger().info(f"steering: {self.steering.reason} at t = {t:.3f} s")
        if started is not None:
            self.set_parameters([Parameter("gait", Parameter.Type.STRING, started)])
        if self.steering.goal_done and not self._goal_said:
            self._goal_said = True
            level = DiagnosticStatusMsg.OK if self.steering.goal_reached else DiagnosticStatusMsg.WARN
            goal = self.steering.goal or (math.nan, math.nan)
            self.diagnostics.report(level, "goal", self.steering.reason, stamp_ns,
                                    {"goal_x": goal[0], "goal_y": goal[1],
                                     "reached": self.steering.goal_reached}, log=False)

    def _on_odom(self, data: bytes) -> None:
        try:
            odometry = OdometryMsg.decode(data)
            self._pose = BodyPose(*conversions.planar_pose(odometry), time=odometry.stamp_ns / NANOSECONDS)
        except CdrError as exc:
            self._reject("rejected odom", str(exc))

    def _on_cmd_vel(self, data: bytes) -> None:
        try:
            if self._stamped_cmd_vel:
                stamped = TwistStampedMsg.decode(data)
                twist, stamp_ns = stamped.twist, stamped.stamp_ns
            else:
                twist, stamp_ns = TwistMsg.decode(data), 0
        except CdrError as exc:
            self._reject("rejected cmd_vel", str(exc))
            return
        if self.steering is None:
            self._reject("rejected cmd_vel", "no library gait has a measured motion to steer with")
            return
        now, _ = self._now()
        # A stamp says when the command was meant (diff_drive_controller ages it by its stamp);
        # an unstamped or zero-stamped one counts from its arrival, and so does one from the
        # future (a publisher on the wall clock while the stack runs on sim time), said once.
        t = stamp_ns / NANOSECONDS if stamp_ns else now
        if t > now + self.steering.settings.cmd_vel_timeout:
            if not self._future_said:
                self._future_said = True
                self._reject("cmd_vel clock", f"cmd_vel stamped {t:.3f} s, ahead of sim time {now:.3f} s "
                             "(a publisher without use_sim_time?): aged from its arrival instead")
            t = now
        try:
            self.steering.command_velocity(t, (twist.linear[0], twist.linear[1]), twist.angular[2],
                                           self._pose)
        except GaitError as exc:
            self._reject("rejected cmd_vel", str(exc))

    def _on_goal_pose(self, data: bytes) -> None:
        try:
            goal = PoseStampedMsg.decode(data)
        except CdrError as exc:
            self._reject("rejected goal_pose", str(exc))
            return
        odom_frame = names.ODOM_FRAME
        if goal.frame_id not in ("", odom_frame):
            self._reject("rejected goal_pose", f"goal_pose must be in {odom_frame!r}, got {goal.frame_id!r}")
            return
        # Through the parameter, which always names the goal in force (its callback sets it).
        result = self.set_parameters([Parameter("goal", Parameter.Type.DOUBLE_ARRAY,
                                                [goal.position[0], goal.position[1]])])[0]
        if not result.successful:
            self._reject("rejected goal_pose", result.reason)

    def _set_goal(self, x: float, y: float) -> None:
        if self.steering is None:
            self._reject("rejected goal", "no library gait has a measured motion to steer with")
            return
        try:
            self.steering.set_goal(x, y)
        except GaitError as exc:
            self._reject("rejected goal", str(exc))
            return
        self._goal_said = False
        self.get_logger().info(f"steering: goal ({x:.4f}, {y:.4f}) m in {names.ODOM_FRAME}")

    def _on_gait_topic(self, data: bytes) -> None:
        try:
            name = StringMsg.decode(data).data
        except CdrError as exc:
            self._reject("rejected gait", str(exc))
            return
        t, pose = self._now()
        try:
            changed = self.controller.request(name, t, pose)
        except GaitError as exc:
            self._reject("rejected gait", str(exc))
            return
        if changed:
            self.get_logger().info(f"gait {name} from legs ({pose[0]:.3f}, {pose[1]:.3f}) at t = {t:.3f} s")
            # The parameter says which gait runs, whoever chose it (its callback finds the
            # gait running and changes nothing).
            self.set_parameters([Parameter("gait", Parameter.Type.STRING, name)])

    def _on_targets(self, data: bytes) -> None:
        try:
            msg = JointStateMsg.decode(data)
            targets = conversions.legs_of(msg, "position")
            t, _ = self._now()
            self.controller.set_leg_targets(targets, t)
        except KeyError:
            self._reject("rejected leg_targets", f"leg_targets needs positions for {list(names.LEG_JOINTS)}")
        except (CdrError, GaitError) as exc:
            self._reject("rejected leg_targets", str(exc))

    def _on_parameters(self, changes: dict[str, Any]) -> None:
        merged = {**self.params.values, **changes}
        if configure.GAIN_PARAMETERS & changes.keys():
            self.controller.set_gains(configure.gains(merged))
        if "control_rate" in changes:
            self.answers.set_rate(merged["control_rate"])
        if "cycles" in changes:
            self.controller.cycles = merged["cycles"]
        if configure.GAIT3_PARAMETERS & changes.keys():
            t, pose = self._now()
            self.controller.set_gait3(configure.gait3_settings(merged), t, pose)
        if "gait" in changes:
            t, pose = self._now()
            self.controller.request(merged["gait"], t, pose)  # GaitError refuses the change
        if self.steering is not None and configure.STEERING_PARAMETERS & changes.keys():
            self.steering.settings = configure.steering_settings(merged)
        if "goal" in changes:
            if merged["goal"]:
                self._set_goal(merged["goal"][0], merged["goal"][1])
            elif self.steering is not None:
                self.steering.cancel()

    def on_shutdown(self) -> None:
        """Leave the motors unpowered: a zero command answering the last state, and wait
        (bounded) until every reader has acknowledged it."""
        stamp = self._last_state.stamp_ns if self._last_state else 0
        self._command_pub.publish(conversions.leg_command(stamp, (0.0, 0.0)).encode())
        if self._command_pub.wait_for_acknowledgement(SHUTDOWN_ACK_TIMEOUT):
            self.get_logger().info("zero torque command acknowledged")
        else:
            self.get_logger().warning(f"zero torque command not acknowledged within "
                                      f"{SHUTDOWN_ACK_TIMEOUT:g} s")


def _plain_writer(event: object) -> None:
    """A plain writer on ``gait`` does not match the latched reader; the plain reader
    takes its samples, so rclpy's warning about it would be noise."""


def main(args: list[str] | None = None) -> int:
    return spin_node(GaitControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
