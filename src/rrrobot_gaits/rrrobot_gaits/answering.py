"""Which ``joint_states`` the gait controller answers: the node's policy, free of ROS.

In realtime the simulator publishes states at its own rate and the controller answers at most
``control_rate`` of them per second of sim time. In lockstep the simulator waits for the
answer to each state and, while it waits, sends the same state again; a controller that
skipped it (its rate is below the state rate) would stall the loop for good. So a state seen
a second time is always answered, and from then on the controller knows its peer is in
lockstep and answers every new state. A stamp earlier than one already seen means time went
back (a restarted simulator, a replayed or looped bag): the caller starts its gait afresh.
A controller told that its simulator is in lockstep (its ``lockstep`` parameter) answers
every state from the first.
"""

from __future__ import annotations

from dataclasses import dataclass

from rrrobot_msgs_py.timing import RateLimiter, TimeJump


@dataclass(frozen=True)
class Decision:
    """What to do with one state.

    Attributes
    ----------
    answer:
        Send a command for it.
    time_went_back:
        Its stamp is earlier than what came before: restart the gait at this time.
    lockstep_detected:
        This state is the first resend of a skipped state: the peer steps in lockstep.
    """

    answer: bool
    time_went_back: bool = False
    lockstep_detected: bool = False


class AnswerPolicy:
    """Decides, state by state, whether the controller answers (stamps in ns of sim time)."""

    def __init__(self, control_rate: float, *, lockstep: bool = False) -> None:
        self.limiter = RateLimiter(control_rate)
        self._clock = TimeJump()
        self._told_lockstep = lockstep
        self.lockstep = lockstep
        self._skipped_ns: int | None = None

    def set_rate(self, control_rate: float) -> None:
        self.limiter.rate = control_rate

    def decide(self, stamp_ns: int) -> Decision:
        if self._clock.went_back(stamp_ns):
            self.limiter.reset()
            self.limiter.accept(stamp_ns)
            self._skipped_ns = None
            self.lockstep = self._told_lockstep  # a new run: unless told, learn its mode again
            return Decision(answer=True, time_went_back=True)
        if stamp_ns == self.limiter.last_ns:
            return Decision(answer=True)  # a resend of an answered state: our answer was lost
        if stamp_ns == self._skipped_ns:
            detected = not self.lockstep
            self.lockstep = True
            self.limiter.accept(stamp_ns)
            self._skipped_ns = None
            return Decision(answer=True, lockstep_detected=detected)
        if self.lockstep and (self.limiter.last_ns is None or stamp_ns > self.limiter.last_ns):
            self.limiter.last_ns = stamp_ns
            return Decision(answer=True)
        if self.limiter.accept(stamp_ns):
            return Decision(answer=True)
        self._skipped_ns = stamp_ns
        return Decision(answer=False)
