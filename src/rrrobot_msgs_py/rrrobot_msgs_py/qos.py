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
# that falls behind slows the lockstep loop down instead of losing messages.
STATE = QosSpec(history="keep_all", depth=1000)
COMMAND = QosSpec(history="keep_all", depth=1000)
LATCHED = QosSpec(durability="transient_local", depth=1)
CLOCK = QosSpec(history="keep_all", depth=1000)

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
}
