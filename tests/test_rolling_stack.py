"""The rolling model through the whole ROS stack: lockstep equals `rrrobot simulate`, realtime
runs, ground truth and the full IMU are on the wire, a broken assumption stops the run."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from rrrobot_bags import BagReader
from rrrobot_msgs_py import names
from rrrobot_msgs_py.messages import ImuMsg, JointStateMsg, OdometryMsg

pytestmark = pytest.mark.ros

ROLLING = ["--model", "rolling", "--gait", "gait3", "-p", "kp:=20.0", "-p", "kd:=0.4"]
COMPARED = (names.JOINT_STATES, names.IMU, names.GROUND_TRUTH, names.JOINT_COMMANDS)


def run_cli(env: dict[str, str], cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "rrrobot_bringup.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300, check=False)


def recorded(path: Path, topic: str, end_ns: int) -> list[bytes]:
    return [m.data for m in BagReader(path).messages([names.resolve(topic)]) if m.log_time_ns <= end_ns]


def test_rolling_launch_equals_simulate(ros_env: dict[str, str], tmp_path: Path) -> None:
    out = run_cli(ros_env, tmp_path, "launch", *ROLLING, "--duration", "2", "--record", "live.mcap", "-q")
    assert out.returncode == 0, out.stdout + out.stderr
    for key in ("true_x_m", "rest_equivalent_x_m", "eq5_error_m", "peak_friction_ratio"):
        assert key in out.stdout
    out = run_cli(ros_env, tmp_path, "simulate", *ROLLING, "--duration", "2", "-o", "offline.mcap", "-q")
    assert out.returncode == 0, out.stderr
    end = 2_000_000_000
    for topic in COMPARED:
        live, offline = (recorded(tmp_path / f, topic, end) for f in ("live.mcap", "offline.mcap"))
        assert len(live) == 401, topic
        assert live == offline, f"{topic} differs from rrrobot simulate"
    state = JointStateMsg.decode(recorded(tmp_path / "live.mcap", names.JOINT_STATES, end)[0])
    assert state.name == ("leg1_joint", "leg2_joint", "body_roll_joint", "body_pitch_joint", "body_yaw_joint")
    assert state.position[3] == pytest.approx(math.atan2(0.02, 0.075 - 0.02))  # static equilibrium
    truth = [OdometryMsg.decode(d) for d in recorded(tmp_path / "live.mcap", names.GROUND_TRUTH, end)]
    assert truth[0].frame_id == "world" and truth[0].child_frame_id == "base_link"
    assert truth[0].position == (0.0, 0.0, 0.2)
    assert max(abs(t.position[0]) for t in truth) > 1e-4  # it rolls
    imu = [ImuMsg.decode(d) for d in recorded(tmp_path / "live.mcap", names.IMU, end)]
    assert imu[0].linear_acceleration_covariance[0] > 0.0  # provided
    # At rest the accelerometer reads about +g along the world vertical (the legs already move).
    assert math.hypot(*imu[0].linear_acceleration) == pytest.approx(9.81, rel=0.05)


def test_rolling_realtime_launch_runs(ros_env: dict[str, str], tmp_path: Path) -> None:
    out = run_cli(ros_env, tmp_path, "launch", *ROLLING, "--realtime", "--duration", "1.5", "-q")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "true_translation_m" in out.stdout and "period_jitter_p99_ms" in out.stdout


def test_tip_over_stops_the_stack_saying_which_and_when(ros_env: dict[str, str], tmp_path: Path) -> None:
    """A top-heavy robot started off its upright pose falls over its rim at t = 1.900 s."""
    out = run_cli(ros_env, tmp_path, "launch", *ROLLING, "--duration", "4", "-p", "hull_com_depth:=0.002",
                  "-p", "initial_pitch:=[0.5]", "-q", "--log-dir", "logs")
    assert out.returncode == 1
    assert "tip-over at t = 1.900 s" in out.stdout
    log = (tmp_path / "logs" / "nodes.log").read_text()  # the composed nodes' log
    assert "tip-over at t = 1.900 s" in log and "Traceback" not in log
