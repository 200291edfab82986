"""Repair of damaged bags: 200 damaged copies of a real trial bag (and synthetic ones) keep every intact chunk.

A chunk counts as intact when no damaged byte lies inside it (and a truncation leaves it whole); its
messages, taken from the undamaged bag by the mcap library's own reader, must all be in the repaired
file, which must hold nothing that was not in the original. The damaged copy is never changed.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import random
import shutil
import subprocess
import sys
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk

from snake_bringup.recording.baginfo import METADATA_FILE, read_info
from snake_bringup.recording.bagwriter import BagOptions, BagWriter
from snake_bringup.recording.mcapscan import MAGIC, scan_bytes
from snake_bringup.recording.repair import ORIGINAL_METADATA, RepairError, repair, scan

Key = tuple[str, int, int, int, bytes]  # topic, log time, publish time, sequence, data


@dataclass(frozen=True)
class Layout:
    """The undamaged bag as the mcap library reads it: each chunk's byte range and its messages."""

    mcap: bytes
    chunks: list[tuple[int, int, Counter[Key]]]
    all_messages: Counter[Key]


def layout_of(mcap_path: Path) -> Layout:
    data = mcap_path.read_bytes()
    summary = make_reader(io.BytesIO(data), validate_crcs=True).get_summary()
    assert summary is not None
    topics = {cid: c.topic for cid, c in summary.channels.items()}
    chunks = []
    everything: Counter[Key] = Counter()
    for index in summary.chunk_indexes:
        start, end = index.chunk_start_offset, index.chunk_start_offset + index.chunk_length
        held: Counter[Key] = Counter()
        chunk = Chunk.read(ReadDataStream(io.BytesIO(data[start + 9 : end])))  # past opcode and length
        for record in breakup_chunk(chunk, validate_crc=True):
            if isinstance(record, Message):
                held[
                    (topics[record.channel_id], record.log_time, record.publish_time, record.sequence, record.data)
                ] += 1
        chunks.append((start, end, held))
        everything += held
    return Layout(data, chunks, everything)


def messages_of(mcap_path: Path) -> Counter[Key]:
    with mcap_path.open("rb") as f:
        return Counter(
            (c.topic, m.log_time, m.publish_time, m.sequence, m.data)
            for _, c, m in make_reader(f, validate_crcs=True).iter_messages(log_time_order=False)
        )


def rechunk(src_bag: Path, dst_bag: Path, chunk_size: int, compression: str = "zstd") -> Path:
    """The recorded messages, schemas and trial metadata written again with small chunks (many to damage)."""
    src = next(src_bag.glob("*.mcap"))
    with src.open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        w = BagWriter(dst_bag, meta.get("trial", {}), BagOptions(chunk_size=chunk_size, compression=compression))
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            w.add_topic(
                channel.topic,
                schema.name,
                definition=schema.data.decode(),
                type_hash=channel.metadata["topic_type_hash"],
            )
        for _, channel, m in reader.iter_messages(log_time_order=False):
            w.write(channel.topic, m.data, m.log_time, m.publish_time, m.sequence)
    w.close()
    return w.mcap_path


@pytest.fixture(scope="module")
def trial_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real trial of P+HC on case i recorded by the in-process runner, re-chunked to ~40 chunks."""
    from snake_bringup.inprocess import TrialSpec, run_trial
    from snake_core.config import load_config

    out = tmp_path_factory.mktemp("trial")
    spec = TrialSpec("P+HC", "i", 1, out, max_duration=2.5)
    run_trial(spec, load_config())
    recorded = spec.trial_dir / "bag"
    assert read_info(recorded).message_count > 300
    size = next(recorded.glob("*.mcap")).stat().st_size
    bag = out / "rechunked"
    rechunk(recorded, bag, chunk_size=max(4096, size // 20))
    return bag


def synthetic_bag(path: Path, compression: str, n: int = 1500) -> Path:
    w = BagWriter(path, {"trial_id": "synthetic"}, BagOptions(chunk_size=6000, compression=compression))
    w.add_topic("/imu", "sensor_msgs/msg/Imu")
    w.add_topic("/trial_status", "snake_msgs/msg/TrialStatus")
    rng = random.Random(7)
    for i in range(n):
        topic = "/imu" if i % 3 else "/trial_status"
        w.write(topic, bytes(rng.getrandbits(8) for _ in range(40 + i % 50)), 1_000_000 * i, sequence=i)
    w.close()
    return path


def damage(data: bytes, rng: random.Random) -> tuple[bytes, list[int], int]:
    """A damaged copy, the offsets of every changed byte, and the truncation length (len if none)."""
    buf = bytearray(data)
    touched: list[int] = []
    for _ in range(rng.choice((1, 1, 2, 3))):
        kind = rng.choice(("flip", "flip", "zero", "truncate"))
        if kind == "flip":
            for _ in range(rng.randint(1, 3)):
                at = rng.randrange(len(buf))
                buf[at] ^= 1 << rng.randrange(8)
                touched.append(at)
        elif kind == "zero":
            at = rng.randrange(len(buf))
            length = rng.randint(1, 4096)
            for i in range(at, min(len(buf), at + length)):
                if buf[i]:
                    touched.append(i)
                buf[i] = 0
    cut = len(buf)
    if rng.random() < 0.3:
        cut = rng.randrange(8, len(buf))
    return bytes(buf[:cut]), touched, cut


def expected_after(layout: Layout, touched: list[int], cut: int) -> Counter[Key]:
    out: Counter[Key] = Counter()
    for start, end, held in layout.chunks:
        if end <= cut and not any(start <= t < end for t in touched):
            out += held
    return out


def damaged_copies(bag: Path, root: Path, count: int, seed: int) -> Iterator[tuple[Path, Counter[Key], str]]:
    mcap = next(bag.glob("*.mcap"))
    layout = layout_of(mcap)
    rng = random.Random(seed)
    for i in range(count):
        data, touched, cut = damage(layout.mcap, rng)
        copy = root / f"copy{i:03d}"
        copy.mkdir()
        shutil.copyfile(bag / METADATA_FILE, copy / METADATA_FILE)
        (copy / mcap.name).write_bytes(data)
        yield copy, expected_after(layout, touched, cut), f"copy {i}: {len(touched)} bytes changed, cut at {cut}"


def check_repair(copy: Path, expected: Counter[Key], original: Counter[Key], what: str) -> int:
    mcap = next(p for p in copy.glob("*.mcap") if ".repaired" not in p.name)
    before = hashlib.sha256(mcap.read_bytes()).hexdigest()
    meta_before = (copy / METADATA_FILE).read_bytes()
    try:
        report = repair(copy)
    except RepairError:
        assert not expected, f"{what}: repair refused a file with {sum(expected.values())} intact messages"
        return 0
    assert hashlib.sha256(mcap.read_bytes()).hexdigest() == before, f"{what}: the original MCAP changed"
    out = report.output or mcap
    got = messages_of(out)
    assert not expected - got, f"{what}: {sum((expected - got).values())} messages of intact chunks lost"
    assert not got - original, f"{what}: {sum((got - original).values())} messages that were never recorded"
    assert report.message_count == sum(got.values())
    if report.output is not None:
        assert (copy / ORIGINAL_METADATA).read_bytes() == meta_before
        assert read_info(copy).relative_file_paths == (report.output.name,)
        assert read_info(copy).message_count == report.message_count
    return sum(got.values())


@pytest.mark.timeout(1800)  # ~20 s of CPU; the bound only guards a machine starved of CPU
def test_repair_keeps_every_intact_chunk_of_200_damaged_copies_of_a_trial_bag(trial_bag: Path, tmp_path: Path) -> None:
    layout = layout_of(next(trial_bag.glob("*.mcap")))
    assert len(layout.chunks) >= 15
    kept = total = 0
    for copy, expected, what in damaged_copies(trial_bag, tmp_path, 200, seed=10):
        kept += check_repair(copy, expected, layout.all_messages, what)
        total += sum(layout.all_messages.values())
        shutil.rmtree(copy)
    # damage is small against the file: most of the recording survives in nearly every copy
    assert kept > 0.5 * total


@pytest.mark.parametrize("compression", ["zstd", "lz4", ""])
def test_repair_of_damaged_synthetic_bags(compression: str, tmp_path: Path) -> None:
    bag = synthetic_bag(tmp_path / "bag", compression)
    layout = layout_of(next(bag.glob("*.mcap")))
    assert len(layout.chunks) >= 10
    for copy, expected, what in damaged_copies(bag, tmp_path, 25, seed=len(compression)):
        check_repair(copy, expected, layout.all_messages, what)


def test_a_message_index_flipped_into_a_message_is_damage_not_a_message(tmp_path: Path) -> None:
    """Bit 1 of a message index's opcode (0x07) makes it a message (0x05): a chunked file keeps none such."""
    bag = synthetic_bag(tmp_path / "bag", "zstd")
    mcap = next(bag.glob("*.mcap"))
    layout = layout_of(mcap)
    data = bytearray(layout.mcap)
    end_of_first = layout.chunks[0][1]
    assert data[end_of_first] == 0x07  # the writer puts the chunk's message indexes right after it
    data[end_of_first] ^= 0x02
    mcap.write_bytes(bytes(data))
    found = scan(mcap)
    assert not found.complete and "do not read" in found.error
    report = repair(bag)
    assert messages_of(report.output or mcap) == layout.all_messages  # every chunk intact, nothing invented


@pytest.mark.parametrize("flipped", [0x07, 0x02, 0x0E, 0x04, 0x16])
def test_a_chunk_whose_opcode_flipped_is_damage_and_its_indexed_content_is_kept(flipped: int, tmp_path: Path) -> None:
    """One bit of a chunk's opcode (0x06): the scan reports the damage and the chunk index recovers the chunk.

    Seen in CI: 0x06 became a record the walk skips, the scan called the file complete and counted
    25 messages fewer than the mcap library reads through the chunk index.
    """
    bag = synthetic_bag(tmp_path / "bag", "zstd")
    mcap = next(bag.glob("*.mcap"))
    layout = layout_of(mcap)
    start = layout.chunks[4][0]
    data = bytearray(layout.mcap)
    data[start] = flipped
    mcap.write_bytes(bytes(data))
    found = scan(mcap)
    assert not found.complete and f"first at byte {start}" in found.error
    assert found.message_count == sum(layout.all_messages.values())  # the CRC-checked index names the chunk
    report = repair(bag)
    assert report.output is not None and report.damaged_bytes == 1
    assert messages_of(report.output) == layout.all_messages
    assert report.message_count == sum(layout.all_messages.values())


def test_every_bit_of_every_opcode_flipped_is_reported_as_damage(tmp_path: Path) -> None:
    """No one-bit change of any record's opcode leaves a file that the scan calls complete."""
    bag = synthetic_bag(tmp_path / "bag", "zstd", n=400)
    data = next(bag.glob("*.mcap")).read_bytes()
    assert scan_bytes(data).complete
    starts, pos = [], len(MAGIC)
    while pos < len(data) - len(MAGIC):
        starts.append(pos)
        pos += 9 + int.from_bytes(data[pos + 1 : pos + 9], "little")
    assert len(starts) > 20
    missed = []
    for at in starts:
        for bit in range(8):
            buf = bytearray(data)
            buf[at] ^= 1 << bit
            if scan_bytes(bytes(buf)).complete:
                missed.append((at, data[at], buf[at]))
    assert not missed


def test_a_chunk_whose_opcode_flipped_in_a_killed_file_is_reported_lost(tmp_path: Path) -> None:
    """With no summary nothing names the chunk: its messages are gone, and the scan says where."""
    bag = synthetic_bag(tmp_path / "bag", "zstd")
    mcap = next(bag.glob("*.mcap"))
    layout = layout_of(mcap)
    start, _, victim = layout.chunks[4]
    data = bytearray(layout.mcap[: layout.chunks[-1][1]])
    data[start] = 0x07
    mcap.write_bytes(bytes(data))
    found = scan(mcap)
    assert not found.complete and f"first at byte {start}" in found.error
    report = repair(bag)
    assert messages_of(report.output or mcap) == layout.all_messages - victim
    assert report.message_count == sum((layout.all_messages - victim).values())


def test_a_flip_in_the_chunk_holding_the_channels_keeps_the_later_chunks(trial_bag: Path, tmp_path: Path) -> None:
    """The first chunk defines every channel; with it and the summary gone, metadata.yaml names the channels."""
    mcap = next(trial_bag.glob("*.mcap"))
    layout = layout_of(mcap)
    start, end, first = layout.chunks[0]
    data = bytearray(layout.mcap)
    data[(start + end) // 2] ^= 0x10
    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copyfile(trial_bag / METADATA_FILE, copy / METADATA_FILE)
    (copy / mcap.name).write_bytes(bytes(data[: layout.chunks[-1][1] + 3]))  # and no summary
    report = repair(copy)
    assert report.rebuilt_topics and not report.was_complete
    got = messages_of(report.output or mcap)
    assert got == layout.all_messages - first
    from rosbags.rosbag2 import Reader

    with Reader(copy) as reader:  # what the analysis reads with
        assert sum(1 for _ in reader.messages()) == sum(got.values())


def test_a_whole_bag_only_gets_its_metadata_refreshed(trial_bag: Path, tmp_path: Path) -> None:
    copy = tmp_path / "bag"
    shutil.copytree(trial_bag, copy)
    mcap = next(copy.glob("*.mcap"))
    before = mcap.read_bytes()
    (copy / METADATA_FILE).unlink()
    report = repair(copy)
    assert report.was_complete and report.output is None and mcap.read_bytes() == before
    assert read_info(copy).message_count == scan(mcap).message_count == report.message_count


def test_snake_bag_repair_and_info_commands(trial_bag: Path, tmp_path: Path) -> None:
    copy = tmp_path / "bag"
    shutil.copytree(trial_bag, copy)
    mcap = next(copy.glob("*.mcap"))
    layout = layout_of(mcap)
    mcap.write_bytes(layout.mcap[: layout.chunks[len(layout.chunks) // 2][1] + 100])  # killed mid-recording
    snake = [sys.executable, "-m", "snake_bringup.cli"]
    info = subprocess.run(
        [*snake, "bag", "info", str(copy), "--check"], check=False, capture_output=True, text=True, timeout=120
    )
    assert info.returncode == 0, info.stderr
    assert "snake bag repair" in info.stderr and "no footer" in info.stderr
    run = subprocess.run([*snake, "bag", "repair", str(copy)], check=False, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "repaired.mcap" in run.stdout and "lost" in run.stdout
    from snake_bringup.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["bag", "info", str(copy)]) == 0
    meta = read_info(copy)
    lines = out.getvalue().splitlines()
    assert lines[0] == f"Files:             {meta.relative_file_paths[0]}"
    assert any(line.startswith("Duration:          ") and line.endswith("s") for line in lines)
    assert any(line.startswith("Start:             ") for line in lines)
    assert any(line.startswith("End:               ") for line in lines)
    assert f"Messages:          {meta.message_count}" in lines
    for topic in meta.topics:
        assert (
            f"Topic: {topic.name} | Type: {topic.type} | Count: {topic.message_count} | Serialization Format: cdr"
            in out.getvalue()
        )
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["bag", "repair", str(tmp_path / "nope")]) == 2
    assert "is not a directory" in err.getvalue() and "Traceback" not in err.getvalue()


def test_snake_analyze_names_the_repair_command_for_a_damaged_bag(tmp_path: Path) -> None:
    from snake_bringup.cli import main
    from snake_bringup.inprocess import TrialSpec, run_trial
    from snake_core.config import load_config

    spec = TrialSpec("P", "i", 2, tmp_path, max_duration=1.0)
    run_trial(spec, load_config())
    mcap = next((spec.trial_dir / "bag").glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[:-200])
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(["analyze", str(spec.trial_dir), "--quiet", "--out", str(tmp_path / "analysis")])
    assert code != 0 or "skipped" in err.getvalue()
    assert f"snake bag repair {spec.trial_dir / 'bag'}" in err.getvalue()


def test_bag_info_without_metadata_counts_from_the_mcap(trial_bag: Path, tmp_path: Path) -> None:
    from snake_bringup.cli import main

    copy = tmp_path / "bag"
    shutil.copytree(trial_bag, copy)
    expected = read_info(copy)
    (copy / METADATA_FILE).write_text("rosbag2_bagfile_information: [not, a, mapping]\n")
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        assert main(["bag", "info", str(copy)]) == 0
    assert "counted from the MCAP" in err.getvalue() and "complete" in err.getvalue()
    assert f"Messages:          {expected.message_count}" in out.getvalue().splitlines()
    for topic in expected.topics:
        assert f"Topic: {topic.name} | Type: {topic.type} | Count: {topic.message_count} |" in out.getvalue()


def test_repair_out_writes_a_new_bag_and_touches_nothing_of_the_old(trial_bag: Path, tmp_path: Path) -> None:
    from rosbags.rosbag2 import Reader

    copy = tmp_path / "bag"
    shutil.copytree(trial_bag, copy)
    mcap = next(copy.glob("*.mcap"))
    layout = layout_of(mcap)
    mcap.write_bytes(layout.mcap[: layout.chunks[3][1]])
    before = {p.name: p.read_bytes() for p in copy.iterdir()}
    report = repair(copy, tmp_path / "fixed")
    assert {p.name: p.read_bytes() for p in copy.iterdir()} == before
    assert report.output == tmp_path / "fixed" / "fixed_0.mcap"
    expected = sum((held for _, _, held in layout.chunks[:4]), Counter())
    assert messages_of(report.output) == expected
    with Reader(tmp_path / "fixed") as reader:
        assert sum(1 for _ in reader.messages()) == sum(expected.values())
    with pytest.raises(RepairError, match="not an empty directory"):
        repair(copy, tmp_path / "fixed")


CHUNK_CRC_AT = 1 + 8 + 8 + 8 + 8  # opcode, record length, start time, end time, uncompressed size


def test_a_chunk_whose_crc_was_zeroed_is_not_trusted_in_a_file_that_crcs_its_chunks(tmp_path: Path) -> None:
    """Zeroed CRC plus a changed byte: a writer that CRCs one chunk CRCs all, so the chunk is damage."""
    bag = synthetic_bag(tmp_path / "bag", "")  # raw chunks: the changed byte decodes as it stands
    mcap = next(bag.glob("*.mcap"))
    layout = layout_of(mcap)
    start, end, victim = layout.chunks[3]
    data = bytearray(layout.mcap)
    data[start + CHUNK_CRC_AT : start + CHUNK_CRC_AT + 4] = bytes(4)
    data[end - 10] ^= 0x01  # inside the chunk's last message
    mcap.write_bytes(bytes(data))
    report = repair(bag)
    got = messages_of(report.output or mcap)
    assert got == layout.all_messages - victim
    assert not report.was_complete


def test_a_file_written_without_crcs_is_repaired_whole(tmp_path: Path) -> None:
    """A writer that CRCs nothing (an mcap option) is not damage: every chunk reads, truncated or not."""
    bag = synthetic_bag(tmp_path / "bag", "zstd")
    mcap = next(bag.glob("*.mcap"))
    layout = layout_of(mcap)
    data = bytearray(layout.mcap)
    for start, _, _ in layout.chunks:
        data[start + CHUNK_CRC_AT : start + CHUNK_CRC_AT + 4] = bytes(4)
    last_start, last_end, last = layout.chunks[-1]
    mcap.write_bytes(bytes(data[: last_start + (last_end - last_start) // 2]))  # killed in the last chunk
    report = repair(bag)
    got = messages_of(report.output or mcap)
    assert got == layout.all_messages - last
