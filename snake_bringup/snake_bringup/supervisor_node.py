"""The trial supervisor node: starts the trial, applies the S2.3 end rules, leaves the motors safe, writes result.json."""

from __future__ import annotations

import contextlib
import json
import signal
import sys
import time
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
import rclpy.executors
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger

from snake_bringup.climb import ClimbError, ClimbSequence, Phase
from snake_bringup.rules import ABORTED, Ending, Snapshot, TrialRules
from snake_bringup.trialinfo import TrialResult, software_version, trial_id, utc_now
from snake_core.config import CASE_NAMES, load_config
from snake_core.terrain import Terrain
from snake_msgs.msg import (
    ContactForces,
    ControllerStatus,
    LinkPitches,
    MotorStates,
    TerrainProfile,
    TrialStatus,
    WheelTracking,
)
from snake_msgs.srv import SetTorque
from snake_ros import msgconv, topics

# How long the end sequence may wait for each service before giving up on it.
END_SERVICE_TIMEOUT = 3.0  # s, wall clock
# How long the supervisor keeps asking a controller that is not ready yet to start.
START_RETRY = 5.0  # s, wall clock
# A wall tick later than this after the previous one means the supervisor itself was starved of CPU.
WATCH_GAP = 0.5  # s


class Stage(Enum):
    WAITING = "waiting for the graph"
    SETUP = "setting up"
    RUNNING = "running"
    ENDING = "ending"
    DONE = "done"


PHASE_OF = {
    Stage.WAITING: TrialStatus.PHASE_IDLE,
    Stage.SETUP: TrialStatus.PHASE_SETTLING,
    Stage.RUNNING: TrialStatus.PHASE_RUNNING,
    Stage.ENDING: TrialStatus.PHASE_ENDED,
    Stage.DONE: TrialStatus.PHASE_ENDED,
}


class SupervisorNode(Node):
    """Wires the trial rules, the start sequence and the end-of-trial safety to the graph."""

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
        p = self.get_parameter
        self.controller = str(p("controller").value)
        self.case = str(p("case").value)
        if self.case not in CASE_NAMES:
            raise ValueError(f"parameter case: {self.case!r} is not one of {', '.join(CASE_NAMES)}")
        self.seed = int(p("seed").value)
        self.hardware = str(p("hardware").value)
        self.start_mode = str(p("start").value)
        self.record = bool(p("record").value)
        if self.start_mode not in ("settle", "climb", "none"):
            raise ValueError(f"parameter start: {self.start_mode!r} is not one of settle, climb, none")
        config_dir = str(p("config_dir").value)
        self.config = load_config(Path(config_dir) if config_dir else None)
        trial = self.config.trial
        max_duration = float(p("max_duration").value)
        if max_duration > 0:
            from dataclasses import replace

            trial = replace(trial, max_duration=max_duration)
        self.trial = trial
        self.trial_id = trial_id(self.controller, self.case, self.seed)
        trial_dir = str(p("trial_dir").value)
        self.trial_dir = Path(trial_dir) if trial_dir else Path("runs") / self.trial_id
        self.terrain = Terrain(self.config.terrain, self.config.case(self.case))
        self.rules = TrialRules(trial, self.config.robot, self.terrain)
        self.climb = ClimbSequence(self.config.robot, trial) if self.start_mode == "climb" else None
        self.stage = Stage.WAITING
        self.started_at = utc_now()
        self.wall_start = time.monotonic()
        self.ending: Ending | None = None
        self.initial_shape: list[float] | None = None
        self.message = ""

        self.motor: MotorStates | None = None
        self.contact: ContactForces | None = None
        self.pitches: LinkPitches | None = None
        self.tracking: WheelTracking | None = None
        self.status: ControllerStatus | None = None
        self.last_seen: dict[str, float] = {}
        self._torque_state: np.ndarray | None = None
        self._pending: set[str] = set()
        self._end_deadline = float("inf")
        self._start_at: float | None = None  # sim time the settled twin resumes at
        self._start_tries_until: float | None = None
        self._running_since = float("inf")
        self._last_watch = time.monotonic()
        self._watch_from = 0.0
        self._recorder_ready = not self.record
        self._recorder_asked = 0.0

        q = topics.SUB_QOS
        self.create_subscription(MotorStates, topics.MOTOR_STATES, self._on("motor"), q)
        self.create_subscription(ContactForces, topics.CONTACT_FORCES, self._on("contact"), q)
        self.create_subscription(LinkPitches, topics.LINK_PITCHES, self._on("pitches"), q)
        self.create_subscription(WheelTracking, topics.WHEEL_TRACKING, self._on("tracking"), q)
        self.create_subscription(ControllerStatus, topics.CONTROLLER_STATUS, self._on("status"), q)
        self.pub_status = self.create_publisher(TrialStatus, topics.TRIAL_STATUS, topics.DATA_QOS)
        self.pub_terrain = self.create_publisher(TerrainProfile, topics.TERRAIN, topics.LATCHED_QOS)
        from snake_msgs.msg import MotorCommand

        self.pub_command = self.create_publisher(MotorCommand, topics.MOTOR_COMMANDS, topics.DATA_QOS)
        self.cli_start = self.create_client(Trigger, "/controller/start")
        self.cli_stop = self.create_client(Trigger, "/controller/stop")
        self.cli_settle = self.create_client(Trigger, "/twin/settle")
        self.cli_recorder_stop = self.create_client(Trigger, "/recorder/stop")
        self.cli_recorder_status = self.create_client(Trigger, "/recorder/status")
        self.cli_torque = self.create_client(SetTorque, topics.SRV_SET_TORQUE)
        self.create_service(Trigger, topics.SRV_TRIGGER_PROPAGATION, self._on_trigger)
        self.create_service(Trigger, "/trial/abort", self._on_abort)
        self._publish_terrain()
        self.create_timer(1.0 / trial.status_rate, self._tick)
        # Wall-clock work: waiting for the graph (the twin holds time still until it is settled) and
        # the watchdog, which must run when simulated time stops (a dead twin stops /clock).
        self.create_timer(0.1, self._wall_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"trial {self.trial_id}: {self.controller} on case {self.case} ({self.hardware}), start by {self.start_mode}"
        )

    # ---- inputs
    def _on(self, name: str) -> Any:
        def callback(msg: Any) -> None:
            setattr(self, name, msg)
            self.last_seen[name] = time.monotonic()

        return callback

    def _on_trigger(self, _req: Any, resp: Any) -> Any:
        if self.climb is None or self.climb.phase is not Phase.PUSHING:
            resp.success, resp.message = False, "no climb in progress"
            return resp
        self.climb.trigger(self.now())
        resp.success, resp.message = True, f"pattern propagated to joint {self.climb.bump_joint}"
        return resp

    def _on_abort(self, _req: Any, resp: Any) -> Any:
        self.request_abort("aborted by the operator")
        resp.success, resp.message = True, "ending the trial"
        return resp

    def now(self) -> float:
        return float(self.get_clock().now().nanoseconds) * 1e-9

    def _publish_terrain(self) -> None:
        x, z = self.terrain.profile(0.005)
        msg = TerrainProfile(header=msgconv.header(self.now(), "trackway"), case_name=self.case)
        msg.x, msg.z, msg.finish_x = x.tolist(), z.tolist(), float(self.terrain.finish_x)
        self.pub_terrain.publish(msg)

    # ---- stages
    def _tick(self) -> None:
        t = self.now()
        try:
            if self.stage is Stage.SETUP and self.climb is not None:
                self._climb_tick(t)
            elif self.stage is Stage.SETUP and self._start_at is not None and t >= self._start_at - 1e-6:
                self._start_at = None
                self._start_controller()
            elif self.stage is Stage.RUNNING:
                self._run_tick(t)
        except ClimbError as exc:
            self.request_abort(str(exc))
        self._publish_status(t)

    def _wall_tick(self) -> None:
        if self.stage is Stage.WAITING:
            self._wait_for_graph()
            self._publish_status(self.now())
        self._watchdog()

    def _expected_topics(self) -> list[str]:
        names = [topics.MOTOR_STATES, topics.MOTOR_COMMANDS, topics.CONTACT_FORCES, topics.IMU, topics.LINK_PITCHES]
        names += [topics.CONTROLLER_STATUS, topics.TRIAL_STATUS, topics.TERRAIN]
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
            try:
                recorded = set(json.loads(response.message).get("topics", {}))
            except (ValueError, AttributeError):
                return
            missing = [n for n in self._expected_topics() if n not in recorded]
            self._recorder_ready = not missing
            if missing:
                self.message = f"waiting for the recorder to record {', '.join(missing)}"

        self._call(self.cli_recorder_status, Trigger.Request(), answer, "recorder", optional=True)

    def _wait_for_graph(self) -> None:
        if not self.cli_start.service_is_ready():
            self.message = "waiting for the controller node"
            return
        # the twin holds time still, publishing nothing, until /twin/settle; the robot publishes at once
        if self.start_mode != "settle" and self.motor is None:
            self.message = "waiting for motor states"
            return
        self._ask_recorder()
        if not self._recorder_ready:
            if not self.cli_recorder_status.service_is_ready():
                self.message = "waiting for the recorder"
            return
        self.stage = Stage.SETUP
        if self.start_mode == "settle":
            if not self.cli_settle.service_is_ready():
                self.stage = Stage.WAITING
                self.message = "waiting for the twin's /twin/settle service"
                return
            self.message = "settling onto the terrain"
            self._call(self.cli_settle, Trigger.Request(), self._after_setup, "settle")
        elif self.start_mode == "climb":
            self.message = "climbing to the start position (S2.2)"
        else:
            self._after_setup(None)

    def _climb_tick(self, t: float) -> None:
        assert self.climb is not None and self.motor is not None
        readings = msgconv.motor_states_from_msg(self.motor)
        angles = readings.select(self.config.robot.pitch_names, readings.position)
        forces = np.array(self.contact.force, dtype=float) if self.contact is not None else np.zeros(10)
        out = self.climb.update(t, angles, forces)
        self._apply_torque(out.torque)
        self.pub_command.publish(msgconv.command_to_msg(out.command))
        self.message = out.message
        if out.phase is Phase.DONE and self.climb.initial_shape is not None:
            self.initial_shape = self.climb.initial_shape.tolist()
            self._start_controller()

    def _apply_torque(self, wanted: np.ndarray) -> None:
        if self._torque_state is not None and np.array_equal(wanted, self._torque_state):
            return
        if "torque" in self._pending or not self.cli_torque.service_is_ready():
            return
        names = self.config.robot.pitch_names
        for enable in (True, False):
            chosen = [n for n, w in zip(names, wanted, strict=True) if bool(w) == enable]
            if chosen:
                self._call(self.cli_torque, SetTorque.Request(name=chosen, enable=enable), None, "torque")
        self._torque_state = wanted.copy()

    def _after_setup(self, response: Any) -> None:
        if response is not None and not response.success:
            self.request_abort(f"setup failed: {response.message}")
            return
        if response is not None and response.message:
            with contextlib.suppress(ValueError, AttributeError):
                answer = json.loads(response.message)
                self.initial_shape = answer.get("initial_shape")
                # start once this node's clock has caught up with the settled twin
                self._start_at = float(answer.get("time", 0.0))
                self.message = "settled; starting the controller"
                return
        self._start_controller()

    def _start_controller(self) -> None:
        self.stage = Stage.RUNNING
        self._call(self.cli_start, Trigger.Request(), self._after_start, "start")

    def _after_start(self, response: Any) -> None:
        if response is None or not response.success:
            why = getattr(response, "message", "no answer")
            if self._start_tries_until is None:
                self._start_tries_until = time.monotonic() + START_RETRY
            if time.monotonic() < self._start_tries_until:
                # right after settling the controller may not have every sensor yet: ask again next tick
                self.stage = Stage.SETUP
                self._start_at = self.now()
                self.message = f"controller not ready ({why}); retrying"
                return
            self.request_abort(f"controller did not start: {why}")
            return
        wheel_x = np.array(self.tracking.x[:10], dtype=float) if self.tracking is not None else None
        self.rules.start(self.now(), wheel_x)
        self._running_since = time.monotonic()
        self.message = "controller running"
        self.get_logger().info(f"trial started at t = {self.now():.2f} s")

    def _snapshot(self, t: float) -> Snapshot | None:
        if self.motor is None:
            return None
        readings = msgconv.motor_states_from_msg(self.motor)
        names = self.config.robot.pitch_names
        angles = readings.select(names, readings.position)
        errors = readings.select(names, readings.hardware_error)
        finished = self.status is not None and self.status.state == ControllerStatus.STATE_FINISHED
        pitches = np.array(self.pitches.pitch, dtype=float) if self.pitches is not None and self.pitches.pitch else None
        wx = wz = None
        if self.tracking is not None:
            wx = np.array(self.tracking.x[:10], dtype=float)
            wz = np.array(self.tracking.z[:10], dtype=float)
        return Snapshot(
            t=t,
            joint_angles=angles,
            hardware_error=errors,
            controller_finished=finished,
            link_pitches=pitches,
            wheel_x=wx,
            wheel_z=wz,
        )

    def _run_tick(self, t: float) -> None:
        if self.rules.t0 is None:
            return  # the controller has not confirmed its start yet
        if self.status is not None and self.status.state == ControllerStatus.STATE_FAULT:
            self._end(Ending(ABORTED, f"controller fault: {self.status.reason}", t))
            return
        snapshot = self._snapshot(t)
        if snapshot is None:
            return
        ending = self.rules.update(snapshot)
        if ending is not None:
            self._end(ending)

    def _watchdog(self) -> None:
        if self.stage in (Stage.ENDING, Stage.DONE):
            if self.stage is Stage.ENDING and time.monotonic() > self._end_deadline:
                self._finish()
            return
        now = time.monotonic()
        if now - self._last_watch > WATCH_GAP:
            # this node itself did not run for a while (a loaded machine): the messages it has not yet
            # taken are not a silent node, so let the backlog drain before judging anyone
            self._watch_from = now + WATCH_GAP
        self._last_watch = now
        if now < self._watch_from:
            return
        silent = now - self.trial.liveness_timeout
        if self.stage is Stage.RUNNING and self.rules.t0 is not None:
            for name, what in (("motor", "motor states came"), ("status", "controller status came")):
                # a stream not yet heard from counts from the trial's start, not from the epoch
                if self.last_seen.get(name, self._running_since) < silent:
                    self.request_abort(f"no {what} for {self.trial.liveness_timeout:.1f} s (node stopped?)")
                    return

    # ---- the end
    def request_abort(self, reason: str) -> None:
        if self.stage in (Stage.ENDING, Stage.DONE):
            return
        self._end(self.rules.abort(self.now(), reason))

    def _end(self, ending: Ending) -> None:
        if self.stage in (Stage.ENDING, Stage.DONE):
            return
        self.ending = ending
        self.stage = Stage.ENDING
        self._end_deadline = time.monotonic() + 3 * END_SERVICE_TIMEOUT
        self.get_logger().info(f"trial ends: {ending.outcome}, {ending.reason} (t = {ending.t:.2f} s)")
        self._call(self.cli_stop, Trigger.Request(), lambda _r: self._make_safe(), "stop", optional=True)

    def _make_safe(self) -> None:
        if self.trial.safe_state == "off":
            self._call(
                self.cli_torque,
                SetTorque.Request(name=[], enable=False),
                lambda _r: self._finish(),
                "torque off",
                optional=True,
            )
        else:
            self._finish()

    def _finish(self) -> None:
        if self.stage is Stage.DONE:
            return
        self.write_result()
        self.stage = Stage.DONE
        self._publish_status(self.now())  # the bag's last word on the trial, before it closes
        self._call(self.cli_recorder_stop, Trigger.Request(), None, "recorder stop", optional=True)

    def write_result(self) -> Path:
        ending = self.ending or Ending(ABORTED, "supervisor stopped before the trial ended", self.now())
        result = TrialResult(
            trial_id=self.trial_id,
            controller=self.controller,
            case=self.case,
            seed=self.seed,
            hardware=self.hardware,
            outcome=ending.outcome,
            reason=ending.reason,
            duration=self.rules.elapsed(ending.t),
            distance=self.rules.distance,
            stalls=self.rules.stalls,
            started_at=self.started_at,
            config_digest=self.config.digest(),
            software_version=software_version(),
            initial_shape=self.initial_shape,
            wall_time=time.monotonic() - self.wall_start,
        )
        path = result.write(self.trial_dir)
        self.get_logger().info(f"wrote {path}")
        return path

    def _publish_status(self, t: float) -> None:
        msg = TrialStatus(
            header=msgconv.header(t), trial_id=self.trial_id, controller=self.controller, case_name=self.case
        )
        msg.phase = PHASE_OF[self.stage]
        if self.stage is Stage.SETUP and self.climb is not None and self.climb.phase is Phase.PUSHING:
            msg.phase = TrialStatus.PHASE_CLIMBING
        if self.ending is not None:
            msg.outcome, msg.reason = self.ending.outcome, self.ending.reason
        else:
            msg.reason = self.message
        msg.elapsed = float(self.rules.elapsed(t))
        msg.distance = float(self.rules.distance)
        msg.stalls = int(self.rules.stalls)
        self.pub_status.publish(msg)

    def _call(self, client: Any, request: Any, then: Any, what: str, optional: bool = False) -> None:
        if not client.service_is_ready():
            if optional:
                self.get_logger().warn(f"{what}: service {client.srv_name} not available; skipped")
                if then is not None:
                    then(None)
                return
            self.request_abort(f"{what}: service {client.srv_name} not available")
            return
        self._pending.add(what)
        future = client.call_async(request)

        def done(f: Any) -> None:
            self._pending.discard(what)
            if then is not None:
                then(f.result())

        future.add_done_callback(done)


def main(argv: list[str] | None = None) -> int:
    rclpy.init(args=argv if argv is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    node: SupervisorNode | None = None
    try:
        node = SupervisorNode()
        supervisor = node

        def on_signal(signum: int, _frame: Any) -> None:
            supervisor.request_abort(f"interrupted ({signal.Signals(signum).name})")

        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and node.stage is not Stage.DONE:
            executor.spin_once(timeout_sec=0.05)
        # give the recorder-stop request a moment to go out
        deadline = time.monotonic() + 1.0
        while rclpy.ok() and time.monotonic() < deadline and node._pending:
            executor.spin_once(timeout_sec=0.05)
        ending = node.ending
        return 0 if ending is not None and ending.outcome != ABORTED else 3
    except Exception as exc:
        if node is not None and node.stage is not Stage.DONE:
            node.ending = node.rules.abort(node.now(), f"supervisor error: {exc}")
            node.write_result()
        print(f"supervisor_node: {exc}", file=sys.stderr)
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
