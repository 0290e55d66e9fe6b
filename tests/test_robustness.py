"""Faults an overnight run meets, as tests: a flood of malformed commands, nodes killed and
restarted mid-run, a recorder that runs out of disk. (The recorder killed with SIGKILL is in
test_record_play.py; the long soak and its figures are benchmarks/soak.py.)"""

from __future__ import annotations

import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rrrobot_bags import BagReader
from rrrobot_msgs_py import names
from rrrobot_msgs_py.messages import JointStateMsg

from .conftest import Client, Processes
from .test_ros_stack import GAIT, SIM, command, diagnostics, publisher, subscribe

pytestmark = pytest.mark.ros

MALFORMED = (
    b"\x00\x01\x00\x00\x05",                                    # truncated CDR
    b"\x07\x07",                                                 # not CDR at all
    command(0, (float("nan"), 0.0)),                             # non-finite torque
    command(0, (0.1,)),                                          # one effort for two joints
    command(0, (0.1, 0.1), ("leg1_joint", "tail_joint")),        # unknown joint
    # cut inside the last effort (DDS pads a payload to 4 bytes, so cut a whole word)
    JointStateMsg(0, ("leg1_joint", "leg2_joint"), effort=(0.1, 0.1)).encode()[:-4],
    b"\x00\x01\x00\x00" + b"\x00" * 8 + b"\x02\x00\x00\x00\xff\x00",  # frame id not UTF-8
)


def flood(client: Client, topic: str, seconds: float, rate: float = 1000.0) -> int:
    """Publish MALFORMED round-robin at ``rate`` for ``seconds`` of wall time; returns how many."""
    pub = publisher(client, topic)
    start = time.monotonic()
    sent = 0
    while (now := time.monotonic()) < start + seconds:
        due = int((now - start) * rate)
        while sent < due:
            pub.publish(MALFORMED[sent % len(MALFORMED)])
            sent += 1
        client.executor.spin_once(timeout_sec=0.0005)
    return sent


def test_realtime_simulator_keeps_its_rate_under_a_flood_of_malformed_commands(
        processes: Processes, client: Client) -> None:
    sim = processes.start("sim", SIM, "-p", "lockstep:=false")
    states: list[JointStateMsg] = []
    subscribe(client, names.JOINT_STATES, JointStateMsg.decode, states)
    seen = diagnostics(client)
    client.spin_until(lambda: len(states) > 10)
    client.spin_until(lambda: client.node.count_subscribers(names.JOINT_COMMANDS) >= 1)
    first = len(states)
    start_ns = states[-1].stamp_ns
    sent = flood(client, names.JOINT_COMMANDS, 4.0)
    steps, sim_seconds = len(states) - first, (states[-1].stamp_ns - start_ns) / 1e9
    assert sent >= 3000 and sim.poll() is None
    assert any("rejected command" in d for d in seen)
    # 200 Hz nominal over 4 s of wall time: the loop holds its rate, only the command is refused.
    # (A loose bound on a shared machine; benchmarks/faults.py prints the figure.)
    assert steps >= 0.75 * 800 and sim_seconds >= 0.75 * 4.0, (steps, sim_seconds)
    assert all(s.effort[:2] == (0.0, 0.0) for s in states[first:])  # nothing malformed was applied


def test_a_restarted_gait_controller_resumes_control(processes: Processes, client: Client) -> None:
    """Realtime: the controller killed, the watchdog zeroes the torque; restarted, control resumes.
    Lockstep: time waits for the missing controller, then resumes."""
    states: list[JointStateMsg] = []
    subscribe(client, names.JOINT_STATES, JointStateMsg.decode, states)
    for lockstep in (False, True):
        processes.start(f"sim-{lockstep}", SIM, "-p", f"lockstep:={str(lockstep).lower()}",
                              "-p", "command_timeout:=0.05")
        gait = processes.start(f"gait-{lockstep}", GAIT, "-p", "gait:=gait3")
        client.spin_until(lambda: states and states[-1].stamp_ns > 1_000_000_000
                          and abs(states[-1].effort[0]) > 1e-3, timeout=60)
        gait.kill()  # SIGKILL: no zero command on the way out
        gait.wait(timeout=10)
        client.spin_for(1.0)  # what was on its way arrives (an answer sent just before the kill)
        stalled = states[-1].stamp_ns
        client.spin_for(1.0)
        if lockstep:
            assert states[-1].stamp_ns <= stalled + 5_000_000  # time waits for its answer
        else:
            assert states[-1].stamp_ns > stalled and states[-1].effort[:2] == (0.0, 0.0)
        processes.start(f"gait-{lockstep}-again", GAIT, "-p", "gait:=gait3")
        resumed = stalled + 500_000_000
        client.spin_until(lambda: states[-1].stamp_ns > resumed  # noqa: B023 - used at once
                          and abs(states[-1].effort[0]) > 1e-3, timeout=60)
        processes.stop_all()
        states.clear()


def _file_size_limit(limit: int):  # type: ignore[no-untyped-def]
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def test_recording_onto_a_full_disk_is_one_line_and_what_was_written_is_readable(
        processes: Processes, ros_env: dict[str, str], tmp_path: Path) -> None:
    processes.start("sim", SIM, "-p", "lockstep:=false")
    processes.start("gait", GAIT, "-p", "gait:=gait3")
    out = tmp_path / "full.mcap"
    record = subprocess.run([sys.executable, "-m", "rrrobot_bringup.cli", "record", "-o", str(out)],
                            env=ros_env, capture_output=True, text=True, timeout=120, check=False,
                            preexec_fn=_file_size_limit(150_000))
    assert record.returncode == 2, record.stdout + record.stderr
    errors = [line for line in record.stderr.splitlines() if not line.startswith("[INFO]")]
    assert len(errors) == 1 and "File too large" in errors[0] and "Traceback" not in record.stderr
    info = BagReader(out).info
    assert info.truncated and info.topics["/joint_states"].count > 100
    stamps = [m.log_time_ns for m in BagReader(out).messages(["/joint_states"])]
    assert stamps == sorted(stamps) and len(stamps) == info.topics["/joint_states"].count
