"""``teleop_keyboard``: drive RRRobot from a terminal, as the paper's authors drove the prototype.

Keys drive ``cmd_vel`` as teleop_twist_keyboard's do (i j l , u o m . and, holonomic, the
shifted ones; k stops), repeated while in force so the gait controller's ``cmd_vel_timeout``
does not stop it; the steering turns them into library gaits. Other keys select gaits
(published on the latched ``gait`` topic) -- built-in ones, and the gait library's
(docs/gait-files.md: RRROBOT_GAIT_PATH and the installed library) in turn -- nudge the legs in
``manual`` mode (``leg_targets``), and scale Gait 3's amplitude and frequency (parameters of
the gait controller). On exit the robot is left holding its pose.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import sys
import termios
import time
import tty
from typing import TextIO

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from rrrobot_gaits.gaits import GaitError
from rrrobot_gaits.library import GaitLibrary
from rrrobot_msgs_py import names
from rrrobot_msgs_py.conversions import legs_of
from rrrobot_msgs_py.messages import JointStateMsg, StringMsg, TwistMsg, TwistStampedMsg
from rrrobot_msgs_py.parameters import GAIT_CONTROLLER
from rrrobot_msgs_py.ros import (
    ParameterBinder,
    RawPublisher,
    StopRequest,
    make_executor,
    msg_type,
    node_help,
    topic_qos,
    wants_help,
)

GAIT_KEYS = {"1": "yaw_bracket", "2": "gait1", "3": "gait1_prime", "4": "gait2", "5": "gait2_prime",
             "6": "gait3", "7": "translate", "h": "hold", " ": "hold", "p": "manual"}
TWIST_KEYS = {
    # teleop_twist_keyboard's bindings: (linear x, linear y, angular z) in units of the speeds.
    "i": (1, 0, 0), "o": (1, 0, -1), "j": (0, 0, 1), "l": (0, 0, -1), "u": (1, 0, 1),
    ",": (-1, 0, 0), ".": (-1, 0, 1), "m": (-1, 0, -1), "k": (0, 0, 0),
    "I": (1, 0, 0), "O": (1, -1, 0), "J": (0, 1, 0), "L": (0, -1, 0), "U": (1, 1, 0),
    "<": (-1, 0, 0), ">": (-1, -1, 0), "M": (-1, 1, 0), "K": (0, 0, 0),
}
LINEAR_SPEED = 0.5
"""m/s, teleop_twist_keyboard's default; the steering takes the direction, the gait the speed."""
ANGULAR_SPEED = 1.0
"""rad/s, teleop_twist_keyboard's default."""
CMD_VEL_REPEAT = 0.1
"""Seconds between repeats of the command in force (well inside ``cmd_vel_timeout``)."""
LEG_KEYS = {"q": (0, +1), "a": (0, -1), "w": (1, +1), "s": (1, -1)}
LEG_STEP = 0.1
SCALE = 1.25
SHUTDOWN_ACK_TIMEOUT = 1.0
"""Seconds teleop waits on its way out for the gait controller to acknowledge the hold."""

HELP = f"""RRRobot teleop -- keys:
  cmd_vel (as teleop_twist_keyboard):   u i o    holonomic:  U I O
                                        j k l                J K L
                                        m , .                M < >     k / K: stop
  1 yaw_bracket  2 gait1  3 gait1_prime  4 gait2  5 gait2_prime  6 gait3  7 translate
  g / G: the next / previous gait of the gait library (rrrobot gaits list)
  h or space: stop cmd_vel and hold the legs where they are      p: manual leg targets
  manual:  q / a  leg 1 up / down,  w / s  leg 2 up / down  ({LEG_STEP} rad a press)
  gait3:   + / -  amplitude x / / {SCALE},   ] / [  frequency x / / {SCALE}
  ?: this help      x or Ctrl-C: quit (the robot is left holding)"""
TELEOP_PARAMETERS = {"enable_stamped_cmd_vel": GAIT_CONTROLLER["enable_stamped_cmd_vel"]}
"""Teleop publishes cmd_vel as the gait controller reads it (the same parameter name)."""


class TeleopNode(Node):
    def __init__(self, out: TextIO) -> None:
        super().__init__("teleop_keyboard")
        binder = ParameterBinder(self, TELEOP_PARAMETERS, lambda changes: None)
        self.out = out
        self._stamped = bool(binder.values["enable_stamped_cmd_vel"])
        self._cmd_vel_pub = RawPublisher(
            self, names.CMD_VEL, type_name=None if self._stamped else names.CMD_VEL_UNSTAMPED_TYPE)
        self.twist: tuple[float, float, float] | None = None
        """The cmd_vel in force (repeated), None when teleop is not driving it."""
        self._sent = -math.inf
        self._gait_pub = RawPublisher(self, names.GAIT)
        self._targets_pub = RawPublisher(self, names.LEG_TARGETS)
        self.create_subscription(msg_type(names.JOINT_STATES), names.JOINT_STATES, self._on_state,
                                 topic_qos(names.JOINT_STATES), raw=True)
        self._params = AsyncParameterClient(self, "gait_controller")
        self.legs: tuple[float, float] | None = None
        self.targets: list[float] | None = None
        self.gait = "?"
        self.amplitude: float = GAIT_CONTROLLER["amplitude"].default
        self.frequency: float = GAIT_CONTROLLER["frequency"].default
        self.library: tuple[str, ...] = ()
        self._library_index: int | None = None
        try:
            self.library = GaitLibrary.default().names()
        except GaitError as exc:  # the controller refuses the same file; teleop still drives
            self.say(f"gait library not read: {exc}")

    def _on_state(self, raw: bytes) -> None:
        # A state without the legs says nothing about where they are: keep the last pose.
        with contextlib.suppress(KeyError):
            self.legs = legs_of(JointStateMsg.decode(raw), "position")

    def say(self, text: str) -> None:
        self.out.write(text.replace("\n", "\r\n") + "\r\n")
        self.out.flush()

    def drive(self, key: str) -> None:
        """Put the twist of a teleop_twist_keyboard key in force (k: stop)."""
        x, y, z = TWIST_KEYS[key]
        self.twist = (x * LINEAR_SPEED, y * LINEAR_SPEED, z * ANGULAR_SPEED)
        self.send_twist(time.monotonic())
        self.say(f"cmd_vel: linear ({self.twist[0]:+.2f}, {self.twist[1]:+.2f}) m/s, "
                 f"angular {self.twist[2]:+.2f} rad/s")

    def send_twist(self, now: float) -> None:
        """Publish the twist in force (stamped with the node's sim time, or as a plain Twist)."""
        if self.twist is None:
            return
        twist = TwistMsg((self.twist[0], self.twist[1], 0.0), (0.0, 0.0, self.twist[2]))
        stamp = self.get_clock().now().nanoseconds
        self._cmd_vel_pub.publish(TwistStampedMsg(stamp, names.BASE_FRAME, twist).encode()
                                  if self._stamped else twist.encode())
        self._sent = now

    def repeat_twist(self, now: float) -> None:
        """Repeat a moving twist every CMD_VEL_REPEAT seconds (a zero one was sent once)."""
        if self.twist is not None and any(self.twist) and now - self._sent >= CMD_VEL_REPEAT:
            self.send_twist(now)

    def stop_driving(self) -> None:
        """A zero cmd_vel, once: the steering holds and leaves the gait selection alone."""
        if self.twist is not None:
            self.twist = (0.0, 0.0, 0.0)
            self.send_twist(time.monotonic())
            self.twist = None

    def select_gait(self, name: str) -> None:
        self.stop_driving()
        self.gait = name
        self._gait_pub.publish(StringMsg(name).encode())
        if name == "manual":
            self.targets = list(self.legs) if self.legs else [0.0, 0.0]
        self.say(f"gait: {name}")

    def nudge(self, leg: int, sign: int) -> None:
        if self.gait != "manual" or self.targets is None:
            self.say("leg keys work in manual mode: press p first")
            return
        self.targets[leg] += sign * LEG_STEP
        self._targets_pub.publish(JointStateMsg(0, names.LEG_JOINTS,
                                                position=(self.targets[0], self.targets[1])).encode())
        self.say(f"leg targets: ({self.targets[0]:+.2f}, {self.targets[1]:+.2f}) rad")

    def scale_gait3(self, amplitude: float = 1.0, frequency: float = 1.0) -> None:
        self.amplitude = min(math.pi, self.amplitude * amplitude)
        self.frequency = min(100.0, self.frequency * frequency)
        if not self._params.services_are_ready():
            self.say("gait_controller parameters are not reachable yet")
            return
        self._params.set_parameters([Parameter("amplitude", Parameter.Type.DOUBLE, self.amplitude),
                                     Parameter("frequency", Parameter.Type.DOUBLE, self.frequency)])
        self.say(f"gait3: amplitude {self.amplitude:.3f} rad, frequency {self.frequency:.3f} rad/s")

    def on_key(self, key: str) -> bool:
        """Act on one key; False to quit."""
        if key in ("x", "\x03", "\x04"):
            return False
        if key in TWIST_KEYS:
            self.drive(key)
        elif key in GAIT_KEYS:
            self.select_gait(GAIT_KEYS[key])
        elif key in "gG":
            if not self.library:
                self.say("the gait library is empty")
            else:
                step = 1 if key == "g" else -1
                # The first press selects the first (g) or the last (G) gait of the library.
                index = (-1 if step > 0 else 0) if self._library_index is None else self._library_index
                self._library_index = (index + step) % len(self.library)
                self.select_gait(self.library[self._library_index])
        elif key in LEG_KEYS:
            self.nudge(*LEG_KEYS[key])
        elif key in "+-":
            self.scale_gait3(amplitude=SCALE if key == "+" else 1 / SCALE)
        elif key in "][":
            self.scale_gait3(frequency=SCALE if key == "]" else 1 / SCALE)
        elif key == "?":
            self.say(HELP)
        else:
            self.say(f"unknown key {key!r}; ? for help")
        return True

    def on_shutdown(self) -> None:
        """Leave the robot holding, once the gait controller has acknowledged it (bounded)."""
        self.stop_driving()
        self._gait_pub.publish(StringMsg("hold").encode())
        if self._gait_pub.wait_for_acknowledgement(SHUTDOWN_ACK_TIMEOUT):
            self.say("left the robot holding; bye")
        else:
            self.say(f"hold not acknowledged within {SHUTDOWN_ACK_TIMEOUT:g} s; bye")


def main(args: list[str] | None = None) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    if wants_help(sys.argv[1:] if args is None else args):
        print(f"{node_help(sys.modules[__name__], TELEOP_PARAMETERS)}\n\n{HELP}")
        return 0
    if not sys.stdin.isatty():
        print("teleop_keyboard needs a terminal (stdin is not a tty)", file=sys.stderr)
        return 2
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopRequest()
    stop.install()
    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    node = TeleopNode(sys.stdout)
    executor = make_executor()
    executor.add_node(node)
    try:
        tty.setcbreak(fd)
        node.say(HELP)
        while not stop.requested and rclpy.ok():
            executor.spin_once(timeout_sec=0.02)
            node.repeat_twist(time.monotonic())
            readable, _, _ = select.select([fd], [], [], 0.02)
            if readable and not node.on_key(os.read(fd, 1).decode(errors="replace")):
                break
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
        node.on_shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
