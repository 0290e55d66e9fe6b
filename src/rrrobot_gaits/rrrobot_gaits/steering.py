"""Steering: a velocity command or a goal on the floor turned into the gait that runs (ROS-free).

The robot cannot translate and turn at will: each cyclic gait of the library moves it a fixed
way per cycle (:class:`GaitMotion`: a velocity in ``base_link`` and a yaw rate, measured at
steady state). Steering chooses among them and decides, once a cycle, whether the running gait
goes on for another cycle or winds down at the end of this one — the moment where a gait is
back at its start pose, so that a switch to another gait is the controller's smooth hand-over
from rest.

- Velocity mode (``cmd_vel``: linear x, y and angular z in ``base_link``): a command that
  mostly turns (relative to the library's fastest turn) runs the turning gait of its sign; one
  that mostly translates runs the translating gait whose direction is closest to it, kept while
  within ``heading_hysteresis`` of the best. When even the closest gait is more than
  ``turn_threshold`` off, the robot first turns until one points the commanded way; that way is
  fixed in ``odom`` when the command arrives, so the turn ends. A zero or stale command
  (older than ``cmd_vel_timeout``) lets the gait wind down and hold.
- Goal mode (a point in ``odom``): from the odometry's estimate, the gait (and its number of
  cycles) that brings the rest-equivalent position — where the robot comes to rest once its
  rocking dies out — closest to the goal, one gait at a time, so the final approach is never
  more than half a cycle's step off along the gait's direction. Within ``goal_tolerance`` it
  moves the legs back to the pose they started in and waits until the body has settled (its
  rocking moves B slower than ``settle_tolerance`` for ``SETTLE_WINDOW``); the settled
  estimate then decides: reached, or on again from there. No gait getting closer ends it too,
  not reached.

The rest-equivalent position strips the reversible rocking from the estimate (roll back to the
reference attitude); its reference pitch is the estimate's at the first update, with the legs
in the pose a goal ends in, since a run starts at rest (docs/interface.md), and again each time
the body has settled there (the legs sag a little under gravity with the PD, so the first
instant is not quite the rest). Where B comes to rest depends much on the legs' pose (legs at
(0, 0) and at (pi/2, pi/2) rest 0.87 rad of pitch apart: R·Δpitch = 17 cm), so a goal is a
position of B with the legs home.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from rrrobot_gaits.controller import POSE_TOLERANCE, GaitController
from rrrobot_gaits.gaits import GaitError
from rrrobot_msgs_py.conversions import rest_equivalent_xy
from rrrobot_msgs_py.parameters import GAIT_CONTROLLER

ZERO_COMMAND = 1e-12
"""A command component at or below this (m/s, rad/s) is zero: the robot holds."""
DECISION_LEAD = 0.5
"""Fraction of a cycle before its end at which steering decides whether the gait goes on."""
STALE_ESTIMATE = 1.0
"""Seconds after which an estimate is too old to drive on: a gait running towards a goal then
winds down instead of going on (the odometry has stopped)."""
SETTLE_WINDOW = 2.0
"""Seconds the body must stay slow (``settle_tolerance``) to count as at rest: longer than the
instants of a rocking swing's turning points, when it is slow but not at rest."""


@dataclass(frozen=True)
class GaitMotion:
    """What one cyclic gait does to the robot, per second at steady state.

    Attributes
    ----------
    name:
        The gait's name (selected by it).
    period:
        One cycle, s.
    velocity:
        Rest-equivalent velocity of B in ``base_link`` (x, y), m/s.
    yaw_rate:
        Net yaw rate, rad/s (counter-clockwise positive).
    turning:
        Whether the gait is for turning (its yaw is what it is for); None: decided by
        :meth:`turns`' rule of thumb.
    """

    name: str
    period: float
    velocity: tuple[float, float]
    yaw_rate: float = 0.0
    turning: bool | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period) and self.period > 0.0):
            raise GaitError(f"{self.name}: period must be > 0 s, got {self.period}")
        if not all(math.isfinite(v) for v in (*self.velocity, self.yaw_rate)):
            raise GaitError(f"{self.name}: velocity and yaw rate must be finite")

    @property
    def speed(self) -> float:
        return math.hypot(*self.velocity)

    @property
    def bearing(self) -> float:
        """Direction of travel in ``base_link``, rad from x towards y."""
        return math.atan2(self.velocity[1], self.velocity[0])

    @property
    def step(self) -> float:
        """Distance moved per cycle, m."""
        return self.speed * self.period

    @property
    def turn_step(self) -> float:
        """Yaw per cycle, rad (signed)."""
        return self.yaw_rate * self.period

    def turns(self, radius: float) -> bool:
        """Whether this is a turning gait: as ``turning`` says, else if its yaw sweeps a longer
        arc at the hull radius than it translates."""
        if self.turning is not None:
            return self.turning and self.yaw_rate != 0.0
        return abs(self.yaw_rate) * radius > self.speed


@dataclass(frozen=True)
class BodyPose:
    """The odometry's estimate: B in ``odom`` (m) and R = Rz(yaw) Ry(pitch) Rx(roll) (rad)."""

    x: float
    y: float
    roll: float
    pitch: float
    yaw: float
    angular_speed: float = 0.0
    """|ω|, the body's angular speed, rad/s."""
    time: float | None = None
    """When the estimate holds, s (None: now)."""


_DEFAULTS: dict[str, float] = {
    name: GAIT_CONTROLLER[name].default
    for name in ("cmd_vel_timeout", "heading_hysteresis", "turn_threshold", "goal_tolerance",
                 "settle_tolerance", "radius")}
"""The steering's defaults, from the parameter table (their one home)."""


@dataclass(frozen=True, kw_only=True)
class SteeringSettings:
    """The steering parameters (the parameter table's names, units and defaults)."""

    cmd_vel_timeout: float = _DEFAULTS["cmd_vel_timeout"]
    heading_hysteresis: float = _DEFAULTS["heading_hysteresis"]
    turn_threshold: float = _DEFAULTS["turn_threshold"]
    goal_tolerance: float = _DEFAULTS["goal_tolerance"]
    settle_tolerance: float = _DEFAULTS["settle_tolerance"]
    radius: float = _DEFAULTS["radius"]

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0.0):
                raise GaitError(f"steering setting {name} must be finite and >= 0, got {value}")


@dataclass(frozen=True)
class _Velocity:
    linear: tuple[float, float]
    angular: float
    stamp: float
    heading: float | None
    """Direction of the linear command in ``odom`` when it arrived (None without odometry)."""


@dataclass(frozen=True)
class Decision:
    """What steering wants to run now: a gait (None: hold) and why."""

    motion: GaitMotion | None
    reason: str


class Steering:
    """Chooses the library gait the :class:`GaitController` runs; call :meth:`update` before
    every ``controller.command``. Times are seconds of (simulated) time.

    Parameters
    ----------
    motions:
        The library's cyclic gaits with what they do (at least one that moves).
    settings:
        Timeout, hysteresis, thresholds and tolerances.
    """

    def __init__(self, motions: Sequence[GaitMotion], settings: SteeringSettings | None = None) -> None:
        self.settings = settings or SteeringSettings()
        radius = self.settings.radius
        self.translators = tuple(m for m in motions if not m.turns(radius) and m.speed > 0.0)
        self.turners = tuple(m for m in motions if m.turns(radius))
        if not self.translators and not self.turners:
            raise GaitError("steering needs at least one gait that moves the robot")
        self._velocity: _Velocity | None = None
        self._goal: tuple[float, float] | None = None
        self.goal_done = False
        """The goal run is over: reached, or no gait gets closer (then ``goal_reached`` False)."""
        self.goal_reached = False
        self.goal_unreachable = False
        """At rest, no gait gets closer: the goal ends once the body has settled."""
        self._running: GaitMotion | None = None
        self._decided_cycles = 0
        self._reference: tuple[float, tuple[float, float]] | None = None
        self._still_since: float | None = None
        self._rest_since: float | None = None
        self.reason = "idle"
        """What the last decision was and why, for logs and diagnostics."""

    # -- inputs -------------------------------------------------------------------------------

    def command_velocity(self, t: float, linear: tuple[float, float], angular: float,
                         pose: BodyPose | None = None) -> None:
        """A ``cmd_vel`` sample (m/s, rad/s in ``base_link``) stamped ``t``; it cancels a goal.

        Raises GaitError for a non-finite command (the one before it stays in force).
        """
        if not all(math.isfinite(v) for v in (*linear, angular, t)):
            raise GaitError(f"cmd_vel must be finite, got linear {linear}, angular {angular}")
        previous = self._velocity
        if previous is not None and previous.linear == linear and previous.angular == angular:
            heading = previous.heading  # the same command again: the same way in odom
        else:
            heading = None if pose is None else pose.yaw + math.atan2(linear[1], linear[0])
        self._velocity = _Velocity((float(linear[0]), float(linear[1])), float(angular), t, heading)
        self._goal = None

    def set_goal(self, x: float, y: float) -> None:
        """Drive to (x, y) in ``odom``, m; it cancels a velocity command.

        Raises GaitError for a non-finite goal (the one before it stays in force).
        """
        if not (math.isfinite(x) and math.isfinite(y)):
            raise GaitError(f"goal must be finite, got ({x}, {y})")
        self._goal = (float(x), float(y))
        self._velocity = None
        self.goal_done = self.goal_reached = self.goal_unreachable = False
        self._still_since = None

    def cancel(self) -> None:
        """Follow nothing: the running gait winds down at the end of its cycle and holds."""
        self._goal = None
        self._velocity = None

    @property
    def goal(self) -> tuple[float, float] | None:
        return self._goal

    @property
    def active(self) -> bool:
        """Whether a command or a goal is being followed."""
        return self._velocity is not None or (self._goal is not None and not self.goal_done)

    # -- the estimate -------------------------------------------------------------------------

    def rest_position(self, pose: BodyPose) -> tuple[float, float]:
        """Where the estimate says B comes to rest with the legs in their starting pose, m."""
        if self._reference is None:
            return pose.x, pose.y
        return rest_equivalent_xy(pose.x, pose.y, pose.roll, pose.pitch, pose.yaw,
                                  self.settings.radius, self._reference[0])

    def goal_error(self, pose: BodyPose) -> float | None:
        """Distance from the rest-equivalent estimate to the goal, m (None without a goal)."""
        if self._goal is None:
            return None
        x, y = self.rest_position(pose)
        return math.hypot(self._goal[0] - x, self._goal[1] - y)

    # -- the decision -------------------------------------------------------------------------

    def update(self, t: float, controller: GaitController, legs: tuple[float, float],
               pose: BodyPose | None) -> str | None:
        """Act at ``t`` with the legs at ``legs`` and the latest estimate ``pose`` (None before
        the odometry's first): extend the running gait by a cycle, let it wind down, or start
        another. Returns the name of a gait it started (for the caller to log), else None."""
        if self._reference is None and pose is not None:
            self._reference = (pose.pitch, (float(legs[0]), float(legs[1])))
        if not self.active:
            return None
        gait = controller.gait
        running = self._running
        if running is not None and gait is not None and gait.name == running.name \
                and not controller.finished(t):
            cycles = gait.cycles
            if cycles > self._decided_cycles and \
                    controller.gait_time(t) >= (cycles - DECISION_LEAD) * running.period:
                self._decided_cycles = cycles
                # The odometry runs beside the controller, not in step: its estimate lags by
                # `lag`, during which the gait went on moving, as much more to count as done.
                lag = 0.0 if pose is None or pose.time is None else max(0.0, t - pose.time)
                if self._goal is not None and lag > STALE_ESTIMATE:
                    self.reason = f"odometry {lag:.1f} s old: {running.name} winds down"
                    return None
                decision = self.decide(t, pose, DECISION_LEAD + lag / running.period)
                self.reason = decision.reason
                if decision.motion is running:
                    controller.extend(cycles + 1, t)
            return None
        if gait is not None and controller.gait_time(t) < 0.0:
            self._rest_since = None
            return None  # the legs are still on their way to a pose
        if self._rest_since is None:
            self._rest_since = t
        if self._goal is not None and pose is not None and pose.time is not None \
                and pose.time < self._rest_since:
            return None  # an estimate from before the legs came to rest (the odometry lags)
        decision = self.decide(t, pose, 0.0)
        self.reason = decision.reason
        if decision.motion is None:
            self._running = None
            if self._goal is not None and pose is not None:
                self._end_goal(t, controller, legs, pose)
            return None
        controller.select(decision.motion.name, t, legs, cycles=1)
        self._rest_since = None
        self._running = decision.motion
        self._decided_cycles = 0
        return decision.motion.name

    def _end_goal(self, t: float, controller: GaitController, legs: tuple[float, float],
                  pose: BodyPose) -> None:
        """Within tolerance, or no gait gets closer: legs back to their starting pose, then wait
        until the body has come to rest there and check again."""
        assert self._reference is not None
        home = self._reference[1]
        target = controller.reference(t).position if controller.gait is not None else legs
        # Whole turns apart is the same pose (a winding gait leaves the legs turns away).
        if max(abs(_wrap(a - b)) for a, b in zip(target, home, strict=True)) > POSE_TOLERANCE:
            controller.hold_at(home, t, legs)
            return
        if pose.angular_speed * self.settings.radius > self.settings.settle_tolerance:
            self._still_since = None
            return
        if self._still_since is None:
            self._still_since = t
        if t - self._still_since < SETTLE_WINDOW:
            return
        # At rest: the pitch now is the reference of this pose (the legs sag under gravity
        # with the PD, so the first instant of the run was not quite its rest), and the
        # estimate is where B is. Out of tolerance, the next run starts from here.
        self._reference = (pose.pitch, home)
        self._still_since = None
        error = self.goal_error(pose)
        assert error is not None
        if error <= self.settings.goal_tolerance or self.goal_unreachable:
            self.goal_reached = error <= self.settings.goal_tolerance
            self.goal_done = True
            self.reason = (f"goal reached: {error:.2e} m off by the odometry" if self.goal_reached
                           else f"no gait gets closer than {error:.2e} m to the goal")

    def decide(self, t: float, pose: BodyPose | None, lead: float) -> Decision:
        """The gait wanted with ``lead`` cycles of the running one still to go (0 at rest)."""
        if self._goal is not None:
            return self._decide_goal(pose, lead)
        return self._decide_velocity(t, pose, lead)

    def _decide_velocity(self, t: float, pose: BodyPose | None, lead: float) -> Decision:
        command = self._velocity
        if command is None:
            return Decision(None, "no command")
        if t - command.stamp > self.settings.cmd_vel_timeout:
            self._velocity = None
            return Decision(None, f"cmd_vel stale (older than {self.settings.cmd_vel_timeout:g} s): hold")
        speed = math.hypot(*command.linear)
        if speed <= ZERO_COMMAND and abs(command.angular) <= ZERO_COMMAND:
            return Decision(None, "cmd_vel zero: hold")
        fastest = max((m.speed for m in self.translators), default=0.0)
        quickest = max((abs(m.yaw_rate) for m in self.turners), default=0.0)
        linear_share = min(1.0, speed / fastest) if fastest > 0.0 else 0.0
        angular_share = min(1.0, abs(command.angular) / quickest) if quickest > 0.0 else 0.0
        if self._running in self.turners:
            angular_share *= 1.0 + self.settings.heading_hysteresis  # a tie keeps it turning
        if angular_share > linear_share:
            return self._turn(math.copysign(1.0, command.angular), "cmd_vel turns")
        if linear_share == 0.0:
            return Decision(None, "no gait does what cmd_vel asks: hold")
        bearing = math.atan2(command.linear[1], command.linear[0])
        if command.heading is not None and pose is not None:
            bearing = _wrap(command.heading - pose.yaw)
        return self._translate_towards(bearing, math.inf, lead, "for cmd_vel")

    def _decide_goal(self, pose: BodyPose | None, lead: float) -> Decision:
        assert self._goal is not None
        if pose is None:
            return Decision(None, "waiting for the odometry")
        x, y = self.rest_position(pose)
        dx, dy = self._goal[0] - x, self._goal[1] - y
        distance = math.hypot(dx, dy)
        if distance <= self.settings.goal_tolerance and lead == 0.0:
            # At rest; a run under way goes on while it gets closer (the final approach).
            return Decision(None, f"within {self.settings.goal_tolerance:g} m of the goal")
        decision = self._translate_towards(_wrap(math.atan2(dy, dx) - pose.yaw), distance, lead,
                                           "to the goal")
        if lead == 0.0:
            self.goal_unreachable = decision.motion is None
        return decision

    def _translate_towards(self, bearing: float, distance: float, lead: float, why: str) -> Decision:
        """The translating gait for ``distance`` m (inf: a velocity command) along ``bearing``
        (``base_link``), with ``lead`` cycles of the running gait still to go; a turn first when
        none points within ``turn_threshold`` of it."""
        s = self.settings
        to_goal = math.isfinite(distance)

        def off(motion: GaitMotion) -> float:
            return abs(_wrap(bearing - motion.bearing))

        def along(motion: GaitMotion) -> float:
            """Distance still to go along the gait's direction once this cycle is done, m."""
            return distance * math.cos(off(motion)) - lead * motion.step

        def miss(motion: GaitMotion) -> float:
            """How far from the goal a whole number of cycles of the gait ends, m."""
            rest = along(motion)
            short = rest - motion.step * round(rest / motion.step)
            return math.hypot(distance * math.sin(off(motion)), short)

        current = self._running if self._running in self.translators else None
        # Towards a goal a gait is worth another cycle while it is more than half a step short.
        candidates = [m for m in self.translators if not to_goal or along(m) > 0.5 * m.step]
        best: GaitMotion | None = None
        if to_goal and current in candidates:
            best = current  # committed while it gets closer: one switch per leg of the way
        elif candidates:
            best = min(candidates, key=miss if to_goal else off)
            if not to_goal and current is not None and off(current) <= off(best) + s.heading_hysteresis:
                best = current
        reference = best or min(self.translators, key=off, default=None)
        if self.turners and reference is not None:
            turn_off = _wrap(bearing - reference.bearing)
            turning = self._running in self.turners
            turn = self._turn(math.copysign(1.0, turn_off),
                              f"turning {math.degrees(turn_off):+.0f} deg {why}")
            if turn.motion is not None:
                step = abs(turn.motion.turn_step)
                still = abs(turn_off) - lead * step
                if turning:  # once turning, turn until the gait points within half a turn's step
                    wanted = still > 0.5 * step
                elif to_goal:  # not away from a gait still getting closer, only for a new choice
                    wanted = best is None or (best is not current and abs(turn_off) > s.turn_threshold)
                else:
                    wanted = abs(turn_off) > s.turn_threshold
                if wanted:
                    return turn
        if best is None:
            return Decision(None, f"no gait gets closer {why}")
        return Decision(best, f"{best.name} {why}")

    def _turn(self, sign: float, why: str) -> Decision:
        candidates = [m for m in self.turners if m.yaw_rate * sign > 0.0]
        if not candidates:
            return Decision(None, f"no gait turns {'left' if sign > 0 else 'right'}")
        return Decision(max(candidates, key=lambda m: abs(m.yaw_rate)), why)


def _wrap(angle: float) -> float:
    """``angle`` in (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))
