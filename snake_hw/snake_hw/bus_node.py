"""The Dynamixel bus node (lifecycle): /motor_states out, /motor_commands in, /diagnostics, torque/reboot/mode services."""

from __future__ import annotations

import itertools
import math
import statistics
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import rclpy.duration
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor, MultiThreadedExecutor
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.utilities import ok
from sensor_msgs.msg import JointState

from snake_core.config import ConfigError, load_config
from snake_core.signals import TOKEN_PARAM, JointCommand
from snake_hw.command_guard import FAULT_FOREIGN, CommandGuard, qualified
from snake_hw.dynamixel import control_table as ct
from snake_hw.dynamixel.client import FAULT_PORT_BUSY, FAULT_PORT_LOST, BusError, DynamixelBus, wire_bytes_per_cycle
from snake_hw.node_params import ParamError, check_period, check_rate, check_timeout, declare_number, string_list
from snake_msgs.msg import MotorCommand, MotorStates
from snake_msgs.srv import RebootMotors, SetOperatingMode, SetTorque
from snake_ros import topics
from snake_ros.msgconv import command_from_msg, header, joint_states_to_msg, motor_states_to_msg
from snake_ros.node import EXIT_OK, EXIT_USAGE, Stop
from snake_ros.node import run as run_node

LEVELS = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)
COMPONENT = topics.BUS_NODE
GRAPH_PERIOD = 0.2  # s between checks of who publishes /motor_commands
CONFIGURE_TIMEOUT = 15.0  # s: pinging and configuring 20 servos, with retries
# Last words of a node that exits on a fatal fault (say_last_words): how long it looks for listeners when
# the graph shows none, its shortest and longest saying, the pause between two rounds and one round's
# wait for acknowledgements. Fast DDS announces a participant every 3 s after its first five: under load
# a just-started node met the supervisor's participant up to 7.4 s after its first words (docs/safety.md)
LAST_WORDS_ALONE = 3.0  # s
LAST_WORDS_MIN = 8.0  # s
LAST_WORDS_WAIT = 12.0  # s
LAST_WORDS_QUIET = 0.5  # s between two rounds
LAST_WORDS_ACK = 3.5  # s: one round's wait for acknowledgements (Fast DDS's heartbeat period is 3 s)


class _Job:
    """A request the bus thread runs between cycles (service calls need the bus, which only that thread owns)."""

    def __init__(self, fn: Callable[[], Any]) -> None:
        self.fn = fn
        self.done = threading.Event()
        self.result: Any = None
        self.error: Exception | None = None


class BusNode(LifecycleNode):
    """Runs the bus in its own thread, paced by a timer on the node clock (so use_sim_time works).

    Lifecycle (docs/safety.md): configure opens the port (exclusively) and pings every servo, torque
    off; activate enables torque from goals = present angles and starts streaming; deactivate and
    error leave the safe state (position hold at the present angle, or torque off), watchdog armed.
    """

    def __init__(self) -> None:
        super().__init__(topics.BUS_NODE)
        config_dir = self.declare_parameter("config_dir", "").value
        port = self.declare_parameter("port", "").value
        rate = check_rate("rate", declare_number(self, "rate", 0.0))
        self.diag_period = check_period("diagnostics_period", declare_number(self, "diagnostics_period", 1.0))
        timeout = check_timeout("command_timeout", declare_number(self, "command_timeout", 0.0))
        commanders = string_list("commanders", self.declare_parameter("commanders", list(topics.COMMANDERS)).value)
        token = str(self.declare_parameter(TOKEN_PARAM, "").value)
        self.autostart = bool(self.declare_parameter("autostart", True).value)
        self.autostart_pending = self.autostart  # autostart has not activated the node yet
        cfg = load_config(Path(config_dir) if config_dir else None)
        self.cfg = cfg.motors
        self.bus = DynamixelBus(cfg.motors, cfg.robot, port=port or None, log=self.get_logger().info)
        self.rate = self._allowed_rate(rate or cfg.motors.rate)
        self.guard = CommandGuard(timeout or cfg.motors.command_timeout, commanders, token=token)
        self.state_pub = self.create_publisher(MotorStates, topics.MOTOR_STATES, topics.DATA_QOS)
        self.joint_pub = self.create_publisher(JointState, topics.JOINT_STATES, topics.DATA_QOS)
        self.pitch_names = cfg.robot.pitch_names
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DATA_QOS)
        self.create_subscription(MotorCommand, topics.MOTOR_COMMANDS, self._on_command, topics.COMMAND_SUB_QOS)
        services = MutuallyExclusiveCallbackGroup()
        self.create_service(SetTorque, topics.SRV_SET_TORQUE, self._on_torque, callback_group=services)
        self.create_service(RebootMotors, topics.SRV_REBOOT, self._on_reboot, callback_group=services)
        self.create_service(SetOperatingMode, topics.SRV_SET_MODE, self._on_mode, callback_group=services)
        self.lock = threading.Lock()
        self.pending: dict[str, tuple[int, float]] = {}
        self.jobs: deque[_Job] = deque()
        self.tick = threading.Event()
        self.stop = threading.Event()
        self.active = threading.Event()
        self.lifecycle = "unconfigured"
        self.fatal = ""  # a configure failure that retrying cannot fix (the port is another node's)
        self.overruns = 0
        self.cycle_starts: deque[float] = deque(maxlen=200)
        self.bus_problem = ""
        self.bus_fault = ""
        self.command_problem = ""
        self.last_levels: dict[str, tuple[int, str]] = {}
        self.last_verdict = ""
        self.hold_now = False
        self.hold_retry: set[str] = set()
        self.next_reopen = 0.0
        self.publisher_count = -1
        self.create_timer(1.0 / self.rate, self._on_timer)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.diag_period, self.publish_diagnostics)
        self.create_timer(GRAPH_PERIOD, self._check_commanders, clock=steady)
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

    # ------------------------------------------------------------------ lifecycle

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._submit(lambda: self.bus.open(enable_torque=False), timeout=CONFIGURE_TIMEOUT)
        except BusError as exc:
            self._lost(str(exc), exc.fault or FAULT_PORT_LOST)
            if exc.fault == FAULT_PORT_BUSY:
                self.fatal = str(exc)
            return TransitionCallbackReturn.FAILURE
        self.bus_problem = self.bus_fault = ""
        self.lifecycle = "inactive"
        self.get_logger().info(f"configured: {len(self.bus.servos)} servos on {self.bus.port_name}, torque off")
        self.publish_diagnostics()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._submit(self.bus.activate)
        except BusError as exc:
            self._lost(str(exc), exc.fault or FAULT_PORT_LOST)
            return TransitionCallbackReturn.FAILURE
        with self.lock:
            self.guard.reset()
            self.pending.clear()
        self.active.set()
        self.lifecycle = "active"
        self.get_logger().info("active: torque on from the present angles, streaming /motor_states")
        self.publish_diagnostics()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._go_safe("deactivated")
        self.lifecycle = "inactive"
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._submit_quietly(self.bus.close)
        self.lifecycle = "unconfigured"
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active.clear()
        self._submit_quietly(self.bus.close)
        self.lifecycle = "finalized"
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._go_safe("error")
        self._submit_quietly(self.bus.close)
        self.lifecycle = "unconfigured"
        return TransitionCallbackReturn.SUCCESS

    def _go_safe(self, why: str) -> None:
        """Stop cycling and leave the safe state: shutdown_torque 'hold' (present angle) or 'off'."""
        self.active.clear()
        with self.lock:
            self.guard.reset()
            self.pending.clear()
        if self.cfg.shutdown_torque == "off":
            self._submit_quietly(lambda: self.bus.set_torque([], False))
        else:
            self._submit_quietly(self.bus.hold)
        self.get_logger().info(f"{why}: servos in the safe state ({self.cfg.shutdown_torque}), watchdog armed")

    def _submit_quietly(self, fn: Callable[[], Any]) -> None:
        if not self.bus.is_open:
            return
        try:
            self._submit(fn)
        except BusError as exc:
            self.get_logger().error(f"safe state not fully applied: {exc}")

    # ------------------------------------------------------------------ executor side

    def _on_timer(self) -> None:
        if self.tick.is_set():
            self.overruns += 1  # the bus thread did not finish the last cycle within a period
        self.tick.set()

    def _check_commanders(self) -> None:
        """Who publishes /motor_commands: only the trial's commanders, one node each (contract 4)."""
        count = self.count_publishers(topics.MOTOR_COMMANDS)
        if count == self.publisher_count:
            return
        self.publisher_count = count
        names = [
            qualified(i.node_name, i.node_namespace) for i in self.get_publishers_info_by_topic(topics.MOTOR_COMMANDS)
        ]
        with self.lock:
            was = self.guard.foreign
            problem = self.guard.check_publishers(names)
            if problem and not was:
                self.hold_now = True
            if self.guard.unknown:
                self.publisher_count = -1  # a name still unknown: judge again at the next check
        if problem != was:
            if problem:
                self.get_logger().error(problem)
            else:
                self.get_logger().info("commanders back to normal")
            self.publish_diagnostics()

    def _on_command(self, msg: MotorCommand) -> None:
        if self.count_publishers(topics.MOTOR_COMMANDS) != self.publisher_count:
            self._check_commanders()  # a new publisher: judge it before taking its command
        if self._stray(msg.header.frame_id):
            return
        if not self.active.is_set():
            return  # inactive: the servos hold; commands mean nothing until activate
        cmd = command_from_msg(msg)
        try:
            self.bus.check_command(cmd)
        except BusError as exc:
            self.bus.stats.rejected_commands += 1
            self.command_problem = str(exc)
            self.get_logger().error(f"{exc}; the servos keep their previous goals")
            return
        with self.lock:
            if not self.guard.accept(cmd, self.now()):
                return
            for name, mode, goal in zip(cmd.name, cmd.mode, cmd.goal, strict=True):
                self.pending[name] = (int(mode), float(goal))

    def _stray(self, token: str) -> bool:
        """A command without the trial's token: refused, and every joint held when the refusal begins."""
        with self.lock:
            stray = self.guard.check_token(token, self.now())
            if stray.began:
                self.hold_now = True
        if stray.began:
            self.get_logger().error(f"{stray.why}; every joint held")
            self.publish_diagnostics()
        return bool(stray)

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
                self._run_jobs()
                if self.active.is_set():
                    self._step()
            except Exception as exc:  # the bus thread must outlive any surprise, and say what it was
                if not self.context.ok():
                    break  # Ctrl-C shut rclpy down mid-cycle: main() applies the shutdown torque policy
                # an unexpected error is a bug: keep where it happened in the log, not just its name
                self.get_logger().error(traceback.format_exc(limit=6))
                self._lost(f"bus thread error {type(exc).__name__}: {exc}", FAULT_PORT_LOST)
                self.bus._drop_port()

    def _step(self) -> None:
        if not self.bus.is_open:
            self._try_open()
            return
        self._guard_step()
        self._apply_pending()
        self.cycle_starts.append(time.monotonic())
        try:
            readings = self.bus.cycle(self.now)
            self.bus_problem = self.bus_fault = ""
        except BusError as exc:
            self._lost(str(exc), exc.fault or FAULT_PORT_LOST)
            return
        self.state_pub.publish(motor_states_to_msg(readings))
        self.joint_pub.publish(joint_states_to_msg(readings, self.pitch_names))
        self._publish_on_change()

    def _guard_step(self) -> None:
        """Joints whose goal outlived the command timeout (or all, for a foreign commander) go to hold."""
        with self.lock:
            due = self.guard.hold_all() if self.hold_now else self.guard.due(self.now())
            self.hold_now = False
            due = sorted({*due, *(n for n in self.hold_retry if n in self.guard.held)})
            for name in due:
                self.pending.pop(name, None)
        if due:
            try:
                self.hold_retry = set(self.bus.hold(due))  # a servo that missed it is held at the next cycle
            except BusError as exc:
                self._lost(str(exc), exc.fault or FAULT_PORT_LOST)

    def _try_open(self) -> None:
        now = time.monotonic()
        if now < self.next_reopen:
            return
        self.next_reopen = now + self.cfg.reopen_period
        try:
            self.bus.reopen()
            self.bus_problem = self.bus_fault = ""
            self.get_logger().info(f"bus up again on {self.bus.port_name}: {len(self.bus.servos)} servos")
            self.publish_diagnostics()
        except BusError as exc:
            if exc.args[0] != self.bus_problem:
                self.get_logger().error(str(exc))
            self.bus_problem, self.bus_fault = str(exc), exc.fault or FAULT_PORT_LOST
            self.publish_diagnostics()
            # consumers see that nothing is valid rather than silence
            self.state_pub.publish(motor_states_to_msg(self.bus.readings(self.now())))

    def _lost(self, why: str, fault: str) -> None:
        self.bus_problem, self.bus_fault = why, fault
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
                if not self.bus.is_open and self.active.is_set():
                    self._lost(str(exc), exc.fault or FAULT_PORT_LOST)
            except Exception as exc:  # a bug, or a reply the SDK choked on: the caller hears of it, named
                self.get_logger().error(traceback.format_exc(limit=6))
                job.error = BusError(f"bus request failed: {type(exc).__name__}: {exc}", FAULT_PORT_LOST)
                self.bus._drop_port()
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
                self._lost(str(exc), exc.fault or FAULT_PORT_LOST)

    # ------------------------------------------------------------------ diagnostics

    def fault(self) -> tuple[str, str, int]:
        """The fault of the moment (code, message, level 2 ERROR: the trial must end, 1 WARN), or ('', '', 0)."""
        if self.bus_problem:
            return self.bus_fault or FAULT_PORT_LOST, self.bus_problem, 2
        with self.lock:
            verdict = self.guard.verdict(self.now())
        if not self.active.is_set():
            # a stranger commanding an inactive node (the trial has just ended) is still worth naming
            return (verdict.fault, verdict.message, 1) if verdict.fault == FAULT_FOREIGN else ("", "", 0)
        faults = self.bus.faults()
        if faults:
            return (*faults[0], 2)
        return verdict.fault, verdict.message, (2 if verdict.error else 1) if verdict.fault else 0

    def _statuses(self) -> list[DiagnosticStatus]:
        code, problem, fault_level = self.fault()
        out = [self._loop_status(code, problem, fault_level)]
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
            if self.bus_problem:
                level, message = 2, f"bus down: {self.bus_problem}"
            elif not self.active.is_set():
                level, message = 0, self.lifecycle
            else:
                level, message = servo_level, servo_message
            if level == 2:
                values["fault"] = self._servo_fault(s.id, s.hardware_error, code if fault_level == 2 else "")
            out.append(
                DiagnosticStatus(
                    level=LEVELS[level],
                    name=f"{COMPONENT}: {s.name}",
                    message=message,
                    hardware_id=f"dynamixel id {s.id}",
                    values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
                )
            )
        return out

    @staticmethod
    def _servo_fault(sid: int, hardware_error: int, bus_fault: str) -> str:
        if hardware_error & 0x20:
            return f"overload:{sid}"
        if hardware_error:
            return f"hardware_error:{sid}"
        return bus_fault if bus_fault and not bus_fault.startswith("overload") else f"servo_silent:{sid}"

    def _loop_status(self, code: str, problem: str, fault_level: int) -> DiagnosticStatus:
        starts = list(self.cycle_starts)
        periods = [b - a for a, b in itertools.pairwise(starts)][-100:]
        rate = 1.0 / statistics.fmean(periods) if periods else 0.0
        jitter = statistics.pstdev(periods) if len(periods) > 1 else math.nan
        st = self.bus.stats
        loop: dict[str, object] = {
            "port": self.bus.port_name,
            "open": self.bus.is_open,
            "lifecycle": self.lifecycle,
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
            "watchdog_rearms": st.watchdog_rearms,
            "last_silence_s": f"{st.last_gap:.3f}",
            "rejected_commands": st.rejected_commands,
            "last_rejected_command": self.command_problem,
            "command_timeout_s": f"{self.guard.timeout:.3f}",
            "latency_timer": self.bus.latency_note,
        }
        with self.lock:
            loop["command_timeouts"] = self.guard.timeouts
            loop["refused_commands"] = self.guard.refused
            loop["held_joints"] = ",".join(sorted(self.guard.held))
        if code:
            level, message = fault_level, problem
            loop["fault"] = code
        elif self.command_problem:
            level, message = 1, f"last command rejected: {self.command_problem}"
        else:
            level, message = 0, "ok" if self.active.is_set() else self.lifecycle
        return DiagnosticStatus(
            level=LEVELS[level],
            name=f"{COMPONENT}: loop",
            message=message,
            hardware_id=self.bus.port_name,
            values=[KeyValue(key=k, value=str(v)) for k, v in loop.items()],
        )

    def publish_diagnostics(self) -> None:
        if not self.context.ok():
            return
        statuses = self._statuses()
        self.last_levels = {
            s.name: (int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else int(s.level), s.message)
            for s in statuses
        }
        self.diag_pub.publish(DiagnosticArray(header=header(self.now()), status=statuses))

    def _publish_on_change(self) -> None:
        # a fault must reach /diagnostics within the cycle that saw it, not at the next 1 Hz report
        changed = any(
            self.last_levels.get(f"{COMPONENT}: {s.name}", (None, None))[0] != level
            for s, level, _msg in self.bus.problems()
        )
        with self.lock:
            v = self.guard.verdict(self.now())
            verdict = f"{v.fault}:{v.error}"
        if verdict != self.last_verdict:
            self.last_verdict = verdict
            changed = True
        if changed:
            self.publish_diagnostics()

    def start_up(self) -> None:
        """autostart: configure then activate, as a lifecycle manager would; a failed configure is retried."""
        if self.fatal or self.lifecycle not in ("unconfigured", "inactive"):
            return
        if self.lifecycle == "inactive" and not self.autostart_pending:
            return  # deactivated on purpose: autostart does not undo that
        if self.lifecycle == "unconfigured" and self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            return
        self.autostart_pending = self.trigger_activate() != TransitionCallbackReturn.SUCCESS

    def say_last_words(self, executor: Any, wait: float = LAST_WORDS_WAIT) -> None:
        """Before exiting on a fatal fault: tell every /diagnostics subscriber of the graph (ERROR, fault).

        A node that has just started meets the graph one participant at a time, and matching is one-sided:
        this writer can have matched a reader whose participant has not yet matched it back, and that
        reader drops what it is sent (seen under load: the supervisor never heard a second bus node that
        the recorder did). So the words are said in rounds, each waiting for every matched reader's
        acknowledgement (readers acknowledge on the writer's heartbeat, every few seconds), until two
        rounds in a row reach every subscriber the graph shows, and not before LAST_WORDS_MIN s (a
        participant the graph does not show yet is met on its next announcement); at most ``wait`` s.
        """
        start = time.monotonic()
        end = start + wait
        alone_until = start + LAST_WORDS_ALONE
        reached = -1  # subscribers the last round reached, all of them acknowledging
        while ok() and time.monotonic() < end:
            matched = self.diag_pub.get_subscription_count()
            known = self.count_subscribers(topics.DIAGNOSTICS)
            if known == 0 and time.monotonic() > alone_until:
                break  # nobody listens
            if not matched:
                executor.spin_once(timeout_sec=0.05)
                continue
            self.publish_diagnostics()
            left = max(0.0, end - time.monotonic())
            acked = self.diag_pub.wait_for_all_acked(rclpy.duration.Duration(seconds=min(LAST_WORDS_ACK, left)))
            everyone = acked and matched >= self.count_subscribers(topics.DIAGNOSTICS)
            if everyone and reached == matched and time.monotonic() >= start + min(wait, LAST_WORDS_MIN):
                break
            reached = matched if everyone else -1
            executor.spin_once(timeout_sec=LAST_WORDS_QUIET)

    def shutdown(self) -> None:
        self.active.clear()
        self.stop.set()
        self.tick.set()
        self.worker.join(timeout=2.0)
        self.bus.close()


def _spin(node: BusNode, executor: Executor, stop: Stop) -> int:
    if node.autostart:
        node.start_up()
        node.create_timer(node.cfg.reopen_period, node.start_up, clock=Clock(clock_type=ClockType.STEADY_TIME))
    while ok() and not stop.requested and not node.fatal:
        executor.spin_once(timeout_sec=0.1)
    if node.fatal:
        print(f"dynamixel_bus_node: {node.fatal}", file=sys.stderr)
        node.say_last_words(executor)
        return EXIT_USAGE
    return EXIT_OK


def _close(node: BusNode) -> None:
    node.shutdown()


def main(args: list[str] | None = None) -> int:
    return run_node(
        "dynamixel_bus_node",
        BusNode,
        args=args,
        spin=_spin,
        close=_close,
        user_errors=(ConfigError, ParamError),
        executor=lambda: MultiThreadedExecutor(num_threads=3),
    )


if __name__ == "__main__":
    raise SystemExit(main())
