"""The ROS-free bag writer: schemas, metadata, CRCs, chunk durability and repair of a killed bag."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap.stream_reader import CRCValidationError
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import Imu

from snake_bringup.recording.baginfo import read_info
from snake_bringup.recording.bagwriter import BagOptions, BagWriter, BagWriterError
from snake_bringup.recording.cdr import CdrTrimmer
from snake_bringup.recording.msgdefs import MessageDefinitions
from snake_bringup.recording.qos import QosProfile, load_profiles
from snake_bringup.recording.repair import RepairError, repair, scan
from snake_msgs.msg import MotorCommand, MotorStates

TRIAL = {
    "controller": "P+HC",
    "case": "i",
    "seed": "3",
    "config_digest": "d3a434ac37eb8c10",
    "software_version": "0.1.0",
}


class FakeWall:
    """A wall clock the test advances, so chunk closing by age is deterministic."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def imu(i: int) -> Imu:
    m = Imu()
    m.header.stamp.sec = i
    m.header.frame_id = "trackway"
    m.orientation.w = 1.0
    m.orientation.x = i * 1e-3
    m.angular_velocity.z = -0.5 * i
    return m


def states(i: int) -> MotorStates:
    return MotorStates(name=["pitch_1", "yaw_1"], id=[1, 11], position=[0.01 * i, -0.02 * i], valid=[True, i % 2 == 0])


def write_bag(path: Path, n: int, options: BagOptions | None = None) -> BagWriter:
    w = BagWriter(path, TRIAL, options or BagOptions(trim_cdr=True))
    w.add_topic("/imu", "sensor_msgs/msg/Imu", [QosProfile(depth=200)])
    w.add_topic("/motor_states", "snake_msgs/msg/MotorStates", [QosProfile(depth=200)])
    for i in range(n):
        w.write("/imu", serialize_message(imu(i)), 1_000_000_000 + i * 10_000_000)
        w.write("/motor_states", serialize_message(states(i)), 1_000_000_000 + i * 10_000_000 + 1)
    return w


def test_imu_definition_is_dependency_expanded_like_rosbag2() -> None:
    text = MessageDefinitions().full_text("sensor_msgs/msg/Imu")
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert headers == [
        "MSG: geometry_msgs/Quaternion",
        "MSG: geometry_msgs/Vector3",
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]
    assert text.count("=" * 80 + "\nMSG: ") == 4
    assert "float64[9] orientation_covariance" in text


def test_our_definitions_reach_nested_keyvalue() -> None:
    text = MessageDefinitions().full_text("snake_msgs/msg/ControllerStatus")
    assert "MSG: diagnostic_msgs/KeyValue" in text
    assert "uint8 STATE_RUNNING=1" in text
    assert MessageDefinitions().type_hash("snake_msgs/msg/ControllerStatus").startswith("RIHS01_")


def test_bag_reads_back_with_rosbags_and_mcap_with_crcs(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    summary = write_bag(bag, 300).close()
    assert summary.complete and summary.message_count == 600
    assert (bag / "bag_0.mcap").is_file()

    with AnyReader([bag]) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {"/imu": 300, "/motor_states": 300}
        qos = next(c for c in reader.connections if c.topic == "/imu").ext.offered_qos_profiles
        assert qos[0].depth == 200
        got = {"/imu": [], "/motor_states": []}
        for conn, stamp, raw in reader.messages():
            got[conn.topic].append((stamp, reader.deserialize(raw, conn.msgtype)))
    assert [m.angular_velocity.z for _, m in got["/imu"]] == [-0.5 * i for i in range(300)]
    assert [list(m.position) for _, m in got["/motor_states"]] == [[0.01 * i, -0.02 * i] for i in range(300)]
    assert [m.valid[1] for _, m in got["/motor_states"]] == [i % 2 == 0 for i in range(300)]
    assert got["/imu"][7][0] == 1_070_000_000

    with (bag / "bag_0.mcap").open("rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        stats = reader.get_summary().statistics
        assert stats.message_count == 600 and stats.chunk_count >= 1
        schemas = reader.get_summary().schemas.values()
        assert {s.encoding for s in schemas} == {"ros2msg"}
        channels = reader.get_summary().channels.values()
        assert {c.message_encoding for c in channels} == {"cdr"}
        assert all(load_profiles(c.metadata["offered_qos_profiles"])[0].reliability == "reliable" for c in channels)
        assert all(c.metadata["topic_type_hash"].startswith("RIHS01_") for c in channels)
        decoded = [(c.topic, m.log_time, d) for _, c, m, d in reader.iter_decoded_messages(topics=["/motor_states"])]
        assert [d.position[0] for _, _, d in decoded] == pytest.approx([0.01 * i for i in range(300)])
        assert [t for _, t, _ in decoded] == [1_000_000_001 + i * 10_000_000 for i in range(300)]
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert meta["trial"] == TRIAL
    stored = yaml.safe_load(meta["rosbag2"]["serialized_metadata"])
    assert stored["message_count"] == 600 and stored["custom_data"] == TRIAL

    info = read_info(bag)
    assert info.message_count == 600 and dict(info.custom_data) == TRIAL
    assert info.starting_time_ns == 1_000_000_000
    assert info.duration_ns == 299 * 10_000_000 + 1
    doc = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert doc["version"] == 9 and doc["storage_identifier"] == "mcap"
    assert doc["relative_file_paths"] == ["bag_0.mcap"] and doc["files"][0]["message_count"] == 600


def test_crc_validation_catches_a_flipped_byte(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    write_bag(bag, 200, BagOptions(trim_cdr=True, compression="")).close()
    path = bag / "bag_0.mcap"
    data = bytearray(path.read_bytes())
    at = data.find(b"trackway", len(data) // 4)
    assert at > 0
    data[at] ^= 0xFF
    path.write_bytes(bytes(data))
    with path.open("rb") as f, pytest.raises(CRCValidationError):
        for _ in make_reader(f, validate_crcs=True).iter_messages():
            pass


def test_serialize_message_padding_is_trimmed() -> None:
    raw = serialize_message(MotorCommand(name=["pitch_1"], mode=[0], goal=[0.5]))
    trimmed = CdrTrimmer().trim("snake_msgs/msg/MotorCommand", raw)
    assert len(trimmed) <= len(raw)
    empty = serialize_message(MotorStates())
    # rmw_serialize pads before each empty float64 sequence; the exact message is shorter.
    assert len(CdrTrimmer().trim("snake_msgs/msg/MotorStates", empty)) < len(empty)


def test_chunks_close_by_age_and_metadata_follows_what_is_on_disk(tmp_path: Path) -> None:
    wall = FakeWall()
    bag = tmp_path / "bag"
    w = BagWriter(bag, TRIAL, BagOptions(trim_cdr=True, chunk_period=1.0, wall_clock=wall))
    assert read_info(bag).message_count == 0  # a bag directory from the first moment
    w.add_topic("/imu", "sensor_msgs/msg/Imu")
    for i in range(5):
        w.write("/imu", serialize_message(imu(i)), i)
    assert read_info(bag).message_count == 0 and scan(w.mcap_path).message_count == 0
    assert not w.poll()
    wall.t = 1.5
    assert w.poll()
    assert read_info(bag).message_count == 5
    assert scan(w.mcap_path).message_count == 5
    w.write("/imu", serialize_message(imu(5)), 5)
    assert read_info(bag).message_count == 5
    w.close()
    assert read_info(bag).message_count == 6


def test_repair_of_a_killed_bag_keeps_every_closed_chunk(tmp_path: Path) -> None:
    wall = FakeWall()
    bag = tmp_path / "bag"
    w = write_bag(bag, 0, BagOptions(trim_cdr=True, chunk_period=1.0, wall_clock=wall))
    for i in range(40):
        w.write("/imu", serialize_message(imu(i)), i)
        if i % 10 == 9:
            wall.t += 2.0
            w.poll()
    w.write("/imu", serialize_message(imu(40)), 40)  # in the open chunk: never reaches the disk
    durable = w.mcap_path.read_bytes()
    # A kill during the next chunk's write: half a chunk at the tail.
    w.flush()
    whole = w.mcap_path.read_bytes()
    cut = len(durable) + (len(whole) - len(durable)) // 2
    w._file.close()
    w.mcap_path.write_bytes(whole[:cut])

    # Before repair rosbags refuses the file (no footer), though metadata.yaml already names it.
    assert read_info(bag).relative_file_paths == ("bag_0.mcap",)
    with pytest.raises(Exception, match=r"(?i)footer|magic|mcap"), AnyReader([bag]) as reader:
        list(reader.messages())
    read = scan(w.mcap_path)
    assert not read.complete and read.error
    assert read.topic_counts()["/imu"] == 40

    report = repair(bag)
    assert report.rewrote_mcap and not report.was_complete
    assert report.counts == {"/imu": 40, "/motor_states": 0}
    info = read_info(bag)
    assert info.message_count == 40 and dict(info.custom_data) == TRIAL
    with AnyReader([bag]) as reader:
        values = [reader.deserialize(raw, c.msgtype).header.stamp.sec for c, _, raw in reader.messages()]
    assert values == list(range(40))
    # the repaired file lies beside the original, which repair never changes
    assert report.output is not None and report.output.parent == bag and w.mcap_path.read_bytes() == whole[:cut]
    with report.output.open("rb") as f:
        assert sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages()) == 40
    assert scan(report.output).complete and not scan(w.mcap_path).complete
    assert repair(bag).was_complete  # a second repair finds nothing to do


def test_a_bag_is_never_overwritten(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    write_bag(bag, 1).close()
    with pytest.raises(BagWriterError, match="already exists"):
        BagWriter(bag)


def test_unknown_type_is_a_clear_error(tmp_path: Path) -> None:
    w = BagWriter(tmp_path / "bag")
    with pytest.raises(BagWriterError, match=r"no \.msg definition of snake_msgs/msg/NoSuch"):
        w.add_topic("/x", "snake_msgs/msg/NoSuch")
    with pytest.raises(BagWriterError, match="was not added"):
        w.write("/y", b"\x00\x01\x00\x00", 0)
    w.close()


def test_every_chunk_is_zstd_with_a_crc(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    write_bag(bag, 50).close()
    with (bag / "bag_0.mcap").open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        assert reader.get_summary().chunk_indexes
    # A zero CRC means "not computed" in MCAP, which a validating reader silently accepts.
    with (bag / "bag_0.mcap").open("rb") as f:
        from mcap.records import Chunk
        from mcap.stream_reader import StreamReader

        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    assert chunks and all(c.uncompressed_crc != 0 and c.compression == "zstd" for c in chunks)


def test_repair_of_a_bag_killed_before_its_first_chunk(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    w = BagWriter(bag, TRIAL, BagOptions(trim_cdr=True, chunk_period=60.0))
    w.add_topic("/imu", "sensor_msgs/msg/Imu")
    w.write("/imu", serialize_message(imu(0)), 0)  # still in the open chunk when the process dies
    w._file.close()
    report = repair(bag)
    assert report.message_count == 0 and report.rewrote_mcap
    with AnyReader([bag]) as reader:
        assert list(reader.messages()) == []
    assert dict(read_info(bag).custom_data) == TRIAL


def test_repair_refuses_what_is_not_an_mcap(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "bag_0.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(RepairError, match="not an MCAP file"):
        repair(bag)


def test_batch_bags_sync_on_their_timer_and_at_close(tmp_path: Path) -> None:
    wall = FakeWall()
    bag = tmp_path / "bag"
    options = BagOptions(trim_cdr=True, chunk_size=1, chunk_period=1.0, sync_period=5.0, wall_clock=wall)
    w = BagWriter(bag, TRIAL, options)
    w.add_topic("/imu", "sensor_msgs/msg/Imu")
    for i in range(3):  # each message closes a chunk (chunk_size 1 byte), none is synced yet
        w.write("/imu", serialize_message(imu(i)), i)
    assert w.summary().chunks == 3
    assert not (bag / "metadata.yaml").exists()
    wall.t = 5.5
    assert w.poll()  # the timer: closed chunks reach the disk and metadata.yaml says so
    assert read_info(bag).message_count == 3
    w.write("/imu", serialize_message(imu(3)), 3)
    assert read_info(bag).message_count == 3
    w.close()
    assert read_info(bag).message_count == 4
    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) == 4


def test_metadata_yaml_text_is_the_pure_python_dumpers(tmp_path: Path) -> None:
    w = write_bag(tmp_path / "bag", 3)
    info = w.info()
    w.close()
    plain = yaml.dump({"rosbag2_bagfile_information": info.to_dict()}, Dumper=yaml.SafeDumper, sort_keys=False)
    assert info.dumps() == plain
    assert info.serialized() == yaml.dump(info.to_dict(), Dumper=yaml.SafeDumper, sort_keys=False).strip()
