"""Gait files (docs/gait-files.md) and the gait library: gaits selected by name like built-ins.

A gait file is YAML: a name, a period, the shape (``fourier`` or ``keyframes``) and optional
``performance`` metadata (what the gait does on the rolling model, measured by ``rrrobot
optimize``). :func:`parse_gait_file` validates it and refuses a bad one with the line and the
reason (:class:`GaitFileError`). :class:`GaitLibrary` finds the files of the installed library
(the ``gaits`` directory of ``rrrobot_gaits``'s share directory), of the directories in
``RRROBOT_GAIT_PATH`` and of the gait controller's ``gait_path`` parameter; the user's
directories come first, so a user file of a library gait's name replaces it.
:func:`make_named_gait` builds a built-in gait or a library gait by name.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import re
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rrrobot_gaits.gaits import Gait, Gait3Settings, GaitError, make_gait
from rrrobot_gaits.periodic import FourierGait, KeyframeGait, export_builtin
from rrrobot_msgs_py.names import GAIT_NAMES

FORMAT_VERSION = 1
GAIT_PATH_VARIABLE = "RRROBOT_GAIT_PATH"
"""Environment variable: directories of user gait files, separated by os.pathsep."""
PACKAGE = "rrrobot_gaits"
LIBRARY_SUBDIRECTORY = "gaits"
"""The library's directory inside the package's share directory (and its source tree)."""
SUFFIX = ".yaml"
NAME_PATTERN = re.compile(r"[a-z][a-z0-9_]{0,63}")


class GaitFileError(GaitError):
    """A gait file that cannot be used: ``origin:line: reason``."""


@dataclass(frozen=True)
class Performance:
    """What a gait does on the rolling model in steady state, as measured (SI units).

    Attributes
    ----------
    velocity:
        Rest-equivalent velocity of B in base_link (vx, vy), m/s: the world displacement of
        each steady cycle, turned into the heading at the cycle's start, per second.
    yaw_rate:
        Net yaw per second, rad/s (counter-clockwise seen from above positive).
    parameters:
        The parameters it was measured with (model, body, damping, torque_limit, gains, ...).
    objective:
        What it was optimised for, e.g. ``translate 1 0`` or ``turn``.
    peak_friction_ratio, peak_torque, peak_leg_speed, min_leg_clearance:
        Worst values over the measured run: |F_t|/F_n, N m, rad/s, m.
    """

    velocity: tuple[float, float]
    yaw_rate: float
    parameters: Mapping[str, Any] = field(default_factory=dict)
    objective: str = ""
    peak_friction_ratio: float | None = None
    peak_torque: float | None = None
    peak_leg_speed: float | None = None
    min_leg_clearance: float | None = None

    @property
    def speed(self) -> float:
        """|velocity|, m/s."""
        return math.hypot(*self.velocity)

    @property
    def heading(self) -> float:
        """Direction of travel in base_link, atan2(vy, vx), rad."""
        return math.atan2(self.velocity[1], self.velocity[0])


@dataclass(frozen=True)
class GaitFile:
    """One gait file, validated: the gait (with cycles 0) and its metadata."""

    name: str
    gait: FourierGait | KeyframeGait
    description: str = ""
    performance: Performance | None = None
    origin: str = ""
    """The file it came from (empty for a gait built in memory)."""

    def make(self, cycles: int = 0) -> FourierGait | KeyframeGait:
        """The gait running ``cycles`` cycles (0 = forever)."""
        from dataclasses import replace

        return replace(self.gait, cycles=cycles)


# -- reading --------------------------------------------------------------------------------


class _Reader:
    """Walks a composed YAML node tree, so every error can name its line."""

    def __init__(self, origin: str) -> None:
        self.origin = origin
        self._constructor = yaml.constructor.SafeConstructor()

    def fail(self, node: yaml.Node, reason: str) -> GaitFileError:
        return GaitFileError(f"{self.origin}:{node.start_mark.line + 1}: {reason}")

    def mapping(self, node: yaml.Node, what: str, required: Iterable[str],
                optional: Iterable[str]) -> dict[str, tuple[yaml.Node, yaml.Node]]:
        if not isinstance(node, yaml.MappingNode):
            raise self.fail(node, f"{what} must be a mapping")
        required, optional = tuple(required), tuple(optional)
        entries: dict[str, tuple[yaml.Node, yaml.Node]] = {}
        for key, value in node.value:
            name = self.construct(key)
            if not isinstance(name, str) or name not in required + optional:
                raise self.fail(key, f"unknown key {name!r} in {what}; expected: "
                                     f"{', '.join(required + optional)}")
            if name in entries:
                raise self.fail(key, f"{name!r} given twice in {what}")
            entries[name] = (key, value)
        for name in required:
            if name not in entries:
                raise self.fail(node, f"{what} lacks {name!r}")
        return entries

    def scalar(self, node: yaml.Node) -> Any:
        if not isinstance(node, yaml.ScalarNode):
            raise self.fail(node, "expected a single value")
        return self.construct(node)

    def construct(self, node: yaml.Node) -> Any:
        """The Python value of ``node`` (PyYAML's safe constructor)."""
        return self._constructor.construct_object(node, deep=True)  # type: ignore[no-untyped-call]

    def number(self, node: yaml.Node, what: str, *, positive: bool = False) -> float:
        value = self.scalar(node) if isinstance(node, yaml.ScalarNode) else None
        if isinstance(value, str):  # YAML 1.1 reads 1e-3 (no dot) as a string
            with contextlib.suppress(ValueError):
                value = float(value)
        if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
            raise self.fail(node, f"{what} must be a finite number, got {_shown(node)}")
        if positive and not value > 0.0:
            raise self.fail(node, f"{what} must be > 0, got {value}")
        return float(value)

    def numbers(self, node: yaml.Node, what: str, length: int | None = None) -> tuple[float, ...]:
        if not isinstance(node, yaml.SequenceNode):
            raise self.fail(node, f"{what} must be a list of numbers")
        if length is not None and len(node.value) != length:
            raise self.fail(node, f"{what} needs {length} numbers, got {len(node.value)}")
        return tuple(self.number(item, what) for item in node.value)

    def text(self, node: yaml.Node, what: str) -> str:
        value = self.scalar(node)
        if not isinstance(value, str):
            raise self.fail(node, f"{what} must be a string, got {_shown(node)}")
        return value


def _shown(node: yaml.Node) -> str:
    """What a node holds, as the file spells it: a number as written, a string quoted, a
    short list in full, else its kind."""
    if isinstance(node, yaml.ScalarNode):
        return repr(node.value) if node.tag.endswith(":str") else str(node.value)
    if isinstance(node, yaml.SequenceNode):
        if len(node.value) <= 4 and all(isinstance(n, yaml.ScalarNode) for n in node.value):
            return "[" + ", ".join(_shown(n) for n in node.value) + "]"
        return "a list"
    return "a mapping"


_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
"""libyaml's parser where PyYAML has it (ten times faster; the same nodes and marks)."""

TOP_KEYS = ("format", "name", "period")
OPTIONAL_KEYS = ("description", "fourier", "keyframes", "ramp_time", "performance")
PERFORMANCE_KEYS = ("velocity", "yaw_rate")
PERFORMANCE_OPTIONAL = ("parameters", "objective", "peak_friction_ratio", "peak_torque",
                        "peak_leg_speed", "min_leg_clearance")


def parse_gait_file(text: str, origin: str = "<gait file>") -> GaitFile:
    """The gait file in ``text``; GaitFileError (``origin:line: reason``) if it is not one."""
    reader = _Reader(origin)
    try:
        root = yaml.compose(text, Loader=_LOADER)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f"{mark.line + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise GaitFileError(f"{origin}:{line}not YAML: {problem}") from exc
    except RecursionError as exc:
        raise GaitFileError(f"{origin}: nested too deeply") from exc
    if root is None:
        raise GaitFileError(f"{origin}:1: empty file: a gait file needs {', '.join(TOP_KEYS)}")
    top = reader.mapping(root, "a gait file", TOP_KEYS, OPTIONAL_KEYS)
    version_node = top["format"][1]
    if reader.scalar(version_node) != FORMAT_VERSION:
        raise reader.fail(version_node, f"format must be {FORMAT_VERSION}, got {_shown(version_node)}")
    name_node = top["name"][1]
    name = reader.text(name_node, "name")
    if not NAME_PATTERN.fullmatch(name):
        raise reader.fail(name_node, f"name {name!r} must be lower case letters, digits and _, "
                                     "starting with a letter (at most 64)")
    if name in GAIT_NAMES:
        raise reader.fail(name_node, f"name {name!r} is a built-in gait's")
    period = reader.number(top["period"][1], "period", positive=True)
    shapes = [k for k in ("fourier", "keyframes") if k in top]
    if len(shapes) != 1:
        raise reader.fail(root, "a gait file needs exactly one of 'fourier' and 'keyframes'")
    gait: FourierGait | KeyframeGait
    try:
        if shapes[0] == "fourier":
            ramp = reader.number(top["ramp_time"][1], "ramp_time", positive=True) \
                if "ramp_time" in top else 1.0
            gait = _fourier(reader, top["fourier"][1], name, period, ramp)
        else:
            if "ramp_time" in top:
                raise reader.fail(top["ramp_time"][0], "ramp_time applies to fourier gaits only "
                                                       "(keyframe gaits start and stop at rest)")
            gait = _keyframes(reader, top["keyframes"][1], name, period)
    except GaitFileError:
        raise
    except GaitError as exc:
        raise reader.fail(top[shapes[0]][1], str(exc)) from exc
    description = reader.text(top["description"][1], "description") if "description" in top else ""
    performance = _performance(reader, top["performance"][1]) if "performance" in top else None
    return GaitFile(name, gait, description, performance, origin)


def _fourier(reader: _Reader, node: yaml.Node, name: str, period: float, ramp: float) -> FourierGait:
    entries = reader.mapping(node, "fourier", ("mean", "leg1", "leg2"), ("turns",))
    mean = reader.numbers(entries["mean"][1], "fourier.mean", 2)
    turns = (0, 0)
    if "turns" in entries:
        turns_node = entries["turns"][1]
        values = reader.construct(turns_node) if isinstance(turns_node, yaml.SequenceNode) else None
        if not (isinstance(values, list) and len(values) == 2
                and all(isinstance(n, int) and not isinstance(n, bool) for n in values)):
            raise reader.fail(turns_node, f"fourier.turns must be two integers, got {_shown(turns_node)}")
        turns = (values[0], values[1])
    cos: list[tuple[float, ...]] = []
    sin: list[tuple[float, ...]] = []
    for leg in ("leg1", "leg2"):
        terms = reader.mapping(entries[leg][1], f"fourier.{leg}", (), ("cos", "sin"))
        cos.append(reader.numbers(terms["cos"][1], f"fourier.{leg}.cos") if "cos" in terms else ())
        sin.append(reader.numbers(terms["sin"][1], f"fourier.{leg}.sin") if "sin" in terms else ())
    return FourierGait(name, period, (mean[0], mean[1]), (cos[0], cos[1]), (sin[0], sin[1]),
                       ramp_time=ramp, turns=turns)


def _keyframes(reader: _Reader, node: yaml.Node, name: str, period: float) -> KeyframeGait:
    if not isinstance(node, yaml.SequenceNode) or len(node.value) < 2:
        raise reader.fail(node, "keyframes must be a list of at least two [t, phi1, phi2]")
    rows = [reader.numbers(item, "a keyframe [t, phi1, phi2]", 3) for item in node.value]
    for index in range(1, len(rows)):
        if not rows[index][0] > rows[index - 1][0]:
            raise reader.fail(node.value[index], f"keyframe time {rows[index][0]} must be later "
                                                 f"than {rows[index - 1][0]}")
    if rows[0][0] != 0.0:
        raise reader.fail(node.value[0], f"the first keyframe must be at t = 0, got {rows[0][0]}")
    if not rows[-1][0] < period:
        raise reader.fail(node.value[-1], f"keyframe time {rows[-1][0]} must be before the period "
                                          f"{period} s")
    return KeyframeGait(name, period, tuple(r[0] for r in rows), tuple((r[1], r[2]) for r in rows))


def _performance(reader: _Reader, node: yaml.Node) -> Performance:
    entries = reader.mapping(node, "performance", PERFORMANCE_KEYS, PERFORMANCE_OPTIONAL)
    velocity = reader.numbers(entries["velocity"][1], "performance.velocity", 2)
    optional: dict[str, float | None] = {
        key: reader.number(entries[key][1], f"performance.{key}") if key in entries else None
        for key in ("peak_friction_ratio", "peak_torque", "peak_leg_speed", "min_leg_clearance")}
    parameters: dict[str, Any] = {}
    if "parameters" in entries:
        params_node = entries["parameters"][1]
        if not isinstance(params_node, yaml.MappingNode):
            raise reader.fail(params_node, "performance.parameters must be a mapping")
        parameters = {str(k): v for k, v in reader.construct(params_node).items()}
    return Performance(
        velocity=(velocity[0], velocity[1]),
        yaw_rate=reader.number(entries["yaw_rate"][1], "performance.yaw_rate"),
        parameters=parameters,
        objective=reader.text(entries["objective"][1], "performance.objective")
        if "objective" in entries else "",
        **optional)


@functools.lru_cache(maxsize=256)
def _parsed(text: str, origin: str) -> GaitFile:
    """:func:`parse_gait_file`, remembered: a controller is built per run and reads every file
    of its library, which rarely changes between runs."""
    return parse_gait_file(text, origin)


def load_gait_file(path: str | os.PathLike[str]) -> GaitFile:
    """The gait file at ``path``; GaitFileError if it is unreadable or invalid."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise GaitFileError(f"{path}: cannot read: {exc}") from exc
    return _parsed(text, str(path))


def load_library_file(path: str | os.PathLike[str]) -> GaitFile:
    """:func:`load_gait_file` for a library: the file must also be named after its gait (the
    name selects it), else GaitFileError."""
    gait_file = load_gait_file(path)
    if Path(path).name != f"{gait_file.name}{SUFFIX}":
        raise GaitFileError(f"{path}: the file of gait {gait_file.name!r} must be "
                            f"named {gait_file.name}{SUFFIX}")
    return gait_file


# -- writing --------------------------------------------------------------------------------


def gait_file_data(gait_file: GaitFile) -> dict[str, Any]:
    """The gait file as plain data, in the order the format documents."""
    gait = gait_file.gait
    data: dict[str, Any] = {"format": FORMAT_VERSION, "name": gait_file.name}
    if gait_file.description:
        data["description"] = gait_file.description
    data["period"] = gait.period
    if isinstance(gait, FourierGait):
        data["ramp_time"] = gait.ramp_time
        data["fourier"] = {
            "mean": list(gait.mean),
            **({"turns": list(gait.turns)} if any(gait.turns) else {}),
            **{f"leg{leg + 1}": {"cos": list(gait.cos[leg]), "sin": list(gait.sin[leg])}
               for leg in (0, 1)}}
    else:
        data["keyframes"] = [[t, *pose] for t, pose in zip(gait.times, gait.poses, strict=True)]
    p = gait_file.performance
    if p is not None:
        perf: dict[str, Any] = {"velocity": list(p.velocity), "yaw_rate": p.yaw_rate}
        if p.objective:
            perf["objective"] = p.objective
        for key in ("peak_friction_ratio", "peak_torque", "peak_leg_speed", "min_leg_clearance"):
            if getattr(p, key) is not None:
                perf[key] = getattr(p, key)
        if p.parameters:
            perf["parameters"] = dict(p.parameters)
        data["performance"] = perf
    return data


class _FlowListDumper(yaml.SafeDumper):
    """Lists of numbers on one line ([t, phi1, phi2]), mappings in block style."""


def _represent_list(dumper: yaml.SafeDumper, data: list[Any]) -> yaml.Node:
    flow = all(isinstance(v, int | float) and not isinstance(v, bool) for v in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_FlowListDumper.add_representer(list, _represent_list)


def dump_gait_file(gait_file: GaitFile) -> str:
    """The gait file's YAML text (floats written with every digit: it reads back the same)."""
    return yaml.dump(gait_file_data(gait_file), Dumper=_FlowListDumper, sort_keys=False,
                     width=100, allow_unicode=True)


def export_gait_file(name: str, description: str = "") -> GaitFile:
    """The built-in gait ``name`` as a gait file (GaitError for hold, manual, unknown names).

    The file's name is ``name`` with ``_exported`` appended: a library gait may not take a
    built-in's name, and the exported file is meant to be edited into a new gait.
    """
    gait = export_builtin(name)
    exported = f"{name}_exported"
    from dataclasses import replace

    return GaitFile(exported, replace(gait, name=exported),
                    description or f"the built-in gait {name}, exported", None, "")


# -- the library ----------------------------------------------------------------------------


def installed_directory() -> Path | None:
    """The installed library: the source tree's ``src/rrrobot_gaits/gaits`` in a checkout (an
    editable install, so edits count at once), else ``share/rrrobot_gaits/gaits`` found through
    the ament index (a ROS install) or under the Python prefix (a pip install); None if none
    exists."""
    candidates = [Path(__file__).resolve().parent.parent / LIBRARY_SUBDIRECTORY]
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        with contextlib.suppress(PackageNotFoundError, ValueError, OSError):  # OSError: no AMENT_PREFIX_PATH
            candidates.append(Path(get_package_share_directory(PACKAGE)) / LIBRARY_SUBDIRECTORY)
    except ImportError:
        pass
    candidates.append(Path(sys.prefix) / "share" / PACKAGE / LIBRARY_SUBDIRECTORY)
    for candidate in candidates:
        if candidate.is_dir():
            return candidate
    return None


def user_directories(gait_path: str = "") -> list[Path]:
    """Directories of user gait files: ``gait_path`` (the parameter), then RRROBOT_GAIT_PATH;
    each an os.pathsep-separated list, empty entries skipped."""
    entries = [*gait_path.split(os.pathsep), *os.environ.get(GAIT_PATH_VARIABLE, "").split(os.pathsep)]
    return [Path(e).expanduser() for e in entries if e.strip()]


class GaitLibrary:
    """Gait files by name: ``files`` given as such, then those of ``directories`` (earlier ones
    win a name both hold).

    Files are read when the library is made; a bad file is refused then, with its line and
    the reason, so a typo is never a silently missing gait.
    """

    def __init__(self, directories: Sequence[Path], files: Sequence[GaitFile] = ()) -> None:
        self.directories = tuple(directories)
        self._files: dict[str, GaitFile] = {}
        for gait_file in files:
            self._files.setdefault(gait_file.name, gait_file)
        for directory in self.directories:
            if not directory.is_dir():
                raise GaitFileError(f"{directory}: gait directory does not exist")
            for path in sorted(directory.glob(f"*{SUFFIX}")):
                gait_file = load_library_file(path)
                self._files.setdefault(gait_file.name, gait_file)

    @classmethod
    def default(cls, gait_path: str = "") -> GaitLibrary:
        """The user's directories (``gait_path``, RRROBOT_GAIT_PATH), then the installed one."""
        installed = installed_directory()
        return cls([*user_directories(gait_path), *([installed] if installed else [])])

    def names(self) -> tuple[str, ...]:
        return tuple(sorted(self._files))

    def __contains__(self, name: object) -> bool:
        return name in self._files

    def get(self, name: str) -> GaitFile:
        """The gait file called ``name``; GaitError listing every valid name otherwise."""
        try:
            return self._files[name]
        except KeyError:
            raise GaitError(f"unknown gait {name!r}; valid gaits: "
                            f"{', '.join((*GAIT_NAMES, *self.names()))}") from None

    def files(self) -> tuple[GaitFile, ...]:
        return tuple(self._files[n] for n in self.names())

    def with_performance(self) -> tuple[GaitFile, ...]:
        """The gait files that carry measured performance (what a steering layer chooses from)."""
        return tuple(f for f in self.files() if f.performance is not None)


def make_named_gait(name: str, *, cycles: int = 0, gait3: Gait3Settings | None = None,
                    pose: tuple[float, float] = (0.0, 0.0),
                    library: GaitLibrary | None = None) -> Gait:
    """A built-in gait (:func:`rrrobot_gaits.gaits.make_gait`) or, for any other name, the
    library's gait of that name; GaitError listing every valid name for an unknown one."""
    if library is None or name in GAIT_NAMES:
        return make_gait(name, cycles=cycles, gait3=gait3, pose=pose)
    return library.get(name).make(cycles)
