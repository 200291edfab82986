"""Conversions between the ROS-free records of snake_core.signals and the snake_msgs / sensor_msgs messages."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import KeyValue
from geometry_msgs.msg import Point, TransformStamped
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import ColorRGBA, Header
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from snake_core.kinematics import imu_pitch_from_quaternion
from snake_core.signals import ContactReadings, ImuReading, JointCommand, LinkPitchEstimate, MotorReadings, WheelTrack
from snake_core.urdf import Transform
from snake_msgs.msg import (
    ContactForces,
    ControllerStatus,
    LinkPitches,
    MotorCommand,
    MotorStates,
    TrialStatus,
    WheelTracking,
)


def to_time(seconds: float) -> Time:
    """A builtin_interfaces/Time from seconds on the node clock."""
    ns = round(seconds * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_time(stamp: Any) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def header(seconds: float, frame_id: str = "") -> Header:
    return Header(stamp=to_time(seconds), frame_id=frame_id)


def motor_states_to_msg(r: MotorReadings) -> MotorStates:
    return MotorStates(
        header=header(r.stamp),
        name=list(r.name),
        id=[int(i) for i in r.id],
        valid=[bool(v) for v in r.valid],
        position=r.position.astype(float).tolist(),
        velocity=r.velocity.astype(float).tolist(),
        current=r.current.astype(float).tolist(),
        effort=r.effort.astype(float).tolist(),
        operating_mode=[int(m) for m in r.operating_mode],
        torque_enabled=[bool(t) for t in r.torque_enabled],
        hardware_error=[int(e) for e in r.hardware_error],
        alert=[bool(a) for a in r.alert],
        temperature=r.temperature.astype(float).tolist(),
        voltage=r.voltage.astype(float).tolist(),
    )


def motor_states_from_msg(m: MotorStates) -> MotorReadings:
    return MotorReadings(
        stamp=from_time(m.header.stamp),
        name=tuple(m.name),
        id=tuple(int(i) for i in m.id),
        valid=np.array(m.valid, dtype=bool),
        position=np.array(m.position, dtype=float),
        velocity=np.array(m.velocity, dtype=float),
        current=np.array(m.current, dtype=float),
        effort=np.array(m.effort, dtype=float),
        operating_mode=np.frombuffer(bytes(m.operating_mode), dtype=np.uint8).copy(),
        torque_enabled=np.array(m.torque_enabled, dtype=bool),
        hardware_error=np.frombuffer(bytes(m.hardware_error), dtype=np.uint8).copy(),
        alert=np.array(m.alert, dtype=bool),
        temperature=np.array(m.temperature, dtype=float),
        voltage=np.array(m.voltage, dtype=float),
    )


def contact_to_msg(c: ContactReadings) -> ContactForces:
    return ContactForces(
        header=header(c.stamp),
        sequence=int(c.sequence) & 0xFFFFFFFF,
        board_time=float(c.board_time),
        force=c.force.astype(float).tolist(),
        force_left=c.force_left.astype(float).tolist(),
        force_right=c.force_right.astype(float).tolist(),
        voltage_left=c.voltage_left.astype(float).tolist(),
        voltage_right=c.voltage_right.astype(float).tolist(),
        contact=[bool(x) for x in c.contact],
    )


def contact_from_msg(m: ContactForces) -> ContactReadings:
    return ContactReadings(
        stamp=from_time(m.header.stamp),
        sequence=int(m.sequence),
        board_time=float(m.board_time),
        force=np.array(m.force, dtype=float),
        force_left=np.array(m.force_left, dtype=float),
        force_right=np.array(m.force_right, dtype=float),
        voltage_left=np.array(m.voltage_left, dtype=float),
        voltage_right=np.array(m.voltage_right, dtype=float),
        contact=np.array(m.contact, dtype=bool),
    )


def imu_to_msg(i: ImuReading, frame_id: str = "imu_link") -> Imu:
    msg = Imu(header=header(i.stamp, frame_id))
    msg.orientation.w, msg.orientation.x, msg.orientation.y, msg.orientation.z = (float(v) for v in i.orientation)
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = (float(v) for v in i.angular_velocity)
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = (
        float(v) for v in i.linear_acceleration
    )
    # covariance unknown for the fused BNO055 output: REP 145 says put -1 in element 0 only when a field is absent
    return msg


def imu_from_msg(m: Imu) -> ImuReading:
    q = m.orientation
    pitch = imu_pitch_from_quaternion(q.w, q.x, q.y, q.z)
    return ImuReading(
        stamp=from_time(m.header.stamp),
        orientation=(q.w, q.x, q.y, q.z),
        pitch=pitch if math.isfinite(pitch) else math.nan,
        angular_velocity=(m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z),
        linear_acceleration=(m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z),
    )


def command_to_msg(c: JointCommand, token: str = "") -> MotorCommand:
    """``token``: the trial's command token, carried in header.frame_id (docs/safety.md)."""
    return MotorCommand(
        header=header(c.stamp, token),
        name=list(c.name),
        mode=[int(m) for m in c.mode],
        goal=c.goal.astype(float).tolist(),
    )


def command_from_msg(m: MotorCommand) -> JointCommand:
    return JointCommand(
        stamp=from_time(m.header.stamp),
        name=tuple(m.name),
        mode=np.frombuffer(bytes(m.mode), dtype=np.uint8).copy(),
        goal=np.array(m.goal, dtype=float),
    )


def tracking_to_msg(w: WheelTrack) -> WheelTracking:
    return WheelTracking(header=header(w.stamp, "trackway"), name=list(w.name), x=w.x.tolist(), z=w.z.tolist())


def tracking_from_msg(m: WheelTracking) -> WheelTrack:
    return WheelTrack(
        stamp=from_time(m.header.stamp),
        name=tuple(m.name),
        x=np.array(m.x, dtype=float),
        z=np.array(m.z, dtype=float),
    )


def link_pitches_to_msg(p: LinkPitchEstimate) -> LinkPitches:
    return LinkPitches(header=header(p.stamp), imu_pitch=float(p.imu_pitch), pitch=p.pitch.astype(float).tolist())


def link_pitches_from_msg(m: LinkPitches) -> LinkPitchEstimate:
    return LinkPitchEstimate(
        stamp=from_time(m.header.stamp), imu_pitch=m.imu_pitch, pitch=np.array(m.pitch, dtype=float)
    )


def controller_status_to_msg(controller: str, tick: Any) -> ControllerStatus:
    """/controller_status from one snake_controllers.loop.Tick (the node's and the in-process runner's)."""
    return ControllerStatus(
        header=header(tick.t),
        controller=controller,
        state=int(tick.state),
        reason=tick.reason,
        elapsed=float(tick.elapsed),
        tick=int(tick.ticks),
        compute_time=float(tick.compute_time),
        motor_state_age=float(tick.motor_state_age),
        contact_age=float(tick.contact_age),
        imu_age=float(tick.imu_age),
        values=[KeyValue(key=k, value=f"{v:.6g}") for k, v in tick.values.items()],
    )


def trial_status_to_msg(t: float, trial_id: str, controller: str, case: str, status: Any) -> TrialStatus:
    """/trial_status from one snake_bringup.engine.Status (the supervisor's and the in-process runner's)."""
    msg = TrialStatus(header=header(t), trial_id=trial_id, controller=controller, case_name=case)
    msg.phase = int(status.phase)
    msg.outcome, msg.reason = status.outcome, status.reason
    msg.elapsed = float(status.elapsed)
    msg.distance = float(status.distance)
    msg.stalls = int(status.stalls)
    return msg


def diagnostic_from_msg(status: Any) -> tuple[str, int, str, str]:
    """A DiagnosticStatus as (name, level 0..3, message, fault code or ""): contract 1 of docs/safety.md."""
    level = status.level
    value = level[0] if isinstance(level, bytes) else int(level)
    fault = next((kv.value for kv in status.values if kv.key == "fault"), "")
    return str(status.name), int(value), str(status.message), str(fault)


# ----- /joint_states, TF and markers (docs/interfaces.md, "Robot state") ------------------------------


def joint_states_to_msg(r: MotorReadings, joints: tuple[str, ...]) -> JointState:
    """sensor_msgs/JointState of the named joints that read validly (a silent servo is left out).

    REP 103: each pitch joint turns about its link's +y (the robot's left), so the position is the
    paper's theta_j and the effort its tau_j = k_tau * I_j unchanged (docs/conventions.md).
    """
    rows = r.valid_rows(joints)
    return JointState(
        header=header(r.stamp),
        name=[r.name[i] for i in rows],
        position=[float(r.position[i]) for i in rows],
        velocity=[float(r.velocity[i]) for i in rows],
        effort=[float(r.effort[i]) for i in rows],
    )


def joint_positions_from_msg(m: JointState) -> dict[str, float]:
    return {str(n): float(p) for n, p in zip(m.name, m.position, strict=False) if math.isfinite(p)}


def transform_to_msg(seconds: float, t: Transform) -> TransformStamped:
    msg = TransformStamped(header=header(seconds, t.parent), child_frame_id=t.child)
    msg.transform.translation.x, msg.transform.translation.y, msg.transform.translation.z = t.translation
    r = msg.transform.rotation
    r.x, r.y, r.z, r.w = t.rotation
    return msg


def tf_to_msg(seconds: float, transforms: list[Transform]) -> TFMessage:
    return TFMessage(transforms=[transform_to_msg(seconds, t) for t in transforms])


def tf_from_msg(m: TFMessage) -> list[tuple[float, Transform]]:
    """(stamp, transform) of each entry of a /tf or /tf_static message."""
    out = []
    for ts in m.transforms:
        tr, q = ts.transform.translation, ts.transform.rotation
        out.append(
            (
                from_time(ts.header.stamp),
                Transform(ts.header.frame_id, ts.child_frame_id, (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w)),
            )
        )
    return out


MARKER_NS_TERRAIN = "terrain"
MARKER_NS_FORCE = "contact_force"
MARKER_NS_PHASE = "trial_phase"
FORCE_SCALE = 0.02  # m of arrow per newton: the 0.25 N target force of Eq. 3 draws 5 mm
PHASES = {
    TrialStatus.PHASE_IDLE: "idle",
    TrialStatus.PHASE_CLIMBING: "climbing",
    TrialStatus.PHASE_SETTLING: "settling",
    TrialStatus.PHASE_RUNNING: "running",
    TrialStatus.PHASE_ENDED: "ended",
}


def _rgba(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=r, g=g, b=b, a=a)


def terrain_marker(seconds: float, x: list[float], z: list[float], frame: str) -> Marker:
    """The trackway's x-z profile as a line in the trackway frame (y = 0, the robot's plane)."""
    m = Marker(header=header(seconds, frame), ns=MARKER_NS_TERRAIN, id=0, type=Marker.LINE_STRIP, action=Marker.ADD)
    m.pose.orientation.w = 1.0
    m.scale.x = 0.004
    m.color = _rgba(0.35, 0.25, 0.15)
    m.frame_locked = True
    m.points = [Point(x=float(a), y=0.0, z=float(b)) for a, b in zip(x, z, strict=True)]
    return m


def force_markers(c: ContactReadings, wheel_frames: tuple[str, ...], radius: float) -> MarkerArray:
    """One arrow per wheel at its contact point, along its link's normal, FORCE_SCALE m per N (S1.4)."""
    markers = []
    for k, frame in enumerate(wheel_frames):
        f = float(c.force[k]) if k < len(c.force) else 0.0
        m = Marker(header=header(c.stamp, frame), ns=MARKER_NS_FORCE, id=k, type=Marker.ARROW, action=Marker.ADD)
        m.pose.orientation.w = 1.0
        # the terrain pushes the wheel toward its link: from below the contact point up to it
        length = FORCE_SCALE * max(f, 0.0) if math.isfinite(f) else 0.0
        m.points = [Point(x=0.0, y=0.0, z=-radius - length), Point(x=0.0, y=0.0, z=-radius)]
        m.scale.x, m.scale.y, m.scale.z = 0.004, 0.008, 0.008
        m.color = _rgba(0.9, 0.1, 0.1) if f > 0 else _rgba(0.5, 0.5, 0.5, 0.0)
        m.text = f"{f:.3f} N"
        markers.append(m)
    return MarkerArray(markers=markers)


PHASE_HEIGHT, PHASE_TEXT_SIZE = 0.25, 0.04  # m: the phase text above the head, and its height


def phase_text(controller: str, case: str, phase: int, elapsed: float, outcome: str, reason: str) -> str:
    """The trial's phase (and outcome once ended), as the phase marker shows it."""
    text = f"{controller} case {case}: {PHASES.get(phase, str(phase))} {elapsed:.1f} s"
    if outcome:
        text += f" — {outcome}" + (f" ({reason})" if reason else "")
    return text


def phase_marker(seconds: float, frame: str, text: str) -> Marker:
    """The trial's phase ``text`` (phase_text) above the robot's head."""
    m = Marker(header=header(seconds, frame), ns=MARKER_NS_PHASE, id=0, type=Marker.TEXT_VIEW_FACING)
    m.action = Marker.ADD
    m.pose.position.z = PHASE_HEIGHT
    m.pose.orientation.w = 1.0
    m.scale.z = PHASE_TEXT_SIZE
    m.color = _rgba(1.0, 1.0, 1.0)
    m.text = text
    return m
