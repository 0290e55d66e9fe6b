"""QoS profiles of the stack as plain data (the nodes turn them into rclpy profiles).

Chosen per stream, as ros2/demos' quality_of_service_demo does: everything on the control
loop is reliable (a lost state or command would stall lockstep); the gait selection is
latched (transient local) so a late-joining controller still learns the gait.
"""

from __future__ import annotations

from dataclasses import dataclass

from rrrobot_msgs_py import names


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile: ``reliability`` is reliable|best_effort, ``durability`` is
    volatile|transient_local, ``history`` is keep_last (with ``depth``) or keep_all."""

    reliability: str = "reliable"
    durability: str = "volatile"
    depth: int = 10
    history: str = "keep_last"

    def as_rosbag2(self) -> dict[str, object]:
        """The profile as rosbag2 (metadata version 9, Jazzy) writes it in offered_qos_profiles."""
        zero = {"sec": 0, "nsec": 0}
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": dict(zero),
            "lifespan": dict(zero),
            "liveliness": "automatic",
            "liveliness_lease_duration": dict(zero),
            "avoid_ros_namespace_conventions": False,
        }


# Keep all: a reliable writer then holds every sample until each reader has it, so a recorder
# that falls behind slows the lockstep loop down instead of losing messages. Only the lockstep
# simulator publishes that way (see publisher_spec): a writer that waits for a stalled reader
# would stall a wall-clock loop, so everyone else keeps a deep last-N history instead.
STATE = QosSpec(history="keep_all", depth=1000)
COMMAND = QosSpec(history="keep_all", depth=1000)
LATCHED = QosSpec(durability="transient_local", depth=1)
LATCHED_PLAIN_READER = QosSpec(depth=10)
"""The second reader of a latched topic: a transient-local reader does not match a plain
(volatile) writer such as ``ros2 topic pub``'s, a volatile one matches both, but only
transient-local readers get the sample a latched writer published before they joined.
A node reads such a topic with both, and a latched writer's samples reach it twice."""
CLOCK = QosSpec(history="keep_all", depth=1000)

NON_BLOCKING_DEPTH = 1000
"""History of writers that must never wait: 5 s of samples at 200 Hz. A reader that keeps pace
with the lockstep simulator (which waits for it) loses nothing; a reader further behind than
this loses the oldest samples instead of stalling the writer. Deeper histories were measured
to cost the realtime loop jitter."""


def publisher_spec(topic: str, *, may_block: bool = False) -> QosSpec:
    """The QoS a node publishes ``topic`` with (compatible with TOPIC_QOS readers either way)."""
    spec = TOPIC_QOS[topic]
    if spec.history == "keep_all" and not may_block:
        return QosSpec(spec.reliability, spec.durability, NON_BLOCKING_DEPTH, "keep_last")
    return spec


TOPIC_QOS = {
    names.CLOCK: CLOCK,
    names.DIAGNOSTICS: QosSpec(depth=50),
    names.JOINT_STATES: STATE,
    names.IMU: STATE,
    names.JOINT_COMMANDS: COMMAND,
    names.GAIT: LATCHED,
    names.LEG_TARGETS: QosSpec(depth=10),
    names.GAIT_REFERENCE: STATE,
    names.ODOM: STATE,
    names.GROUND_TRUTH: STATE,
    # Like every non-blocking writer: a recorder a few hundred milliseconds behind (measured
    # with depth 10) still gets every frame, and the marker node never waits for it.
    names.ROBOT_MARKERS: QosSpec(depth=NON_BLOCKING_DEPTH),
    names.GOAL_POSE: QosSpec(depth=10),
    # What teleop_twist_keyboard, Nav2 and `ros2 topic pub` offer (reliable, volatile, depth 10).
    names.CMD_VEL: QosSpec(depth=10),
    **{topic: STATE for topic in names.SECOND_ODOM.values()},
}

VIEWER = QosSpec(reliability="best_effort", depth=NON_BLOCKING_DEPTH)
"""How viewers (the marker node, the Foxglove bridge) read the stack's streams: a best-effort
reader matches the reliable writers but is never waited for, so however slow a viewer is, the
lockstep loop does not slow down for it. The deep history absorbs the viewer's scheduling
hiccups (with depth 10 the marker node lost runs of joint states on the shared machine)."""
