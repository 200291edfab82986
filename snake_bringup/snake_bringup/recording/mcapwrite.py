"""A chunked, indexed MCAP writer whose per-message path is one struct pack into the open chunk.

The bag writer's hot path is one Message record per recorded message (~10^4 per simulated minute of
a trial). The mcap library's Writer builds a record object and makes a dozen small writes for each;
this writer packs the record's fixed fields in one ``struct`` call onto a ``bytearray`` and keeps the
chunk's message index as flat lists, so the cost left is the copy of the bytes. Everything else (the
header, schemas, channels, metadata, chunks, message indexes, the summary with its offsets, and the
footer) follows the MCAP specification (https://mcap.dev/spec), record for record and byte for byte
as mcap 1.6.0's Writer lays it out with its defaults (chunk and summary CRCs on, data-section CRC
off, every index type, schemas and channels repeated in the summary), so readers see the same file:
test_mcapwrite.py writes the same calls with both and compares the bytes.

Chunks close only when :meth:`McapWriter.flush` is called (BagWriter decides when, by size and age).
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable, Mapping
from typing import BinaryIO

Compress = Callable[[bytes], bytes]

MAGIC = b"\x89MCAP0\r\n"

# Record opcodes (spec, "Records")
OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_ATTACHMENT_INDEX = 0x0A
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

# opcode u8, record length u64, channel_id u16, sequence u32, log_time u64, publish_time u64
_MESSAGE = struct.Struct("<BQHIQQ")
_MESSAGE_FIELDS = 22  # the fixed part of a Message record's content, before its data
_RECORD = struct.Struct("<BQ")
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")


class McapWriteError(Exception):
    """The writer was used out of order (a message before start, anything after finish) or given a bad value."""


def _string(text: str) -> bytes:
    data = text.encode("utf-8")
    return _U32.pack(len(data)) + data


def _string_map(values: Mapping[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in values.items())
    return _U32.pack(len(body)) + body


def _record(opcode: int, content: bytes) -> bytes:
    return _RECORD.pack(opcode, len(content)) + content


def _compressor(compression: str) -> Compress | None:
    """The chunk compressor mcap's Writer uses for this name (zstandard's default level; lz4 frames)."""
    try:
        if compression == "zstd":
            import zstandard

            return zstandard.compress  # type: ignore[no-any-return]
        if compression == "lz4":
            import lz4.frame

            return lz4.frame.compress  # type: ignore[no-any-return]
    except ImportError as exc:
        raise McapWriteError(f"compression {compression!r} needs {exc.name}, which is not installed") from exc
    if compression == "":
        return None
    raise McapWriteError(f"compression {compression!r} is not one of 'zstd', 'lz4', ''")


class McapWriter:
    """Writes one MCAP file to a binary stream; the calls are those of mcap.writer.Writer."""

    def __init__(self, stream: BinaryIO, compression: str = "zstd") -> None:
        self._stream = stream
        self._compress = _compressor(compression)
        self._compression = compression
        self._started = False
        self._finished = False
        self._schemas: list[bytes] = []  # Schema records, in id order (ids from 1)
        self._channels: list[bytes] = []  # Channel records, in id order (ids from 1)
        self._chunk = bytearray()  # the open chunk's records
        self._index: dict[int, list[int]] = {}  # channel id -> [log_time, offset, log_time, offset, ...]
        self._chunk_messages = 0
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._channel_counts: dict[int, int] = {}  # in order of each channel's first message
        self._message_count = 0
        self._start_time = 0
        self._end_time = 0
        self._metadata_count = 0
        self._chunk_count = 0

    # -- the data section ----------------------------------------------------------------------

    def start(self, profile: str = "", library: str = "") -> None:
        """The magic and the Header record."""
        if self._started:
            raise McapWriteError("start() was already called")
        self._started = True
        self._stream.write(MAGIC + _record(OP_HEADER, _string(profile) + _string(library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """A Schema record (into the open chunk, as it will precede its channels' messages); its id."""
        self._check()
        schema_id = len(self._schemas) + 1
        record = _record(
            OP_SCHEMA, _U16.pack(schema_id) + _string(name) + _string(encoding) + _U32.pack(len(data)) + data
        )
        self._schemas.append(record)
        self._chunk += record
        return schema_id

    def register_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: Mapping[str, str] | None = None
    ) -> int:
        """A Channel record (into the open chunk); its id."""
        self._check()
        if not 0 <= schema_id <= len(self._schemas):
            raise McapWriteError(f"channel {topic}: schema id {schema_id} was not registered")
        channel_id = len(self._channels) + 1
        content = (
            _U16.pack(channel_id)
            + _U16.pack(schema_id)
            + _string(topic)
            + _string(message_encoding)
            + _string_map(metadata or {})
        )
        record = _record(OP_CHANNEL, content)
        self._channels.append(record)
        self._chunk += record
        return channel_id

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """A Metadata record, outside any chunk, and its index for the summary."""
        self._check()
        offset = self._stream.tell()
        record = _record(OP_METADATA, _string(name) + _string_map(data))
        self._stream.write(record)
        self._metadata_count += 1
        self._metadata_indexes.append(
            _record(OP_METADATA_INDEX, _U64.pack(offset) + _U64.pack(len(record)) + _string(name))
        )

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        """One Message record into the open chunk (the hot path: no checks beyond what struct does)."""
        chunk = self._chunk
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index += (log_time, len(chunk))
        chunk += _MESSAGE.pack(OP_MESSAGE, _MESSAGE_FIELDS + len(data), channel_id, sequence, log_time, publish_time)
        chunk += data
        self._chunk_messages += 1

    def flush(self) -> None:
        """Close the open chunk (if it holds a message) with its message indexes, and flush the stream."""
        self._check()
        self._close_chunk()
        self._stream.flush()

    def _close_chunk(self) -> None:
        if not self._chunk_messages:
            return
        for channel_id in self._index:
            if channel_id < 1 or channel_id > len(self._channels):
                raise McapWriteError(f"a message names channel {channel_id}, which was not registered")
        data = bytes(self._chunk)
        times = [t for index in self._index.values() for t in index[0::2]]
        first, last = min(times), max(times)
        compressed = data if self._compress is None else self._compress(data)
        header = (
            _U64.pack(first)
            + _U64.pack(last)
            + _U64.pack(len(data))
            + _U32.pack(zlib.crc32(data))
            + _string(self._compression)
            + _U64.pack(len(compressed))
        )
        stream = self._stream
        chunk_start = stream.tell()
        stream.write(_RECORD.pack(OP_CHUNK, len(header) + len(compressed)) + header)
        stream.write(compressed)
        chunk_length = stream.tell() - chunk_start
        offsets = bytearray()
        indexes = bytearray()
        index_start = chunk_start + chunk_length
        for channel_id, index in self._index.items():
            offsets += _U16.pack(channel_id) + _U64.pack(index_start + len(indexes))
            pairs = struct.pack(f"<{len(index)}Q", *index)
            indexes += _record(OP_MESSAGE_INDEX, _U16.pack(channel_id) + _U32.pack(len(pairs)) + pairs)
            counts = self._channel_counts
            counts[channel_id] = counts.get(channel_id, 0) + len(index) // 2
        stream.write(indexes)
        self._chunk_indexes.append(
            _record(
                OP_CHUNK_INDEX,
                _U64.pack(first)
                + _U64.pack(last)
                + _U64.pack(chunk_start)
                + _U64.pack(chunk_length)
                + _U32.pack(len(offsets))
                + bytes(offsets)
                + _U64.pack(len(indexes))
                + _string(self._compression)
                + _U64.pack(len(compressed))
                + _U64.pack(len(data)),
            )
        )
        if self._message_count == 0:
            self._start_time, self._end_time = first, last
        else:
            self._start_time, self._end_time = min(self._start_time, first), max(self._end_time, last)
        self._message_count += self._chunk_messages
        self._chunk_count += 1
        self._chunk = bytearray()
        self._index = {}
        self._chunk_messages = 0

    # -- the summary ---------------------------------------------------------------------------

    def finish(self) -> None:
        """The last chunk, DataEnd, the summary (schemas, channels, statistics, indexes, offsets), the footer."""
        self._check()
        self._close_chunk()
        stream = self._stream
        stream.write(_record(OP_DATA_END, _U32.pack(0)))  # data-section CRC not computed (0: "not available")
        summary_start = stream.tell()
        summary = bytearray()
        groups: list[tuple[int, int, int]] = []

        def group(opcode: int, records: list[bytes]) -> None:
            begin = len(summary)
            for r in records:
                summary.extend(r)
            groups.append((opcode, summary_start + begin, len(summary) - begin))

        group(OP_SCHEMA, self._schemas)
        group(OP_CHANNEL, self._channels)
        group(OP_STATISTICS, [self._statistics()])
        group(OP_CHUNK_INDEX, self._chunk_indexes)
        group(OP_ATTACHMENT_INDEX, [])
        group(OP_METADATA_INDEX, self._metadata_indexes)
        offsets_start = summary_start + len(summary)
        for opcode, begin, length in groups:
            summary += _record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", opcode, begin, length))
        footer_fields = struct.pack("<BQQQ", OP_FOOTER, 20, summary_start, offsets_start)
        crc = zlib.crc32(footer_fields, zlib.crc32(summary))
        stream.write(bytes(summary) + footer_fields + _U32.pack(crc) + MAGIC)
        self._finished = True

    def _statistics(self) -> bytes:
        counts = b"".join(_U16.pack(c) + _U64.pack(n) for c, n in self._channel_counts.items())
        content = (
            _U64.pack(self._message_count)
            + _U16.pack(len(self._schemas))
            + _U32.pack(len(self._channels))
            + _U32.pack(0)  # attachments
            + _U32.pack(self._metadata_count)
            + _U32.pack(self._chunk_count)
            + _U64.pack(self._start_time)
            + _U64.pack(self._end_time)
            + _U32.pack(len(counts))
            + counts
        )
        return _record(OP_STATISTICS, content)

    def _check(self) -> None:
        if not self._started:
            raise McapWriteError("start() must come first")
        if self._finished:
            raise McapWriteError("the file is already finished")
