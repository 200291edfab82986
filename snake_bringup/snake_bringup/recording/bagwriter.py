"""A rosbag2 bag directory writer: metadata.yaml plus one zstd-chunked MCAP file, durable chunk by chunk."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from .baginfo import BagInfo, TopicInfo
from .cdr import CdrError, CdrTrimmer
from .mcapwrite import McapWriter
from .msgdefs import MessageDefinitions, MsgDefError, split_type
from .qos import QosProfile, dump_profiles

PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
TRIAL_METADATA = "trial"
LIBRARY = "snake_bringup.recording"


_NO_START = 1 << 63


class BagWriterError(Exception):
    """The bag cannot be created or written (existing directory, unknown topic, missing definition, closed)."""


@dataclass(frozen=True)
class Channel:
    """One registered topic: its MCAP channel id and what metadata.yaml says about it."""

    id: int
    name: str
    type: str
    qos: tuple[QosProfile, ...]
    type_hash: str


@dataclass(frozen=True)
class BagSummary:
    """What a bag holds at a moment (after close: all of it)."""

    path: Path
    mcap_path: Path
    message_count: int
    counts: Mapping[str, int]
    chunks: int
    starting_time_ns: int
    duration_ns: int
    complete: bool


@dataclass
class BagOptions:
    """How the bag is written; defaults keep at most ~1 s of data in memory."""

    chunk_size: int = 512 * 1024
    chunk_period: float = 1.0
    compression: str = "zstd"
    ros_distro: str = "jazzy"
    # Bytes from rclpy.serialization.serialize_message carry padding that rosbags rejects (see cdr.py);
    # bytes taken from DDS (raw subscriptions) are exact and need no trimming.
    trim_cdr: bool = False
    # 0: every closed chunk is fsync'd and metadata.yaml refreshed at once (the recorder: a crash loses at
    # most the open chunk). > 0: that happens at most this often (wall seconds) and at close; chunks
    # closed in between reach the page cache only. For the in-process runner, whose trial is rerun whole
    # if its process dies, an fsync per chunk buys nothing.
    sync_period: float = 0.0
    wall_clock: Callable[[], float] = field(default=time.monotonic)

    @classmethod
    def batch(cls) -> BagOptions:
        """A run redone whole if its process dies (an in-process trial): chunks close every 5 s of wall
        time or 512 KiB, fsync and metadata.yaml every 5 s and at close; no CDR trimming, since its
        messages never carry rclpy's padding (cdr.py)."""
        return cls(trim_cdr=False, chunk_period=5.0, sync_period=5.0)


class BagWriter:
    """Writes <path>/metadata.yaml and <path>/<name>_0.mcap as rosbag2's MCAP storage plugin does.

    Not thread-safe: one thread owns it (the recorder's writer thread, or an in-process campaign).
    Every chunk is fsync'd as it closes and metadata.yaml then refreshed, so a killed process leaves
    a bag directory whose chunks up to the last closed one read back (see `repair`).
    """

    def __init__(
        self,
        path: Path | str,
        custom_data: Mapping[str, str] | None = None,
        options: BagOptions | None = None,
        definitions: MessageDefinitions | None = None,
    ) -> None:
        self.path = Path(path)
        self.options = options or BagOptions()
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.definitions = definitions or MessageDefinitions()
        self._trimmer = CdrTrimmer(self.definitions) if self.options.trim_cdr else None
        if self.options.compression not in {"zstd", "lz4", ""}:
            raise BagWriterError(f"compression {self.options.compression!r} is not one of 'zstd', 'lz4', ''")
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagWriterError(
                f"{self.path} already exists and is not an empty directory; a bag is never overwritten"
            )
        self.path.mkdir(parents=True, exist_ok=True)
        self.mcap_path = self.path / f"{self.path.name}_0.mcap"
        self._file: BinaryIO = self.mcap_path.open("wb")
        # This class closes chunks itself (by size and by age) so that it fsyncs each one as it closes.
        self._mcap = McapWriter(self._file, compression=self.options.compression)
        self._mcap.start(profile=PROFILE, library=LIBRARY)
        if self.custom_data:
            self._mcap.add_metadata(TRIAL_METADATA, dict(self.custom_data))
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, Channel] = {}
        self._by_id: dict[int, Channel] = {}
        self._counts: dict[str, int] = {}
        self._durable_counts: dict[str, int] = {}
        self._durable_times = (0, 0)
        self._pending = 0
        self._pending_bytes = 0
        self._chunks = 0
        # no message yet: start above any time, end below, so the first message sets both
        self._start = _NO_START
        self._end = -1
        self._closed = False
        self._lookup: dict[str | int, Channel] = {}
        self._add = self._mcap.add_message
        self._chunk_size = self.options.chunk_size
        self._wall_clock = self.options.wall_clock
        self._last_flush = self._last_sync = self.options.wall_clock()
        if self.options.sync_period <= 0:
            self._sync()  # metadata.yaml from the start: the directory is a (still empty) bag at once

    # -- topics ------------------------------------------------------------------------------

    def add_topic(
        self,
        name: str,
        type_name: str,
        qos: Sequence[QosProfile] = (),
        definition: str | None = None,
        type_hash: str | None = None,
    ) -> int:
        """Register a topic; returns its channel id. The same name and type again returns the same id.

        `type_name` is 'pkg/msg/Type'. Without `definition` the full ros2msg text is built from the
        installed .msg files; without `type_hash` the RIHS01 hash is read from the installed .json.
        """
        self._check_open()
        split_type(type_name)
        existing = self._channels.get(name)
        if existing is not None:
            if existing.type != type_name:
                raise BagWriterError(f"topic {name} is already recorded as {existing.type}, not {type_name}")
            return existing.id
        if type_name not in self._schemas:
            try:
                text = definition if definition is not None else self.definitions.full_text(type_name)
            except MsgDefError as exc:
                raise BagWriterError(f"topic {name}: {exc}") from exc
            self._schemas[type_name] = self._mcap.register_schema(type_name, SCHEMA_ENCODING, text.encode("utf-8"))
        digest = type_hash if type_hash is not None else self.definitions.type_hash(type_name)
        profiles = tuple(qos)
        metadata = {"offered_qos_profiles": dump_profiles(profiles), "topic_type_hash": digest}
        channel_id = self._mcap.register_channel(name, MESSAGE_ENCODING, self._schemas[type_name], metadata)
        channel = Channel(channel_id, name, type_name, profiles, digest)
        self._channels[name] = channel
        self._by_id[channel_id] = channel
        self._lookup[name] = self._lookup[channel_id] = channel
        self._counts[name] = 0
        return channel_id

    @property
    def channels(self) -> Mapping[str, Channel]:
        return dict(self._channels)

    # -- messages ----------------------------------------------------------------------------

    def write(
        self, topic: str | int, data: bytes, log_time: int, publish_time: int | None = None, sequence: int = 0
    ) -> None:
        """Append one already-serialized CDR message; times are ns on the recorder's clock."""
        # The hot path of every recorded message: one lookup, the mcap record, a few sums.
        channel = self._lookup.get(topic)
        if channel is None or self._closed:
            self._check_open()
            raise BagWriterError(f"topic {topic!r} was not added with add_topic")
        if self._trimmer is not None:
            try:
                data = self._trimmer.trim(channel.type, data)
            except CdrError as exc:
                raise BagWriterError(f"topic {channel.name}: {exc}") from exc
        log_time = int(log_time)
        # McapWriter.add_message(channel_id, log_time, data, publish_time, sequence), positionally
        self._add(channel.id, log_time, data, log_time if publish_time is None else int(publish_time), sequence)
        # comparisons, not min()/max(): two builtin calls per message are measurable here
        if log_time < self._start:  # noqa: PLR1730
            self._start = log_time
        if log_time > self._end:  # noqa: PLR1730
            self._end = log_time
        self._counts[channel.name] += 1
        self._pending += 1
        self._pending_bytes += len(data) + 31  # a Message record's header: opcode, length, channel, sequence, times
        # the chunk's age is looked at every 32 messages: a clock call per message costs more than it tells
        if self._pending_bytes >= self._chunk_size or (
            not self._pending & 31 and self._wall_clock() - self._last_flush >= self.options.chunk_period
        ):
            self.flush()

    def poll(self) -> bool:
        """Close the open chunk if it is older than chunk_period; call it when idle. True if it flushed."""
        if self._closed:
            return False
        now = self.options.wall_clock()
        if self._pending == 0:
            # chunks closed since the last sync reach the disk once sync_period has passed, idle or not
            if self._durable_counts != self._counts and now - self._last_sync >= self.options.sync_period:
                self._sync()
                return True
            return False
        if now - self._last_flush < self.options.chunk_period:
            return False
        self.flush()
        return True

    def flush(self) -> None:
        """Close the open chunk; fsync the file and refresh metadata.yaml (every chunk, or per sync_period)."""
        self._check_open()
        if self._pending:
            self._mcap.flush()
            self._chunks += 1
        self._pending = 0
        self._pending_bytes = 0
        now = self.options.wall_clock()
        self._last_flush = now
        if self.options.sync_period <= 0 or now - self._last_sync >= self.options.sync_period:
            self._sync()

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())
        self._pending = 0
        self._pending_bytes = 0
        self._durable_counts = dict(self._counts)
        self._durable_times = self._times()
        self._last_flush = self._last_sync = self.options.wall_clock()
        self.info(durable=True).write(self.path)

    # -- state -------------------------------------------------------------------------------

    def info(self, durable: bool = False) -> BagInfo:
        """metadata.yaml's content: of everything written, or (durable) of what is on disk."""
        counts = self._durable_counts if durable else self._counts
        start, end = self._durable_times if durable else self._times()
        return BagInfo(
            relative_file_paths=(self.mcap_path.name,),
            topics=tuple(
                TopicInfo(
                    name=c.name,
                    type=c.type,
                    message_count=counts.get(c.name, 0),
                    offered_qos_profiles=c.qos,
                    type_description_hash=c.type_hash,
                )
                for c in self._channels.values()
            ),
            starting_time_ns=start,
            duration_ns=max(0, end - start),
            custom_data=self.custom_data,
            ros_distro=self.options.ros_distro,
        )

    def summary(self) -> BagSummary:
        return BagSummary(
            path=self.path,
            mcap_path=self.mcap_path,
            message_count=sum(self._counts.values()),
            counts=dict(self._counts),
            chunks=self._chunks,
            starting_time_ns=self._times()[0],
            duration_ns=max(0, self._times()[1] - self._times()[0]),
            complete=self._closed,
        )

    def _times(self) -> tuple[int, int]:
        """First and last log time so far, (0, 0) before the first message."""
        return (self._start, self._end) if self._end >= 0 else (0, 0)

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> BagSummary:
        """Write the last chunk, the rosbag2 metadata record, the MCAP summary, and metadata.yaml."""
        if self._closed:
            return self.summary()
        if self._pending:
            self._mcap.flush()
            self._chunks += 1
            self._pending = 0
        info = self.info()
        # rosbag2's MCAP plugin reads this record when metadata.yaml is missing (`ros2 bag reindex`).
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": info.serialized(), "ROS_DISTRO": info.ros_distro})
        self._mcap.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        self._closed = True
        info.write(self.path)
        return self.summary()

    def _check_open(self) -> None:
        if self._closed:
            raise BagWriterError(f"bag {self.path} is already closed")

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
