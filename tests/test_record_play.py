"""Recording survives faults; playback refuses bad files with one line."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rrrobot_bags import BagReader
from rrrobot_msgs_py import names

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "bags" / "gait1_roll_yaw.mcap"
CLI = [sys.executable, "-m", "rrrobot_bringup.cli"]

pytestmark = pytest.mark.ros


def start_recorder(env: dict[str, str], out: Path) -> subprocess.Popen[str]:
    process = subprocess.Popen([*CLI, "record", "-o", str(out), "/joint_states", "/imu", "/clock"],
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(1.5)  # up and subscribed; play waits for the matching itself
    return process


def play(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, "play", *args], env=env, capture_output=True, text=True, timeout=300,
                          check=False)


@pytest.mark.parametrize("stop_signal", [signal.SIGINT, signal.SIGTERM])
def test_signals_finalize_and_nothing_is_lost(ros_env: dict[str, str], tmp_path: Path,
                                              stop_signal: signal.Signals) -> None:
    out = tmp_path / "rec.mcap"
    recorder = start_recorder(ros_env, out)
    played = play(ros_env, str(GOLDEN), "--rate", "5", "--wait", "20", "-q",
                  "--topics", "/joint_states", "/imu", "/clock")
    assert played.returncode == 0, played.stderr
    time.sleep(0.5)
    recorder.send_signal(stop_signal)
    output, _ = recorder.communicate(timeout=30)
    assert recorder.returncode == 0, output
    info = BagReader(out).info
    assert not info.truncated
    golden = BagReader(GOLDEN).info
    for topic in ("/joint_states", "/imu", "/clock"):
        assert info.topics[topic].count == golden.topics[topic].count  # published == written
    assert info.metadata["rosbag2"]["serialized_metadata"]
    assert info.run_parameters["command"] == "record"


@pytest.mark.slow
def test_sigkill_leaves_complete_chunks_readable(ros_env: dict[str, str], tmp_path: Path) -> None:
    out = tmp_path / "killed.mcap"
    recorder = start_recorder(ros_env, out)
    player = subprocess.Popen([*CLI, "play", str(GOLDEN), "--rate", "20", "--loop", "--wait", "20", "-q"],
                              env=ros_env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and (not out.exists() or out.stat().st_size < 400_000):
            time.sleep(0.2)
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(timeout=10)
    finally:
        player.send_signal(signal.SIGINT)
        player.wait(timeout=30)
    info_out = subprocess.run([*CLI, "info", str(out)], capture_output=True, text=True, timeout=60,
                              check=False)
    assert info_out.returncode == 0, info_out.stderr
    assert "truncated" in info_out.stdout and "recovered" in info_out.stdout
    info = BagReader(out).info
    assert info.truncated and info.topics["/joint_states"].count > 100


def test_play_refuses_bad_files(ros_env: dict[str, str], tmp_path: Path) -> None:
    text = tmp_path / "notes.mcap"
    text.write_text("hello")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(GOLDEN.read_bytes()[:60_000])
    for path, reason in ((tmp_path / "missing.mcap", "no such bag file"), (text, "not an MCAP file"),
                         (cut, "is truncated")):
        out = play(ros_env, str(path), "--wait", "0")
        assert out.returncode == 2, out.stdout + out.stderr
        assert reason in out.stderr and len(out.stderr.strip().splitlines()) == 1
    out = play(ros_env, str(cut), "--allow-truncated", "--wait", "0", "--rate", "20", "-q")
    assert out.returncode == 0, out.stderr
    out = play(ros_env, str(GOLDEN), "--topics", "/nope", "--wait", "0")
    assert out.returncode == 2 and "/nope not in" in out.stderr


@pytest.mark.parametrize(("split", "mode"), [([], []), (["--max-bag-duration", "0.5"], []),
                                             ([], ["--processes"])],
                         ids=["composed", "composed-split", "processes"])
def test_launch_record_loses_nothing(ros_env: dict[str, str], tmp_path: Path, split: list[str],
                                     mode: list[str]) -> None:
    """Composed, the recorder takes the streams from the nodes' publishers; with --processes,
    over DDS from four other processes."""
    out = subprocess.run([*CLI, "launch", *mode, "--gait", "gait2", "--duration", "2", "--record", "run.mcap",
                          "-q", *split], cwd=tmp_path, env=ros_env, capture_output=True, text=True,
                         timeout=300, check=False)
    assert out.returncode == 0, out.stdout + out.stderr
    reader = BagReader(tmp_path / ("run" if split else "run.mcap"))
    assert not reader.info.truncated and len(reader.info.files) == (5 if split else 1)
    stamps = {}
    for topic in (names.CLOCK, names.JOINT_STATES, names.IMU, names.JOINT_COMMANDS, names.GAIT_REFERENCE,
                  names.ODOM):
        stamps[topic] = [m.log_time_ns for m in reader.messages([names.resolve(topic)])
                         if m.log_time_ns <= 2_000_000_000]
    expected = [k * 5_000_000 for k in range(401)]
    for topic, seen in stamps.items():
        assert seen == expected, f"{topic}: {len(seen)} of {len(expected)} samples, or out of order"
    # The marker node draws only while someone reads: the recorder is a reader, however it reads.
    frames = list(reader.messages([names.resolve(names.ROBOT_MARKERS)]))
    assert len(frames) >= 30, f"{len(frames)} marker frames recorded in 2 sim seconds"
