"""BagWriter: bags that rosbags and mcap_ros2 read back field for field; splits; crash recovery."""

from __future__ import annotations

import dataclasses
import json
import random
import shutil
from array import array
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory
from geometry_msgs.msg import WrenchStamped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import breakup_chunk
from mcap_ros2.decoder import DecoderFactory
from mrr_bringup.recorder import (
    BagError,
    BagWriter,
    bag_files,
    is_finalised,
    recover_bag,
    recover_file,
)
from mrr_bringup.rosbag2_schema import BagMetadata, QosProfile
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from mrr_msgs.msg import DoorState, ModuleState

TOPICS = {
    "/joint_states": ("sensor_msgs/msg/JointState", JointState),
    "/mrr/shoulder/state": ("mrr_msgs/msg/ModuleState", ModuleState),
    "/sim/door": ("mrr_msgs/msg/DoorState", DoorState),
    "/mrr/supervisor/wrench_command": ("geometry_msgs/msg/WrenchStamped", WrenchStamped),
    "/chatter": ("std_msgs/msg/String", String),
}


def _official_hash(type_name: str) -> str:
    """The RIHS01 hash rosidl generated for the type (its .json beside the .msg)."""
    pkg, _, name = type_name.split("/")
    path = Path(get_package_share_directory(pkg)) / "msg" / f"{name}.json"
    hashes = json.loads(path.read_text())["type_hashes"]
    return next(h["hash_string"] for h in hashes if h["type_name"] == type_name)


def _random_message(topic: str, rng: random.Random, i: int):
    t = TOPICS[topic][1]()
    if isinstance(t, JointState):
        t.header.stamp.sec, t.header.stamp.nanosec = i, rng.randrange(10**9)
        t.header.frame_id = "base"
        t.name = ["waist", "shoulder", "elbow"]
        t.position = [rng.uniform(-3, 3) for _ in range(3)]
        t.velocity = [rng.uniform(-1, 1) for _ in range(3)]
        t.effort = [rng.uniform(-50, 50) for _ in range(3)]
    elif isinstance(t, ModuleState):
        t.module = "shoulder"
        t.mode = rng.choice([ModuleState.MODE_POSITION, ModuleState.MODE_PASSIVE])
        t.firmware_mode = ModuleState.MODE_TORQUE
        t.position, t.velocity, t.torque = rng.uniform(-2, 2), rng.uniform(-1, 1), rng.gauss(0, 9)
        t.status = ModuleState.STATUS_HOMED | ModuleState.STATUS_HOLDING
        t.fault_code = ModuleState.FAULT_NONE
        t.fault_message = "" if i % 7 else "ünïcode fault ✓"
        t.passive_strategy = "model"
    elif isinstance(t, DoorState):
        t.angle, t.velocity = rng.uniform(0, 1.5), rng.uniform(0, 0.2)
        t.knob_wrench.force.y = rng.uniform(10, 40)
    elif isinstance(t, WrenchStamped):
        t.header.frame_id = "tool"
        t.wrench.force.y = rng.uniform(10, 40)
        t.wrench.torque.z = rng.uniform(-1, 1)
    else:
        t.data = f"message {i} " + "x" * rng.randrange(200)
    return t


def _plain(value):
    """A message (rclpy, rosbags or mcap_ros2 object) as nested dicts/lists of plain values."""
    if isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple, array, np.ndarray)):
        return [_plain(v) for v in value]
    if hasattr(value, "get_fields_and_field_types"):  # rclpy
        return {k: _plain(getattr(value, k)) for k in value.get_fields_and_field_types()}
    if dataclasses.is_dataclass(value):  # rosbags; constants (upper case by ROS rules) skipped
        return {
            f.name: _plain(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if f.name != "__msgtype__" and not f.name.isupper()
        }
    if hasattr(value, "__slots__"):  # mcap_ros2 dynamic classes
        return {k: _plain(getattr(value, k)) for k in value.__slots__}
    raise TypeError(type(value))


def _write_bag(bag_dir: Path, n: int, seed: int = 3, **options) -> list[tuple[str, int, object]]:
    rng = random.Random(seed)
    written = []
    with BagWriter(bag_dir, **options) as writer:
        for topic, (type_name, _) in TOPICS.items():
            writer.add_topic(topic, type_name, [QosProfile()], _official_hash(type_name))
        t0 = 1_700_000_000_000_000_000
        for i in range(n):
            topic = rng.choice(list(TOPICS))
            msg = _random_message(topic, rng, i)
            stamp = t0 + i * 10_000_000
            writer.write(topic, serialize_message(msg), stamp, stamp - 1000, i + 1)
            written.append((topic, stamp, msg))
    return written


def test_rosbags_and_mcap_ros2_read_every_field(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    written = _write_bag(bag, 400)
    # rosbags, through metadata.yaml (its rosbag2 reader) and a typestore built from our schema
    # texts; it checks that the RIHS01 hash of each schema equals the recorded (rosidl) hash
    with AnyReader([bag]) as reader:
        got = [
            (c.topic, t, _plain(reader.deserialize(raw, c.msgtype)))
            for c, t, raw in reader.messages()
        ]
        assert {c.digest for c in reader.connections} == {
            _official_hash(type_name) for type_name, _ in TOPICS.values()
        }
    assert got == [(topic, stamp, _plain(msg)) for topic, stamp, msg in written]
    # mcap_ros2, from the .mcap file alone
    (path,) = bag_files(bag)
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        decoded = list(reader.iter_decoded_messages())
    assert header.profile == "ros2"
    assert [(c.topic, m.log_time, _plain(d)) for _s, c, m, d in decoded] == [
        (topic, stamp, _plain(msg)) for topic, stamp, msg in written
    ]
    assert all(m.publish_time == m.log_time - 1000 for _s, _c, m, _d in decoded)
    assert {c.message_encoding for _s, c, _m, _d in decoded} == {"cdr"}
    assert {s.encoding for s, _c, _m, _d in decoded} == {"ros2msg"}


def test_metadata_yaml_matches_the_file(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    written = _write_bag(bag, 120)
    meta = BagMetadata.from_yaml((bag / "metadata.yaml").read_text())
    assert meta.message_count == len(written)
    assert meta.starting_time_ns == written[0][1]
    assert meta.duration_ns == written[-1][1] - written[0][1]
    counts = {t.name: t.message_count for t in meta.topics}
    assert counts == {topic: sum(1 for w in written if w[0] == topic) for topic in TOPICS}
    with Rosbag2Reader(bag) as reader:
        assert reader.message_count == len(written)
        assert reader.metadata["version"] == 9 if hasattr(reader, "metadata") else True
        assert {c.topic: c.msgcount for c in reader.connections} == counts
    # the MCAP carries the same metadata in its "rosbag2" record, as rosbag2 writes it
    with bag_files(bag)[0].open("rb") as f:
        (record,) = [m for m in make_reader(f).iter_metadata() if m.name == "rosbag2"]
    assert "serialized_metadata" in record.metadata


def test_split_by_size_and_by_duration(tmp_path: Path) -> None:
    written = _write_bag(tmp_path / "s", 600, chunk_size=4096, max_file_bytes=20_000)
    files = bag_files(tmp_path / "s")
    assert len(files) >= 3 and all(is_finalised(p) for p in files)
    with AnyReader([tmp_path / "s"]) as reader:
        assert sum(1 for _ in reader.messages()) == len(written)
    meta = BagMetadata.from_yaml((tmp_path / "s" / "metadata.yaml").read_text())
    assert [f.path for f in meta.files] == [p.name for p in files]
    assert sum(f.message_count for f in meta.files) == len(written)
    # 600 messages 10 ms apart = 6 s; 1 s per file -> 6 files
    _write_bag(tmp_path / "d", 600, max_file_duration_ns=1_000_000_000)
    meta = BagMetadata.from_yaml((tmp_path / "d" / "metadata.yaml").read_text())
    assert len(meta.files) == 6
    assert all(f.duration_ns < 1_000_000_000 for f in meta.files)
    assert [f.message_count for f in meta.files] == [100] * 6


def test_writer_refuses_misuse(tmp_path: Path) -> None:
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    with pytest.raises(BagError, match="not empty"):
        BagWriter(tmp_path / "full")
    with pytest.raises(BagError, match="compression"):
        BagWriter(tmp_path / "c", compression="gzip")
    writer = BagWriter(tmp_path / "w")
    writer.add_topic("/a", "std_msgs/msg/String", [QosProfile()])
    with pytest.raises(BagError, match="already recorded as"):
        writer.add_topic("/a", "std_msgs/msg/Bool", [QosProfile()])
    with pytest.raises(BagError, match="not added"):
        writer.write("/b", b"", 1)
    writer.close()
    with pytest.raises(BagError, match="closed"):
        writer.write("/a", b"", 1)


def test_crash_leaves_every_flushed_chunk_recoverable(tmp_path: Path) -> None:
    """A copy of the file taken while writing is what SIGKILL leaves (no user-space buffer)."""
    bag = tmp_path / "live"
    writer = BagWriter(bag, chunk_size=1 << 20)  # big chunks: only flush() writes them
    writer.add_topic("/chatter", "std_msgs/msg/String", [QosProfile()])
    for i in range(250):
        writer.write("/chatter", serialize_message(String(data=f"m{i}")), 1_000 + i)
        if i in (99, 199):
            writer.flush()
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    shutil.copy(writer.current_file, crashed / "crashed_0.mcap")
    assert not is_finalised(crashed / "crashed_0.mcap")
    reports, meta = recover_bag(crashed)
    assert [r.messages for r in reports] == [200]  # the 50 in the open chunk were lost
    assert meta.message_count == 200
    with AnyReader([crashed]) as reader:
        texts = [reader.deserialize(raw, c.msgtype).data for c, _t, raw in reader.messages()]
    assert texts == [f"m{i}" for i in range(200)]
    writer.close()


def _messages_in_chunks_before(path: Path, cut: int) -> int:
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        total = 0
        for index in summary.chunk_indexes:
            if index.chunk_start_offset + index.chunk_length <= cut:
                f.seek(index.chunk_start_offset + 9)
                from mcap.data_stream import ReadDataStream
                from mcap.records import Chunk

                chunk = Chunk.read(ReadDataStream(f))
                total += sum(isinstance(r, Message) for r in breakup_chunk(chunk))
    return total


@pytest.fixture(scope="module")
def finalised_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp("trunc") / "bag"
    _write_bag(bag, 300, chunk_size=2000)
    return bag_files(bag)[0]


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(fraction=st.floats(0.0, 1.0))
def test_truncated_file_recovers_exactly_the_complete_chunks(
    finalised_bag: Path, tmp_path: Path, fraction: float
) -> None:
    size = finalised_bag.stat().st_size
    cut = 8 + int(fraction * (size - 8 - 100))  # always before the summary
    target = tmp_path / f"t{cut}.mcap"
    target.write_bytes(finalised_bag.read_bytes()[:cut])
    report = recover_file(target)
    assert report.messages == _messages_in_chunks_before(finalised_bag, cut)
    assert is_finalised(target) and report.original.exists()
    with target.open("rb") as f:
        decoded = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert len(decoded) == report.messages
