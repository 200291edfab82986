"""The mock hardware node: the MuJoCo twin behind the bus node's and bridge's topics, in real time or lockstep."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

from snake_core.config import ConfigError, SnakeConfig, load_config
from snake_core.signals import MODE_POSITION, TOKEN_PARAM, JointCommand
from snake_hw.command_guard import CommandGuard, qualified
from snake_hw.twin import Twin, TwinError
from snake_msgs.msg import (
    ContactForces,
    ControllerStatus,
    LinkPitches,
    MotorCommand,
    MotorStates,
    TrialStatus,
    WheelTracking,
)
from snake_msgs.srv import RebootMotors, SetOperatingMode, SetTorque
from snake_ros import msgconv, topics
from snake_ros.node import NodeError, Stop
from snake_ros.node import run as run_node

SRV_SETTLE = "/twin/settle"
# Stamps go through integer nanoseconds; a command "at t" may come back a nanosecond early.
STAMP_SLACK = 1e-6
CLOCK_HEARTBEAT = 0.1  # s of wall time between repeated /clock messages while the twin waits
CLOCK_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
GRAPH_PERIOD = 0.2  # s of wall time between checks of who publishes /motor_commands and /clock
# A message of the trial's nodes stamped this far past the twin's time read a clock that is not the twin's
# (the twin's time only runs forward, and every node reads it from this node's /clock).
FUTURE_STAMP = 0.1  # s
FAULT_CLOCK = "second_clock"


def twin_diagnostics(
    twin: Twin,
    config: SnakeConfig,
    values: dict[str, str],
    warn: str = "",
    guard: tuple[str, str, bool] | None = None,
) -> DiagnosticArray:
    """/diagnostics of the twin: its own status (``warn``: why it is WARN) and one per pitch servo.

    ``guard`` is the command guard's (code, message, is ERROR); an overload (addr 70) is ERROR with its
    code (docs/safety.md). The mock node publishes it once a second of twin time and on a change; the
    in-process runner records the same.
    """
    values = {"time": f"{twin.time:.3f}", **values, "stalls": str(twin.stalls), "case": twin.case_name}
    values["seed"] = str(twin.seed)
    overloaded = [str(config.motors.pitch_ids[i]) for i in range(len(twin.pitch_names)) if int(twin.hw_error[i])]
    level, message = (DiagnosticStatus.WARN, warn) if warn else (DiagnosticStatus.OK, "running")
    if overloaded:
        values["fault"] = "overload:" + ",".join(overloaded)
        level, message = DiagnosticStatus.ERROR, f"overload (addr 70) in servo ID {', '.join(overloaded)}"
    elif guard is not None:
        values["fault"] = guard[0]
        level, message = (DiagnosticStatus.ERROR if guard[2] else DiagnosticStatus.WARN), guard[1]
    statuses = [
        DiagnosticStatus(
            level=level,
            name="mock_hardware: twin",
            message=message,
            hardware_id="mujoco",
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
    ]
    for i, name in enumerate(twin.pitch_names):
        err = int(twin.hw_error[i])
        statuses.append(
            DiagnosticStatus(
                level=DiagnosticStatus.ERROR if err else DiagnosticStatus.OK,
                name=f"mock_hardware: {name}",
                message="hardware error: overload (addr 70 = 0x20)" if err else "ok",
                hardware_id=f"dynamixel id {config.motors.pitch_ids[i]}",
                values=[
                    KeyValue(key="torque_enabled", value=str(bool(twin.torque_on[i])).lower()),
                    KeyValue(key="operating_mode", value=str(int(twin.mode[i]))),
                    *([KeyValue(key="fault", value=f"overload:{config.motors.pitch_ids[i]}")] if err else []),
                ],
            )
        )
    return DiagnosticArray(header=msgconv.header(twin.time), status=statuses)


class MockHardware:
    """Owns the twin and the time loop; the ROS wiring only (all behaviour lives in snake_hw.twin)."""

    def __init__(
        self,
        node: Node,
        config: SnakeConfig,
        twin: Twin,
        *,
        lockstep: bool,
        rtf: float,
        commanders: tuple[str, ...] = topics.COMMANDERS,
        token: str = "",
    ) -> None:
        self.node = node
        self.config = config
        self.twin = twin
        self.lockstep = lockstep
        self.rtf = rtf
        self.period = 1.0 / config.controllers.rate
        self.status_stamp = -math.inf
        self.status_state = ControllerStatus.STATE_WAITING
        self.command_stamp = -math.inf
        self.trial_phase = TrialStatus.PHASE_IDLE  # the supervisor's, for the climb's lockstep
        self.trial_stamp = -math.inf  # the supervisor's last status tick, for the end rules' lockstep
        self.supervisor_late = False  # it missed a lockstep timeout: stepping without it until it speaks
        self.config_status_period = 1.0 / config.trial.status_rate
        self.status_period = self.config_status_period
        self.clock_conflict = ""  # why the trial clock is not this node's alone (held until the next settle)
        self.lockstep_timeouts = 0
        self.started = True  # main() clears it when the supervisor is to run the start sequence
        self.bad_commands = 0
        self.next_diagnostics = 0.0
        self.wall_start = time.monotonic()
        self.sim_start = twin.time
        # contract 4: the same guard as the bus node, on the twin's clock
        self.guard = CommandGuard(config.motors.command_timeout, commanders, token=token)
        self.publisher_count = -1
        self.next_graph_check = 0.0
        self.last_verdict = ""
        n = node
        self.pub_motor = n.create_publisher(MotorStates, topics.MOTOR_STATES, topics.DATA_QOS)
        self.pub_joints = n.create_publisher(JointState, topics.JOINT_STATES, topics.DATA_QOS)
        self.pub_contact = n.create_publisher(ContactForces, topics.CONTACT_FORCES, topics.DATA_QOS)
        self.pub_imu = n.create_publisher(Imu, topics.IMU, topics.DATA_QOS)
        self.pub_pitch = n.create_publisher(LinkPitches, topics.LINK_PITCHES, topics.DATA_QOS)
        self.pub_track = n.create_publisher(WheelTracking, topics.WHEEL_TRACKING, topics.DATA_QOS)
        self.pub_diag = n.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.EVENT_QOS)
        self.pub_clock = n.create_publisher(Clock, topics.CLOCK, CLOCK_QOS)
        n.create_subscription(MotorCommand, topics.MOTOR_COMMANDS, self.on_command, topics.COMMAND_SUB_QOS)
        n.create_subscription(ControllerStatus, topics.CONTROLLER_STATUS, self.on_status, topics.SUB_QOS)
        n.create_subscription(TrialStatus, topics.TRIAL_STATUS, self.on_trial_status, topics.TRIAL_STATUS_QOS)
        n.create_service(SetTorque, topics.SRV_SET_TORQUE, self.on_set_torque)
        n.create_service(RebootMotors, topics.SRV_REBOOT, self.on_reboot)
        n.create_service(SetOperatingMode, topics.SRV_SET_MODE, self.on_set_mode)
        n.create_service(Trigger, SRV_SETTLE, self.on_settle)
        n.create_service(Trigger, topics.SRV_TWIN_CONDITIONS, self.on_conditions)

    # ----- callbacks ---------------------------------------------------------------------------------

    def check_commanders(self, force: bool = False) -> None:
        """Only the trial's commanders may publish /motor_commands, one node each (as on the bus node)."""
        count = self.node.count_publishers(topics.MOTOR_COMMANDS)
        if count == self.publisher_count and not force:
            return
        self.publisher_count = count
        infos = self.node.get_publishers_info_by_topic(topics.MOTOR_COMMANDS)
        was = self.guard.foreign
        problem = self.guard.check_publishers([qualified(i.node_name, i.node_namespace) for i in infos])
        if self.guard.unknown:
            self.publisher_count = -1  # a name still unknown: judge again at the next check
        if problem and not was:
            self.hold(self.guard.hold_all())
        if problem != was:
            if problem:
                self.node.get_logger().error(problem)
            else:
                self.node.get_logger().info("commanders back to normal")
            self.publish_diagnostics()

    def hold(self, names: list[str]) -> None:
        """Position hold at the present angle (current-mode joints too); the active wheel stops."""
        joints = [n for n in names if n in self.twin.pitch_names]
        if joints:
            self.twin.set_mode(tuple(joints), MODE_POSITION)
        if "active_wheel" in names:
            stop = JointCommand(self.twin.time, ("active_wheel",), np.array([1], np.uint8), np.zeros(1))
            self.twin.write(stop)

    def guard_step(self) -> None:
        due = self.guard.due(self.twin.time)
        if due:
            self.hold(due)
        v = self.guard.verdict(self.twin.time)
        verdict = f"{v.fault}:{v.error}"
        if verdict != self.last_verdict:
            self.last_verdict = verdict
            self.publish_diagnostics()

    def on_command(self, msg: MotorCommand) -> None:
        if self.node.count_publishers(topics.MOTOR_COMMANDS) != self.publisher_count:
            self.check_commanders()
        stray = self.guard.check_token(msg.header.frame_id, self.twin.time)
        if stray:  # not the trial's: it neither moves a joint nor paces the lockstep
            if stray.began:
                self.node.get_logger().error(f"{stray.why}; every joint held")
                self.hold(self.guard.hold_all())
                self.publish_diagnostics()
            return
        stamp = self.stamp_of(msg.header.stamp, topics.MOTOR_COMMANDS)
        if self.clock_conflict:
            # which commander reads which clock is not known: none moves a joint until the next settle
            self.guard.refused += 1
            return
        try:
            cmd = msgconv.command_from_msg(msg)
            if self.guard.accept(cmd, self.twin.time):
                self.twin.write(cmd)
        except (ValueError, TwinError) as exc:
            # Like the bus node: refuse the whole command, keep the last goals, say what was wrong.
            self.bad_commands += 1
            self.node.get_logger().error(f"rejected /motor_commands: {exc}")
        if msg.name and stamp is not None:  # a waiting controller's empty command is not the commander's period
            self.command_stamp = max(self.command_stamp, stamp)

    def on_status(self, msg: ControllerStatus) -> None:
        stamp = self.stamp_of(msg.header.stamp, topics.CONTROLLER_STATUS)
        if stamp is not None:
            self.status_stamp = max(self.status_stamp, stamp)
        self.status_state = msg.state

    def on_trial_status(self, msg: TrialStatus) -> None:
        self.trial_phase = msg.phase
        stamp = self.stamp_of(msg.header.stamp, topics.TRIAL_STATUS)
        if stamp is not None:
            if stamp > self.trial_stamp:
                # the rate it ticks at (its rules.status_rate may differ from the config's)
                step = stamp - self.trial_stamp
                self.status_period = min(1.0, max(self.config_status_period, step))
                self.trial_stamp = stamp
            self.supervisor_late = False

    def stamp_of(self, stamp: Any, topic: str) -> float | None:
        """A message's stamp in s, or None (and a clock conflict) when it is ahead of the twin's time."""
        t = msgconv.from_time(stamp)
        if t <= self.twin.time + FUTURE_STAMP:
            return t
        self.conflict_clock(f"{topic} stamped {t:.3f} s while the twin's clock is at {self.twin.time:.3f} s")
        return None

    def check_graph(self, now: float) -> None:
        """Who publishes /motor_commands and /clock, every GRAPH_PERIOD s of wall time.

        Called between steps and while the twin waits for its lockstep partners: judged between steps
        only, a stranger the supervisor saw first went unreported here (CI), because the aborted
        trial's commands stopped and the twin stepped once per lockstep timeout until it ended.
        """
        if now < self.next_graph_check:
            return
        self.next_graph_check = now + GRAPH_PERIOD
        self.check_commanders()
        self.check_clock()

    def check_clock(self) -> None:
        """This node is the only /clock of a twin trial: a second publisher makes the trial's time ambiguous."""
        if self.node.count_publishers(topics.CLOCK) > 1:
            self.conflict_clock("")

    def conflict_clock(self, evidence: str) -> None:
        """Hold every joint and report ERROR second_clock once (the supervisor ends the trial on it)."""
        if self.clock_conflict:
            return
        infos = self.node.get_publishers_info_by_topic(topics.CLOCK)
        who = ", ".join(qualified(i.node_name, i.node_namespace) for i in infos)
        if evidence:
            # the stamp's node reads another clock: a second publisher, or itself without use_sim_time
            self.clock_conflict = (
                f"a second {topics.CLOCK}: {evidence}; its node reads another clock "
                f"(publishers: {who}; or the node runs without use_sim_time:=true)"
            )
        else:
            self.clock_conflict = f"{len(infos)} publishers of {topics.CLOCK} ({who}): the trial clock is ambiguous"
        self.node.get_logger().error(self.clock_conflict)
        self.hold(self.guard.hold_all())
        self.publish_diagnostics()

    def on_set_torque(self, req: Any, res: Any) -> Any:
        try:
            res.success, res.message = self.twin.set_torque(tuple(req.name), bool(req.enable))
        except TwinError as exc:
            res.success, res.message = False, str(exc)
        return res

    def on_reboot(self, req: Any, res: Any) -> Any:
        try:
            res.rebooted = self.twin.reboot(tuple(req.name))
            res.success, res.message = True, ""
        except TwinError as exc:
            res.success, res.message = False, str(exc)
        return res

    def on_set_mode(self, req: Any, res: Any) -> Any:
        try:
            self.twin.set_mode(tuple(req.name), int(req.mode))
            res.success, res.message = True, ""
        except TwinError as exc:
            res.success, res.message = False, str(exc)
        return res

    def on_settle(self, req: Any, res: Any) -> Any:
        """Back to the placement and settled (S2.2); the message is the initial shape and the time (JSON).

        The trial conditions (plate, load) follow when the trial's engine asks (/twin/apply_conditions).
        """
        self.started = True
        self.clock_conflict = ""
        self.twin.reset()
        shape = self.twin.settle()
        self.twin.read()  # the settling is before the trial: not published
        res.success = True
        res.message = json.dumps({"initial_shape": [float(v) for v in shape], "time": self.twin.time})
        return res

    def on_conditions(self, req: Any, res: Any) -> Any:
        """The case's trial conditions of S2.3: the plate removed (case iv), the backward load on (ii, iii)."""
        try:
            self.twin.apply_conditions()
        except TwinError as exc:
            res.success, res.message = False, str(exc)
            return res
        res.success = True
        res.message = f"case {self.twin.case_name}: plate removed, backward load {self.twin.backward_load:g} N"
        self.node.get_logger().info(res.message)
        return res

    # ----- time --------------------------------------------------------------------------------------

    def publish_due(self) -> None:
        self.pub_clock.publish(Clock(clock=msgconv.to_time(self.twin.time)))
        r = self.twin.read()
        for m in r.motors:
            self.pub_motor.publish(msgconv.motor_states_to_msg(m))
            self.pub_joints.publish(msgconv.joint_states_to_msg(m, self.twin.pitch_names))
        for c in r.contacts:
            self.pub_contact.publish(msgconv.contact_to_msg(c))
        for i in r.imu:
            self.pub_imu.publish(msgconv.imu_to_msg(i))
        for p in r.link_pitches:
            self.pub_pitch.publish(msgconv.link_pitches_to_msg(p))
        for w in r.tracks:
            self.pub_track.publish(msgconv.tracking_to_msg(w))
        self.guard_step()
        self.check_graph(time.monotonic())
        if self.twin.time >= self.next_diagnostics:
            self.next_diagnostics = self.twin.time + 1.0
            self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        twin = self.twin
        wall = time.monotonic() - self.wall_start
        rtf = (twin.time - self.sim_start) / wall if wall > 0 else 0.0
        values = {
            "real_time_factor": f"{rtf:.2f}",
            "lockstep": str(self.lockstep).lower(),
            "lockstep_timeouts": str(self.lockstep_timeouts),
            "rejected_commands": str(self.bad_commands),
        }
        warn = "lockstep timeouts" if self.lockstep_timeouts else ""
        verdict = self.guard.verdict(twin.time)
        values["command_timeouts"] = str(self.guard.timeouts)
        values["refused_commands"] = str(self.guard.refused)
        guard = (verdict.fault, verdict.message, verdict.error) if verdict.fault else None
        if self.clock_conflict:
            guard = (FAULT_CLOCK, self.clock_conflict, True)
        self.pub_diag.publish(twin_diagnostics(twin, self.config, values, warn, guard))

    def controller_present(self) -> bool:
        """A controller node publishes its status (its /clock subscription gets the heartbeat)."""
        return self.node.count_publishers(topics.CONTROLLER_STATUS) > 0

    def wait_for_start(self, executor: Executor) -> None:
        """Without auto_start, time stands at its start until /twin/settle runs the start sequence."""
        heartbeat = 0.0
        while rclpy.ok(context=self.node.context) and not self.started:
            if time.monotonic() >= heartbeat:
                self.pub_clock.publish(Clock(clock=msgconv.to_time(self.twin.time)))
                heartbeat = time.monotonic() + CLOCK_HEARTBEAT
            executor.spin_once(timeout_sec=0.02)
        self.publish_due()

    def supervisor_caught_up(self) -> bool:
        """The supervisor's end rules have run at their last due tick (every 1/status_rate of twin time).

        Without this wait the twin would run on while a starved supervisor had not yet judged the
        trial, and a ROS trial would end later than the same trial in process (docs/interfaces.md).
        """
        if self.supervisor_late or self.trial_phase != TrialStatus.PHASE_RUNNING:
            return True
        return self.trial_stamp >= self.twin.time - self.status_period - STAMP_SLACK

    def controller_caught_up(self) -> bool:
        """The commanders have had this period: the controller's status always, and a command from
        whoever commands now (the running controller, or the supervisor's climb of S2.2)."""
        t = self.twin.time - STAMP_SLACK
        if self.status_stamp < t:
            return False
        commanding = (
            self.status_state == ControllerStatus.STATE_RUNNING or self.trial_phase == TrialStatus.PHASE_CLIMBING
        )
        return not commanding or self.command_stamp >= t

    def all_caught_up(self) -> bool:
        return self.controller_caught_up() and self.supervisor_caught_up()

    def run(self, executor: Executor, duration: float) -> None:
        self.wait_for_start(executor)
        end = self.twin.time + duration if duration > 0 else math.inf
        first = True
        while rclpy.ok(context=self.node.context) and self.twin.time < end - 1e-9:
            if self.lockstep:
                timeout = self.config.sim.startup_timeout if first else self.config.sim.lockstep_timeout
                deadline = time.monotonic() + timeout
                # At the start, only wait for a controller to be there: its timer runs on /clock and
                # cannot tick before the clock first moves past one period.
                ready = self.controller_present if first else self.all_caught_up
                heartbeat = time.monotonic() + CLOCK_HEARTBEAT
                while not ready():
                    now = time.monotonic()
                    left = deadline - now
                    if left <= 0:
                        self.lockstep_timeouts += 1
                        if not first and self.controller_caught_up():
                            # the supervisor went quiet (it died, or it is starved): go on without it
                            # until its next status, rather than wait a timeout every period
                            self.supervisor_late = True
                        break
                    if now >= heartbeat:
                        # a late subscriber, or a jump of time by /twin/settle, still gets the clock
                        self.pub_clock.publish(Clock(clock=msgconv.to_time(self.twin.time)))
                        heartbeat = now + CLOCK_HEARTBEAT
                    self.check_graph(now)
                    executor.spin_once(timeout_sec=min(left, 0.02))
                first = False
            else:
                target = self.wall_start + (self.twin.time - self.sim_start) / self.rtf
                while True:
                    executor.spin_once(timeout_sec=0.0)
                    left = target - time.monotonic()
                    if left <= 0:
                        break
                    executor.spin_once(timeout_sec=min(left, 0.01))
            self.twin.step(self.period)
            self.publish_due()


def _build(hw: list[MockHardware]) -> Node:
    """The node and its twin from the parameters; NodeError names a bad one."""
    node = Node(topics.MOCK_NODE)
    case = node.declare_parameter("case", "i").value
    seed = int(node.declare_parameter("seed", -1).value)
    config_dir = str(node.declare_parameter("config_dir", "").value)
    lockstep = bool(node.declare_parameter("lockstep", False).value)
    rtf = float(node.declare_parameter("real_time_factor", 1.0).value)
    auto_start = bool(node.declare_parameter("auto_start", True).value)
    # trackway: laid over the bump (the settled start pose); behind_bump: to climb it first (S2.2)
    placement = str(node.declare_parameter("placement", "trackway").value)
    node.declare_parameter("duration", 0.0)
    commanders = tuple(str(c) for c in node.declare_parameter("commanders", list(topics.COMMANDERS)).value)
    token = str(node.declare_parameter(TOKEN_PARAM, "").value)
    try:
        config = load_config(Path(config_dir) if config_dir else None)
    except ConfigError as exc:
        raise NodeError(str(exc)) from exc
    if not (rtf > 0 and math.isfinite(rtf)):
        raise NodeError(f"real_time_factor {rtf} is not a positive number")
    if placement not in ("trackway", "behind_bump"):
        raise NodeError(f"parameter placement: {placement!r} is not 'trackway' or 'behind_bump'")
    try:
        # in lockstep the graph's DDS hops take no simulated time, so the twin adds them (contract 6)
        twin = Twin(config, str(case), None if seed < 0 else seed, placement=placement, simulate_ros=lockstep)
    except TwinError as exc:
        raise NodeError(str(exc)) from exc
    climbing = placement == "behind_bump"
    if climbing:
        node.get_logger().info(f"case {case}: straight behind the bump, waiting to be climbed (S2.2)")
    elif auto_start:
        shape = twin.start()
        twin.read()
        node.get_logger().info(
            f"case {case}: settled and torque on at t = {twin.time:.2f} s; initial shape (rad) "
            + json.dumps([round(float(v), 4) for v in shape])
        )
    mock = MockHardware(node, config, twin, lockstep=lockstep, rtf=rtf, commanders=commanders, token=token)
    mock.started = auto_start or climbing
    hw.append(mock)
    return node


def main(argv: list[str] | None = None) -> int:
    hw: list[MockHardware] = []

    def spin(node: Node, executor: Executor, _stop: Stop) -> None:
        hw[0].run(executor, float(node.get_parameter("duration").value))

    return run_node("mock_hardware_node", lambda: _build(hw), args=argv, spin=spin)


if __name__ == "__main__":
    raise SystemExit(main())
