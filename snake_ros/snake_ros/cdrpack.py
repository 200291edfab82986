"""The trial's records straight to CDR bytes (the layout rclpy's serialiser writes), with no message objects in between.

The in-process runner records ~400 messages per simulated second; building each rclpy message and
serialising it cost more than the physics. These encoders write the same little-endian CDR
(XCDR1, encapsulation 0x0001: every primitive aligned to its size from the start of the payload,
sequences as a uint32 count then the elements, strings as a uint32 length counting a closing NUL)
from the numpy records, and keep the constant parts (joint names, frame ids) encoded once. Their bytes
are the exact message: rclpy's own output carries extra padding after some (see recording/cdr.py);
test/test_cdrpack.py checks both deserialise to the same message, for every type recorded.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from snake_core.signals import ContactReadings, ImuReading, JointCommand, LinkPitchEstimate, MotorReadings, WheelTrack
from snake_ros.msgconv import FORCE_SCALE, MARKER_NS_FORCE, MARKER_NS_PHASE, PHASE_HEIGHT, PHASE_TEXT_SIZE

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR little-endian, no options
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_F64 = struct.Struct("<d")
_I32 = struct.Struct("<i")
_F32X4 = struct.Struct("<4f")
_ZEROS = bytes(8)


class CdrPackError(Exception):
    """A record that cannot be encoded (a string that is not text, an array of the wrong shape)."""


class Writer:
    """Appends CDR fields; ``pos`` is the offset from the start of the payload (alignment counts from there)."""

    __slots__ = ("parts", "pos")

    def __init__(self) -> None:
        self.parts: list[bytes] = [ENCAPSULATION]
        self.pos = 0

    def align(self, n: int) -> None:
        pad = -self.pos % n
        if pad:
            self.parts.append(_ZEROS[:pad])
            self.pos += pad

    def raw(self, data: bytes) -> None:
        self.parts.append(data)
        self.pos += len(data)

    # The alignment is written out in the hot fields (a method call each would be a third of the cost).
    def u32(self, v: int) -> None:
        pad = -self.pos % 4
        if pad:
            self.parts.append(_ZEROS[:pad])
        self.parts.append(_U32.pack(v))
        self.pos += pad + 4

    def i32(self, v: int) -> None:
        pad = -self.pos % 4
        if pad:
            self.parts.append(_ZEROS[:pad])
        self.parts.append(_I32.pack(v))
        self.pos += pad + 4

    def u8(self, v: int) -> None:
        self.parts.append(bytes((v,)))
        self.pos += 1

    def f64(self, v: float) -> None:
        self.align(8)
        self.parts.append(_F64.pack(v))
        self.pos += 8

    def f64s_fixed(self, values: Sequence[float]) -> None:
        """A fixed-size float64 array (no count), e.g. a Quaternion's or Vector3's members in a row."""
        self.align(8)
        data = np.asarray(values, dtype="<f8").tobytes()
        self.parts.append(data)
        self.pos += len(data)

    def string(self, text: str) -> None:
        data = text.encode("utf-8")
        pad = -self.pos % 4
        if pad:
            self.parts.append(_ZEROS[:pad])
        self.parts.append(_U32.pack(len(data) + 1))
        self.parts.append(data + b"\x00")
        self.pos += pad + 5 + len(data)

    def stamp(self, seconds: float) -> None:
        """builtin_interfaces/Time as msgconv.to_time rounds it (int32 sec, uint32 nanosec)."""
        ns = round(seconds * 1e9)
        pad = -self.pos % 4
        if pad:
            self.parts.append(_ZEROS[:pad])
        self.parts.append(_STAMP.pack(ns // 1_000_000_000, ns % 1_000_000_000))
        self.pos += pad + 8

    def f64s(self, values: Any) -> None:
        a = np.asarray(values, dtype="<f8")
        self.u32(a.size)
        if a.size:
            self.align(8)
            data = a.tobytes()
            self.parts.append(data)
            self.pos += len(data)

    def u8s(self, values: Any) -> None:
        data = np.asarray(values).astype(np.uint8, copy=False).tobytes()
        self.u32(len(data))
        self.parts.append(data)
        self.pos += len(data)

    def bools(self, values: Any) -> None:
        self.u8s(np.asarray(values, dtype=bool))

    def getvalue(self) -> bytes:
        return b"".join(self.parts)


class _Constant:
    """Encoded constant runs (a header's frame id and the names after it), per starting alignment."""

    def __init__(self) -> None:
        self._cache: dict[tuple[int, str, tuple[str, ...] | None], bytes] = {}

    def frame_and_names(self, w: Writer, frame_id: str, names: tuple[str, ...] | None) -> None:
        key = (w.pos % 8, frame_id, names)
        data = self._cache.get(key)
        if data is None:
            sub = Writer()
            sub.parts, sub.pos = [], w.pos
            sub.string(frame_id)
            if names is not None:
                sub.u32(len(names))
                for n in names:
                    sub.string(n)
            data = b"".join(sub.parts)
            if len(self._cache) < 256:
                self._cache[key] = data
        w.raw(data)


_CONSTANT = _Constant()


def _names(names: Iterable[str]) -> tuple[str, ...]:
    return names if isinstance(names, tuple) else tuple(names)


def clock(t: float) -> bytes:
    """rosgraph_msgs/msg/Clock of Clock(clock=msgconv.to_time(t)): the header and one stamp."""
    ns = round(t * 1e9)
    return ENCAPSULATION + _STAMP.pack(ns // 1_000_000_000, ns % 1_000_000_000)


def motor_states(r: MotorReadings) -> bytes:
    """snake_msgs/msg/MotorStates of msgconv.motor_states_to_msg(r)."""
    w = Writer()
    w.stamp(r.stamp)
    _CONSTANT.frame_and_names(w, "", _names(r.name))
    w.u8s(r.id)
    w.bools(r.valid)
    w.f64s(r.position)
    w.f64s(r.velocity)
    w.f64s(r.current)
    w.f64s(r.effort)
    w.u8s(r.operating_mode)
    w.bools(r.torque_enabled)
    w.u8s(r.hardware_error)
    w.bools(r.alert)
    w.f64s(r.temperature)
    w.f64s(r.voltage)
    return w.getvalue()


def motor_command(c: JointCommand) -> bytes:
    """snake_msgs/msg/MotorCommand of msgconv.command_to_msg(c)."""
    w = Writer()
    w.stamp(c.stamp)
    _CONSTANT.frame_and_names(w, "", _names(c.name))
    w.u8s(c.mode)
    w.f64s(c.goal)
    return w.getvalue()


def contact_forces(c: ContactReadings) -> bytes:
    """snake_msgs/msg/ContactForces of msgconv.contact_to_msg(c)."""
    w = Writer()
    w.stamp(c.stamp)
    _CONSTANT.frame_and_names(w, "", None)
    w.u32(int(c.sequence) & 0xFFFFFFFF)
    w.f64(float(c.board_time))
    w.f64s(c.force)
    w.f64s(c.force_left)
    w.f64s(c.force_right)
    w.f64s(c.voltage_left)
    w.f64s(c.voltage_right)
    w.bools(c.contact)
    return w.getvalue()


_IMU_COVARIANCE = bytes(9 * 8)  # three float64[9] of zeros: msgconv.imu_to_msg leaves them at their defaults


def imu(i: ImuReading, frame_id: str = "imu_link") -> bytes:
    """sensor_msgs/msg/Imu of msgconv.imu_to_msg(i, frame_id)."""
    w = Writer()
    w.stamp(i.stamp)
    _CONSTANT.frame_and_names(w, frame_id, None)
    qw, qx, qy, qz = (float(v) for v in i.orientation)
    w.f64s_fixed((qx, qy, qz, qw))  # geometry_msgs/Quaternion is x, y, z, w
    w.raw(_IMU_COVARIANCE)
    w.f64s_fixed(i.angular_velocity)
    w.raw(_IMU_COVARIANCE)
    w.f64s_fixed(i.linear_acceleration)
    w.raw(_IMU_COVARIANCE)
    return w.getvalue()


def link_pitches(p: LinkPitchEstimate) -> bytes:
    """snake_msgs/msg/LinkPitches of msgconv.link_pitches_to_msg(p)."""
    w = Writer()
    w.stamp(p.stamp)
    _CONSTANT.frame_and_names(w, "", None)
    w.f64(float(p.imu_pitch))
    w.f64s(p.pitch)
    return w.getvalue()


def wheel_tracking(t: WheelTrack) -> bytes:
    """snake_msgs/msg/WheelTracking of msgconv.tracking_to_msg(t)."""
    w = Writer()
    w.stamp(t.stamp)
    _CONSTANT.frame_and_names(w, "trackway", _names(t.name))
    w.f64s(t.x)
    w.f64s(t.z)
    return w.getvalue()


def _key_values(w: Writer, values: Mapping[str, str]) -> None:
    w.u32(len(values))
    for k, v in values.items():
        w.string(k)
        w.string(v)


def controller_status(controller: str, tick: Any) -> bytes:
    """snake_msgs/msg/ControllerStatus of msgconv.controller_status_to_msg(controller, tick)."""
    w = Writer()
    w.stamp(tick.t)
    _CONSTANT.frame_and_names(w, "", None)
    w.string(controller)
    w.u8(int(tick.state))
    w.string(tick.reason)
    w.f64(float(tick.elapsed))
    w.u32(int(tick.ticks))
    w.f64(float(tick.compute_time))
    w.f64(float(tick.motor_state_age))
    w.f64(float(tick.contact_age))
    w.f64(float(tick.imu_age))
    _key_values(w, {k: f"{v:.6g}" for k, v in tick.values.items()})
    return w.getvalue()


def trial_status(t: float, trial_id: str, controller: str, case: str, status: Any) -> bytes:
    """snake_msgs/msg/TrialStatus of msgconv.trial_status_to_msg(t, trial_id, controller, case, status)."""
    w = Writer()
    w.stamp(t)
    w.string("")
    w.string(trial_id)
    w.string(controller)
    w.string(case)
    w.u8(int(status.phase))
    w.string(status.outcome)
    w.string(status.reason)
    w.f64(float(status.elapsed))
    w.f64(float(status.distance))
    w.u32(int(status.stalls))
    return w.getvalue()


def _tf_layout(frames: tuple[tuple[str, str], ...]) -> tuple[struct.Struct, tuple[bytes, ...]]:
    """The fixed layout of a TFMessage whose transforms join these (parent, child) frames, in order.

    Its frame ids never change, so every pad lands where the first message put it: one Struct packs
    count, stamps, the encoded frame strings (passed in as bytes) and the seven floats of each transform.
    """
    fmt, pos, strings = ["<I"], 4, []
    for parent, child in frames:
        pad = -pos % 4
        fmt.append(f"{pad}xiI")
        pos += pad + 8
        for frame in (parent, child):
            pad = -pos % 4
            data = _U32.pack(len(frame.encode("utf-8")) + 1) + frame.encode("utf-8") + b"\x00"
            fmt.append(f"{pad}x{len(data)}s")
            strings.append(data)
            pos += pad + len(data)
        pad = -pos % 8
        fmt.append(f"{pad}x7d")
        pos += pad + 56
    return struct.Struct("".join(fmt)), tuple(strings)


_TF_LAYOUTS: dict[tuple[tuple[str, str], ...], tuple[struct.Struct, tuple[bytes, ...]]] = {}


def tf_message(t: float, transforms: Sequence[Any]) -> bytes:
    """tf2_msgs/msg/TFMessage of msgconv.tf_to_msg(t, transforms) (snake_core.urdf.Transform records)."""
    frames = tuple((tr.parent, tr.child) for tr in transforms)
    layout = _TF_LAYOUTS.get(frames)
    if layout is None:
        layout = _tf_layout(frames)
        if len(_TF_LAYOUTS) < 256:
            _TF_LAYOUTS[frames] = layout
    packer, strings = layout
    ns = round(t * 1e9)
    sec, nsec = ns // 1_000_000_000, ns % 1_000_000_000
    args: list[Any] = [len(transforms)]
    for k, tr in enumerate(transforms):
        args += (sec, nsec, strings[2 * k], strings[2 * k + 1], *tr.translation, *tr.rotation)
    return ENCAPSULATION + packer.pack(*args)


def joint_states(r: MotorReadings, joints: Sequence[str]) -> bytes:
    """sensor_msgs/msg/JointState of msgconv.joint_states_to_msg(r, joints): the named joints that read validly."""
    rows = r.valid_rows(joints)
    w = Writer()
    w.stamp(r.stamp)
    _CONSTANT.frame_and_names(w, "", tuple(r.name[i] for i in rows))
    w.f64s(np.asarray(r.position, dtype=float)[rows])
    w.f64s(np.asarray(r.velocity, dtype=float)[rows])
    w.f64s(np.asarray(r.effort, dtype=float)[rows])
    return w.getvalue()


_ARROW, _ADD = 0, 0  # Marker.ARROW, Marker.ADD
_RED, _CLEAR = (0.9, 0.1, 0.1, 1.0), (0.5, 0.5, 0.5, 0.0)  # as msgconv.force_markers colours them


def _marker_head(start: int, frame: str, k: int, red: bool) -> tuple[bytes, int, int]:
    """Marker ``k`` up to its text, laid out from payload offset ``start``: its bytes with a zero stamp and
    zero arrow points, and where in them the stamp and the points go (both fixed once the start's
    alignment, the frame, the id and the colour are)."""
    w = Writer()
    w.parts, w.pos = [], start
    stamp_at = w.pos + (-w.pos % 4)
    w.stamp(0.0)
    _CONSTANT.frame_and_names(w, frame, None)
    _CONSTANT.frame_and_names(w, MARKER_NS_FORCE, None)
    w.i32(k)
    w.i32(_ARROW)
    w.i32(_ADD)
    w.align(8)
    w.raw(_POSE_SCALE)  # pose at the frame's origin, unrotated; scale (0.004, 0.008, 0.008)
    w.raw(_F32X4.pack(*(_RED if red else _CLEAR)))
    w.i32(0)
    w.u32(0)  # lifetime
    w.u8(0)  # frame_locked
    w.u32(2)  # the arrow from below the contact point up to it
    w.align(8)
    points_at = w.pos
    w.raw(bytes(48))
    _empty_texture(w)
    return b"".join(w.parts), stamp_at - start, points_at - start


def _empty_texture(w: Writer) -> None:
    """A marker's empty fields between its points and its text: colors, texture_resource, texture, uv_coordinates."""
    w.u32(0)  # colors
    w.string("")  # texture_resource
    w.i32(0)
    w.u32(0)
    w.string("")  # texture: header
    w.string("")  # format
    w.u32(0)  # data
    w.u32(0)  # uv_coordinates


def _mesh_fields(start: int) -> bytes:
    """The empty mesh fields after a marker's text, from payload offset ``start``."""
    w = Writer()
    w.parts, w.pos = [], start
    w.string("")  # mesh_resource
    w.string("")  # mesh_file.filename
    w.u32(0)  # mesh_file.data
    w.u8(0)  # mesh_use_embedded_materials
    return b"".join(w.parts)


_MESH_FIELDS = tuple(_mesh_fields(a) for a in range(4))  # by the offset's alignment (all are 4-byte fields)


_MARKER_HEADS: dict[tuple[int, str, int, bool], tuple[bytes, int, int]] = {}


def force_markers(c: ContactReadings, wheel_frames: Sequence[str], radius: float) -> bytes:
    """visualization_msgs/msg/MarkerArray of msgconv.force_markers(c, wheel_frames, radius)."""
    out = bytearray(ENCAPSULATION + _U32.pack(len(wheel_frames)))
    pos = 4  # offsets count from the payload, after the encapsulation
    forces = np.asarray(c.force, dtype=float).tolist()
    ns = round(c.stamp * 1e9)
    sec, nsec = ns // 1_000_000_000, ns % 1_000_000_000
    for k, frame in enumerate(wheel_frames):
        f = float(forces[k]) if k < len(forces) else 0.0
        length = FORCE_SCALE * max(f, 0.0) if math.isfinite(f) else 0.0
        key = (pos % 8, frame, k, f > 0)
        head = _MARKER_HEADS.get(key)
        if head is None:
            head = _marker_head(pos, frame, k, f > 0)
            if len(_MARKER_HEADS) < 1024:
                _MARKER_HEADS[key] = head
        data, stamp_at, points_at = head
        base = len(out)
        out += data
        _STAMP.pack_into(out, base + stamp_at, sec, nsec)
        _F64X6.pack_into(out, base + points_at, 0.0, 0.0, -radius - length, 0.0, 0.0, -radius)
        pos += len(data)
        text = f"{f:.3f} N".encode()
        pad = -pos % 4
        out += _ZEROS[:pad] + _U32.pack(len(text) + 1) + text + b"\x00"
        pos += pad + 5 + len(text)
        mesh = _MESH_FIELDS[pos % 4]
        out += mesh
        pos += len(mesh)
    return bytes(out)


_TEXT_VIEW_FACING = 9  # Marker.TEXT_VIEW_FACING
# pose (0, 0, PHASE_HEIGHT) unrotated, scale (0, 0, PHASE_TEXT_SIZE), white, as msgconv.phase_marker
_PHASE_POSE = struct.pack("<10d4f", 0.0, 0.0, PHASE_HEIGHT, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, PHASE_TEXT_SIZE, 1, 1, 1, 1)


def phase_marker(t: float, frame: str, text: str) -> bytes:
    """visualization_msgs/msg/MarkerArray of [msgconv.phase_marker(t, frame, text)] (the status rate: no caching)."""
    w = Writer()
    w.u32(1)
    w.stamp(t)
    w.string(frame)
    w.string(MARKER_NS_PHASE)
    w.i32(0)  # id
    w.i32(_TEXT_VIEW_FACING)
    w.i32(_ADD)
    w.align(8)
    w.raw(_PHASE_POSE)
    w.i32(0)
    w.u32(0)  # lifetime
    w.u8(0)  # frame_locked
    w.u32(0)  # points
    _empty_texture(w)
    w.string(text)
    w.raw(_MESH_FIELDS[w.pos % 4])
    return w.getvalue()


_F64X6 = struct.Struct("<6d")
_POSE_SCALE = struct.pack("<10d", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.004, 0.008, 0.008)
