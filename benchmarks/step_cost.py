#!/usr/bin/env python3
"""Where a lockstep step's time goes: the composed stack of ``rrrobot launch``, instrumented.

Runs :func:`rrrobot_bringup.launch.launch` in this process (composed, lockstep, 200 Hz, Gait 3
on roll-yaw) with a timer around every callback the executor runs and around the work inside
them (physics, CDR encode and decode, DDS writes, the recorder's bag writes), and reports each
one's exclusive time per step; what no callback accounts for is the executor's own work and
DDS delivery. The timers cost about a microsecond per call, so the instrumented step is
slower than a plain run's; the shares are what to read.

``.venv/bin/python benchmarks/step_cost.py [--sim-seconds 20] [--record]``
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections import Counter, defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import claim_domain


class ExclusiveTimers:
    """Wall time per label, each call's nested timed calls subtracted."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: Counter[str] = Counter()
        self._children: list[float] = []

    def wrap(self, label: str, function: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            self._children.append(0.0)
            try:
                return function(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                self.seconds[label] += elapsed - self._children.pop()
                self.calls[label] += 1
                if self._children:
                    self._children[-1] += elapsed
        return timed


def instrument(timers: ExclusiveTimers) -> None:
    """Put the timers around the stack's work (class attributes: every instance sees them)."""
    from rrrobot_bags import BagWriter
    from rrrobot_bringup import launch, recorder
    from rrrobot_msgs_py import messages, ros
    from rrrobot_sim.simulation import Simulation

    Simulation.advance = timers.wrap("physics (Simulation.advance)", Simulation.advance)  # type: ignore[method-assign]
    ros.RawPublisher.publish = timers.wrap("DDS writes (publish)", ros.RawPublisher.publish)  # type: ignore[method-assign]
    BagWriter.write_rows = timers.wrap("bag writes (write_rows per flush)", BagWriter.write_rows)  # type: ignore[method-assign]
    for cls in (messages.JointStateMsg, messages.ImuMsg, messages.OdometryMsg, messages.ClockMsg,
                messages.MarkerArrayMsg):
        cls.encode = timers.wrap("CDR encode", cls.encode)  # type: ignore[method-assign]
        cls.decode = classmethod(timers.wrap("CDR decode", cls.decode.__func__))  # type: ignore[assignment,attr-defined]
    launch.Monitor.handle = timers.wrap("monitor (summary)", launch.Monitor.handle)  # type: ignore[method-assign]
    recorder.Recorder._write = timers.wrap("recorder (bookkeeping)", recorder.Recorder._write)  # type: ignore[method-assign]

    start = launch.ComposedHost.start

    def start_timed(host: Any, name: str, node: Any) -> None:
        start(host, name, node)
        for subscription in host.nodes[name].subscriptions:
            topic = subscription.topic_name
            label = "clock (nodes' sim time)" if topic == "/clock" else f"{name} {topic}"
            subscription.callback = timers.wrap(label, subscription.callback)

    launch.ComposedHost.start = start_timed  # type: ignore[method-assign]


def measure(sim_seconds: float, record: bool) -> tuple[float, int, ExclusiveTimers]:
    """(loop wall seconds, steps, timers) of one instrumented composed run."""
    from rrrobot_bags import BagWriter
    from rrrobot_bringup.config import RunConfig
    from rrrobot_bringup.launch import launch

    timers = ExclusiveTimers()
    instrument(timers)
    config = RunConfig.from_cli([], [], {"model": "roll_yaw", "gait": "gait3", "cycles": None})
    with tempfile.TemporaryDirectory(prefix="rrrobot-step-cost-") as tmp:
        if record:
            with BagWriter(Path(tmp) / "run.mcap") as bag:
                outcome = launch(config, duration=sim_seconds, bag=bag)
        else:
            outcome = launch(config, duration=sim_seconds)
    if outcome.result is None:
        raise SystemExit(f"the run gave no result: {outcome.reason}")
    steps = len(outcome.result.time) - 1
    return outcome.result.wall_seconds, steps, timers


def report(loop_seconds: float, steps: int, timers: ExclusiveTimers, indent: str = "  ") -> list[str]:
    """Lines: exclusive microseconds per step, largest first, then the remainder."""
    per_step = {label: seconds / steps * 1e6 for label, seconds in timers.seconds.items()}
    total = loop_seconds / steps * 1e6
    lines = [f"{indent}{label:<34} {us:7.1f} us/step  {us / total:5.1%}"
             for label, us in sorted(per_step.items(), key=lambda item: -item[1])]
    rest = total - sum(per_step.values())
    label = "executor + DDS delivery (the rest)"
    lines.append(f"{indent}{label:<34} {rest:7.1f} us/step  {rest / total:5.1%}")
    lines.append(f"{indent}{'step, instrumented':<34} {total:7.1f} us/step")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-seconds", type=float, default=20.0)
    parser.add_argument("--record", action="store_true", help="with the recorder on")
    args = parser.parse_args()
    lock = claim_domain()
    loop, steps, timers = measure(args.sim_seconds, args.record)
    lock.close()
    print(f"step cost, composed lockstep{' --record' if args.record else ''}: {steps} steps in {loop:.2f} s")
    print("\n".join(report(loop, steps, timers)))


if __name__ == "__main__":
    main()
