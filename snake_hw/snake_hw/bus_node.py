"""The Dynamixel bus node: /motor_states out, /motor_commands in, /diagnostics, torque/reboot/mode services."""

from __future__ import annotations

import itertools
import math
import statistics
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node

from snake_core.config import ConfigError, load_config
from snake_core.signals import JointCommand
from snake_hw.dynamixel import control_table as ct
from snake_hw.dynamixel.client import BusError, DynamixelBus, wire_bytes_per_cycle
from snake_msgs.msg import MotorCommand, MotorStates
from snake_msgs.srv import RebootMotors, SetOperatingMode, SetTorque
from snake_ros import topics
from snake_ros.msgconv import command_from_msg, header, motor_states_to_msg
from snake_ros.node import run as run_node

LEVELS = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)


class _Job:
    """A request the bus thread runs between cycles (service calls need the bus, which only that thread owns)."""

    def __init__(self, fn: Callable[[], Any]) -> None:
        self.fn = fn
        self.done = threading.Event()
        self.result: Any = None
        self.error: Exception | None = None


class BusNode(Node):
    """Runs the bus in its own thread, paced by a timer on the node clock (so use_sim_time works)."""

    def __init__(self) -> None:
        super().__init__("dynamixel_bus")
        config_dir = self.declare_parameter("config_dir", "").value
        port = self.declare_parameter("port", "").value
        rate = float(self.declare_parameter("rate", 0.0).value)
        self.diag_period = float(self.declare_parameter("diagnostics_period", 1.0).value)
        cfg = load_config(Path(config_dir) if config_dir else None)
        self.cfg = cfg.motors
        self.bus = DynamixelBus(cfg.motors, cfg.robot, port=port or None, log=self.get_logger().info)
        self.rate = self._allowed_rate(rate or cfg.motors.rate)
        self.state_pub = self.create_publisher(MotorStates, topics.MOTOR_STATES, topics.DATA_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DATA_QOS)
        self.create_subscription(MotorCommand, topics.MOTOR_COMMANDS, self._on_command, topics.SUB_QOS)
        services = MutuallyExclusiveCallbackGroup()
        self.create_service(SetTorque, topics.SRV_SET_TORQUE, self._on_torque, callback_group=services)
        self.create_service(RebootMotors, topics.SRV_REBOOT, self._on_reboot, callback_group=services)
        self.create_service(SetOperatingMode, topics.SRV_SET_MODE, self._on_mode, callback_group=services)
        self.lock = threading.Lock()
        self.pending: dict[str, tuple[int, float]] = {}
        self.jobs: deque[_Job] = deque()
        self.tick = threading.Event()
        self.stop = threading.Event()
        self.overruns = 0
        self.cycle_starts: deque[float] = deque(maxlen=200)
        self.bus_problem = "not opened yet"
        self.command_problem = ""
        self.last_levels: dict[str, tuple[int, str]] = {}
        self.next_reopen = 0.0
        self.create_timer(1.0 / self.rate, self._on_timer)
        self.create_timer(self.diag_period, self.publish_diagnostics)
        self.worker = threading.Thread(target=self._run, name="dynamixel-bus", daemon=True)
        self.worker.start()

    def _allowed_rate(self, wanted: float) -> float:
        # one read + one write per cycle: the wire time of their bytes and two latency waits bound the rate
        n = len(self.bus.readable)
        wire = wire_bytes_per_cycle(n, fast=True) * 10.0 / self.cfg.baud
        ceiling = 1.0 / (wire + 2.0 * self.cfg.latency_timer + 0.002)
        if wanted > ceiling:
            self.get_logger().warn(f"rate {wanted:g} Hz exceeds what the bus allows (~{ceiling:.0f} Hz); using that")
            return ceiling
        return wanted

    # ------------------------------------------------------------------ executor side

    def _on_timer(self) -> None:
        if self.tick.is_set():
            self.overruns += 1  # the bus thread did not finish the last cycle within a period
        self.tick.set()

    def _on_command(self, msg: MotorCommand) -> None:
        cmd = command_from_msg(msg)
        try:
            self.bus.check_command(cmd)
        except BusError as exc:
            self.bus.stats.rejected_commands += 1
            self.command_problem = str(exc)
            self.get_logger().error(f"{exc}; the servos keep their previous goals")
            return
        with self.lock:
            for name, mode, goal in zip(cmd.name, cmd.mode, cmd.goal, strict=True):
                self.pending[name] = (int(mode), float(goal))

    def _submit(self, fn: Callable[[], Any], timeout: float = 5.0) -> Any:
        job = _Job(fn)
        with self.lock:
            self.jobs.append(job)
        self.tick.set()
        if not job.done.wait(timeout):
            raise BusError(f"the bus thread did not run the request within {timeout:g} s")
        if job.error is not None:
            raise job.error
        return job.result

    def _on_torque(self, req: SetTorque.Request, res: SetTorque.Response) -> SetTorque.Response:
        try:
            self._submit(lambda: self.bus.set_torque(list(req.name), bool(req.enable)))
            res.success, res.message = True, f"torque {'on' if req.enable else 'off'}: {', '.join(req.name) or 'all'}"
        except BusError as exc:
            res.success, res.message = False, str(exc)
        return res

    def _on_reboot(self, req: RebootMotors.Request, res: RebootMotors.Response) -> RebootMotors.Response:
        try:
            done = self._submit(lambda: self.bus.reboot(list(req.name)), timeout=10.0)
            res.success, res.rebooted = True, list(done)
            res.message = f"rebooted {', '.join(done)}" if done else "no servo needed a reboot"
        except BusError as exc:
            res.success, res.message = False, str(exc)
        return res

    def _on_mode(self, req: SetOperatingMode.Request, res: SetOperatingMode.Response) -> SetOperatingMode.Response:
        try:
            self._submit(lambda: self.bus.set_mode(list(req.name), int(req.mode)))
            res.success, res.message = True, f"{', '.join(req.name)} now in mode {req.mode}"
        except BusError as exc:
            res.success, res.message = False, str(exc)
        return res

    # ------------------------------------------------------------------ the bus thread

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _run(self) -> None:
        while not self.stop.is_set():
            if not self.tick.wait(0.5):
                continue
            self.tick.clear()
            try:
                self._step()
            except Exception as exc:  # the bus thread must outlive any surprise, and say what it was
                if not self.context.ok():
                    break  # Ctrl-C shut rclpy down mid-cycle: main() applies the shutdown torque policy
                # an unexpected error is a bug: keep where it happened in the log, not just its name
                self.get_logger().error(traceback.format_exc(limit=6))
                self._lost(f"bus thread error {type(exc).__name__}: {exc}")
                self.bus._drop_port()

    def _step(self) -> None:
        if not self.bus.is_open:
            self._try_open()
            return
        self._run_jobs()
        if not self.bus.is_open:
            return
        self._apply_pending()
        self.cycle_starts.append(time.monotonic())
        try:
            readings = self.bus.cycle(self.now)
            self.bus_problem = ""
        except BusError as exc:
            self._lost(str(exc))
            return
        self.state_pub.publish(motor_states_to_msg(readings))
        self._publish_on_change()

    def _try_open(self) -> None:
        now = time.monotonic()
        if now < self.next_reopen:
            return
        self.next_reopen = now + self.cfg.reopen_period
        try:
            if self.bus.stats.cycles or self.bus.stats.reopens:
                self.bus.reopen()
            else:
                self.bus.open()
            self.bus_problem = ""
            self.get_logger().info(f"bus up on {self.bus.port_name}: {len(self.bus.servos)} servos")
            self.publish_diagnostics()
        except BusError as exc:
            if exc.args[0] != self.bus_problem:
                self.get_logger().error(str(exc))
            self.bus_problem = str(exc)
            self.publish_diagnostics()
            # consumers see that nothing is valid rather than silence
            self.state_pub.publish(motor_states_to_msg(self.bus.readings(self.now())))

    def _lost(self, why: str) -> None:
        self.bus_problem = why
        self.get_logger().error(why)
        self.next_reopen = time.monotonic() + self.cfg.reopen_period
        self.publish_diagnostics()

    def _run_jobs(self) -> None:
        while True:
            with self.lock:
                job = self.jobs.popleft() if self.jobs else None
            if job is None:
                return
            try:
                job.result = job.fn()
            except BusError as exc:
                job.error = exc
                if not self.bus.is_open:
                    self._lost(str(exc))
            finally:
                job.done.set()

    def _apply_pending(self) -> None:
        with self.lock:
            pending, self.pending = self.pending, {}
        if not pending:
            return
        names = tuple(pending)
        cmd = JointCommand(
            stamp=self.now(),
            name=names,
            mode=np.array([pending[n][0] for n in names], dtype=np.uint8),
            goal=np.array([pending[n][1] for n in names], dtype=float),
        )
        try:
            for clamp in self.bus.set_goals(cmd):
                self.get_logger().warn(clamp, throttle_duration_sec=1.0)
        except BusError as exc:
            self.command_problem = str(exc)
            self.get_logger().error(str(exc))
            if not self.bus.is_open:
                self._lost(str(exc))

    # ------------------------------------------------------------------ diagnostics

    def _statuses(self) -> list[DiagnosticStatus]:
        out = []
        for s, servo_level, servo_message in self.bus.problems():
            values = {
                "id": s.id,
                "valid": s.valid,
                "error_byte": f"0x{s.error:02x}",
                "alert": bool(s.error & 0x80),
                "hardware_error": f"0x{s.hardware_error:02x} ({ct.describe_hardware_error(s.hardware_error)})",
                "temperature_degC": s.temperature,
                "voltage_V": s.voltage,
                "operating_mode": s.mode,
                "torque_enabled": s.torque,
                "missed_cycles": s.misses,
            }
            level, message = (
                (2, f"bus down: {self.bus_problem}") if not self.bus.is_open else (servo_level, servo_message)
            )
            out.append(
                DiagnosticStatus(
                    level=LEVELS[level],
                    name=f"dynamixel_bus: {s.name}",
                    message=message,
                    hardware_id=f"dynamixel id {s.id}",
                    values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
                )
            )
        starts = list(self.cycle_starts)
        periods = [b - a for a, b in itertools.pairwise(starts)][-100:]
        rate = 1.0 / statistics.fmean(periods) if periods else 0.0
        jitter = statistics.pstdev(periods) if len(periods) > 1 else math.nan
        st = self.bus.stats
        loop = {
            "port": self.bus.port_name,
            "open": self.bus.is_open,
            "rate_hz": f"{rate:.2f}",
            "target_rate_hz": f"{self.rate:.2f}",
            "jitter_ms": f"{jitter * 1000.0:.3f}",
            "overruns": self.overruns,
            "cycles": st.cycles,
            "comm_errors": st.comm_errors,
            "retries": st.retries,
            "fast_sync_read": self.bus.fast,
            "fast_sync_fallbacks": st.fast_fallbacks,
            "transactions_last_cycle": st.last_cycle_transactions,
            "bytes_last_cycle": st.last_cycle_bytes,
            "reopens": st.reopens,
            "rejected_commands": st.rejected_commands,
            "last_rejected_command": self.command_problem,
            "latency_timer": self.bus.latency_note,
        }
        level = 2 if self.bus_problem else (1 if self.command_problem else 0)
        message = self.bus_problem or (
            f"last command rejected: {self.command_problem}" if self.command_problem else "ok"
        )
        out.append(
            DiagnosticStatus(
                level=LEVELS[level],
                name="dynamixel_bus: loop",
                message=message,
                hardware_id=self.bus.port_name,
                values=[KeyValue(key=k, value=str(v)) for k, v in loop.items()],
            )
        )
        return out

    def publish_diagnostics(self) -> None:
        statuses = self._statuses()
        self.last_levels = {
            s.name: (int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else int(s.level), s.message)
            for s in statuses
        }
        self.diag_pub.publish(DiagnosticArray(header=header(self.now()), status=statuses))

    def _publish_on_change(self) -> None:
        # a fault must reach /diagnostics within the cycle that saw it, not at the next 1 Hz report
        changed = any(
            self.last_levels.get(f"dynamixel_bus: {s.name}", (None, None))[0] != level
            for s, level, _msg in self.bus.problems()
        )
        if changed:
            self.publish_diagnostics()

    def shutdown(self) -> None:
        self.stop.set()
        self.tick.set()
        self.worker.join(timeout=2.0)
        self.bus.close()


def _close(node: BusNode) -> None:
    node.shutdown()


def main(args: list[str] | None = None) -> int:
    return run_node(
        "dynamixel_bus_node",
        BusNode,
        args=args,
        close=_close,
        user_errors=(ConfigError,),
        executor=lambda: MultiThreadedExecutor(num_threads=3),
    )


if __name__ == "__main__":
    raise SystemExit(main())
