"""Params files read the way rcl reads them: node-name patterns, namespaces, rclpy's values."""

from __future__ import annotations

from pathlib import Path

import pytest

from rrrobot_bringup.config import RunConfig, read_params_file
from rrrobot_msgs_py.parameters import ParameterValueError

PARAMS = """\
/**:
  ros__parameters:
    torque_limit: 0.5
/robot2/**:
  ros__parameters:
    kp: 7
/**/odometry:
  ros__parameters:
    radius: 0.25
gait_controller:
  ros__parameters:
    gait: gait2
    phase: [0, 1]
/robot3/simulator:
  ros__parameters:
    publish_rate: 100.0
some_other_node:
  ros__parameters:
    anything: 1
"""


def values(tmp_path: Path, namespace: str) -> dict[str, dict[str, object]]:
    path = tmp_path / "params.yaml"
    path.write_text(PARAMS)
    return RunConfig.from_cli([], [str(path)], namespace=namespace).values


def test_patterns_match_as_in_rcl(tmp_path: Path) -> None:
    plain = values(tmp_path, "")
    assert plain["simulator"]["torque_limit"] == 0.5 and plain["gait_controller"]["torque_limit"] == 0.5
    assert plain["gait_controller"]["gait"] == "gait2" and plain["gait_controller"]["phase"] == [0.0, 1.0]
    assert plain["odometry"]["radius"] == 0.25
    assert plain["gait_controller"]["kp"] == 2.0  # /robot2/** is another robot's
    assert plain["simulator"]["publish_rate"] == 200.0
    robot2 = values(tmp_path, "/robot2")
    assert robot2["gait_controller"]["kp"] == 7.0 and robot2["odometry"]["radius"] == 0.25
    assert robot2["gait_controller"]["gait"] == "gait3"  # `gait_controller` is /gait_controller
    robot3 = values(tmp_path, "robot3")
    assert robot3["simulator"]["publish_rate"] == 100.0


def test_a_node_section_overrides_the_wildcard(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("simulator:\n  ros__parameters:\n    torque_limit: 0.8\n"
                    "/**:\n  ros__parameters:\n    torque_limit: 0.5\n")
    entries = read_params_file(path)
    assert [(node, dict(v)) for _, node, v in entries] == [
        (None, {"torque_limit": 0.5}), ("simulator", {"torque_limit": 0.8})]
    assert RunConfig.from_cli([], [str(path)]).values["simulator"]["torque_limit"] == 0.8


def test_exponent_floats_are_doubles_as_rcl_reads_them(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    kp: 1e1\n    kd: 5E-1\n    gait: \"1e1\"\n")
    assert [dict(v) for _, _, v in read_params_file(path)] == [{"kp": 10.0, "kd": 0.5, "gait": "1e1"}]
    assert RunConfig.from_cli(["kp:=2.5e1"], []).values["gait_controller"]["kp"] == 25.0


@pytest.mark.parametrize(("text", "reason"), [
    ("[1, 2]", "must map node names"),
    ("simulator: 3", "no ros__parameters"),
    ("a: [", "not valid YAML"),
])
def test_bad_files_are_one_line(tmp_path: Path, text: str, reason: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ParameterValueError, match=reason):
        read_params_file(path)
