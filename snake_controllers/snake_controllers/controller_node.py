"""The 100 Hz controller node: sensor topics in, /motor_commands then /controller_status out on every tick."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import KeyValue
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from snake_controllers import registry
from snake_controllers.base import Command, Controller, build_controller
from snake_controllers.observation import CONTACT, IMU, MOTORS, Observation, ObservationBuilder
from snake_core.config import ConfigError, load_config
from snake_msgs.msg import ContactForces, ControllerStatus, LinkPitches, MotorCommand, MotorStates
from snake_ros import msgconv, topics

_SENSOR_NAMES = {MOTORS: "motor states", CONTACT: "contact forces", IMU: "IMU"}


class ControllerNode(Node):
    """Wires topics, services and a timer on the node clock to a ROS-free Controller; no control math here."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("controller", **kwargs)
        self.declare_parameter("config_dir", "")
        self.declare_parameter("controller", "")
        self.declare_parameter("autostart", False)
        directory = self.get_parameter("config_dir").value
        self.config = load_config(Path(directory) if directory else None)
        name = self.get_parameter("controller").value or self.config.controllers.default
        self.name = str(name)
        self.controller: Controller = build_controller(self.name, self.config)
        self.autostart = bool(self.get_parameter("autostart").value)
        self.stale_after = self.config.controllers.stale_after
        self.builder = ObservationBuilder(self.config.robot, self.config.motors)

        self._running = False
        self._stopped = False
        self._fault = ""
        self._last: Command | None = None  # last safe command: what a hold repeats
        self._ticks = 0
        self._compute_time = 0.0
        self._offset = 0.0  # s of holding, taken out of controller time so Eq. 1-3 resume without a jump
        self._prev_t: float | None = None
        self._t0 = 0.0

        self.create_subscription(MotorStates, topics.MOTOR_STATES, self._on_motors, topics.SUB_QOS)
        self.create_subscription(ContactForces, topics.CONTACT_FORCES, self._on_contact, topics.SUB_QOS)
        self.create_subscription(Imu, topics.IMU, self._on_imu, topics.SUB_QOS)
        self.create_subscription(LinkPitches, topics.LINK_PITCHES, self._on_pitches, topics.SUB_QOS)
        self.cmd_pub = self.create_publisher(MotorCommand, topics.MOTOR_COMMANDS, topics.DATA_QOS)
        self.status_pub = self.create_publisher(ControllerStatus, topics.CONTROLLER_STATUS, topics.DATA_QOS)
        self.create_service(Trigger, "/controller/start", self._on_start)
        self.create_service(Trigger, "/controller/stop", self._on_stop)
        # the node clock: /clock drives it under use_sim_time, so lockstep with the twin works
        self.timer = self.create_timer(1.0 / self.config.controllers.rate, self._tick)
        self.get_logger().info(f"controller {self.name!r} at {self.config.controllers.rate:g} Hz")

    def _now(self) -> float:
        return float(self.get_clock().now().nanoseconds) * 1e-9

    def _on_motors(self, msg: MotorStates) -> None:
        self.builder.add_motors(msgconv.motor_states_from_msg(msg))

    def _on_contact(self, msg: ContactForces) -> None:
        self.builder.add_contact(msgconv.contact_from_msg(msg))

    def _on_imu(self, msg: Imu) -> None:
        self.builder.add_imu(msgconv.imu_from_msg(msg))

    def _on_pitches(self, msg: LinkPitches) -> None:
        self.builder.add_link_pitches(msgconv.link_pitches_from_msg(msg))

    def _start(self, t: float) -> tuple[bool, str]:
        obs = self.builder.observation(t)
        if not self.builder.has_motors:
            return False, "no motor states received for every pitch joint yet"
        if obs.age(MOTORS) > self.stale_after:
            return False, f"motor states are {obs.age(MOTORS):.3f} s old (limit {self.stale_after:g} s)"
        try:
            self.controller.reset(t, obs.theta)
        except Exception as exc:
            return False, f"reset failed: {exc}"
        self._last = self.controller.hold_command(obs.theta)
        self._running, self._stopped, self._fault = True, False, ""
        self._offset, self._t0, self._ticks = 0.0, t, 0
        return True, f"started {self.name} at t = {t:.3f} s from the present joint angles"

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self._start(self._now())
        self.get_logger().info(response.message)
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        was = self._running
        self._running, self._stopped = False, True
        response.success = True
        response.message = "stopped; holding the last goals" if was else "was not running"
        return response

    def _stale(self, obs: Observation) -> str:
        for sensor in sorted(self.controller.sensors):
            age = obs.age(sensor)
            if age > self.stale_after:
                what = _SENSOR_NAMES.get(sensor, sensor)
                if not np.isfinite(age):
                    return f"no {what} received"
                return f"{what} {age:.3f} s old (limit {self.stale_after:g} s)"
        return ""

    def _tick(self) -> None:
        t = self._now()
        dt = 0.0 if self._prev_t is None else t - self._prev_t
        self._prev_t = t
        if self.autostart and not self._running and not self._stopped and not self._fault and self._last is None:
            self._start(t)
        obs = self.builder.observation(t)
        values: dict[str, float] = {}
        command = self._last
        if self._fault:
            state, reason = ControllerStatus.STATE_FAULT, self._fault
        elif self._stopped and self._last is not None:
            state, reason = ControllerStatus.STATE_HOLDING, "stopped by /controller/stop"
        elif not self._running:
            state = ControllerStatus.STATE_WAITING
            reason = "waiting for motor states" if not self.builder.has_motors else "not started (/controller/start)"
        else:
            reason = self._stale(obs)
            if reason:
                state = ControllerStatus.STATE_HOLDING
                self._offset += dt
            else:
                state, reason, command, values = self._update(t - self._offset, obs)
        self._publish(t, state, reason, command, values, obs)

    def _update(self, t_ctrl: float, obs: Observation) -> tuple[int, str, Command | None, dict[str, float]]:
        start = time.perf_counter()
        try:
            command = self.controller.update(t_ctrl, obs)
            command.to_joint_command(t_ctrl).check()
        except Exception as exc:  # any plugin failure must leave the motors holding, and say why
            self._compute_time = time.perf_counter() - start
            self._fault = f"{self.name} raised {type(exc).__name__}: {exc}"
            self._running = False
            self.get_logger().error(self._fault)
            return ControllerStatus.STATE_FAULT, self._fault, self._last, {}
        self._compute_time = time.perf_counter() - start
        self._ticks += 1
        self._last = command
        if self.controller.finished:
            return ControllerStatus.STATE_FINISHED, "propagation finished", command, dict(command.values)
        return ControllerStatus.STATE_RUNNING, "", command, dict(command.values)

    def _publish(
        self, t: float, state: int, reason: str, command: Command | None, values: dict[str, float], obs: Observation
    ) -> None:
        # lockstep (docs/interfaces.md): the command first, then the status, both stamped with the tick
        if command is None:
            self.cmd_pub.publish(MotorCommand(header=msgconv.header(t)))  # no joints: nothing to hold yet
        else:
            self.cmd_pub.publish(msgconv.command_to_msg(command.to_joint_command(t)))
        status = ControllerStatus(
            header=msgconv.header(t),
            controller=self.name,
            state=state,
            reason=reason,
            elapsed=(t - self._t0 - self._offset) if self._last is not None else 0.0,
            tick=self._ticks,
            compute_time=self._compute_time,
            motor_state_age=_age(obs, MOTORS),
            contact_age=_age(obs, CONTACT),
            imu_age=_age(obs, IMU),
            values=[KeyValue(key=k, value=f"{v:.6g}") for k, v in values.items()],
        )
        self.status_pub.publish(status)


def _age(obs: Observation, sensor: str) -> float:
    age = obs.age(sensor)
    return float(age) if np.isfinite(age) else -1.0  # -1: never received


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args)
    node: ControllerNode | None = None
    try:
        node = ControllerNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (ConfigError, registry.RegistryError) as exc:
        print(f"controller_node: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
