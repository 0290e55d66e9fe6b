"""The interface contract of docs/interface.md as constants: topics, joints, frames.

Topic names are relative (no leading slash) so a namespace can hold a second robot, except
``/clock`` and ``/diagnostics``, which are global by ROS convention.
"""

from __future__ import annotations

CLOCK = "/clock"
DIAGNOSTICS = "/diagnostics"
JOINT_STATES = "joint_states"
IMU = "imu"
JOINT_COMMANDS = "joint_commands"
GAIT = "gait"
LEG_TARGETS = "leg_targets"
GAIT_REFERENCE = "gait_reference"
ODOM = "odom"
GROUND_TRUTH = "ground_truth"
ROBOT_MARKERS = "robot_markers"
GOAL_POSE = "goal_pose"
CMD_VEL = "cmd_vel"

LEG_JOINTS = ("leg1_joint", "leg2_joint")
BODY_JOINTS = {"yaw": ("body_yaw_joint",), "roll_yaw": ("body_roll_joint", "body_yaw_joint"),
               "rolling": ("body_roll_joint", "body_pitch_joint", "body_yaw_joint")}
"""Passive body joints each model appends to ``joint_states`` after the legs."""
ROLL_JOINT, PITCH_JOINT, YAW_JOINT = BODY_JOINTS["rolling"]
"""The body joints by attitude angle; a model that lacks one holds that angle at 0."""

MODEL_NAMES = ("yaw", "roll_yaw", "rolling")
PINNED_MODELS = ("yaw", "roll_yaw")
"""The models whose body centre B is fixed: they have no position, hence no ground truth."""
GAIT_NAMES = ("yaw_bracket", "gait1", "gait1_prime", "gait2", "gait2_prime", "gait3",
              "translate", "hold", "manual")

ODOM_FRAME = "odom"
WORLD_FRAME = "world"
"""The rolling model's ground-truth frame; it coincides with ``odom`` at t = 0."""
BASE_FRAME = "base_link"

TOPIC_TYPES = {
    CLOCK: "rosgraph_msgs/msg/Clock",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    JOINT_STATES: "sensor_msgs/msg/JointState",
    IMU: "sensor_msgs/msg/Imu",
    JOINT_COMMANDS: "sensor_msgs/msg/JointState",
    GAIT: "std_msgs/msg/String",
    LEG_TARGETS: "sensor_msgs/msg/JointState",
    GAIT_REFERENCE: "sensor_msgs/msg/JointState",
    ODOM: "nav_msgs/msg/Odometry",
    GROUND_TRUTH: "nav_msgs/msg/Odometry",
    ROBOT_MARKERS: "visualization_msgs/msg/MarkerArray",
    GOAL_POSE: "geometry_msgs/msg/PoseStamped",
    CMD_VEL: "geometry_msgs/msg/TwistStamped",
}
"""Every topic of the stack and its message type."""


CMD_VEL_UNSTAMPED_TYPE = "geometry_msgs/msg/Twist"
"""``cmd_vel``'s type when the gait controller's ``enable_stamped_cmd_vel`` is false (Nav2's
parameter of that name); TwistStamped otherwise, as Jazzy's diff_drive_controller reads it."""


def resolve(topic: str, namespace: str = "") -> str:
    """The absolute name of ``topic`` in ``namespace`` (rosbag2 stores absolute names)."""
    if topic.startswith("/"):
        return topic
    namespace = namespace.strip("/")
    return f"/{namespace}/{topic}" if namespace else f"/{topic}"


STAMPED_TYPES = frozenset({
    "sensor_msgs/msg/JointState", "sensor_msgs/msg/Imu", "nav_msgs/msg/Odometry",
    "diagnostic_msgs/msg/DiagnosticArray",
})
"""Types whose header stamp is the message's sim time (used as the bag log time)."""

ODOMETRY_METHODS = ("unicycle", "rolling")
"""The odometry's estimators: the paper's eq. (5), and the rolling-contact kinematics."""
ATTITUDE_SOURCES = ("auto", "imu", "filter")
"""Where the rolling odometry takes the attitude from: the IMU's orientation when it gives one
(auto), only the IMU's (imu: a raw IMU is refused), or its own filter always (filter)."""
SECOND_ODOM = {method: f"{ODOM}_{method}" for method in ODOMETRY_METHODS}
"""Where a second odometry of another method publishes beside ``odom`` (side by side)."""
TOPIC_TYPES.update({topic: TOPIC_TYPES[ODOM] for topic in SECOND_ODOM.values()})
IMU_ORIENTATIONS = ("true", "none")
"""What the simulated IMU's orientation field carries: the true attitude, or nothing (raw)."""
MESSAGE_TYPES = frozenset({*TOPIC_TYPES.values(), CMD_VEL_UNSTAMPED_TYPE})
"""Every message type the stack reads or writes (the codec's and the embedded definitions')."""
