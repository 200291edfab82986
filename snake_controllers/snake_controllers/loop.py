"""The controller's tick, ROS-free: start, stop, hold on stale sensors, fault on a plugin error, report its state.

ros2_control's controller update() role. The controller node feeds it the sensor topics and publishes
what each tick returns; the in-process runner feeds it the twin's readings and records the same, so
/controller_status means one thing in both (docs/controllers.md).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from snake_controllers.base import Command, Controller
from snake_controllers.observation import CONTACT, IMU, MOTORS, Observation, ObservationBuilder
from snake_core.config import SnakeConfig
from snake_core.signals import MODE_CURRENT, MODE_POSITION

_SENSOR_NAMES = {MOTORS: "motor states", CONTACT: "contact forces", IMU: "IMU"}


def position_hold(last: Command, theta: np.ndarray) -> Command:
    """What holding repeats: ``last`` with every current-mode joint in position hold at its latest angle.

    Holding never means keeping a current (docs/safety.md): a joint that pushed with a current goal holds
    its angle instead; position goals stay as they were.
    """
    current = last.mode == MODE_CURRENT
    if not current.any():
        return last
    mode = last.mode.copy()
    goal = last.goal.copy()
    n = min(len(theta), len(goal))
    pitch = np.zeros(len(goal), dtype=bool)
    pitch[:n] = np.isfinite(theta[:n])
    swap = current & pitch
    mode[swap] = MODE_POSITION
    goal[:n][swap[:n]] = theta[:n][swap[:n]]
    # a current-mode joint with no angle known yet: zero current is the only hold left
    goal[current & ~pitch] = 0.0
    return Command(name=last.name, mode=mode, goal=goal)


class ControllerState(IntEnum):
    """ControllerStatus.STATE_* (snake_msgs), mirrored ROS-free (a test checks they agree)."""

    WAITING = 0
    RUNNING = 1
    HOLDING = 2
    FINISHED = 3
    FAULT = 4


@dataclass(frozen=True)
class Tick:
    """What one tick decided: the command to send (None: nothing to hold yet) and the status to report."""

    t: float
    state: ControllerState
    reason: str
    command: Command | None
    elapsed: float  # s of controller time since the start (holding excluded)
    ticks: int
    compute_time: float  # s, wall time of the last update()
    motor_state_age: float  # s; -1 never received
    contact_age: float
    imu_age: float
    values: dict[str, float] = field(default_factory=dict)


def _age(obs: Observation, sensor: str) -> float:
    age = obs.age(sensor)
    return float(age) if np.isfinite(age) else -1.0  # -1: never received


class ControllerLoop:
    """One controller plugin between its sensors and its commands; the caller owns time."""

    def __init__(self, name: str, controller: Controller, config: SnakeConfig, autostart: bool = False) -> None:
        self.name = name
        self.controller = controller
        self.autostart = autostart
        self.stale_after = config.controllers.stale_after
        self.builder = ObservationBuilder(config.robot, config.motors)
        self.running = False
        self.stopped = False
        self.fault = ""
        self.last: Command | None = None  # last safe command: what a hold repeats
        self.ticks = 0
        self.compute_time = 0.0
        self._offset = 0.0  # s of holding, taken out of controller time so Eq. 1-3 resume without a jump
        self._prev_t: float | None = None
        self._t0 = 0.0

    def start(self, t: float) -> tuple[bool, str]:
        """Start from the present joint angles; (False, why) when the motor states are missing or old."""
        obs = self.builder.observation(t)
        if not self.builder.has_motors:
            return False, "no motor states received for every pitch joint yet"
        if obs.age(MOTORS) > self.stale_after:
            return False, f"motor states are {obs.age(MOTORS):.3f} s old (limit {self.stale_after:g} s)"
        try:
            self.controller.reset(t, obs.theta)
        except Exception as exc:
            return False, f"reset failed: {exc}"
        self.last = self.controller.hold_command(obs.theta)
        self.running, self.stopped, self.fault = True, False, ""
        self._offset, self._t0, self.ticks = 0.0, t, 0
        return True, f"started {self.name} at t = {t:.3f} s from the present joint angles"

    def stop(self) -> str:
        was = self.running
        self.running, self.stopped = False, True
        return "stopped; position hold (current-mode joints at their latest angle)" if was else "was not running"

    def _stale(self, obs: Observation) -> str:
        for sensor in sorted(self.controller.sensors):
            age = obs.age(sensor)
            if age > self.stale_after:
                what = _SENSOR_NAMES.get(sensor, sensor)
                if not np.isfinite(age):
                    return f"no {what} received"
                return f"{what} {age:.3f} s old (limit {self.stale_after:g} s)"
        return ""

    def tick(self, t: float) -> Tick:
        dt = 0.0 if self._prev_t is None else t - self._prev_t
        self._prev_t = t
        if self.autostart and not self.running and not self.stopped and not self.fault and self.last is None:
            self.start(t)
        obs = self.builder.observation(t)
        values: dict[str, float] = {}
        command = self.last
        if self.fault:
            state, reason = ControllerState.FAULT, self.fault
            command = self._hold(obs)
        elif self.stopped and self.last is not None:
            state, reason = ControllerState.HOLDING, "stopped by /controller/stop"
            command = self._hold(obs)
        elif not self.running:
            state = ControllerState.WAITING
            reason = "waiting for motor states" if not self.builder.has_motors else "not started (/controller/start)"
        else:
            reason = self._stale(obs)
            if reason:
                state = ControllerState.HOLDING
                command = self._hold(obs)
                self._offset += dt
            else:
                state, reason, command, values = self._update(t - self._offset, obs)
        return Tick(
            t=t,
            state=state,
            reason=reason,
            command=command,
            elapsed=(t - self._t0 - self._offset) if self.last is not None else 0.0,
            ticks=self.ticks,
            compute_time=self.compute_time,
            motor_state_age=_age(obs, MOTORS),
            contact_age=_age(obs, CONTACT),
            imu_age=_age(obs, IMU),
            values=values,
        )

    def _hold(self, obs: Observation) -> Command | None:
        """The last command made a hold: current-mode joints go to position hold at their latest angle."""
        if self.last is None:
            return None
        self.last = position_hold(self.last, np.asarray(obs.theta, dtype=float))
        return self.last

    def _update(self, t_ctrl: float, obs: Observation) -> tuple[ControllerState, str, Command | None, dict[str, float]]:
        start = time.perf_counter()
        try:
            command = self.controller.update(t_ctrl, obs)
            command.to_joint_command(t_ctrl).check()
        except Exception as exc:  # any plugin failure must leave the motors holding, and say why
            self.compute_time = time.perf_counter() - start
            self.fault = f"{self.name} raised {type(exc).__name__}: {exc}"
            self.running = False
            return ControllerState.FAULT, self.fault, self.last, {}
        self.compute_time = time.perf_counter() - start
        self.ticks += 1
        self.last = command
        if self.controller.finished:
            return ControllerState.FINISHED, "propagation finished", command, dict(command.values)
        return ControllerState.RUNNING, "", command, dict(command.values)
