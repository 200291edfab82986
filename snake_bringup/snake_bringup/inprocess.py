"""A trial on the twin in one process (no DDS): the trial engine's in-process runner.

The loop owns time, as ros2_control's does: every control period it steps the twin, hands what the
sensors produced to the controller loop (snake_controllers.loop, the controller node's own), writes
its command back, and records every message the ROS graph would have carried (encoded straight from
the records into the CDR rclpy's serialiser writes, snake_ros.cdrpack, so the bag is the kind the
recorder writes; nothing is encoded when the trial is not recorded). At the trial's status rate
it asks the engine (snake_bringup.engine), which decides the stages, the end and the result, as it
does for the ROS supervisor. ``snake campaign`` runs many of these in parallel.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rclpy.serialization import serialize_message

from snake_bringup.engine import (
    Action,
    ApplyConditions,
    Command,
    ControllerStarted,
    Diagnostic,
    Done,
    Finish,
    Interrupt,
    Ready,
    ResultError,
    SafeState,
    Sample,
    Settle,
    Settled,
    SetTorque,
    Stage,
    StartController,
    StopController,
    TrialEngine,
    TrialResult,
    TrialSetup,
    bag_metadata,
    trial_id,
)
from snake_bringup.recording.bagwriter import BagOptions, BagWriter
from snake_bringup.recording.qos import QosProfile
from snake_controllers.base import build_controller
from snake_controllers.loop import ControllerLoop, Tick
from snake_core.config import SnakeConfig
from snake_core.signals import ContactReadings, JointCommand, LinkPitchEstimate, MotorReadings, WheelTrack
from snake_hw.mock_hardware_node import twin_diagnostics
from snake_hw.twin.twin import Twin, TwinReadings
from snake_msgs.msg import TerrainProfile
from snake_ros import cdrpack, msgconv, topics
from snake_ros.robot_state import Out, RobotStateStream, to_cdr

# The QoS every publisher of the trial graph offers (snake_ros.topics.DATA_QOS), as recorded in bags.
DATA_QOS = QosProfile(history="keep_last", depth=1000, reliability="reliable", durability="transient_local")
LATCHED_QOS = QosProfile(history="keep_last", depth=1, reliability="reliable", durability="transient_local")

TOPIC_TYPES = {
    topics.MOTOR_STATES: "snake_msgs/msg/MotorStates",
    topics.MOTOR_COMMANDS: "snake_msgs/msg/MotorCommand",
    topics.CONTACT_FORCES: "snake_msgs/msg/ContactForces",
    topics.IMU: "sensor_msgs/msg/Imu",
    topics.LINK_PITCHES: "snake_msgs/msg/LinkPitches",
    topics.WHEEL_TRACKING: "snake_msgs/msg/WheelTracking",
    topics.TERRAIN: "snake_msgs/msg/TerrainProfile",
    topics.CONTROLLER_STATUS: "snake_msgs/msg/ControllerStatus",
    topics.TRIAL_STATUS: "snake_msgs/msg/TrialStatus",
    topics.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    topics.CLOCK: "rosgraph_msgs/msg/Clock",
    # the robot state node's (snake_ros.robot_state), so a bag replays in 3-D as a ROS one does
    topics.JOINT_STATES: "sensor_msgs/msg/JointState",
    topics.ROBOT_DESCRIPTION: "std_msgs/msg/String",
    topics.TF: "tf2_msgs/msg/TFMessage",
    topics.TF_STATIC: "tf2_msgs/msg/TFMessage",
    topics.MARKERS: "visualization_msgs/msg/MarkerArray",
    topics.TERRAIN_MARKERS: "visualization_msgs/msg/MarkerArray",
}
LATCHED_TOPICS = (topics.TERRAIN, topics.ROBOT_DESCRIPTION, topics.TF_STATIC, topics.TERRAIN_MARKERS)
# What the mock node publishes besides (its rate), so an in-process bag has every topic of a ROS one.
DIAGNOSTICS_PERIOD = 1.0  # s of twin time, as mock_hardware_node


def _as_is(data: bytes) -> bytes:
    return data


def _joint_states_bytes(joints: tuple[str, ...]) -> Callable[[MotorReadings], bytes]:
    return lambda m: cdrpack.joint_states(m, joints)


def _valid_positions(m: MotorReadings, joints: tuple[str, ...]) -> dict[str, float]:
    """What the robot state node reads from /joint_states: the joints that read validly."""
    return {m.name[i]: float(m.position[i]) for i in m.valid_rows(joints)}


class InProcessError(Exception):
    """The trial could not be set up (unknown controller, twin error, bad start mode)."""


@dataclass
class TrialSpec:
    """One in-process trial."""

    controller: str
    case: str
    seed: int
    out: Path
    max_duration: float = 0.0  # s; 0 keeps trial.max_duration
    record: bool = True
    # "settle": laid over the bump and settled; "climb": S2.2 from behind the bump
    start: str = "settle"

    @property
    def trial_id(self) -> str:
        return trial_id(self.controller, self.case, self.seed).name

    @property
    def trial_dir(self) -> Path:
        return self.out / trial_id(self.controller, self.case, self.seed).folder


@dataclass
class _Recorder:
    """Serialises messages into the bag at the stamp the graph would have logged them with."""

    bag: BagWriter | None
    counts: dict[str, int] = field(default_factory=dict)

    def write(self, topic: str, msg: Any, t: float) -> None:
        if self.bag is None:
            return
        self.bag.write(topic, serialize_message(msg), round(t * 1e9))
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def pack(self, topic: str, encode: Callable[[Any], bytes], record: Any, t: float) -> None:
        """A record straight to its CDR bytes (snake_ros.cdrpack); nothing is built when not recording."""
        if self.bag is None:
            return
        self.bag.write(topic, encode(record), round(t * 1e9))
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def write_empty_command(self, t: float) -> None:
        """The controller's "nothing to hold yet" command: no joints (exact bytes, no padding to trim)."""
        if self.bag is None:
            return
        empty = JointCommand(t, (), np.zeros(0, dtype=np.uint8), np.zeros(0))
        self.pack(topics.MOTOR_COMMANDS, cdrpack.motor_command, empty, t)


@dataclass
class _Latest:
    """The newest reading of each kind, as the supervisor's subscriptions keep them."""

    motors: MotorReadings | None = None
    contact: ContactReadings | None = None
    pitches: LinkPitchEstimate | None = None
    track: WheelTrack | None = None
    tick: Tick | None = None


class InProcessTrial:
    """The twin, the controller loop and the bag of one trial, driven by the engine's actions."""

    def __init__(self, spec: TrialSpec, config: SnakeConfig) -> None:
        if spec.start not in ("settle", "climb"):
            raise InProcessError(f"{spec.trial_id}: start {spec.start!r} is not 'settle' or 'climb'")
        self.spec = spec
        self.config = config
        ident = trial_id(spec.controller, spec.case, spec.seed)
        try:
            setup = TrialSetup(ident, config, "sim", spec.start, spec.max_duration, spec.record)
            self.engine = TrialEngine(setup)
            controller = build_controller(spec.controller, config)
            placement = "behind_bump" if spec.start == "climb" else "trackway"
            self.twin = Twin(config, spec.case, spec.seed, placement=placement)
        except Exception as exc:
            raise InProcessError(f"{spec.trial_id}: {exc}") from exc
        self.loop = ControllerLoop(spec.controller, controller, config)
        self.dt = 1.0 / config.controllers.rate
        self.status_every = max(1, round(config.controllers.rate / self.engine.trial.status_rate))
        self.ticks = 0
        self.status_phase = 0  # the tick the status rate counts from
        self._answers: list[Done] = []  # what the engine hears after the next control period
        self.next_diagnostics = 0.0
        self.wall_start = time.monotonic()
        self.sim_start = self.twin.time
        self.latest = _Latest()
        self.result: TrialResult | None = None
        self.on_action: Callable[[Action], None] | None = None  # a test's window into the trial
        bag = None
        if spec.record:
            metadata = bag_metadata(
                ident, config, hardware="sim", runner="in-process", started_at=self.engine.started_at
            )
            # rclpy's serialiser pads only before empty sequences of 8-byte numbers (recording/cdr.py);
            # every message this loop writes has its arrays filled (the empty command is trimmed once),
            # so no trimming pass is needed. Chunks close by size (512 KiB) or every 5 s of wall time: a
            # campaign trial killed midway is run again anyway (resume), so it needs no second-by-second
            # durability: fsync and metadata.yaml every 5 s and at close, not per chunk.
            bag = BagWriter(spec.trial_dir / "bag", custom_data=metadata, options=BagOptions.batch())
            for topic, type_name in TOPIC_TYPES.items():
                bag.add_topic(topic, type_name, [LATCHED_QOS if topic in LATCHED_TOPICS else DATA_QOS])
        self.rec = _Recorder(bag)
        self.robot_state = RobotStateStream(config) if spec.record else None
        self._joint_states = _joint_states_bytes(config.robot.pitch_names)

    # ---- the loop ---------------------------------------------------------------------------------

    def run(self) -> TrialResult:
        """Run to the engine's result; the bag and result.json are written under spec.trial_dir."""
        try:
            self.begin()
            while not self.engine.done:
                self.step()
        except KeyboardInterrupt:
            self._abort("interrupted (SIGINT)")
            raise
        except ResultError:
            raise
        except Exception as exc:
            self._abort(f"in-process runner error: {type(exc).__name__}: {exc}")
            raise InProcessError(f"{self.spec.trial_id}: {exc}") from exc
        if self.result is None:
            self._abort("in-process runner stopped early")
        assert self.result is not None
        return self.result

    def run_setup(self, each: Callable[[], None] | None = None) -> None:
        """Begin, then step through the engine's set-up (the S2.2 climb, the settle) until the trial runs
        or has ended; ``each`` is called after every control period of it."""
        self.begin()
        while self.engine.stage in (Stage.WAITING, Stage.SETUP) and not self.engine.ended:
            self.step()
            if each is not None:
                each()

    def begin(self) -> None:
        twin = self.twin
        self.engine.poll(time.monotonic())
        x, z = twin.terrain.profile(0.005)
        terrain = TerrainProfile(header=msgconv.header(twin.time, "trackway"), case_name=self.spec.case)
        terrain.x, terrain.z, terrain.finish_x = x.tolist(), z.tolist(), float(twin.terrain.finish_x)
        self.rec.write(topics.TERRAIN, terrain, twin.time)
        if self.robot_state is not None:
            self._write_all(self.robot_state.startup(twin.time), twin.time)
            self._write_all(self.robot_state.terrain(twin.time, terrain.x, terrain.z), twin.time)
        self.execute(self.engine.handle(Ready(), twin.time))
        self._write_status()

    def step(self) -> None:
        """One control period: the twin, the controller, and at the status rate the engine."""
        twin = self.twin
        twin.step(self.dt)
        t = twin.time
        self.rec.pack(topics.CLOCK, cdrpack.clock, t, t)
        self.drain(twin.read())
        if t >= self.next_diagnostics:
            self.next_diagnostics = t + DIAGNOSTICS_PERIOD
            self.diagnostics(t)
            if self.engine.done:
                return
        tick = self.loop.tick(t)
        self.latest.tick = tick
        if tick.command is None:
            self.rec.write_empty_command(t)
        else:
            command = tick.command.to_joint_command(t)
            twin.write(command)
            self.rec.pack(topics.MOTOR_COMMANDS, cdrpack.motor_command, command, t)
        if self.rec.bag is not None:
            self.rec.pack(topics.CONTROLLER_STATUS, self._status_bytes, tick, t)
        self.ticks += 1
        answers, self._answers = self._answers, []
        for answer in answers:
            self.execute(self.engine.handle(answer, t))
        self.execute(self.engine.poll(time.monotonic()))
        status_due = (self.ticks - self.status_phase) % self.status_every == 0
        commanding = self.engine.commanding  # the climb: its goals come every period, as the node's do
        if (status_due or commanding) and not self.engine.done:
            self.execute(self.engine.tick(self.sample(t)))
            if commanding and not self.engine.commanding:
                self.status_phase = self.ticks  # the status ticks count from the climb's end
            if status_due and not self.engine.done:
                self._write_status()

    def diagnostics(self, t: float) -> None:
        """The mock node's /diagnostics, recorded, and told to the engine as the supervisor tells it."""
        wall = time.monotonic() - self.wall_start
        rtf = (t - self.sim_start) / wall if wall > 0 else 0.0
        msg = twin_diagnostics(self.twin, self.config, {"real_time_factor": f"{rtf:.2f}", "runner": "in-process"})
        self.rec.write(topics.DIAGNOSTICS, msg, t)
        for status in msg.status:
            name, level, message, fault = msgconv.diagnostic_from_msg(status)
            self.execute(self.engine.handle(Diagnostic(name, level, message, fault), t))

    def drain(self, readings: TwinReadings) -> None:
        b, rec, latest, state = self.loop.builder, self.rec, self.latest, self.robot_state
        for m in readings.motors:
            b.add_motors(m)
            latest.motors = m
            rec.pack(topics.MOTOR_STATES, cdrpack.motor_states, m, m.stamp)
            if state is not None:
                rec.pack(topics.JOINT_STATES, self._joint_states, m, m.stamp)
                self._write_all(state.joints(m.stamp, _valid_positions(m, state.pitch_names)), m.stamp)
        for c in readings.contacts:
            b.add_contact(c)
            latest.contact = c
            rec.pack(topics.CONTACT_FORCES, cdrpack.contact_forces, c, c.stamp)
            if state is not None:
                self._write_all(state.contact(c), c.stamp)
        for i in readings.imu:
            b.add_imu(i)
            rec.pack(topics.IMU, cdrpack.imu, i, i.stamp)
        for p in readings.link_pitches:
            b.add_link_pitches(p)
            latest.pitches = p
            rec.pack(topics.LINK_PITCHES, cdrpack.link_pitches, p, p.stamp)
        for w in readings.tracks:
            latest.track = w
            rec.pack(topics.WHEEL_TRACKING, cdrpack.wheel_tracking, w, w.stamp)
            if state is not None:
                self._write_all(state.track(w.stamp, w.x, w.z), w.stamp)

    def _write_all(self, out: Out, t: float) -> None:
        for topic, payload in out:
            data = to_cdr(payload)  # a record's CDR (snake_ros.cdrpack); None for a message
            if data is None:
                self.rec.write(topic, payload, t)
            else:
                self.rec.pack(topic, _as_is, data, t)

    def sample(self, t: float) -> Sample:
        """What the supervisor's subscriptions would hold now."""
        latest, names = self.latest, self.config.robot.pitch_names
        m, track, tick = latest.motors, latest.track, latest.tick
        pitches = latest.pitches.pitch if latest.pitches is not None and latest.pitches.pitch.size else None
        n = self.config.robot.n_wheels
        return Sample(
            t=t,
            joint_angles=None if m is None else np.asarray(m.select(names, m.position), dtype=float),
            hardware_error=None
            if m is None
            else np.asarray(m.select(names, m.hardware_error.astype(float)), dtype=np.int64),
            wheel_forces=None if latest.contact is None else np.asarray(latest.contact.force, dtype=float),
            link_pitches=None if pitches is None else np.asarray(pitches, dtype=float),
            wheel_x=None if track is None else np.asarray(track.x[:n], dtype=float),
            wheel_z=None if track is None else np.asarray(track.z[:n], dtype=float),
            controller_state=None if tick is None else int(tick.state),
            controller_reason="" if tick is None else tick.reason,
        )

    # ---- the engine's actions ---------------------------------------------------------------------

    def execute(self, actions: list[Action]) -> None:
        """Carry out each action at once; what completes is reported back to the engine straight away."""
        queue = list(actions)
        while queue:
            action = queue.pop(0)
            if self.on_action is not None:
                self.on_action(action)
            queue += self._do(action)

    def _do(self, action: Action) -> list[Action]:
        twin, engine = self.twin, self.engine
        t = twin.time
        match action:
            case Settle():
                shape = twin.settle()
                twin.read()  # the settling is before the trial: the mock node does not publish it either
                return engine.handle(Settled([float(v) for v in shape], twin.time), twin.time)
            case ApplyConditions(remove_plate=plate, backward_load=load):
                twin.apply_conditions(remove_plate=plate, backward_load=load)
                return engine.handle(Done(action), t)
            case SetTorque(names=names, enable=enable):
                ok, message = twin.set_torque(names, enable)
                return engine.handle(Done(action, ok, message), t)
            case Command(command=command):
                twin.write(command)
                self.rec.pack(topics.MOTOR_COMMANDS, cdrpack.motor_command, command, command.stamp)
                return []
            case StartController():
                ok, message = self.loop.start(t)
                return engine.handle(ControllerStarted(ok, message), t)
            case StopController():
                # answered after the next control period, as the node's answer comes while it keeps ticking:
                # the bag gets the controller's HOLDING status, as a ROS bag does
                self.loop.stop()
                self._answers.append(Done(action))
                return []
            case SafeState(mode=mode):
                if mode == "off":
                    ok, message = twin.set_torque((), False)
                    return engine.handle(Done(action, ok, message), t)
                return engine.handle(Done(action), t)  # hold: the stopped loop repeats its last safe goals
            case Finish(result=result):
                self._write_status()
                if self.rec.bag is not None and not self.rec.bag.closed:
                    self.rec.bag.close()
                result.write(self.spec.trial_dir)
                self.result = result
        return []

    def _status_bytes(self, tick: Tick) -> bytes:
        return cdrpack.controller_status(self.spec.controller, tick)

    def _write_status(self) -> None:
        if self.rec.bag is None:
            return
        t = self.twin.time
        status = self.engine.status(t)
        data = cdrpack.trial_status(t, self.spec.trial_id, self.spec.controller, self.spec.case, status)
        self.rec.pack(topics.TRIAL_STATUS, bytes, data, t)
        if self.robot_state is not None:
            spec = self.spec
            text = msgconv.phase_text(
                spec.controller, spec.case, int(status.phase), status.elapsed, status.outcome, status.reason
            )
            self._write_all(self.robot_state.phase(t, text), t)

    def _abort(self, reason: str) -> None:
        """End now, however far the trial got: the end sequence runs to its result."""
        if self.result is not None:
            return
        self.execute(self.engine.handle(Interrupt(reason), self.twin.time))
        for answer in self._answers:  # no more control periods: answer now
            self.execute(self.engine.handle(answer, self.twin.time))
        self._answers = []
        if self.result is None:  # an end sequence that cannot run to its end still leaves a result
            self.execute([Finish(self.engine.result())])


def run_trial(spec: TrialSpec, config: SnakeConfig) -> TrialResult:
    """Run one trial to its end rule; write the bag and result.json under spec.trial_dir."""
    return InProcessTrial(spec, config).run()
