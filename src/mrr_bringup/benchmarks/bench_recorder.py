"""Recorder throughput against the rosbags writer and mcap_ros2's writer, on the same messages.

Prints one JSON object. Run inside the workspace environment:

    ./mrr exec -- python src/mrr_bringup/benchmarks/bench_recorder.py [--messages N] [--live S]

* ``bag_writer``: the recorder's hot path (mrr_bringup.recorder.BagWriter) writing the CDR bytes.
* ``rosbags_writer``: rosbags' rosbag2 Writer (MCAP storage) writing the same CDR bytes.
* ``mcap_ros2_writer``: mcap_ros2's Writer serializing the same messages from decoded objects.
* ``live_recorder``: the recorder executable in a live graph, a publisher sending as fast as
  reliable QoS allows for ``--live`` s; recorded msgs/s, MB/s and the recorder's CPU share.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap_ros2.decoder import DecoderFactory
from mrr_bringup.recorder import BagWriter
from mrr_bringup.rosbag2_schema import MessageDefinitionSource, QosProfile
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from mrr_msgs.msg import ModuleState

TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/mrr/shoulder/state": "mrr_msgs/msg/ModuleState",
}


def _messages(n: int) -> list[tuple[str, bytes]]:
    rng = random.Random(1)
    out = []
    for i in range(n):
        if i % 2:
            m = JointState(name=["waist", "shoulder", "elbow", "pitch", "yaw", "roll"])
            m.position = [rng.uniform(-3, 3) for _ in range(6)]
            m.velocity = [rng.uniform(-1, 1) for _ in range(6)]
            m.effort = [rng.uniform(-9, 9) for _ in range(6)]
            out.append(("/joint_states", serialize_message(m)))
        else:
            s = ModuleState(module="shoulder", mode=3, position=rng.random(), torque=rng.random())
            out.append(("/mrr/shoulder/state", serialize_message(s)))
    return out


def _result(n: int, nbytes: int, wall: float, cpu: float) -> dict:
    return {
        "messages": n,
        "msgs_per_s": round(n / wall),
        "MB_per_s": round(nbytes / wall / 1e6, 2),
        "cpu_s": round(cpu, 3),
        "cpu_per_msg_us": round(cpu / n * 1e6, 2),
    }


def bench_bag_writer(msgs, tmp: Path) -> dict:
    """The recorder's BagWriter on the CDR bytes."""
    t0, c0 = time.perf_counter(), time.process_time()
    with BagWriter(tmp / "ours") as w:
        for topic, type_name in TOPICS.items():
            w.add_topic(topic, type_name, [QosProfile()])
        for i, (topic, data) in enumerate(msgs):
            w.write(topic, data, 1_000_000_000 + i * 1000)
    return _result(
        len(msgs), sum(len(d) for _, d in msgs), time.perf_counter() - t0, time.process_time() - c0
    )


def bench_rosbags(msgs, tmp: Path) -> dict:
    """The rosbag2 Writer of rosbags (MCAP storage) on the same CDR bytes."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    source = MessageDefinitionSource()
    t0, c0 = time.perf_counter(), time.process_time()
    with Writer(tmp / "rosbags", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {
            topic: w.add_connection(
                topic, t, msgdef=source.full_text(t)[1], rihs01="RIHS01_" + "0" * 64
            )
            for topic, t in TOPICS.items()
        }
        for i, (topic, data) in enumerate(msgs):
            w.write(conns[topic], 1_000_000_000 + i * 1000, data)
    return _result(
        len(msgs), sum(len(d) for _, d in msgs), time.perf_counter() - t0, time.process_time() - c0
    )


def bench_mcap_ros2(msgs, tmp: Path) -> dict:
    """The Writer of mcap_ros2 on the same messages as decoded objects."""
    from mcap.reader import make_reader
    from mcap_ros2.writer import Writer

    # decoded objects, as a user of mcap_ros2 would hold them (decoding is not timed)
    source = MessageDefinitionSource()
    texts = {t: source.full_text(t)[1] for t in TOPICS.values()}
    with BagWriter(tmp / "src") as w:
        for topic, type_name in TOPICS.items():
            w.add_topic(topic, type_name, [QosProfile()])
        for i, (topic, data) in enumerate(msgs):
            w.write(topic, data, i)
    with next((tmp / "src").glob("*.mcap")).open("rb") as f:
        decoded = [
            (c.topic, d)
            for _s, c, _m, d in make_reader(
                f, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages()
        ]
    with (tmp / "mcap_ros2.mcap").open("wb") as out:
        t0, c0 = time.perf_counter(), time.process_time()
        w = Writer(out)
        schemas = {topic: w.register_msgdef(t, texts[t]) for topic, t in TOPICS.items()}
        for i, (topic, obj) in enumerate(decoded):
            w.write_message(topic, schemas[topic], obj, log_time=i, publish_time=i)
        w.finish()
    return _result(
        len(msgs), sum(len(d) for _, d in msgs), time.perf_counter() - t0, time.process_time() - c0
    )


def _cpu_ticks(pid: int) -> int:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime + stime


def bench_live(seconds: float, tmp: Path) -> dict:
    """The recorder executable under a publisher sending as fast as it can."""
    import rclpy
    from mrr_ros_common.ament_run import resolve_executable
    from rclpy.node import Node
    from rclpy.qos import QoSProfile as RclQos

    bag = tmp / "live"
    proc = subprocess.Popen(
        [
            resolve_executable("mrr_bringup", "recorder"),
            "--ros-args",
            "-p",
            f"output:={bag}",
            "-p",
            "topics:=['/joint_states', '/mrr/shoulder/state']",
            "--log-level",
            "warn",
        ],
        start_new_session=True,
    )
    rclpy.init()
    node = Node("bench_publisher")
    pubs = {
        t: node.create_publisher(JointState if "joint" in t else ModuleState, t, RclQos(depth=1000))
        for t in TOPICS
    }
    deadline = time.monotonic() + 30
    while (
        any(p.get_subscription_count() == 0 for p in pubs.values()) and time.monotonic() < deadline
    ):
        time.sleep(0.1)
    time.sleep(0.5)
    js = JointState(name=["a"] * 6, position=[0.1] * 6, velocity=[0.0] * 6, effort=[0.0] * 6)
    ms = ModuleState(module="shoulder")
    sent = 0
    cpu0, t0 = _cpu_ticks(proc.pid), time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        pubs["/joint_states"].publish(js)
        pubs["/mrr/shoulder/state"].publish(ms)
        sent += 2
    time.sleep(1.0)
    wall = time.perf_counter() - t0
    cpu = (_cpu_ticks(proc.pid) - cpu0) / os.sysconf("SC_CLK_TCK")
    os.killpg(proc.pid, signal.SIGINT)
    proc.wait(timeout=30)
    node.destroy_node()
    rclpy.shutdown()
    from mrr_bringup.bag_info import summarize
    from mrr_bringup.recording_loss import loss_from_custom_data
    from mrr_bringup.rosbag2_schema import BagMetadata

    summary = summarize(bag)
    meta = BagMetadata.from_yaml((bag / "metadata.yaml").read_text())
    loss = loss_from_custom_data(meta.custom_data) or {}
    reported_lost = sum(t.lost for t in loss.values())
    return {
        "published": sent,
        "recorded": summary.message_count,
        "reported_lost": reported_lost,
        "recorded_plus_reported_lost_equals_published": summary.message_count + reported_lost
        == sent,
        "loss_by_topic": {name: t.to_dict() for name, t in sorted(loss.items())},
        "msgs_per_s": round(summary.message_count / wall),
        "MB_per_s": round(summary.size_bytes / wall / 1e6, 2),
        "recorder_cpu_s": round(cpu, 2),
        "recorder_cpu_share": round(cpu / wall, 2),
    }


def main() -> None:
    """Run the benchmarks and print the JSON result."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--messages", type=int, default=50_000)
    parser.add_argument("--live", type=float, default=5.0, help="live run length, s (0: skip)")
    args = parser.parse_args()
    msgs = _messages(args.messages)
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        result = {
            "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]},
            "bytes_per_message_mean": round(sum(len(d) for _, d in msgs) / len(msgs), 1),
            "bag_writer": bench_bag_writer(msgs, tmp),
            "rosbags_writer": bench_rosbags(msgs, tmp),
            "mcap_ros2_writer": bench_mcap_ros2(msgs, tmp),
        }
        ours, theirs = result["bag_writer"], result["rosbags_writer"]
        result["bag_writer_vs_rosbags"] = {
            "msgs_per_s_ratio": round(ours["msgs_per_s"] / theirs["msgs_per_s"], 2),
            "cpu_per_msg_ratio": round(ours["cpu_per_msg_us"] / theirs["cpu_per_msg_us"], 2),
        }
        if args.live > 0:
            result["live_recorder"] = bench_live(args.live, tmp)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
