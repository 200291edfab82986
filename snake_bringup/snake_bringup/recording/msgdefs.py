"""Full ros2msg definitions and type hashes of installed interfaces, read from <prefix>/share/<pkg>/msg."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

# The separator rosbag2 (LocalMessageDefinitionSource) writes between the definitions of a type's
# dependencies; mcap_ros2, rosbags and Foxglove split on it.
SEPARATOR = "=" * 80

PRIMITIVES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)


class MsgDefError(Exception):
    """A message type whose .msg definition cannot be found or is not understood."""


def default_search_paths() -> list[Path]:
    """Where interface packages live: this interpreter's prefix, then AMENT_PREFIX_PATH."""
    prefixes = [Path(sys.prefix)]
    prefixes += [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    seen: list[Path] = []
    for prefix in prefixes:
        share = prefix / "share"
        if share.is_dir() and share not in seen:
            seen.append(share)
    return seen


def split_type(type_name: str) -> tuple[str, str, str]:
    """'pkg/msg/Type' or 'pkg/Type' into (pkg, 'msg', Type)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise MsgDefError(f"message type {type_name!r} is not of the form pkg/msg/Type")


def dependencies(text: str, package: str) -> set[str]:
    """Non-primitive field types named in a .msg text, as 'pkg/Type'."""
    deps: set[str] = set()
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        base = line.split()[0].split("[", 1)[0].split("<=", 1)[0]
        if base in PRIMITIVES:
            continue
        if "/" in base:
            deps.add(base)
        elif base == "Header":
            # rosidl reads a bare Header as std_msgs/Header.
            deps.add("std_msgs/Header")
        else:
            deps.add(f"{package}/{base}")
    return deps


@dataclass
class MessageDefinitions:
    """Looks up .msg files and builds the dependency-expanded text a ros2msg schema holds."""

    search_paths: Sequence[Path] = field(default_factory=default_search_paths)
    _texts: dict[str, str] = field(default_factory=dict, init=False, repr=False)

    def _find(self, type_name: str, ext: str) -> Path | None:
        pkg, sub, name = split_type(type_name)
        for share in self.search_paths:
            path = Path(share) / pkg / sub / f"{name}.{ext}"
            if path.is_file():
                return path
        return None

    def text(self, type_name: str) -> str:
        """The .msg file of one type, as written."""
        pkg, _, name = split_type(type_name)
        key = f"{pkg}/{name}"
        if key not in self._texts:
            path = self._find(type_name, "msg")
            if path is None:
                where = ", ".join(str(p) for p in self.search_paths) or "(no share directories)"
                raise MsgDefError(f"no .msg definition of {type_name} under {where}")
            self._texts[key] = path.read_text(encoding="utf-8")
        return self._texts[key]

    def full_text(self, type_name: str) -> str:
        """The type's .msg text followed by every nested type's, depth first, as rosbag2 writes it."""
        seen: set[str] = set()

        def expand(name: str, depth: int) -> str:
            if depth > 50:
                raise MsgDefError(f"{type_name}: definitions nest deeper than 50 levels")
            pkg, _, _ = split_type(name)
            text = self.text(name)
            out = text
            for dep in sorted(dependencies(text, pkg)):
                if dep not in seen:
                    seen.add(dep)
                    out += f"\n{SEPARATOR}\nMSG: {dep}\n" + expand(dep, depth + 1)
            return out

        return expand(type_name, 0)

    def type_hash(self, type_name: str) -> str:
        """The RIHS01 type description hash rosidl generated beside the .msg, or '' if none is installed."""
        path = self._find(type_name, "json")
        if path is None:
            return ""
        pkg, sub, name = split_type(type_name)
        try:
            hashes = json.loads(path.read_text(encoding="utf-8"))["type_hashes"]
        except (ValueError, KeyError, TypeError):
            return ""
        for entry in hashes:
            if isinstance(entry, dict) and entry.get("type_name") == f"{pkg}/{sub}/{name}":
                return str(entry.get("hash_string", ""))
        return ""
