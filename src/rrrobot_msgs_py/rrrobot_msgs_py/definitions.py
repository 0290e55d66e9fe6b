"""Complete message definitions (``ros2msg``) and type hashes for bag schemas.

:func:`full_definition` follows rosbag2's ``LocalMessageDefinitionSource``: the top-level
``.msg`` text, then each dependency once, depth first in sorted order, each after a line of
80 ``=`` and ``MSG: pkg/Type``. The texts of the stack's own types are embedded (generated
from the Jazzy wheels by ``tools/generate_definitions.py``, checked by the tests), so offline
runs write complete schemas without a ROS installation; other types are looked up in the
ament share directories.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable
from pathlib import Path

from rrrobot_msgs_py._embedded_definitions import DEFINITIONS, TYPE_HASHES

PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
DELIMITER = "=" * 80 + "\n"


class DefinitionNotFoundError(LookupError):
    """No .msg file for a type in any share directory."""


def share_directories() -> list[Path]:
    """``share/`` of every prefix in AMENT_PREFIX_PATH, then of the running Python's prefix."""
    import sys

    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return [Path(p) / "share" for p in prefixes]


def _split(type_name: str) -> tuple[str, str, str]:
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise DefinitionNotFoundError(f"not a message type name: {type_name!r}")


def _dependencies(text: str, package: str) -> set[str]:
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in PRIMITIVES:
            continue
        deps.add(name if "/" in name else f"{package}/{name}")
    return deps


def msg_file_text(type_name: str, shares: Iterable[Path] | None = None) -> str:
    package, kind, name = _split(type_name)
    for share in shares if shares is not None else share_directories():
        path = share / package / kind / f"{name}.msg"
        if path.is_file():
            return path.read_text()
    raise DefinitionNotFoundError(f"no {package}/{kind}/{name}.msg in any share directory")


def full_definition(type_name: str, shares: Iterable[Path] | None = None) -> str:
    """The complete ``ros2msg`` text of ``type_name`` (e.g. ``sensor_msgs/msg/Imu``)."""
    if shares is None and type_name in DEFINITIONS:
        return str(DEFINITIONS[type_name])
    share_list = list(shares) if shares is not None else share_directories()
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise DefinitionNotFoundError(f"dependency depth exceeded resolving {type_name}")
        text = msg_file_text(name, share_list)
        result = text
        for dep in sorted(_dependencies(text, _split(name)[0])):
            if dep not in seen:
                seen.add(dep)
                result += "\n" + DELIMITER + f"MSG: {dep}\n" + append(dep, depth - 1)
        return result

    return append(type_name, 50)


def type_hash(type_name: str, shares: Iterable[Path] | None = None) -> str:
    """The RIHS01 type description hash rosidl generated for ``type_name``, or ''."""
    if shares is None and type_name in TYPE_HASHES:
        return str(TYPE_HASHES[type_name])
    package, kind, name = _split(type_name)
    for share in shares if shares is not None else share_directories():
        path = share / package / kind / f"{name}.json"
        if path.is_file():
            for entry in json.loads(path.read_text())["type_hashes"]:
                if entry["type_name"] == f"{package}/{kind}/{name}":
                    return str(entry["hash_string"])
    return ""
