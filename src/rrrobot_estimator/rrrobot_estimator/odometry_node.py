"""The ``odometry`` node: eq. (5) from ``imu`` to ``odom`` (REP-105: odom -> base_link)."""

from __future__ import annotations

import math
from typing import Any

from rclpy.node import Node
from std_srvs.srv import Trigger

from rrrobot_estimator.unicycle import OdometryError, UnicycleOdometry
from rrrobot_msgs_py import conversions, names
from rrrobot_msgs_py.cdr import CdrError
from rrrobot_msgs_py.messages import DiagnosticStatusMsg, ImuMsg
from rrrobot_msgs_py.parameters import ODOMETRY
from rrrobot_msgs_py.ros import (
    Diagnostics,
    ParameterBinder,
    RawPublisher,
    msg_type,
    sim_time_override,
    spin_node,
    topic_qos,
)

NANOSECONDS = 1_000_000_000


class OdometryNode(Node):
    def __init__(self) -> None:
        super().__init__("odometry", parameter_overrides=sim_time_override())
        self.params = ParameterBinder(self, ODOMETRY, self._on_parameters)
        self.odometry = UnicycleOdometry(radius=self.params.values["radius"])
        self.diagnostics = Diagnostics(self, "rrrobot_estimator")
        self._odom_pub = RawPublisher(self, names.ODOM, diagnostics=self.diagnostics)
        self.create_subscription(msg_type(names.IMU), names.IMU, self._on_imu, topic_qos(names.IMU), raw=True)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self._last_publish_ns: int | None = None
        v = self.params.values
        self.get_logger().info(f"eq. (5) odometry, radius {v['radius']:g} m, "
                               f"{v['odom_frame']} -> {v['base_frame']}")

    def _on_parameters(self, changes: dict[str, Any]) -> None:
        if "radius" in changes:
            self.odometry.radius = changes["radius"]

    def _on_imu(self, data: bytes) -> None:
        try:
            msg = ImuMsg.decode(data)
            roll, yaw = conversions.roll_yaw_from_quaternion(msg.orientation)
            wx, wy, wz = msg.angular_velocity
            # omega_body = (roll_rate, yaw_rate sin roll, yaw_rate cos roll) for R = Rz Rx.
            yaw_rate = wy * math.sin(roll) + wz * math.cos(roll)
            state = self.odometry.update(msg.stamp_ns / NANOSECONDS, roll, yaw, wx, yaw_rate)
        except (CdrError, OdometryError) as exc:
            self.diagnostics.report(DiagnosticStatusMsg.WARN, "rejected imu", str(exc),
                                    self._last_publish_ns or 0)
            return
        period = NANOSECONDS / float(self.params.values["publish_rate"])
        if self._last_publish_ns is not None and msg.stamp_ns - self._last_publish_ns < period - 1000:
            return
        self._last_publish_ns = msg.stamp_ns
        v = self.params.values
        self._odom_pub.publish(conversions.odometry(
            msg.stamp_ns, state.x, state.y, state.roll, state.yaw, state.velocity,
            msg.angular_velocity, state.position_variance, state.yaw_variance,
            v["odom_frame"], v["base_frame"]).encode())

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.odometry.reset()
        self._last_publish_ns = None
        response.success = True
        response.message = "odometry back at the origin"
        return response


def main(args: list[str] | None = None) -> int:
    return spin_node(OdometryNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
