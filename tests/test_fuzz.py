"""Fuzzing with hypothesis: every input the stack takes from outside either works or is refused
with a named error and a one-line reason, never another exception, a hang or a NaN state.

The default profile keeps the whole file to about 20 s; ``RRROBOT_FUZZ=long`` runs a hundred
times the examples (an overnight-style search; failures it finds land in .hypothesis/).
"""

from __future__ import annotations

import contextlib
import functools
import io
import math
import os
import random
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from rrrobot_bags import BagError, BagReader, BagWriter
from rrrobot_bringup import cli
from rrrobot_bringup.bag_info import format_info
from rrrobot_bringup.config import read_params_file
from rrrobot_gaits.controller import GaitController
from rrrobot_gaits.gaits import GaitError, make_gait
from rrrobot_msgs_py import conversions, names, parameters
from rrrobot_msgs_py.cdr import CdrError
from rrrobot_msgs_py.messages import (
    MESSAGE_CLASSES,
    ClockMsg,
    DiagnosticArrayMsg,
    DiagnosticStatusMsg,
    ImuMsg,
    JointStateMsg,
    OdometryMsg,
    StringMsg,
    decode,
)
from rrrobot_msgs_py.parameters import ParameterValueError
from rrrobot_msgs_py.qos import TOPIC_QOS
from rrrobot_sim.actuator import LegDrive
from rrrobot_sim.models import Model
from rrrobot_sim.parameters import RobotParameters
from rrrobot_sim.simulation import CommandError, DivergenceError, Simulation
from rrrobot_sim.stepping import command_torques

settings.register_profile("default", max_examples=150, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("long", max_examples=15_000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("RRROBOT_FUZZ", "default"))


def one_line(exc: BaseException) -> None:
    text = str(exc)
    assert text and "\n" not in text, f"{type(exc).__name__} without a one-line reason: {text!r}"


# -- CDR ------------------------------------------------------------------------------------------

floats = st.floats(allow_nan=True, allow_infinity=True)
texts = st.text(max_size=12)
stamps = st.integers(0, 2**31 * 1_000_000_000 - 1)
joint_states = st.builds(JointStateMsg, stamps, st.lists(texts, max_size=4).map(tuple),
                         st.lists(floats, max_size=4).map(tuple), st.lists(floats, max_size=4).map(tuple),
                         st.lists(floats, max_size=4).map(tuple), texts)
vec3, quat = st.tuples(floats, floats, floats), st.tuples(floats, floats, floats, floats)
cov9, cov36 = (st.lists(floats, min_size=n, max_size=n).map(tuple) for n in (9, 36))
messages = st.one_of(
    joint_states,
    st.builds(ImuMsg, stamps, texts, quat, vec3, cov9),
    st.builds(OdometryMsg, stamps, texts, texts, vec3, quat, cov36, vec3, vec3, cov36),
    st.builds(ClockMsg, stamps),
    st.builds(StringMsg, texts),
    st.builds(DiagnosticArrayMsg, stamps, st.lists(st.builds(
        DiagnosticStatusMsg, st.integers(0, 3), texts, texts, texts,
        st.lists(st.tuples(texts, texts), max_size=2).map(tuple)), max_size=3).map(tuple), texts),
)
CDR_HEADER = b"\x00\x01\x00\x00"


def same(a: object, b: object) -> bool:
    """Equal, NaN equal to NaN (the bytes are what round-trips)."""
    return repr(a) == repr(b)


def decode_or_refuse(type_name: str, data: bytes) -> object | None:
    """Both decoders a node may call: the class's own and the by-name one."""
    cls = MESSAGE_CLASSES[type_name]
    for call in (lambda: cls.decode(data), lambda: decode(type_name, data)):  # type: ignore[attr-defined]
        try:
            result = call()
        except CdrError as exc:
            one_line(exc)
            result = None
    return result


@given(messages)
def test_cdr_roundtrip(message: object) -> None:
    data = message.encode()  # type: ignore[attr-defined]
    assert same(decode(message.TYPE, data), message)  # type: ignore[attr-defined]


@given(st.sampled_from(sorted(MESSAGE_CLASSES)), st.binary(max_size=200))
def test_cdr_random_bytes_decode_or_refuse(type_name: str, body: bytes) -> None:
    decode_or_refuse(type_name, body)
    decode_or_refuse(type_name, CDR_HEADER + body)


@given(messages, st.data())
def test_cdr_truncated_and_mutated_messages_decode_or_refuse(message: object, data: st.DataObject) -> None:
    raw = message.encode()  # type: ignore[attr-defined]
    type_name = message.TYPE  # type: ignore[attr-defined]
    cut = data.draw(st.integers(0, len(raw) - 1))
    decode_or_refuse(type_name, raw[:cut])
    mutated = bytearray(raw)
    for _ in range(data.draw(st.integers(1, 4))):
        position = data.draw(st.integers(0, len(raw) - 1))
        mutated[position] = data.draw(st.integers(0, 255))
    decode_or_refuse(type_name, bytes(mutated))


@given(st.lists(st.sampled_from([*names.LEG_JOINTS, "body_yaw_joint", "", "leg3_joint"]), max_size=4),
       st.lists(floats, max_size=4))
def test_command_torques_are_finite_or_refused(joints: list[str], efforts: list[float]) -> None:
    try:
        torques = command_torques(joints, efforts)
    except CommandError as exc:
        one_line(exc)
        return
    assert all(math.isfinite(t) for t in torques)


# -- parameters and gait names ---------------------------------------------------------------------

PARAMETER_NAMES = sorted({name for table in parameters.NODES.values() for name in table})
EDGE_NUMBERS = st.sampled_from([10**400, 2**63, -(2**63) - 1, math.inf, -math.inf, math.nan, 1e308])
yaml_values = st.recursive(
    st.none() | st.booleans() | st.integers() | floats | st.text(max_size=8) | EDGE_NUMBERS,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner, max_size=2),
    max_leaves=6)


EDGE_TEXTS = st.sampled_from(["[" * 400 + "]" * 400, "1" * 5000, ".inf", ".nan", "&a [*a]", "'", "",
                              "!!python/name:os.system", "{a: [1, 2", "0x7fffffffffffffffff"])
assignments = st.text(max_size=40) | st.builds("{}:={}".format, st.sampled_from(PARAMETER_NAMES),
                                                st.text(max_size=20) | EDGE_TEXTS)


@given(assignments)
def test_assignment_text_parses_or_is_refused(text: str) -> None:
    try:
        name, value = parameters.parse_assignment(text)
        parameters.resolve([(name, value)])
    except ParameterValueError as exc:
        one_line(exc)


@given(st.sampled_from(PARAMETER_NAMES), yaml_values,
       st.sampled_from(["", "simulator.", "gait_controller.", "odometry.", "nobody."]))
def test_parameter_values_validate_or_are_refused(name: str, value: object, node: str) -> None:
    try:
        values = parameters.resolve([(node + name, value)])
    except ParameterValueError as exc:
        one_line(exc)
        return
    for table in values.values():
        for v in table.values():
            assert not (isinstance(v, float) and not math.isfinite(v))


@given(st.one_of(yaml_values, st.dictionaries(
    st.sampled_from(["/**", "simulator", "/gait_controller", "odometry", "robot2/simulator", "x"]),
    st.one_of(yaml_values, st.fixed_dictionaries({"ros__parameters": st.dictionaries(
        st.sampled_from([*PARAMETER_NAMES, "warp"]), yaml_values, max_size=3)})), max_size=3)))
@settings(suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
def test_params_files_load_or_are_refused(tmp_path: Path, content: object) -> None:
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(content))
    try:
        parameters.resolve([], read_params_file(path))
    except ParameterValueError as exc:
        one_line(exc)


@given(st.text(max_size=60) | EDGE_TEXTS)
@settings(suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_params_file_text_loads_or_is_refused(tmp_path: Path, text: str) -> None:
    path = tmp_path / "params.yaml"
    path.write_text(f"/**:\n  ros__parameters:\n    kp: {text}\n" if len(text) % 2 else text)
    try:
        parameters.resolve([], read_params_file(path))
    except ParameterValueError as exc:
        one_line(exc)


@given(st.text(max_size=20) | st.sampled_from(names.GAIT_NAMES))
def test_gait_names_work_or_are_refused(name: str) -> None:
    controller = GaitController()
    try:
        make_gait(name)
        controller.select(name, 0.0, (0.0, 0.0))
    except GaitError as exc:
        one_line(exc)
        assert name not in names.GAIT_NAMES


# -- bags -----------------------------------------------------------------------------------------


@functools.cache
def bag_bytes() -> bytes:
    """A small bag of ours, written once: the seed every bag fuzzer damages."""
    path = Path(tempfile.mkdtemp()) / "run.mcap"
    with BagWriter(path, run_metadata={"simulator.model": "yaw"}, chunk_size=2048) as bag:
        for topic in (names.CLOCK, names.JOINT_STATES):
            bag.add_topic(topic, names.TOPIC_TYPES[topic], TOPIC_QOS[topic])
        for k in range(300):
            t = k * 5_000_000
            bag.write(names.CLOCK, t, ClockMsg(t).encode())
            bag.write(names.JOINT_STATES, t, conversions.joint_state(
                t, "yaw", (0.01 * k, 0.0), (1.0, 0.0), (0.1, 0.0), 0.0, 0.001 * k, 0.0, 0.2).encode())
    return path.read_bytes()


def read_or_refuse(path: Path) -> int | None:
    """What a user gets from our reader and from ``rrrobot info``: messages or one line."""
    try:
        reader = BagReader(path)
        format_info(reader.info, verbose=True)
        count = sum(1 for _ in reader.messages())
    except BagError as exc:
        one_line(exc)
        count = None
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli.main(["info", str(path)])
    assert (status == 0 and not err.getvalue()) or (status == 2 and err.getvalue().count("\n") == 1)
    return count


def written(tmp_path: Path, data: bytes) -> Path:
    path = tmp_path / "fuzzed.mcap"
    path.write_bytes(data)
    return path


@given(st.data())
@settings(suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
def test_truncated_bags_recover_or_are_refused(tmp_path: Path, data: st.DataObject) -> None:
    cut = data.draw(st.integers(0, len(bag_bytes()) - 1))
    count = read_or_refuse(written(tmp_path, bag_bytes()[:cut]))
    assert count is None or count <= 600  # a cut in the summary loses no message
    if count is not None:
        assert BagReader(tmp_path / "fuzzed.mcap").info.truncated


@given(st.data())
@settings(suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
def test_corrupted_bags_read_or_are_refused(tmp_path: Path, data: st.DataObject) -> None:
    mutated = bytearray(bag_bytes())
    for _ in range(data.draw(st.integers(1, 8))):
        position = data.draw(st.integers(0, len(mutated) - 1))
        mutated[position] = data.draw(st.integers(0, 255))
    assume(bytes(mutated) != bag_bytes())
    read_or_refuse(written(tmp_path, bytes(mutated)))


@given(st.text(max_size=10).filter(lambda p: p != "ros2"), st.binary(max_size=64))
@settings(suppress_health_check=[HealthCheck.function_scoped_fixture], max_examples=30)
def test_wrong_profile_or_foreign_mcap_is_refused(tmp_path: Path, profile: str, payload: bytes) -> None:
    from mcap.writer import Writer

    path = tmp_path / "foreign.mcap"
    with path.open("wb") as handle:
        writer = Writer(handle)
        writer.start(profile=profile, library="fuzz")
        schema = writer.register_schema(name="x", encoding="jsonschema", data=b"{}")
        channel = writer.register_channel(topic="/x", message_encoding="json", schema_id=schema)
        writer.add_message(channel_id=channel, log_time=1, publish_time=1, data=payload)
        writer.finish()
    with pytest.raises(BagError, match="not a ROS 2 bag"):
        BagReader(path)
    assert read_or_refuse(path) is None


@given(st.binary(max_size=300))
@settings(suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_random_bytes_after_the_magic_are_refused_or_recovered(tmp_path: Path, tail: bytes) -> None:
    read_or_refuse(written(tmp_path, b"\x89MCAP0\r\n" + tail))


# -- the models under random torque sequences ------------------------------------------------------

torques = st.one_of(st.floats(-3.0, 3.0), st.floats(-1e6, 1e6), floats)
durations = st.integers(1, 50_000_000)  # up to 50 ms per hold


@pytest.mark.parametrize("model_name", ["yaw", "roll_yaw"])
@given(sequence=st.lists(st.tuples(torques, torques, durations), min_size=1, max_size=25),
       friction=st.booleans(), seed=st.integers(0, 2**32 - 1))
def test_random_torques_never_leave_a_nan_state(model_name: str, sequence: list[tuple[float, float, int]],
                                               friction: bool, seed: int) -> None:
    params = RobotParameters(roll_damping=random.Random(seed).uniform(0.0, 1.0))
    drive = LegDrive(damping=0.01, coulomb=0.02) if friction else LegDrive()
    sim = Simulation(Model(model_name, params), physics_rate=1000.0, drive=drive)
    for tau1, tau2, duration in sequence:
        before = sim.state
        try:
            state = sim.advance((tau1, tau2), duration)
        except (CommandError, DivergenceError) as exc:
            one_line(exc)
            assert sim.state == before  # untouched: a divergence is reported, never integrated
            if isinstance(exc, DivergenceError):
                sim.reset(keep_time=True)
            continue
        assert state.time_ns == before.time_ns + duration
        for value in (*state.q, *state.qd, *state.effort):
            assert math.isfinite(value)
        assert max(abs(e) for e in state.effort) <= drive.torque_limit + 1e-9

