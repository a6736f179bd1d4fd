"""One MCAP file written chunk by chunk, with a per-message cost of a few bytecodes.

The recorder's hot path. :class:`McapFile` packs each Message record (opcode 0x05) straight into
a ``bytearray`` chunk with one ``struct.pack`` and keeps the chunk's message index as two ints per
message; statistics, chunk times and per-channel counts are worked out once per chunk, not per
message. The records written once per chunk or per file (Header, Schema, Channel, Chunk, Message
Index, Metadata, the summary and the Footer) are the ``mcap`` library's own record classes, so
the layout is the library's (MCAP specification, version 0).

Schema and Channel records go to the file as soon as they are registered (outside chunks), and
each closed chunk reaches the kernel with its message indexes at once (no user-space buffer):
what a SIGKILL leaves is a file whose every complete record is readable, which
:func:`mrr_bringup.recorder.recover_file` finalises.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Callable, Mapping
from pathlib import Path

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
#: Message record head: opcode, record length, channel id, sequence, log time, publish time.
MESSAGE_HEAD = struct.Struct("<BQHIQQ")
#: Bytes of a Message record's fields after the 9-byte record head, before the data.
MESSAGE_FIELDS = 2 + 4 + 8 + 8
#: Chunk record head up to its compression string: opcode, length, start, end, size, crc.
_CHUNK_HEAD = struct.Struct("<BQQQQI")
_NO_TIME = (1 << 64) - 1


def _compressor(name: str) -> tuple[str, Callable[[bytes], bytes]]:
    """The MCAP compression string and function of ``none``, ``lz4`` or ``zstd``."""
    if name == "lz4":
        import lz4.frame

        return "lz4", lz4.frame.compress
    if name == "zstd":
        import zstandard

        return "zstd", zstandard.ZstdCompressor().compress
    return "", bytes


def _span(indexes: Mapping[int, list[int]], start: int, end: int) -> tuple[int, int]:
    """``start``/``end`` widened by the log times of message indexes (every other entry)."""
    for index in indexes.values():
        if index:
            times = index[0::2]
            start, end = min(start, *times), max(end, *times)
    return start, end


def _record_bytes(*records: McapRecord) -> bytes:
    builder = RecordBuilder()
    for record in records:
        record.write(builder)
    return builder.end()


class McapFile:
    """Write one chunked, indexed MCAP file (summary, statistics, chunk and message indexes).

    The hot path is :meth:`add_message`; callers that want to save even its call may append to
    :attr:`chunk` and :attr:`indexes` themselves the same way and call :meth:`close_chunk` once
    ``len(chunk)`` passes their limit.

    Args:
        path: the file to create (must not exist).
        profile: MCAP profile (``ros2``).
        library: the header's library string.
        compression: ``none``, ``lz4`` or ``zstd`` (chunk compression).
    """

    def __init__(
        self, path: Path, *, profile: str, library: str, compression: str = "none"
    ) -> None:
        self.path = Path(path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0
        self._compression, self._compress = _compressor(compression)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        #: Message counts per channel id, of the closed chunks.
        self.counts: dict[int, int] = {}
        #: Messages per channel id of chunks that could not be written (OSError).
        self.unwritten: dict[int, int] = {}
        self.start_time = _NO_TIME
        self.end_time = 0
        #: The open chunk's records.
        self.chunk = bytearray()
        #: The open chunk's message index per channel id: log time, offset, log time, offset...
        self.indexes: dict[int, list[int]] = {}
        self._write(MAGIC + _record_bytes(Header(profile=profile, library=library)))

    # -- registration (rare) -------------------------------------------------------------------

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Write a Schema record now; returns its id."""
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._write(_record_bytes(schema))
        return schema.id

    def add_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: Mapping[str, str]
    ) -> int:
        """Write a Channel record now; returns its id."""
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata=dict(metadata),
        )
        self._channels.append(channel)
        self.counts[channel.id] = 0
        self.indexes[channel.id] = []
        self._write(_record_bytes(channel))
        return channel.id

    def add_metadata(self, name: str, metadata: Mapping[str, str]) -> None:
        """Write a Metadata record now (after closing the open chunk)."""
        self.close_chunk()
        data = _record_bytes(Metadata(name=name, metadata=dict(metadata)))
        self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(data), name=name))
        self._write(data)

    # -- messages (hot) ------------------------------------------------------------------------

    def add_message(
        self, channel_id: int, log_time: int, publish_time: int, sequence: int, data: bytes
    ) -> None:
        """Append one Message record to the open chunk (closing it is the caller's choice)."""
        chunk = self.chunk
        index = self.indexes[channel_id]
        index.append(log_time)
        index.append(len(chunk))
        chunk += MESSAGE_HEAD.pack(
            Opcode.MESSAGE,
            MESSAGE_FIELDS + len(data),
            channel_id,
            sequence,
            log_time,
            publish_time,
        )
        chunk += data

    def message_count(self) -> int:
        """Messages in the file, the open chunk included."""
        return sum(self.counts.values()) + sum(len(i) for i in self.indexes.values()) // 2

    def channel_count(self, channel_id: int) -> int:
        """Messages of one channel, the open chunk included."""
        return self.counts[channel_id] + len(self.indexes[channel_id]) // 2

    def time_span(self) -> tuple[int, int] | None:
        """First and last log time of the file's messages, ns (None before the first)."""
        start, end = _span(self.indexes, self.start_time, self.end_time)
        return None if start == _NO_TIME else (start, end)

    def size(self) -> int:
        """Bytes in the file plus the open chunk's records."""
        return self._pos + len(self.chunk)

    def close_chunk(self) -> None:
        """Write the open chunk and its message indexes to the file (nothing if it is empty)."""
        if not self.chunk:
            return
        raw = bytes(self.chunk)
        self.chunk = bytearray()
        start, end = _span(self.indexes, _NO_TIME, 0)
        data = self._compress(raw)
        compression = self._compression.encode()
        head = _CHUNK_HEAD.pack(
            Opcode.CHUNK,
            8 + 8 + 8 + 4 + 4 + len(compression) + 8 + len(data),
            start,
            end,
            len(raw),
            zlib.crc32(raw),
        )
        chunk_start = self._pos
        chunk_end = chunk_start + len(head) + 4 + len(compression) + 8 + len(data)
        offsets: dict[int, int] = {}
        parts: list[bytes] = []
        at = chunk_end
        for channel_id, index in self.indexes.items():
            if index:
                n = len(index)
                parts.append(
                    struct.pack(
                        f"<BQHI{n}Q", Opcode.MESSAGE_INDEX, 6 + 8 * n, channel_id, 8 * n, *index
                    )
                )
                offsets[channel_id] = at
                at += len(parts[-1])
        written = self.counts
        try:
            self._write(head + struct.pack("<I", len(compression)) + compression)
            self._write(struct.pack("<Q", len(data)))
            self._write(data)
            self._write(b"".join(parts))
        except OSError:
            written = self.unwritten  # the chunk's messages are lost: count them as such
            raise
        finally:
            for channel_id, index in self.indexes.items():
                written[channel_id] = written.get(channel_id, 0) + len(index) // 2
                index.clear()  # in place: callers may hold the list
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=start,
                message_end_time=end,
                chunk_start_offset=chunk_start,
                chunk_length=chunk_end - chunk_start,
                message_index_offsets=offsets,
                message_index_length=self._pos - chunk_end,
                compression=self._compression,
                compressed_size=len(data),
                uncompressed_size=len(raw),
            )
        )
        self.start_time, self.end_time = min(self.start_time, start), max(self.end_time, end)

    def finish(self) -> None:
        """Close the chunk, write the summary and the footer, and close the file."""
        self.close_chunk()
        self._write(_record_bytes(DataEnd(data_section_crc=0)))
        summary_start = self._pos
        count = sum(self.counts.values())
        groups: list[tuple[int, list[McapRecord]]] = [
            (Opcode.SCHEMA, list(self._schemas)),
            (Opcode.CHANNEL, list(self._channels)),
            (
                Opcode.STATISTICS,
                [
                    Statistics(
                        attachment_count=0,
                        channel_count=len(self._channels),
                        channel_message_counts=dict(self.counts),
                        chunk_count=len(self._chunk_indexes),
                        message_count=count,
                        message_end_time=self.end_time if count else 0,
                        message_start_time=self.start_time if count else 0,
                        metadata_count=len(self._metadata_indexes),
                        schema_count=len(self._schemas),
                    )
                ],
            ),
            (Opcode.CHUNK_INDEX, list(self._chunk_indexes)),
            (Opcode.METADATA_INDEX, list(self._metadata_indexes)),
        ]
        summary = bytearray()
        offsets: list[McapRecord] = []
        for opcode, records in groups:
            if not records:
                continue
            data = _record_bytes(*records)
            offsets.append(
                SummaryOffset(
                    group_opcode=opcode,
                    group_start=summary_start + len(summary),
                    group_length=len(data),
                )
            )
            summary += data
        summary_offset_start = summary_start + len(summary)
        summary += _record_bytes(*offsets)
        crc = zlib.crc32(summary)
        crc = zlib.crc32(
            struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start), crc
        )
        footer = Footer(
            summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc
        )
        self._write(bytes(summary) + _record_bytes(footer) + MAGIC)
        os.close(self._fd)
        self._fd = -1

    def abandon(self) -> None:
        """Close the file descriptor without finishing (after a write error)."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        self._pos += len(data)
