"""The bag writer's MCAP writer against the mcap library's: the same calls give the same bytes, readers agree."""

from __future__ import annotations

import io
import random
from collections.abc import Callable
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from snake_bringup.recording.mcapwrite import McapWriteError, McapWriter

COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}


def _session(writer: Any, rnd: random.Random, flush: Callable[[Any], None]) -> None:
    """One writer's life as BagWriter drives it: metadata, schemas and channels between chunks, messages
    out of time order on several channels, chunks closed by hand (some empty), metadata at the end."""
    writer.start(profile="ros2", library="test")
    writer.add_metadata("trial", {"controller": "P+HC", "note": "ünïcode"})
    channels = []
    for k in range(rnd.randint(1, 4)):
        schema = writer.register_schema(f"pkg/msg/T{k}", "ros2msg", f"float64 v{k}".encode())
        channels.append(writer.register_channel(f"/t{k}", "cdr", schema, {"qos": str(k)} if k % 2 else {}))
        for _ in range(rnd.randint(0, 3)):
            for i in range(rnd.randint(0, 200)):
                t = rnd.randint(0, 10**13)
                data = rnd.randbytes(rnd.randint(0, 64))
                writer.add_message(rnd.choice(channels), t, data, t + rnd.randint(0, 9), i)
            flush(writer)
    writer.add_metadata("rosbag2", {"serialized_metadata": "x"})
    writer.finish()


def _both(seed: int, compression: str) -> tuple[bytes, bytes]:
    theirs, ours = io.BytesIO(), io.BytesIO()
    _session(
        Writer(theirs, chunk_size=1 << 62, compression=COMPRESSIONS[compression]), random.Random(seed), Writer.flush
    )
    _session(McapWriter(ours, compression), random.Random(seed), McapWriter.flush)
    return theirs.getvalue(), ours.getvalue()


@pytest.mark.parametrize("compression", sorted(COMPRESSIONS))
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_same_calls_give_the_bytes_of_mcaps_writer(compression: str, seed: int) -> None:
    theirs, ours = _both(seed, compression)
    assert ours == theirs


def test_messages_read_back_through_the_summary_with_crcs() -> None:
    rnd = random.Random(7)
    buf = io.BytesIO()
    w = McapWriter(buf)
    w.start("ros2", "test")
    schema = w.register_schema("pkg/msg/A", "ros2msg", b"int32 a")
    a, b = w.register_channel("/a", "cdr", schema), w.register_channel("/b", "cdr", schema)
    sent = []
    for _ in range(5):
        for i in range(300):
            channel, t, data = rnd.choice((a, b)), rnd.randint(0, 10**12), rnd.randbytes(rnd.randint(1, 30))
            w.add_message(channel, t, data, t, i)
            sent.append((channel, t, data))
        w.flush()
    w.finish()
    buf.seek(0)
    reader = make_reader(buf, validate_crcs=True)
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == len(sent) and summary.statistics.chunk_count == 5
    got = [(m.channel_id, m.log_time, m.data) for _, _, m in reader.iter_messages(log_time_order=False)]
    assert sorted(got) == sorted(sent)
    assert [m.log_time for _, _, m in reader.iter_messages()] == sorted(t for _, t, _ in sent)


def test_misuse_is_a_named_error() -> None:
    w = McapWriter(io.BytesIO())
    with pytest.raises(McapWriteError, match="start"):
        w.register_schema("a/msg/B", "ros2msg", b"")
    w.start()
    with pytest.raises(McapWriteError, match="schema id 3"):
        w.register_channel("/x", "cdr", 3)
    w.add_message(9, 0, b"", 0)
    with pytest.raises(McapWriteError, match="channel 9"):
        w.flush()
    with pytest.raises(McapWriteError, match="brotli"):
        McapWriter(io.BytesIO(), "brotli")
