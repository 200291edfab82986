"""A short twin trial through the real ROS graph (every node, Fast DDS, /clock), and a trial cut short by Ctrl-C."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SNAKE = str(Path(sys.executable).with_name("snake"))
RATES = {  # Hz, by header stamp, as docs/interfaces.md gives them
    "/motor_states": 31.0,
    "/contact_forces": 23.0,
    "/imu": 23.0,
    "/link_pitches": 23.0,
    "/wheel_tracking": 60.0,
    "/motor_commands": 100.0,
    "/controller_status": 100.0,
}


class Listener:
    """A node of the test's own in the trial graph: what it hears must be in the bag, value for value."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from snake_msgs.msg import MotorCommand, MotorStates, TrialStatus
        from snake_ros import topics

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("trial_listener", context=self.context)
        self.states: list[Any] = []
        self.commands: list[Any] = []
        self.phases: list[int] = []
        self.node.create_subscription(MotorStates, topics.MOTOR_STATES, self.states.append, topics.SUB_QOS)
        self.node.create_subscription(MotorCommand, topics.MOTOR_COMMANDS, self.commands.append, topics.SUB_QOS)
        self.node.create_subscription(
            TrialStatus, topics.TRIAL_STATUS, lambda m: self.phases.append(m.phase), topics.SUB_QOS
        )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self.stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        import rclpy

        self.stop.set()
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def listener() -> Iterator[Listener]:
    ear = Listener()
    try:
        yield ear
    finally:
        ear.close()


def _stamp(msg: Any) -> float:
    return float(msg.header.stamp.sec) + float(msg.header.stamp.nanosec) * 1e-9


def read_with_rosbags(bag: Path) -> dict[str, list[Any]]:
    from rosbags.highlevel import AnyReader

    from snake_analysis.bag import snake_typestore

    out: dict[str, list[Any]] = {}
    with AnyReader([bag], default_typestore=snake_typestore()) as reader:
        for conn, _t, raw in reader.messages():
            out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return out


def read_with_mcap(bag: Path) -> dict[str, int]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    counts: dict[str, int] = {}
    (path,) = bag.glob("*.mcap")
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            assert decoded is not None
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == sum(counts.values())
    return counts


def test_short_twin_trial_through_the_graph(tmp_path: Path, listener: Listener) -> None:
    run = subprocess.run(
        [SNAKE, "trial", "--controller", "P+HC", "--case", "i", "--out", str(tmp_path), "--max-duration", "6"],
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    trial = tmp_path / "p-hc_i_s0000"
    result = json.loads((trial / "result.json").read_text())
    assert result["outcome"] == "failure" and result["reason"] == "maximum trial duration reached"
    # the supervisor judges the end rules on its 10 Hz tick of /clock, and the twin steps with the
    # controller, not with it: on a loaded machine the tick can come a period or two of sim time late
    assert 6.0 - 1e-6 <= result["duration"] <= 6.0 + 0.35
    assert len(result["initial_shape"]) == 10
    assert "outcome    FAILURE" in run.stdout and (trial / "trial.png").is_file()

    bag = trial / "bag"
    messages = read_with_rosbags(bag)
    assert read_with_mcap(bag) == {k: len(v) for k, v in messages.items()}
    # every topic at its rate over the recorded span of the trial (stamps from the publishers)
    for topic, rate in RATES.items():
        stamps = np.array(sorted(_stamp(m) for m in messages[topic]))
        span = stamps[-1] - stamps[0]
        assert span > 5.0, topic
        assert (stamps.size - 1) / span == pytest.approx(rate, rel=0.03), topic
        assert np.all(np.diff(stamps) > 0), f"{topic}: a message twice or out of order"
    assert messages["/terrain"][0].case_name == "i"
    assert messages["/trial_status"][-1].outcome == "failure"

    # what the listener heard over DDS while the bag was open is in the bag unchanged (the twin runs on
    # for a moment after the recorder has closed the bag, so later messages are not compared)
    last = max(_stamp(m) for m in messages["/motor_states"])
    heard_states = {(_stamp(m), tuple(m.position)) for m in listener.states if _stamp(m) <= last}
    bagged_states = {(_stamp(m), tuple(m.position)) for m in messages["/motor_states"]}
    assert len(heard_states) > 100 and heard_states <= bagged_states
    last = max(_stamp(m) for m in messages["/motor_commands"])
    heard_cmds = {(_stamp(m), tuple(m.goal)) for m in listener.commands if len(m.goal) and _stamp(m) <= last}
    bagged_cmds = {(_stamp(m), tuple(m.goal)) for m in messages["/motor_commands"] if len(m.goal)}
    assert len(heard_cmds) > 300 and heard_cmds <= bagged_cmds
    # the controller moved the head joint (Eq. 3) and propagated (Eq. 1): commands are not a copy of the start
    goals = np.array([m.goal[:9] for m in messages["/motor_commands"] if len(m.goal)])
    assert np.ptp(goals[:, 0]) > 0.01 and np.ptp(goals[:, 1]) > 0.01
    names = list(messages["/motor_states"][0].name)
    assert names[:10] == [f"pitch_{j}" for j in range(1, 11)] and len(names) == 19


def test_ctrl_c_leaves_a_complete_bag_and_says_so(tmp_path: Path, listener: Listener) -> None:
    from snake_msgs.msg import TrialStatus

    proc = subprocess.Popen(
        [SNAKE, "trial", "--controller", "P", "--case", "ii", "--out", str(tmp_path), "--no-picture"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while TrialStatus.PHASE_RUNNING not in listener.phases and time.monotonic() < deadline:
            assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
            time.sleep(0.1)
        assert TrialStatus.PHASE_RUNNING in listener.phases, "the trial never started"
        time.sleep(2.0)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, out  # an aborted trial
    trial = tmp_path / "p_ii_s0000"
    result = json.loads((trial / "result.json").read_text())
    assert result["outcome"] == "aborted" and result["reason"] == "interrupted (SIGINT)"
    assert result["duration"] > 0.5
    counts = read_with_mcap(trial / "bag")  # the summary is there: the bag was closed, not cut
    assert counts["/motor_states"] > 10 and counts["/motor_commands"] > 50
    statuses = read_with_rosbags(trial / "bag")["/trial_status"]
    assert statuses[-1].outcome == "aborted" and "SIGINT" in statuses[-1].reason


def _children(pid: int) -> dict[int, str]:
    """Child processes of ``pid`` and their command lines, from /proc."""
    found = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[1]) == pid:
                child = int(stat.parent.name)
                found[child] = (stat.parent / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, ValueError, IndexError):
            continue
    return found


def test_a_node_that_dies_ends_the_trial_safely_and_says_which(tmp_path: Path, listener: Listener) -> None:
    from snake_msgs.msg import TrialStatus

    proc = subprocess.Popen(
        [SNAKE, "trial", "--controller", "P+HC", "--case", "i", "--out", str(tmp_path), "--no-picture"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while TrialStatus.PHASE_RUNNING not in listener.phases and time.monotonic() < deadline:
            time.sleep(0.1)
        assert TrialStatus.PHASE_RUNNING in listener.phases, "the trial never started"
        time.sleep(1.0)
        victim = next(pid for pid, cmd in _children(proc.pid).items() if "controller_node" in cmd)
        os.kill(victim, signal.SIGKILL)
        out, _ = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, out
    result = json.loads((tmp_path / "p-hc_i_s0000" / "result.json").read_text())
    assert result["outcome"] == "aborted"
    assert "controller_node exited with code -9" in result["reason"]
    assert read_with_mcap(tmp_path / "p-hc_i_s0000" / "bag")["/motor_states"] > 10  # closed and complete


def test_a_killed_launcher_takes_its_nodes_with_it(tmp_path: Path, listener: Listener) -> None:
    from snake_msgs.msg import TrialStatus

    proc = subprocess.Popen(
        [SNAKE, "trial", "--controller", "P", "--case", "i", "--out", str(tmp_path), "--no-picture"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        while TrialStatus.PHASE_RUNNING not in listener.phases and time.monotonic() < deadline:
            time.sleep(0.1)
        assert TrialStatus.PHASE_RUNNING in listener.phases, "the trial never started"
        nodes = _children(proc.pid)
        assert len(nodes) == 5, nodes  # recorder, robot state, twin, controller, supervisor
        proc.kill()  # SIGKILL: the launcher gets no chance to stop anything itself
        proc.wait(timeout=10)
        deadline = time.monotonic() + 20
        while (
            any(
                Path(f"/proc/{pid}/stat").exists() and "Z" not in Path(f"/proc/{pid}/stat").read_text().split()[2]
                for pid in nodes
            )
            and time.monotonic() < deadline
        ):
            time.sleep(0.2)
        alive = [
            cmd
            for pid, cmd in nodes.items()
            if Path(f"/proc/{pid}/stat").exists() and "Z" not in Path(f"/proc/{pid}/stat").read_text().split()[2]
        ]
        assert not alive, f"orphaned nodes still running: {alive}"
    finally:
        if proc.poll() is None:
            proc.kill()
