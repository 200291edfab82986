"""Read back what a bag's MCAP holds, even after a kill, and make a killed bag whole again (reindex)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from .baginfo import METADATA_FILE, BagInfo, BagInfoError, TopicInfo, read_info
from .qos import QosError, load_profiles


class RepairError(Exception):
    """A bag directory with no MCAP file, or one whose header is unreadable."""


@dataclass
class ReadBack:
    """What reads back from one MCAP file, in file order, up to the first damaged record."""

    path: Path
    complete: bool = False
    error: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    counts: dict[int, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    records: int = 0

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def topic_counts(self) -> dict[str, int]:
        return {c.topic: self.counts.get(i, 0) for i, c in self.channels.items()}


def _records(path: Path, result: ReadBack) -> Iterator[Schema | Channel | Metadata | Message]:
    with path.open("rb") as f:
        reader = StreamReader(f, validate_crcs=True)
        try:
            for record in reader.records:
                result.records += 1
                if isinstance(record, Schema):
                    result.schemas[record.id] = record
                    yield record
                elif isinstance(record, Channel):
                    result.channels[record.id] = record
                    yield record
                elif isinstance(record, Metadata):
                    result.metadata.append(record)
                    yield record
                elif isinstance(record, Message):
                    if record.channel_id not in result.channels:
                        raise RepairError(f"message on unknown channel {record.channel_id}")
                    if not result.counts or result.message_count == 0:
                        result.start_ns = result.end_ns = record.log_time
                    result.counts[record.channel_id] = result.counts.get(record.channel_id, 0) + 1
                    result.start_ns = min(result.start_ns, record.log_time)
                    result.end_ns = max(result.end_ns, record.log_time)
                    yield record
                elif isinstance(record, Footer):
                    result.complete = True
        # A killed writer leaves a partial record at the tail: a short read, a chunk whose zstd frame
        # or CRC fails, or a bogus length. Everything before it is kept; why it stopped is reported.
        except Exception as exc:
            result.complete = False
            result.error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


def scan(path: Path) -> ReadBack:
    """Read every record that reads back (chunk CRCs checked) and count messages per channel."""
    result = ReadBack(Path(path))
    for _ in _records(result.path, result):
        pass
    return result


def find_mcap(bag_dir: Path) -> Path:
    """The bag's MCAP file: the one metadata.yaml names, else the only *.mcap in the directory."""
    bag_dir = Path(bag_dir)
    try:
        for name in read_info(bag_dir).relative_file_paths:
            if (bag_dir / name).is_file():
                return bag_dir / name
    except BagInfoError:
        pass
    found = sorted(bag_dir.glob("*.mcap"))
    if len(found) != 1:
        raise RepairError(f"{bag_dir}: expected one .mcap file, found {[p.name for p in found]}")
    return found[0]


def info_from(read: ReadBack, custom_data: dict[str, str], ros_distro: str = "jazzy") -> BagInfo:
    """metadata.yaml content describing exactly what `read` found."""
    topics = []
    for cid, channel in read.channels.items():
        schema = read.schemas.get(channel.schema_id)
        try:
            qos = tuple(load_profiles(channel.metadata.get("offered_qos_profiles", "")))
        except QosError:
            qos = ()
        topics.append(
            TopicInfo(
                name=channel.topic,
                type=schema.name if schema else "",
                message_count=read.counts.get(cid, 0),
                offered_qos_profiles=qos,
                type_description_hash=channel.metadata.get("topic_type_hash", ""),
                serialization_format=channel.message_encoding,
            )
        )
    return BagInfo(
        relative_file_paths=(read.path.name,),
        topics=tuple(topics),
        starting_time_ns=read.start_ns,
        duration_ns=max(0, read.end_ns - read.start_ns),
        custom_data=custom_data,
        ros_distro=ros_distro,
    )


@dataclass(frozen=True)
class RepairReport:
    """What `repair` found and did."""

    bag: Path
    was_complete: bool
    rewrote_mcap: bool
    message_count: int
    counts: dict[str, int]
    error: str


def _rewrite(src: Path, read: ReadBack) -> ReadBack:
    """Copy everything that reads back into a finished MCAP beside src, then swap it in."""
    tmp = src.with_name(src.name + ".repair")
    copied = ReadBack(src)
    with tmp.open("wb") as out:
        writer = Writer(out, compression=CompressionType.ZSTD)
        header_profile = "ros2"
        writer.start(profile=header_profile, library="snake_bringup.recording.repair")
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for record in _records(src, copied):
            if isinstance(record, Schema):
                schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
            elif isinstance(record, Channel):
                channel_ids[record.id] = writer.register_channel(
                    record.topic, record.message_encoding, schema_ids.get(record.schema_id, 0), dict(record.metadata)
                )
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
            else:
                writer.add_message(
                    channel_ids[record.channel_id],
                    log_time=record.log_time,
                    data=record.data,
                    publish_time=record.publish_time,
                    sequence=record.sequence,
                )
        writer.finish()  # type: ignore[no-untyped-call]
        out.flush()
        os.fsync(out.fileno())
    if copied.message_count != read.message_count:
        tmp.unlink()
        raise RepairError(f"{src}: the file changed while it was repaired")
    os.replace(tmp, src)
    return copied


def repair(bag_dir: Path | str, rewrite: bool = True) -> RepairReport:
    """Rewrite a bag's metadata.yaml from what its MCAP holds; with `rewrite`, also finish a killed MCAP.

    A killed recorder leaves an MCAP without summary and footer, which rosbags and `ros2 bag` refuse;
    `rewrite` copies every record that reads back into a complete file (the unreadable tail is gone
    either way). Trial metadata is taken from the MCAP `trial` record, else from the old metadata.yaml.
    """
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise RepairError(f"{bag_dir} is not a bag directory")
    mcap_path = find_mcap(bag_dir)
    read = scan(mcap_path)
    if read.records == 0:
        raise RepairError(f"{mcap_path}: not an MCAP file, nothing reads back ({read.error})")
    custom: dict[str, str] = {}
    distro = "jazzy"
    try:
        old = read_info(bag_dir)
        custom, distro = dict(old.custom_data), old.ros_distro or distro
    except BagInfoError:
        pass
    for record in read.metadata:
        if record.name == "trial":
            custom = dict(record.metadata)
    was_complete = read.complete
    rewrote = False
    if rewrite and not was_complete:
        read = _rewrite(mcap_path, read)
        rewrote = True
    info_from(read, custom, distro).write(bag_dir)
    return RepairReport(
        bag=bag_dir,
        was_complete=was_complete,
        rewrote_mcap=rewrote,
        message_count=read.message_count,
        counts=read.topic_counts(),
        error=read.error,
    )


__all__ = ["METADATA_FILE", "ReadBack", "RepairError", "RepairReport", "find_mcap", "info_from", "repair", "scan"]
