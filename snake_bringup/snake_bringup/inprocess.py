"""A trial on the twin in one process (no DDS): the same loop, end rules and bag as a trial through ROS.

The loop owns time, as ros2_control's does: every control period it steps the twin, hands what the
sensors produced to the controller, writes the command back, and records every message the ROS
graph would have carried (serialised with rclpy's own CDR serialiser, so the bag is byte-for-byte
the kind the recorder writes). ``snake campaign`` runs many of these in parallel.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from rclpy.serialization import serialize_message

from snake_bringup.climb import ClimbError, ClimbSequence
from snake_bringup.recording.bagwriter import BagOptions, BagWriter
from snake_bringup.recording.qos import QosProfile
from snake_bringup.rules import Ending, Snapshot, TrialRules
from snake_bringup.trialinfo import TrialResult, software_version, trial_id, utc_now
from snake_bringup.twinclimb import TwinClimbError, climb_on_twin
from snake_controllers.base import ControllerError, build_controller
from snake_controllers.observation import ObservationBuilder
from snake_core.config import SnakeConfig
from snake_hw.twin.twin import Twin, TwinReadings
from snake_msgs.msg import ControllerStatus, TerrainProfile, TrialStatus
from snake_ros import msgconv, topics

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
}


class InProcessError(Exception):
    """The trial could not be set up (unknown controller, twin error, existing output)."""


@dataclass
class TrialSpec:
    """One in-process trial."""

    controller: str
    case: str
    seed: int
    out: Path
    max_duration: float = 0.0  # s; 0 keeps trial.max_duration
    record: bool = True
    # "settle": laid over the bump and settled (Twin.start); "climb": S2.2 from behind the bump
    start: str = "settle"

    @property
    def trial_id(self) -> str:
        return trial_id(self.controller, self.case, self.seed)

    @property
    def trial_dir(self) -> Path:
        return self.out / self.trial_id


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


def _status_msg(t: float, spec: TrialSpec, phase: int, rules: TrialRules, ending: Ending | None) -> TrialStatus:
    msg = TrialStatus(header=msgconv.header(t), trial_id=spec.trial_id, controller=spec.controller, case_name=spec.case)
    msg.phase = phase
    if ending is not None:
        msg.outcome, msg.reason = ending.outcome, ending.reason
    msg.elapsed = float(rules.elapsed(t))
    msg.distance = float(rules.distance)
    msg.stalls = int(rules.stalls)
    return msg


def run_trial(spec: TrialSpec, config: SnakeConfig) -> TrialResult:
    """Run one trial to its end rule; write the bag and result.json under spec.trial_dir."""
    wall_start = time.monotonic()
    started_at = utc_now()
    trial_cfg = config.trial if spec.max_duration <= 0 else replace(config.trial, max_duration=spec.max_duration)
    try:
        if spec.start not in ("settle", "climb"):
            raise ValueError(f"start {spec.start!r} is not 'settle' or 'climb'")
        controller = build_controller(spec.controller, config)
        twin = Twin(config, spec.case, spec.seed, placement="behind_bump" if spec.start == "climb" else "trackway")
    except Exception as exc:
        raise InProcessError(f"{spec.trial_id}: {exc}") from exc
    rules = TrialRules(trial_cfg, config.robot, twin.terrain)
    builder = ObservationBuilder(config.robot, config.motors)
    dt = 1.0 / config.controllers.rate
    status_every = max(1, round(config.controllers.rate / trial_cfg.status_rate))
    bag = None
    if spec.record:
        metadata = {
            "trial_id": spec.trial_id,
            "controller": spec.controller,
            "case": spec.case,
            "seed": str(spec.seed),
            "hardware": "sim",
            "runner": "in-process",
            "config_digest": config.digest(),
            "software_version": software_version(),
            "started_at": started_at,
        }
        # rclpy's serialiser pads only before empty sequences of 8-byte numbers (recording/cdr.py);
        # every message this loop writes has its arrays filled, so no trimming pass is needed.
        # Chunks close by size (512 KiB) or every 5 s of wall time: a campaign trial killed midway is run
        # again anyway (resume), so it needs no second-by-second durability: fsync and metadata.yaml every 5 s
        # and at close, not per chunk.
        bag = BagWriter(spec.trial_dir / "bag", custom_data=metadata, options=BagOptions.batch())
        for topic, type_name in TOPIC_TYPES.items():
            bag.add_topic(topic, type_name, [LATCHED_QOS if topic == topics.TERRAIN else DATA_QOS])
    rec = _Recorder(bag)

    def drain(readings: TwinReadings | None = None) -> None:
        readings = twin.read() if readings is None else readings
        for m in readings.motors:
            builder.add_motors(m)
            latest["motors"] = m
            rec.write(topics.MOTOR_STATES, msgconv.motor_states_to_msg(m), m.stamp)
        for c in readings.contacts:
            builder.add_contact(c)
            rec.write(topics.CONTACT_FORCES, msgconv.contact_to_msg(c), c.stamp)
        for i in readings.imu:
            builder.add_imu(i)
            rec.write(topics.IMU, msgconv.imu_to_msg(i), i.stamp)
        for p in readings.link_pitches:
            builder.add_link_pitches(p)
            rec.write(topics.LINK_PITCHES, msgconv.link_pitches_to_msg(p), p.stamp)
        for w in readings.tracks:
            rec.write(topics.WHEEL_TRACKING, msgconv.tracking_to_msg(w), w.stamp)
            latest["track"] = w

    latest: dict[str, Any] = {}
    ending: Ending | None = None
    initial: list[float] | None = None
    try:
        t = twin.time
        x, z = twin.terrain.profile(0.005)
        terrain_msg = TerrainProfile(
            header=msgconv.header(t, "trackway"), case_name=spec.case, x=x.tolist(), z=z.tolist()
        )
        terrain_msg.finish_x = float(twin.terrain.finish_x)
        rec.write(topics.TERRAIN, terrain_msg, t)
        rec.write(topics.TRIAL_STATUS, _status_msg(t, spec, TrialStatus.PHASE_SETTLING, rules, None), t)
        if spec.start == "climb":
            try:
                climbed = climb_on_twin(
                    twin,
                    ClimbSequence(config.robot, trial_cfg),
                    on_read=drain,
                    on_command=lambda c: rec.write(topics.MOTOR_COMMANDS, msgconv.command_to_msg(c), c.stamp),
                )
            except (ClimbError, TwinClimbError) as exc:
                ending = rules.abort(twin.time, f"climb failed: {exc}")
                raise InProcessError(f"{spec.trial_id}: climb failed: {exc}") from exc
            shape = climbed.initial_shape
        else:
            shape = twin.start()
        initial = [float(v) for v in shape]
        drain()
        t = twin.time
        controller.reset(t, shape)
        track = twin.wheel_track()
        rules.start(t, track.x[:10])
        tick = 0
        while ending is None:
            twin.step(dt)
            t = twin.time
            drain()
            obs = builder.observation(t)
            compute_start = time.perf_counter()
            try:
                command = controller.update(t, obs)
            except ControllerError as exc:
                ending = rules.abort(t, f"controller fault: {exc}")
                break
            compute = time.perf_counter() - compute_start
            joint_command = command.to_joint_command(t)
            twin.write(joint_command)
            rec.write(topics.MOTOR_COMMANDS, msgconv.command_to_msg(joint_command), t)
            state = ControllerStatus.STATE_FINISHED if controller.finished else ControllerStatus.STATE_RUNNING
            status = ControllerStatus(
                header=msgconv.header(t),
                controller=spec.controller,
                state=state,
                elapsed=t - rules.t0 if rules.t0 else 0.0,
            )
            status.tick = tick
            status.compute_time = compute
            status.motor_state_age = float(obs.age("motors")) if math.isfinite(obs.age("motors")) else -1.0
            rec.write(topics.CONTROLLER_STATUS, status, t)
            tick += 1
            if tick % status_every == 0:
                motors = latest["motors"]
                pitch = config.robot.pitch_names
                w = latest.get("track") or twin.wheel_track()
                snapshot = Snapshot(
                    t=t,
                    joint_angles=motors.select(pitch, motors.position),
                    hardware_error=motors.select(pitch, motors.hardware_error),
                    controller_finished=controller.finished,
                    link_pitches=twin.link_pitches(),
                    wheel_x=np.asarray(w.x[:10], dtype=float),
                    wheel_z=np.asarray(w.z[:10], dtype=float),
                )
                ending = rules.update(snapshot)
                rec.write(topics.TRIAL_STATUS, _status_msg(t, spec, TrialStatus.PHASE_RUNNING, rules, ending), t)
    except KeyboardInterrupt:
        ending = rules.abort(twin.time, "interrupted (SIGINT)")
        raise
    finally:
        end = ending or rules.abort(twin.time, "in-process runner stopped early")
        if bag is not None and not bag.closed:
            rec.write(topics.TRIAL_STATUS, _status_msg(twin.time, spec, TrialStatus.PHASE_ENDED, rules, end), twin.time)
            bag.close()
        result = TrialResult(
            trial_id=spec.trial_id,
            controller=spec.controller,
            case=spec.case,
            seed=spec.seed,
            hardware="sim",
            outcome=end.outcome,
            reason=end.reason,
            duration=rules.elapsed(end.t),
            distance=rules.distance,
            stalls=rules.stalls,
            started_at=started_at,
            config_digest=config.digest(),
            software_version=software_version(),
            bag="bag" if spec.record else "",
            initial_shape=initial,
            wall_time=time.monotonic() - wall_start,
        )
        result.write(spec.trial_dir)
    return result
