"""The ``robot_markers`` node: ``joint_states``, ``ground_truth`` and ``odom`` in,
``robot_markers`` (visualization_msgs/MarkerArray) out, through the ROS-free
:mod:`rrrobot_bringup.markers`.

It reads the stack with the viewers' best-effort QoS, so the lockstep simulator never waits for
it, and publishes at most ``marker_rate`` frames per sim second, none while nothing subscribes
to ``robot_markers`` (the tracks still grow, so a viewer that joins sees the whole path).
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.node import Node

from rrrobot_bringup.markers import GeometryError, RobotGeometry, RobotMarkers
from rrrobot_msgs_py import names
from rrrobot_msgs_py.cdr import CdrError, CdrReader
from rrrobot_msgs_py.messages import DiagnosticStatusMsg, JointStateMsg, MarkerArrayMsg, OdometryMsg
from rrrobot_msgs_py.parameters import ROBOT_MARKERS
from rrrobot_msgs_py.qos import VIEWER
from rrrobot_msgs_py.ros import (
    Diagnostics,
    ParameterBinder,
    RawPublisher,
    msg_type,
    qos_profile,
    spin_node,
)


class MarkerNode(Node):
    PARAMETER_TABLE = ROBOT_MARKERS

    def __init__(self, cli_args: list[str] | None = None) -> None:
        super().__init__("robot_markers", cli_args=cli_args)
        self.params = ParameterBinder(self, ROBOT_MARKERS, lambda changes: None)  # all read-only
        v = self.params.values
        try:
            geometry = RobotGeometry.from_parameters(v)
        except GeometryError as exc:
            raise SystemExit(f"robot_markers: {exc}") from exc
        self.view = RobotMarkers(geometry, rate=v["marker_rate"], namespace=self.get_namespace())
        self.diagnostics = Diagnostics(self, "rrrobot_bringup")
        self._markers_pub = RawPublisher(self, names.ROBOT_MARKERS, diagnostics=self.diagnostics)
        self._latest_ns = 0
        for topic, handler in ((names.JOINT_STATES, self._on_joint_state),
                               (names.GROUND_TRUTH, self._on_ground_truth),
                               (names.ODOM, self._on_odom)):
            self.create_subscription(msg_type(topic), topic, self._guarded(topic, handler),
                                     qos_profile(VIEWER), raw=True)
        self.get_logger().info(f"drawing the robot in {self.view.frame_id} at {v['marker_rate']:g} Hz "
                               f"of sim time (b {geometry.hip_offset:g} m, l {geometry.leg_length:g} m, "
                               f"R {geometry.hull_radius:g} m)")

    def _guarded(self, topic: str,
                 handler: Callable[[bytes], MarkerArrayMsg | None]) -> Callable[[bytes], None]:
        """Bytes that do not decode are a diagnostic, never a crash."""
        def callback(data: bytes) -> None:
            try:
                frame = handler(data)
            except CdrError as exc:
                self.diagnostics.report(DiagnosticStatusMsg.WARN, f"rejected {topic}", str(exc),
                                        self._latest_ns)
                return
            if frame is not None:
                self._latest_ns = frame.markers[0].stamp_ns
                self._markers_pub.publish(frame.encode())
        return callback

    # Each stream is decimated on its header stamp before it is decoded: most samples cost
    # only the callback.
    def _on_joint_state(self, data: bytes) -> MarkerArrayMsg | None:
        if not self.view.wants(names.JOINT_STATES, CdrReader(data).time()):
            return None
        self.view.drawing = self._markers_pub.has_readers()
        return self.view.on_joint_state(JointStateMsg.decode(data))

    def _on_ground_truth(self, data: bytes) -> MarkerArrayMsg | None:
        if not self.view.wants(names.GROUND_TRUTH, CdrReader(data).time()):
            return None
        self.view.drawing = self._markers_pub.has_readers()
        return self.view.on_ground_truth(OdometryMsg.decode(data))

    def _on_odom(self, data: bytes) -> MarkerArrayMsg | None:
        if self.view.wants(names.ODOM, CdrReader(data).time()):
            self.view.on_odom(OdometryMsg.decode(data))
        return None


def main(args: list[str] | None = None) -> int:
    return spin_node(MarkerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
