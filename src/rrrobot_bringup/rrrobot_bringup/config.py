"""From resolved parameters (rrrobot_msgs_py.parameters) to the core objects of one run.

The offline runner and the ROS nodes build their cores here, so the same parameters give the
same simulation whichever way it runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rrrobot_estimator import configure as estimator_configure
from rrrobot_estimator.odometry import Odometry
from rrrobot_gaits import configure as gait_configure
from rrrobot_gaits.library import GaitLibrary
from rrrobot_msgs_py import parameters
from rrrobot_sim.simulation import NANOSECONDS


def start_pose(gait: dict[str, Any], gait_library: GaitLibrary | None = None) -> tuple[float, float]:
    """Where the selected gait starts (the legs' initial pose unless set explicitly)."""
    return gait_configure.gait(gait, gait_library).start_pose


def read_params_file(path: str | Path, namespace: str = "") -> list[parameters.FileParameters]:
    """What a ROS params file sets for each of the stack's nodes in ``namespace``, read the way
    rcl reads it: every top-level key is a node name pattern (``/robot2/simulator``, ``/**``,
    ``/robot2/**``, ``/**/odometry``; ``*`` is one name, ``**`` any number; a key without the
    leading ``/`` is the same key with it, so ``simulator`` is the root namespace's), with the
    node's values under ``ros__parameters``; a key that matches no node of the stack is ignored,
    as a node ignores other nodes' sections. Values come through rclpy's own parser.

    Raises
    ------
    ParameterValueError
        For a file that cannot be read or is not a ROS params file; the message says why.
    """
    import yaml
    from rclpy.parameter import parameter_dict_from_yaml_file, parameter_value_to_python

    try:
        content = parameters.load_yaml(Path(path).read_text())
    except OSError as exc:
        raise parameters.ParameterValueError(f"cannot read params file {path}: {exc.strerror}") from exc
    except (yaml.YAMLError, ValueError) as exc:  # ValueError: an integer of over 4300 digits
        raise parameters.ParameterValueError(f"params file {path} is not valid YAML: "
                                             f"{parameters.yaml_reason(exc)}") from exc
    except RecursionError as exc:
        raise parameters.ParameterValueError(f"params file {path} is nested too deeply") from exc
    if not isinstance(content, dict):
        raise parameters.ParameterValueError(f"params file {path} must map node names to ros__parameters")
    keys = list(content)
    for key in keys:
        body = content[key]
        if not isinstance(body, dict) or not isinstance(body.get("ros__parameters"), dict):
            raise parameters.ParameterValueError(
                f"params file {path}: {key!r} has no ros__parameters mapping")
    # Wildcard sections first, so a node's own section overrides them (as rclpy orders them).
    keys.sort(key=lambda k: "*" not in str(k))
    prefix = f"/{namespace.strip('/')}" if namespace.strip("/") else ""
    entries: list[parameters.FileParameters] = []
    for key in keys:
        matched = [node for node in parameters.NODES
                   if _node_pattern_matches(str(key), f"{prefix}/{node}")]
        if not matched:
            continue
        try:
            messages = parameter_dict_from_yaml_file(str(path), target_nodes=[key])
        except (yaml.YAMLError, RuntimeError, TypeError, ValueError, OverflowError) as exc:
            raise parameters.ParameterValueError(
                f"params file {path} [{key}]: {parameters.yaml_reason(exc)}") from exc
        section = content[key]["ros__parameters"]
        values = {name: _as_rcl_reads(parameter_value_to_python(msg.value), section, name)
                  for name, msg in messages.items()}
        if str(key).rstrip("/").split("/")[-1] in ("*", "**"):
            # A section for any node: each value goes to the nodes that declare it.
            entries.append((f"{path} [{key}]", None, values))
        else:
            entries += [(f"{path} [{key}]", node, values) for node in matched]
    return entries


def _as_rcl_reads(value: Any, section: dict[str, Any], name: str) -> Any:
    """rclpy's parser reads YAML 1.1, where ``1e9`` is a string; rcl (which a node's
    --params-file goes through) reads it as a double: take the double."""
    if not isinstance(value, str):
        return value
    node: Any = section
    for part in name.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node if isinstance(node, float) else value


def _node_pattern_matches(pattern: str, qualified: str) -> bool:
    """rcl's node-name matching of a params-file key against ``/ns/.../node``."""
    wanted = [p for p in pattern.split("/") if p]  # relative keys are absolute (rcl adds the /)
    names = [p for p in qualified.split("/") if p]

    def match(w: list[str], n: list[str]) -> bool:
        if not w:
            return not n
        if w[0] == "**":
            return any(match(w[1:], n[k:]) for k in range(len(n) + 1))
        return bool(n) and w[0] in ("*", n[0]) and match(w[1:], n[1:])

    return match(wanted, names)


@dataclass(frozen=True)
class RunConfig:
    """All parameters of one run, per node, plus what the command line added."""

    values: dict[str, dict[str, Any]]

    @classmethod
    def from_cli(cls, assignments: list[str], params_files: list[str],
                 overrides: dict[str, Any] | None = None, *,
                 base: dict[str, Any] | None = None, namespace: str = "") -> RunConfig:
        """Defaults, then ``base`` (``node.name`` values), params files, ``-p``, ``overrides``."""
        pairs = list((base or {}).items())
        pairs += [parameters.parse_assignment(a) for a in assignments]
        pairs += [(name, value) for name, value in (overrides or {}).items() if value is not None]
        files = [entry for path in params_files for entry in read_params_file(path, namespace)]
        return cls(parameters.resolve(pairs, files))

    @staticmethod
    def metadata_parameters(metadata: dict[str, str]) -> dict[str, Any]:
        """The ``node.name`` parameters stored in a bag's ``rrrobot`` metadata record."""
        import yaml

        values = {}
        for key, text in metadata.items():
            node, _, name = key.partition(".")
            if node in parameters.NODES and name in parameters.NODES[node]:
                values[key] = yaml.safe_load(text)
        if not values:
            raise parameters.ParameterValueError("the bag holds no rrrobot run parameters")
        return values

    @property
    def simulator(self) -> dict[str, Any]:
        return self.values["simulator"]

    @property
    def gait(self) -> dict[str, Any]:
        return self.values["gait_controller"]

    @property
    def odometry(self) -> dict[str, Any]:
        return self.values["odometry"]

    @property
    def step_ns(self) -> int:
        """Lockstep period: one state published, one command answered, ns."""
        return round(NANOSECONDS / float(self.simulator["publish_rate"]))

    def initial_legs(self, gait_library: GaitLibrary | None = None) -> tuple[float, float]:
        """The legs' initial pose: ``initial_leg_angles``, else where the gait starts (a library
        gait from ``gait_library``, default the configured library)."""
        explicit = self.simulator["initial_leg_angles"]
        if explicit:
            return (explicit[0], explicit[1])
        return start_pose(self.gait, gait_library)

    def make_odometry(self) -> Odometry:
        return estimator_configure.odometry(self.odometry)

    def flat(self) -> dict[str, str]:
        """``node.name`` -> value, the ``rrrobot`` bag metadata (re-simulation needs only this)."""
        return {f"{node}.{name}": _yaml_scalar(value)
                for node, table in self.values.items() for name, value in table.items()}


def _yaml_scalar(value: Any) -> str:
    import yaml

    return str(yaml.safe_dump(value, default_flow_style=True)).strip().removesuffix("...").strip()
