"""Which states the gait controller answers: throttling, lockstep resends, time going back."""

from __future__ import annotations

from rrrobot_gaits.answering import AnswerPolicy
from rrrobot_msgs_py.timing import RateLimiter, TimeJump

MS = 1_000_000


def test_realtime_states_are_thinned_to_the_control_rate() -> None:
    policy = AnswerPolicy(100.0)
    answered = [t for t in range(0, 100 * MS, 5 * MS) if policy.decide(t).answer]
    assert answered == list(range(0, 100 * MS, 10 * MS))


def test_lockstep_below_the_state_rate_does_not_stall() -> None:
    """The defect: control_rate 100 Hz under a 200 Hz lockstep simulator stalled at 5 ms,
    skipping the state and each of its resends."""
    policy = AnswerPolicy(100.0)
    assert policy.decide(0).answer
    first = policy.decide(5 * MS)
    assert not first.answer  # too soon: skipped once...
    resent = policy.decide(5 * MS)
    assert resent.answer and resent.lockstep_detected  # ...its resend is answered
    # From then on every new state is answered, and the detection is said once.
    decisions = [policy.decide(t) for t in range(10 * MS, 50 * MS, 5 * MS)]
    assert all(d.answer and not d.lockstep_detected for d in decisions)


def test_a_resent_answered_state_is_answered_again() -> None:
    policy = AnswerPolicy(200.0)
    assert policy.decide(0).answer
    assert policy.decide(0).answer  # our answer was lost: say it again


def test_time_going_back_restarts_once_and_forgets_lockstep() -> None:
    policy = AnswerPolicy(100.0)
    for t in (0, 5 * MS, 5 * MS, 10 * MS):
        policy.decide(t)
    assert policy.lockstep
    jump = policy.decide(0)
    assert jump.answer and jump.time_went_back and not policy.lockstep
    assert not policy.decide(5 * MS).time_went_back


def test_rate_limiter_and_time_jump() -> None:
    limiter = RateLimiter(200.0)
    assert [limiter.accept(t) for t in (0, 4_999_500, 7 * MS, 10 * MS)] == [True, True, False, True]
    limiter.rate = 50.0
    assert not limiter.accept(20 * MS) and limiter.accept(30 * MS)
    clock = TimeJump()
    assert [clock.went_back(t) for t in (5, 9, 9, 3, 4)] == [False, False, False, True, False]
    assert clock.jumps == 1


def test_a_controller_told_of_lockstep_answers_every_state_from_the_first() -> None:
    policy = AnswerPolicy(50.0, lockstep=True)
    assert all(policy.decide(t).answer for t in range(0, 100 * MS, 5 * MS))
    assert policy.decide(0).time_went_back and policy.lockstep
