"""The rosbag2 metadata.yaml (format version 9) of a one-file MCAP bag, and its crash-safe writing."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .qos import QosProfile, load_profiles

VERSION = 9
METADATA_FILE = "metadata.yaml"
# libyaml's safe loader when PyYAML has it (its wheels do): a trial's metadata.yaml parses ~20x faster
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class BagInfoError(Exception):
    """A metadata.yaml that is missing, unreadable or not a rosbag2 bag's."""


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag as metadata.yaml lists it."""

    name: str
    type: str
    message_count: int = 0
    offered_qos_profiles: tuple[QosProfile, ...] = ()
    type_description_hash: str = ""
    serialization_format: str = "cdr"


@dataclass(frozen=True)
class BagInfo:
    """Everything metadata.yaml says about a bag."""

    relative_file_paths: tuple[str, ...]
    topics: tuple[TopicInfo, ...] = ()
    starting_time_ns: int = 0
    duration_ns: int = 0
    custom_data: Mapping[str, str] = field(default_factory=dict)
    ros_distro: str = "jazzy"
    compression_format: str = ""
    compression_mode: str = ""
    storage_identifier: str = "mcap"

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics)

    def to_dict(self) -> dict[str, Any]:
        """The `rosbag2_bagfile_information` mapping."""
        return {
            "version": VERSION,
            "storage_identifier": self.storage_identifier,
            "duration": {"nanoseconds": int(self.duration_ns)},
            "starting_time": {"nanoseconds_since_epoch": int(self.starting_time_ns)},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.type,
                        "serialization_format": t.serialization_format,
                        "offered_qos_profiles": [q.to_dict() for q in t.offered_qos_profiles],
                        "type_description_hash": t.type_description_hash,
                    },
                    "message_count": t.message_count,
                }
                for t in self.topics
            ],
            "compression_format": self.compression_format,
            "compression_mode": self.compression_mode,
            "relative_file_paths": list(self.relative_file_paths),
            "files": [
                {
                    "path": path,
                    "starting_time": {"nanoseconds_since_epoch": int(self.starting_time_ns)},
                    "duration": {"nanoseconds": int(self.duration_ns)},
                    "message_count": self.message_count,
                }
                for path in self.relative_file_paths
            ],
            "custom_data": dict(self.custom_data),
            "ros_distro": self.ros_distro,
        }

    def dumps(self) -> str:
        """metadata.yaml's text."""
        return _dump({"rosbag2_bagfile_information": self.to_dict()})

    def serialized(self) -> str:
        """The text the MCAP `rosbag2` metadata record holds under `serialized_metadata`."""
        return _dump(self.to_dict()).strip()

    def write(self, bag_dir: Path) -> Path:
        """Replace bag_dir/metadata.yaml atomically, so a crash leaves the old or the new file, never half."""
        path = Path(bag_dir) / METADATA_FILE
        tmp = path.with_name(METADATA_FILE + ".tmp")
        with tmp.open("w", encoding="utf-8") as f:
            f.write(self.dumps())
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _fsync_dir(path.parent)
        return path


# libyaml's emitter writes the same text as the pure-Python one, five times faster (it runs per chunk).
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def _dump(data: Mapping[str, Any]) -> str:
    return str(yaml.dump(data, Dumper=_DUMPER, sort_keys=False))


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _topic(entry: Mapping[str, Any]) -> TopicInfo:
    meta = entry["topic_metadata"]
    return TopicInfo(
        name=str(meta["name"]),
        type=str(meta["type"]),
        message_count=int(entry.get("message_count", 0)),
        offered_qos_profiles=tuple(load_profiles(meta.get("offered_qos_profiles"))),
        type_description_hash=str(meta.get("type_description_hash", "")),
        serialization_format=str(meta.get("serialization_format", "cdr")),
    )


def read_info(bag_dir: Path) -> BagInfo:
    """Parse bag_dir/metadata.yaml."""
    return read_info_file(Path(bag_dir) / METADATA_FILE)


def read_info_file(path: Path) -> BagInfo:
    """Parse one rosbag2 metadata file (metadata.yaml, or the copy repair keeps)."""
    try:
        doc = yaml.load(path.read_text(encoding="utf-8"), Loader=_YAML_LOADER)
        info = doc["rosbag2_bagfile_information"]
        return BagInfo(
            relative_file_paths=tuple(str(p) for p in info["relative_file_paths"]),
            topics=tuple(_topic(t) for t in info.get("topics_with_message_count") or ()),
            starting_time_ns=int(info["starting_time"]["nanoseconds_since_epoch"]),
            duration_ns=int(info["duration"]["nanoseconds"]),
            custom_data={str(k): str(v) for k, v in (info.get("custom_data") or {}).items()},
            ros_distro=str(info.get("ros_distro", "")),
            compression_format=str(info.get("compression_format", "")),
            compression_mode=str(info.get("compression_mode", "")),
            storage_identifier=str(info.get("storage_identifier", "")),
        )
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError, AttributeError) as exc:
        raise BagInfoError(f"{path}: not a readable rosbag2 metadata.yaml ({exc!r})") from exc


def topic_infos(
    channels: Sequence[tuple[str, str, tuple[QosProfile, ...], str]], counts: Mapping[str, int]
) -> tuple[TopicInfo, ...]:
    """TopicInfo of each (name, type, qos, type hash) with its message count."""
    return tuple(
        TopicInfo(name=n, type=t, message_count=int(counts.get(n, 0)), offered_qos_profiles=q, type_description_hash=h)
        for n, t, q, h in channels
    )
