"""BagWriter next to the mcap library's own writer (same zstd chunk size), on the messages of a real recorded trial."""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import Figures, figure, main
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from snake_bringup.inprocess import TrialSpec, run_trial
from snake_bringup.recording.bagwriter import BagOptions, BagWriter
from snake_core.config import load_config

Message = tuple[str, bytes, int]


def trial_messages(out: Path, max_duration: float) -> tuple[list[Message], dict[str, tuple[str, bytes]], Path]:
    """Every message of one recorded P+HC trial on case i: (topic, CDR bytes, log time), and each topic's schema."""
    spec = TrialSpec("P+HC", "i", 0, out, max_duration=max_duration)
    run_trial(spec, load_config())
    bag = spec.trial_dir / "bag"
    path = next(bag.glob("*.mcap"))
    messages: list[Message] = []
    schemas: dict[str, tuple[str, bytes]] = {}
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            assert schema is not None
            schemas[channel.topic] = (schema.name, schema.data)
            messages.append((channel.topic, message.data, message.log_time))
    return messages, schemas, bag


def with_bagwriter(messages: list[Message], schemas: dict[str, tuple[str, bytes]], path: Path) -> float:
    """Seconds for BagWriter as the in-process runner configures it, close included."""
    start = time.perf_counter()
    bag = BagWriter(path, {"trial_id": "bench"}, BagOptions.batch())
    for topic, (type_name, text) in schemas.items():
        bag.add_topic(topic, type_name, definition=text.decode())
    write = bag.write
    for topic, data, t in messages:
        write(topic, data, t)
    bag.close()
    return time.perf_counter() - start


def with_mcap(messages: list[Message], schemas: dict[str, tuple[str, bytes]], path: Path) -> float:
    """Seconds for the mcap library's writer alone: same chunk size, same zstd, no metadata.yaml, no fsync."""
    start = time.perf_counter()
    with path.open("wb") as f:
        writer = Writer(f, chunk_size=BagOptions().chunk_size, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="bench")
        ids = {}
        for topic, (type_name, text) in schemas.items():
            sid = writer.register_schema(type_name, "ros2msg", text)
            ids[topic] = writer.register_channel(topic, "cdr", sid)
        add = writer.add_message
        for topic, data, t in messages:
            add(ids[topic], log_time=t, data=data, publish_time=t)
        writer.finish()  # type: ignore[no-untyped-call]
    return time.perf_counter() - start


def _timed(fn: Callable[[], float]) -> tuple[float, float]:
    """(wall s, CPU s of this process) of one call."""
    cpu = time.process_time()
    wall = fn()
    return wall, time.process_time() - cpu


def run(args: argparse.Namespace) -> Figures:
    # 9 interleaved repeats: one write of a trial's messages takes ~0.3 s, and on this VM an fsync
    # alone can take tens of ms, so 5 repeats left the median to noise (0.69 to 1.35 in three runs)
    repeats = 1 if args.quick else 9
    with tempfile.TemporaryDirectory(prefix="bench_bagwriter_") as tmp:
        out = Path(tmp)
        messages, schemas, _ = trial_messages(out / "trial", 20.0 if args.quick else 0.0)
        ours, theirs = [], []
        for n in range(repeats):  # interleaved: both see the same load
            ours.append(_timed(lambda n=n: with_bagwriter(messages, schemas, out / f"ours{n}")))  # type: ignore[misc]
            theirs.append(_timed(lambda n=n: with_mcap(messages, schemas, out / f"mcap{n}.mcap")))  # type: ignore[misc]
    value = len(messages) / statistics.median(w for w, _ in ours)
    floor = len(messages) / statistics.median(w for w, _ in theirs)
    value_cpu = len(messages) / statistics.median(c for _, c in ours)
    floor_cpu = len(messages) / statistics.median(c for _, c in theirs)
    return {
        "bagwriter.trial_mix.msgs_per_s": figure(value, "msg/s", "ratio >= 0.9", floor=floor, ratio=value / floor),
        # the same on this process's CPU time: the machine's other load taken out (the fsyncs' wait too)
        "bagwriter.trial_mix.msgs_per_cpu_s": figure(
            value_cpu, "msg/s", "", floor=floor_cpu, ratio=value_cpu / floor_cpu
        ),
        "bagwriter.trial_mix.messages": figure(len(messages), "messages"),
    }


if __name__ == "__main__":
    main(run, __doc__ or "")
