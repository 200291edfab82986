"""The mock hardware node over real rclpy and Fast DDS: topics, types, rates, /clock, services, lockstep."""

from __future__ import annotations

import json
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from snake_core.config import load_config
from snake_hw.mock_hardware_node import SRV_SETTLE, MockHardware
from snake_hw.twin import Twin
from snake_msgs.msg import ContactForces, ControllerStatus, LinkPitches, MotorCommand, MotorStates, WheelTracking
from snake_msgs.srv import RebootMotors, SetOperatingMode, SetTorque
from snake_ros import msgconv, topics

pytestmark = pytest.mark.ros

SIM_SECONDS = 3.0


class TinyController:
    """Acts as the controller node does in lockstep: on each /clock tick, command first, status second."""

    token = ""  # the trial's command token it sends (none, like a bench's own commander)

    def __init__(self, node: Node, goal: float) -> None:
        self.node = node
        self.goal = goal
        self.received: dict[str, list[Any]] = defaultdict(list)
        self.cmd_pub = node.create_publisher(MotorCommand, topics.MOTOR_COMMANDS, topics.DATA_QOS)
        self.status_pub = node.create_publisher(ControllerStatus, topics.CONTROLLER_STATUS, topics.DATA_QOS)
        node.create_subscription(
            Clock, topics.CLOCK, self.on_clock, QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        )
        for topic, kind in [
            (topics.MOTOR_STATES, MotorStates),
            (topics.CONTACT_FORCES, ContactForces),
            (topics.IMU, Imu),
            (topics.LINK_PITCHES, LinkPitches),
            (topics.WHEEL_TRACKING, WheelTracking),
            (topics.DIAGNOSTICS, DiagnosticArray),
        ]:
            node.create_subscription(kind, topic, lambda m, t=topic: self.received[t].append(m), topics.SUB_QOS)

    def on_clock(self, msg: Clock) -> None:
        self.received[topics.CLOCK].append(msg)
        stamp = msgconv.from_time(msg.clock)
        self.cmd_pub.publish(
            MotorCommand(
                header=msgconv.header(stamp, self.token),
                name=["pitch_1"],
                mode=[MotorCommand.MODE_POSITION],
                goal=[self.goal],
            )
        )
        self.status_pub.publish(
            ControllerStatus(header=msgconv.header(stamp), controller="tiny", state=ControllerStatus.STATE_RUNNING)
        )


def call(executor: SingleThreadedExecutor, client: Any, request: Any) -> Any:
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(request)
    deadline = time.monotonic() + 10.0
    while not future.done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert future.done(), "service did not answer"
    return future.result()


@dataclass
class Rig:
    """A started twin behind a MockHardware on one node, and a commander on another, each with its executor."""

    twin: Twin
    shape: Any
    hw: MockHardware
    mock_exec: SingleThreadedExecutor
    mock_node: Node
    ctrl: TinyController
    test_exec: SingleThreadedExecutor
    test_node: Node


@pytest.fixture
def make_rig(ros_context: Any) -> Iterator[Callable[[Any, type[TinyController]], Rig]]:
    """Builds rigs on the test's context and destroys their nodes after the test, passed or failed.

    A node left alive by a failed test stays in the graph (the context's participant outlives its
    shutdown in this process), and the next test would see two /mock_hardware publishers of /clock.
    """
    made: list[Rig] = []

    def build(config: Any, commander: type[TinyController], token: str = "") -> Rig:
        made.append(rig(ros_context, config, commander, token))
        return made[-1]

    try:
        yield build
    finally:
        for r in made:
            for executor, node in ((r.test_exec, r.test_node), (r.mock_exec, r.mock_node)):
                executor.shutdown(timeout_sec=1.0)
                node.destroy_node()


def rig(ros_context: Any, config: Any, commander: type[TinyController], token: str = "") -> Rig:
    twin = Twin(config, "i", seed=3)
    shape = twin.start()
    twin.read()
    mock_node = Node("mock_hardware", context=ros_context)
    hw = MockHardware(mock_node, config, twin, lockstep=True, rtf=1.0, commanders=("/tiny_controller",), token=token)
    mock_exec = SingleThreadedExecutor(context=ros_context)
    mock_exec.add_node(mock_node)
    test_node = Node("tiny_controller", context=ros_context)
    ctrl = commander(test_node, float(shape[0] + 0.3))
    test_exec = SingleThreadedExecutor(context=ros_context)
    test_exec.add_node(test_node)
    return Rig(twin, shape, hw, mock_exec, mock_node, ctrl, test_exec, test_node)


def test_twin_node_lockstep_topics_rates_services(make_rig: Any) -> None:
    config = load_config()
    r = make_rig(config, TinyController)
    twin, hw, mock_exec = r.twin, r.hw, r.mock_exec
    ctrl, test_exec, test_node = r.ctrl, r.test_exec, r.test_node
    goal = ctrl.goal
    t_start = twin.time

    runner = threading.Thread(target=hw.run, args=(mock_exec, SIM_SECONDS), daemon=True)
    runner.start()
    deadline = time.monotonic() + 60.0
    while runner.is_alive() and time.monotonic() < deadline:
        test_exec.spin_once(timeout_sec=0.02)
    runner.join(timeout=5.0)
    assert not runner.is_alive(), "lockstep did not finish in 60 s of wall time"
    for _ in range(20):  # drain what is still in flight
        test_exec.spin_once(timeout_sec=0.02)

    # lockstep: every period waited for the tiny controller, none timed out
    assert hw.lockstep_timeouts == 0
    assert twin.time == pytest.approx(t_start + SIM_SECONDS, abs=1e-6)
    clocks = np.array([msgconv.from_time(c.clock) for c in ctrl.received[topics.CLOCK]])
    # time never runs back; a tick may come twice (the heartbeat repeats it while the twin waits on a
    # starved commander), and every period has its tick
    assert np.all(np.diff(clocks) >= 0)
    ticks = np.unique(clocks)
    period = 1.0 / config.controllers.rate
    assert np.allclose(np.diff(ticks), period, atol=1e-6)
    assert ticks[-1] - ticks[0] >= SIM_SECONDS - 2 * period

    # rates on simulated time, counted from the stamps
    def rate(topic: str) -> float:
        stamps = [msgconv.from_time(m.header.stamp) for m in ctrl.received[topic]]
        return (len(stamps) - 1) / (stamps[-1] - stamps[0])

    assert rate(topics.MOTOR_STATES) == pytest.approx(config.motors.rate, rel=0.05)
    for topic in (topics.CONTACT_FORCES, topics.IMU, topics.LINK_PITCHES):
        assert rate(topic) == pytest.approx(config.sensors.rate, rel=0.05)
    assert rate(topics.WHEEL_TRACKING) == pytest.approx(config.sim.tracking_rate, rel=0.05)
    assert 2 <= len(ctrl.received[topics.DIAGNOSTICS]) <= 5

    states = ctrl.received[topics.MOTOR_STATES][-1]
    assert list(states.name) == [f"pitch_{j}" for j in range(1, 11)] + [f"yaw_{j}" for j in range(1, 10)]
    # the commands reached the servo: pitch_1 went to its goal (within the servo's compliance)
    assert states.position[0] == pytest.approx(goal, abs=0.05)
    contact = ctrl.received[topics.CONTACT_FORCES][-1]
    assert len(contact.force) == 10 and len(contact.voltage_left) == 10
    track = ctrl.received[topics.WHEEL_TRACKING][-1]
    assert list(track.name) == [f"wheel_{k}" for k in range(1, 11)] + ["active_wheel"]
    assert len(ctrl.received[topics.LINK_PITCHES][-1].pitch) == 11

    # services, answered while the node spins (non-lockstep now: run it for a moment in real time x10)
    hw.lockstep = False
    hw.rtf = 10.0
    hw.wall_start, hw.sim_start = time.monotonic(), twin.time
    runner = threading.Thread(target=hw.run, args=(mock_exec, 2.0), daemon=True)
    runner.start()
    set_torque = test_node.create_client(SetTorque, topics.SRV_SET_TORQUE)
    res = call(test_exec, set_torque, SetTorque.Request(name=["pitch_2"], enable=False))
    assert res.success and not twin.torque_on[1]
    set_mode = test_node.create_client(SetOperatingMode, topics.SRV_SET_MODE)
    request = SetOperatingMode.Request(name=["pitch_3"], mode=SetOperatingMode.Request.MODE_CURRENT)
    assert call(test_exec, set_mode, request).success
    assert twin.mode[2] == SetOperatingMode.Request.MODE_CURRENT
    bad = call(test_exec, set_torque, SetTorque.Request(name=["pitch_12"], enable=True))
    assert not bad.success and "pitch_12" in bad.message
    reboot = test_node.create_client(RebootMotors, topics.SRV_REBOOT)
    res = call(test_exec, reboot, RebootMotors.Request(name=[]))
    assert res.success and list(res.rebooted) == []
    settle = test_node.create_client(Trigger, SRV_SETTLE)
    res = call(test_exec, settle, Trigger.Request())
    assert res.success and len(json.loads(res.message)["initial_shape"]) == 10
    wall0, sim0 = time.monotonic(), twin.time
    runner.join(timeout=10.0)
    assert not runner.is_alive()
    # the start sequence re-ran: servos back in position mode, torque on, shape recorded
    assert twin.torque_on.all() and (twin.mode == SetOperatingMode.Request.MODE_POSITION).all()
    assert twin.initial_shape is not None
    # real time x10: the sim ran no faster than asked
    assert (twin.time - sim0) <= 10.0 * (time.monotonic() - wall0) + 0.5


class WallClockController(TinyController):
    """A controller started without use_sim_time: it stamps with the wall clock, not the twin's /clock."""

    def on_clock(self, msg: Clock) -> None:
        now = time.time()
        self.cmd_pub.publish(
            MotorCommand(
                header=msgconv.header(now), name=["pitch_1"], mode=[MotorCommand.MODE_POSITION], goal=[self.goal]
            )
        )
        self.status_pub.publish(
            ControllerStatus(header=msgconv.header(now), controller="tiny", state=ControllerStatus.STATE_RUNNING)
        )


def test_a_commander_on_another_clock_is_held_and_named(make_rig: Any) -> None:
    """Stamps ahead of the twin's time: ERROR second_clock naming both causes, joints held, no free run."""
    import dataclasses

    config = load_config()
    config = dataclasses.replace(config, sim=dataclasses.replace(config.sim, lockstep_timeout=0.05))
    r = make_rig(config, WallClockController)
    shape, hw, mock_exec = r.shape, r.hw, r.mock_exec
    ctrl, test_exec = r.ctrl, r.test_exec
    runner = threading.Thread(target=hw.run, args=(mock_exec, 0.3), daemon=True)
    runner.start()
    deadline = time.monotonic() + 60.0
    while runner.is_alive() and time.monotonic() < deadline:
        test_exec.spin_once(timeout_sec=0.02)
    runner.join(timeout=5.0)
    assert not runner.is_alive()
    for _ in range(20):
        test_exec.spin_once(timeout_sec=0.02)
    assert "stamped" in hw.clock_conflict and "use_sim_time" in hw.clock_conflict, hw.clock_conflict
    # the foreign stamps did not pass the lockstep: every period waited for an honest one
    assert hw.lockstep_timeouts >= 25
    errors = [
        s
        for d in ctrl.received[topics.DIAGNOSTICS]
        for s in d.status
        if s.name == "mock_hardware: twin" and s.level == DiagnosticStatus.ERROR
    ]
    assert errors and {kv.key: kv.value for kv in errors[-1].values}["fault"] == "second_clock"
    # none of its commands moved a joint: pitch_1 holds the start shape, not the goal 0.3 rad away
    assert hw.guard.refused >= 25
    position = ctrl.received[topics.MOTOR_STATES][-1].position[0]
    assert abs(position - shape[0]) < 0.05


class TrialController(TinyController):
    token = "trial-abc"


def _run_briefly(r: Rig, seconds: float) -> None:
    runner = threading.Thread(target=r.hw.run, args=(r.mock_exec, seconds), daemon=True)
    runner.start()
    deadline = time.monotonic() + 60.0
    while runner.is_alive() and time.monotonic() < deadline:
        r.test_exec.spin_once(timeout_sec=0.02)
    runner.join(timeout=5.0)
    assert not runner.is_alive()
    for _ in range(20):
        r.test_exec.spin_once(timeout_sec=0.02)


@pytest.mark.parametrize("commander", [TrialController, TinyController], ids=["with_token", "without_token"])
def test_only_commands_with_the_trial_token_move_a_joint(make_rig: Any, commander: type[TinyController]) -> None:
    """The graph finds nothing wrong (an allowed name): the token alone tells a stranger's first samples."""
    import dataclasses

    config = load_config()
    config = dataclasses.replace(config, sim=dataclasses.replace(config.sim, lockstep_timeout=0.05))
    r = make_rig(config, commander, token="trial-abc")
    _run_briefly(r, 1.0)
    position = r.ctrl.received[topics.MOTOR_STATES][-1].position[0]
    warned = [
        s
        for d in r.ctrl.received[topics.DIAGNOSTICS]
        for s in d.status
        if s.name == "mock_hardware: twin"
        and s.level == DiagnosticStatus.WARN
        and {kv.key: kv.value for kv in s.values}.get("fault") == "foreign_commander"
    ]
    if commander is TrialController:
        assert position == pytest.approx(r.ctrl.goal, abs=0.1) and not warned and r.hw.guard.refused == 0
        assert r.hw.lockstep_timeouts == 0
        return
    assert abs(position - r.shape[0]) < 0.05  # held at the start shape, not at the goal 0.3 rad away
    assert warned and "command token" in warned[0].message
    assert r.hw.guard.refused >= 80
    # a refused command does not pace the lockstep either: each period waited for the trial's commander
    assert r.hw.lockstep_timeouts >= 80
