"""The recorder node over Fast DDS: a full-rate simulated trial, SIGINT/SIGTERM, SIGKILL and repair."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from snake_bringup.recording.baginfo import read_info
from snake_bringup.recording.repair import repair, scan

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
RECORDER = REPO / ".venv" / "bin" / "recorder_node"
TRIAL = {
    "trial_id": "P+HC_i_s0003",
    "controller": "P+HC",
    "case": "i",
    "seed": 3,
    "config_digest": "d3a434ac37eb8c10",
    "software_version": "0.1.0+gtest",
}
DT = 0.01  # s of simulated time per step, the control period
T0 = 100.0  # s, simulated time at the first step

# topic -> (rate in Hz) of the trial graph, docs/interfaces.md
RATES = {
    "/motor_states": 31.0,
    "/motor_commands": 100.0,
    "/controller_status": 100.0,
    "/contact_forces": 23.0,
    "/imu": 23.0,
    "/link_pitches": 23.0,
    "/wheel_tracking": 60.0,
    "/trial_status": 10.0,
    "/diagnostics": 1.0,
}


def make(topic: str, i: int, t: float) -> Any:
    """Message number i of a topic, stamped t, carrying i where a reader can check it."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from sensor_msgs.msg import Imu

    from snake_msgs.msg import (
        ContactForces,
        ControllerStatus,
        LinkPitches,
        MotorCommand,
        MotorStates,
        TrialStatus,
        WheelTracking,
    )

    sec = int(t)
    stamp = Time(sec=sec, nanosec=round((t - sec) * 1e9))
    if topic == "/motor_states":
        m = MotorStates(name=["pitch_1", "yaw_1"], id=[1, 11], valid=[True, True], position=[0.001 * i, 0.0])
    elif topic == "/motor_commands":
        m = MotorCommand(name=["pitch_1"], mode=[MotorCommand.MODE_CURRENT], goal=[-0.01 * i])
    elif topic == "/controller_status":
        m = ControllerStatus(controller="P+HC", state=ControllerStatus.STATE_RUNNING, tick=i)
        m.values = [KeyValue(key="n", value=str(i))]
    elif topic == "/contact_forces":
        m = ContactForces(sequence=i, force=[0.5 * (i % 7)] * 10, contact=[i % 2 == 0] * 10)
    elif topic == "/imu":
        m = Imu()
        m.orientation.w = 1.0
        m.angular_velocity.y = 0.25 * i
    elif topic == "/link_pitches":
        m = LinkPitches(imu_pitch=0.002 * i, pitch=[0.0] * 11)
    elif topic == "/wheel_tracking":
        m = WheelTracking(name=["wheel_1"], x=[0.001 * i], z=[0.0])
    elif topic == "/trial_status":
        m = TrialStatus(trial_id="P+HC_i_s0003", phase=TrialStatus.PHASE_RUNNING, stalls=i)
    elif topic == "/diagnostics":
        m = DiagnosticArray(status=[DiagnosticStatus(name="twin", values=[KeyValue(key="i", value=str(i))])])
    else:
        raise KeyError(topic)
    m.header.stamp = stamp
    return m


def index_of(topic: str, m: Any) -> int:
    """Read back the i that make() put into the message (from either deserializer)."""
    if topic == "/motor_states":
        return round(m.position[0] / 0.001)
    if topic == "/motor_commands":
        return round(-m.goal[0] / 0.01)
    if topic == "/controller_status":
        return int(m.tick)
    if topic == "/contact_forces":
        return int(m.sequence)
    if topic == "/imu":
        return round(m.angular_velocity.y / 0.25)
    if topic == "/link_pitches":
        return round(m.imu_pitch / 0.002)
    if topic == "/wheel_tracking":
        return round(m.x[0] / 0.001)
    if topic == "/trial_status":
        return int(m.stalls)
    if topic == "/diagnostics":
        return int(m.status[0].values[0].value)
    raise KeyError(topic)


@dataclass
class TrialGraph:
    """The trial's publishers in this process, publishing on a simulated clock."""

    node: Any
    topics: tuple[str, ...] = tuple(RATES)
    pubs: dict[str, Any] = field(default_factory=dict)
    sent: dict[str, int] = field(default_factory=dict)
    stamps: dict[str, list[int]] = field(default_factory=dict)
    step: int = 0
    data_steps: int = 0

    def __post_init__(self) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        from snake_ros.topics import DATA_QOS

        for topic in self.topics:
            self.pubs[topic] = self.node.create_publisher(type(make(topic, 0, 0.0)), topic, DATA_QOS)
            self.sent[topic] = 0
            self.stamps[topic] = []
        self.clock_pub = self.node.create_publisher(
            Clock, "/clock", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        )

    def now(self) -> float:
        return T0 + self.step * DT

    def tick_clock(self) -> None:
        from builtin_interfaces.msg import Time
        from rosgraph_msgs.msg import Clock

        self.step += 1
        t = self.now()
        self.clock_pub.publish(Clock(clock=Time(sec=int(t), nanosec=round((t - int(t)) * 1e9))))

    def advance(self) -> None:
        """One control period: /clock, then every message that falls due in it."""
        self.tick_clock()
        self.data_steps += 1
        t = self.now()
        for topic in self.topics:
            due = int((self.data_steps * DT + 1e-9) * RATES[topic])
            while self.sent[topic] < due:
                i = self.sent[topic]
                self.pubs[topic].publish(make(topic, i, t))
                self.stamps[topic].append(round(t * 1e9))
                self.sent[topic] += 1

    def all_pubs(self) -> list[Any]:
        return [*self.pubs.values(), self.clock_pub]


def spin_until(node: Any, done: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        node.executor.spin_once(timeout_sec=0.02)


@pytest.fixture
def node(ros_context: Any) -> Iterator[Any]:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    n = Node("rec_test", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(n)
    try:
        yield n
    finally:
        executor.shutdown()
        n.destroy_node()


def start_recorder(tmp_path: Path, bag: Path, *params: str, sim: bool = True) -> subprocess.Popen[bytes]:
    args = [
        str(RECORDER),
        "--ros-args",
        "-p",
        f"output:={bag}",
        # Exactly as the trial launcher passes it: a JSON object, which rcl alone would refuse.
        "-p",
        f"metadata:={json.dumps(TRIAL)}",
        "-p",
        f"use_sim_time:={'true' if sim else 'false'}",
        "-p",
        "discovery_period:=0.2",
    ]
    for p in params:
        args += ["-p", p]
    log = (tmp_path / "recorder.log").open("wb")
    return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=dict(os.environ))


def stop_process(proc: subprocess.Popen[bytes], sig: int | None = None, timeout: float = 15.0) -> int:
    if sig is not None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise


def wait_subscribed(node: Any, pubs: list[Any], timeout: float = 15.0) -> None:
    spin_until(node, lambda: all(p.get_subscription_count() > 0 for p in pubs), timeout, "the recorder's subscriptions")


def read_rosbags(bag: Path) -> tuple[dict[str, list[tuple[int, Any]]], dict[str, Any]]:
    got: dict[str, list[tuple[int, Any]]] = {}
    conns: dict[str, Any] = {}
    with AnyReader([bag]) as reader:
        for conn in reader.connections:
            conns[conn.topic] = conn
        for conn, stamp, raw in reader.messages():
            got.setdefault(conn.topic, []).append((stamp, reader.deserialize(raw, conn.msgtype)))
    return got, conns


def read_mcap(path: Path) -> dict[str, list[Any]]:
    got: dict[str, list[Any]] = {}
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages(log_time_order=False):
            got.setdefault(channel.topic, []).append(decoded)
    return got


def call_trigger(node: Any, name: str, timeout: float = 20.0) -> Any:
    from std_srvs.srv import Trigger

    client = node.create_client(Trigger, name)
    spin_until(node, client.service_is_ready, timeout, f"service {name}")
    future = client.call_async(Trigger.Request())
    spin_until(node, future.done, timeout, f"the answer of {name}")
    node.destroy_client(client)
    return future.result()


def test_full_rate_sim_trial_is_recorded_whole(node: Any, tmp_path: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticArray

    from snake_msgs.msg import TerrainProfile
    from snake_ros.topics import LATCHED_QOS

    terrain_pub = node.create_publisher(TerrainProfile, "/terrain", LATCHED_QOS)
    terrain = TerrainProfile(case_name="i", x=[0.0, 0.5, 1.0], z=[0.0, 0.087, 0.0], finish_x=1.4)
    terrain.header.stamp.sec = 100
    terrain_pub.publish(terrain)  # before the recorder exists: transient local must still bring it

    graph = TrialGraph(node)
    diags: list[Any] = []
    node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda m: diags.extend(s for s in m.status if s.name == "recorder"),
        10,
    )
    bag = tmp_path / "trial" / "bag"
    proc = start_recorder(tmp_path, bag)
    try:
        wait_subscribed(node, [*graph.all_pubs(), terrain_pub])
        # A simulated clock first, so the recorder's clock runs before any data arrives.
        for _ in range(20):
            graph.tick_clock()
            time.sleep(0.005)
        time.sleep(0.3)
        steps = 500  # 5 s of simulated time, published at about 4x real time
        start = time.monotonic()
        for k in range(steps):
            graph.advance()
            lag = start + (k + 1) * DT / 4 - time.monotonic()
            if lag > 0:
                time.sleep(lag)
        total = sum(graph.sent.values())
        # The diagnostics run on the wall clock while simulated time stands still.
        spin_until(node, lambda: any(int(_kv(s)["written"]) >= total for s in diags), 10.0, "recorder diagnostics")
        status = json.loads(call_trigger(node, "/recorder/status").message)
        assert status["complete"] is False and status["dropped"] == 0
        answer = call_trigger(node, "/recorder/stop")
        assert stop_process(proc) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()

    assert answer.success, answer.message
    report = json.loads(answer.message)
    assert report["dropped"] == 0 and report["complete"] is True
    assert report["written"] == report["received"]
    for topic, n in graph.sent.items():
        if topic != "/diagnostics":
            assert report["topics"][topic] == n, topic
    assert _kv(diags[-1])["dropped"] == "0"

    # Every topic, at its count and rate, with the values published, through both readers.
    got, conns = read_rosbags(bag)
    decoded = read_mcap(bag / "bag_0.mcap")
    for topic, rate in RATES.items():
        ours = [(t, m) for t, m in got[topic] if topic != "/diagnostics" or m.status[0].name == "twin"]
        assert len(ours) == graph.sent[topic], topic
        assert [index_of(topic, m) for _, m in ours] == list(range(graph.sent[topic])), topic
        mine = [m for m in decoded[topic] if topic != "/diagnostics" or m.status[0].name == "twin"]
        assert [index_of(topic, m) for m in mine] == list(range(graph.sent[topic])), topic
        assert [m.header.stamp.sec for m in mine] == [m.header.stamp.sec for _, m in ours]
        assert graph.sent[topic] == pytest.approx(rate * steps * DT, abs=1)
        # Stamped with the recorder's simulated clock, not the wall clock (~1.8e18 ns): every log time
        # lies in the simulated span of the run. How far behind its stamp a message is logged depends
        # on the machine's load, so that is not asserted here.
        log_times = [t for t, _ in ours]
        assert min(log_times) >= T0 * 1e9 - 1e9 and max(log_times) <= graph.now() * 1e9 + 1e9, topic
    assert got["/terrain"][0][1].case_name == "i" and list(got["/terrain"][0][1].z) == [0.0, 0.087, 0.0]
    assert len(got["/clock"]) >= steps

    # QoS as the publishers offered it, type hashes, definitions of our own interfaces.
    terrain_qos = conns["/terrain"].ext.offered_qos_profiles
    assert terrain_qos and terrain_qos[0].durability.name == "TRANSIENT_LOCAL"
    assert conns["/imu"].ext.offered_qos_profiles[0].reliability.name == "RELIABLE"
    assert conns["/motor_states"].digest.startswith("RIHS01_")
    with (bag / "bag_0.mcap").open("rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert "MSG: diagnostic_msgs/KeyValue" in schemas["snake_msgs/msg/ControllerStatus"].data.decode()
    assert "MSG: builtin_interfaces/Time" in schemas["snake_msgs/msg/MotorStates"].data.decode()
    assert summary.statistics.chunk_count >= 1

    # Trial metadata in the MCAP and in metadata.yaml.
    expected = {k: v if isinstance(v, str) else json.dumps(v) for k, v in TRIAL.items()}
    assert meta["trial"] == expected
    info = read_info(bag)
    assert dict(info.custom_data) == expected
    assert info.message_count == sum(len(v) for v in got.values())
    assert {t.name: t.message_count for t in info.topics} == {k: len(v) for k, v in got.items()}
    assert info.starting_time_ns < round((T0 + 1) * 1e9)  # simulated epoch, not 1.7e18 wall time


def _kv(status: Any) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def publish_for(graph: TrialGraph, seconds: float, rtf: float = 2.0) -> None:
    start = time.monotonic()
    k = 0
    while time.monotonic() - start < seconds:
        graph.advance()
        k += 1
        lag = start + k * DT / rtf - time.monotonic()
        if lag > 0:
            time.sleep(lag)


def assert_prefix(got: dict[str, list[tuple[int, Any]]], graph: TrialGraph, at_least: dict[str, int]) -> None:
    """Each topic holds messages 0..k-1 with nothing missing in between, and at least what was asked."""
    for topic in graph.topics:
        values = [index_of(topic, m) for _, m in got.get(topic, [])]
        assert values == list(range(len(values))), topic
        assert at_least[topic] <= len(values) <= graph.sent[topic], topic


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupt_leaves_a_complete_bag(node: Any, tmp_path: Path, sig: int) -> None:
    topics = ("/motor_states", "/motor_commands", "/imu")
    graph = TrialGraph(node, topics=topics)
    bag = tmp_path / "bag"
    proc = start_recorder(tmp_path, bag, f"topics:=[{','.join(topics)}]")
    try:
        wait_subscribed(node, list(graph.pubs.values()))
        for _ in range(10):
            graph.tick_clock()
        time.sleep(0.2)
        publish_for(graph, 1.0)
        before = dict(graph.sent)
        proc.send_signal(sig)
        publish_for(graph, 0.3)  # still publishing while it shuts down
        assert stop_process(proc) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    read = scan(bag / "bag_0.mcap")
    assert read.complete and not read.error
    got, _ = read_rosbags(bag)
    assert set(got) == set(topics)  # the `topics` parameter: /clock was published but not asked for
    assert_prefix(got, graph, before)
    assert read_info(bag).message_count == read.message_count
    with (bag / "bag_0.mcap").open("rb") as f:
        assert make_reader(f, validate_crcs=True).get_summary().statistics.message_count == read.message_count


def test_kill_keeps_every_closed_chunk_and_repair_makes_it_a_bag(node: Any, tmp_path: Path) -> None:
    graph = TrialGraph(node, topics=("/motor_states", "/controller_status", "/imu"))
    bag = tmp_path / "bag"
    proc = start_recorder(tmp_path, bag, "chunk_period:=0.2")
    try:
        wait_subscribed(node, graph.all_pubs())
        for _ in range(10):
            graph.tick_clock()
        time.sleep(0.2)
        publish_for(graph, 0.8)
        acknowledged = dict(graph.sent)

        def on_disk() -> bool:
            counts = scan(bag / "bag_0.mcap").topic_counts()
            return all(counts.get(t, 0) >= n for t, n in acknowledged.items())

        deadline = time.monotonic() + 10
        while not on_disk():
            assert time.monotonic() < deadline, "chunks did not reach the disk"
            time.sleep(0.1)
        publish_for(graph, 0.3)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()

    # What was on disk before the kill reads back, and metadata.yaml never claims more than that.
    read = scan(bag / "bag_0.mcap")
    assert not read.complete
    before = read_info(bag)
    counts = read.topic_counts()
    assert all(t.message_count <= counts.get(t.name, 0) for t in before.topics)
    assert all(counts[t] >= n for t, n in acknowledged.items())

    report = repair(bag)
    assert report.rewrote_mcap and report.counts == counts
    info = read_info(bag)
    assert {t.name: t.message_count for t in info.topics} == counts
    assert info.custom_data["controller"] == "P+HC" and info.custom_data["seed"] == "3"
    got, _ = read_rosbags(bag)
    assert_prefix(got, graph, acknowledged)
    assert report.output is not None  # beside the original, which stays as the kill left it
    decoded = read_mcap(report.output)
    assert {t: len(v) for t, v in decoded.items()} == counts
    doc = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert doc["message_count"] == sum(counts.values())
