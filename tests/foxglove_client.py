"""A Foxglove WebSocket client that connects the way the Foxglove app does, for the tests.

foxglove-sdk 0.30 speaks subprotocol ``foxglove.sdk.v1``: JSON text frames (serverInfo,
advertise, status; subscribe, advertise, unsubscribe from the client) and binary frames led by
an opcode byte (server: 1 message data, 2 time, then playback state; client: 1 message data,
3 playback control request), little-endian throughout.
"""

from __future__ import annotations

import json
import re
import struct
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from websockets.sync.client import ClientConnection, connect

SUBPROTOCOL = "foxglove.sdk.v1"
SERVER_MESSAGE_DATA = 1
SERVER_TIME = 2
SERVER_SERVICE_RESPONSE = 3
CLIENT_MESSAGE_DATA = 1
CLIENT_SERVICE_CALL = 2
CLIENT_PLAYBACK_CONTROL = 3
PLAY, PAUSE = 0, 1


@dataclass
class Received:
    topic: str
    log_time_ns: int
    data: bytes


@dataclass
class FoxgloveClient:
    ws: ClientConnection
    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)
    statuses: list[dict[str, Any]] = field(default_factory=list)
    messages: list[Received] = field(default_factory=list)
    times: list[int] = field(default_factory=list)
    playback_states: list[bytes] = field(default_factory=list)
    services: dict[str, dict[str, Any]] = field(default_factory=dict)
    service_responses: dict[int, bytes] = field(default_factory=dict)
    service_failures: dict[int, str] = field(default_factory=dict)
    _subscriptions: dict[int, str] = field(default_factory=dict)

    def _take(self, frame: str | bytes) -> None:
        if isinstance(frame, str):
            message = json.loads(frame)
            if message["op"] == "serverInfo":
                self.server_info = message
            elif message["op"] == "advertise":
                for channel in message["channels"]:
                    self.channels[channel["topic"]] = channel
            elif message["op"] == "status":
                self.statuses.append(message)
            elif message["op"] == "advertiseServices":
                for service in message["services"]:
                    self.services[service["name"]] = service
            elif message["op"] == "serviceCallFailure":
                self.service_failures[message["callId"]] = message["message"]
            return
        opcode = frame[0]
        if opcode == SERVER_MESSAGE_DATA:
            subscription, log_time = struct.unpack_from("<IQ", frame, 1)
            self.messages.append(Received(self._subscriptions[subscription], log_time, frame[13:]))
        elif opcode == SERVER_TIME:
            self.times.append(struct.unpack_from("<Q", frame, 1)[0])
        elif opcode == SERVER_SERVICE_RESPONSE:
            _, call_id, encoding_len = struct.unpack_from("<III", frame, 1)
            self.service_responses[call_id] = frame[13 + encoding_len:]
        else:
            self.playback_states.append(frame)

    def pump_until(self, condition: Callable[[], Any], timeout: float = 60.0) -> Any:
        """Read frames until ``condition()`` holds (a guard against hanging, not a timing check)."""
        deadline = time.monotonic() + timeout
        while True:
            value = condition()
            if value:
                return value
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise AssertionError(f"condition not met within {timeout} s")
            try:
                self._take(self.ws.recv(timeout=min(remaining, 0.5)))
            except TimeoutError:
                continue

    def subscribe(self, *topics: str) -> None:
        subscriptions = []
        for topic in topics:
            sub_id = len(self._subscriptions) + 1
            self._subscriptions[sub_id] = topic
            subscriptions.append({"id": sub_id, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def playback_control(self, command: int, speed: float = 1.0, seek_ns: int | None = None,
                         request_id: str = "test") -> None:
        rid = request_id.encode()
        self.ws.send(struct.pack("<BBfBQI", CLIENT_PLAYBACK_CONTROL, command, speed, seek_ns is not None,
                                 seek_ns or 0, len(rid)) + rid)

    def advertise(self, channel_id: int, topic: str, schema_name: str, encoding: str = "cdr") -> None:
        self.ws.send(json.dumps({"op": "advertise", "channels": [
            {"id": channel_id, "topic": topic, "encoding": encoding, "schemaName": schema_name}]}))

    def publish(self, channel_id: int, data: bytes) -> None:
        self.ws.send(struct.pack("<BI", CLIENT_MESSAGE_DATA, channel_id) + data)

    def call_service(self, name: str, call_id: int, payload: bytes) -> None:
        encoding = b"cdr"
        self.ws.send(struct.pack("<BIII", CLIENT_SERVICE_CALL, self.services[name]["id"], call_id,
                                 len(encoding)) + encoding + payload)

    def on(self, topic: str) -> list[Received]:
        return [m for m in self.messages if m.topic == topic]


PORT_LINE = re.compile(r"on ws://127\.0\.0\.1:(\d+)")


@contextmanager
def view_server(args: list[str], env: dict[str, str]) -> Iterator[tuple[subprocess.Popen[str], int]]:
    """``rrrobot view ARGS --port 0`` as a process; yields it and the port it bound."""
    process = subprocess.Popen([sys.executable, "-m", "rrrobot_bringup.cli", "view", *args,
                                "--host", "127.0.0.1", "--port", "0"], env=env, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        assert process.stdout is not None
        lines = []
        for line in process.stdout:
            lines.append(line)
            match = PORT_LINE.search(line)
            if match:
                yield process, int(match.group(1))
                break
        else:
            raise AssertionError("rrrobot view did not start:\n" + "".join(lines))
    finally:
        if process.poll() is None:
            process.send_signal(2)
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def wait_for_server(port: int, alive: Callable[[], bool], timeout: float = 30.0) -> None:
    """Until something accepts connections on ``port`` (while ``alive()``: the process that
    should serve it has not died)."""
    import socket

    deadline = time.monotonic() + timeout
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1.0).close()
            return
        except OSError:
            if not alive() or time.monotonic() > deadline:
                raise AssertionError(f"nothing came to serve port {port}") from None
            time.sleep(0.1)


@contextmanager
def foxglove_client(port: int) -> Iterator[FoxgloveClient]:
    with connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL],  # type: ignore[list-item]
                 max_size=None) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        client = FoxgloveClient(ws)
        client.pump_until(lambda: client.server_info and client.channels)
        yield client
