"""The end rules of a trial (S2.3), ROS-free: fed the robot's state each tick, they say when and why it ends."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from snake_core import shape
from snake_core.config.robot import RobotConfig
from snake_core.config.trial import TrialConfig
from snake_core.kinematics import chain_points
from snake_core.signals import HW_ERROR_OVERLOAD
from snake_core.terrain import Terrain

FloatArray = NDArray[np.float64]

SUCCESS = "success"
FAILURE = "failure"
ABORTED = "aborted"

# Rule names as written into result.json and TrialStatus.reason
RULE_TRAVERSED = "traversed the trackway"
RULE_BACKWARD = "moved backward and left the main bump"
RULE_FINISHED = "propagation finished without traversing"
RULE_FLIP = "shape risks flipping over"
RULE_COLLISION = "shape risks self-collision"
RULE_STALL = "no progress after a motor stall"
RULE_STUCK = "stuck after periodic motion"
RULE_TIMEOUT = "maximum trial duration reached"

# A wheel counts as touching a bump when its centre is this close to the surface beyond its radius.
CONTACT_TOLERANCE = 0.005  # m
# A joint swing smaller than this is noise, not a cycle of periodic motion.
PERIODIC_AMPLITUDE = math.radians(2.0)


@dataclass(frozen=True)
class Snapshot:
    """What the supervisor knows at one tick. Positions are None without tracking (the real robot)."""

    t: float
    joint_angles: FloatArray  # rad, pitch joints 1..10
    hardware_error: FloatArray | NDArray[np.uint8] | NDArray[np.int64]  # per pitch joint, addr 70 bits
    controller_finished: bool = False
    link_pitches: FloatArray | None = None  # rad, links 0..10
    wheel_x: FloatArray | None = None  # m, wheels 1..10
    wheel_z: FloatArray | None = None


@dataclass(frozen=True)
class Ending:
    """Why a trial ended."""

    outcome: str
    reason: str
    t: float


@dataclass
class _Window:
    """Samples of the last ``span`` seconds."""

    span: float
    items: deque[tuple[float, FloatArray]] = field(default_factory=deque)

    def add(self, t: float, value: FloatArray) -> None:
        self.items.append((t, value))
        # keep one sample at least ``span`` old, so a full window is recognisable
        while len(self.items) > 1 and t - self.items[1][0] >= self.span:
            self.items.popleft()

    def covers(self, t: float) -> bool:
        return bool(self.items) and t - self.items[0][0] >= self.span


class TrialRules:
    """S2.3's end rules. ``update`` returns an Ending once, then keeps returning it."""

    def __init__(self, trial: TrialConfig, robot: RobotConfig, terrain: Terrain):
        self.trial = trial
        self.robot = robot
        self.terrain = terrain
        self.controlled = robot.controlled_joints
        self.t0: float | None = None
        self.x0: float | None = None
        self.ending: Ending | None = None
        self.stalls = 0
        self._stalled_since: float | None = None
        self._progress_at_stall = 0.0
        self._overloaded = np.zeros(robot.n_pitch, dtype=bool)
        self._head = _Window(trial.stuck_time)
        self._joints = _Window(trial.stuck_time)
        self.distance = 0.0
        self.best_x = -math.inf

    def start(self, t: float, wheel_x: FloatArray | None) -> None:
        """The controller starts now; distances are measured from the head wheel's x here."""
        self.t0 = t
        self.x0 = float(wheel_x[0]) if wheel_x is not None else None
        self.best_x = self.x0 if self.x0 is not None else -math.inf

    def elapsed(self, t: float) -> float:
        return 0.0 if self.t0 is None else t - self.t0

    def abort(self, t: float, reason: str) -> Ending:
        """End from outside the rules: Ctrl-C, a crashed node, an operator."""
        if self.ending is None:
            self.ending = Ending(ABORTED, reason, t)
        return self.ending

    def update(self, s: Snapshot) -> Ending | None:
        if self.ending is not None:
            return self.ending
        if self.t0 is None:
            self.start(s.t, s.wheel_x)
        self.ending = self._check(s)
        return self.ending

    def _count_stalls(self, s: Snapshot) -> bool:
        overloaded = (np.asarray(s.hardware_error, dtype=np.int64)[: self.robot.n_pitch] & HW_ERROR_OVERLOAD) != 0
        new = overloaded & ~self._overloaded
        self._overloaded = overloaded
        if new.any():
            self.stalls += int(new.sum())
            if self._stalled_since is None:
                self._stalled_since = s.t
                self._progress_at_stall = self.best_x
        return bool(overloaded.any())

    def _check(self, s: Snapshot) -> Ending | None:
        t = s.t
        stalled_now = self._count_stalls(s)
        if s.wheel_x is not None and self.x0 is not None:
            head = float(s.wheel_x[0])
            self.distance = head - self.x0
            self.best_x = max(self.best_x, head)
        points = self._points(s)
        if s.wheel_x is not None and self.x0 is not None and points is not None:
            r = self.robot.wheels.radius
            if shape.traversed(shape.rear_support(points), self.terrain.finish_x):
                return Ending(SUCCESS, RULE_TRAVERSED, t)
            if self.distance < -self.trial.stuck_distance and not self._on_main_bump(s):
                return Ending(FAILURE, RULE_BACKWARD, t)
            # physical flip (snake_core.shape.flips_over): the CoM beyond the wheels resting on the terrain
            wheels = points[: self.robot.n_links]
            near = self.terrain.closest(wheels[:, 0], wheels[:, 1])
            support = wheels[near.distance - r < CONTACT_TOLERANCE, 0]
            com = shape.centre_of_mass(points, self.robot.links.mass)
            if shape.flips_over(float(com[0]), support):
                return Ending(FAILURE, f"{RULE_FLIP} (centre of mass at x = {com[0]:.3f} m beyond the supports)", t)
        if points is not None:
            hits = shape.self_collisions(points, self.robot.links.height, self.robot.wheels.radius)
            if hits:
                return Ending(FAILURE, f"{RULE_COLLISION} ({hits[0][0]} meets {hits[0][1]})", t)
        theta = np.asarray(s.joint_angles[: self.controlled], dtype=float)
        if s.controller_finished:
            return Ending(FAILURE, RULE_FINISHED, t)
        if self._stalled_since is not None:
            if self.best_x > self._progress_at_stall + self.trial.stuck_distance:
                self._stalled_since = None if not stalled_now else t
                self._progress_at_stall = self.best_x
            elif t - self._stalled_since >= self.trial.stall_wait:
                return Ending(FAILURE, RULE_STALL, t)
        if s.wheel_x is not None:
            self._head.add(t, np.array([float(s.wheel_x[0])]))
            self._joints.add(t, theta)
            if self._head.covers(t) and self._stuck() and self._periodic_cycles() >= self.trial.periodic_cycles:
                return Ending(FAILURE, RULE_STUCK, t)
        if self.elapsed(t) >= self.trial.max_duration:
            return Ending(FAILURE, RULE_TIMEOUT, t)
        return None

    def _points(self, s: Snapshot) -> FloatArray | None:
        """The chain P_0..P_11: from the tracked wheels where there is tracking, else from the IMU pitches."""
        lengths = self.robot.links.length
        if s.wheel_x is not None and s.wheel_z is not None:
            return shape.points_from_wheels(s.wheel_x, s.wheel_z, s.joint_angles, lengths)
        if s.link_pitches is not None:
            return chain_points((0.0, 0.0), np.asarray(s.link_pitches, dtype=float), lengths)
        return None

    def _on_main_bump(self, s: Snapshot) -> bool:
        assert s.wheel_x is not None and s.wheel_z is not None
        bump = self.terrain.main_bump
        inside = (s.wheel_x >= bump.x0) & (s.wheel_x <= bump.x1)
        if not inside.any():
            return False
        closest = self.terrain.closest(s.wheel_x[inside], s.wheel_z[inside])
        return bool(np.any(closest.distance - self.robot.wheels.radius < CONTACT_TOLERANCE))

    def _stuck(self) -> bool:
        heads = np.array([v[0] for _, v in self._head.items])
        return float(heads.max() - heads.min()) < self.trial.stuck_distance

    def _periodic_cycles(self) -> float:
        """Full oscillation cycles of the most oscillating controlled joint over the window."""
        angles = np.stack([v for _, v in self._joints.items])
        swing = angles - angles.mean(axis=0)
        best = 0.0
        for j in range(angles.shape[1]):
            if np.ptp(angles[:, j]) < 2 * PERIODIC_AMPLITUDE:
                continue
            signs = np.sign(swing[:, j][np.abs(swing[:, j]) > PERIODIC_AMPLITUDE / 2])
            crossings = int(np.count_nonzero(np.diff(signs)))
            best = max(best, crossings / 2.0)
        return best
