"""The ``odometry`` node: ``imu`` to ``odom`` (REP-105: odom -> base_link) by eq. (5) or by the
rolling-contact kinematics (parameter ``method``, see :mod:`rrrobot_estimator.odometry`).

A sample the method cannot use (a raw IMU for eq. (5), say) is refused on /diagnostics with
the reason and what to set. It publishes at most ``publish_rate`` odom messages per second
of sim time. Time going back (a restarted simulator, a replayed or looped bag) starts the
odometry afresh at the origin, said once per jump on /diagnostics.
"""

from __future__ import annotations

from typing import Any

from rclpy.node import Node
from std_srvs.srv import Trigger

from rrrobot_estimator import configure
from rrrobot_estimator.unicycle import OdometryError
from rrrobot_msgs_py import names
from rrrobot_msgs_py.cdr import CdrError
from rrrobot_msgs_py.messages import DiagnosticStatusMsg, ImuMsg
from rrrobot_msgs_py.parameters import ODOMETRY
from rrrobot_msgs_py.ros import (
    Diagnostics,
    ParameterBinder,
    RawPublisher,
    msg_type,
    spin_node,
    topic_qos,
)
from rrrobot_msgs_py.timing import RateLimiter, TimeJump

NANOSECONDS = 1_000_000_000


class OdometryNode(Node):
    PARAMETER_TABLE = ODOMETRY

    def __init__(self, cli_args: list[str] | None = None) -> None:
        super().__init__("odometry", cli_args=cli_args)
        self.params = ParameterBinder(self, ODOMETRY, self._on_parameters)
        self.odometry = configure.odometry(self.params.values)
        self.diagnostics = Diagnostics(self, "rrrobot_estimator")
        self._odom_pub = RawPublisher(self, names.ODOM, diagnostics=self.diagnostics)
        self.create_subscription(msg_type(names.IMU), names.IMU, self._on_imu, topic_qos(names.IMU), raw=True)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.limiter = RateLimiter(self.params.values["publish_rate"])
        self.clock = TimeJump()
        v = self.params.values
        method = "eq. (5)" if v["method"] == "unicycle" else f"rolling ({v['attitude']} attitude)"
        self.get_logger().info(f"{method} odometry, radius {v['radius']:g} m, "
                               f"{v['odom_frame']} -> {v['base_frame']}")

    def _on_parameters(self, changes: dict[str, Any]) -> None:
        if "radius" in changes:
            self.odometry.set_radius(changes["radius"])
        if "publish_rate" in changes:
            self.limiter.rate = changes["publish_rate"]

    def _on_imu(self, data: bytes) -> None:
        try:
            msg = ImuMsg.decode(data)
            if self.clock.went_back(msg.stamp_ns):
                self._restart()
                self.diagnostics.report(
                    DiagnosticStatusMsg.WARN, "time went back",
                    f"sim time jumped back to {msg.stamp_ns / NANOSECONDS:.3f} s (a restarted "
                    "simulator or a replayed bag): odometry starts afresh at the origin", msg.stamp_ns)
            state = self.odometry.update(configure.sample(msg))
        except (CdrError, OdometryError) as exc:
            self.diagnostics.report(DiagnosticStatusMsg.WARN, "rejected imu", str(exc),
                                    self.limiter.last_ns or 0)
            return
        if not self.limiter.accept(msg.stamp_ns):
            return
        v = self.params.values
        self._odom_pub.publish(configure.message(msg.stamp_ns, state, msg.angular_velocity,
                                                 v["odom_frame"], v["base_frame"]).encode())

    def _restart(self) -> None:
        self.odometry.reset()
        self.limiter.reset()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._restart()
        response.success = True
        response.message = "odometry back at the origin"
        return response


def main(args: list[str] | None = None) -> int:
    return spin_node(OdometryNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
