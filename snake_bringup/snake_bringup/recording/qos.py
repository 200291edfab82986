"""Offered QoS profiles as rosbag2 (metadata version 9) writes them into metadata.yaml and MCAP channels."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

# rmw's RMW_DURATION_INFINITE; rosbag2 writes it as {sec: 9223372036, nsec: 854775807}.
INFINITE_NS = 9223372036854775807

HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
LIVELINESS = ("system_default", "automatic", "", "manual_by_topic", "unknown", "best_available")


class QosError(Exception):
    """A QoS policy value outside what rmw defines."""


def _policy(table: tuple[str, ...], value: int | str, what: str) -> str:
    if isinstance(value, str):
        if value not in table or not value:
            raise QosError(f"{what} {value!r} is not one of {[v for v in table if v]}")
        return value
    if not 0 <= value < len(table) or not table[value]:
        raise QosError(f"{what} {value} is not an rmw {what} policy")
    return table[value]


def _duration(ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


@dataclass(frozen=True)
class QosProfile:
    """One publisher's offered QoS; policies are rmw enum values or rosbag2's lower-case names."""

    history: int | str = "keep_last"
    depth: int = 10
    reliability: int | str = "reliable"
    durability: int | str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: int | str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The mapping rosbag2 stores for this profile."""
        return {
            "history": _policy(HISTORY, self.history, "history"),
            "depth": int(self.depth),
            "reliability": _policy(RELIABILITY, self.reliability, "reliability"),
            "durability": _policy(DURABILITY, self.durability, "durability"),
            "deadline": _duration(self.deadline_ns),
            "lifespan": _duration(self.lifespan_ns),
            "liveliness": _policy(LIVELINESS, self.liveliness, "liveliness"),
            "liveliness_lease_duration": _duration(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> QosProfile:
        """Read back one profile from metadata.yaml or channel metadata."""

        def ns(key: str) -> int:
            value = data.get(key) or {}
            return int(value.get("sec", 0)) * 1_000_000_000 + int(value.get("nsec", 0))

        return cls(
            history=data.get("history", "unknown"),
            depth=int(data.get("depth", 0)),
            reliability=data.get("reliability", "unknown"),
            durability=data.get("durability", "unknown"),
            deadline_ns=ns("deadline"),
            lifespan_ns=ns("lifespan"),
            liveliness=data.get("liveliness", "unknown"),
            liveliness_lease_duration_ns=ns("liveliness_lease_duration"),
            avoid_ros_namespace_conventions=bool(data.get("avoid_ros_namespace_conventions", False)),
        )


# libyaml's emitter writes the same text as PyYAML's (test_provenance) at a fifth of the cost; a bag
# dumps the profiles of every topic when it opens
SAFE_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def dump_profiles(profiles: Sequence[QosProfile]) -> str:
    """The YAML string of the `offered_qos_profiles` channel metadata ('' when none are known)."""
    if not profiles:
        return ""
    data = [p.to_dict() for p in profiles]
    return str(yaml.dump(data, Dumper=SAFE_DUMPER, default_flow_style=False, sort_keys=False)).strip()


def load_profiles(text: str | Sequence[Mapping[str, Any]] | None) -> list[QosProfile]:
    """Parse `offered_qos_profiles` from its YAML string or from an already-parsed list."""
    if not text:
        return []
    items = yaml.safe_load(text) if isinstance(text, str) else list(text)
    if not isinstance(items, list):
        raise QosError(f"offered_qos_profiles is not a list: {items!r}")
    return [QosProfile.from_dict(item) for item in items]
