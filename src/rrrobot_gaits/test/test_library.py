"""Gait files: the format round-trips, bad files are refused with line and reason, library
gaits are selected by name like built-in ones, and built-ins export to the same reference."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rrrobot_gaits import configure
from rrrobot_gaits.controller import GaitController
from rrrobot_gaits.gaits import Gait, GaitError, SequenceGait, SinusoidGait, SquareGait, make_gait
from rrrobot_gaits.library import (
    GAIT_PATH_VARIABLE,
    GaitFile,
    GaitFileError,
    GaitLibrary,
    Performance,
    dump_gait_file,
    export_gait_file,
    installed_directory,
    load_gait_file,
    parse_gait_file,
)
from rrrobot_gaits.periodic import FourierGait, KeyframeGait, export_builtin, mirrored
from rrrobot_msgs_py.parameters import GAIT_CONTROLLER, defaults

CYCLIC = ["yaw_bracket", "gait1", "gait1_prime", "gait2", "gait2_prime", "gait3", "translate"]

FOURIER = """\
format: 1
name: wobble
description: two harmonics on leg 1
period: 0.8
ramp_time: 0.5
fourier:
  mean: [0.1, 1.4]
  leg1: {cos: [0.3, -0.05], sin: [0.1]}
  leg2: {sin: [0.2, 0.0, 0.04]}
performance:
  velocity: [1.0e-4, -2.0e-5]
  yaw_rate: 0.001
  objective: translate 1 0
  peak_friction_ratio: 0.05
  parameters: {model: rolling, roll_damping: 1.0}
"""


def samples(gait: Gait) -> np.ndarray:
    assert gait.duration is not None
    # Off the keyframes, where the acceleration jumps (either one-sided value is right there).
    times = np.concatenate([np.linspace(-0.1, gait.duration + 0.5, 1777) + 1.234e-5, [gait.duration]])
    return np.array([[*r.position, *r.velocity, *r.acceleration]
                     for r in (gait.reference(float(t)) for t in times)])


@pytest.mark.parametrize("name", CYCLIC)
@pytest.mark.parametrize("cycles", [1, 3])
def test_exported_builtin_reads_back_as_the_same_reference(name: str, cycles: int) -> None:
    builtin = make_gait(name, cycles=cycles)
    text = dump_gait_file(export_gait_file(name))
    loaded = parse_gait_file(text, "exported").make(cycles)
    np.testing.assert_allclose(samples(loaded), samples(builtin), rtol=0, atol=1e-12)


def test_export_of_retuned_and_joined_gaits() -> None:
    retuned = SinusoidGait(amplitude=0.6, frequency=3.1, phase=(0.4, -1.0), offset=(0.2, 1.3),
                           ramp_time=0.7, cycles=2)
    np.testing.assert_allclose(samples(export_builtin("gait3", retuned)), samples(retuned), atol=1e-12)
    # A sequence whose pieces start at different poses: the joining moves export too.
    joined = SequenceGait("joined", ((SquareGait("a", 0.0, 0.5), 1), (SquareGait("b", 1.0, 1.5, 2), 2)),
                          cycles=2)
    np.testing.assert_allclose(samples(export_builtin("joined", joined)), samples(joined), atol=1e-12)
    with pytest.raises(GaitError, match="no cycle"):
        export_builtin("hold")


def test_fourier_file_fields_and_round_trip() -> None:
    gait_file = parse_gait_file(FOURIER, "wobble.yaml")
    gait = gait_file.gait
    assert isinstance(gait, FourierGait)
    assert gait.cos == ((0.3, -0.05), ()) and gait.sin == ((0.1,), (0.2, 0.0, 0.04))
    assert gait_file.performance == Performance(
        velocity=(1e-4, -2e-5), yaw_rate=0.001, parameters={"model": "rolling", "roll_damping": 1.0},
        objective="translate 1 0", peak_friction_ratio=0.05)
    again = parse_gait_file(dump_gait_file(gait_file), "again")
    assert again.gait == gait and again.performance == gait_file.performance


def test_fourier_envelope_starts_and_ends_at_rest_with_continuous_rate() -> None:
    gait = parse_gait_file(FOURIER).make(cycles=2)
    assert gait.duration == pytest.approx(2 * 0.8 + 0.5)
    for t in (0.0, gait.duration, gait.duration + 1.0):
        r = gait.reference(t)
        assert r.position == pytest.approx((0.1, 1.4), abs=1e-12)
        assert r.velocity == pytest.approx((0.0, 0.0), abs=1e-12)
    # The rate is the derivative of the position (central differences), everywhere.
    h = 1e-6
    for t in np.linspace(0.01, gait.duration - 0.01, 97):
        ahead, behind, here = gait.reference(t + h), gait.reference(t - h), gait.reference(t)
        numeric = (np.array(ahead.position) - np.array(behind.position)) / (2 * h)
        np.testing.assert_allclose(here.velocity, numeric, atol=1e-6)
        numeric_acc = (np.array(ahead.velocity) - np.array(behind.velocity)) / (2 * h)
        np.testing.assert_allclose(here.acceleration, numeric_acc, atol=1e-4)


BAD = [
    ("", 1, "empty file"),
    ("format: 1\nname: x\nperiod: [1\n", 4, "not YAML"),
    ("- 1\n- 2\n", 1, "must be a mapping"),
    ("format: 2\nname: x\nperiod: 1\nkeyframes: [[0, 0, 0], [0.5, 1, 1]]\n", 1, "format must be 1, got 2"),
    ("format: 1\nname: x\nperiod: 1\nfourier:\n  mean: [0, 0]\n  turns: [0.5, 0]\n"
     "  leg1: {cos: [0.1], sin: [0]}\n  leg2: {cos: [0.1], sin: [0]}\n", 6,
     "fourier.turns must be two integers, got [0.5, 0]"),
    ("format: 1\nname: x\nperiod: 1\nkeyframes: [[0, 0, 0], [0.5, 1, 1]]\nspeed: 3\n", 5,
     "unknown key 'speed'"),
    ("format: 1\nname: x\nkeyframes: [[0, 0, 0], [0.5, 1, 1]]\n", 1, "lacks 'period'"),
    ("format: 1\nname: gait3\nperiod: 1\nkeyframes: [[0, 0, 0], [0.5, 1, 1]]\n", 2, "built-in"),
    ("format: 1\nname: Bad-Name\nperiod: 1\nkeyframes: [[0, 0, 0], [0.5, 1, 1]]\n", 2, "lower case"),
    ("format: 1\nname: x\nperiod: -1\nkeyframes: [[0, 0, 0], [0.5, 1, 1]]\n", 3, "period must be > 0"),
    ("format: 1\nname: x\nperiod: 1\n", 1, "exactly one of"),
    ("format: 1\nname: x\nperiod: 1\nkeyframes:\n  - [0, 0, 0]\n  - [0.5, 1, 1]\n  - [0.4, 1, 0]\n", 7,
     "must be later than 0.5"),
    ("format: 1\nname: x\nperiod: 1\nkeyframes:\n  - [0, 0, 0]\n  - [1.5, 1, 1]\n", 6,
     "before the period"),
    ("format: 1\nname: x\nperiod: 1\nkeyframes:\n  - [0, 0, 0]\n  - [0.5, 1]\n", 6, "needs 3 numbers"),
    ("format: 1\nname: x\nperiod: 1\nkeyframes:\n  - [0, 0, 0]\n  - [0.5, one, 1]\n", 6,
     "finite number, got 'one'"),
    ("format: 1\nname: x\nperiod: 1\nramp_time: 1\nkeyframes: [[0, 0, 0], [0.5, 1, 1]]\n", 4,
     "fourier gaits only"),
    ("format: 1\nname: x\nperiod: 1\nfourier:\n  mean: [0, 0]\n  leg1: {cos: [.nan]}\n  leg2: {}\n", 6,
     "finite number"),
    ("format: 1\nname: x\nperiod: 1\nfourier:\n  mean: [0, 0]\n  leg1: {}\n", 5, "lacks 'leg2'"),
    ("format: 1\nname: x\nperiod: 1\nkeyframes: [[0, 0, 0], [0.5, 1, 1]]\nperformance:\n"
     "  velocity: [1, 2]\n", 6, "lacks 'yaw_rate'"),
]


@pytest.mark.parametrize(("text", "line", "reason"), BAD)
def test_bad_file_refused_with_line_and_reason(text: str, line: int, reason: str) -> None:
    with pytest.raises(GaitFileError) as info:
        parse_gait_file(text, "bad.yaml")
    message = str(info.value)
    assert message.startswith(f"bad.yaml:{line}: "), message
    assert reason in message and "\n" not in message


def write(directory: Path, gait_file: GaitFile) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{gait_file.name}.yaml"
    path.write_text(dump_gait_file(gait_file))
    return path


def test_library_selects_gaits_by_name_user_directories_first(tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    wobble = parse_gait_file(FOURIER)
    slow = replace(wobble, gait=replace(wobble.gait, cycle_time=2.0))
    write(tmp_path / "user", slow)
    write(tmp_path / "env", wobble)
    monkeypatch.setenv(GAIT_PATH_VARIABLE, str(tmp_path / "env"))
    values = {**defaults(GAIT_CONTROLLER), "gait": "wobble", "gait_path": str(tmp_path / "user")}
    assert configure.gait(values).period == 2.0  # the parameter's directory before the variable's
    assert configure.gait({**values, "gait_path": ""}).period == 0.8
    controller = configure.controller({**values, "cycles": 1})
    controller.command(0.0, (0.1, 1.4), (0.0, 0.0))  # the first command starts the gait
    torques, reference = controller.command(0.3, (0.1, 1.4), (0.0, 0.0))
    assert reference == slow.make(1).reference(0.3) and all(math.isfinite(v) for v in torques)
    # The gait topic and parameter path (request) reaches library and built-in gaits alike.
    assert controller.request("gait3", 1.0, reference.position)
    assert controller.request("wobble", 2.0, controller.reference(2.0).position)
    with pytest.raises(GaitError, match=r"valid gaits: .*gait3.*wobble"):
        controller.select("nosuch", 3.0, (0.0, 0.0))
    assert GaitController("gait3").library is None  # without a library: built-ins only
    with pytest.raises(GaitError, match="unknown gait 'wobble'"):
        GaitController("wobble")


def test_library_refuses_bad_files_and_misnamed_files(tmp_path: Path) -> None:
    (tmp_path / "broken.yaml").write_text("format: 1\nname: broken\nperiod: 1\nfourier: 3\n")
    with pytest.raises(GaitFileError, match=r"broken.yaml:4: fourier must be a mapping"):
        GaitLibrary([tmp_path])
    (tmp_path / "broken.yaml").unlink()
    write(tmp_path, parse_gait_file(FOURIER)).rename(tmp_path / "other.yaml")
    with pytest.raises(GaitFileError, match=r"must be named wobble\.yaml"):
        GaitLibrary([tmp_path])
    with pytest.raises(GaitFileError, match="does not exist"):
        GaitLibrary([tmp_path / "missing"])
    with pytest.raises(GaitFileError, match="cannot read"):
        load_gait_file(tmp_path / "missing.yaml")


def test_installed_library_is_found_and_valid() -> None:
    directory = installed_directory()
    assert directory is not None and directory.name == "gaits"
    library = GaitLibrary([directory])
    for gait_file in library.files():
        assert isinstance(gait_file.gait, FourierGait | KeyframeGait)


def test_given_files_come_before_the_directories(tmp_path: Path) -> None:
    base = parse_gait_file(FOURIER)
    write(tmp_path, base)
    given = replace(base, description="given, not read")
    library = GaitLibrary([tmp_path], files=[given])
    assert library.get(base.name) == given and library.names() == (base.name,)
    assert GaitLibrary([], files=[given]).names() == (base.name,)


WINDING = FourierGait("spin", 0.8, (0.0, math.pi), ((0.1,), ()), ((), (0.2,)), ramp_time=0.5,
                      turns=(-1, 2))


def test_winding_gait_turns_smoothly_and_ends_whole_turns_on() -> None:
    gait = replace(WINDING, cycles=3)
    assert gait.duration == pytest.approx(3 * 0.8 + 0.5)
    end = gait.reference(gait.duration + 0.2)
    assert end.position == pytest.approx((-3 * 2 * math.pi, math.pi + 6 * 2 * math.pi), abs=1e-12)
    assert end.velocity == pytest.approx((0.0, 0.0), abs=1e-12)
    # Once ramped up, each leg turns at turns x 2 pi / T on average over a cycle.
    a, b = gait.reference(1.0), gait.reference(1.8)
    assert b.position[0] - a.position[0] == pytest.approx(-2 * math.pi, abs=1e-9)
    h = 1e-6
    for t in np.linspace(0.01, gait.duration - 0.01, 53):
        ahead, behind, here = gait.reference(t + h), gait.reference(t - h), gait.reference(t)
        numeric = (np.array(ahead.position) - np.array(behind.position)) / (2 * h)
        np.testing.assert_allclose(here.velocity, numeric, atol=1e-5)
        numeric_acc = (np.array(ahead.velocity) - np.array(behind.velocity)) / (2 * h)
        np.testing.assert_allclose(here.acceleration, numeric_acc, atol=1e-3)


def test_winding_gait_file_and_its_refusals() -> None:
    gait_file = GaitFile("spin", WINDING)
    text = dump_gait_file(gait_file)
    assert "turns: [-1, 2]" in text
    assert parse_gait_file(text).gait == WINDING
    with pytest.raises(GaitFileError, match=r"^x:7: fourier.turns must be two integers"):
        parse_gait_file(text.replace("turns: [-1, 2]", "turns: [1.5, 2]"), "x")
    with pytest.raises(GaitFileError, match="needs ramp_time <= period"):
        parse_gait_file(text.replace("ramp_time: 0.5", "ramp_time: 0.9"), "x")
    mirror = mirrored(WINDING, "m", reflect_x=True, swap_legs=True)
    assert mirror.turns == (-2, 1) and mirror.mean == pytest.approx((0.0, math.pi))


def test_controller_joins_the_next_gait_after_a_winding_one_at_the_nearest_pose(tmp_path: Path) -> None:
    write(tmp_path, GaitFile("spin", WINDING))
    controller = GaitController("spin", cycles=4, library=GaitLibrary([tmp_path]))
    controller.command(0.0, WINDING.mean, (0.0, 0.0))
    end = controller.reference(10.0).position  # rests 4 turns and 8 turns on
    assert end == pytest.approx((-8 * math.pi, math.pi + 16 * math.pi))
    controller.select("gait3", 10.0, end)
    assert controller.gait_time(10.0) == pytest.approx(-1.5 * math.pi / 2)  # leg 2: pi/2 at 1 rad/s peak
    start = controller.reference(10.0 - controller.gait_time(10.0)).position
    assert start == pytest.approx((-8 * math.pi, math.pi / 2 + 16 * math.pi))
    # Within a turn the path is the plain one (no wrapping of ordinary moves).
    controller.select("gait2_prime", 20.0, (0.0, 0.0))
    start = controller.reference(20.0 - controller.gait_time(20.0)).position
    assert start == pytest.approx((math.pi, math.pi))
