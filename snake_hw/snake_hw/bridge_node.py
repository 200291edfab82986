"""The FSR/IMU bridge node (lifecycle): Arduino lines in, /contact_forces, /imu, /link_pitches and /diagnostics out."""

from __future__ import annotations

import threading
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.utilities import ok
from sensor_msgs.msg import Imu

from snake_core.config import ConfigError, load_config
from snake_hw.bridge.core import BridgeCore
from snake_hw.bridge.reader import SerialLineReader
from snake_hw.node_params import ParamError, check_period, check_timeout, declare_number
from snake_msgs.msg import ContactForces, LinkPitches, MotorStates
from snake_ros import topics
from snake_ros.msgconv import contact_to_msg, header, imu_to_msg, link_pitches_to_msg
from snake_ros.node import Stop
from snake_ros.node import run as run_node

PITCH_NAMES = tuple(f"pitch_{j}" for j in range(1, 11))
FAULT_PORT_LOST = "port_lost"
FAULT_SILENT = "board_silent"


class BridgeNode(LifecycleNode):
    """Serial reading happens in its own thread; publishing is thread-safe in rclpy, so lines go out as they come.

    Lifecycle: configure opens the port and waits for a first valid line (the board's ping); activate
    starts publishing; deactivate and error stop it (the board has no actuator to make safe).
    """

    def __init__(self) -> None:
        super().__init__(topics.BRIDGE_NODE)
        config_dir = self.declare_parameter("config_dir", "").value
        port = self.declare_parameter("port", "").value
        period = check_period("diagnostics_period", declare_number(self, "diagnostics_period", 1.0))
        self.first_line_timeout = (
            check_timeout("first_line_timeout", declare_number(self, "first_line_timeout", 0.0), 0.1, 30.0) or 3.0
        )
        self.autostart = bool(self.declare_parameter("autostart", True).value)
        self.autostart_pending = self.autostart  # autostart has not activated the node yet
        cfg = load_config(Path(config_dir) if config_dir else None)
        self.sensors = cfg.sensors
        self.core = BridgeCore(cfg.sensors, cfg.fsr_calibration, cfg.robot.imu.offset)
        self.contact_pub = self.create_publisher(ContactForces, topics.CONTACT_FORCES, topics.DATA_QOS)
        self.imu_pub = self.create_publisher(Imu, topics.IMU, topics.DATA_QOS)
        self.pitch_pub = self.create_publisher(LinkPitches, topics.LINK_PITCHES, topics.DATA_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DATA_QOS)
        self.create_subscription(MotorStates, topics.MOTOR_STATES, self._on_states, topics.SUB_QOS)
        self.lock = threading.Lock()
        self.diag_lock = threading.Lock()  # the reader thread and the timer both report
        self.theta: dict[str, float] = {}
        self.port_state = "not opened yet"
        self.connected = False
        self.last_good = time.monotonic()
        self.good_lines = threading.Event()
        self.active = False
        self.lifecycle = "unconfigured"
        self.configure_problem = ""
        self.reported = (0, 0, 0)
        self.reported_health = self.core.health()
        self.port = port or cfg.sensors.port
        self.reader = self._new_reader()
        self.create_timer(period, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _new_reader(self) -> SerialLineReader:
        return SerialLineReader(
            self.port,
            self.sensors.baud,
            self._on_line,
            self.now,
            self._on_port,
            self.sensors.reopen_period,
            self.core.greeting(),
        )

    # ------------------------------------------------------------------ lifecycle

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.good_lines.clear()
        self.reader = self._new_reader()
        self.reader.start()
        if not self.good_lines.wait(self.first_line_timeout):
            self.reader.stop()
            self.configure_problem = (
                f"no valid line from the FSR/IMU board on {self.port} within {self.first_line_timeout:g} s "
                f"({self.port_state}): check the USB cable, the port in config/hardware.yaml and the firmware"
            )
            self.get_logger().error(self.configure_problem, throttle_duration_sec=5.0)
            self.publish_diagnostics()
            return TransitionCallbackReturn.FAILURE
        self.configure_problem = ""
        self.lifecycle = "inactive"
        self.get_logger().info(f"configured: the board answers on {self.port}")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active, self.lifecycle = True, "active"
        self.last_good = time.monotonic()
        self.publish_diagnostics()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active, self.lifecycle = False, "inactive"
        self.publish_diagnostics()
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active, self.lifecycle = False, "unconfigured"
        self.reader.stop()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active, self.lifecycle = False, "finalized"
        self.reader.stop()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active, self.lifecycle = False, "unconfigured"
        self.reader.stop()
        return TransitionCallbackReturn.SUCCESS

    def start_up(self) -> None:
        """autostart: configure then activate, as a lifecycle manager would; a failed configure is retried."""
        if self.lifecycle not in ("unconfigured", "inactive"):
            return
        if self.lifecycle == "inactive" and not self.autostart_pending:
            return  # deactivated on purpose: autostart does not undo that
        if self.lifecycle == "unconfigured" and self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            return
        self.autostart_pending = self.trigger_activate() != TransitionCallbackReturn.SUCCESS

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_states(self, msg: MotorStates) -> None:
        with self.lock:
            for name, valid, pos in zip(msg.name, msg.valid, msg.position, strict=False):
                if valid and name in PITCH_NAMES:
                    self.theta[name] = float(pos)

    def _on_port(self, connected: bool, why: str) -> None:
        self.connected = connected
        self.port_state = why
        if connected:
            self.core.stats.reopens = max(0, self.reader.opens - 1)
            self.core.reset_stream()
            self.get_logger().info(why)
        else:
            self.get_logger().error(why, throttle_duration_sec=5.0)
        self.publish_diagnostics()

    def _on_line(self, raw: bytes, arrival: float) -> None:
        if not self.context.ok():
            return  # the serial thread outlived a Ctrl-C by a line: nothing left to publish on
        out = self.core.line(raw, arrival)
        stats = self.core.stats
        if out is not None:
            self.last_good = time.monotonic()
            self.good_lines.set()
        if out is not None and self.active:
            contact, imu = out
            self.contact_pub.publish(contact_to_msg(contact))
            if imu is None:  # the board has no orientation for this line: health() says why
                if self.core.health() != self.reported_health:
                    self.publish_diagnostics()
                return
            self.imu_pub.publish(imu_to_msg(imu))
            with self.lock:
                theta = [self.theta.get(n) for n in PITCH_NAMES]
            # S1.2 needs every joint angle; until /motor_states has them all there is nothing honest to publish
            if all(t is not None for t in theta):
                self.pitch_pub.publish(
                    link_pitches_to_msg(self.core.link_pitches(imu, [float(t) for t in theta if t is not None]))
                )
        counts = (stats.corrupt, stats.dropped, stats.late)
        if counts != self.reported or self.core.health() != self.reported_health:
            # a fault reaches /diagnostics with the line that showed it, not at the next periodic report
            self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        with self.diag_lock:
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        if not self.context.ok():
            return
        st = self.core.stats
        silent = time.monotonic() - self.last_good
        fault = ""
        if self.configure_problem:
            level, message = DiagnosticStatus.ERROR, self.configure_problem
            fault = FAULT_PORT_LOST if not self.connected else FAULT_SILENT
        elif not self.active:
            level, message = DiagnosticStatus.OK, self.lifecycle
        elif not self.connected:
            level, message, fault = DiagnosticStatus.ERROR, self.port_state, FAULT_PORT_LOST
        elif silent > self.sensors.stale_after:
            level, message, fault = DiagnosticStatus.ERROR, f"no valid line for {silent:.1f} s", FAULT_SILENT
        elif (st.corrupt, st.dropped, st.late) != self.reported:
            level, message = (
                DiagnosticStatus.WARN,
                f"corrupt {st.corrupt}, dropped {st.dropped}, late {st.late}: {st.last_error}",
            )
        else:
            level, message = DiagnosticStatus.OK, "ok"
        self.reported = (st.corrupt, st.dropped, st.late)
        values = {
            "port": self.reader.port,
            "connected": self.connected,
            "good_lines": st.good,
            "corrupt_lines": st.corrupt,
            "dropped_lines": st.dropped,
            "late_lines": st.late,
            "overlong_runs": self.reader.splitter.overlong,
            "reopens": st.reopens,
            "last_error": st.last_error,
            "joint_angles_known": len(self.theta),
            "lifecycle": self.lifecycle,
        }
        if fault:
            values["fault"] = fault
        status = DiagnosticStatus(
            level=level,
            name="fsr_imu_bridge: board",
            message=message,
            hardware_id=self.reader.port,
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )
        health = self.core.health()
        self.reported_health = health
        levels = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN, "error": DiagnosticStatus.ERROR}
        fault_values = [KeyValue(key="fault", value=f.code) for f in health.faults[:1]]
        sensors = DiagnosticStatus(
            level=levels[health.level],
            name="fsr_imu_bridge: sensors",
            message=health.message,
            hardware_id=self.reader.port,
            values=fault_values
            + [KeyValue(key="faults", value=" ".join(f.code for f in health.faults))]
            + [KeyValue(key="status_word", value=f"{self.core.status:X}")]
            + [KeyValue(key=f"board_{k}", value=v) for k, v in self.core.info.items()],
        )
        self.diag_pub.publish(DiagnosticArray(header=header(self.now()), status=[status, sensors]))


def _spin(node: BridgeNode, executor: Executor, stop: Stop) -> None:
    if node.autostart:
        node.start_up()
        node.create_timer(node.sensors.reopen_period, node.start_up, clock=Clock(clock_type=ClockType.STEADY_TIME))
    while ok() and not stop.requested:
        executor.spin_once(timeout_sec=0.1)


def _close(node: BridgeNode) -> None:
    node.reader.stop()


def main(args: list[str] | None = None) -> int:
    return run_node(
        "fsr_imu_bridge_node", BridgeNode, args=args, spin=_spin, close=_close, user_errors=(ConfigError, ParamError)
    )


if __name__ == "__main__":
    raise SystemExit(main())
