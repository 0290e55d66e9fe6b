"""The parameter table: validation, -p assignments and ROS params files."""

from __future__ import annotations

import math

import pytest

from rrrobot_msgs_py.parameters import (
    GAIT_CONTROLLER,
    SIMULATOR,
    ParameterValueError,
    parse_assignment,
    resolve,
)


def test_validation_reasons() -> None:
    with pytest.raises(ParameterValueError, match="below its minimum"):
        SIMULATOR["physics_rate"].validate(-5.0)
    with pytest.raises(ParameterValueError, match="one of"):
        SIMULATOR["model"].validate("moonwalk")  # gait names are the gait library's to check
    with pytest.raises(ParameterValueError, match="finite"):
        GAIT_CONTROLLER["kp"].validate(math.nan)
    with pytest.raises(ParameterValueError, match="integer"):
        GAIT_CONTROLLER["cycles"].validate(2.5)
    with pytest.raises(ParameterValueError, match="needs 2"):
        GAIT_CONTROLLER["phase"].validate([0.0])
    assert GAIT_CONTROLLER["cycles"].validate(3.0) == 3
    assert SIMULATOR["initial_leg_angles"].validate([]) == []


def test_assignments_override_file_values() -> None:
    files = [("a.yaml [/**]", None, {"torque_limit": 0.5}),
             ("a.yaml [gait_controller]", "gait_controller", {"gait": "gait2", "kp": 4.0})]
    values = resolve([parse_assignment("kp:=3.0"), parse_assignment("simulator.torque_limit:=0.7")],
                     files)
    assert values["gait_controller"]["gait"] == "gait2"
    assert values["gait_controller"]["kp"] == 3.0  # -p wins over the file
    assert values["gait_controller"]["torque_limit"] == 0.5
    assert values["simulator"]["torque_limit"] == 0.7
    with pytest.raises(ParameterValueError, match=r"a.yaml \[/\*\*\]: unknown parameter 'warp'"):
        resolve([], [("a.yaml [/**]", None, {"warp": 1})])


def test_unknown_and_malformed() -> None:
    with pytest.raises(ParameterValueError, match="unknown parameter"):
        resolve([("warp_speed", 9)])
    with pytest.raises(ParameterValueError, match="NAME:=VALUE"):
        parse_assignment("kp=3")
    with pytest.raises(ParameterValueError, match="unknown node"):
        resolve([("planner.kp", 1.0)])
