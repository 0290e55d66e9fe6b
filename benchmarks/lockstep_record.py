#!/usr/bin/env python3
"""What recording costs lockstep, and a long recorded run: nothing lost, the file finalized.

First the cost (issue 10's target: ``--record`` at most 10 % slower): ``rrrobot launch --gait
gait3 --duration C`` with and without ``--record``, alternately (``--runs`` each), timed from
the shell and by the lockstep loop itself; the anchor is the same launch without the recorder,
in the same run. Then where a recorded step's time goes (benchmarks/step_cost.py --record).

Then ``rrrobot launch --gait gait3 --duration S --record`` (lockstep, 200 Hz) and then reads
the bag back in one streaming pass through its index, checking every stream of the stack
(/clock, joint_states, imu, joint_commands, gait_reference, odom) for exactly one message per
5 ms stamp over [0, S]. Printed: wall time and real-time factor, bag size and pieces, whether
every piece was finalized, per topic the messages, missing and repeated stamps, and the
reader's time and peak memory (it streams: memory does not grow with the bag).

``.venv/bin/python benchmarks/lockstep_record.py [--compare-seconds 20] [--runs 3] [--sim-seconds 3600]
[--max-bag-duration 0]`` (``--sim-seconds 0`` skips the long run).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import claim_domain

STEP_NS = 5_000_000


def loop_rtf(text: str) -> float:
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 2 and parts[0] == "real_time_factor":
            return float(parts[1])
    raise KeyError("real_time_factor")


def record_cost(sim_seconds: float, runs: int, out_dir: Path) -> None:
    """Launches with and without the recorder, alternately; medians and the cost."""
    shell: dict[bool, list[float]] = {False: [], True: []}
    loop: dict[bool, list[float]] = {False: [], True: []}
    cpu: dict[bool, list[float]] = {False: [], True: []}
    """CPU seconds per run: on a shared machine, steadier than the wall clock."""
    for _ in range(runs):
        for recording in (False, True):
            command = [sys.executable, "-m", "rrrobot_bringup.cli", "launch", "--gait", "gait3", "--duration",
                       f"{sim_seconds:g}", "-q"]
            if recording:
                command += ["--record", str(out_dir / "cost.mcap")]
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.perf_counter()
            out = subprocess.run(command, env=dict(os.environ), capture_output=True, text=True, check=True)
            shell[recording].append(sim_seconds / (time.perf_counter() - start))
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu[recording].append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
            loop[recording].append(loop_rtf(out.stdout))
            print(f"  {'--record' if recording else 'plain   '}: {shell[recording][-1]:.2f}x from the shell, "
                  f"lockstep loop {loop[recording][-1]:.2f}x, {cpu[recording][-1]:.2f} s of CPU", flush=True)
    for name, figures in (("from the shell", shell), ("lockstep loop", loop)):
        plain, recorded = statistics.median(figures[False]), statistics.median(figures[True])
        print(f"record cost, {name} (median of {runs}): {plain:.2f}x without, {recorded:.2f}x with "
              f"--record: {1 - recorded / plain:.0%} slower (target <= 10 %)", flush=True)
    plain, recorded = statistics.median(cpu[False]), statistics.median(cpu[True])
    print(f"record cost, CPU (median of {runs}): {plain:.2f} s without, {recorded:.2f} s with --record: "
          f"{recorded / plain - 1:.0%} more", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-seconds", type=float, default=3600.0, help="sim time to run (3600)")
    parser.add_argument("--max-bag-duration", type=float, default=0.0,
                        help="also split the bag every this many sim seconds (0: one file)")
    parser.add_argument("--keep", metavar="DIR", help="write the bag here instead of a temporary dir")
    parser.add_argument("--compare-seconds", type=float, default=20.0,
                        help="sim time of each launch of the cost comparison (20; 0 skips it)")
    parser.add_argument("--runs", type=int, default=3, help="launches with and without --record (3)")
    args = parser.parse_args()
    lock = claim_domain()
    from rrrobot_bags import BagReader
    from rrrobot_msgs_py import names

    out_dir = Path(args.keep or tempfile.mkdtemp(prefix="rrrobot-lockstep-"))
    out_dir.mkdir(parents=True, exist_ok=True)
    if args.compare_seconds > 0:
        record_cost(args.compare_seconds, args.runs, out_dir)
        from step_cost import measure, report

        loop, steps, timers = measure(args.compare_seconds, record=True)
        print(f"where a recorded composed step goes (instrumented run, {steps} steps in {loop:.2f} s):")
        print("\n".join(report(loop, steps, timers)), flush=True)
    if args.sim_seconds <= 0:
        lock.close()
        return
    bag_path = out_dir / "long.mcap"
    command = [sys.executable, "-m", "rrrobot_bringup.cli", "launch", "--gait", "gait3", "--duration",
               f"{args.sim_seconds:g}", "--record", str(bag_path), "-q",
               "--max-bag-duration", f"{args.max_bag_duration:g}"]
    print(f"lockstep_record: {args.sim_seconds:g} s of sim time, recording to {out_dir}", flush=True)
    start = time.monotonic()
    launch = subprocess.run(command, env=dict(os.environ), capture_output=True, text=True, check=False)
    wall = time.monotonic() - start
    lock.close()
    print(f"  launch exit {launch.returncode}, {wall:.0f} s wall, "
          f"real-time factor {args.sim_seconds / wall:.2f}")
    if launch.returncode != 0:
        print(launch.stdout[-2000:], launch.stderr[-2000:])
    bag = out_dir / "long" if args.max_bag_duration else bag_path
    start = time.monotonic()
    reader = BagReader(bag)
    info = reader.info
    topics = [names.resolve(t) for t in (names.CLOCK, names.JOINT_STATES, names.IMU, names.JOINT_COMMANDS,
                                         names.GAIT_REFERENCE, names.ODOM)]
    expected = dict.fromkeys(topics, 0)
    missing = dict.fromkeys(topics, 0)
    repeated = dict.fromkeys(topics, 0)
    counts = dict.fromkeys(topics, 0)
    for message in reader.messages(topics):
        topic, stamp = message.topic, message.log_time_ns
        counts[topic] += 1
        if stamp < expected[topic]:
            repeated[topic] += 1
            continue
        missing[topic] += (stamp - expected[topic]) // STEP_NS
        expected[topic] = stamp + STEP_NS
    last = round(args.sim_seconds * 1e9)
    for topic in topics:  # stamps after the last one seen, up to the end
        missing[topic] += max(0, (last - expected[topic]) // STEP_NS + 1)
    read_time = time.monotonic() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"  bag {info.size_bytes / 2**20:.1f} MiB in {len(info.files)} file(s); finalized: "
          f"{not info.truncated}{'' if not info.truncated else ' (' + info.problem + ')'}")
    print(f"  stamps expected per topic: {last // STEP_NS + 1} (every 5 ms of [0, {args.sim_seconds:g}] s)")
    for topic in topics:
        print(f"  {topic:<16} messages {counts[topic]:>8}  missing {missing[topic]:>6}  "
              f"repeated {repeated[topic]:>6}")
    print(f"  read back in {read_time:.1f} s, reader peak RSS {peak:.0f} MiB")


if __name__ == "__main__":
    main()
