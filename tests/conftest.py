"""Helpers for tests that start the nodes as a user would: separate processes on DDS.

Every test gets its own ROS_DOMAIN_ID and localhost-only discovery, and everything it
started is stopped when it ends (SIGINT, then SIGKILL after a grace period).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from rrrobot_msgs_py import domains


@pytest.fixture
def ros_domain() -> Iterator[int]:
    """A DDS domain no concurrent test run or benchmark on this machine holds
    (:mod:`rrrobot_msgs_py.domains`), for as long as the test lasts."""
    domain, handle = domains.claim_domain()
    try:
        yield domain
    finally:
        handle.close()


@pytest.fixture
def ros_env(monkeypatch: pytest.MonkeyPatch, ros_domain: int) -> dict[str, str]:
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # for the in-process client
    env = dict(os.environ)
    domains.isolate(env, ros_domain)
    return env


class Processes:
    def __init__(self, env: dict[str, str], logs: Path) -> None:
        self.env = env
        self.logs = logs
        self.started: list[tuple[str, subprocess.Popen[bytes]]] = []

    def start(self, name: str, module: str, *ros_args: str) -> subprocess.Popen[bytes]:
        log = (self.logs / f"{name}.log").open("wb")
        args = [sys.executable, "-m", module]
        if ros_args:
            args += ["--ros-args", *ros_args]
        process = subprocess.Popen(args, env=self.env, stdout=log, stderr=subprocess.STDOUT)
        self.started.append((name, process))
        return process

    def log(self, name: str) -> str:
        return (self.logs / f"{name}.log").read_text(errors="replace")

    def stop(self, process: subprocess.Popen[bytes], timeout: float = 10.0) -> int:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        return process.returncode

    def stop_all(self) -> None:
        for _, process in reversed(self.started):
            self.stop(process)


@pytest.fixture
def processes(ros_env: dict[str, str], tmp_path: Path) -> Iterator[Processes]:
    procs = Processes(ros_env, tmp_path)
    yield procs
    procs.stop_all()


class Client:
    """An outside rclpy node on the test's domain, with its own context."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node("test_client", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition: Callable[[], Any], timeout: float = 20.0) -> Any:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = condition()
            if value:
                return value
            self.executor.spin_once(timeout_sec=0.02)
        raise AssertionError(f"condition not met within {timeout} s")

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)

    def call(self, service_type: Any, name: str, request: Any, timeout: float = 20.0) -> Any:
        client = self.node.create_client(service_type, name)
        self.spin_until(client.service_is_ready, timeout)
        future = client.call_async(request)
        self.spin_until(future.done, timeout)
        self.node.destroy_client(client)
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


@pytest.fixture
def client(ros_env: dict[str, str]) -> Iterator[Client]:
    c = Client(int(ros_env["ROS_DOMAIN_ID"]))
    yield c
    c.close()


def running(pid: int) -> bool:
    """True while ``pid`` runs: a zombie has exited (init reaps it in its own time)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def children(pid: int) -> list[int]:
    """Direct children of a process the test started: its own, never a machine-wide search."""
    found: list[int] = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        found += [int(c) for c in (task / "children").read_text().split()]
    return found
