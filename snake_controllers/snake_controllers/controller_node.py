"""The 100 Hz controller node: sensor topics in, /motor_commands then /controller_status out on every tick."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from snake_controllers import registry
from snake_controllers.base import Controller, build_controller
from snake_controllers.loop import ControllerLoop, ControllerState
from snake_controllers.params import GAINS
from snake_core.config import ConfigError, load_config
from snake_core.signals import TOKEN_PARAM
from snake_msgs.msg import ContactForces, ControllerStatus, LinkPitches, MotorCommand, MotorStates
from snake_ros import msgconv, node, topics
from snake_ros.params import ParameterSection


class ControllerNode(Node):
    """Wires topics, services and a timer on the node clock to a ROS-free Controller; no control math here."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("controller", **kwargs)
        self.declare_parameter("config_dir", "", ParameterDescriptor(read_only=True))
        self.declare_parameter(
            "controller",
            "",
            ParameterDescriptor(read_only=True, description="registered controller name (snake controllers)"),
        )
        self.declare_parameter("autostart", False)
        # the trial's command token (docs/safety.md): the hardware node refuses a command without it
        self.token = str(self.declare_parameter(TOKEN_PARAM, "", ParameterDescriptor(read_only=True)).value)
        directory = self.get_parameter("config_dir").value
        self.config = load_config(Path(directory) if directory else None)
        name = self.get_parameter("controller").value or self.config.controllers.default
        self.name = str(name)
        self.controller: Controller = build_controller(self.name, self.config)
        # the controller's gains as gains.<name> (docs/controllers.md): checked by its Params schema,
        # refused while it runs, and a new controller object from the new gains otherwise
        self.gains = ParameterSection(
            self,
            type(self.controller).Params,
            self.controller.params,
            GAINS,
            busy=self._busy,
            on_change=self._new_gains,
        )
        if self.gains.values != self.controller.params:
            self._new_gains(self.gains.values)
        self.autostart = bool(self.get_parameter("autostart").value)
        self._fault_logged = ""
        self.loop = ControllerLoop(self.name, self.controller, self.config, autostart=self.autostart)
        self.builder = self.loop.builder

        self.create_subscription(MotorStates, topics.MOTOR_STATES, self._on_motors, topics.SENSOR_SUB_QOS)
        self.create_subscription(ContactForces, topics.CONTACT_FORCES, self._on_contact, topics.SENSOR_SUB_QOS)
        self.create_subscription(Imu, topics.IMU, self._on_imu, topics.SENSOR_SUB_QOS)
        self.create_subscription(LinkPitches, topics.LINK_PITCHES, self._on_pitches, topics.SENSOR_SUB_QOS)
        self.cmd_pub = self.create_publisher(MotorCommand, topics.MOTOR_COMMANDS, topics.COMMAND_QOS)
        self.status_pub = self.create_publisher(ControllerStatus, topics.CONTROLLER_STATUS, topics.EVENT_QOS)
        self.create_service(Trigger, "/controller/start", self._on_start)
        self.create_service(Trigger, "/controller/stop", self._on_stop)
        # the node clock: /clock drives it under use_sim_time, so lockstep with the twin works
        self.timer = self.create_timer(1.0 / self.config.controllers.rate, self._tick)
        self.get_logger().info(f"controller {self.name!r} at {self.config.controllers.rate:g} Hz")

    def _busy(self) -> str:
        return f"controller {self.name} runs a trial (call /controller/stop first)" if self.loop.running else ""

    def _new_gains(self, params: Any) -> None:
        self.controller = type(self.controller)(params, self.config.robot, self.config.motors)
        if hasattr(self, "loop"):
            self.loop.controller = self.controller
        self.get_logger().info(f"{self.name}: new gains {params}")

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

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self.loop.start(self._now())
        self.get_logger().info(response.message)
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = True, self.loop.stop()
        return response

    def _tick(self) -> None:
        tick = self.loop.tick(self._now())
        if tick.state is ControllerState.FAULT and tick.reason != self._fault_logged:
            self._fault_logged = tick.reason
            self.get_logger().error(tick.reason)
        # lockstep (docs/interfaces.md): the command first, then the status, both stamped with the tick
        if tick.command is None:
            # no joints: nothing to hold yet
            self.cmd_pub.publish(MotorCommand(header=msgconv.header(tick.t, self.token)))
        else:
            self.cmd_pub.publish(msgconv.command_to_msg(tick.command.to_joint_command(tick.t), self.token))
        self.status_pub.publish(msgconv.controller_status_to_msg(self.name, tick))


def main(args: list[str] | None = None) -> int:
    errors = (ConfigError, registry.RegistryError, InvalidParameterTypeException, InvalidParameterValueException)
    return node.run("controller_node", ControllerNode, args=args, user_errors=errors)


if __name__ == "__main__":
    sys.exit(main())
