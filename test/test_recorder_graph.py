"""The recorder executable in a live graph: exact field values, no loss, services, signals.

Starts ``mrr_bringup recorder`` as a real process (resolved like ``ros2 run``), publishes standard
and mrr_msgs messages from this process, and reads the bag back with rosbags and mcap_ros2.
"""

from __future__ import annotations

import os
import random
import signal
import time
from pathlib import Path

import pytest
import rclpy
from geometry_msgs.msg import WrenchStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from mrr_bringup.recorder import bag_files, is_finalised, recover_bag
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from mrr_msgs.msg import DoorState, ModuleState

pytestmark = pytest.mark.graph

TOPICS = {
    "/joint_states": JointState,
    "/mrr/shoulder/state": ModuleState,
    "/mrr/elbow/state": ModuleState,
    "/sim/door": DoorState,
    "/mrr/supervisor/wrench_command": WrenchStamped,
    "/chatter": String,
}
RELIABLE = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)


def _message(cls: type, rng: random.Random, i: int):
    msg = cls()
    if cls is JointState:
        msg.header.stamp.sec = i
        msg.name = ["waist", "shoulder", "elbow", "pitch", "yaw", "roll"]
        msg.position = [rng.uniform(-3, 3) for _ in range(6)]
        msg.effort = [rng.uniform(-40, 40) for _ in range(6)]
    elif cls is ModuleState:
        msg.module = "shoulder"
        msg.mode = rng.choice([ModuleState.MODE_POSITION, ModuleState.MODE_PASSIVE])
        msg.position, msg.torque = rng.uniform(-2, 2), rng.gauss(0, 10)
        msg.status = ModuleState.STATUS_HOMED
        msg.fault_message = f"fault {i} ✓" if i % 5 == 0 else ""
    elif cls is DoorState:
        msg.angle = rng.uniform(0, 1.2)
        msg.knob_wrench.force.y = rng.uniform(15, 30)
    elif cls is WrenchStamped:
        msg.header.frame_id = "tool"
        msg.wrench.force.y = rng.uniform(15, 30)
    else:
        msg.data = f"chatter {i}"
    return msg


class _Graph:
    """An rclpy context of its own with one node that publishes and calls services."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node("recorder_test_peer", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.pubs = {t: self.node.create_publisher(c, t, RELIABLE) for t, c in TOPICS.items()}

    def wait_for_recorder(self, topics, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(self.pubs[t].get_subscription_count() > 0 for t in topics):
                time.sleep(0.5)  # let reliable matching finish both ways
                return
            self.executor.spin_once(timeout_sec=0.1)
        raise AssertionError(f"recorder did not subscribe to {topics} in {timeout} s")

    def spin_for(self, seconds: float) -> None:
        """Serve this node's subscriptions for ``seconds``."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=max(0.0, min(0.1, deadline - time.monotonic())))

    def call(self, service: str, timeout: float = 10.0) -> Trigger.Response:
        client = self.node.create_client(Trigger, service)
        assert client.wait_for_service(timeout_sec=timeout), service
        future = client.call_async(Trigger.Request())
        self.executor.spin_until_future_complete(future, timeout_sec=timeout)
        assert future.done(), f"{service} did not answer"
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def graph():
    g = _Graph()
    try:
        yield g
    finally:
        g.close()


def _read_back(bag: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    with AnyReader([bag]) as reader:
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)  # every message decodes
            out.setdefault(conn.topic, []).append(bytes(raw))
    return out


def _start_recorder(process_group, bag: Path, topics: str, **params: object):
    """The recorder executable writing ``bag``, recording ``topics``, with these parameters."""
    args = ["-p", f"output:={bag}", "-p", f"topics:={topics}"]
    for name, value in params.items():
        args += ["-p", f"{name}:={value}"]
    return process_group.start("mrr_bringup", "recorder", "--ros-args", *args)


def _wait_exit(proc, timeout: float = 20.0) -> int:
    return proc.popen.wait(timeout=timeout)


def test_every_message_recorded_with_identical_fields(process_group, graph, tmp_path: Path):
    bag = tmp_path / "run"
    rec = process_group.start(
        "mrr_bringup",
        "recorder",
        "--ros-args",
        "-p",
        f"output:={bag}",
        "-p",
        "topics:=['/joint_states', '/sim/door', '/mrr/supervisor/wrench_command', '/chatter']",
        "-p",
        "regex:=/mrr/[a-z]+/state",
    )
    graph.wait_for_recorder(list(TOPICS))
    rng = random.Random(8)
    sent: dict[str, list] = {t: [] for t in TOPICS}
    rate_hz, seconds = 100.0, 3.0  # per topic: 600 messages/s in all
    for i in range(int(rate_hz * seconds)):
        for topic, cls in TOPICS.items():
            msg = _message(cls, rng, i)
            graph.pubs[topic].publish(msg)
            sent[topic].append(msg)
        time.sleep(1.0 / rate_hz)
    time.sleep(1.5)
    os.killpg(rec.popen.pid, signal.SIGINT)
    assert _wait_exit(rec) == 0, rec.output()
    assert all(is_finalised(p) for p in bag_files(bag))
    got = _read_back(bag)
    # no loss, same order, and the bytes decode to messages equal to the published ones
    # (the wire CDR may carry trailing alignment padding, so bytes are not compared)
    for topic, msgs in sent.items():
        assert len(got.get(topic, [])) == len(msgs), topic
        assert [deserialize_message(b, TOPICS[topic]) for b in got[topic]] == msgs, topic
    # mcap_ros2 decodes the same values as the publisher sent (fields compared one by one)
    (path,) = bag_files(bag)
    with path.open("rb") as f:
        decoded = [
            (c.topic, d)
            for _s, c, _m, d in make_reader(
                f, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages(topics=["/mrr/shoulder/state", "/joint_states"])
        ]
    states = [d for t, d in decoded if t == "/mrr/shoulder/state"]
    for ours, sent_msg in zip(states, sent["/mrr/shoulder/state"], strict=True):
        assert (ours.mode, ours.position, ours.torque, ours.fault_message) == (
            sent_msg.mode,
            sent_msg.position,
            sent_msg.torque,
            sent_msg.fault_message,
        )
    joints = [d for t, d in decoded if t == "/joint_states"]
    assert [list(j.position) for j in joints] == [list(m.position) for m in sent["/joint_states"]]


def test_services_split_stop_start_and_sigterm(process_group, graph, tmp_path: Path):
    bag = tmp_path / "svc"
    rec = process_group.start(
        "mrr_bringup", "recorder", "--ros-args", "-p", f"output:={bag}", "-p", "all:=true"
    )
    graph.wait_for_recorder(["/chatter"])

    def burst(n: int) -> None:
        for i in range(n):
            graph.pubs["/chatter"].publish(String(data=f"x{i}"))
            time.sleep(0.005)
        time.sleep(0.5)

    burst(50)
    assert graph.call("/recorder/split").success
    burst(50)
    stop = graph.call("/recorder/stop")
    assert stop.success, stop.message
    burst(20)  # not recorded
    start = graph.call("/recorder/start")
    assert start.success and "svc_2" in start.message
    burst(30)
    os.killpg(rec.popen.pid, signal.SIGTERM)
    assert _wait_exit(rec) == 0, rec.output()
    first, second = bag, bag.with_name("svc_2")
    assert [p.name for p in bag_files(first)] == ["svc_0.mcap", "svc_1.mcap"]
    assert all(is_finalised(p) for p in [*bag_files(first), *bag_files(second)])
    assert len(_read_back(first)["/chatter"]) == 100
    assert len(_read_back(second)["/chatter"]) == 30


def test_sigkill_loses_at_most_one_flush_period(process_group, graph, tmp_path: Path):
    bag = tmp_path / "crash"
    flush_period = 0.5
    rec = _start_recorder(process_group, bag, "['/chatter']", flush_period=flush_period)
    graph.wait_for_recorder(["/chatter"])
    rate_hz, published = 200.0, 0
    t_end = time.monotonic() + 3.0
    while time.monotonic() < t_end:
        graph.pubs["/chatter"].publish(String(data=f"c{published}"))
        published += 1
        time.sleep(1.0 / rate_hz)
    os.killpg(rec.popen.pid, signal.SIGKILL)
    rec.popen.wait(timeout=10)
    assert not (bag / "metadata.yaml").exists() or not all(is_finalised(p) for p in bag_files(bag))
    reports, meta = recover_bag(bag)
    survived = meta.message_count
    with AnyReader([bag]) as reader:
        texts = [reader.deserialize(raw, c.msgtype).data for c, _t, raw in reader.messages()]
    assert texts == [f"c{i}" for i in range(survived)]  # a prefix, nothing garbled
    lost = published - survived
    # bound: one flush period of messages (+1 s for a loaded 2-core machine's scheduling)
    print(f"SIGKILL: published {published}, recovered {survived}, lost {lost}")
    assert 0 <= lost <= rate_hz * (flush_period + 1.0)
    assert survived > 0 and reports


def test_an_overrun_recorder_counts_its_loss_in_metadata_and_bag_info(
    process_group, graph, tmp_path: Path, capsys
):
    """A recorder that drains once a second into a 5-deep queue, fed 300 messages at once."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from mrr_bringup.cli import main as mrr_main
    from mrr_bringup.recording_loss import LOST_KEY, loss_from_custom_data
    from rosbags.rosbag2 import Reader as Rosbag2Reader

    bag = tmp_path / "overrun"
    statuses: list[DiagnosticStatus] = []
    graph.node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda a: statuses.extend(s for s in a.status if s.name == "mrr_recorder: bag"),
        10,
    )
    rec = _start_recorder(process_group, bag, "['/chatter']", queue_depth=5, drain_period=1.0)
    graph.wait_for_recorder(["/chatter"])
    published = 0

    def send(n: int) -> None:
        nonlocal published
        for _ in range(n):
            graph.pubs["/chatter"].publish(String(data=f"o{published}"))
            published += 1

    send(1)  # the publisher's first message, taken alone: the sequence count starts from it
    graph.spin_for(2.5)
    send(300)  # far more than 5 within one drain period
    graph.spin_for(2.5)
    send(3)
    graph.spin_for(2.5)
    os.killpg(rec.popen.pid, signal.SIGINT)
    assert _wait_exit(rec) == 0, rec.output()
    got = _read_back(bag)["/chatter"]  # every recorded message decodes (rosbags)
    recorded = len(got)
    assert 1 + 3 <= recorded <= 1 + 5 + 3 + 5, recorded
    lost = published - recorded
    # metadata.yaml: rosbags reads the custom_data, and it adds up exactly
    with Rosbag2Reader(bag) as reader:
        custom = reader.storage.metadata.custom
        assert reader.message_count == recorded
    assert custom[LOST_KEY] == str(lost)
    (account,) = loss_from_custom_data(custom).values()
    assert (account.received, account.lost, account.queue_overflow) == (recorded, lost, lost)
    # /diagnostics said so while recording, the closing log line and `mrr bag-info` after
    assert statuses and statuses[0].level == DiagnosticStatus.OK, statuses[:1]
    last = statuses[-1]
    assert last.level == DiagnosticStatus.WARN and f"lost {lost}" in last.message
    assert {v.key: v.value for v in last.values}["lost /chatter"] == str(lost)
    assert f"LOST {lost}" in rec.output()
    assert mrr_main(["bag-info", str(bag)]) == 0
    text = capsys.readouterr().out
    assert f"Lost:              {lost} messages" in text
    assert f"{lost:>8} lost: missed 0, queue overflow {lost}, write errors 0" in text


def test_mrr_record_bags_carry_decodable_transforms(tmp_path: Path):
    """`mrr record` adds /mrr/tf and /mrr/tf_static when it closes, as the demo's bags have."""
    import math
    import subprocess

    import mrr_description
    from geometry_msgs.msg import PoseStamped
    from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoder
    from mrr_bringup.rosbag2_schema import BagMetadata
    from rclpy.qos import DurabilityPolicy

    root = Path(__file__).resolve().parent.parent
    bag = tmp_path / "recorded"
    log = (tmp_path / "record.log").open("w")
    topics = ["/robot_description", "/joint_states", "/sim/cart_pose", "/sim/door"]
    proc = subprocess.Popen(
        [str(root / "mrr"), "record", "-o", str(bag), *topics],
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
        env=dict(os.environ, MRR_SKIP_SETUP="1"),
    )  # fmt: skip
    context = Context()
    rclpy.init(context=context)
    node = Node("record_frames_peer", context=context)
    try:
        arm = mrr_description.get_assembly("thesis_arm")
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        pubs = {
            "/robot_description": node.create_publisher(String, "/robot_description", latched),
            "/joint_states": node.create_publisher(JointState, "/joint_states", RELIABLE),
            "/sim/cart_pose": node.create_publisher(PoseStamped, "/sim/cart_pose", RELIABLE),
            "/sim/door": node.create_publisher(DoorState, "/sim/door", RELIABLE),
        }
        pubs["/robot_description"].publish(String(data=arm.urdf()))
        deadline = time.monotonic() + 30.0
        while not all(p.get_subscription_count() for p in pubs.values()):
            assert time.monotonic() < deadline and proc.poll() is None, (
                tmp_path / "record.log"
            ).read_text()
            time.sleep(0.1)
        time.sleep(0.5)
        names = list(arm.joint_names)
        for i in range(100):  # 1 s at 100 Hz
            joints = JointState(name=names, position=[0.01 * i] * len(names))
            cart = PoseStamped()
            cart.header.frame_id = "world"
            cart.pose.position.x = 0.002 * i
            cart.pose.orientation.z, cart.pose.orientation.w = math.sin(0.1), math.cos(0.1)
            door = DoorState(angle=0.001 * i)
            pubs["/joint_states"].publish(joints)
            pubs["/sim/cart_pose"].publish(cart)
            pubs["/sim/door"].publish(door)
            time.sleep(0.01)
        time.sleep(1.0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
        code = proc.wait(timeout=60)
        log.close()
    output = (tmp_path / "record.log").read_text()
    assert code == 0, output
    assert "transform messages added" in output, output
    (path,) = bag_files(bag)
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[ProtobufDecoder(), DecoderFactory()])
        summary = reader.get_summary()
        counts = {
            c.topic: summary.statistics.channel_message_counts.get(i, 0)
            for i, c in summary.channels.items()
        }
        assert counts["/joint_states"] == counts["/sim/cart_pose"] == 100
        assert counts["/mrr/tf"] == 300 and counts["/mrr/tf_static"] == 1
        pairs = {"/mrr/tf": set(), "/mrr/tf_static": set()}
        for _s, channel, _m, msg in reader.iter_decoded_messages(
            topics=["/mrr/tf", "/mrr/tf_static"]
        ):
            pairs[channel.topic] |= {(t.parent_frame_id, t.child_frame_id) for t in msg.transforms}
    # the cart is the mobile base: world -> cart -> mrr_base
    assert {("world", "cart"), ("world", "door"), ("cart", "waist_link")} <= pairs["/mrr/tf"]
    assert ("cart", "mrr_base") in pairs["/mrr/tf_static"]
    assert ("mrr_base", "cart") not in pairs["/mrr/tf_static"]
    # metadata.yaml was rebuilt with the new channels
    meta = BagMetadata.from_yaml((bag / "metadata.yaml").read_text())
    assert {t.name for t in meta.topics} >= {"/mrr/tf", "/mrr/tf_static", *topics}
