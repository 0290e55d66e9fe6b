"""Steering against a kinematic robot that does exactly what each gait's motion says.

The plant moves the rest-equivalent position by the gait's velocity (rotated by the yaw) while
a gait proper runs, and rocks the body after each run (a decaying pitch, with B displaced by
R·Δpitch as the rolling constraint says), so the estimate is only at its rest position once
the rocking has died out. The gaits' names are built-in gaits (their leg references drive the
controller); their motions are made up, so that the policy is tested, not the physics.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

from rrrobot_gaits import configure
from rrrobot_gaits.controller import GaitController
from rrrobot_gaits.gaits import GaitError
from rrrobot_gaits.library import GaitFile, GaitLibrary, Performance, dump_gait_file, export_gait_file
from rrrobot_gaits.steering import BodyPose, GaitMotion, Steering, SteeringSettings
from rrrobot_msgs_py.parameters import GAIT_CONTROLLER, defaults

STEP = 0.005
RADIUS = 0.2
PITCH0 = 0.3
FORWARD = GaitMotion("gait1", 4.0, (2e-4, 0.0))
BACKWARD = GaitMotion("gait1_prime", 4.0, (-2e-4, 0.0))
LEFT = GaitMotion("gait2", 4.0, (0.0, 2e-4))
RIGHT = GaitMotion("gait2_prime", 4.0, (0.0, -2e-4))
TURN_LEFT = GaitMotion("yaw_bracket", 4.0, (0.0, 0.0), 0.05)
FOUR_WAYS = (FORWARD, BACKWARD, LEFT, RIGHT)


class KinematicRobot:
    """Rest position and yaw move as the running gait's motion says; pitch rocks after a run."""

    def __init__(self, motions: tuple[GaitMotion, ...]) -> None:
        self.motions = {m.name: m for m in motions}
        self.x = self.y = self.yaw = 0.0
        self.rock = 0.0  # pitch amplitude of the rocking, rad
        self.rock_time = 0.0
        self.moving = False

    def advance(self, t: float, controller: GaitController) -> None:
        gait = controller.gait
        motion = self.motions.get(gait.name) if gait is not None else None
        duration = gait.duration if gait is not None else None
        running = motion is not None and controller.gait_time(t) >= 0.0 and (
            duration is None or controller.gait_time(t) < duration)
        if running and motion is not None:
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            vx, vy = motion.velocity
            self.x += (c * vx - s * vy) * STEP
            self.y += (s * vx + c * vy) * STEP
            self.yaw += motion.yaw_rate * STEP
        elif self.moving:
            self.rock, self.rock_time = 0.02, t  # a run just ended: the body rocks
        self.moving = running

    def pose(self, t: float) -> BodyPose:
        u = t - self.rock_time
        decay = self.rock * math.exp(-u / 3.0)
        dp = decay * math.cos(2.0 * u)
        rate = decay * (-2.0 * math.sin(2.0 * u) - math.cos(2.0 * u) / 3.0)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return BodyPose(self.x + RADIUS * dp * c, self.y + RADIUS * dp * s, 0.0, PITCH0 + dp, self.yaw,
                        abs(rate))


def drive(steering: Steering, robot: KinematicRobot, until: float, start: float = 0.0,
          command: tuple[float, float, float] | None = None) -> tuple[GaitController, list[str]]:
    controller = GaitController("hold")
    started: list[str] = []
    t = start
    legs = (0.0, 0.0)
    while t < until:
        if command is not None:
            steering.command_velocity(t, command[:2], command[2], robot.pose(t))
        name = steering.update(t, controller, legs, robot.pose(t))
        if name is not None:
            started.append(name)
        controller.command(t, legs, (0.0, 0.0))
        legs = controller.reference(t).position
        robot.advance(t, controller)
        if steering.goal is not None and steering.goal_done:
            break
        t += STEP
    return controller, started


def settings(**changes: float) -> SteeringSettings:
    return SteeringSettings(radius=RADIUS, **changes)


@pytest.mark.parametrize(("goal", "gait"), [((0.05, 0.0), "gait1"), ((-0.05, 0.0), "gait1_prime"),
                                             ((0.0, 0.05), "gait2"), ((0.0, -0.05), "gait2_prime")])
def test_goal_in_four_directions_one_gait_each(goal: tuple[float, float], gait: str) -> None:
    """5 cm straight ahead, behind, left, right: the one gait that goes there, run as one
    extended run, stopping within half a step; done only once the rocking has died out."""
    steering = Steering(FOUR_WAYS, settings())
    robot = KinematicRobot(FOUR_WAYS)
    steering.set_goal(*goal)
    drive(steering, robot, 3000.0)
    assert steering.goal_reached, steering.reason
    error = math.hypot(robot.x - goal[0], robot.y - goal[1])
    assert error <= 0.5 * FORWARD.step + 1e-12
    assert robot.rock_time > 0.0  # it did rock, and was waited for


def test_oblique_goal_takes_two_legs() -> None:
    """A goal at 30 deg: one leg along the better-aligned gait, one across, not a zig-zag."""
    steering = Steering(FOUR_WAYS, settings())
    robot = KinematicRobot(FOUR_WAYS)
    goal = (0.05 * math.cos(math.radians(30)), 0.05 * math.sin(math.radians(30)))
    steering.set_goal(*goal)
    _, started = drive(steering, robot, 5000.0)
    assert steering.goal_reached
    assert started == ["gait1", "gait2"]
    assert math.hypot(robot.x - goal[0], robot.y - goal[1]) <= steering.settings.goal_tolerance


def test_a_run_still_getting_closer_is_not_turned_away_from() -> None:
    """Near the end of a forward leg the goal is more than turn_threshold off (1.5 mm aside,
    1 mm ahead) but forward still gets closer: no turn, forward to within half a step, then
    within tolerance (a regression: the turn used to cut the run short)."""
    motions = (FORWARD, LEFT, RIGHT, TURN_LEFT)
    steering = Steering(motions, settings())
    robot = KinematicRobot(motions)
    steering.set_goal(0.0502, 0.0015)  # a decision falls 1.0 mm short: 56 deg off
    _, started = drive(steering, robot, 3000.0)
    assert steering.goal_reached and started == ["gait1"]
    assert abs(robot.x - 0.0502) <= 0.5 * FORWARD.step + 1e-12


def test_a_stale_estimate_winds_the_gait_down_and_waits() -> None:
    """The odometry stops at t = 0: the run started on it ends after its cycle, and nothing
    starts again until a newer estimate comes."""
    steering = Steering(FOUR_WAYS, settings())
    steering.set_goal(0.05, 0.0)
    controller = GaitController("hold")
    frozen = BodyPose(0.0, 0.0, 0.0, PITCH0, 0.0, 0.0, time=0.0)
    started = []
    for k in range(int(20.0 / STEP)):
        t = k * STEP
        name = steering.update(t, controller, (0.0, 0.0), frozen)
        if name:
            started.append(name)
        controller.command(t, (0.0, 0.0), (0.0, 0.0))
    gait = controller.gait
    assert started == ["gait1"] and gait is not None and gait.cycles == 1
    assert controller.finished(20.0) and steering.active and "old" in steering.reason


def test_goal_behind_a_one_way_robot_turns_first() -> None:
    """Only forward and a left turn: a goal behind is reached by turning about 180 deg, then
    going forward."""
    motions = (FORWARD, TURN_LEFT, GaitMotion("gait1_prime", 4.0, (0.0, 0.0), -0.05))
    steering = Steering(motions, settings())
    robot = KinematicRobot(motions)
    steering.set_goal(-0.02, 0.0)
    _, started = drive(steering, robot, 5000.0)
    assert steering.goal_reached, steering.reason
    assert started[-1] == "gait1" and started[0] in ("yaw_bracket", "gait1_prime")
    assert abs(abs(robot.yaw) - math.pi) < 2 * abs(TURN_LEFT.turn_step)


def test_goal_finer_than_a_step_is_given_up_not_chased() -> None:
    """A tolerance below half a step cannot be met: the goal ends, not reached, at the
    closest whole number of cycles, instead of running back and forth."""
    steering = Steering(FOUR_WAYS, settings(goal_tolerance=1e-5))
    robot = KinematicRobot(FOUR_WAYS)
    steering.set_goal(0.0101, 0.0)  # 12.6 steps of 0.8 mm
    _, started = drive(steering, robot, 3000.0)
    assert steering.goal_done and not steering.goal_reached
    assert started == ["gait1"]
    assert abs(robot.x - 13 * FORWARD.step) < 1e-9


def test_velocity_picks_the_closest_gait_with_hysteresis() -> None:
    """cmd_vel at 50 deg keeps the forward gait already running (within 10 deg of left's 40);
    from rest the same command starts the left gait."""
    slanted = (math.cos(math.radians(50)), math.sin(math.radians(50)))
    steering = Steering(FOUR_WAYS, settings())
    steering.command_velocity(0.0, slanted, 0.0)
    assert steering.decide(0.0, None, 0.0).motion is LEFT
    steering = Steering(FOUR_WAYS, settings())
    robot = KinematicRobot(FOUR_WAYS)
    _, started = drive(steering, robot, 10.0, command=(1.0, 0.0, 0.0))
    assert started == ["gait1"]
    steering.command_velocity(10.0, slanted, 0.0)
    assert steering.decide(10.0, None, 0.5).motion is FORWARD
    steering.command_velocity(10.0, (math.cos(math.radians(65)), math.sin(math.radians(65))), 0.0)
    assert steering.decide(10.0, None, 0.5).motion is LEFT


def test_velocity_runs_extend_while_commanded_and_stop_when_stale() -> None:
    """A command refreshed for 20 s runs the gait as one run for as many cycles; once it stops
    coming the gait winds down at the end of a cycle within the timeout plus a cycle."""
    steering = Steering(FOUR_WAYS, settings(cmd_vel_timeout=0.5))
    robot = KinematicRobot(FOUR_WAYS)
    controller, started = drive(steering, robot, 20.0, command=(0.1, 0.0, 0.0))
    assert started == ["gait1"]
    gait = controller.gait
    assert gait is not None and gait.cycles == 6  # decided at 2, 6, ..., 18 s: 5 cycles + the one running
    t = 20.0
    while not controller.finished(t):
        steering.update(t, controller, (0.0, 0.0), robot.pose(t))
        t += STEP
    assert t <= 20.0 + 0.5 + FORWARD.period + STEP
    assert not steering.active and "stale" in steering.reason


def test_cancel_ends_a_goal_and_a_command() -> None:
    steering = Steering(FOUR_WAYS, settings())
    steering.set_goal(0.1, 0.0)
    assert steering.active
    steering.cancel()
    assert not steering.active and steering.goal is None
    steering.command_velocity(0.0, (0.1, 0.0), 0.0)
    steering.cancel()
    assert not steering.active


def test_turn_command_and_zero_command() -> None:
    """Mostly angular (relative to the fastest gaits: 0.2 mm/s, 0.05 rad/s): the turning gait
    of that sign; both saturated: translation wins the tie; none turns right: hold, and say
    so; zero: hold."""
    steering = Steering((*FOUR_WAYS, TURN_LEFT), settings())
    steering.command_velocity(0.0, (1e-4, 0.0), 0.04)
    assert steering.decide(0.0, None, 0.0).motion is TURN_LEFT
    steering.command_velocity(0.0, (0.5, 0.0), 1.0)
    assert steering.decide(0.0, None, 0.0).motion is FORWARD
    steering.command_velocity(0.0, (0.0, 0.0), -1.0)
    decision = steering.decide(0.0, None, 0.0)
    assert decision.motion is None and "right" in decision.reason
    steering.command_velocity(0.0, (0.0, 0.0), 0.0)
    assert steering.decide(0.1, None, 0.0).motion is None


def test_a_sideways_command_turns_once_then_translates() -> None:
    """A forward-only robot told to go left turns +90 deg (the direction is fixed in odom when
    the command arrives), then goes forward: it does not keep turning."""
    motions = (FORWARD, TURN_LEFT)
    steering = Steering(motions, settings())
    robot = KinematicRobot(motions)
    _, started = drive(steering, robot, 200.0, command=(0.0, 1.0, 0.0))
    assert started == ["yaw_bracket", "gait1"]
    assert abs(robot.yaw - math.pi / 2) <= 0.5 * TURN_LEFT.turn_step + 1e-9


def test_bad_input_is_refused() -> None:
    steering = Steering(FOUR_WAYS)
    with pytest.raises(GaitError, match="finite"):
        steering.set_goal(math.nan, 0.0)
    with pytest.raises(GaitError, match="finite"):
        steering.command_velocity(0.0, (math.inf, 0.0), 0.0)
    with pytest.raises(GaitError, match="moves"):
        Steering((GaitMotion("gait1", 4.0, (0.0, 0.0)),))


def test_steering_comes_from_the_library_s_measured_gaits(tmp_path: Path) -> None:
    """Only gaits with performance metadata steer; none: no steering (the node refuses cmd_vel
    and goals, saying why); a turning objective makes a turning gait whatever its drift."""
    values = {**defaults(GAIT_CONTROLLER), "goal": [0.1, 0.0]}
    assert configure.steering(values, GaitLibrary([tmp_path])) is None
    gait = export_gait_file("gait1").gait
    for name, velocity, objective in (("walk", (1e-4, 0.0), "translate 1 0"),
                                      ("spin", (1e-3, 0.0), "turn 1"), ("plain", None, "")):
        performance = None if velocity is None else Performance(velocity, 0.01, objective=objective)
        (tmp_path / f"{name}.yaml").write_text(dump_gait_file(GaitFile(name, replace(gait, name=name), "",
                                                                       performance)))
    steering = configure.steering(values, GaitLibrary([tmp_path]))
    assert steering is not None and steering.goal == (0.1, 0.0)
    assert [m.name for m in steering.translators] == ["walk"]
    assert [m.name for m in steering.turners] == ["spin"]


def test_extension_leaves_the_reference_unchanged() -> None:
    """Extending a running gait before it winds down changes nothing up to the old end; after
    it has begun to wind down, extending is refused."""
    for name in ("gait3", "gait1"):
        plain, extended = GaitController(name, cycles=2), GaitController(name, cycles=2)
        for c in (plain, extended):
            c.command(0.0, (0.0, 0.0), (0.0, 0.0))
        gait = extended.gait
        assert gait is not None and gait.period is not None
        begin = -extended.gait_time(0.0)  # after the joining move from (0, 0)
        assert extended.extend(5, begin + 1.5 * gait.period)
        for t in [k * 0.01 for k in range(int(100 * (begin + 2.0 * gait.period)))]:
            assert plain.reference(t) == extended.reference(t)
        assert plain.reference(begin + 2.5 * gait.period) != extended.reference(begin + 2.5 * gait.period)
        assert not extended.extend(9, begin + 5.0 * gait.period + 1e-6)
