"""The trial supervisor node: the trial engine's ROS runner (topics and services in, the engine's actions out)."""

from __future__ import annotations

import json
import os
import secrets
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor
from rclpy.node import Node
from std_srvs.srv import Trigger

from snake_bringup.engine import (
    ABORTED,
    Action,
    ApplyConditions,
    Command,
    Conflict,
    ControllerStarted,
    Diagnostic,
    Done,
    Ending,
    EngineError,
    Finish,
    Interrupt,
    NodeLost,
    Ready,
    ResultError,
    SafeState,
    Sample,
    Settle,
    Settled,
    SetTorque,
    StartController,
    StopController,
    TrialEngine,
    TrialSetup,
    trial_id,
)
from snake_bringup.lifecycle import HardwareLifecycle
from snake_bringup.liveness import STREAMS, silent_stream
from snake_controllers.params import RULES
from snake_core.config import CASE_NAMES, ConfigError, load_config
from snake_core.config.trial import TrialConfig
from snake_core.signals import TOKEN_PARAM
from snake_core.terrain import Terrain
from snake_hw.command_guard import FAULT_FOREIGN
from snake_msgs.msg import (
    ContactForces,
    ControllerStatus,
    LinkPitches,
    MotorCommand,
    MotorStates,
    TerrainProfile,
    TrialStatus,
    WheelTracking,
)
from snake_msgs.srv import SetTorque as SetTorqueSrv
from snake_ros import msgconv, topics
from snake_ros.node import NodeError, Stop
from snake_ros.node import run as run_node
from snake_ros.params import ParameterSection

# A wall tick later than this after the previous one means the supervisor itself was starved of CPU.
WATCH_GAP = 0.5  # s
# The graph must show no other supervisor, commander or clock for this long before the trial begins:
# DDS discovery of a node that was already there takes a moment. 1 s was once too short in a full
# make test (a second supervisor saw the first only after it had begun); Fast DDS announces a
# participant every 3 s, so a node missed at first is seen within one announcement.
CONFLICT_GRACE = 3.0  # s, wall clock
CONFLICT_EVERY = 0.5  # s, wall clock between graph checks
# A hardware node's foreign_commander ends the trial this long after it came, unless this node's graph
# names the stranger first (a better reason). The joints are held meanwhile; chosen (0.2-2 s): a discovery
# round on one PC, short beside the trial.
FOREIGN_GRACE = 1.0  # s, wall clock
CLOCK_LEAP = 30.0  # s of trial clock between two status ticks (0.1 s apart): only a second /clock makes that
RECORDER_TAIL = 0.5  # s, wall clock between the trial's last status and the recorder's stop
CONFLICT_ACK_TIMEOUT = 3.0  # s, wall clock a refused supervisor waits for the other to have its status
# Who may publish /motor_commands: the trial's controller node and this supervisor (the climb).
COMMANDERS = ("controller", "trial_supervisor")
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # rmw's name for an endpoint whose node discovery has not named yet
EXIT_ABORTED = 3
EXIT_NO_RESULT = 4


class SupervisorNode(Node):
    """Feeds the engine what the graph says and carries out what the engine asks."""

    def __init__(self) -> None:
        super().__init__("trial_supervisor")
        self.declare_parameter("controller", "P+HC")
        self.declare_parameter("case", "i")
        self.declare_parameter("seed", 0)
        self.declare_parameter("hardware", "sim")
        self.declare_parameter("trial_dir", "")
        self.declare_parameter("config_dir", "")
        self.declare_parameter("start", "settle")  # settle (twin placement), climb (S2.2), none
        self.declare_parameter("max_duration", 0.0)  # s; 0 keeps trial.max_duration from config
        self.declare_parameter("record", True)  # wait until the recorder records every trial topic
        # on the robot: configure and activate the bus node and the bridge (lifecycle) before the trial;
        # false: only check that someone else did, and refuse the trial on a node left inactive
        self.declare_parameter("manage_lifecycle", True)
        # the trial's command token, in the header of the supervisor's own commands (docs/safety.md)
        self.declare_parameter(TOKEN_PARAM, "")
        p = self.get_parameter
        self.token = str(p(TOKEN_PARAM).value)
        self.controller = str(p("controller").value)
        self.case = str(p("case").value)
        if self.case not in CASE_NAMES:
            raise NodeError(f"parameter case: {self.case!r} is not one of {', '.join(CASE_NAMES)}")
        self.hardware = str(p("hardware").value)
        if self.hardware not in ("sim", "real"):
            raise NodeError(f"parameter hardware: {self.hardware!r} is not 'sim' or 'real'")
        self.start_mode = str(p("start").value)
        self.record = bool(p("record").value)
        config_dir = str(p("config_dir").value)
        self.config = load_config(Path(config_dir) if config_dir else None)
        ident = trial_id(self.controller, self.case, int(p("seed").value))
        self.trial_id = ident.name
        # the end rules as rules.<name> parameters (docs/trials.md): the trial schema checks a change,
        # refused once the trial has started
        self.rule_params = ParameterSection(
            self, TrialConfig, self.config.trial, RULES, busy=self._started, on_change=self._new_rules
        )
        self.config = replace(self.config, trial=self.rule_params.values)
        self._ident, self._max_duration = ident, float(p("max_duration").value)
        try:
            self.engine = self._engine()
        except EngineError as exc:
            raise NodeError(f"parameter start: {exc}") from exc
        self.trial = self.engine.trial
        trial_dir = str(p("trial_dir").value)
        self.trial_dir = Path(trial_dir) if trial_dir else Path("runs") / ident.folder
        self.finished = False
        self.stop_recorder = False  # the recorder is to be stopped once the trial is over
        self._last_tick: float | None = None  # the trial clock at the last status tick
        self.exit_code = EXIT_ABORTED
        self.wall_start = time.monotonic()

        self.motor: MotorStates | None = None
        self.contact: ContactForces | None = None
        self.pitches: LinkPitches | None = None
        self.tracking: WheelTracking | None = None
        self.status: ControllerStatus | None = None
        self.last_seen: dict[str, float] = {}
        self.last_stamp: dict[str, float] = {}  # the stamp of each stream's last message (node clock)
        self._pending: set[str] = set()
        self._running_since = float("inf")
        self._last_watch = time.monotonic()
        self._watch_from = 0.0
        self._recorder_ready = not self.record
        self._recorder_asked = 0.0
        self._graph_clear_since: float | None = None
        self._ready_since: float | None = None
        self._next_graph_check = 0.0
        self._waiting_message = "waiting for the graph"

        q = topics.SUB_QOS
        self.create_subscription(MotorStates, topics.MOTOR_STATES, self._on("motor"), q)
        self.create_subscription(ContactForces, topics.CONTACT_FORCES, self._on("contact"), q)
        self.create_subscription(LinkPitches, topics.LINK_PITCHES, self._on("pitches"), q)
        self.create_subscription(WheelTracking, topics.WHEEL_TRACKING, self._on("tracking"), q)
        self.create_subscription(ControllerStatus, topics.CONTROLLER_STATUS, self._on("status"), q)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics, q)
        # Every supervisor signs its /trial_status (header.frame_id); one signed by another is a second
        # supervisor, even one that was there only for a moment: transient local, so its history comes too.
        self.instance = f"trial_supervisor/{os.getpid()}-{secrets.token_hex(4)}"
        self.other_supervisor = ""
        self._complaints: dict[str, str] = {}  # component -> its latest WARN/ERROR message
        self._foreign_evidence: tuple[str, float] | None = None  # a hardware node's foreign_commander, due at
        self.lifecycle: HardwareLifecycle | None = None
        if self.hardware == "real":
            manage = bool(p("manage_lifecycle").value)
            self.lifecycle = HardwareLifecycle(self, topics.HARDWARE_NODES, manage, self._complaints.get)
        self.create_subscription(TrialStatus, topics.TRIAL_STATUS, self._on_trial_status, topics.TRIAL_STATUS_QOS)
        self.pub_status = self.create_publisher(TrialStatus, topics.TRIAL_STATUS, topics.TRIAL_STATUS_QOS)
        self.pub_terrain = self.create_publisher(TerrainProfile, topics.TERRAIN, topics.LATCHED_QOS)
        # Only a climbing supervisor commands the motors, and only once it has the robot: a newcomer
        # that refuses to start must not appear among the running trial's commanders.
        self.pub_command: Any = None
        self._torque_calls = 0  # SetTorque requests not answered yet
        self._held_command: Any = None  # the newest climb command, sent once they are answered
        self.cli_start = self.create_client(Trigger, topics.SRV_CONTROLLER_START)
        self.cli_stop = self.create_client(Trigger, topics.SRV_CONTROLLER_STOP)
        self.cli_settle = self.create_client(Trigger, topics.SRV_TWIN_SETTLE)
        self.cli_conditions = self.create_client(Trigger, topics.SRV_TWIN_CONDITIONS)
        self.cli_recorder_stop = self.create_client(Trigger, topics.SRV_RECORDER_STOP)
        self.cli_recorder_status = self.create_client(Trigger, "/recorder/status")
        self.cli_torque = self.create_client(SetTorqueSrv, topics.SRV_SET_TORQUE)
        self.create_service(Trigger, topics.SRV_TRIGGER_PROPAGATION, self._on_trigger)
        self.create_service(Trigger, topics.SRV_TRIAL_ABORT, self._on_abort)
        self._publish_terrain()
        self.create_timer(1.0 / self.trial.status_rate, self._tick)
        # The climb's goals come from this node: at the controller's rate, well inside the bus node's
        # command timeout (a 10 Hz goal against a 100 ms timeout would be held at every jitter).
        self._climb_timer = None
        if self.start_mode == "climb":
            self._climb_timer = self.create_timer(1.0 / self.config.controllers.rate, self._climb_tick)
        # Wall-clock work: waiting for the graph (the twin holds time still until it is settled), the
        # watchdog and the graph checks, which must run when simulated time stops (a dead twin stops /clock).
        self.create_timer(0.1, self._wall_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"trial {self.trial_id}: {self.controller} on case {self.case} ({self.hardware}), start by {self.start_mode}"
        )

    # ---- inputs -----------------------------------------------------------------------------------

    def _on(self, name: str) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            setattr(self, name, msg)
            self.last_seen[name] = time.monotonic()
            header = getattr(msg, "header", None)
            if header is not None:
                self.last_stamp[name] = msgconv.from_time(header.stamp)

        return callback

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            name, level, message, fault = msgconv.diagnostic_from_msg(status)
            component = name.split(":", 1)[0]
            if level >= 1:
                self._complaints[component] = message
            if level >= 1 and fault == FAULT_FOREIGN and component in topics.COMMANDED_NODES:
                self._foreign_seen(component, message)
            self.execute(self.engine.handle(Diagnostic(name, level, message, fault), self.now()))
            # an ERROR names its own fault (a second bus node's port_busy comes with "unconfigured")
            if self.lifecycle is not None and component in topics.HARDWARE_NODES and level < 2:
                self._check_lifecycle(component, {kv.key: kv.value for kv in status.values})

    def _foreign_seen(self, component: str, message: str) -> None:
        """The hardware refused a foreign command: the trial ends, named by the graph when it can say who.

        The hardware sees a stranger's first sample, by its token, before this node's graph may list the
        stranger (or ever, for a one-shot publisher); its WARN is then the evidence.
        """
        if self.engine.ended or self.engine.stage.name == "WAITING":
            return
        wall = time.monotonic()
        self._check_graph(wall)
        if not self.engine.ended and self._foreign_evidence is None:
            self._foreign_evidence = (f"{component}: {message}", wall + FOREIGN_GRACE)
            self._next_graph_check = wall  # look at the graph at every tick until then

    def _end_on_foreign_evidence(self, wall: float) -> None:
        if self._foreign_evidence is None or self.engine.ended:
            return
        what, due = self._foreign_evidence
        if wall >= due:
            self.get_logger().error(what)
            self.execute(self.engine.handle(Conflict(what, FAULT_FOREIGN), self.now()))
        else:
            self._next_graph_check = wall

    def _check_lifecycle(self, component: str, values: dict[str, str]) -> None:
        """A hardware node that leaves active once the trial has the robot ends the trial, named."""
        state = values.get("lifecycle")
        if state is None or state == "active" or self.engine.ended or self.engine.stage.name == "WAITING":
            return
        what = f"{component} left the active state ({state}) during the trial"
        self.get_logger().error(what)
        self.execute(self.engine.handle(Conflict(what, "lifecycle"), self.now()))

    def _on_trial_status(self, msg: TrialStatus) -> None:
        if msg.header.frame_id != self.instance and not self.other_supervisor:
            self.other_supervisor = msg.header.frame_id or "(unsigned)"
            self._check_graph(time.monotonic())

    def _on_trigger(self, _req: Any, resp: Any) -> Any:
        resp.success, resp.message = self.engine.trigger(self.now())
        return resp

    def _on_abort(self, _req: Any, resp: Any) -> Any:
        self.on_interrupt("aborted by the operator")
        resp.success, resp.message = True, "ending the trial"
        return resp

    def on_interrupt(self, reason: str) -> None:
        """Ctrl-C, SIGTERM (snake_ros.node) or /trial/abort: the engine ends the trial, safely."""
        self.execute(self.engine.handle(Interrupt(reason), self.now()))

    def now(self) -> float:
        return float(self.get_clock().now().nanoseconds) * 1e-9

    def _publish_terrain(self) -> None:
        terrain = Terrain(self.config.terrain, self.config.case(self.case))
        x, z = terrain.profile(0.005)
        msg = TerrainProfile(header=msgconv.header(self.now(), "trackway"), case_name=self.case)
        msg.x, msg.z, msg.finish_x = x.tolist(), z.tolist(), float(terrain.finish_x)
        self.pub_terrain.publish(msg)

    def _sample(self, t: float) -> Sample:
        names = self.config.robot.pitch_names
        angles = errors = forces = pitches = wx = wz = None
        if self.motor is not None:
            readings = msgconv.motor_states_from_msg(self.motor)
            angles = np.asarray(readings.select(names, readings.position), dtype=float)
            errors = np.asarray(readings.select(names, readings.hardware_error), dtype=np.int64)
        if self.contact is not None:
            forces = np.array(self.contact.force, dtype=float)
        if self.pitches is not None and len(self.pitches.pitch):
            pitches = np.array(self.pitches.pitch, dtype=float)
        n = self.config.robot.n_wheels
        if self.tracking is not None:
            wx = np.array(self.tracking.x[:n], dtype=float)
            wz = np.array(self.tracking.z[:n], dtype=float)
        status = self.status
        return Sample(
            t=t,
            joint_angles=angles,
            hardware_error=errors,
            wheel_forces=forces,
            link_pitches=pitches,
            wheel_x=wx,
            wheel_z=wz,
            controller_state=None if status is None else int(status.state),
            controller_reason="" if status is None else str(status.reason),
        )

    # ---- clocks -----------------------------------------------------------------------------------

    def _tick(self) -> None:
        t = self.now()
        if self._clock_jumped(t):
            return
        if not self.engine.done and not self.engine.commanding:
            self.execute(self.engine.tick(self._sample(t)))
        if not self.finished:
            self._publish_status(t)

    def _clock_jumped(self, t: float) -> bool:
        """A trial clock that runs backwards, or leaps ahead, while the trial runs: a second /clock.

        The twin's clock never runs backwards once the trial runs, and this node, starved of CPU on a
        loaded machine, may miss ticks but not CLOCK_LEAP of them; either ends the trial before a rule
        reads the foreign time (the graph check finds the second publisher too, but only every
        CONFLICT_EVERY of wall time, and a rule could fire on the leap first).
        """
        last, self._last_tick = self._last_tick, t
        if self.hardware != "sim" or last is None or self.engine.ended or self.engine.stage.name != "RUNNING":
            return False
        if t >= last - 1e-3 and t - last <= CLOCK_LEAP:
            return False
        who = ", ".join(_who(i) for i in self.get_publishers_info_by_topic(topics.CLOCK))
        what = f"the trial clock jumped from {last:.3f} s to {t:.3f} s: a second /clock publisher? ({who})"
        self.get_logger().error(what)
        # the trial ends at the last time read from its own clock, not at the foreign one
        self.execute(self.engine.handle(Conflict(what, "second_clock"), last))
        return True

    def _climb_tick(self) -> None:
        if self.engine.commanding:
            t = self.now()
            self.execute(self.engine.tick(self._sample(t)))
            if not self.engine.commanding and not self.finished:
                self._publish_status(t)  # at once: the twin steps with this node only while it climbs
        elif self._climb_timer is not None and self.engine.stage.name != "WAITING":
            self._climb_timer.cancel()  # the climb is over: the controller commands from here on
            self._climb_timer = None

    def _wall_tick(self) -> None:
        wall = time.monotonic()
        self.execute(self.engine.poll(wall))
        if self.finished:
            return
        if wall >= self._next_graph_check:
            # before the start, at every tick: a supervisor that sees this one may end its trial at once
            waiting = self.engine.stage.name == "WAITING"
            self._next_graph_check = wall + (0.0 if waiting else CONFLICT_EVERY)
            self._check_graph(wall)
        self._end_on_foreign_evidence(wall)
        if self.engine.stage.name == "WAITING" and not self.engine.ended:
            self._wait_for_graph(wall)
            self._publish_status(self.now())
        self._watchdog()

    def _engine(self) -> TrialEngine:
        setup = TrialSetup(self._ident, self.config, self.hardware, self.start_mode, self._max_duration, self.record)
        return TrialEngine(setup)

    def _started(self) -> str:
        stage = self.engine.stage.name
        return "" if stage == "WAITING" and not self.engine.ended else f"the trial is {stage.lower()}"

    def _new_rules(self, trial: TrialConfig) -> None:
        self.config = replace(self.config, trial=trial)
        self.engine = self._engine()  # still waiting for the graph: nothing of the trial is lost
        self.trial = self.engine.trial

    def _expected_topics(self) -> list[str]:
        names = [topics.MOTOR_STATES, topics.MOTOR_COMMANDS, topics.CONTACT_FORCES, topics.IMU, topics.LINK_PITCHES]
        names += [topics.CONTROLLER_STATUS, topics.TRIAL_STATUS, topics.TERRAIN, topics.JOINT_STATES]
        # the robot state node's: a bag replays in 3-D from its first message (issue 12)
        names += [topics.ROBOT_DESCRIPTION, topics.TF, topics.TF_STATIC, topics.MARKERS]
        if self.hardware == "sim":
            names.append(topics.WHEEL_TRACKING)
        return names

    def _ask_recorder(self) -> None:
        """Poll /recorder/status until the bag records every topic of the trial."""
        if self._recorder_ready or "recorder" in self._pending or time.monotonic() - self._recorder_asked < 0.3:
            return
        if not self.cli_recorder_status.service_is_ready():
            return
        self._recorder_asked = time.monotonic()

        def answer(response: Any) -> None:
            if response is None:
                return
            try:
                recorded = set(json.loads(response.message).get("topics", {}))
            except (ValueError, AttributeError):
                return
            missing = [n for n in self._expected_topics() if n not in recorded]
            self._recorder_ready = not missing
            if missing:
                self._waiting_message = f"waiting for the recorder to record {', '.join(missing)}"

        self._call(self.cli_recorder_status, Trigger.Request(), answer, "recorder")

    def _wait_for_graph(self, wall: float) -> None:
        if not self.cli_start.service_is_ready():
            self._waiting_message = "waiting for the controller node"
        elif self.lifecycle is not None and not self._hardware_active(wall):
            return  # a refusal ends the trial; otherwise _hardware_active said what it waits for
        elif self.start_mode != "settle" and self.motor is None:
            # the twin holds time still, publishing nothing, until /twin/settle; the robot publishes at once
            self._waiting_message = "waiting for motor states"
        elif self.start_mode != "settle" and self.status is None:
            # a service can be discovered before a topic: start only once the liveness watch can see the
            # controller, or a loaded machine ends the trial "no controller status" before it began
            self._waiting_message = "waiting for controller status"
        elif self.start_mode == "settle" and not self.cli_settle.service_is_ready():
            self._waiting_message = "waiting for the twin's /twin/settle service"
        else:
            self._ask_recorder()
            if not self._recorder_ready:
                if not self.cli_recorder_status.service_is_ready():
                    self._waiting_message = "waiting for the recorder"
            elif self._clear_for(wall) < CONFLICT_GRACE:
                # counted from when the rest of the graph was there: its discovery also finds the others
                self._waiting_message = "checking that no other trial holds the robot"
            else:
                self.execute(self.engine.handle(Ready(), self.now()))
                return
        self.engine.message = self._waiting_message

    def _hardware_active(self, wall: float) -> bool:
        assert self.lifecycle is not None
        ready, waiting, refusal = self.lifecycle.poll(wall)
        if refusal:
            what = f"refused to start: {refusal}"
            self.get_logger().error(what)
            self.execute(self.engine.handle(Conflict(what, "lifecycle"), self.now()))
        elif not ready:
            self._waiting_message = waiting
            self.engine.message = waiting
        return ready

    def _clear_for(self, wall: float) -> float:
        """How long the graph has been complete and free of conflicts, in s of wall time."""
        if self._ready_since is None:
            self._ready_since = wall
        if self._graph_clear_since is None:
            return 0.0
        return wall - max(self._ready_since, self._graph_clear_since)

    def _check_graph(self, wall: float) -> None:
        """A second supervisor, a foreign commander, a second clock: each ends the trial, named."""
        if self.engine.ended:
            return
        conflict = self._conflict()
        if conflict is False:
            self._graph_clear_since = None
            return
        if conflict is None:
            if self._graph_clear_since is None:
                self._graph_clear_since = wall
            return
        self._graph_clear_since = None
        what, fault = conflict
        if self.engine.stage.name == "WAITING":
            what = f"refused to start: {what}"
        self.get_logger().error(what)
        self.execute(self.engine.handle(Conflict(what, fault), self.now()))

    def _conflict(self) -> tuple[str, str] | bool | None:
        """(what, fault) of a conflict; None when the graph is clear; False while it cannot tell yet."""
        statuses = self.get_publishers_info_by_topic(topics.TRIAL_STATUS)
        if len(statuses) > 1 or self.other_supervisor:
            return (
                "a second trial supervisor is on this ROS domain (another trial holds the robot)",
                "second_supervisor",
            )
        commanders = self.get_publishers_info_by_topic(topics.MOTOR_COMMANDS)
        if any(i.node_name == UNKNOWN_NODE for i in commanders):
            return False  # discovery has found the endpoint but not yet its node's name
        for info in commanders:
            if info.node_name not in COMMANDERS:
                return f"foreign publisher of {topics.MOTOR_COMMANDS}: node {_who(info)}", "foreign_commander"
        controllers = [i for i in commanders if i.node_name == "controller"]
        if len(controllers) > 1:
            return f"{len(controllers)} controller nodes publish {topics.MOTOR_COMMANDS}", "foreign_commander"
        clocks = self.get_publishers_info_by_topic(topics.CLOCK)
        allowed = 1 if self.hardware == "sim" else 0
        if len(clocks) > allowed:
            who = ", ".join(_who(i) for i in clocks)
            return f"{len(clocks)} publishers of {topics.CLOCK} ({who}): the trial clock is ambiguous", "second_clock"
        return None

    def _watchdog(self) -> None:
        if self.engine.ended:
            return
        now = time.monotonic()
        if now - self._last_watch > WATCH_GAP:
            # this node itself did not run for a while (a loaded machine): the messages it has not yet
            # taken are not a silent node, so let the backlog drain before judging anyone
            self._watch_from = now + WATCH_GAP
        self._last_watch = now
        if now < self._watch_from or self.engine.stage.name != "RUNNING":
            return
        timeout = self.trial.liveness_timeout
        clock = self.now() if self.hardware == "sim" else None  # the twin's /clock (liveness.py says why)
        name = silent_stream(self.last_seen, self.last_stamp, self._running_since, now, timeout, WATCH_GAP, clock)
        if name is not None:
            what = dict(STREAMS)[name]
            self.execute(self.engine.handle(NodeLost(f"no {what} for {timeout:.1f} s (node stopped?)"), self.now()))

    # ---- the engine's actions ---------------------------------------------------------------------

    def execute(self, actions: list[Action]) -> None:
        for action in actions:
            self._do(action)

    def _report(self, event: Any) -> None:
        self.execute(self.engine.handle(event, self.now()))

    def _do(self, action: Action) -> None:
        match action:
            case Settle():

                def settled(response: Any) -> None:
                    if response is None or not response.success:
                        why = "no answer" if response is None else response.message
                        self._report(Done(action, False, why))
                        return
                    try:
                        answer = json.loads(response.message)
                        shape, resume = answer.get("initial_shape"), float(answer.get("time", 0.0))
                    except (ValueError, AttributeError, TypeError):
                        shape, resume = None, self.now()
                    self._report(Settled(shape, resume))

                self._call(self.cli_settle, Trigger.Request(), settled, "settle")
            case ApplyConditions(remove_plate=plate, backward_load=load):
                if self.hardware != "sim":
                    # on the robot the operator removes the plate and hangs the load (S2.3) before the start
                    self.get_logger().info(f"trial conditions: plate removed {plate}, backward load {load:g} N")
                    self._report(Done(action))
                    return
                self._call(
                    self.cli_conditions,
                    Trigger.Request(),
                    lambda r: self._report(Done(action, r is not None and r.success, _why(r))),
                    "conditions",
                )
            case SetTorque(names=names, enable=enable):
                self._torque_calls += 1

                def answered(r: Any) -> None:
                    self._torque_calls -= 1
                    self._report(Done(action, r is not None and r.success, _why(r)))
                    if self._torque_calls == 0 and self._held_command is not None:
                        command, self._held_command = self._held_command, None
                        self._publish_command(command)

                self._call(self.cli_torque, SetTorqueSrv.Request(name=list(names), enable=enable), answered, "torque")
            case Command(command=command):
                if self._torque_calls:
                    # the climb's goals for a new torque pattern go out once the pattern is applied, as in
                    # process: the lockstep twin then steps with both, never a period with the goals alone
                    self._held_command = command
                    return
                self._publish_command(command)
            case StartController():

                def started(response: Any) -> None:
                    ok = response is not None and bool(response.success)
                    if ok:
                        self._running_since = time.monotonic()
                        self.get_logger().info(f"trial started at t = {self.now():.2f} s")
                    self._report(ControllerStarted(ok, _why(response)))

                self._call(self.cli_start, Trigger.Request(), started, "start")
            case StopController():
                ending = self.engine.ending
                if ending is not None:
                    self.get_logger().info(f"trial ends: {ending.outcome}, {ending.reason} (t = {ending.t:.2f} s)")
                self._call(self.cli_stop, Trigger.Request(), lambda r: self._report(Done(action)), "stop")
            case SafeState(mode=mode):
                if mode == "off":

                    def torque_off(response: Any) -> None:
                        ok = response is not None and bool(response.success)
                        if not ok:  # the servos it names are still powered: say so where the lab looks
                            self.get_logger().error(f"safe state: torque off failed: {_why(response)}")
                        self._report(Done(action, ok, _why(response)))

                    self._call(self.cli_torque, SetTorqueSrv.Request(name=[], enable=False), torque_off, "torque off")
                else:
                    # hold: the stopped controller repeats its last safe goals, and the hardware's
                    # command guard turns a goal older than its timeout into position hold (docs/safety.md)
                    self._report(Done(action))
            case Finish(result=result, stop_recorder=stop_recorder):
                self._finish(result, stop_recorder)

    def _finish(self, result: Any, stop_recorder: bool) -> None:
        if self.finished:
            return
        result.wall_time = time.monotonic() - self.wall_start
        try:
            path = result.write(self.trial_dir)
            self.get_logger().info(f"wrote {path}")
            self.exit_code = 0 if result.outcome != ABORTED else EXIT_ABORTED
        except ResultError as exc:
            self.get_logger().error(str(exc))
            print(f"supervisor_node: {exc}", file=sys.stderr)
            self.exit_code = EXIT_NO_RESULT
        self._publish_status(self.now())  # the bag's last word on the trial, before it closes
        self.finished = True
        self.stop_recorder = stop_recorder  # after RECORDER_TAIL (_spin): what answers the end gets recorded

    def stop_the_recorder(self) -> None:
        if self.stop_recorder:
            self.stop_recorder = False
            self._call(self.cli_recorder_stop, Trigger.Request(), None, "recorder stop")

    def _publish_status(self, t: float) -> None:
        msg = msgconv.trial_status_to_msg(t, self.trial_id, self.controller, self.case, self.engine.status(t))
        msg.header.frame_id = self.instance
        self.pub_status.publish(msg)

    def _publish_command(self, command: Any) -> None:
        if self.pub_command is None:
            self.pub_command = self.create_publisher(MotorCommand, topics.MOTOR_COMMANDS, topics.COMMAND_QOS)
        self.pub_command.publish(msgconv.command_to_msg(command, self.token))

    def _call(self, client: Any, request: Any, then: Callable[[Any], None] | None, what: str) -> None:
        """Call a service; ``then`` gets the response, or None when the service is not there."""
        if not client.service_is_ready():
            self.get_logger().warn(f"{what}: service {client.srv_name} not available")
            if then is not None:
                then(None)
            return
        self._pending.add(what)
        future = client.call_async(request)

        def done(f: Any) -> None:
            self._pending.discard(what)
            if then is not None:
                then(f.result())

        future.add_done_callback(done)


def _who(info: Any) -> str:
    return f"{info.node_namespace.rstrip('/')}/{info.node_name}"


def _why(response: Any) -> str:
    return "service not available" if response is None else str(response.message)


def _spin(node: SupervisorNode, executor: Executor, _stop: Stop) -> int:
    import rclpy

    try:
        while rclpy.ok() and not node.finished:
            executor.spin_once(timeout_sec=0.05)
    except Exception as exc:
        # a bug here still leaves a result that says what happened
        if not node.finished:
            node.engine.end(Ending(ABORTED, f"supervisor error: {type(exc).__name__}: {exc}", node.now()))
            node._finish(node.engine.result(), stop_recorder=True)
        node.stop_the_recorder()
        raise
    # What answers the trial's end (the robot state's last phase marker, the nodes' final diagnostics,
    # the motors in their safe state) is still on its way over DDS: let it reach the bag.
    deadline = time.monotonic() + RECORDER_TAIL
    while rclpy.ok() and time.monotonic() < deadline and node.stop_recorder:
        executor.spin_once(timeout_sec=0.05)
    node.stop_the_recorder()
    # give the recorder-stop request a moment to go out
    deadline = time.monotonic() + 1.0
    while rclpy.ok() and time.monotonic() < deadline and node._pending:
        executor.spin_once(timeout_sec=0.05)
    if node.engine.fault == "second_supervisor":
        _tell_the_other_supervisor(node, executor)
    return node.exit_code


def _tell_the_other_supervisor(node: SupervisorNode, executor: Executor) -> None:
    """Make sure the other supervisor has this one's last /trial_status before leaving: a newcomer
    refused in a second might otherwise be gone before the running trial's graph check sees it."""
    import rclpy
    from rclpy.duration import Duration

    deadline = time.monotonic() + CONFLICT_ACK_TIMEOUT
    # this node's own subscription counts once; the other supervisor's makes two
    while rclpy.ok() and time.monotonic() < deadline and node.pub_status.get_subscription_count() < 2:
        executor.spin_once(timeout_sec=0.05)
    left = max(0.0, deadline - time.monotonic())
    node.pub_status.wait_for_all_acked(Duration(seconds=left))


def main(argv: list[str] | None = None) -> int:
    return run_node("supervisor_node", SupervisorNode, args=argv, spin=_spin, user_errors=(ConfigError,))


if __name__ == "__main__":
    raise SystemExit(main())
