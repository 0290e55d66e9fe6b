"""From resolved parameters (rrrobot_msgs_py.parameters) to the core objects of one run.

The offline runner and the ROS nodes build their cores here, so the same parameters give the
same simulation whichever way it runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rrrobot_estimator.unicycle import UnicycleOdometry
from rrrobot_gaits import configure as gait_configure
from rrrobot_gaits.controller import GaitController
from rrrobot_gaits.gaits import make_gait
from rrrobot_msgs_py import parameters
from rrrobot_sim import configure as sim_configure
from rrrobot_sim.simulation import NANOSECONDS, Simulation


def make_simulation(sim: dict[str, Any], initial_legs: tuple[float, float]) -> Simulation:
    return sim_configure.simulation(sim, initial_legs)


def make_controller(gait: dict[str, Any]) -> GaitController:
    return gait_configure.controller(gait)


def start_pose(gait: dict[str, Any]) -> tuple[float, float]:
    """Where the selected gait starts (the legs' initial pose unless set explicitly)."""
    g = make_gait(gait["gait"], cycles=gait["cycles"], gait3=gait_configure.gait3_settings(gait))
    return g.start_pose


@dataclass(frozen=True)
class RunConfig:
    """All parameters of one run, per node, plus what the command line added."""

    values: dict[str, dict[str, Any]]

    @classmethod
    def from_cli(cls, assignments: list[str], params_files: list[str],
                 overrides: dict[str, Any] | None = None, *,
                 base: dict[str, Any] | None = None) -> RunConfig:
        """Defaults, then ``base`` (``node.name`` values), params files, ``-p``, ``overrides``."""
        pairs = list((base or {}).items())
        pairs += [parameters.parse_assignment(a) for a in assignments]
        pairs += [(name, value) for name, value in (overrides or {}).items() if value is not None]
        return cls(parameters.resolve(pairs, params_files))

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

    def initial_legs(self) -> tuple[float, float]:
        explicit = self.simulator["initial_leg_angles"]
        if explicit:
            return (explicit[0], explicit[1])
        return start_pose(self.gait)

    def make_odometry(self) -> UnicycleOdometry:
        return UnicycleOdometry(radius=self.odometry["radius"])

    def flat(self) -> dict[str, str]:
        """``node.name`` -> value, the ``rrrobot`` bag metadata (re-simulation needs only this)."""
        return {f"{node}.{name}": _yaml_scalar(value)
                for node, table in self.values.items() for name, value in table.items()}


def _yaml_scalar(value: Any) -> str:
    import yaml

    return str(yaml.safe_dump(value, default_flow_style=True)).strip().removesuffix("...").strip()
