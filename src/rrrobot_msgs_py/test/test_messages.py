"""The CDR codec against rclpy's own serializer, and the embedded definitions against the wheels."""

from __future__ import annotations

import importlib
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from rrrobot_msgs_py import conversions, definitions
from rrrobot_msgs_py.cdr import CdrError
from rrrobot_msgs_py.messages import (
    ClockMsg,
    DiagnosticArrayMsg,
    DiagnosticStatusMsg,
    ImuMsg,
    JointStateMsg,
    MarkerArrayMsg,
    MarkerMsg,
    OdometryMsg,
    PoseStampedMsg,
    StringMsg,
    decode,
)
from rrrobot_msgs_py.names import TOPIC_TYPES

ROOT = Path(__file__).resolve().parents[3]

SAMPLES = [
    conversions.joint_state(1_500_000_123, "roll_yaw", (0.1, 0.2), (1.0, 2.0), (0.5, -0.5),
                            0.01, -0.02, 0.3, 0.4),
    conversions.imu(2_000_000_000, 0.1, -2.0, (0.1, 0.2, 0.3)),
    conversions.joint_state(3, "rolling", (0.1, 0.2), (1.0, 2.0), (0.5, -0.5), 0.01, -0.02, 0.3, 0.4,
                            pitch=0.35, pitch_rate=-0.1),
    conversions.imu(4, 0.1, -2.0, (0.1, 0.2, 0.3), pitch=0.3, specific_force=(0.5, -0.25, 9.81)),
    conversions.ground_truth(6, (1e-3, -2e-3, 0.2), 0.01, 0.35, -0.5, (1e-3, 2e-3, 0.0), (0.1, 0.2, 0.3)),
    conversions.odometry(7, 1.0, -2.0, 0.1, 0.5, (0.01, -0.02), (0.1, 0.2, 0.3), 1e-4, 1e-6),
    conversions.leg_command(5, (0.25, -0.125)),
    conversions.leg_reference(5, (1.0, 2.0), (0.0, -1.0)),
    ClockMsg(3_999_999_999),
    StringMsg("gait3"),
    DiagnosticArrayMsg(9, (DiagnosticStatusMsg(1, "simulator: command", "rejected NaN", "rrrobot",
                                               (("joint", "leg1_joint"),)),)),
    PoseStampedMsg(11, "odom", (1.0, -2.0, 0.0), (0.0, 0.0, 0.6, 0.8)),
    MarkerArrayMsg((
        MarkerMsg(0, "", "", 0, MarkerMsg.SPHERE, MarkerMsg.DELETEALL),
        MarkerMsg(12_000_000_001, "odom", "robot/legs", 3, MarkerMsg.ARROW, MarkerMsg.ADD,
                  (0.1, 0.2, 0.3), (0.0, 0.6, 0.0, 0.8), (0.1, 0.01, 0.02), (1.0, 0.5, 0.25, 0.75),
                  250_000_000, True, text="leg 1"),
        MarkerMsg(7, "odom", "path", 9, MarkerMsg.LINE_STRIP,
                  points=((0.0, 0.0, 0.0), (1.5, -0.5, 0.125)),
                  colors=((0.0, 1.0, 0.0, 1.0), (0.5, 0.5, 0.5, 0.5))),
    )),
]


@pytest.mark.parametrize("message", SAMPLES, ids=lambda m: type(m).__name__)
def test_roundtrip(message: object) -> None:
    assert decode(message.TYPE, message.encode()) == message  # type: ignore[attr-defined]


@pytest.mark.parametrize("message", SAMPLES, ids=lambda m: type(m).__name__)
def test_rclpy_reads_our_bytes_and_we_read_rclpys(message: object) -> None:
    """Byte equality is not expected: rmw leaves alignment padding uninitialised."""
    serialization = pytest.importorskip("rclpy.serialization")
    type_name = message.TYPE  # type: ignore[attr-defined]
    package, _, name = type_name.split("/")
    ros_type = getattr(importlib.import_module(f"{package}.msg"), name)
    ros_message = serialization.deserialize_message(message.encode(), ros_type)  # type: ignore[attr-defined]
    again = serialization.serialize_message(ros_message)
    assert decode(type_name, again) == message


def test_truncated_and_foreign_bytes_raise() -> None:
    data = SAMPLES[0].encode()
    with pytest.raises(CdrError):
        JointStateMsg.decode(data[:-3])
    with pytest.raises(CdrError):
        decode("sensor_msgs/msg/Imu", b"\x01\x00")
    with pytest.raises(CdrError):
        decode("geometry_msgs/msg/Twist", data)


def test_quaternion_conventions() -> None:
    q = conversions.quaternion(0.3, -1.2)
    assert math.isclose(sum(v * v for v in q), 1.0)
    assert conversions.roll_yaw_from_quaternion(q) == pytest.approx((0.3, -1.2), abs=1e-15)


def test_imu_carries_the_attitude_and_flags_missing_acceleration() -> None:
    """The orientation is R = Rz(yaw) Rx(roll) as a quaternion; the rates are passed through;
    the acceleration the fixed-base models do not provide is flagged as sensor_msgs/Imu says."""
    roll, yaw = 0.3, -1.2
    msg = ImuMsg.decode(conversions.imu(7, roll, yaw, (0.1, -0.2, 0.3)).encode())
    x, y, z, w = msg.orientation
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    cz, sz, cx, sx = np.cos(yaw), np.sin(yaw), np.cos(roll), np.sin(roll)
    expected = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]) @ np.array([[1, 0, 0], [0, cx, -sx],
                                                                            [0, sx, cx]])
    np.testing.assert_allclose(rotation, expected, atol=1e-15)
    assert msg.angular_velocity == (0.1, -0.2, 0.3) and msg.stamp_ns == 7
    assert msg.linear_acceleration_covariance[0] == -1.0
    assert msg.orientation_covariance[0] > 0.0 and msg.angular_velocity_covariance[0] > 0.0


def test_odometry_covariance_not_zero() -> None:
    msg = conversions.odometry(0, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0), (0.0, 0.0, 0.0), 1e-12, 1e-12)
    assert isinstance(msg, OdometryMsg)
    assert any(v > 0 for v in msg.pose_covariance) and any(v > 0 for v in msg.twist_covariance)


def test_embedded_definitions_are_current() -> None:
    """The texts embedded for offline runs equal what the Jazzy wheels install."""
    pytest.importorskip("sensor_msgs")
    spec = importlib.util.spec_from_file_location("generate_definitions",
                                                  ROOT / "tools/generate_definitions.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["generate_definitions"] = module
    spec.loader.exec_module(module)
    assert module.OUTPUT.read_text() == module.generate()


def test_definitions_cover_every_topic_type() -> None:
    for type_name in set(TOPIC_TYPES.values()):
        text = definitions.full_definition(type_name)
        assert text.strip()
        assert definitions.type_hash(type_name).startswith("RIHS01_")
    imu = definitions.full_definition("sensor_msgs/msg/Imu")
    assert "MSG: std_msgs/Header" in imu and "MSG: geometry_msgs/Quaternion" in imu
    assert imu.count("MSG: builtin_interfaces/Time") == 1


def test_shift_leading_time_moves_header_stamps_and_clock() -> None:
    """`rrrobot play --loop` moves each loop's stamps on; nothing but the stamp changes."""
    from rrrobot_msgs_py.cdr import shift_leading_time
    from rrrobot_msgs_py.messages import ClockMsg, JointStateMsg

    state = JointStateMsg(1_999_999_999, ("leg1_joint", "leg2_joint"), position=(0.1, 0.2))
    moved = JointStateMsg.decode(shift_leading_time(state.encode(), 2_000_000_001))
    assert moved == JointStateMsg(4_000_000_000, state.name, position=state.position)
    assert ClockMsg.decode(shift_leading_time(ClockMsg(5).encode(), 10)).stamp_ns == 15
    with pytest.raises(CdrError):
        shift_leading_time(b"\x00\x01\x00\x00\x05", 1)


def test_messages_encoded_together_are_the_messages_encoded_one_by_one() -> None:
    from rrrobot_msgs_py.bulk import encode_rows

    rng = np.random.default_rng(2)
    stamps = np.array([0, 5_000_000, 1_999_999_999, 7_000_000_001], dtype=np.int64)
    orientation, gyro = rng.normal(size=(4, 4)), rng.normal(size=(4, 3))
    one = [conversions.imu(int(t), 0.0, 0.0, tuple(w), orientation_provided=False).encode()
           for t, w in zip(stamps, gyro, strict=True)]
    rows = encode_rows(conversions.imu(0, 0.0, 0.0, (0.0, 0.0, 0.0), orientation_provided=False),
                       stamps, [None, None, gyro, None, None, None])
    assert [r.tobytes() for r in rows] == one
    states = [conversions.joint_state(int(t), "roll_yaw", tuple(q[:2]), tuple(q[2:]), (0.5, -0.5),
                                      0.1, 0.2, 0.3, 0.4)
              for t, q in zip(stamps, orientation, strict=True)]
    positions = np.column_stack([orientation[:, :2], np.full(4, 0.1), np.full(4, 0.2)])
    rates = np.column_stack([orientation[:, 2:], np.full(4, 0.3), np.full(4, 0.4)])
    rows = encode_rows(states[0], stamps, [positions, rates, None])
    assert [r.tobytes() for r in rows] == [m.encode() for m in states]
    with pytest.raises(ValueError, match="3 float64 arrays, got 1 columns"):
        encode_rows(states[0], stamps, [None])


def _field_by_field(msg: JointStateMsg | ImuMsg | OdometryMsg) -> bytes:
    """The general CdrWriter encoding, which the layout caches must reproduce."""
    from rrrobot_msgs_py.cdr import CdrWriter

    w = CdrWriter()
    msg.write(w)
    return w.getvalue()


@pytest.mark.parametrize("msg", [
    SAMPLES[0], SAMPLES[2], SAMPLES[6], SAMPLES[7],
    JointStateMsg(0, ()), JointStateMsg(5, ("a",), (1.0,), (), (2.0,), "f"),
    JointStateMsg(2**31 * 1_000_000_000 - 1, ("abc", "de"), (), (1.0, 2.0), (), "frame_x"),
])
def test_joint_state_layout_cache_gives_the_field_by_field_bytes_and_values(msg: JointStateMsg) -> None:
    data = msg.encode()
    assert data == _field_by_field(msg)
    assert msg.encode() == data  # the cached layout, the second time
    assert JointStateMsg.decode(data) == msg
    assert JointStateMsg.decode(data) == msg  # the remembered opening
    assert JointStateMsg.decode(memoryview(data)) == msg
    with pytest.raises(CdrError):
        JointStateMsg.decode(data[:-1] if len(msg.effort) else data[:-4])
    # Nonzero padding (rmw leaves it uninitialised) is not the cached opening: read field by field.
    if len(msg.frame_id) % 4 != 3:
        pad_at = 12 + 4 + len(msg.frame_id) + 1
        padded = data[:pad_at] + b"\xff" + data[pad_at + 1:]
        assert JointStateMsg.decode(padded) == msg


@pytest.mark.parametrize("msg", [SAMPLES[1], SAMPLES[3], SAMPLES[4], SAMPLES[5],
                                 conversions.imu(9, 0.0, 0.0, (0.0, 0.0, 0.0), frame_id="imu_link7")],
                         ids=lambda m: type(m).__name__)
def test_imu_and_odometry_layout_cache_gives_the_field_by_field_bytes_and_values(
        msg: ImuMsg | OdometryMsg) -> None:
    data = msg.encode()
    assert data == _field_by_field(msg)
    cls = type(msg)
    assert cls.decode(data) == msg and cls.decode(memoryview(data)) == msg
    with pytest.raises(CdrError):
        cls.decode(data[:-1])
    padded = data[:16 + len(msg.frame_id) + 1] + b"\xff" + data[16 + len(msg.frame_id) + 2:]
    if len(msg.frame_id) % 4 != 3:  # a padding byte there: not the cached opening
        assert cls.decode(padded) == msg
