"""Per-trial performance metrics of S3.1 and S4.1-S4.2 from the frames of one bag."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from snake_analysis.bag import BagData
from snake_analysis.forces import ReactionForces
from snake_analysis.timeline import Frames
from snake_core.config import SnakeConfig
from snake_core.profile import Profile

FloatArray = NDArray[np.float64]

N_CONTROLLED = 9  # joints 1..9 bend; joint 10 lifts the active wheel and is left out of S3.1.3-S3.1.4
OVERLOAD_BIT = 1 << 5  # Hardware Error Status (addr 70) bit 5


class MetricsError(Exception):
    """A metric was asked of frames that cannot hold it."""


@dataclass(frozen=True)
class Constants:
    """The robot constants the metrics need, in SI, taken from a config (see docs/analysis.md, "Provenance").

    There are no defaults: every number comes from the config the trial was recorded with (the bag's
    provenance), or from the shipped config for a bag recorded before provenance existed.
    """

    wheel_radius: float  # m, robot.wheels.diameter / 2
    friction: float  # robot.wheels.friction
    torque_constant: float  # N*m/A, motors.torque_constant (k_tau)
    supply_voltage: float  # V, motors.supply_voltage
    link_length: float  # m, median of links 0..9
    link_mass: float  # kg, median of links 0..9
    imu_offset: float  # rad, robot.imu.offset (phi_offset, S1.2)

    @staticmethod
    def of(cfg: SnakeConfig) -> Constants:
        """The constants of one loaded config."""
        return Constants(
            wheel_radius=cfg.robot.wheels.radius,
            friction=cfg.robot.wheels.friction,
            torque_constant=cfg.motors.torque_constant,
            supply_voltage=cfg.motors.supply_voltage,
            link_length=float(np.median(cfg.robot.links.length[:10])),
            link_mass=float(np.median(cfg.robot.links.mass[:10])),
            imu_offset=cfg.robot.imu.offset,
        )

    @staticmethod
    def from_config() -> Constants:
        """The shipped config's constants (for bags without provenance)."""
        from snake_core.config import load_config

        return Constants.of(load_config())


@dataclass(frozen=True)
class Performance:
    """The bag-derived metrics of one trial; NaN where the bag lacks what a metric needs."""

    clearance: float  # m, S3.1.2
    max_torque: float  # N*m, S3.1.3, largest |k_tau I| over joints 1..9
    max_total_current: float  # A, S3.1.4, largest sum of |I| over joints 1..9
    propulsion: float  # N, S4.1, mean over frames of the sum of F_r,x over wheels
    energy: float  # J, S4.2, sum of |I| V dt over pitch motors 1..10
    stall_events: int  # rising edges of the overload bit in /motor_states
    frames: int
    span: float  # s, analysed duration
    notes: tuple[str, ...]


def clearance(
    frames: Frames, profile: Profile | None, wheel_radius: float, distance: FloatArray | None = None
) -> float:
    """S3.1.2: closest distance of each wheel centre to the profile minus the radius, over wheels and frames.

    ``distance``: the wheel centres' distances to this profile when already known (the reaction-force
    reconstruction finds them), so the closest points are not searched twice.
    """
    if profile is None or not frames.has.get("tracking"):
        return float("nan")
    if distance is None:
        distance = profile.closest(frames.wheel_x, frames.wheel_z).distance
    d = distance - wheel_radius
    return float(np.nanmean(d)) if np.isfinite(d).any() else float("nan")


def max_torque(frames: Frames, torque_constant: float) -> float:
    """S3.1.3: magnitude of the largest joint torque of joints 1..9 in any frame."""
    i = np.abs(frames.current[:, :N_CONTROLLED])
    return float(torque_constant * np.nanmax(i)) if np.isfinite(i).any() else float("nan")


def max_total_current(frames: Frames) -> float:
    """S3.1.4: per frame the sum of |I| over joints 1..9, then the largest over frames."""
    i = np.abs(frames.current[:, :N_CONTROLLED])
    if not np.isfinite(i).any():
        return float("nan")
    return float(np.max(np.nansum(i, axis=1)))


def energy(frames: Frames, supply_voltage: float) -> float:
    """S4.2: |I| V dt summed over every pitch motor and frame; V is the supply voltage where not read."""
    i = np.abs(frames.current)
    if not np.isfinite(i).any():
        return float("nan")
    v = np.where(np.isfinite(frames.voltage), frames.voltage, supply_voltage)
    return float(np.nansum(i * v) * frames.dt)


def propulsion(rf: ReactionForces | None) -> float:
    """S4.1: the sum of the +x reaction components over wheels, averaged over frames."""
    if rf is None or not np.isfinite(rf.fx).any():
        return float("nan")
    return float(np.mean(np.nansum(rf.fx, axis=1)))


def stall_events(bag: BagData) -> int:
    """Overload trips in the bag: each servo's overload bit going from clear to set."""
    if bag.motors is None:
        return 0
    bit = (bag.motors.hardware_error & OVERLOAD_BIT) != 0
    rising = bit[1:] & ~bit[:-1]
    return int(rising.sum() + bit[0].sum())


def performance(
    bag: BagData, frames: Frames, profile: Profile | None, rf: ReactionForces | None, k: Constants
) -> Performance:
    """Every bag-derived metric of one trial, with a note for each that could not be computed."""
    notes = list(bag.notes)
    if not frames.has.get("tracking"):
        notes.append("no /wheel_tracking: clearance and propulsion need kinematics and are NaN")
    elif profile is None:
        notes.append("no terrain profile: clearance and propulsion are NaN")
    if not frames.has.get("motors"):
        notes.append("no /motor_states: torque, current and energy are NaN")
    if not frames.has.get("forces"):
        notes.append("no /contact_forces: reaction forces and propulsion are NaN")
    return Performance(
        clearance=clearance(frames, profile, k.wheel_radius, rf.distance if rf is not None else None),
        max_torque=max_torque(frames, k.torque_constant),
        max_total_current=max_total_current(frames),
        propulsion=propulsion(rf),
        energy=energy(frames, k.supply_voltage),
        stall_events=stall_events(bag),
        frames=frames.n,
        span=float(frames.t[-1] - frames.t[0]) if frames.n else 0.0,
        notes=tuple(notes),
    )
