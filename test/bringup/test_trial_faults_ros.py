"""Through the ROS graph, a fault on /diagnostics or an intruder on the graph ends the trial, named, with a complete bag."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SNAKE = str(Path(sys.executable).with_name("snake"))


class Intruder:
    """A node of the test's own: watches /trial_status, and does to the graph what the test asks."""

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from snake_msgs.msg import TrialStatus
        from snake_ros import topics

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.phases: list[int] = []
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
def intruder() -> Iterator[Intruder]:
    node = Intruder("intruder")
    try:
        yield node
    finally:
        node.close()


def publish_error(node: Any) -> Callable[[], None]:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from snake_ros import topics

    pub = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DATA_QOS)
    status = DiagnosticStatus(
        level=DiagnosticStatus.ERROR,
        name="fsr_imu_bridge: imu",
        message="no IMU sample for 0.5 s",
        hardware_id="test",
        values=[KeyValue(key="fault", value="imu_lost")],
    )
    return lambda: pub.publish(DiagnosticArray(status=[status]))


def foreign_commander(node: Any) -> Callable[[], None]:
    from snake_msgs.msg import MotorCommand
    from snake_ros import topics

    node.create_publisher(MotorCommand, topics.MOTOR_COMMANDS, topics.DATA_QOS)  # being there is enough
    return lambda: None


def second_clock(node: Any) -> Callable[[], None]:
    from rosgraph_msgs.msg import Clock

    from snake_ros import topics

    node.create_publisher(Clock, topics.CLOCK, 10)
    return lambda: None


CASES = {
    "diagnostics_error": (publish_error, "fsr_imu_bridge: no IMU sample for 0.5 s", "imu_lost"),
    "foreign_commander": (
        foreign_commander,
        "foreign publisher of /motor_commands: node /intruder",
        "foreign_commander",
    ),
    # the supervisor's graph check, or the twin's own (it holds the joints on the same finding)
    "second_clock": (second_clock, ("2 publishers of /clock", "mock_hardware: 2 publishers of /clock"), "second_clock"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_fault_or_an_intruder_ends_the_trial_named(tmp_path: Path, intruder: Intruder, case: str) -> None:
    from snake_msgs.msg import TrialStatus

    act, reason, fault = CASES[case]
    proc = subprocess.Popen(
        [SNAKE, "trial", "--controller", "P", "--case", "i", "--out", str(tmp_path), "--no-picture"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while TrialStatus.PHASE_RUNNING not in intruder.phases and time.monotonic() < deadline:
            assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
            time.sleep(0.1)
        assert TrialStatus.PHASE_RUNNING in intruder.phases, "the trial never started"
        poke = act(intruder.node)
        end = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < end:
            poke()
            time.sleep(0.2)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, out  # an aborted trial
    trial = tmp_path / "p_i_s0000"
    result = json.loads((trial / "result.json").read_text())
    assert result["outcome"] == "aborted" and result["reason"].startswith(reason), result  # str or tuple
    assert result["fault"] == fault
    # well before the 180 s limit: the fault ended it, and the bag closed complete with the reason in it
    assert result["duration"] < 60
    from test_trial_ros import read_with_mcap, read_with_rosbags

    assert read_with_mcap(trial / "bag")["/motor_states"] > 0  # read to its summary: closed, not cut
    last = read_with_rosbags(trial / "bag")["/trial_status"][-1]
    assert last.outcome == "aborted" and last.reason.startswith(reason)


def test_a_second_supervisor_is_refused_and_ends_the_running_trial(tmp_path: Path, intruder: Intruder) -> None:
    from snake_msgs.msg import TrialStatus

    proc = subprocess.Popen(
        [SNAKE, "trial", "--controller", "P", "--case", "i", "--out", str(tmp_path), "--no-picture"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    second_dir = tmp_path / "second"
    try:
        deadline = time.monotonic() + 120
        while TrialStatus.PHASE_RUNNING not in intruder.phases and time.monotonic() < deadline:
            assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
            time.sleep(0.1)
        assert TrialStatus.PHASE_RUNNING in intruder.phases, "the trial never started"
        supervisor = str(Path(sys.executable).with_name("supervisor_node"))
        params = {"use_sim_time": "true", "controller": "P", "case": "i", "trial_dir": str(second_dir)}
        args = [supervisor, "--ros-args"] + [a for k, v in params.items() for a in ("-p", f"{k}:={v}")]
        second = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            second_out, _ = second.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            second.kill()
            second_out, _ = second.communicate()
            proc.send_signal(2)
            first_out, _ = proc.communicate(timeout=60)
            pytest.fail(f"the second supervisor did not stop:\n{second_out}\nthe first trial:\n{first_out}")
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    # the newcomer refuses, and leaves the running trial's nodes alone
    assert second.returncode == 3, second_out
    refused = json.loads((second_dir / "result.json").read_text())
    assert refused["reason"].startswith("refused to start: a second trial supervisor"), refused
    assert refused["fault"] == "second_supervisor" and refused["initial_shape"] is None
    # the running trial ends, naming the second supervisor, with its own bag closed by its own supervisor
    assert proc.returncode == 1, out
    trial = tmp_path / "p_i_s0000"
    result = json.loads((trial / "result.json").read_text())
    assert result["reason"].startswith("a second trial supervisor is on this ROS domain"), result
    assert result["fault"] == "second_supervisor"
    from test_trial_ros import read_with_mcap, read_with_rosbags

    assert read_with_mcap(trial / "bag")["/motor_states"] > 0
    # (the newcomer's own /trial_status is in this bag too: both publish on the one domain)
    assert any(m.phase == 4 and m.reason == result["reason"] for m in read_with_rosbags(trial / "bag")["/trial_status"])
