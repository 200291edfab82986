"""Read back what a bag's MCAP holds after a kill or damage, and write what is intact into a new file beside it."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from mcap.writer import CompressionType, Writer

from .baginfo import METADATA_FILE, BagInfo, BagInfoError, TopicInfo, read_info, read_info_file
from .mcapscan import ChannelRec, MessageRec, Scan, ScanError, SchemaRec, scan_file
from .msgdefs import MessageDefinitions, MsgDefError
from .qos import QosError, dump_profiles, load_profiles

LIBRARY = "snake_bringup.recording.repair"
REPAIRED = ".repaired"
ORIGINAL_METADATA = METADATA_FILE + ".orig"


class RepairError(Exception):
    """A bag directory with no MCAP file, one where nothing reads back, or an output that already exists."""


@dataclass
class ReadBack:
    """What reads back from one MCAP file: per-topic counts, times, and what (if anything) is damaged."""

    path: Path
    complete: bool = False
    error: str = ""
    counts: dict[str, int] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)  # topic -> its schema name
    start_ns: int = 0
    end_ns: int = 0
    chunks: int = 0

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def topic_counts(self) -> dict[str, int]:
        return dict(self.counts)


def describe_damage(found: Scan) -> str:
    """One line on why a file is not complete ('' when it is)."""
    if found.complete:
        return ""
    parts = []
    if not found.magic_ok:
        parts.append("no MCAP magic at the start")
    if found.damaged:
        first = found.damaged[0][0]
        parts.append(
            f"{found.damaged_bytes} bytes in {len(found.damaged)} region(s) do not read (first at byte {first})"
        )
    if not found.footer_ok:
        parts.append("no footer (the writer did not finish)")
    return "; ".join(parts)


@dataclass(frozen=True)
class _Resolved:
    """The channels and schemas a repaired file is written with, and the messages it keeps."""

    schemas: dict[int, SchemaRec]
    channels: dict[int, ChannelRec]
    messages: list[MessageRec]
    dropped: int
    rebuilt: tuple[str, ...]


def _fallback_channels(
    found: Scan, missing: set[int], old: BagInfo | None
) -> tuple[dict[int, SchemaRec], dict[int, ChannelRec]]:
    """Channels whose definition was in a damaged chunk, rebuilt from metadata.yaml.

    The recorder registers topics in metadata.yaml's order and MCAP numbers channels from 1 in
    registration order, so channel id k is metadata.yaml's k-th topic. The definition text comes
    from the installed .msg files.
    """
    schemas: dict[int, SchemaRec] = {}
    channels: dict[int, ChannelRec] = {}
    if old is None:
        return schemas, channels
    known_topics = {c.topic for c in found.channels.values()} | {c.topic for c in found.weak_channels.values()}
    definitions = MessageDefinitions()
    next_schema = max([0, *found.schemas, *found.weak_schemas]) + 1
    for cid in sorted(missing):
        if not 1 <= cid <= len(old.topics):
            continue
        topic = old.topics[cid - 1]
        if topic.name in known_topics:
            continue
        try:
            text = definitions.full_text(topic.type)
        except MsgDefError:
            continue
        schemas[next_schema] = SchemaRec(next_schema, topic.type, "ros2msg", text.encode("utf-8"))
        metadata = {
            "offered_qos_profiles": dump_profiles(topic.offered_qos_profiles),
            "topic_type_hash": topic.type_description_hash,
        }
        channels[cid] = ChannelRec(cid, next_schema, topic.name, topic.serialization_format, metadata)
        next_schema += 1
    return schemas, channels


def _resolve(found: Scan, old: BagInfo | None) -> _Resolved:
    schemas = {**found.weak_schemas, **found.schemas}
    channels = {**found.weak_channels, **found.channels}
    messages = list(found.messages())
    missing = {m.channel_id for m in messages} - set(channels)
    rebuilt: tuple[str, ...] = ()
    if missing:
        more_schemas, more_channels = _fallback_channels(found, missing, old)
        schemas.update(more_schemas)
        channels.update(more_channels)
        rebuilt = tuple(c.topic for c in more_channels.values())
    kept = [m for m in messages if m.channel_id in channels]
    return _Resolved(schemas, channels, kept, len(messages) - len(kept), rebuilt)


def _counts(channels: Mapping[int, ChannelRec], messages: list[MessageRec]) -> dict[str, int]:
    counts = {c.topic: 0 for c in channels.values()}
    for m in messages:
        topic = channels[m.channel_id].topic
        counts[topic] = counts.get(topic, 0) + 1
    return counts


def scan(path: Path | str) -> ReadBack:
    """What reads back from an MCAP file (every chunk that validates, wherever the damage is)."""
    try:
        found = scan_file(path)
    except ScanError as exc:
        raise RepairError(str(exc)) from exc
    resolved = _resolve(found, None)
    times = [m.log_time for m in resolved.messages]
    return ReadBack(
        path=Path(path),
        complete=found.complete,
        error=describe_damage(found),
        counts=_counts(resolved.channels, resolved.messages),
        types={
            c.topic: resolved.schemas[c.schema_id].name
            for c in resolved.channels.values()
            if c.schema_id in resolved.schemas
        },
        start_ns=min(times, default=0),
        end_ns=max(times, default=0),
        chunks=len(found.chunks),
    )


def find_mcap(bag_dir: Path) -> Path:
    """The bag's MCAP file: the one metadata.yaml names, else the only (unrepaired) *.mcap in the directory."""
    bag_dir = Path(bag_dir)
    try:
        for name in read_info(bag_dir).relative_file_paths:
            if (bag_dir / name).is_file():
                return bag_dir / name
    except BagInfoError:
        pass
    found = sorted(bag_dir.glob("*.mcap"))
    originals = [p for p in found if REPAIRED not in p.name]
    if len(found) == 1:
        return found[0]
    if len(originals) == 1:
        return originals[0]
    raise RepairError(f"{bag_dir}: expected one .mcap file, found {[p.name for p in found] or 'none'}")


def _topics(resolved: _Resolved, counts: Mapping[str, int]) -> tuple[TopicInfo, ...]:
    topics = []
    for channel in resolved.channels.values():
        schema = resolved.schemas.get(channel.schema_id)
        try:
            qos = tuple(load_profiles(channel.metadata.get("offered_qos_profiles", "")))
        except QosError:
            qos = ()
        topics.append(
            TopicInfo(
                name=channel.topic,
                type=schema.name if schema else "",
                message_count=counts.get(channel.topic, 0),
                offered_qos_profiles=qos,
                type_description_hash=channel.metadata.get("topic_type_hash", ""),
                serialization_format=channel.message_encoding,
            )
        )
    return tuple(topics)


def _info(resolved: _Resolved, mcap_name: str, custom: Mapping[str, str], distro: str) -> BagInfo:
    times = [m.log_time for m in resolved.messages]
    start = min(times, default=0)
    return BagInfo(
        relative_file_paths=(mcap_name,),
        topics=_topics(resolved, _counts(resolved.channels, resolved.messages)),
        starting_time_ns=start,
        duration_ns=max(times, default=0) - start,
        custom_data=dict(custom),
        ros_distro=distro,
    )


def _write_mcap(dest: Path, found: Scan, resolved: _Resolved, info: BagInfo) -> None:
    """Write the kept records as a finished MCAP: to a temporary name first, so dest is whole or absent."""
    tmp = dest.with_name(dest.name + ".tmp")
    with tmp.open("xb") as out:
        writer = Writer(out, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library=LIBRARY)
        schema_ids: dict[int, int] = {}
        for sid, schema in resolved.schemas.items():
            schema_ids[sid] = writer.register_schema(schema.name, schema.encoding, schema.data)
        channel_ids = {
            cid: writer.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), dict(c.metadata))
            for cid, c in resolved.channels.items()
        }
        for record in found.metadata:
            if record.name != "rosbag2":  # rewritten below to describe this file, not the damaged one
                writer.add_metadata(record.name, dict(record.metadata))
        for m in resolved.messages:
            writer.add_message(
                channel_ids[m.channel_id],
                log_time=m.log_time,
                data=m.data,
                publish_time=m.publish_time,
                sequence=m.sequence,
            )
        writer.add_metadata("rosbag2", {"serialized_metadata": info.serialized(), "ROS_DISTRO": info.ros_distro})
        writer.finish()  # type: ignore[no-untyped-call]
        out.flush()
        os.fsync(out.fileno())
    os.replace(tmp, dest)


def _free_name(directory: Path, stem: str) -> Path:
    candidate = directory / f"{stem}{REPAIRED}.mcap"
    n = 2
    while candidate.exists() or candidate.with_name(candidate.name + ".tmp").exists():
        candidate = directory / f"{stem}{REPAIRED}-{n}.mcap"
        n += 1
    return candidate


@dataclass(frozen=True)
class RepairReport:
    """What `repair` found and did."""

    bag: Path
    source: Path
    was_complete: bool
    rewrote_mcap: bool
    output: Path | None  # the MCAP written (None when the source was whole and only metadata.yaml was refreshed)
    message_count: int
    counts: dict[str, int]
    error: str
    chunks: int = 0
    damaged_bytes: int = 0
    dropped: int = 0  # messages read back whose channel could not be named
    rebuilt_topics: tuple[str, ...] = ()
    claimed: int | None = None  # message count the old metadata.yaml claimed

    def lines(self) -> list[str]:
        """What `snake bag repair` prints."""
        head = f"{self.source}: " + ("complete" if self.was_complete else self.error)
        out = [head]
        if self.output is not None:
            out.append(f"wrote {self.output} ({self.message_count} messages from {self.chunks} intact chunk(s))")
        else:
            out.append(f"refreshed {self.bag / METADATA_FILE} ({self.message_count} messages); the MCAP is unchanged")
        if self.claimed is not None and self.claimed > self.message_count:
            out.append(f"metadata.yaml had claimed {self.claimed} messages: {self.claimed - self.message_count} lost")
        if self.rebuilt_topics:
            out.append(
                f"channels rebuilt from metadata.yaml (their definition was damaged): {', '.join(self.rebuilt_topics)}"
            )
        if self.dropped:
            out.append(f"{self.dropped} readable message(s) dropped: their channel is unknown")
        return out


def _metadata_of(bag_dir: Path, found: Scan) -> tuple[BagInfo | None, dict[str, str], str]:
    old: BagInfo | None = None
    custom: dict[str, str] = {}
    distro = "jazzy"
    for candidate in (bag_dir / ORIGINAL_METADATA, bag_dir / METADATA_FILE):
        if old is None and candidate.is_file():
            try:
                old = read_info_file(candidate)
            except BagInfoError:
                old = None
    if old is not None:
        custom, distro = dict(old.custom_data), old.ros_distro or distro
    for record in found.metadata:
        if record.name == "trial":
            custom = dict(record.metadata)
    return old, custom, distro


def repair(bag_dir: Path | str, out: Path | str | None = None) -> RepairReport:
    """Keep everything of a bag that reads back, without ever changing its MCAP file.

    A whole MCAP only gets a fresh metadata.yaml. A killed or damaged one is scanned for every chunk
    that validates (its CRC where present) wherever the damage lies; their messages, with the trial
    metadata, go into a new finished file: `<name>.repaired.mcap` beside the original (metadata.yaml
    then names it; the old one is kept as metadata.yaml.orig), or a new bag directory `out`.
    """
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise RepairError(f"{bag_dir} is not a bag directory")
    source = find_mcap(bag_dir)
    try:
        found = scan_file(source)
    except ScanError as exc:
        raise RepairError(str(exc)) from exc
    if not found.magic_ok and not found.chunks:
        raise RepairError(f"{source}: not an MCAP file, nothing reads back")
    old, custom, distro = _metadata_of(bag_dir, found)
    resolved = _resolve(found, old)
    claimed = old.message_count if old is not None else None
    target_dir = bag_dir if out is None else Path(out)
    if out is not None:
        if target_dir.exists() and (not target_dir.is_dir() or any(target_dir.iterdir())):
            raise RepairError(f"{target_dir} already exists and is not an empty directory; nothing is overwritten")
        target_dir.mkdir(parents=True, exist_ok=True)
    output: Path | None = None
    if found.complete and out is None:
        info = _info(resolved, source.name, custom, distro)
    else:
        output = _free_name(target_dir, source.stem) if out is None else target_dir / f"{target_dir.name}_0.mcap"
        info = _info(resolved, output.name, custom, distro)
        _write_mcap(output, found, resolved, info)
        if out is None and (bag_dir / METADATA_FILE).is_file() and not (bag_dir / ORIGINAL_METADATA).exists():
            os.replace(bag_dir / METADATA_FILE, bag_dir / ORIGINAL_METADATA)
    info.write(target_dir)
    return RepairReport(
        bag=target_dir,
        source=source,
        was_complete=found.complete,
        rewrote_mcap=output is not None,
        output=output,
        message_count=len(resolved.messages),
        counts=_counts(resolved.channels, resolved.messages),
        error=describe_damage(found),
        chunks=len(found.chunks),
        damaged_bytes=found.damaged_bytes,
        dropped=resolved.dropped,
        rebuilt_topics=resolved.rebuilt,
        claimed=claimed,
    )


__all__ = ["METADATA_FILE", "ReadBack", "RepairError", "RepairReport", "describe_damage", "find_mcap", "repair", "scan"]
