"""``snake bag info``: what ``ros2 bag info`` prints (files, size, duration, start/end, counts per topic)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from snake_bringup.recording.baginfo import BagInfo, BagInfoError, read_info
from snake_bringup.recording.mcapscan import ScanError, scan_file
from snake_bringup.recording.repair import RepairError, describe_damage, find_mcap, scan
from snake_core.argtypes import existing_dir

HELP = "print a bag's files, size, duration, start and end, and message count per topic (as ros2 bag info)"
LABEL = 19  # rosbag2's format_bag_meta_data aligns values after "Topic information: "


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", type=existing_dir, metavar="BAG", help="a bag directory (metadata.yaml and .mcap)")
    parser.add_argument("--check", action="store_true", help="also read every chunk and report what does not read back")


def _size(n: int) -> str:
    value = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024.0 or unit == "GiB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024.0
    return f"{n} B"  # pragma: no cover


def _stamp(ns: int) -> str:
    sec, frac = divmod(int(ns), 1_000_000_000)
    wall = time.strftime("%b %e %Y %H:%M:%S", time.localtime(sec))
    return f"{wall}.{frac:09d} ({sec}.{frac:09d})"


def format_info(info: BagInfo, size: int) -> list[str]:
    """The lines of ros2 bag info for `info` (its format_bag_meta_data)."""

    def row(label: str, value: str) -> str:
        return f"{label + ':':<{LABEL}}{value}"

    sec, frac = divmod(int(info.duration_ns), 1_000_000_000)
    lines = [row("Files", info.relative_file_paths[0] if info.relative_file_paths else "")]
    lines += [" " * LABEL + p for p in info.relative_file_paths[1:]]
    lines += [
        row("Bag size", _size(size)),
        row("Storage id", info.storage_identifier),
        row("ROS Distro", info.ros_distro),
        row("Duration", f"{sec}.{frac:09d}s"),
        row("Start", _stamp(info.starting_time_ns)),
        row("End", _stamp(info.starting_time_ns + info.duration_ns)),
        row("Messages", str(info.message_count)),
    ]
    topics = [
        f"Topic: {t.name} | Type: {t.type} | Count: {t.message_count} | Serialization Format: {t.serialization_format}"
        for t in info.topics
    ]
    lines.append("Topic information: " + (topics[0] if topics else ""))
    lines += [" " * LABEL + t for t in topics[1:]]
    lines += [row("Services", "0"), "Service information: "]
    return lines


def main(args: argparse.Namespace) -> int:
    bag: Path = args.bag
    size = sum(p.stat().st_size for p in bag.iterdir() if p.is_file())
    notes: list[str] = []
    try:
        info = read_info(bag)
    except BagInfoError as exc:
        notes.append(f"metadata.yaml unreadable ({str(exc)[:200]}); counted from the MCAP")
        try:
            read = scan(find_mcap(bag))
        except RepairError as err:
            print(f"snake bag info: {err}", file=sys.stderr)
            return 1
        from snake_bringup.recording.baginfo import TopicInfo

        info = BagInfo(
            relative_file_paths=(read.path.name,),
            topics=tuple(
                TopicInfo(name=t, type=read.types.get(t, ""), message_count=n) for t, n in read.counts.items()
            ),
            starting_time_ns=read.start_ns,
            duration_ns=read.end_ns - read.start_ns,
        )
        args.check = True
    for line in format_info(info, size):
        print(line)
    if args.check:
        try:
            found = scan_file(find_mcap(bag))
        except (ScanError, RepairError) as exc:
            print(f"snake bag info: {exc}", file=sys.stderr)
            return 1
        damage = describe_damage(found)
        readable = sum(len(c.messages) for c in found.chunks) + len(found.loose_messages)
        notes.append(
            f"MCAP check: {len(found.chunks)} chunk(s), {readable} messages read back"
            + (f"; {damage}" if damage else "; complete")
        )
        if damage:
            notes.append(f"`snake bag repair {bag}` writes what is intact beside it")
    for note in notes:
        print(note, file=sys.stderr)
    return 0
