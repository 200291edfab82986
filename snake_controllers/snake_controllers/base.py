"""The controller interface every plugin implements, and the command it returns (Section 2.2)."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from snake_controllers.observation import CONTACT, IMU, MOTORS, Observation
from snake_core.config import SnakeConfig
from snake_core.config.hardware import MotorsConfig
from snake_core.config.robot import N_PITCH, RobotConfig
from snake_core.signals import MODE_CURRENT, MODE_POSITION, JointCommand

FloatArray = NDArray[np.float64]
UInt8Array = NDArray[np.uint8]

YAW_NAMES = tuple(f"yaw_{j}" for j in range(1, N_PITCH))

# Adjacent joints closer than this have nothing left to propagate (the trial ends rule of S2.3:
# "stopped bending after a controller finished propagation all the way through the body").
SETTLED_BEND = math.radians(2.0)


def shape_settled(theta: FloatArray | Sequence[float], tolerance: float = SETTLED_BEND) -> bool:
    """No joint differs from the one in front of it by more than ``tolerance``: Eq. 1/4 and the backbone
    carry such a shape into itself, so the body has stopped bending."""
    th = np.asarray(theta, dtype=float)
    return th.size < 2 or bool(np.max(np.abs(np.diff(th))) <= tolerance)


class ControllerError(Exception):
    """A controller was used before reset, given a malformed input, or produced a non-finite goal."""


@dataclass(frozen=True)
class Goals:
    """What a controller decides for the controlled pitch joints 1..n: one mode and one goal each."""

    mode: int  # MODE_POSITION (rad) or MODE_CURRENT (A)
    goal: FloatArray


@dataclass(frozen=True)
class Command:
    """Goals for every joint the controller owns: pitch 1..10 then yaw 1..9, within config limits."""

    name: tuple[str, ...]
    mode: UInt8Array
    goal: FloatArray
    values: Mapping[str, float] = field(default_factory=dict)  # controller figures for the status

    def goal_of(self, name: str) -> float:
        return float(self.goal[self.name.index(name)])

    def mode_of(self, name: str) -> int:
        return int(self.mode[self.name.index(name)])

    def to_joint_command(self, stamp: float) -> JointCommand:
        """The snake_core.signals record the twin and the bus node accept (snake_msgs/MotorCommand)."""
        return JointCommand(stamp=stamp, name=self.name, mode=self.mode.copy(), goal=self.goal.copy())


class Controller(ABC):
    """Configure from validated Params, ``reset`` from the recorded initial shape, then ``update`` at 100 Hz.

    Subclasses implement ``on_reset`` and ``compute`` for the controlled joints 1..n
    (``robot.controlled_joints``). The base class holds joint 10 (the active-wheel lift) at its
    recorded angle, holds the yaw joints straight in position mode, and clamps every goal to the joint
    and current limits of config, so no plugin can command outside them.
    """

    description: ClassVar[str] = ""
    Params: ClassVar[type[Any]]
    # the sensor groups whose staleness must stop this controller (the node holds when one is too old)
    sensors: ClassVar[frozenset[str]] = frozenset({MOTORS, CONTACT, IMU})

    def __init__(self, params: Any, robot: RobotConfig, motors: MotorsConfig) -> None:
        self.params = params
        self.robot = robot
        self.motors = motors
        self.n = robot.controlled_joints
        self._lower = np.asarray(robot.joint_limits.lower, dtype=float)
        self._upper = np.asarray(robot.joint_limits.upper, dtype=float)
        self._hold = np.zeros(N_PITCH)
        self._names = (*robot.pitch_names, *YAW_NAMES)
        self.t0 = math.nan
        self.last_t = math.nan
        self._finished = False
        self.configure()

    def configure(self) -> None:  # noqa: B027 - an optional hook, most controllers need none
        """Derive working constants from ``self.params``; called once from the constructor."""

    @property
    def started(self) -> bool:
        return math.isfinite(self.t0)

    @property
    def finished(self) -> bool:
        """The propagation has finished: the initial shape has travelled down the body."""
        return self._finished

    def reset(self, t0: float, initial_angles: Sequence[float] | FloatArray) -> None:
        """Start at time ``t0`` from pitch joint angles 1..10 (the recorded initial shape)."""
        theta = np.asarray(initial_angles, dtype=float)
        if theta.shape != (N_PITCH,) or not np.all(np.isfinite(theta)):
            raise ControllerError(f"initial angles must be {N_PITCH} finite numbers (pitch 1..10), got {theta!r}")
        self._hold = np.clip(theta, self._lower, self._upper)
        self.t0 = float(t0)
        self.last_t = float(t0)
        self._finished = False
        self.on_reset(float(t0), theta.copy())

    @abstractmethod
    def on_reset(self, t0: float, theta: FloatArray) -> None:
        """Initialise the controller state from pitch joint angles 1..10 at ``t0``."""

    @abstractmethod
    def compute(self, t: float, dt: float, obs: Observation) -> Goals:
        """Goals of joints 1..n at time ``t``, ``dt`` after the previous update."""

    def status_values(self) -> dict[str, float]:
        """Controller figures for /controller_status (e.g. the period index n)."""
        return {}

    def update(self, t: float, obs: Observation) -> Command:
        """One control tick: the full, limit-clamped command at time ``t``."""
        if not self.started:
            raise ControllerError("update() before reset(): call reset(t0, initial_angles) first")
        dt = max(0.0, t - self.last_t)
        goals = self.compute(t, dt, obs)
        self.last_t = max(self.last_t, t)
        g = np.asarray(goals.goal, dtype=float)
        if g.shape != (self.n,):
            raise ControllerError(f"{type(self).__name__} returned {g.shape} goals; expected ({self.n},)")
        bad = np.flatnonzero(~np.isfinite(g))
        if bad.size:
            raise ControllerError(f"{type(self).__name__} gave a non-finite goal for pitch_{bad[0] + 1}: {g[bad[0]]}")
        pitch_goal = self._hold.copy()
        pitch_mode = np.full(N_PITCH, MODE_POSITION, dtype=np.uint8)
        if goals.mode == MODE_POSITION:
            pitch_goal[: self.n] = np.clip(g, self._lower[: self.n], self._upper[: self.n])
        elif goals.mode == MODE_CURRENT:
            limit = self.motors.current_limit
            pitch_goal[: self.n] = np.clip(g, -limit, limit)
            pitch_mode[: self.n] = MODE_CURRENT
        else:
            raise ControllerError(f"{type(self).__name__} asked for mode {goals.mode}; only position or current")
        return Command(
            name=self._names,
            mode=np.concatenate([pitch_mode, np.full(len(YAW_NAMES), MODE_POSITION, dtype=np.uint8)]),
            goal=np.concatenate([pitch_goal, np.zeros(len(YAW_NAMES))]),
            values=self.status_values(),
        )

    def hold_command(self, angles: Sequence[float] | FloatArray) -> Command:
        """Position goals holding pitch joints at ``angles`` (clamped) and the yaw joints straight."""
        theta = np.clip(np.asarray(angles, dtype=float), self._lower, self._upper)
        return Command(
            name=self._names,
            mode=np.full(len(self._names), MODE_POSITION, dtype=np.uint8),
            goal=np.concatenate([theta, np.zeros(len(YAW_NAMES))]),
        )


def build_controller(name: str, config: SnakeConfig) -> Controller:
    """The registered controller ``name`` with its validated ``controllers.params.<name>`` from config."""
    from snake_controllers import registry

    cls = registry.load(name)
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise registry.RegistryError(f"controller {name!r} is {cls!r}, not a snake_controllers.base.Controller")
    params = registry.params_for(config, name)
    controller: Controller = cls(params, config.robot, config.motors)
    return controller
