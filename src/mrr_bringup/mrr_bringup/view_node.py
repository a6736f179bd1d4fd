"""The live view: a Foxglove WebSocket server bridging a running graph (``./mrr view``).

Thin wiring around :mod:`mrr_bringup.foxglove_bridge` and :mod:`mrr_bringup.frames`:

* every topic the view bridges (:data:`BRIDGED`) is forwarded as its CDR bytes with the
  ``ros2msg`` schema text rosbag2 writes (Foxglove decodes both). ``/diagnostics``,
  ``/robot_description`` and the stage go through message by message; the 250 Hz states
  (``/joint_states``, module states, wrench command, door estimate, the sim's truth) at their
  latest value once per view cycle (``rate``, :data:`DEFAULT_RATE` = 30 Hz): a viewer draws
  at 30-60 Hz and a person sees no more of an arm that opens a door in seconds; the bags keep
  every message at the control rate. The view node's ``rate`` parameter (``-p rate:=250.0``)
  forwards at the control rate, at a higher cost. The module states, the wrench command and the door
  estimate are subscribed only while a client subscribes to them (or to the arrow), as
  ``foxglove_bridge`` does; nothing is decoded or encoded for a channel no client subscribes to;
* ``/mrr/tf`` (foxglove.FrameTransforms) carries, once per cycle, the link transforms from the
  latest ``/joint_states``, ``world -> cart`` from the cart pose and ``world -> door``;
  ``/mrr/tf_static`` the URDF's fixed joints (with ``cart -> mrr_base``, see
  :mod:`mrr_bringup.frames`). The robot description, the static transforms and the stage are
  re-sent whenever a client subscribes to them (latched);
* ``/mrr/view/wrench_arrow``, ``/mrr/view/knob_force`` and ``/mrr/view/modes`` (the modes
  from the nodes' /diagnostics; see :mod:`mrr_bringup.foxglove_bridge`);
* services ``/mrr/<node>/set_mode`` (JSON) that call the nodes' own ``~/set_mode``.

Subscriptions are taken by the view's own cycle (:class:`mrr_ros_common.cycle_inputs.CycleInputs`),
not dispatched one by one by the executor: at the graph's 250 Hz that is what keeps the view's
cost low (``benchmarks/bench_view.py``). The server binds to ``host`` (127.0.0.1 by default).
"""

from __future__ import annotations

import contextlib
import importlib
import re
import threading
import time
from typing import Any

import foxglove
from foxglove import Capability, Channel, Schema, ServerListener
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from mrr_ros_common.node_main import spin_node
from mrr_ros_common.periodic import run_periodic
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from mrr_bringup import foxglove_bridge as fb
from mrr_bringup.exceptions import MrrError
from mrr_bringup.frames import (
    DescriptionError,
    LinkTransforms,
    Transform,
    door_transform,
)
from mrr_bringup.rosbag2_schema import DefinitionNotFound, MessageDefinitionSource
from mrr_ros_common import DIAGNOSTICS_QOS, LATCHED_RELIABLE, LATEST_BEST_EFFORT

#: Topics bridged: pattern, how ("all": every message, "latest": once per cycle, "latched"),
#: and whether the view subscribes only while a client does ("on demand", as foxglove_bridge
#: does); the others feed the transforms, the knob force or the mode table and are always taken.
BRIDGED: tuple[tuple[re.Pattern[str], str, bool], ...] = (
    (re.compile(r"^/joint_states$"), "latest", False),
    (re.compile(r"^/diagnostics$"), "all", False),
    (re.compile(r"^/robot_description$"), "latched", False),
    (re.compile(r"^/mrr/supervisor/stage$"), "latched", False),
    (re.compile(r"^/sim/(door|cart_pose)$"), "latest", False),
    (re.compile(r"^/mrr/[a-z_0-9]+/state$"), "latest", True),
    (re.compile(r"^/mrr/supervisor/(wrench_command|door_estimate)$"), "latest", True),
)
QOS = {
    "all": QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.BEST_EFFORT
    ),
    "latest": LATEST_BEST_EFFORT,
    "latched": LATCHED_RELIABLE,
}
#: The view's cycle, Hz: what it forwards of the 250 Hz states and how often the transforms go.
DEFAULT_RATE = 30.0
#: Diagnostics are published reliably, ten deep: take them all.
SERVICE_TIMEOUT = 3.0


def _message_class(type_name: str) -> Any:
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def _json_schema(name: str, schema: dict) -> foxglove.MessageSchema:
    """A JSON request or reply schema of a service."""
    return foxglove.MessageSchema(
        encoding="json",
        schema=Schema(name=name, encoding="jsonschema", data=fb.json_schema_bytes(schema)),
    )


class _Listener(ServerListener):
    """Counts the clients of every channel; notes new subscriptions for the latched re-send."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.subscribed: set[int] = set()  # subscribed to since the cycle last looked
        self.clients: dict[int, int] = {}  # channel id -> number of subscribed clients
        self.changed = False

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self.lock:
            self.subscribed.add(channel.id)
            self.clients[channel.id] = self.clients.get(channel.id, 0) + 1
            self.changed = True

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self.lock:
            self.clients[channel.id] = max(0, self.clients.get(channel.id, 0) - 1)
            self.changed = True


class _Bridged:
    """One bridged ROS topic: its channel, its subscription, what was last taken."""

    def __init__(
        self, topic: str, type_name: str, how: str, on_demand: bool, channel: Channel
    ) -> None:
        self.topic, self.type_name, self.how, self.channel = topic, type_name, how, channel
        self.on_demand = on_demand
        self.cls = _message_class(type_name)
        self.latest: bytes | None = None
        self.fresh = False
        self.subscription: Any = None


class ViewNode(Node):
    """The Foxglove server and its bridge (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("view")
        self.host = self._param("host", "127.0.0.1", "address the server binds to")
        self.port = int(self._param("port", 8765, "WebSocket port (0: any free one)"))
        rate = float(
            self._param("rate", DEFAULT_RATE, "view cycle, Hz (topics taken, latest forwarded)")
        )
        self._definitions = MessageDefinitionSource()
        self._bridged: dict[str, _Bridged] = {}
        self._by_channel: dict[int, _Bridged] = {}
        self._inputs = _cycle_inputs(self)
        self._links: LinkTransforms | None = None
        self._listener = _Listener()
        self._lock = threading.Lock()
        self._mode_table = fb.ModeTable()
        self._mode_clients: dict[str, Any] = {}
        self.tf = FrameTransformsChannel(fb.TF_TOPIC)
        self.tf_static = FrameTransformsChannel(fb.TF_STATIC_TOPIC)
        self.arrow = SceneUpdateChannel(fb.WRENCH_ARROW_TOPIC)
        self.knob = Channel(fb.KNOB_FORCE_TOPIC, schema=fb.KNOB_FORCE_SCHEMA)
        self.modes = Channel(fb.MODES_TOPIC, schema=fb.MODES_SCHEMA)
        try:
            self.server = foxglove.start_server(
                name="mrr",
                host=self.host,
                port=self.port,
                capabilities=[Capability.Services],
                supported_encodings=["json"],
                server_listener=self._listener,
            )
        except RuntimeError as exc:  # the SDK's FoxgloveError, e.g. "Address already in use"
            raise MrrError(f"cannot serve on {self.host}:{self.port}: {exc}") from exc
        self.get_logger().info(f"Foxglove WebSocket server on ws://{self.host}:{self.server.port}")
        self._client_group = ReentrantCallbackGroup()
        # the cycle runs on a thread of its own, not as an executor timer: a wake of rclpy's
        # executor costs more Python than the cycle's work (mrr_ros_common.cycle_inputs)
        self._cycle_lock = threading.Lock()
        self.create_timer(1.0, self._discover)
        self._discover()
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=run_periodic, args=(1.0 / rate, self._cycle, self._stop), daemon=True
        )
        self._thread.start()

    def _param(self, name: str, default: Any, description: str) -> Any:
        return self.declare_parameter(
            name, default, ParameterDescriptor(description=description, read_only=True)
        ).value

    # ---------------------------------------------------------------- discovery
    def _discover(self) -> None:
        """Bridge every new topic of :data:`BRIDGED`; add a set_mode service per module."""
        with self._cycle_lock:
            self._discover_locked()

    def _discover_locked(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._bridged or len(types) != 1:
                continue
            rule = next(((h, d) for pattern, h, d in BRIDGED if pattern.match(topic)), None)
            if rule is None:
                continue
            how, on_demand = rule
            try:
                encoding, text = self._definitions.full_text(types[0])
            except (DefinitionNotFound, ValueError) as exc:
                self.get_logger().warning(f"not bridging {topic}: {exc}")
                continue
            channel = Channel(
                topic,
                message_encoding="cdr",
                schema=Schema(name=types[0], encoding=encoding, data=text.encode("utf-8")),
            )
            entry = _Bridged(topic, types[0], how, on_demand, channel)
            self._bridged[topic] = entry
            self._by_channel[channel.id()] = entry
            if not on_demand:
                self._subscribe(entry)
            module = re.match(r"^/mrr/([a-z_0-9]+)/state$", topic)
            if module and module.group(1) != "supervisor":
                self._add_mode_service(module.group(1))

    def _subscribe(self, entry: _Bridged) -> None:
        qos = DIAGNOSTICS_QOS if entry.topic == "/diagnostics" else QOS[entry.how]
        entry.subscription = self._inputs.subscribe(
            entry.cls, entry.topic, lambda raw, e=entry: self._take(e, raw), qos, raw=True
        )

    def _follow_clients(self) -> None:
        """Subscribe the on-demand topics that clients want, drop those nobody wants."""
        with self._listener.lock:
            if not self._listener.changed:
                return
            self._listener.changed = False
            clients = dict(self._listener.clients)
        arrow_wanted = clients.get(self.arrow.id(), 0) > 0
        for entry in self._bridged.values():
            if not entry.on_demand:
                continue
            wanted = clients.get(entry.channel.id(), 0) > 0 or (
                arrow_wanted and entry.topic == "/mrr/supervisor/wrench_command"
            )
            if wanted and entry.subscription is None:
                self._subscribe(entry)
            elif not wanted and entry.subscription is not None:
                self._inputs.unsubscribe(entry.subscription)
                entry.subscription, entry.fresh = None, False

    def _add_mode_service(self, node: str) -> None:
        from mrr_msgs.srv import SetMode

        with self._lock:
            self._mode_table.add(node)
        client = self.create_client(
            SetMode, f"/mrr/{node}/set_mode", callback_group=self._client_group
        )
        self._mode_clients[node] = client
        schema = foxglove.ServiceSchema(
            "mrr_msgs/srv/SetMode",
            request=_json_schema("mrr_msgs/srv/SetMode_Request", fb.SET_MODE_REQUEST_SCHEMA),
            response=_json_schema("mrr_msgs/srv/SetMode_Response", fb.SET_MODE_RESPONSE_SCHEMA),
        )
        service = foxglove.Service(
            f"/mrr/{node}/set_mode",
            schema=schema,
            handler=lambda request, n=node: self._set_mode(n, request),
        )
        self.server.add_services([service])

    def _set_mode(self, node: str, request: Any) -> bytes:
        """A viewer's mode switch: call the node's own ~/set_mode and relay its reply."""
        from mrr_msgs.srv import SetMode

        try:
            mode, strategy, trend = fb.parse_set_mode(request.payload)
        except fb.RequestError as exc:
            return fb.set_mode_reply(False, str(exc))
        client = self._mode_clients[node]
        if not client.service_is_ready():
            return fb.set_mode_reply(False, f"/mrr/{node}/set_mode is not available")
        done = threading.Event()
        future = client.call_async(
            SetMode.Request(mode=mode, passive_strategy=strategy, motion_trend=trend)
        )
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(SERVICE_TIMEOUT):
            future.cancel()
            return fb.set_mode_reply(False, f"/mrr/{node}/set_mode did not answer in time")
        reply = future.result()
        return fb.set_mode_reply(reply.success, reply.message)

    # ---------------------------------------------------------------- the cycle
    def _take(self, entry: _Bridged, raw: bytes) -> None:
        if entry.how == "latest":
            entry.latest, entry.fresh = raw, True
            return
        now = time.time_ns()
        entry.channel.log(raw, log_time=now)
        entry.latest = raw
        if entry.topic == "/robot_description":
            self._load_description(deserialize_message(raw, entry.cls).data, now)
        elif entry.topic == "/diagnostics":
            msg = deserialize_message(raw, entry.cls)
            statuses = [(s.name, {kv.key: kv.value for kv in s.values}) for s in msg.status]
            with self._lock:
                changed = self._mode_table.take_diagnostics(statuses)
                if changed:
                    self.modes.log(self._mode_table.message(), log_time=now)

    def _load_description(self, urdf: str, now: int) -> None:
        try:
            self._links = LinkTransforms(urdf)
        except DescriptionError as exc:
            self.get_logger().error(f"robot description unusable, no transforms: {exc}")
            return
        self.tf_static.log(fb.frame_transforms(self._links.static(), now), log_time=now)

    def _cycle(self) -> None:
        with self._cycle_lock:
            self._cycle_locked()

    def _cycle_locked(self) -> None:
        self._follow_clients()
        self._inputs.take()
        now = time.time_ns()
        links = self._links
        tf_wanted = self.tf.has_sinks()
        frames: list[Transform] = []
        for entry in self._bridged.values():
            if not entry.fresh:
                continue
            entry.fresh = False
            if entry.channel.has_sinks():
                entry.channel.log(entry.latest, log_time=now)
            topic = entry.topic
            if topic == "/joint_states":
                if links is None or not tf_wanted:
                    continue
                msg = deserialize_message(entry.latest, entry.cls)
                # a malformed joint state: nothing to draw from it
                with contextlib.suppress(DescriptionError):
                    frames.extend(links.moving(links.positions_from(msg.name, msg.position)))
            elif topic == "/sim/cart_pose":
                if links is None or not tf_wanted:
                    continue
                pose = deserialize_message(entry.latest, entry.cls).pose
                p, o = pose.position, pose.orientation
                # not a pose: the cart frame stays where it was
                with contextlib.suppress(DescriptionError):
                    frames.append(links.base_transform((p.x, p.y, p.z), (o.x, o.y, o.z, o.w)))
            elif topic == "/sim/door":
                knob_wanted = self.knob.has_sinks()
                if not (tf_wanted or knob_wanted):
                    continue
                msg = deserialize_message(entry.latest, entry.cls)
                frames.append(door_transform(msg.angle))
                if knob_wanted:
                    f = msg.knob_wrench.force
                    stamp_s = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                    self.knob.log(fb.knob_force((f.x, f.y, f.z), stamp_s, msg.angle), log_time=now)
            elif topic == "/mrr/supervisor/wrench_command" and self.arrow.has_sinks():
                msg = deserialize_message(entry.latest, entry.cls)
                f = msg.wrench.force
                frame = msg.header.frame_id or "tool"
                self.arrow.log(fb.wrench_arrow((f.x, f.y, f.z), frame, now), log_time=now)
        if frames and tf_wanted:
            self.tf.log(fb.frame_transforms(frames, now), log_time=now)
        self._resend_latched(now)

    def _resend_latched(self, now: int) -> None:
        """Send the latched channels again to clients that subscribed since the last cycle."""
        with self._listener.lock:
            subscribed, self._listener.subscribed = self._listener.subscribed, set()
        for channel_id in subscribed:
            if channel_id == self.tf_static.id() and self._links is not None:
                self.tf_static.log(self._static_tf_message(now), log_time=now)
            elif channel_id == self.modes.id():
                with self._lock:
                    self.modes.log(self._mode_table.message(), log_time=now)
            entry = self._by_channel.get(channel_id)
            if entry is not None and entry.how == "latched" and entry.latest is not None:
                entry.channel.log(entry.latest, log_time=now)

    def _static_tf_message(self, now: int) -> Any:
        assert self._links is not None
        return fb.frame_transforms(self._links.static(), now)

    def close(self) -> None:
        """Stop the cycle, the server and the subscriptions."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.server.stop()
        self._inputs.destroy()


def _cycle_inputs(node: Node) -> Any:
    from mrr_ros_common.cycle_inputs import CycleInputs

    return CycleInputs(node)


def main(args: list[str] | None = None) -> None:
    """Run the view until SIGINT/SIGTERM."""
    spin_node(ViewNode, "view", MrrError, args=args, close=lambda node: node.close())


if __name__ == "__main__":
    main()
