"""The rrrobot command line as a user runs it: subprocesses, exit codes, files."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rrrobot_bags import BagReader
from rrrobot_msgs_py import names
from rrrobot_msgs_py.messages import JointStateMsg

RRROBOT = [sys.executable, "-m", "rrrobot_bringup.cli"]


def rrrobot(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*RRROBOT, *args], cwd=cwd, capture_output=True, text=True, timeout=300,
                          env=dict(os.environ), check=False)


def test_simulate_writes_a_bag_and_prints_a_summary(tmp_path: Path) -> None:
    out = rrrobot("simulate", "--gait", "gait1", "--cycles", "1", "--output", "run.mcap",
                  "--plot", "run.png", "-p", "kp:=2.5", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    for key in ("net_roll_rad", "net_yaw_rad", "translation_m", "max_tracking_error_rad",
                "real_time_factor"):
        assert key in out.stdout
    reader = BagReader(tmp_path / "run.mcap")
    info = reader.info
    assert not info.truncated
    topics = [names.CLOCK, names.JOINT_STATES, names.IMU, names.JOINT_COMMANDS, names.GAIT_REFERENCE,
              names.ODOM]
    assert set(info.topics) == {names.resolve(t) for t in topics}
    assert info.run_parameters["gait_controller.kp"] == "2.5"
    assert info.run_parameters["gait_controller.gait"] == "gait1"
    # 4 s cycle + 1 s settle at 200 Hz, plus the initial state
    states = names.resolve(names.JOINT_STATES)
    assert info.topics[states].count == 1001
    first = JointStateMsg.decode(next(reader.messages([states])).data)
    assert first.name == ("leg1_joint", "leg2_joint", "body_roll_joint", "body_yaw_joint")
    assert (tmp_path / "run.png").stat().st_size > 10_000


@pytest.mark.parametrize("args, reason", [
    (["simulate", "--gait", "gait1", "-p", "kp:=-1"], "below its minimum"),
    (["simulate", "--gait", "gait1", "-p", "kp:=1e9"], "above its maximum"),  # rcl's double, not a string
    (["simulate", "-p", "gait:=moonwalk", "--cycles", "1"], "unknown gait 'moonwalk'; valid gaits: yaw"),
    (["simulate", "--gait", "moonwalk", "--cycles", "1"], "unknown gait 'moonwalk'; valid gaits: yaw"),
    (["gaits", "check", "missing.yaml"], "missing.yaml: cannot read"),
    (["simulate", "--gait", "hold"], "runs forever"),
    (["simulate", "-p", "warp:=9"], "unknown parameter"),
    (["simulate", "--params", "missing.yaml"], "cannot read params file"),
    (["info", "missing.mcap"], "no such bag file"),
    (["analyze", "yaw", "--at", "phi9=1"], "unknown state coordinate"),
    (["analyze", "roll_yaw", "--at", "1,2"], "needs 8 finite values"),
    (["analyze", "moonwalk"], "analysable models: yaw, roll_yaw, rolling"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, args: list[str], reason: str) -> None:
    out = rrrobot(*args, cwd=tmp_path)
    assert out.returncode == 2
    assert reason in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
    assert "Traceback" not in out.stderr


def test_gaits_check_refuses_a_file_the_library_would_refuse(tmp_path: Path) -> None:
    (tmp_path / "d1.yaml").write_text(
        "format: 1\nname: other\nperiod: 1\nkeyframes: [[0, 0, 0], [0.5, 0.5, 0.5]]\n")
    out = rrrobot("gaits", "check", "d1.yaml", cwd=tmp_path)
    assert out.returncode == 2 and "must be named other.yaml" in out.stderr


def test_info_reports_topics_and_parameters(tmp_path: Path) -> None:
    assert rrrobot("simulate", "--gait", "gait2", "--cycles", "1", "-o", "g2.mcap", "-q",
                   cwd=tmp_path).returncode == 0
    out = rrrobot("info", "g2.mcap", cwd=tmp_path)
    assert out.returncode == 0
    assert "sensor_msgs/msg/JointState" in out.stdout and "Chunk compression: zstd" in out.stdout
    assert "gait_controller.gait = gait2" in out.stdout
    cut = tmp_path / "cut.mcap"
    cut.write_bytes((tmp_path / "g2.mcap").read_bytes()[:40_000])
    out = rrrobot("info", str(cut), cwd=tmp_path)
    assert out.returncode == 0 and "truncated" in out.stdout


def test_split_bag_holds_what_one_file_holds(tmp_path: Path) -> None:
    runs = {"whole": [], "by_size": ["--max-bag-size", "60000"], "by_time": ["--max-bag-duration", "1.5"]}
    for name, extra in runs.items():
        out = rrrobot("simulate", "--gait", "gait1", "--cycles", "1", "-o", f"{name}.mcap", "-q", *extra,
                      cwd=tmp_path)
        assert out.returncode == 0, out.stderr
    whole = [(m.topic, m.log_time_ns, m.data) for m in BagReader(tmp_path / "whole.mcap").messages()]
    for name in ("by_size", "by_time"):
        assert not (tmp_path / f"{name}.mcap").exists()
        pieces = sorted((tmp_path / name).glob("*.mcap"))
        assert len(pieces) >= 3 and (tmp_path / name / "metadata.yaml").is_file()
        reader = BagReader(tmp_path / name)
        assert [(m.topic, m.log_time_ns, m.data) for m in reader.messages()] == whole
        out = rrrobot("info", name, cwd=tmp_path)
        assert out.returncode == 0 and "Recovered" not in out.stdout
        assert all(p.name in out.stdout for p in pieces)
        assert f"Messages:          {len(whole)}" in out.stdout
    out = rrrobot("simulate", "--gait", "gait1", "--cycles", "1", "-o", "bad.mcap", "--max-bag-size", "-5",
                  cwd=tmp_path)
    assert out.returncode == 2 and "max-bag-size must be 0 (no limit) or at least" in out.stderr


def test_every_command_has_help(tmp_path: Path) -> None:
    for command in ("simulate", "launch", "record", "play", "info", "teleop", "figures", "view",
                    "analyze", "evaluate"):
        out = rrrobot(command, "--help", cwd=tmp_path)
        assert out.returncode == 0 and "usage:" in out.stdout


@pytest.mark.slow
def test_figures(tmp_path: Path) -> None:
    out = rrrobot("figures", "--out", "figs", "-q", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    produced = {p.name for p in (tmp_path / "figs").iterdir()}
    for name in ("fig10_yaw_bracket.png", "fig12_inertias.png", "fig13_gait1_legs.png",
                 "fig14_gait1_attitude.png", "fig15_gait2_legs.png", "fig16_gait2_attitude.png",
                 "fig17_gait3.png", "fig9_g2_condition.png", "curvature_yaw.png",
                 "curvature_roll_yaw.png", "results.csv", "results.md", "rolling_gait3_paths.png",
                 "rolling_gait3_attitude.png", "rolling_results.csv", "rolling_results.md"):
        assert name in produced
    table = (tmp_path / "figs" / "results.md").read_text()
    assert "gait2_prime" in table and "gait3" in table
    rolling = (tmp_path / "figs" / "rolling_results.md").read_text()
    assert rolling.count("| gait3 | 80 |") == 3  # each damping case


@pytest.mark.slow
def test_analyze_prints_the_claims_and_writes_figures(tmp_path: Path) -> None:
    out = rrrobot("analyze", "yaw", "--at", "phi1=0.5,phi1_rate=0.3,yaw_rate=0.1", "--figure", "figs",
                  cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "G2: rank 5" in out.stdout and "[g1, g2] == 0 identically (symbolic): True" in out.stdout
    assert "N2 (d/dphi1)" in out.stdout and "differs by" in out.stdout
    assert {p.name for p in (tmp_path / "figs").iterdir()} == {"fig9_g2_condition.png", "curvature_yaw.png"}
    out = rrrobot("analyze", "yaw", "--at", "rest", "--depth", "3", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "G2: rank 4" in out.stdout


def test_record_refuses_bad_topic_names(tmp_path: Path) -> None:
    out = rrrobot("record", "-o", "x.mcap", "bad topic!", cwd=tmp_path)
    assert out.returncode == 2 and "Invalid topic name" in out.stderr
    assert not (tmp_path / "x.mcap").exists()
