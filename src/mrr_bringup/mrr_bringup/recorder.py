"""Writing rosbag2-compatible MCAP bags from serialized (CDR) messages, and recovering them.

The core of the recorder node, with no rclpy: :class:`BagWriter` takes CDR bytes exactly as they
came off the wire and writes a bag directory the way ``ros2 bag record -s mcap`` (Jazzy) does::

    <bag>/metadata.yaml          rosbag2 BagMetadata, version 9
    <bag>/<bag>_0.mcap           profile "ros2"; schemas "ros2msg"; channels "cdr" with
    <bag>/<bag>_1.mcap ...       offered_qos_profiles + topic_type_hash; a "rosbag2" metadata
                                 record; summary with statistics, chunk and message indexes

**What a SIGKILL can lose.** Messages are collected in an in-memory chunk. A chunk is written to
the file (one ``write`` system call per record, no user-space buffering) when it exceeds
``chunk_size`` bytes, and :meth:`BagWriter.flush` (called by the node every ``flush_period``)
writes the open chunk early. Whatever reached the kernel survives the death of the process, so a
SIGKILL loses at most the messages of the one open chunk: fewer than ``chunk_size`` bytes plus one
message, and no more than ``flush_period`` seconds of data (a power cut can lose more: there is no
``fsync``). The file then has no summary; :func:`recover_bag` rewrites every complete chunk into a
finalised file and regenerates metadata.yaml (what ``ros2 bag reindex`` does for rosbag2).
"""

from __future__ import annotations

import os
import re
import shutil
import struct
import zlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Any

import mcap
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import Writer

from mrr_bringup.exceptions import MrrError
from mrr_bringup.mcap_file import MAGIC, MESSAGE_FIELDS, MESSAGE_HEAD, McapFile
from mrr_bringup.rosbag2_schema import (
    BagMetadata,
    FileRecord,
    MessageDefinitionSource,
    QosProfile,
    TopicRecord,
    parse_qos_profiles,
    serialize_qos_profiles,
)

#: Default chunk size, bytes: the one rosbag2's MCAP plugin uses (mcap C++ default, 768 KiB).
DEFAULT_CHUNK_SIZE = 768 * 1024
#: Library string in the MCAP header.
LIBRARY = f"mrr_bringup recorder 0.1.0; mcap-python {mcap.__version__}"
#: Chunk compressions the writer offers.
COMPRESSIONS = ("none", "lz4", "zstd")
_MAGIC = MAGIC


class BagError(MrrError):
    """A bag cannot be written or read as asked."""


class _WriteThroughFile:
    """A file sink with no user-space buffer: each ``write`` is handed to the kernel at once.

    The mcap Writer collects a whole record before writing it, so this costs one system call per
    record outside chunks (a few per chunk) and nothing per message.
    """

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        self._pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        """Nothing to do: nothing is buffered here."""

    def close(self) -> None:
        os.close(self._fd)


#: ``_deadline_ns`` that sends every write to the slow path (first message of a file, closed).
_ALWAYS = -1
_NEVER = 1 << 64


class BagWriter:
    """Write a rosbag2 (MCAP storage) bag directory from CDR-serialized messages.

    The per-message work is one dict look-up, two comparisons and :class:`McapFile`'s packing
    of the record into the open chunk; file splits by duration and size, chunk closing and the
    first message of a file take the slow path (:meth:`_slow_path`), reached through
    ``_deadline_ns`` (a log time) and ``_chunk_limit`` (a chunk length).

    Args:
        bag_dir: the bag directory to create (must not exist, or be empty).
        chunk_size: close a chunk once it holds more than this many bytes.
        compression: chunk compression, ``none`` (rosbag2's default), ``lz4`` or ``zstd``.
        max_file_bytes: start a new file once the current one reaches this size (0: never).
        max_file_duration_ns: start a new file once its messages span this long, ns (0: never).
        ros_distro: written into the metadata (default: ``$ROS_DISTRO`` or ``jazzy``).
        definitions: source of the schema texts (default: the ament index).
        custom_data: ``custom_data`` of metadata.yaml (the recorder's loss report goes there).

    Raises:
        BagError: the directory exists and is not empty, or an option is invalid.
    """

    def __init__(
        self,
        bag_dir: Path,
        *,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: str = "none",
        max_file_bytes: int = 0,
        max_file_duration_ns: int = 0,
        ros_distro: str | None = None,
        definitions: MessageDefinitionSource | None = None,
        custom_data: Mapping[str, str] | None = None,
    ) -> None:
        if compression not in COMPRESSIONS:
            raise BagError(
                f"compression '{compression}' unknown; use one of {sorted(COMPRESSIONS)}"
            )
        if chunk_size <= 0 or max_file_bytes < 0 or max_file_duration_ns < 0:
            raise BagError("chunk_size must be > 0, split limits >= 0")
        self.bag_dir = Path(bag_dir)
        if self.bag_dir.exists() and any(self.bag_dir.iterdir()):
            raise BagError(f"bag directory '{self.bag_dir}' exists and is not empty")
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self.chunk_size = chunk_size
        self.compression = compression
        self._max_file_bytes = max_file_bytes
        self._max_file_duration_ns = max_file_duration_ns
        self.ros_distro = ros_distro or os.environ.get("ROS_DISTRO") or "jazzy"
        self.definitions = definitions or MessageDefinitionSource()
        #: metadata.yaml's ``custom_data``; rewritten with every :meth:`write_metadata`.
        self.custom_data: dict[str, str] = dict(custom_data or {})
        self._topics: dict[str, TopicRecord] = {}
        self._schemas: dict[str, tuple[str, str]] = {}
        self._files: list[FileRecord] = []
        #: Per topic of the closed files: message count, first and last log time.
        self._done: dict[str, int] = {}
        self._unwritten: dict[str, int] = {}
        self._first_ns: int | None = None
        self._last_ns = 0
        self._file: McapFile | None = None
        #: topic -> (channel id, the open chunk's message index list) of the current file
        self._channels: dict[str, tuple[int, list[int]]] = {}
        self._file_first_ns = 0
        self._file_started = False
        self._deadline_ns = _ALWAYS
        self._chunk_limit = chunk_size + 1
        self._closed = False
        self._open_next_file()

    # -- properties -----------------------------------------------------------------------------

    @property
    def max_file_bytes(self) -> int:
        """Split size, bytes (0: never)."""
        return self._max_file_bytes

    @max_file_bytes.setter
    def max_file_bytes(self, value: int) -> None:
        self._max_file_bytes = int(value)
        self._set_limits()

    @property
    def max_file_duration_ns(self) -> int:
        """Split span, ns (0: never)."""
        return self._max_file_duration_ns

    @max_file_duration_ns.setter
    def max_file_duration_ns(self, value: int) -> None:
        self._max_file_duration_ns = int(value)
        self._set_limits()

    @property
    def message_count(self) -> int:
        """Messages written so far, all files."""
        return sum(self._done.values()) + (self._file.message_count() if self._file else 0)

    @property
    def topics(self) -> dict[str, TopicRecord]:
        """Topics added so far, by name (with their message counts)."""
        return {t.name: t for t in self.metadata().topics}

    @property
    def current_file(self) -> Path:
        """The file being written."""
        assert self._file is not None
        return self._file.path

    @property
    def files(self) -> list[Path]:
        """Every file of the bag so far, in order."""
        return [self.bag_dir / f.path for f in self._files]

    def unwritten(self) -> dict[str, int]:
        """Messages per topic lost with a chunk the file would not take (``OSError``)."""
        lost = dict(self._unwritten)
        if self._file is not None:
            for name, (channel_id, _index) in self._channels.items():
                n = self._file.unwritten.get(channel_id, 0)
                if n:
                    lost[name] = lost.get(name, 0) + n
        return lost

    def current_file_bytes(self) -> int:
        """Size of the current file once its open chunk is written (approximately), bytes."""
        assert self._file is not None
        return self._file.size()

    # -- writing --------------------------------------------------------------------------------

    def add_topic(
        self,
        name: str,
        type_name: str,
        offered_qos: Sequence[QosProfile],
        type_hash: str = "",
    ) -> None:
        """Declare a topic (rosbag2's ``create_topic``): its schema and channel go into the file.

        Args:
            name: fully qualified topic name.
            type_name: ``pkg/msg/Type``.
            offered_qos: the QoS profiles its publishers offer (from graph discovery).
            type_hash: ``RIHS01_...`` type description hash, as discovery reports it.

        Raises:
            BagError: the topic exists with another type, or the writer is closed.
            DefinitionNotFound: no interface file for the type.
        """
        self._check_open()
        if name in self._topics:
            if self._topics[name].type != type_name:
                raise BagError(
                    f"topic '{name}' is already recorded as {self._topics[name].type}, "
                    f"not {type_name}"
                )
            return
        if type_name not in self._schemas:
            self._schemas[type_name] = self.definitions.full_text(type_name)
        self._topics[name] = TopicRecord(
            name=name,
            type=type_name,
            offered_qos_profiles=list(offered_qos),
            type_description_hash=type_hash,
        )
        self._done.setdefault(name, 0)
        self._register(self._topics[name])

    def write(
        self,
        topic: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Append one CDR-serialized message as it is (the recorder's hot path).

        Args:
            topic: a topic declared with :meth:`add_topic`.
            data: the serialized message (CDR with its encapsulation header).
            log_time_ns: the message's time in the bag, ns since the epoch (or sim time).
            publish_time_ns: the publisher's send time, ns (default: ``log_time_ns``).
            sequence: publisher's sequence number, 0 if unknown (kept modulo 2**32).

        Raises:
            BagError: unknown topic, or the writer is closed.
            OSError: the file cannot be written (the open chunk's messages are then lost).
        """
        try:
            channel_id, index = self._channels[topic]
        except KeyError:
            self._check_open()
            raise BagError(f"topic '{topic}' was not added to the bag") from None
        if log_time_ns >= self._deadline_ns:
            channel_id, index = self._slow_path(topic, log_time_ns)
        chunk = self._chunk
        index.append(log_time_ns)
        index.append(len(chunk))
        chunk += MESSAGE_HEAD.pack(
            0x05,
            MESSAGE_FIELDS + len(data),
            channel_id,
            sequence & 0xFFFFFFFF,
            log_time_ns,
            log_time_ns if publish_time_ns is None else publish_time_ns,
        )
        chunk += data
        if len(chunk) >= self._chunk_limit:
            self._chunk_full()

    def flush(self) -> None:
        """Write the open chunk to the file now (bounds what a crash can lose)."""
        self._check_open()
        assert self._file is not None
        try:
            self._file.close_chunk()
        finally:
            self._set_limits()

    def split(self) -> Path:
        """Finish the current file and continue in a new one; returns the new file's path."""
        self._check_open()
        try:
            self._finish_file()
        finally:
            self._open_next_file()
        self.write_metadata()
        return self.current_file

    def close(self) -> BagMetadata:
        """Finish the file (summary, indexes) and write metadata.yaml; idempotent."""
        if not self._closed:
            try:
                self._finish_file()
            finally:
                self._closed = True
                self._channels = {}
                self._deadline_ns = _ALWAYS
            self.write_metadata()
        return self.metadata()

    def metadata(self) -> BagMetadata:
        """The bag's metadata as it stands (the open chunk included)."""
        first, last = self._first_ns, self._last_ns
        span = self._file.time_span() if self._file is not None else None
        if span is not None:
            first = span[0] if first is None else min(first, span[0])
            last = max(last, span[1])
        counts = dict(self._done)
        files = [FileRecord(**vars(f)) for f in self._files]
        if self._file is not None:
            for name, (channel_id, _index) in self._channels.items():
                counts[name] += self._file.channel_count(channel_id)
            files[-1].message_count = self._file.message_count()
            if span is not None:
                files[-1].starting_time_ns, files[-1].duration_ns = span[0], span[1] - span[0]
        return BagMetadata(
            topics=[
                TopicRecord(
                    name=t.name,
                    type=t.type,
                    offered_qos_profiles=list(t.offered_qos_profiles),
                    type_description_hash=t.type_description_hash,
                    message_count=counts.get(t.name, 0),
                )
                for t in self._topics.values()
            ],
            files=files,
            starting_time_ns=first or 0,
            duration_ns=max(0, last - first) if first is not None else 0,
            message_count=sum(counts.values()),
            ros_distro=self.ros_distro,
            custom_data=dict(self.custom_data),
        )

    def write_metadata(self) -> Path:
        """(Re)write metadata.yaml atomically; returns its path."""
        path = self.bag_dir / "metadata.yaml"
        tmp = path.with_suffix(".yaml.tmp")
        tmp.write_text(self.metadata().metadata_yaml(), encoding="utf-8")
        tmp.replace(path)
        return path

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals ------------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag '{self.bag_dir}' is closed")

    def _slow_path(self, topic: str, log_time_ns: int) -> tuple[int, list[int]]:
        """The first message of a file, or one past the file's duration limit."""
        self._check_open()
        if self._file_started:  # past the duration limit: this message starts the next file
            self.split()
        self._file_started = True
        self._file_first_ns = log_time_ns
        self._set_limits()
        return self._channels[topic]

    def _chunk_full(self) -> None:
        """The open chunk reached its limit: close it, and split if the file is full."""
        assert self._file is not None
        if self._max_file_bytes and self._file.size() >= self._max_file_bytes:
            self.split()
        else:
            self.flush()

    def _set_limits(self) -> None:
        """Recompute the two thresholds the hot path compares against."""
        f = self._file
        assert f is not None
        self._chunk = f.chunk
        if not self._file_started:
            self._deadline_ns = _ALWAYS
        elif self._max_file_duration_ns:
            self._deadline_ns = self._file_first_ns + self._max_file_duration_ns
        else:
            self._deadline_ns = _NEVER
        limit = self.chunk_size + 1
        if self._max_file_bytes:
            limit = min(limit, max(1, self._max_file_bytes - f.size() + len(f.chunk)))
        self._chunk_limit = limit

    def _open_next_file(self) -> None:
        name = f"{self.bag_dir.name}_{len(self._files)}.mcap"
        self._file = McapFile(
            self.bag_dir / name, profile="ros2", library=LIBRARY, compression=self.compression
        )
        self._files.append(FileRecord(path=name))
        self._file_started = False
        self._schema_ids: dict[str, int] = {}
        self._channels = {}
        for topic in self._topics.values():
            self._register(topic)
        self._set_limits()

    def _register(self, topic: TopicRecord) -> None:
        f = self._file
        assert f is not None
        if topic.type not in self._schema_ids:
            encoding, text = self._schemas[topic.type]
            self._schema_ids[topic.type] = f.add_schema(topic.type, encoding, text.encode("utf-8"))
        channel_id = f.add_channel(
            topic.name,
            "cdr",
            self._schema_ids[topic.type],
            {
                "offered_qos_profiles": serialize_qos_profiles(topic.offered_qos_profiles),
                "topic_type_hash": topic.type_description_hash,
            },
        )
        self._channels[topic.name] = (channel_id, f.indexes[channel_id])

    def _finish_file(self) -> None:
        f = self._file
        assert f is not None
        error: OSError | None = None
        try:
            f.close_chunk()
        except OSError as exc:  # the file is unusable from here: close it as it is
            error = exc
        meta = self.metadata()
        span = f.time_span()
        record = self._files[-1]
        record.message_count = f.message_count()
        if span is not None:
            record.starting_time_ns, record.duration_ns = span[0], span[1] - span[0]
            self._first_ns = span[0] if self._first_ns is None else min(self._first_ns, span[0])
            self._last_ns = max(self._last_ns, span[1])
        self._unwritten = self.unwritten()
        for name, (channel_id, _index) in self._channels.items():
            self._done[name] += f.channel_count(channel_id)
        self._channels = {}
        self._file = None
        try:
            if error is None:
                f.add_metadata("rosbag2", {"serialized_metadata": meta.serialized()})
                f.finish()
        finally:
            f.abandon()
        if error is not None:
            raise error


# ---------------------------------------------------------------------------------------------
# Topic selection


def is_hidden_topic(name: str) -> bool:
    """True for a hidden topic: one of its name tokens starts with ``_`` (ROS 2 convention)."""
    return any(token.startswith("_") for token in name.split("/") if token)


@dataclass(frozen=True)
class TopicSelector:
    """Which topics to record: a list, a regex, or all (rosbag2's rules).

    Attributes:
        topics: exact topic names (fully qualified).
        regex: a Python regular expression a whole topic name must match ("" for none).
        all_topics: record every topic.
        exclude_regex: topics matching this are never recorded ("" for none).
        include_hidden: with ``all_topics`` or ``regex``, also record hidden topics (an explicit
            name in ``topics`` is always recorded).
    """

    topics: tuple[str, ...] = ()
    regex: str = ""
    all_topics: bool = False
    exclude_regex: str = ""
    include_hidden: bool = False

    def __post_init__(self) -> None:
        for pattern in (self.regex, self.exclude_regex):
            try:
                re.compile(pattern)
            except re.error as exc:
                raise BagError(f"invalid topic regex '{pattern}': {exc}") from exc
        if not (self.topics or self.regex or self.all_topics):
            raise BagError("nothing to record: give topic names, a regex, or all")

    def matches(self, name: str) -> bool:
        """True if topic ``name`` is to be recorded."""
        if self.exclude_regex and re.fullmatch(self.exclude_regex, name):
            return False
        if name in self.topics:
            return True
        if is_hidden_topic(name) and not self.include_hidden:
            return False
        return self.all_topics or bool(self.regex and re.fullmatch(self.regex, name))


# ---------------------------------------------------------------------------------------------
# Crash recovery


@dataclass
class RecoveryReport:
    """What :func:`recover_file` found in a file that was not finalised.

    Attributes:
        path: the recovered (now finalised) file.
        messages: messages recovered.
        chunks: complete chunks recovered.
        discarded_bytes: bytes after the last complete record (the chunk being written, if any).
        original: where the unfinalised file was kept.
    """

    path: Path
    messages: int
    chunks: int
    discarded_bytes: int
    original: Path


def is_finalised(path: Path) -> bool:
    """True if the MCAP file ends with a footer and the closing magic (a clean close)."""
    size = path.stat().st_size
    if size < len(_MAGIC) * 2 + 29:
        return False
    with path.open("rb") as f:
        f.seek(size - len(_MAGIC) - 29)
        tail = f.read()
    return tail[-len(_MAGIC) :] == _MAGIC and tail[0] == 0x02  # footer opcode


def _complete_records(path: Path) -> tuple[list[object], int]:
    """Records of the file up to the last complete, CRC-valid one; and the bytes left over."""
    records: list[object] = []
    good_end = len(_MAGIC)
    data = path.read_bytes()
    pos = len(_MAGIC)
    if data[:pos] != _MAGIC:
        raise BagError(f"'{path}' is not an MCAP file")
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        end = pos + 9 + length
        if end > len(data):
            break  # the record being written when the process died
        try:
            reader = StreamReader(BytesIO(data[pos:end]), skip_magic=True, emit_chunks=True)
            rec = next(iter(reader.records))
            if isinstance(rec, Chunk):
                records.extend(breakup_chunk(rec, validate_crc=True))
            records.append(rec)
        except (McapError, StopIteration, struct.error, ValueError, zlib.error, RuntimeError):
            break
        pos = end
        good_end = end
        if opcode == 0x02:  # footer: the file was finalised after all
            break
    return records, len(data) - good_end


def recover_file(path: Path) -> RecoveryReport:
    """Rewrite an unfinalised MCAP file with every complete chunk; keep the original aside.

    The original is renamed to ``<name>.mcap.unfinalised``; the new file has the same name, the
    same header, schemas, channels and metadata records, and a summary.

    Raises:
        BagError: the file is not MCAP.
    """
    path = Path(path)
    records, discarded = _complete_records(path)
    original = path.with_name(path.name + ".unfinalised")
    shutil.move(path, original)
    header = next((r for r in records if isinstance(r, Header)), None)
    sink = _WriteThroughFile(path)
    writer = Writer(sink)  # type: ignore[arg-type]
    writer.start(
        profile=header.profile if header else "ros2",
        library=header.library if header else LIBRARY,
    )
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    messages = chunks = 0
    for rec in records:
        if isinstance(rec, Schema) and rec.id not in schema_map:
            schema_map[rec.id] = writer.register_schema(rec.name, rec.encoding, rec.data)
        elif isinstance(rec, Channel) and rec.id not in channel_map:
            channel_map[rec.id] = writer.register_channel(
                rec.topic, rec.message_encoding, schema_map.get(rec.schema_id, 0), rec.metadata
            )
        elif isinstance(rec, Message) and rec.channel_id in channel_map:
            writer.add_message(
                channel_map[rec.channel_id], rec.log_time, rec.data, rec.publish_time, rec.sequence
            )
            messages += 1
        elif isinstance(rec, Metadata):
            writer.add_metadata(rec.name, rec.metadata)
        elif isinstance(rec, Chunk):
            chunks += 1
        elif isinstance(rec, Footer):
            break
    writer.finish()
    sink.close()
    return RecoveryReport(path, messages, chunks, discarded, original)


def metadata_from_files(bag_dir: Path, files: Sequence[Path]) -> BagMetadata:
    """Rebuild metadata.yaml's content from the finalised files themselves."""
    from mcap.reader import make_reader

    topics: dict[str, TopicRecord] = {}
    records: list[FileRecord] = []
    first: int | None = None
    last = 0
    distro = ""
    for path in files:
        with path.open("rb") as f:
            summary = make_reader(f).get_summary()
        if summary is None or summary.statistics is None:
            raise BagError(f"'{path}' has no summary; recover it first")
        stats = summary.statistics
        for cid, channel in summary.channels.items():
            schema = summary.schemas.get(channel.schema_id)
            t = topics.setdefault(
                channel.topic,
                TopicRecord(
                    name=channel.topic,
                    type=schema.name if schema else "",
                    serialization_format=channel.message_encoding,
                    offered_qos_profiles=parse_qos_profiles(
                        channel.metadata.get("offered_qos_profiles", "")
                    ),
                    type_description_hash=channel.metadata.get("topic_type_hash", ""),
                ),
            )
            t.message_count += stats.channel_message_counts.get(cid, 0)
        for meta in summary.metadata_indexes:
            if meta.name == "rosbag2" and not distro:
                distro = _distro_of(path, meta.offset)
        records.append(
            FileRecord(
                path=path.name,
                starting_time_ns=stats.message_start_time if stats.message_count else 0,
                duration_ns=(stats.message_end_time - stats.message_start_time)
                if stats.message_count
                else 0,
                message_count=stats.message_count,
            )
        )
        if stats.message_count:
            first = (
                stats.message_start_time if first is None else min(first, stats.message_start_time)
            )
            last = max(last, stats.message_end_time)
    return BagMetadata(
        topics=list(topics.values()),
        files=records,
        starting_time_ns=first or 0,
        duration_ns=(last - first) if first is not None else 0,
        message_count=sum(r.message_count for r in records),
        ros_distro=distro or os.environ.get("ROS_DISTRO") or "jazzy",
    )


def _distro_of(path: Path, offset: int) -> str:
    import yaml

    with path.open("rb") as f:
        f.seek(offset)
        rec = next(iter(StreamReader(f, skip_magic=True).records))
    if isinstance(rec, Metadata) and "serialized_metadata" in rec.metadata:
        try:
            return str(yaml.safe_load(rec.metadata["serialized_metadata"]).get("ros_distro", ""))
        except (yaml.YAMLError, AttributeError):
            return ""
    return ""


def bag_files(bag_dir: Path) -> list[Path]:
    """The ``<name>_<n>.mcap`` files of a bag directory, in index order."""

    def index(p: Path) -> tuple[int, str]:
        stem = p.stem.rsplit("_", 1)
        return (int(stem[1]) if len(stem) == 2 and stem[1].isdigit() else 1 << 30, p.name)

    return sorted((p for p in Path(bag_dir).glob("*.mcap")), key=index)


def decoded_messages(
    bag_dir: Path, topics: Sequence[str] = (), schema: str = ""
) -> Iterator[tuple[str, Any]]:
    """(topic, decoded message) of the finalised files of a bag, file by file.

    Args:
        bag_dir: the bag directory (nothing when it is not one: a graph without the recorder).
        topics: the topics to read.
        schema: also every topic of this message type (e.g. ``mrr_msgs/msg/ModuleState``).
    """
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    for path in bag_files(bag_dir) if Path(bag_dir).is_dir() else []:
        if not is_finalised(path):
            continue
        with path.open("rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            wanted = list(topics)
            if schema:
                summary = reader.get_summary()
                if summary is not None:
                    wanted += [
                        channel.topic
                        for channel in summary.channels.values()
                        if summary.schemas[channel.schema_id].name == schema
                    ]
            if not wanted:
                continue
            for _schema, channel, _message, msg in reader.iter_decoded_messages(topics=wanted):
                yield channel.topic, msg


def recover_bag(bag_dir: Path) -> tuple[list[RecoveryReport], BagMetadata]:
    """Finalise every unfinalised file of a bag directory and regenerate metadata.yaml.

    Returns:
        One report per file that needed recovery, and the new metadata.

    Raises:
        BagError: no MCAP file in the directory, or a file is not MCAP.
    """
    bag_dir = Path(bag_dir)
    files = bag_files(bag_dir)
    if not files:
        raise BagError(f"no .mcap files in '{bag_dir}'")
    reports = [recover_file(p) for p in files if not is_finalised(p)]
    meta = metadata_from_files(bag_dir, files)
    meta.custom_data = _previous_custom_data(bag_dir / "metadata.yaml")
    (bag_dir / "metadata.yaml").write_text(meta.metadata_yaml(), encoding="utf-8")
    return reports, meta


def _previous_custom_data(path: Path) -> dict[str, str]:
    """``custom_data`` of a metadata.yaml the recorder left (its loss report), if any.

    The recorder rewrites metadata.yaml whenever its loss count changes, so what a killed
    recorder had counted survives recovery; the file's other fields are rebuilt from the data.
    """
    try:
        return dict(BagMetadata.from_yaml(path.read_text(encoding="utf-8")).custom_data)
    except (OSError, MrrError):
        return {}
