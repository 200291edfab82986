"""Conversions between the ROS-free records of snake_core.signals and the snake_msgs / sensor_msgs messages."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import KeyValue
from sensor_msgs.msg import Imu
from std_msgs.msg import Header

from snake_core.kinematics import imu_pitch_from_quaternion
from snake_core.signals import ContactReadings, ImuReading, JointCommand, LinkPitchEstimate, MotorReadings, WheelTrack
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


def command_to_msg(c: JointCommand) -> MotorCommand:
    return MotorCommand(
        header=header(c.stamp),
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
