"""The simulator node's policies without ROS: lockstep, watchdog, loop statistics, commands."""

from __future__ import annotations

import numpy as np
import pytest

from rrrobot_sim.simulation import CommandError
from rrrobot_sim.stepping import (
    HISTOGRAM_BIN,
    CommandWatchdog,
    Lockstep,
    LoopStatistics,
    command_torques,
)

LEGS = ("leg1_joint", "leg2_joint")


def test_command_torques_by_name_and_every_refusal() -> None:
    assert command_torques(("leg2_joint", "leg1_joint"), (0.2, -0.1)) == (-0.1, 0.2)
    for joints, efforts, reason in (
        (LEGS, (0.1,), "2 joint names but 1 efforts"),
        (("leg1_joint", "arm"), (0.1, 0.2), "unknown joints"),
        (("leg1_joint",), (0.1,), "must set both"),
        (LEGS, (float("nan"), 0.0), "non-finite"),
    ):
        with pytest.raises(CommandError, match=reason):
            command_torques(joints, efforts)


def test_lockstep_steps_only_on_the_awaited_answer() -> None:
    lock = Lockstep()
    lock.published(0, wall=10.0)
    assert not lock.steps_on(5)  # a stray or stale stamp
    assert lock.steps_on(0)
    assert not lock.steps_on(0)  # a duplicate answer steps once only
    lock.published(5, wall=10.01)
    assert lock.steps_on(5)


def test_lockstep_resends_fast_before_the_first_answer_then_slowly() -> None:
    lock = Lockstep(resend_after=0.5, first_resend_after=0.05)
    lock.published(0, wall=0.0)
    assert not lock.resend_due(0.04) and lock.resend_due(0.06)
    lock.published(0, wall=0.06)  # resent
    assert lock.steps_on(0)
    lock.published(5, wall=1.0)
    assert not lock.resend_due(1.3) and lock.resend_due(1.5)


def test_a_missing_answer_is_a_stall_within_seconds_and_a_pause_is_not() -> None:
    lock = Lockstep(stall_after=2.0)
    lock.published(0, wall=0.0)
    lock.published(0, wall=1.0)  # resends keep counting from the first publication
    assert lock.stalled_for(1.9) is None
    assert lock.stalled_for(2.5) == pytest.approx(2.5)
    lock.pause()
    assert lock.stalled_for(100.0) is None and not lock.resend_due(100.0)


def test_watchdog_trips_once_per_stale_spell_and_not_before_the_first_command() -> None:
    dog = CommandWatchdog(timeout=0.1)
    assert dog.expired(5.0) == (True, False)  # nothing to hold yet: zero torque, no trip
    dog.received(5.0)
    assert dog.expired(5.05) == (False, False)
    assert dog.expired(5.2) == (True, True)
    assert dog.expired(5.3) == (True, False)
    dog.received(5.35)
    assert dog.expired(5.4) == (False, False)
    assert dog.expired(5.6) == (True, True)
    assert dog.trips == 2
    dog.rearm(9.0)
    assert dog.expired(9.05) == (False, False)


def test_loop_statistics_quantiles_in_constant_memory() -> None:
    stats = LoopStatistics()
    rng = np.random.default_rng(3)
    jitter = np.abs(rng.normal(0.0, 2e-4, 100_000))
    wall = 0.0
    stats.tick(wall, 0.005, 0)
    for k, j in enumerate(jitter):
        wall += 0.005 + j
        stats.tick(wall, 0.005, k)
    assert stats.ticks == 100_001
    assert stats.jitter_quantile(0.99) == pytest.approx(np.quantile(jitter, 0.99), abs=2 * HISTOGRAM_BIN)
    values = stats.values()
    assert float(values["period_jitter_max_ms"]) == pytest.approx(jitter.max() * 1e3, abs=1e-4)
    assert stats._histogram.nbytes == 80_000  # fixed, whatever the run length


def test_dropped_and_late_commands() -> None:
    stats = LoopStatistics()
    stats.command_received(0)
    stats.command_received(0)  # replaces the first before a step used it
    stats.tick(0.0, 0.005, 5)
    stats.tick(0.005, 0.005, 10)  # its newest command answers t = 0, older than t = 5
    assert (stats.dropped, stats.late) == (1, 1)
