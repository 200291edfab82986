"""Synthetic trials with known answers: a bag (MCAP, zstd chunks, cdr) and result.json, as a real trial leaves them."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from snake_analysis.bag import snake_typestore
from snake_core.config.robot import N_LINKS, N_PITCH, N_WHEELS

FloatArray = NDArray[np.float64]
TimeFn = Callable[[float], FloatArray]

PHASE_RUNNING = 3
PHASE_ENDED = 4


class SynthError(Exception):
    """A synthetic trial description is inconsistent (wrong array length, bad duration)."""


def _const(value: float, n: int) -> TimeFn:
    arr = np.full(n, value)
    return lambda _t: arr


def flat_terrain() -> tuple[FloatArray, FloatArray]:
    """A flat ground polyline from -2 m to 3 m."""
    return np.array([-2.0, 3.0]), np.array([0.0, 0.0])


@dataclass
class SyntheticTrial:
    """A trial as functions of time; each topic is sampled at its own rate (docs/interfaces.md)."""

    duration: float = 2.0
    controller: str = "P+HC"
    case: str = "i"
    seed: int = 0
    outcome: str = "success"
    stalls: int = 0
    # wheel centres 1..10 and the active wheel: returns (x[11], z[11])
    wheels: Callable[[float], tuple[FloatArray, FloatArray]] = field(
        default=lambda t: (-0.1 * np.arange(N_WHEELS + 1) + 0.0 * t, np.full(N_WHEELS + 1, 0.0435))
    )
    current: TimeFn = field(default_factory=lambda: _const(0.0, N_PITCH))  # A, joints 1..10
    position: TimeFn = field(default_factory=lambda: _const(0.0, N_PITCH))  # rad, joints 1..10
    voltage: TimeFn = field(default_factory=lambda: _const(14.0, N_PITCH))  # V; NaN = not read
    hardware_error: Callable[[float], NDArray[np.uint8]] = field(default=lambda _t: np.zeros(N_PITCH, dtype=np.uint8))
    force: TimeFn = field(default_factory=lambda: _const(0.0, N_WHEELS))  # N, wheels 1..10
    pitch: TimeFn = field(default_factory=lambda: _const(0.0, N_LINKS))  # rad, links 0..10
    terrain: tuple[FloatArray, FloatArray] = field(default_factory=flat_terrain)
    rates: dict[str, float] = field(
        default_factory=lambda: {
            "/motor_states": 31.0,
            "/motor_commands": 100.0,
            "/contact_forces": 23.0,
            "/imu": 23.0,
            "/link_pitches": 23.0,
            "/wheel_tracking": 60.0,
            "/controller_status": 100.0,
            "/trial_status": 10.0,
        }
    )
    omit: tuple[str, ...] = ()  # topics to leave out of the bag
    write_result: bool = True
    custom_data: dict[str, str] = field(default_factory=dict)  # metadata.yaml custom_data, e.g. provenance()


TYPES = {
    "/motor_states": "snake_msgs/msg/MotorStates",
    "/motor_commands": "snake_msgs/msg/MotorCommand",
    "/contact_forces": "snake_msgs/msg/ContactForces",
    "/imu": "sensor_msgs/msg/Imu",
    "/link_pitches": "snake_msgs/msg/LinkPitches",
    "/wheel_tracking": "snake_msgs/msg/WheelTracking",
    "/terrain": "snake_msgs/msg/TerrainProfile",
    "/controller_status": "snake_msgs/msg/ControllerStatus",
    "/trial_status": "snake_msgs/msg/TrialStatus",
}


class _Builder:
    """Message constructors bound to one typestore."""

    def __init__(self, store: Any, spec: SyntheticTrial) -> None:
        self.s = store
        self.spec = spec
        self.T = store.types
        self.joint_names = [f"pitch_{j}" for j in range(1, N_PITCH + 1)]

    def header(self, t: float) -> Any:
        sec = math.floor(t)
        stamp = self.T["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((t - sec) * 1e9))
        return self.T["std_msgs/msg/Header"](stamp=stamp, frame_id="trackway")

    def build(self, topic: str, t: float) -> Any:
        sp = self.spec
        T = self.T  # noqa: N806 - the typestore's class table, as rosbags names it
        n = N_PITCH
        if topic == "/motor_states":
            cur = np.ascontiguousarray(sp.current(t), dtype=float)
            return T["snake_msgs/msg/MotorStates"](
                header=self.header(t),
                name=self.joint_names,
                id=np.arange(1, 2 * n, 2, dtype=np.uint8),
                valid=np.ones(n, dtype=bool),
                position=np.ascontiguousarray(sp.position(t), dtype=float),
                velocity=np.zeros(n),
                current=cur,
                effort=1.78 * cur,
                operating_mode=np.zeros(n, dtype=np.uint8),
                torque_enabled=np.ones(n, dtype=bool),
                hardware_error=np.ascontiguousarray(sp.hardware_error(t), dtype=np.uint8),
                alert=np.zeros(n, dtype=bool),
                temperature=np.full(n, 30.0),
                voltage=np.ascontiguousarray(sp.voltage(t), dtype=float),
            )
        if topic == "/motor_commands":
            return T["snake_msgs/msg/MotorCommand"](
                header=self.header(t),
                name=self.joint_names[:9],
                mode=np.full(9, 3, dtype=np.uint8),
                goal=np.ascontiguousarray(sp.position(t), dtype=float)[:9],
            )
        if topic == "/contact_forces":
            f = np.ascontiguousarray(sp.force(t), dtype=float)
            volt = np.where(f > 0, 1.0, 0.0)
            return T["snake_msgs/msg/ContactForces"](
                header=self.header(t),
                sequence=int(t * 23),
                board_time=t,
                force=f,
                force_left=f / 2,
                force_right=f / 2,
                voltage_left=volt,
                voltage_right=volt,
                contact=f > 0,
            )
        if topic == "/imu":
            cov = np.zeros(9)
            return T["sensor_msgs/msg/Imu"](
                header=self.header(t),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=cov,
                angular_velocity=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                angular_velocity_covariance=cov,
                linear_acceleration=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=9.81),
                linear_acceleration_covariance=cov,
            )
        if topic == "/link_pitches":
            p = np.ascontiguousarray(sp.pitch(t), dtype=float)
            return T["snake_msgs/msg/LinkPitches"](header=self.header(t), imu_pitch=float(p[-1]), pitch=p)
        if topic == "/wheel_tracking":
            x, z = sp.wheels(t)
            names = [f"wheel_{k}" for k in range(1, N_WHEELS + 1)] + ["active_wheel"]
            return T["snake_msgs/msg/WheelTracking"](
                header=self.header(t),
                name=names,
                x=np.ascontiguousarray(x, dtype=float),
                z=np.ascontiguousarray(z, dtype=float),
            )
        if topic == "/controller_status":
            return T["snake_msgs/msg/ControllerStatus"](
                header=self.header(t),
                controller=sp.controller,
                state=1,
                reason="",
                elapsed=t,
                tick=int(t * 100),
                compute_time=1e-4,
                motor_state_age=0.01,
                contact_age=0.02,
                imu_age=0.02,
                values=[],
            )
        if topic == "/trial_status":
            ended = t >= sp.duration
            return T["snake_msgs/msg/TrialStatus"](
                header=self.header(t),
                trial_id=trial_id(sp),
                controller=sp.controller,
                case_name=sp.case,
                phase=PHASE_ENDED if ended else PHASE_RUNNING,
                outcome=sp.outcome if ended else "",
                reason="",
                elapsed=t,
                distance=0.0,
                stalls=sp.stalls,
            )
        raise SynthError(f"no builder for topic {topic}")

    def terrain(self) -> Any:
        x, z = self.spec.terrain
        return self.T["snake_msgs/msg/TerrainProfile"](
            header=self.header(0.0),
            case_name=self.spec.case,
            x=np.ascontiguousarray(x, dtype=float),
            z=np.ascontiguousarray(z, dtype=float),
            finish_x=float(np.max(x)) - 0.1,
        )


def trial_id(spec: SyntheticTrial) -> str:
    return f"{spec.controller}_{spec.case}_s{spec.seed:04d}"


def write_bag(bag_dir: Path, spec: SyntheticTrial) -> None:
    """Write the bag of ``spec`` into ``bag_dir`` (which must not exist)."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    if spec.duration <= 0:
        raise SynthError(f"duration must be positive, got {spec.duration}")
    store = snake_typestore()
    b = _Builder(store, spec)
    events: list[tuple[float, str]] = []
    for topic, rate in spec.rates.items():
        if topic in spec.omit:
            continue
        n = math.floor(spec.duration * rate + 1e-9) + 1
        events += [(k / rate, topic) for k in range(n)]
    events.sort()
    writer = Writer(bag_dir, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    for key, value in spec.custom_data.items():
        writer.set_custom_data(key, value)
    with writer:
        conns = {
            topic: writer.add_connection(topic, typ, typestore=store)
            for topic, typ in TYPES.items()
            if topic not in spec.omit
        }
        if "/terrain" in conns:
            writer.write(conns["/terrain"], 0, store.serialize_cdr(b.terrain(), TYPES["/terrain"]))
        for t, topic in events:
            msg = b.build(topic, t)
            writer.write(conns[topic], round(t * 1e9), store.serialize_cdr(msg, TYPES[topic]))


def write_trial(out: Path, spec: SyntheticTrial) -> Path:
    """Write ``out/<trial_id>/{bag/, result.json}`` and return the trial directory."""
    directory = Path(out) / trial_id(spec)
    directory.mkdir(parents=True, exist_ok=False)
    write_bag(directory / "bag", spec)
    if spec.write_result:
        result = {
            "schema": 1,
            "trial_id": trial_id(spec),
            "controller": spec.controller,
            "case": spec.case,
            "seed": spec.seed,
            "hardware": "sim",
            "outcome": spec.outcome,
            "reason": "synthetic",
            "duration": spec.duration,
            "distance": 0.0,
            "stalls": spec.stalls,
            "started_at": "2026-01-01T00:00:00Z",
            "config_digest": "synthetic",
            "software_version": "0.1.0",
            "bag": "bag",
        }
        (directory / "result.json").write_text(json.dumps(result, indent=1), encoding="utf-8")
    return directory


def tent_terrain(height: float = 0.12, length: float = 0.49) -> tuple[FloatArray, FloatArray]:
    """Flat ground with a triangular bump from x = 0 to ``length``: an uphill then a downhill (beta < 0)."""
    return np.array([-2.0, 0.0, length / 2, length, 3.0]), np.array([0.0, 0.0, height, 0.0, 0.0])


def demo_trial(
    controller: str = "P+HC", case: str = "i", seed: int = 0, duration: float = 4.0, **overrides: Any
) -> SyntheticTrial:
    """A trial with every figure's ingredients: the body draped over a bump, moving then stuck, wheels
    losing and regaining contact, joint torques of both signs. Values vary with ``seed``; not physics."""
    rng = np.random.default_rng(seed)
    tx, tz = tent_terrain()
    radius = 0.0435
    spacing = 0.1
    phase = rng.uniform(0, 2 * np.pi, N_WHEELS)
    gain = 1.0 + 0.2 * rng.standard_normal()
    stop = duration * rng.uniform(0.4, 0.7)

    def head_x(t: float) -> float:
        # 10 mm/s forward until ``stop``, then stuck
        return 0.75 + 0.01 * min(t, stop)

    def wheels(t: float) -> tuple[FloatArray, FloatArray]:
        x: FloatArray = head_x(t) - spacing * np.arange(N_WHEELS + 1, dtype=float)
        z: FloatArray = (
            np.interp(x, tx, tz) + radius + 0.002 * (1 + np.sin(3 * t + phase[np.arange(N_WHEELS + 1) % N_WHEELS]))
        )
        return x, z

    def pitch(t: float) -> FloatArray:
        x, z = wheels(t)
        phi = np.empty(N_LINKS)
        phi[:N_WHEELS] = np.arctan2(z[:-1] - z[1:], x[:-1] - x[1:])
        phi[N_WHEELS] = phi[N_WHEELS - 1]
        return phi

    def force(t: float) -> FloatArray:
        return np.maximum(0.0, gain * (2.0 + 4.0 * np.sin(1.7 * t + phase)))

    def current(t: float) -> FloatArray:
        j = np.arange(N_PITCH)
        return gain * (0.1 + 0.35 * np.sin(2.1 * t + phase[j] + j))

    def voltage(t: float) -> FloatArray:
        # read on some cycles only, like the bus node's slow registers
        return np.full(N_PITCH, 13.8 if int(t * 31) % 3 == 0 else np.nan)

    fields_: dict[str, Any] = {
        "duration": duration,
        "controller": controller,
        "case": case,
        "seed": seed,
        "outcome": "success" if rng.uniform() < 0.6 else "failure",
        "wheels": wheels,
        "pitch": pitch,
        "force": force,
        "current": current,
        "voltage": voltage,
        "position": lambda t: np.zeros(N_PITCH),
        "terrain": (tx, tz),
    }
    fields_.update(overrides)
    return SyntheticTrial(**fields_)
