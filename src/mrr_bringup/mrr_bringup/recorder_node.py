"""The recorder node: record topics into rosbag2-compatible MCAP bags (``ros2 bag record -s mcap``).

Thin wiring around :class:`mrr_bringup.recorder.BagWriter`. Topics (a list, a regex or all) are
re-resolved every ``discovery_period`` from the graph; each is subscribed with ``raw=True`` and a
QoS adapted to what its publishers offer, and the CDR bytes go into the bag as they are.

Services (``std_srvs/srv/Trigger``): ``~/start`` opens a new bag, ``~/stop`` finalises it (the node
keeps running), ``~/split`` continues in a new file of the same bag. Parameters: ``recording``
(the same start/stop), ``max_bag_size`` / ``max_bag_duration`` (automatic splits), and the
options below. SIGINT and SIGTERM finalise the bag.

Message time: the publisher's send time (DDS source timestamp) when the middleware gives it,
else the receive time; under ``use_sim_time`` the node's (sim) clock at reception. The send
time is also written as the MCAP publish time.

The hot path takes no executor wake per message. The recording subscriptions are
:class:`~mrr_ros_common.cycle_inputs.CycleInputs` (the executor leaves them out of its wait
set); every ``drain_period`` (wall clock) a timer takes every queued message of every
subscription (``take_message``, as the executor itself would) and writes them. rclpy's
single-threaded executor costs a wait-set rebuild in Python for each message it dispatches;
at the demo's ~2,500 messages a second that was most of the recorder's CPU. Under
``use_sim_time`` a message's reception time in sim time is the sim clock at the drain minus the
wall time it spent queued (exact at a real-time factor of 1, and within the drain period
otherwise).

**QoS and queues, chosen for no loss at what a user records** (the whole graph at 500 Hz
control, about 4,700 msgs/s on 14 topics; or one topic at 5,000 msgs/s with the default QoS):

* reliability follows the offers as rosbag2 does: reliable when every publisher offers it (the
  middleware then repeats what the transport dropped, from the publisher's own history), else
  best-effort (a reliable request would not match);
* keep-last ``queue_depth`` (:data:`DEFAULT_QUEUE_DEPTH`, 2,000) per subscription: the
  recorder may stall for 0.4 s at 5,000 msgs/s (4 s at 500 Hz) before a message is
  overwritten;
* batching: one drain every ``drain_period`` (20 ms: about 100 messages per wake at
  5,000 msgs/s), messages packed into 768 KiB chunks, each written with one system call, the
  open chunk at least every ``flush_period``.

``bench_recorder_no_loss.py`` checks both cases (0 lost).

**Loss is never silent.** Beyond that rate (or on a host that starves the recorder) messages
are lost, and counted per topic by :class:`~mrr_bringup.recording_loss.LossLedger`: the
subscription's message-lost events (polled), gaps in the publisher's sequence numbers (the
history overwritten before the drain took it) and write errors. The count goes to the log at
the end of each bag, to ``/diagnostics`` every second (``mrr_recorder: bag``, WARN on loss,
ERROR on write errors) and to metadata.yaml's ``custom_data`` (rewritten whenever the count
changes, so a SIGKILL keeps it; ``mrr bag-info`` shows it).
"""

from __future__ import annotations

import functools
import importlib
import signal
import time
from datetime import datetime
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mrr_ros_common.cycle_inputs import CycleInputs
from mrr_ros_common.executors import quiet_shutdown
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import QoSSubscriptionEventType, UnsupportedEventTypeError
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from std_srvs.srv import Trigger

from mrr_bringup.exceptions import MrrError
from mrr_bringup.recorder import DEFAULT_CHUNK_SIZE, BagError, BagWriter, TopicSelector
from mrr_bringup.recording_loss import LossLedger
from mrr_bringup.rosbag2_schema import QosProfile, adapt_request_to_offers
from mrr_ros_common import DIAGNOSTICS_QOS

#: Keep-last depth of every recording subscription: 0.4 s of a 5,000 msgs/s topic, 4 s of a
#: 500 Hz one, against a drain every 20 ms; what is not taken in time is counted (queue_overflow).
DEFAULT_QUEUE_DEPTH = 2000
_RELIABILITY = {
    "reliable": ReliabilityPolicy.RELIABLE,
    "best_effort": ReliabilityPolicy.BEST_EFFORT,
}
_DURABILITY = {
    "volatile": DurabilityPolicy.VOLATILE,
    "transient_local": DurabilityPolicy.TRANSIENT_LOCAL,
}


def qos_from_rclpy(profile: QoSProfile) -> QosProfile:
    """The rosbag2 form of an rclpy QoS profile (e.g. a publisher's offered QoS)."""
    return QosProfile(
        history=profile.history.name.lower(),
        depth=int(profile.depth),
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline_ns=int(profile.deadline.nanoseconds),
        lifespan_ns=int(profile.lifespan.nanoseconds),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_ns=int(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def default_bag_name() -> str:
    """rosbag2's default bag directory name, ``rosbag2_YYYY_MM_DD-HH_MM_SS``."""
    return datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


def _import_type(type_name: str) -> type:
    """The Python class of ``package/namespace/Name``.

    The hidden topics of an action carry types the action's module does not export by name:
    ``pkg/action/OpenDoor_FeedbackMessage`` is ``pkg.action.OpenDoor.Impl.FeedbackMessage``.
    """
    package, namespace, name = type_name.split("/")
    module = importlib.import_module(f"{package}.{namespace}")
    if namespace == "action" and not hasattr(module, name) and "_" in name:
        action, member = name.split("_", 1)
        return getattr(getattr(module, action).Impl, member)
    return getattr(module, name)


class RecorderNode(Node):
    """Records selected topics into MCAP bags; see the module docstring."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("recorder", **kwargs)

        def param(name: str, default: object, description: str, **extra: object) -> object:
            return self.declare_parameter(
                name, default, ParameterDescriptor(description=description, **extra)
            ).value

        self._output = str(
            param("output", "", "bag directory; empty: rosbag2_<date>-<time> in the cwd")
        )
        topics = list(
            param(
                "topics",
                Parameter.Type.STRING_ARRAY,
                "topic names to record",
                read_only=True,
                dynamic_typing=False,
            )
            or []
        )
        regex = str(param("regex", "", "record topics whose whole name matches", read_only=True))
        all_topics = bool(param("all", False, "record every topic", read_only=True))
        exclude = str(param("exclude_regex", "", "never record these topics", read_only=True))
        hidden = bool(param("include_hidden", False, "record hidden topics too", read_only=True))
        self._chunk_size = int(
            param("chunk_size", DEFAULT_CHUNK_SIZE, "MCAP chunk size, bytes", read_only=True)
        )
        self._compression = str(
            param("compression", "none", "chunk compression: none, lz4, zstd", read_only=True)
        )
        flush_period = float(
            param(
                "flush_period",
                1.0,
                "write the open chunk at least this often, s (bounds the loss on SIGKILL)",
                read_only=True,
            )
        )
        self._depth = int(
            param(
                "queue_depth",
                DEFAULT_QUEUE_DEPTH,
                "subscription history depth (keep-last), messages",
                read_only=True,
            )
        )
        drain_period = float(
            param(
                "drain_period",
                0.02,
                "take and write queued messages this often (wall clock), s",
                read_only=True,
            )
        )
        discovery_period = float(
            param("discovery_period", 0.2, "topic re-resolution period, s", read_only=True)
        )
        self._max_bytes = int(param("max_bag_size", 0, "split at this file size, bytes; 0 off"))
        self._max_duration = float(
            param("max_bag_duration", 0.0, "split at this file duration, s; 0 off")
        )
        timestamp = str(
            param("timestamp", "send", "message time: send (publisher) or receive", read_only=True)
        )
        recording = bool(param("recording", True, "true: recording; set false to stop"))
        self._add_frames = bool(
            param(
                "add_frames",
                False,
                "add /mrr/tf and /mrr/tf_static (foxglove.FrameTransforms) to each bag when it "
                "closes, from its /joint_states, /sim/cart_pose, /sim/door, /robot_description",
                read_only=True,
            )
        )
        if timestamp not in ("send", "receive"):
            raise MrrError(f"parameter timestamp must be 'send' or 'receive', not '{timestamp}'")
        self._use_send_time = timestamp == "send"
        self._selector = TopicSelector(
            topics=tuple(topics),
            regex=regex,
            all_topics=all_topics,
            exclude_regex=exclude,
            include_hidden=hidden,
        )
        self._subscribed: dict[str, tuple[str, list[QosProfile], str]] = {}
        self._raw_subs: dict[str, object] = {}
        # The recording subscriptions are taken by _drain, not dispatched by the executor.
        self._inputs = CycleInputs(self)
        self._ignored: set[str] = set()
        self._clock = self.get_clock()
        self._writer: BagWriter | None = None
        self._bag_count = 0
        self.dropped_while_stopped = 0
        # Loss accounting of the open bag (recording_loss): the subscriptions' message-lost
        # events are polled (their handles are in no wait set: nothing to dispatch), cumulative
        # per subscription; a bag counts from its start.
        self._ledger = LossLedger(self._missed_now)
        self._lost_events: dict[str, object] = {}
        self._lost_total: dict[str, int] = {}
        self._lost_base: dict[str, int] = {}
        self._publisher_counts: dict[str, int] = {}
        self._lost_in_metadata = 0
        self._sim_queued_offset: int | None = None
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)

        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_service(Trigger, "~/start", self._srv_start)
        self.create_service(Trigger, "~/stop", self._srv_stop)
        self.create_service(Trigger, "~/split", self._srv_split)
        self.create_timer(discovery_period, self._discover)
        self.create_timer(flush_period, self._flush)
        self.create_timer(1.0, self._publish_diagnostics)
        self.create_timer(drain_period, self._drain, clock=Clock(clock_type=ClockType.STEADY_TIME))
        if recording:
            self._start()

    # -- recording ------------------------------------------------------------------------------

    def _next_bag_dir(self) -> Path:
        base = Path(self._output) if self._output else Path(default_bag_name())
        candidate = base
        n = 1
        while candidate.exists() and any(candidate.iterdir()):
            n += 1
            candidate = base.with_name(f"{base.name}_{n}")
        return candidate

    def _start(self) -> str:
        if self._writer is not None:
            return f"already recording to {self._writer.bag_dir}"
        bag_dir = self._next_bag_dir()
        self._writer = BagWriter(
            bag_dir,
            chunk_size=self._chunk_size,
            compression=self._compression,
            max_file_bytes=self._max_bytes,
            max_file_duration_ns=int(self._max_duration * 1e9),
        )
        self._ledger = LossLedger(self._missed_now)
        self._lost_in_metadata = 0
        self._poll_lost()
        for name, (type_name, offers, type_hash) in self._subscribed.items():
            self._writer.add_topic(name, type_name, offers, type_hash)
            self._count_topic(name)
        self._bag_count += 1
        self.get_logger().info(f"recording to {bag_dir}")
        return f"recording to {bag_dir}"

    def _stop(self) -> str:
        if self._writer is None:
            return "not recording"
        writer = self._writer
        try:
            self._drain()  # what is queued now belongs to this bag
        except RuntimeError as exc:  # rclpy's RCLError: the subscriptions are gone
            self._report(f"could not take the last queued messages: {exc}", level="error")
        self._update_loss(writer)
        try:
            meta = writer.close()
        except OSError as exc:
            self._report(f"cannot finish the bag: {exc}", level="error")
            meta = writer.metadata()
        self._writer = None
        self._update_loss(writer, force=True)
        lost = self._ledger.lost
        text = f"bag {writer.bag_dir} closed: {meta.message_count} messages; "
        if lost:
            text += f"LOST {lost}: " + "; ".join(self._ledger.summary_lines())
        else:
            text += "nothing lost"
        self._report(text, level="warning" if lost else "info")
        if self._add_frames:
            text += "; " + self._frames_into(writer.bag_dir)
        return text

    def _frames_into(self, bag_dir: Path) -> str:
        """The link transforms into the closed bag (:mod:`mrr_bringup.bag_frames`)."""
        from mrr_bringup.bag_frames import add_frames_to_bag

        try:
            done = add_frames_to_bag(Path(bag_dir))
        except (BagError, OSError) as exc:
            text = f"no transforms added to {bag_dir}: {exc}"
            self._report(text, level="warning")
            return text
        parts = [
            f"{d.path.name}: {d.skipped or f'{d.moving} transform messages added'}" for d in done
        ]
        text = "transforms: " + "; ".join(parts)
        self._report(text)
        return text

    def _report(self, text: str, *, level: str = "info") -> None:
        """Log a line (``info``, ``warning``, ``error``), also while shutting down on a signal."""
        if self.context.ok():
            getattr(self.get_logger(), level)(text)
        else:
            print(f"[recorder] {text}", flush=True)

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            try:
                if p.name == "recording" and p.value:
                    self._start()
                elif p.name == "recording":
                    self._stop()
                elif p.name == "max_bag_size":
                    if p.value < 0:
                        return SetParametersResult(successful=False, reason="must be >= 0")
                    self._max_bytes = int(p.value)
                    if self._writer:
                        self._writer.max_file_bytes = self._max_bytes
                elif p.name == "max_bag_duration":
                    if p.value < 0:
                        return SetParametersResult(successful=False, reason="must be >= 0")
                    self._max_duration = float(p.value)
                    if self._writer:
                        self._writer.max_file_duration_ns = int(self._max_duration * 1e9)
            except (BagError, OSError) as exc:
                self.get_logger().error(str(exc))
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _set_recording(self, value: bool) -> Trigger.Response:
        result = self.set_parameters([Parameter("recording", value=value)])[0]
        response = Trigger.Response(success=result.successful)
        if result.successful:
            writer = self._writer
            response.message = f"recording to {writer.bag_dir}" if writer else "stopped"
        else:
            response.message = result.reason
        return response

    def _srv_start(self, _req: Trigger.Request, _res: Trigger.Response) -> Trigger.Response:
        return self._set_recording(True)

    def _srv_stop(self, _req: Trigger.Request, _res: Trigger.Response) -> Trigger.Response:
        return self._set_recording(False)

    def _srv_split(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        if self._writer is None:
            res.success, res.message = False, "not recording"
            return res
        try:
            path = self._writer.split()
        except (BagError, OSError) as exc:
            res.success, res.message = False, str(exc)
            return res
        res.success, res.message = True, f"now writing {path}"
        return res

    # -- topics ---------------------------------------------------------------------------------

    def _discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self._raw_subs or name in self._ignored:
                continue
            if not self._selector.matches(name):
                continue
            if len(types) != 1:
                self.get_logger().warning(f"not recording {name}: several types {types}")
                self._ignored.add(name)
                continue
            publishers = self.get_publishers_info_by_topic(name)
            if not publishers:
                continue  # subscribe once someone offers: the QoS follows the offers
            type_name = types[0]
            try:
                msg_type = _import_type(type_name)
            except (ImportError, AttributeError, ValueError):
                self.get_logger().warning(f"not recording {name}: type {type_name} not installed")
                self._ignored.add(name)
                continue
            offers = [qos_from_rclpy(p.qos_profile) for p in publishers]
            type_hash = str(publishers[0].topic_type_hash)
            request = adapt_request_to_offers(offers, self._depth)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=request.depth,
                reliability=_RELIABILITY[request.reliability],
                durability=_DURABILITY[request.durability],
            )
            try:
                if self._writer is not None:
                    self._writer.add_topic(name, type_name, offers, type_hash)
            except MrrError as exc:
                self.get_logger().error(f"not recording {name}: {exc}")
                self._ignored.add(name)
                continue
            self._subscribed[name] = (type_name, offers, type_hash)
            sub = self._inputs.subscribe(
                msg_type,
                name,
                functools.partial(self._on_message, name),
                qos,
                raw=True,
                with_info=True,
            )
            self._raw_subs[name] = sub
            self._lost_events[name] = _message_lost_handle(sub)
            self._publisher_counts[name] = sub.get_publisher_count()
            self._count_topic(name)
            self.get_logger().info(
                f"recording {name} [{type_name}] ({request.reliability}, depth {request.depth})"
            )

    def _count_topic(self, name: str) -> None:
        """Open the topic's account in the current bag's ledger."""
        self._ledger.topic(name)
        self._ledger.set_publisher_count(name, self._publisher_counts.get(name, 1))
        self._lost_base[name] = self._lost_total.get(name, 0)

    def _missed_now(self, name: str) -> int:
        """The topic's message-lost total since the bag started (polled now)."""
        handle = self._lost_events.get(name)
        if handle is not None:
            with handle:
                self._lost_total[name] = int(handle.take_event().total_count)
        return self._lost_total.get(name, 0) - self._lost_base.get(name, 0)

    def _drain(self) -> None:
        """Take every queued message of every recorded topic and write it (the hot path)."""
        if self._clock.ros_time_is_active:
            # sim time of reception = sim clock now - wall time queued (see the module docstring)
            self._sim_queued_offset = self._clock.now().nanoseconds - time.time_ns()
        else:
            self._sim_queued_offset = None
        for name, sub in self._raw_subs.items():
            self._take(name, sub)

    def _take(self, name: str, sub: object) -> None:
        """Take and write one subscription's queue, as ``CycleInputs.take`` would.

        Its sequence gaps hold only if its matched publishers stayed the same: a publisher that
        matched during the take may have interleaved its own sequence, and the gaps counted in
        this take are then undone.
        """
        before = sub.get_publisher_count()  # type: ignore[attr-defined]
        if before != self._publisher_counts.get(name):
            self._publisher_counts[name] = before
            self._ledger.set_publisher_count(name, before)
        mark = self._ledger.mark(name)
        handle, msg_type = sub.handle, sub.msg_type  # type: ignore[attr-defined]
        taken = 0
        while True:
            with handle:
                message = handle.take_message(msg_type, True)
            if message is None:
                break
            self._on_message(name, message[0], message[1])
            taken += 1
        if taken and sub.get_publisher_count() != before:  # type: ignore[attr-defined]
            self._ledger.rollback(name, mark)

    def _on_message(self, topic: str, data: bytes, info: dict) -> None:
        writer = self._writer
        if writer is None:
            self.dropped_while_stopped += 1
            return
        sequence = info.get("publication_sequence_number") or 0
        self._ledger.received(topic, sequence)
        send = info.get("source_timestamp") or 0
        received = info.get("received_timestamp") or time.time_ns()
        if self._sim_queued_offset is not None:
            stamp = max(0, received + self._sim_queued_offset)
        else:
            stamp = send if (send and self._use_send_time) else received
        try:
            writer.write(topic, data, stamp, send or stamp, sequence)
        except BagError as exc:
            self._ledger.write_failed(topic)
            self.get_logger().error(f"lost a message on {topic}: {exc}", throttle_duration_sec=1.0)
        except OSError as exc:  # a chunk was not written: writer.unwritten() counts it
            self.get_logger().error(f"cannot write the bag: {exc}", throttle_duration_sec=1.0)

    def _poll_lost(self) -> None:
        """Read every subscription's message-lost total (rclpy's message-lost event)."""
        for name in self._lost_events:
            self._missed_now(name)

    def _update_loss(self, writer: BagWriter, *, force: bool = False) -> None:
        """Bring the ledger up to date; rewrite metadata.yaml's loss report if it changed."""
        for name, count in writer.unwritten().items():
            self._ledger.topic(name).write_errors = count
        lost = self._ledger.lost
        writer.custom_data.update(self._ledger.custom_data())
        if force or lost != self._lost_in_metadata:
            self._lost_in_metadata = lost
            try:
                writer.write_metadata()
            except OSError as exc:
                self.get_logger().error(f"cannot write metadata.yaml: {exc}")

    def _flush(self) -> None:
        writer = self._writer
        if writer is None:
            return
        try:
            writer.flush()
        except OSError as exc:
            self.get_logger().error(f"cannot write the bag: {exc}", throttle_duration_sec=1.0)
        self._update_loss(writer)

    def _publish_diagnostics(self) -> None:
        """/diagnostics: the open bag's counts and losses (WARN on loss, ERROR on write errors)."""
        writer = self._writer
        status = DiagnosticStatus(name="mrr_recorder: bag", hardware_id="recorder")
        values = {"recording": str(writer is not None)}
        if writer is None:
            status.level, status.message = DiagnosticStatus.OK, "stopped"
        else:
            self._update_loss(writer)
            accounts = list(self._ledger.accounts())
            lost = sum(a.lost for _, a in accounts)
            write_errors = sum(a.write_errors for _, a in accounts)
            status.level = (
                DiagnosticStatus.ERROR
                if write_errors
                else DiagnosticStatus.WARN
                if lost
                else DiagnosticStatus.OK
            )
            status.message = f"lost {lost} messages" if lost else "recording, nothing lost"
            values.update(
                bag=str(writer.bag_dir),
                messages=str(writer.message_count),
                lost=str(lost),
                missed=str(sum(a.missed for _, a in accounts)),
                queue_overflow=str(sum(a.queue_overflow for _, a in accounts)),
                write_errors=str(write_errors),
            )
            for name, account in accounts:
                if account.lost:
                    values[f"lost {name}"] = str(account.lost)
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._clock.now().to_msg()
        self._diagnostics.publish(array)

    def destroy_node(self) -> None:
        """Finalise the open bag, then destroy the node."""
        self._stop()
        for handle in self._lost_events.values():
            if handle is not None:
                handle.destroy_when_not_in_use()
        self._lost_events = {}
        self._inputs.destroy()
        super().destroy_node()


def _message_lost_handle(subscription: object) -> object | None:
    """The subscription's message-lost event handle, for polling (None if the rmw has none).

    rclpy's ``SubscriptionEventCallbacks`` would put the event into the subscription's callback
    group, which for the recording subscriptions never runs (they are read by the drain), so the
    handle is made directly and polled with ``take_event`` (its ``total_count``).
    """
    handle = subscription.handle  # type: ignore[attr-defined]
    try:
        with handle:
            return _rclpy.EventHandle(
                handle, QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST
            )
    except UnsupportedEventTypeError:
        return None


def _signal_seen(signum: int, frame: object) -> None:
    """SIGINT/SIGTERM: raise nothing (see :func:`main`).

    rclpy's own handler shuts the context down, the executor ends the spin, and the bag is
    finalised on the way out.
    """
    del signum, frame


def main(args: list[str] | None = None) -> None:
    """Run the recorder until SIGINT/SIGTERM; the bag is finalised on the way out."""
    # Python's default SIGINT handler raises KeyboardInterrupt wherever the main thread is; in
    # the middle of the MCAP writer closing a chunk, the bag was then finalised half-updated (a
    # chunk index pointing at no chunk: unreadable; seen once this stop, in a 250 Hz demo). With a
    # handler that raises nothing, installed before rclpy chains its own to it, the spin ends
    # between two callbacks instead.
    signal.signal(signal.SIGINT, _signal_seen)
    signal.signal(signal.SIGTERM, _signal_seen)
    rclpy.init(args=args)
    try:
        node = RecorderNode()
    except MrrError as exc:
        print(f"recorder: {exc}", flush=True)
        rclpy.try_shutdown()
        raise SystemExit(2) from None
    try:
        with quiet_shutdown():
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
