"""The real controller node over Fast DDS: real sensor publishers in, commands and statuses out, holds on stale data."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

pytestmark = pytest.mark.ros

THETA = np.radians([12.0, -8.0, 20.0, -10.0, 5.0, 0.0, 7.0, -3.0, 2.0, 75.0])


class Rig:
    """The controller node plus a sensor node publishing MotorStates, ContactForces and Imu, on one executor."""

    def __init__(self, context: Any, **params: Any) -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from sensor_msgs.msg import Imu
        from std_srvs.srv import Trigger

        from snake_controllers.controller_node import ControllerNode
        from snake_msgs.msg import ContactForces, ControllerStatus, MotorCommand, MotorStates
        from snake_ros import topics

        overrides = [Parameter(k, value=v) for k, v in params.items()]
        self.node = ControllerNode(context=context, parameter_overrides=overrides)
        self.io = Node("test_sensors", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.io)
        self.motor_pub = self.io.create_publisher(MotorStates, topics.MOTOR_STATES, topics.DATA_QOS)
        self.contact_pub = self.io.create_publisher(ContactForces, topics.CONTACT_FORCES, topics.DATA_QOS)
        self.imu_pub = self.io.create_publisher(Imu, topics.IMU, topics.DATA_QOS)
        self.commands: list[MotorCommand] = []
        self.statuses: list[ControllerStatus] = []
        self.io.create_subscription(MotorCommand, topics.MOTOR_COMMANDS, self.commands.append, topics.SUB_QOS)
        self.io.create_subscription(ControllerStatus, topics.CONTROLLER_STATUS, self.statuses.append, topics.SUB_QOS)
        self.start_client = self.io.create_client(Trigger, "/controller/start")
        self.stop_client = self.io.create_client(Trigger, "/controller/stop")
        self.force = np.zeros(10)
        self.publish_contact = True
        self.motors_valid = True

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.io.destroy_node()

    def now(self) -> float:
        return float(self.io.get_clock().now().nanoseconds) * 1e-9

    def publish_sensors(self) -> None:
        from snake_core.kinematics import imu_pitch_from_link, quaternion_from_imu_pitch
        from snake_core.signals import ContactReadings, ImuReading, MotorReadings
        from snake_ros import msgconv

        t = self.now()
        names = tuple(f"pitch_{j}" for j in range(1, 11)) + tuple(f"yaw_{j}" for j in range(1, 10))
        readings = MotorReadings.empty(names, tuple(range(1, 20)), stamp=t)
        readings.valid[:] = self.motors_valid
        readings.position[:10] = THETA
        readings.current[:10] = 0.1
        self.motor_pub.publish(msgconv.motor_states_to_msg(readings))
        if self.publish_contact:
            f = self.force
            contact = ContactReadings(t, 0, t, f.copy(), f / 2, f / 2, np.ones(10), np.ones(10), f > 0)
            self.contact_pub.publish(msgconv.contact_to_msg(contact))
        phi = imu_pitch_from_link(0.0, math.radians(15.0))
        self.imu_pub.publish(msgconv.imu_to_msg(ImuReading(t, quaternion_from_imu_pitch(phi), phi)))

    def run_until(self, done: Callable[[], bool], timeout: float = 8.0, sensors: bool = True) -> None:
        """Spin (publishing sensors at about 30 Hz) until ``done`` or the timeout."""
        deadline = time.monotonic() + timeout
        next_pub = 0.0
        while time.monotonic() < deadline and not done():
            if sensors and time.monotonic() >= next_pub:
                self.publish_sensors()
                next_pub = time.monotonic() + 0.033
            self.executor.spin_once(timeout_sec=0.005)
        assert done(), "timed out waiting"

    def call(self, client: Any) -> Any:
        from std_srvs.srv import Trigger

        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(Trigger.Request())
        self.run_until(future.done)
        return future.result()


@pytest.fixture
def rig(ros_context: Any) -> Any:
    made: list[Rig] = []

    def make(**params: Any) -> Rig:
        made.append(Rig(ros_context, **params))
        return made[-1]

    yield make
    for r in made:
        r.close()


def _states(rig: Rig) -> list[int]:
    return [s.state for s in rig.statuses]


def test_node_waits_then_runs_p_hc_and_publishes_commands_in_limits(rig: Any) -> None:
    from snake_msgs.msg import ControllerStatus, MotorCommand

    r = rig(controller="P+HC")
    r.run_until(lambda: len(r.statuses) >= 3, sensors=False)
    assert r.statuses[0].state == ControllerStatus.STATE_WAITING
    assert r.statuses[0].controller == "P+HC"
    assert len(r.commands[0].name) == 0  # nothing to hold before a start

    result = r.call(r.start_client)
    assert result.success, result.message
    r.commands.clear()
    r.statuses.clear()
    r.run_until(lambda: sum(s.state == ControllerStatus.STATE_RUNNING for s in r.statuses) >= 20)
    running = [s for s in r.statuses if s.state == ControllerStatus.STATE_RUNNING]
    stamps = {(c.header.stamp.sec, c.header.stamp.nanosec) for c in r.commands}
    # every status has its tick's command, stamped identically (the lockstep contract)
    assert all((s.header.stamp.sec, s.header.stamp.nanosec) in stamps for s in running)
    cmd = r.commands[-1]
    goals = dict(zip(cmd.name, cmd.goal, strict=True))
    modes = dict(zip(cmd.name, bytes(cmd.mode), strict=True))
    assert all(modes[f"yaw_{j}"] == MotorCommand.MODE_POSITION and goals[f"yaw_{j}"] == 0.0 for j in range(1, 10))
    assert goals["pitch_10"] == pytest.approx(THETA[9])  # the active-wheel lift is held
    assert all(modes[f"pitch_{j}"] == MotorCommand.MODE_POSITION for j in range(1, 11))
    # no head force: Eq. 3 lowers theta_1 at k1 * dFmax = 0.1 rad/s from its start
    elapsed = running[-1].elapsed
    assert 0.0 < elapsed < 8.0
    assert goals["pitch_1"] < THETA[0]
    assert goals["pitch_1"] == pytest.approx(THETA[0] - 0.1 * elapsed, abs=0.03)
    assert all(math.isfinite(g) and abs(g) <= math.radians(100) for g in cmd.goal)


def test_node_holds_on_stale_contact_and_resumes(rig: Any) -> None:
    from snake_msgs.msg import ControllerStatus

    r = rig(controller="P+HC", autostart=True)
    r.run_until(lambda: sum(s.state == ControllerStatus.STATE_RUNNING for s in r.statuses) >= 10)
    r.publish_contact = False
    r.run_until(lambda: bool(r.statuses) and r.statuses[-1].state == ControllerStatus.STATE_HOLDING)
    held = r.statuses[-1]
    assert "contact forces" in held.reason and "old" in held.reason
    assert held.contact_age > 0.25
    n_cmd = len(r.commands)
    r.run_until(lambda: len(r.commands) >= n_cmd + 10)
    last_goals = [list(c.goal) for c in r.commands[n_cmd:]]
    assert all(g == last_goals[0] for g in last_goals)  # holding: the same goals every tick
    assert len(last_goals[0]) == 19
    r.publish_contact = True
    r.run_until(lambda: r.statuses[-1].state == ControllerStatus.STATE_RUNNING)


def test_node_stop_holds_and_bad_controller_faults(rig: Any) -> None:
    from snake_msgs.msg import ControllerStatus

    r = rig(controller="P+BC(A)", autostart=True)
    r.run_until(lambda: sum(s.state == ControllerStatus.STATE_RUNNING for s in r.statuses) >= 5)
    assert r.call(r.stop_client).success
    r.run_until(lambda: r.statuses[-1].state == ControllerStatus.STATE_HOLDING)
    assert "stopped" in r.statuses[-1].reason
    # a controller that raises: the node reports FAULT with the reason and keeps publishing the hold
    r.node.controller.compute = _boom  # type: ignore[method-assign]
    assert r.call(r.start_client).success
    r.run_until(lambda: r.statuses[-1].state == ControllerStatus.STATE_FAULT)
    assert "RuntimeError" in r.statuses[-1].reason and "encoder exploded" in r.statuses[-1].reason
    n = len(r.commands)
    r.run_until(lambda: len(r.commands) >= n + 3)
    goals = dict(zip(r.commands[-1].name, r.commands[-1].goal, strict=True))
    assert goals["pitch_3"] == pytest.approx(THETA[2])  # held at the angles it started from


def test_node_holds_on_invalid_readings_in_position_mode(rig: Any) -> None:
    """Issue 10 item 3: readings marked invalid are stale; holding is position hold, never a held current."""
    from snake_msgs.msg import ControllerStatus

    r = rig(controller="P+HC-tau", autostart=True)
    r.run_until(lambda: sum(s.state == ControllerStatus.STATE_RUNNING for s in r.statuses) >= 10)
    r.motors_valid = False  # every servo silent: the bus still publishes, all invalid
    r.run_until(lambda: r.statuses[-1].state == ControllerStatus.STATE_HOLDING)
    held = r.statuses[-1]
    assert "motor states" in held.reason and "old" in held.reason, held.reason
    n = len(r.commands)
    r.run_until(lambda: len(r.commands) >= n + 3)
    last = r.commands[-1]
    assert all(int(m) == 3 for m in last.mode), list(last.mode)  # no joint keeps a current goal
    goals = dict(zip(last.name, last.goal, strict=True))
    assert all(abs(goals[f"pitch_{j}"]) <= 3.2 for j in range(1, 11))
    r.motors_valid = True
    r.run_until(lambda: r.statuses[-1].state == ControllerStatus.STATE_RUNNING)


def test_position_hold_turns_current_goals_into_angles() -> None:
    from snake_controllers.base import Command
    from snake_controllers.loop import position_hold

    last = Command(
        name=("pitch_1", "pitch_2", "yaw_1"), mode=np.array([0, 3, 3], np.uint8), goal=np.array([0.5, 0.1, 0])
    )
    held = position_hold(last, np.array([0.3, 0.2]))
    assert held.mode.tolist() == [3, 3, 3] and held.goal.tolist() == [0.3, 0.1, 0.0]
    unknown = position_hold(last, np.array([math.nan, 0.2]))
    assert unknown.mode.tolist() == [0, 3, 3] and unknown.goal[0] == 0.0  # no angle yet: zero current


def _boom(*_: Any) -> Any:
    raise RuntimeError("encoder exploded")


def test_node_ticks_on_simulated_clock(rig: Any) -> None:
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock

    from snake_ros import msgconv

    r = rig(controller="P", use_sim_time=True)
    clock_pub = r.io.create_publisher(Clock, "/clock", QoSProfile(depth=10))
    sim = [100.0]

    def advance() -> bool:
        clock_pub.publish(Clock(clock=msgconv.to_time(sim[0])))
        sim[0] += 0.01
        return len(r.statuses) >= 5

    r.run_until(advance, sensors=False)
    stamps = [msgconv.from_time(s.header.stamp) for s in r.statuses]
    # stamped on the simulated clock, not the wall clock
    assert all(99.9 < s < sim[0] + 0.01 for s in stamps)
