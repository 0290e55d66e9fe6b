"""``rrrobot view``: the stack, or a recorded run, on a Foxglove WebSocket server (foxglove-sdk).

Every topic goes out as it is on DDS and in bags: a ``ros2msg`` schema (the complete
definition rosbag2 would store) and the CDR bytes untouched, stamped with sim time, so the
Foxglove app decodes them with its own ROS 2 reader, and the 3D panel, plots and raw views see
exactly what a ROS node sees.

- Live: a node subscribes to every topic of the stack (best effort with a deep history, as the
  marker node does: the lockstep loop never waits for a viewer) and logs each message; the
  server's clock follows ``/clock`` (``Time`` capability). Clients may publish on ``gait``,
  ``goal_pose`` and ``leg_targets`` (``ClientPublish``, CDR only): what they send is checked
  to decode as the topic's type and then published on DDS; anything else is refused with a
  status message. The nodes' pause and reset services are offered to the app (``Services``).
- A bag: the run is served on its own timeline (``playback_time_range``, so the app shows
  play, pause, speed and seek). A seek first sends the newest message of every topic before
  the seek time, so a paused view shows the robot as it was then. Bags recorded without
  ``robot_markers`` (offline runs, the golden bags) get them drawn from their joint states,
  ground truth and odometry with the run's own dimensions.
"""

from __future__ import annotations

import bisect
import functools
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import foxglove
from foxglove import MessageSchema, Schema, Service, ServiceRequest, ServiceSchema, StatusLevel
from foxglove.websocket import (
    Capability,
    ChannelView,
    Client,
    ClientChannel,
    PlaybackCommand,
    PlaybackControlRequest,
    PlaybackState,
    PlaybackStatus,
    ServerListener,
    WebSocketServer,
)

from rrrobot_bags import BagMessage, BagReader
from rrrobot_bringup.markers import GeometryError, RobotGeometry, RobotMarkers
from rrrobot_msgs_py import names
from rrrobot_msgs_py.cdr import CdrError, CdrReader
from rrrobot_msgs_py.definitions import DefinitionNotFoundError, full_definition, share_directories
from rrrobot_msgs_py.messages import JointStateMsg, OdometryMsg, decode

LAYOUT = Path(__file__).resolve().parent / "layouts" / "rrrobot.json"
"""The Foxglove layout shipped with the package (3D scene, plots, gait selector, goal tool)."""

TIME_BROADCAST_PERIOD = 1 / 30
"""Wall seconds between server time updates: the app's clock moves smoothly at 30 Hz."""

CLIENT_TOPICS = (names.GAIT, names.GOAL_POSE, names.LEG_TARGETS)
"""What a Foxglove client may publish on: the gait selector, the goal tool, manual leg targets."""

SERVICES = {"simulator/pause": "std_srvs/srv/SetBool", "simulator/reset": "std_srvs/srv/Trigger",
            "odometry/reset": "std_srvs/srv/Trigger"}
"""The nodes' services the app may call (Service Call panel), relative to the namespace."""
SERVICE_TIMEOUT = 5.0
"""Seconds a service call from the app waits for the node's answer."""
SERVICE_DISCOVERY = 1.0
"""Seconds a service call waits for the node's service to be known (just after start-up)."""


class ViewError(ValueError):
    """A bag or an address the viewer cannot serve."""


def ros2_schema(type_name: str) -> Schema:
    """The ``ros2msg`` schema of ``pkg/msg/Type``, its dependencies appended as rosbag2 does."""
    return Schema(name=type_name, encoding="ros2msg", data=full_definition(type_name).encode())


def service_schema(type_name: str) -> ServiceSchema:
    """The ``ros2msg`` request and response schemas of ``pkg/srv/Type`` from its .srv file.

    Raises
    ------
    DefinitionNotFoundError
        If no share directory holds the .srv file.
    """
    package, _, name = type_name.split("/")
    for share in share_directories():
        path = share / package / "srv" / f"{name}.srv"
        if path.is_file():
            request, _, response = path.read_text().partition("\n---\n")
            return ServiceSchema(type_name, request=MessageSchema(encoding="cdr", schema=Schema(
                name=f"{type_name}_Request", encoding="ros2msg", data=request.encode())),
                response=MessageSchema(encoding="cdr", schema=Schema(
                    name=f"{type_name}_Response", encoding="ros2msg", data=response.encode())))
    raise DefinitionNotFoundError(f"no {package}/srv/{name}.srv in any share directory")


class Channels:
    """One Foxglove channel per topic (CDR, ros2msg schema), advertised as soon as it is made."""

    def __init__(self) -> None:
        self._channels: dict[str, foxglove.Channel] = {}

    def add(self, topic: str, type_name: str) -> bool:
        """Advertise ``topic``; False if no definition of its type is known."""
        if topic in self._channels:
            return True
        try:
            schema = ros2_schema(type_name)
        except DefinitionNotFoundError:
            return False
        self._channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="cdr")
        return True

    def log(self, topic: str, data: bytes, log_time_ns: int) -> None:
        channel = self._channels.get(topic)
        if channel is not None:
            channel.log(data, log_time=log_time_ns)


@dataclass(frozen=True)
class ClientTopic:
    short: str
    type_name: str


class ClientPublishing:
    """Client channels by id; a message is forwarded only if its channel was accepted and its
    bytes decode as the topic's type. ``forward(short_topic, data)`` does the publishing."""

    def __init__(self, namespace: str, forward: Callable[[str, bytes], object],
                 report: Callable[[str], None]) -> None:
        self._allowed = {names.resolve(t, namespace): ClientTopic(t, names.TOPIC_TYPES[t])
                         for t in CLIENT_TOPICS}
        self._forward = forward
        self._report = report
        self._accepted: dict[tuple[int, int], ClientTopic] = {}

    def advertise(self, client_id: int, channel: ClientChannel) -> None:
        wanted = self._allowed.get(channel.topic)
        if wanted is None:
            self._report(f"rrrobot view: clients may publish only on {', '.join(sorted(self._allowed))}, "
                         f"not {channel.topic}")
            return
        schema = channel.schema_name.replace("/msg/", "/")
        if channel.encoding != "cdr" or schema != wanted.type_name.replace("/msg/", "/"):
            self._report(f"rrrobot view: {channel.topic} takes {wanted.type_name} in cdr, not "
                         f"{channel.schema_name} in {channel.encoding}")
            return
        self._accepted[(client_id, channel.id)] = wanted

    def unadvertise(self, client_id: int, channel_id: int) -> None:
        self._accepted.pop((client_id, channel_id), None)

    def message(self, client_id: int, channel_id: int, data: bytes) -> None:
        topic = self._accepted.get((client_id, channel_id))
        if topic is None:
            return  # refused at advertisement, and said so then
        try:
            decode(topic.type_name, data)
        except CdrError as exc:
            self._report(f"rrrobot view: dropped a {topic.short} message: {exc}")
            return
        self._forward(topic.short, data)


class MarkerDrawing:
    """Draws ``robot_markers`` from a stream of the stack's messages (bags that lack them)."""

    def __init__(self, geometry: RobotGeometry, namespace: str = "") -> None:
        self._geometry = geometry
        self._namespace = namespace
        self.topic = names.resolve(names.ROBOT_MARKERS, namespace)
        self._topics = {names.resolve(t, namespace): t
                        for t in (names.JOINT_STATES, names.GROUND_TRUTH, names.ODOM)}
        self.reset()

    def reset(self) -> None:
        self.view = RobotMarkers(self._geometry, namespace=self._namespace)

    def feed(self, topic: str, data: bytes) -> bytes | None:
        """The encoded frame this message completes, if any; bytes that do not decode are skipped."""
        short = self._topics.get(topic)
        try:
            if short is None or not self.view.wants(short, CdrReader(data).time()):
                return None
            if short == names.JOINT_STATES:
                frame = self.view.on_joint_state(JointStateMsg.decode(data))
            elif short == names.GROUND_TRUTH:
                frame = self.view.on_ground_truth(OdometryMsg.decode(data))
            else:
                self.view.on_odom(OdometryMsg.decode(data))
                return None
        except CdrError:
            return None
        return frame.encode() if frame is not None else None


def geometry_of_run(run_parameters: Mapping[str, str]) -> RobotGeometry:
    """The robot's dimensions from a bag's ``rrrobot`` metadata (``simulator.NAME`` keys)."""
    prefix = "simulator."
    values = {k[len(prefix):]: v for k, v in run_parameters.items() if k.startswith(prefix)}
    return RobotGeometry.from_parameters(values)


class BagPlayback:
    """A bag's messages on a timeline the app controls: play, pause, speed, seek.

    The app's requests only change the state under a lock; :meth:`run` is the one thread that
    sends messages. ``markers`` draws robot_markers for bags that lack them.
    """

    def __init__(self, messages: list[BagMessage], channels: Channels,
                 markers: MarkerDrawing | None = None) -> None:
        if not messages:
            raise ViewError("the bag holds no messages")
        self._messages = messages
        self._times = [m.log_time_ns for m in messages]
        self.start_ns, self.end_ns = self._times[0], self._times[-1]
        self._channels = channels
        self._markers = markers
        self._lock = threading.Condition()
        self.status = PlaybackStatus.Paused
        self.speed = 1.0
        self.cursor_ns = self.start_ns
        self._index = 0
        self._seek_to: int | None = self.start_ns  # show the first instant at once
        self._anchor: tuple[float, int] | None = None  # (wall time, bag time) of the last change

    def state(self, *, did_seek: bool = False, request_id: str | None = None) -> PlaybackState:
        return PlaybackState(self.status, self.cursor_ns, self.speed, did_seek, request_id)

    def request(self, req: PlaybackControlRequest) -> PlaybackState:
        with self._lock:
            did_seek = req.seek_time is not None
            if req.seek_time is not None:
                self._seek_to = min(max(req.seek_time, self.start_ns), self.end_ns)
                self.cursor_ns = self._seek_to
            if req.playback_speed > 0:
                self.speed = req.playback_speed
            if req.playback_command == PlaybackCommand.Play:
                if self.status == PlaybackStatus.Ended or self.cursor_ns >= self.end_ns:
                    self._seek_to = self.cursor_ns = self.start_ns  # play again from the start
                    did_seek = True
                self.status = PlaybackStatus.Playing
            elif req.playback_command == PlaybackCommand.Pause:
                self.status = PlaybackStatus.Paused
            self._anchor = None
            self._lock.notify_all()
            return self.state(did_seek=did_seek, request_id=req.request_id)

    def refresh(self) -> None:
        """Send the current instant again (a client subscribed while playback is paused)."""
        with self._lock:
            if self.status != PlaybackStatus.Playing:
                self._seek_to = self.cursor_ns
                self._lock.notify_all()

    def play(self) -> None:
        with self._lock:
            self.status = PlaybackStatus.Playing
            self._anchor = None
            self._lock.notify_all()

    def _log(self, message: BagMessage) -> None:
        self._channels.log(message.topic, message.data, message.log_time_ns)
        if self._markers is not None:
            frame = self._markers.feed(message.topic, message.data)
            if frame is not None:
                self._channels.log(self._markers.topic, frame, message.log_time_ns)

    def _seek(self, server: WebSocketServer, target_ns: int) -> None:
        """Jump to ``target_ns``: the newest message of each topic up to it, then continue."""
        self._index = bisect.bisect_right(self._times, target_ns)
        newest: dict[str, BagMessage] = {}
        for message in self._messages[:self._index]:
            newest[message.topic] = message
        if self._markers is not None:
            self._markers.reset()
        for message in sorted(newest.values(), key=lambda m: m.log_time_ns):
            self._log(message)
        server.broadcast_time(target_ns)

    def run(self, server: WebSocketServer) -> None:
        """Send the bag as the app asks, until interrupted (Ctrl-C)."""
        last_broadcast = 0.0
        while True:
            with self._lock:
                if self._seek_to is not None:
                    self._seek(server, self._seek_to)
                    self._seek_to = None
                if self.status != PlaybackStatus.Playing:
                    self._lock.wait(timeout=0.1)
                    continue
                if self._index >= len(self._messages):
                    self.status = PlaybackStatus.Ended
                    self.cursor_ns = self.end_ns
                    server.broadcast_playback_state(self.state())
                    continue
                message = self._messages[self._index]
                if self._anchor is None:
                    self._anchor = (time.monotonic(), self.cursor_ns)
                wall, bag = self._anchor
                delay = wall + (message.log_time_ns - bag) / 1e9 / self.speed - time.monotonic()
                if delay > 0:
                    self._lock.wait(timeout=min(delay, 0.05))  # a request may change the plan
                    continue
                self._log(message)
                self._index += 1
                self.cursor_ns = message.log_time_ns
            now = time.monotonic()
            if now - last_broadcast >= TIME_BROADCAST_PERIOD:
                server.broadcast_time(self.cursor_ns)
                last_broadcast = now


class Listener(ServerListener):
    """Routes the app's requests: client publishing (live) and playback control (bag)."""

    def __init__(self, publishing: ClientPublishing | None = None,
                 playback: BagPlayback | None = None) -> None:
        self.publishing = publishing
        self.playback = playback

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        if self.playback is not None:
            self.playback.refresh()

    def on_client_advertise(self, client: Client, channel: ClientChannel) -> None:
        if self.publishing is not None:
            self.publishing.advertise(client.id, channel)

    def on_client_unadvertise(self, client: Client, client_channel_id: int) -> None:
        if self.publishing is not None:
            self.publishing.unadvertise(client.id, client_channel_id)

    def on_message_data(self, client: Client, client_channel_id: int, data: bytes) -> None:
        if self.publishing is not None:
            self.publishing.message(client.id, client_channel_id, data)

    def on_playback_control_request(
            self, playback_control_request: PlaybackControlRequest) -> PlaybackState | None:
        if self.playback is None:
            return None
        return self.playback.request(playback_control_request)


def start(*, host: str, port: int, name: str, listener: Listener, capabilities: list[Capability],
          playback_time_range: tuple[int, int] | None = None,
          services: list[Service] | None = None) -> WebSocketServer:
    """The WebSocket server; an address that cannot be bound is a one-line ViewError."""
    try:
        return foxglove.start_server(
            name=name, host=host, port=port, capabilities=capabilities, server_listener=listener,
            supported_encodings=["cdr"], playback_time_range=playback_time_range, services=services)
    except Exception as exc:  # the SDK raises its own RuntimeError subclasses
        raise ViewError(f"cannot serve on {host}:{port}: {str(exc).splitlines()[0]}") from exc


def serve_bag(path: str | Path, *, host: str, port: int, autoplay: bool = False) -> None:
    """Serve a recorded run until Ctrl-C."""
    reader = BagReader(path)
    messages = list(reader.messages())
    channels = Channels()
    skipped = [t for t, info in sorted(reader.info.topics.items()) if not channels.add(t, info.type_name)]
    markers = None
    namespace = _namespace_of(reader.info.topics)
    markers_topic = names.resolve(names.ROBOT_MARKERS, namespace)
    if markers_topic not in reader.info.topics or reader.info.topics[markers_topic].count == 0:
        try:
            markers = MarkerDrawing(geometry_of_run(reader.info.run_parameters), namespace)
        except GeometryError as exc:
            print(f"rrrobot view: no robot_markers drawn: {exc}")
        else:
            channels.add(markers_topic, names.TOPIC_TYPES[names.ROBOT_MARKERS])
    playback = BagPlayback(messages, channels, markers)
    listener = Listener(playback=playback)
    server = start(host=host, port=port, name=f"rrrobot view {Path(path).name}", listener=listener,
                   capabilities=[Capability.Time],
                   playback_time_range=(playback.start_ns, playback.end_ns))
    print(f"rrrobot view: serving {path} ({len(messages)} messages, "
             f"{(playback.end_ns - playback.start_ns) / 1e9:.2f} s) on ws://{host}:{server.port}")
    if reader.info.truncated:
        print(f"rrrobot view: {path} is truncated ({reader.info.problem}): serving what it holds")
    for topic in skipped:
        print(f"rrrobot view: {topic} left out: no definition of {reader.info.topics[topic].type_name}")
    print(f"rrrobot view: layout {LAYOUT}", flush=True)  # a pipe reader waits for these lines
    if autoplay:
        playback.play()
    try:
        playback.run(server)
    finally:
        server.stop()


def _namespace_of(topics: Iterable[str]) -> str:
    """The namespace a bag's joint_states were recorded in ('' for /joint_states)."""
    for topic in topics:
        if topic.endswith("/" + names.JOINT_STATES):
            return topic[: -len(names.JOINT_STATES) - 1]
    return ""


def ros_service(node: Any, name: str, type_name: str) -> Service:
    """A Foxglove service that forwards each call to the ROS service ``name``.

    The SDK calls the handler on its own thread while the main thread spins the node, which
    completes the call; an error (no such service, no answer) goes back to the app as the
    call's failure message.
    """
    from rclpy.serialization import deserialize_message, serialize_message

    from rrrobot_msgs_py.ros import message_class

    ros_type: Any = message_class(type_name)  # a service type: Request and Response inside
    client = node.create_client(ros_type, name)

    def handler(request: ServiceRequest) -> bytes:
        if not client.wait_for_service(timeout_sec=SERVICE_DISCOVERY):
            raise RuntimeError(f"{name} is not available")
        answered = threading.Event()
        future = client.call_async(deserialize_message(request.payload, ros_type.Request))
        future.add_done_callback(lambda _: answered.set())
        if not answered.wait(SERVICE_TIMEOUT):
            client.remove_pending_request(future)
            raise RuntimeError(f"{name} did not answer within {SERVICE_TIMEOUT:g} s")
        return bytes(serialize_message(future.result()))

    return Service(name, schema=service_schema(type_name), handler=handler)


@dataclass
class SimClock:
    """The latest ``/clock`` value (ns) and when the server last told the clients (wall s)."""

    now_ns: int = 0
    broadcast_at: float = 0.0

    def now(self) -> int:
        return self.now_ns


def serve_live(*, host: str, port: int, namespace: str = "") -> None:
    """Bridge the running stack until SIGINT or SIGTERM."""
    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    from rrrobot_bringup.recorder import log_time_ns
    from rrrobot_msgs_py.qos import TOPIC_QOS, VIEWER
    from rrrobot_msgs_py.ros import (
        RawPublisher,
        StopRequest,
        die_with_parent,
        make_executor,
        msg_type,
        qos_profile,
    )

    die_with_parent()  # started by rrrobot launch --view: go when the launcher goes
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = StopRequest()
    stop.install()
    # Wall time: the bridge relays stamped messages and /clock as they come; a node on sim time
    # would add a second /clock subscription beside the bridged one (see Recorder.sim_now_ns).
    node = Node("rrrobot_view", namespace=namespace or None)
    executor = make_executor()
    executor.add_node(node)
    publishers = {t: RawPublisher(node, t) for t in CLIENT_TOPICS}
    server: WebSocketServer | None = None

    def report(message: str) -> None:
        node.get_logger().warning(message)
        if server is not None:
            server.publish_status(message, StatusLevel.Warning)

    channels = Channels()
    clock = SimClock()

    def on_message(topic: str, type_name: str, data: bytes) -> None:
        stamp = log_time_ns(type_name, data, clock.now)
        if topic == names.CLOCK:
            clock.now_ns = stamp
        channels.log(topic, data, stamp)

    for short, type_name in names.TOPIC_TYPES.items():
        topic = names.resolve(short, namespace)
        channels.add(topic, type_name)
        # The gait is latched: only a transient-local reader learns the gait chosen before it came.
        qos = TOPIC_QOS[short] if short == names.GAIT else VIEWER
        node.create_subscription(msg_type(short), topic, functools.partial(on_message, topic, type_name),
                                 qos_profile(qos), raw=True)
    publishing = ClientPublishing(namespace, lambda short, data: publishers[short].publish(data), report)
    services = [ros_service(node, f"{namespace}/{name}", type_name) for name, type_name in SERVICES.items()]
    try:
        server = start(host=host, port=port, name="rrrobot view (live)", listener=Listener(publishing),
                       capabilities=[Capability.ClientPublish, Capability.Time, Capability.Services],
                       services=services)
        print(f"rrrobot view: bridging the stack{' in ' + namespace if namespace else ''} "
                 f"on ws://{host}:{server.port}")
        print(f"rrrobot view: layout {LAYOUT}", flush=True)
        while not stop.requested and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
            wall = time.monotonic()
            if wall - clock.broadcast_at >= TIME_BROADCAST_PERIOD:
                server.broadcast_time(clock.now_ns)
                clock.broadcast_at = wall
    finally:
        if server is not None:
            server.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
