"""A damage-tolerant MCAP scanner: finds every intact chunk by its opcode and CRC, wherever damage lies."""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import lz4.frame  # type: ignore[import-untyped]
import zstandard

MAGIC = b"\x89MCAP0\r\n"

# Record opcodes of the MCAP specification (mcap.dev/spec, "Records").
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
MESSAGE_INDEX, CHUNK_INDEX, ATTACHMENT, ATTACHMENT_INDEX = 0x07, 0x08, 0x09, 0x0A
STATISTICS, METADATA, METADATA_INDEX, SUMMARY_OFFSET, DATA_END = 0x0B, 0x0C, 0x0D, 0x0E, 0x0F
# Records a writer puts only in the summary section (MCAP spec, "Summary Section").
SUMMARY_ONLY = frozenset((CHUNK_INDEX, ATTACHMENT_INDEX, STATISTICS, METADATA_INDEX, SUMMARY_OFFSET))
KNOWN_OPCODES = frozenset(range(0x01, 0x10))
CHUNK_FIXED = 8 + 8 + 8 + 4 + 4 + 8  # start, end, uncompressed size, crc, compression length, records length
FOOTER_LENGTH = 8 + 8 + 4
MESSAGE_FIXED = 2 + 4 + 8 + 8  # channel id, sequence, log time, publish time
# A chunk the recorder writes holds ~0.5 MiB; anything claiming more than this is a damaged length field.
MAX_CHUNK_BYTES = 1 << 30
COMPRESSIONS = ("", "zstd", "lz4")


class ScanError(Exception):
    """A file that cannot be read at all."""


class _BadError(Exception):
    """A candidate record that does not validate (internal: the scanner moves on)."""


@dataclass(frozen=True)
class SchemaRec:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class ChannelRec:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class MessageRec:
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass(frozen=True)
class MetadataRec:
    name: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class ChunkSpan:
    """One chunk that validated: where it lies in the file and what it held."""

    start: int
    end: int
    crc_checked: bool
    messages: tuple[MessageRec, ...]


@dataclass
class Scan:
    """What one MCAP file holds, damaged or not, in file order."""

    path: Path
    size: int = 0
    magic_ok: bool = False
    footer_ok: bool = False
    summary_trusted: bool = False
    chunks: list[ChunkSpan] = field(default_factory=list)
    # (offset, message) outside chunks: kept only in a file with no chunks (see _distrust_loose_messages)
    loose_messages: list[tuple[int, MessageRec]] = field(default_factory=list)
    # Definitions by trust: from CRC-checked chunks, from a CRC-checked summary, from elsewhere.
    schemas: dict[int, SchemaRec] = field(default_factory=dict)
    channels: dict[int, ChannelRec] = field(default_factory=dict)
    weak_schemas: dict[int, SchemaRec] = field(default_factory=dict)
    weak_channels: dict[int, ChannelRec] = field(default_factory=dict)
    metadata: list[MetadataRec] = field(default_factory=list)
    damaged: list[tuple[int, int]] = field(default_factory=list)  # [start, end) byte ranges that did not read

    @property
    def complete(self) -> bool:
        """Nothing damaged, and the file was finished (footer and closing magic)."""
        return self.magic_ok and self.footer_ok and not self.damaged

    @property
    def damaged_bytes(self) -> int:
        return sum(e - s for s, e in self.damaged)

    def messages(self) -> Iterator[MessageRec]:
        """Every message that read back, in file order."""
        loose = iter(self.loose_messages)
        pending = next(loose, None)
        for chunk in self.chunks:
            while pending is not None and pending[0] < chunk.start:
                yield pending[1]
                pending = next(loose, None)
            yield from chunk.messages
        while pending is not None:
            yield pending[1]
            pending = next(loose, None)


class _Cursor:
    """Strict little-endian reads inside [pos, end); any overrun or bad UTF-8 is _BadError."""

    __slots__ = ("buf", "end", "pos")

    def __init__(self, buf: bytes, pos: int, end: int) -> None:
        self.buf, self.pos, self.end = buf, pos, end

    def take(self, n: int) -> bytes:
        if n < 0 or self.pos + n > self.end:
            raise _BadError("overrun")
        out = self.buf[self.pos : self.pos + n]
        self.pos += n
        return out

    def fixed(self, fmt: str, n: int) -> int:
        if self.pos + n > self.end:
            raise _BadError("overrun")
        (value,) = struct.unpack_from(fmt, self.buf, self.pos)
        self.pos += n
        return int(value)

    def u16(self) -> int:
        return self.fixed("<H", 2)

    def u32(self) -> int:
        return self.fixed("<I", 4)

    def u64(self) -> int:
        return self.fixed("<Q", 8)

    def string(self) -> str:
        try:
            return self.take(self.u32()).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise _BadError("not UTF-8") from exc

    def mapping(self) -> dict[str, str]:
        length = self.u32()
        stop = self.pos + length
        if stop > self.end:
            raise _BadError("overrun")
        out: dict[str, str] = {}
        inner = _Cursor(self.buf, self.pos, stop)
        while inner.pos < stop:
            key = inner.string()
            out[key] = inner.string()
        self.pos = stop
        return out

    def done(self) -> None:
        if self.pos != self.end:
            raise _BadError("trailing bytes")


def _schema(c: _Cursor) -> SchemaRec:
    sid, name, encoding = c.u16(), c.string(), c.string()
    data = c.take(c.u32())
    c.done()
    if sid == 0:
        raise _BadError("schema id 0 is reserved")
    return SchemaRec(sid, name, encoding, data)


def _channel(c: _Cursor) -> ChannelRec:
    rec = ChannelRec(c.u16(), c.u16(), c.string(), c.string(), c.mapping())
    c.done()
    return rec


def _message(c: _Cursor) -> MessageRec:
    channel, sequence, log_time, publish_time = c.u16(), c.u32(), c.u64(), c.u64()
    return MessageRec(channel, sequence, log_time, publish_time, c.take(c.end - c.pos))


def _metadata(c: _Cursor) -> MetadataRec:
    rec = MetadataRec(c.string(), c.mapping())
    c.done()
    return rec


def _records(buf: bytes, pos: int, end: int) -> Iterator[tuple[int, int, _Cursor]]:
    """(opcode, offset, content cursor) of each record in [pos, end); _BadError where the framing breaks."""
    while pos < end:
        if pos + 9 > end:
            raise _BadError("a record header runs past the end")
        op = buf[pos]
        (length,) = struct.unpack_from("<Q", buf, pos + 1)
        stop = pos + 9 + length
        if op not in KNOWN_OPCODES or stop > end:
            raise _BadError(f"record at {pos}: opcode {op:#x}, length {length}")
        yield op, pos, _Cursor(buf, pos + 9, stop)
        pos = stop


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    try:
        if compression == "zstd":
            out = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        elif compression == "lz4":
            out = lz4.frame.decompress(data)
        else:
            out = data
    except Exception as exc:  # zstd and lz4 raise their own types for a corrupt frame
        raise _BadError(f"{compression or 'raw'} data does not decode: {exc}") from exc
    if len(out) != size:
        raise _BadError("uncompressed size differs from the chunk header")
    return bytes(out)


def _chunk(
    buf: bytes, pos: int, size: int, require_crc: bool = False, any_opcode: bool = False
) -> tuple[ChunkSpan, list[SchemaRec], list[ChannelRec]]:
    """Validate the candidate chunk at pos: framing, compression, CRC (when present, or required), every record.

    any_opcode accepts a damaged opcode byte (the caller knows from a CRC-checked chunk index that a
    chunk starts here).
    """
    if pos + 9 + CHUNK_FIXED > size or (buf[pos] != CHUNK and not any_opcode):
        raise _BadError("no room for a chunk")
    (length,) = struct.unpack_from("<Q", buf, pos + 1)
    stop = pos + 9 + length
    if length < CHUNK_FIXED or stop > size:
        raise _BadError("chunk length")
    c = _Cursor(buf, pos + 9, stop)
    start_t, end_t, raw_size, crc = c.u64(), c.u64(), c.u64(), c.u32()
    name_len = c.u32()
    if start_t > end_t or raw_size > MAX_CHUNK_BYTES or name_len > 8:
        raise _BadError("chunk header")
    try:
        compression = c.take(name_len).decode("ascii")
    except UnicodeDecodeError as exc:
        raise _BadError("compression name") from exc
    if compression not in COMPRESSIONS or c.u64() != stop - c.pos:
        raise _BadError("chunk compression or records length")
    raw = _decompress(compression, c.take(stop - c.pos), raw_size)
    if crc != 0 and zlib.crc32(raw) != crc:
        raise _BadError("chunk CRC")
    if crc == 0 and require_crc:
        raise _BadError("no chunk CRC in a file whose writer writes them")
    schemas: list[SchemaRec] = []
    channels: list[ChannelRec] = []
    messages: list[MessageRec] = []
    for op, _, inner in _records(raw, 0, len(raw)):
        if op == SCHEMA:
            schemas.append(_schema(inner))
        elif op == CHANNEL:
            channels.append(_channel(inner))
        elif op == MESSAGE:
            messages.append(_message(inner))
        else:  # a chunk holds schemas, channels and messages only (MCAP spec, "Chunk")
            raise _BadError(f"opcode {op:#x} inside a chunk")
    return ChunkSpan(pos, stop, crc != 0, tuple(messages)), schemas, channels


def _candidate_chunks(
    buf: bytes, size: int, require_crc: bool
) -> list[tuple[ChunkSpan, list[SchemaRec], list[ChannelRec]]]:
    """Every chunk that validates, by trying each chunk opcode byte that is not inside an accepted chunk."""
    found = []
    opcode = bytes([CHUNK])
    pos = buf.find(opcode, 0)
    while pos != -1:
        try:
            chunk = _chunk(buf, pos, size, require_crc)
        except _BadError:
            pos = buf.find(opcode, pos + 1)
            continue
        found.append(chunk)
        pos = buf.find(opcode, chunk[0].end)
    return found


def _find_chunks(buf: bytes, size: int, out: Scan) -> None:
    """Every chunk that validates; in a file that CRCs its chunks, a chunk without a CRC is damaged.

    A writer CRCs all of its chunks or none (the CRC is a writer option, not a per-chunk choice), so
    when some chunk's CRC holds, another's zero CRC is damage that zeroed it, and its content, which
    nothing then checks, is not trusted (seen in CI: a zeroed CRC field plus a flipped byte of a raw
    literal in the zstd frame gave a message that had never been recorded).
    """
    found = _candidate_chunks(buf, size, require_crc=False)
    checked = [c[0].crc_checked for c in found]
    if any(checked) and not all(checked):
        found = _candidate_chunks(buf, size, require_crc=True)
    for span, schemas, channels in found:
        out.chunks.append(span)
        target, ctarget = (out.schemas, out.channels) if span.crc_checked else (out.weak_schemas, out.weak_channels)
        for s in schemas:
            target.setdefault(s.id, s)
        for ch in channels:
            ctarget.setdefault(ch.id, ch)


def _footer(buf: bytes, size: int) -> tuple[int, int, int] | None:
    """(summary start, footer offset, summary CRC: 1 holds, 0 absent, -1 fails) of a finished file, else None."""
    at = size - len(MAGIC) - 9 - FOOTER_LENGTH
    if at < len(MAGIC) or buf[size - len(MAGIC) :] != MAGIC or buf[at] != FOOTER:
        return None
    op, length, summary_start, summary_offset_start, crc = struct.unpack_from("<BQQQI", buf, at)
    if length != FOOTER_LENGTH or summary_start > at:
        return None
    if summary_start and crc:
        check = zlib.crc32(buf[summary_start:at])
        check = zlib.crc32(struct.pack("<BQQQ", op, length, summary_start, summary_offset_start), check)
        return (summary_start, at, 1 if check == crc else -1)
    return (summary_start, at, 0)


def _check_framing(op: int, at: int, c: _Cursor, summary_start: int | None) -> None:
    """Records the scanner keeps nothing of must still parse, and lie where a writer puts them.

    Without this, one flipped bit in a chunk's opcode (0x06 to 0x07, 0x02 or 0x0E) made the whole
    chunk read as a record that is skipped, and the file as undamaged (seen in CI: 25 messages
    missing from a scan that called the file complete).
    """
    if op == HEADER:
        if at != len(MAGIC):
            raise _BadError("a header record after the start of the file")
        c.string(), c.string()
    elif op == FOOTER:
        raise _BadError("a footer record before the end of the file")
    elif op in SUMMARY_ONLY and (summary_start is None or at < summary_start):
        raise _BadError(f"summary record {op:#x} in the data section")
    elif op == MESSAGE_INDEX:
        c.u16()
        entries = c.u32()
        if entries % 16:  # (log time, offset) pairs
            raise _BadError("message index entries")
        c.take(entries)
    elif op == CHUNK_INDEX:
        c.u64(), c.u64(), c.u64(), c.u64()
        c.take(c.u32())  # message index offsets
        c.u64()
        c.string()
        c.u64(), c.u64()
    elif op == ATTACHMENT:
        c.u64(), c.u64(), c.string(), c.string()
        c.take(c.u64())
        c.u32()
    elif op == ATTACHMENT_INDEX:
        c.u64(), c.u64(), c.u64(), c.u64(), c.u64(), c.string(), c.string()
    elif op == STATISTICS:
        c.u64(), c.u16(), c.u32(), c.u32(), c.u32(), c.u32(), c.u64(), c.u64()
        counts = c.u32()
        if counts % 10:  # (channel id, count) pairs
            raise _BadError("statistics channel counts")
        c.take(counts)
    elif op == METADATA_INDEX:
        c.u64(), c.u64(), c.string()
    elif op == SUMMARY_OFFSET:
        c.fixed("<B", 1), c.u64(), c.u64()
    elif op == DATA_END:
        c.u32()
    else:
        return
    c.done()


def _walk_gap(
    buf: bytes, start: int, end: int, out: Scan, summary: tuple[int, int] | None, summary_start: int | None
) -> None:
    """Read the records between two accepted chunks; where the framing breaks, the rest of the gap is damage."""
    pos = start
    try:
        for op, at, c in _records(buf, start, end):
            pos = at
            trusted_summary = summary is not None and summary[0] <= at < summary[1]
            if op == CHUNK:
                raise _BadError("a chunk that did not validate")
            if op == SCHEMA:
                s = _schema(c)
                (out.schemas if trusted_summary else out.weak_schemas).setdefault(s.id, s)
            elif op == CHANNEL:
                ch = _channel(c)
                (out.channels if trusted_summary else out.weak_channels).setdefault(ch.id, ch)
            elif op == MESSAGE:
                out.loose_messages.append((at, _message(c)))
            elif op == METADATA:
                out.metadata.append(_metadata(c))
            else:
                _check_framing(op, at, c, summary_start)
            pos = c.end
    except _BadError:
        out.damaged.append((pos, end))


def _chunk_index(c: _Cursor) -> tuple[int, int]:
    """(chunk start offset, chunk length) of a chunk index record."""
    c.u64(), c.u64()
    return c.u64(), c.u64()


def _recover_indexed_chunks(buf: bytes, size: int, out: Scan, summary: tuple[int, int]) -> None:
    """Chunks a CRC-checked summary names but the opcode search missed: a damaged opcode byte.

    The chunk's own CRC still checks its content, so its messages are kept; the opcode byte is
    damage (other readers walk the file by opcode), so the file is not complete.
    """
    accepted = {chunk.start: chunk.end for chunk in out.chunks}
    try:
        named = [_chunk_index(c) for op, _, c in _records(buf, summary[0], summary[1]) if op == CHUNK_INDEX]
    except _BadError:
        return
    for start, length in named:
        if start in accepted or start + length > summary[0]:
            continue
        if any(s < start + length and start < e for s, e in accepted.items()):
            continue
        try:
            span, schemas, channels = _chunk(buf, start, size, require_crc=True, any_opcode=True)
        except _BadError:
            continue  # the walk between accepted chunks reports it
        if span.end != start + length:
            continue
        out.chunks.append(span)
        accepted[span.start] = span.end
        for sc in schemas:
            out.schemas.setdefault(sc.id, sc)
        for ch in channels:
            out.channels.setdefault(ch.id, ch)
        out.damaged.append((start, start + 1))
    out.chunks.sort(key=lambda chunk: chunk.start)


def _merge(ranges: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Sorted byte ranges with overlaps joined, so no damaged byte counts twice."""
    merged: list[tuple[int, int]] = []
    for s, e in sorted(ranges):
        if merged and s <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], e))
        else:
            merged.append((s, e))
    return merged


def _distrust_loose_messages(out: Scan) -> None:
    """In a chunked file, a message record outside every chunk is damage, not a message.

    A writer chunks all of its messages or none (chunking, like the CRC, is a writer option), and a
    record between chunks carries no CRC. One flipped bit turns a message index (opcode 0x07) into a
    message (0x05) whose fields are index entries (seen in CI: a message that had never been
    recorded). So its bytes are reported as damaged and nothing of it is kept.
    """
    for at, message in out.loose_messages:
        out.damaged.append((at, at + 9 + MESSAGE_FIXED + len(message.data)))
    out.loose_messages.clear()


def scan_bytes(buf: bytes, path: Path | str = "") -> Scan:
    """Scan an MCAP image: every intact chunk, the records between them, and where the damage is."""
    size = len(buf)
    out = Scan(Path(path), size=size)
    out.magic_ok = buf[: len(MAGIC)] == MAGIC
    footer = _footer(buf, size)
    out.footer_ok = footer is not None
    out.summary_trusted = footer is not None and footer[0] > 0 and footer[2] == 1
    _find_chunks(buf, size, out)
    summary = (footer[0], footer[1]) if out.summary_trusted and footer is not None else None
    if summary is not None:
        _recover_indexed_chunks(buf, size, out, summary)
    body_end = footer[1] if footer is not None else size
    edges = [len(MAGIC) if out.magic_ok else 0]
    for chunk in out.chunks:
        edges += [chunk.start, chunk.end]
    edges.append(body_end)
    summary_start = footer[0] if footer is not None and footer[0] > 0 else None
    for gap_start, gap_end in zip(edges[::2], edges[1::2], strict=True):
        if gap_end > gap_start:
            _walk_gap(buf, gap_start, gap_end, out, summary, summary_start)
    if out.chunks and out.loose_messages:
        _distrust_loose_messages(out)
    if footer is not None and footer[0] > 0 and footer[2] < 0:
        out.damaged.append((footer[0], footer[1]))  # the summary fails its CRC: its definitions are not trusted
    out.damaged = _merge(out.damaged)
    return out


def scan_file(path: Path | str) -> Scan:
    """Scan one MCAP file (read whole: a trial's bag is tens of MB at most)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ScanError(f"{path}: cannot read ({exc.strerror})") from exc
    return scan_bytes(data, path)
