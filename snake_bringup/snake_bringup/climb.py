"""The pre-trial climb of S2.2 as a ROS-free sequence: active wheel, torque pattern propagated link by link.

Each tick it takes the joint angles and wheel forces and returns which pitch joints must have torque,
the goals for the joints that do, and the active wheel's speed. The node applies torque changes with
/motors/set_torque and goals on /motor_commands; the operator's trigger stands in for the FSR.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from snake_core.config.robot import RobotConfig
from snake_core.config.trial import TrialConfig
from snake_core.signals import MODE_POSITION, MODE_VELOCITY, JointCommand

FloatArray = NDArray[np.float64]

# Joint 10 counts as at its lift angle within this.
LIFT_TOLERANCE = math.radians(3.0)
LIFT_TIMEOUT = 3.0  # s
# The wheel at the bump joint carries weight on the ground until the joint pitched up behind the bump
# lifts it; its push counts once it has hung unloaded for ARM_TIME since the last propagation, and has
# then pressed for PUSH_TIME (a bounce when the torques change is neither).
ARM_TIME = 0.3  # s
PUSH_TIME = 0.1  # s


class ClimbError(Exception):
    """The climb could not finish."""


class Phase(Enum):
    PUSHING = "pushing"  # the active wheel drives, the pattern propagates link by link
    LIFTING = "lifting"  # the active wheel stops and is lifted by joint 10
    SETTLING = "settling"  # torques off, the body settles onto the terrain
    DONE = "done"  # the initial shape is recorded, torques are back on


@dataclass
class ClimbOutput:
    """What the hardware should do this tick."""

    torque: NDArray[np.bool_]  # per pitch joint 1..10
    command: JointCommand
    phase: Phase
    message: str = ""


@dataclass
class ClimbSequence:
    """S2.2: push with the active wheel, pitch the joint at the bump up, conform the joints ahead of it."""

    robot: RobotConfig
    trial: TrialConfig
    bump_joint: int = 1  # the joint closest to the bump, pitched up to climb it
    phase: Phase = Phase.PUSHING
    initial_shape: FloatArray | None = None
    propagations: int = 0
    _t_phase: float | None = None
    _t_start: float | None = None
    _t_moved: float | None = None  # the start, or the last propagation
    _armed: bool = False
    _since: float | None = None  # when the trigger wheel last changed between loaded and unloaded
    _loaded: bool | None = None
    log: list[str] = field(default_factory=list)

    @property
    def n(self) -> int:
        return self.robot.n_pitch

    def trigger(self, t: float) -> None:
        """The operator's fallback for the FSR trigger: propagate the pattern by one link now."""
        if self.phase is Phase.PUSHING:
            self._propagate(t, "operator trigger")

    def _propagate(self, t: float, why: str) -> None:
        self.propagations += 1
        self._t_moved = t
        self._armed = False
        self._loaded = None
        last_joint = self.trial.climb_last_wheel - 1  # wheel k sits at joint k-1
        if self.bump_joint >= last_joint:
            self.phase = Phase.LIFTING
            self._t_phase = t
            self.log.append(
                f"{t:.2f} s: wheel {self.trial.climb_last_wheel} on the bump ({why}); lifting the active wheel"
            )
            return
        self.bump_joint += 1
        self.log.append(f"{t:.2f} s: pattern propagated to joint {self.bump_joint} ({why})")

    def update(self, t: float, joint_angles: FloatArray, wheel_forces: FloatArray) -> ClimbOutput:
        if self._t_start is None:
            self._t_start = self._t_moved = t
        if t - self._t_start > self.trial.climb_timeout and self.phase is not Phase.DONE:
            raise ClimbError(
                f"climb not finished after {self.trial.climb_timeout:.0f} s (phase {self.phase.value}, joint {self.bump_joint})"
            )
        if self.phase is Phase.PUSHING:
            # the wheel at the bump joint (wheel bump_joint + 1) pushing against the bump triggers propagation
            wheel = self.bump_joint + 1
            pushing = bool(wheel_forces[wheel - 1] > self.trial.climb_contact_force)
            if pushing != self._loaded:
                self._loaded, self._since = pushing, t
            assert self._since is not None
            held = t - self._since
            if not pushing and held >= ARM_TIME:
                self._armed = True
            elif pushing and self._armed and held >= PUSH_TIME:
                self._propagate(t, f"wheel {wheel} pushing the bump")
            assert self._t_moved is not None
            if self.phase is Phase.PUSHING and t - self._t_moved > self.trial.climb_stall_time:
                # the body is wedged (seen once through ROS: wheel 4 hung in the air for 180 s); the
                # operator may trigger the propagation by hand (/climb/trigger_propagation) in a new trial
                raise ClimbError(
                    f"climb stalled at joint {self.bump_joint}: wheel {wheel} has not pushed the bump for "
                    f"{t - self._t_moved:.0f} s (now {float(wheel_forces[wheel - 1]):.2f} N, needs more than "
                    f"{self.trial.climb_contact_force:g} N)"
                )
        if self.phase is Phase.LIFTING:
            lifted = abs(joint_angles[self.n - 1] - self.robot.active_wheel.lift_angle) < LIFT_TOLERANCE
            assert self._t_phase is not None
            if lifted or t - self._t_phase > LIFT_TIMEOUT:
                self.phase = Phase.SETTLING
                self._t_phase = t
        if self.phase is Phase.SETTLING:
            assert self._t_phase is not None
            if t - self._t_phase >= self.trial.settle_time:
                self.initial_shape = np.array(joint_angles, dtype=float)
                self.phase = Phase.DONE
                self.log.append(f"{t:.2f} s: initial shape recorded")
        return self._output(t, joint_angles)

    def _output(self, t: float, joint_angles: FloatArray) -> ClimbOutput:
        n = self.n
        torque = np.ones(n, dtype=bool)
        goals = np.zeros(n)
        lift = self.robot.active_wheel.lift_angle
        wheel_speed = 0.0
        if self.phase is Phase.PUSHING:
            c = self.bump_joint
            torque[: c - 1] = False  # joints ahead of the bump joint conform passively
            goals[c - 1] = self.trial.climb_pitch
            goals[n - 1] = self.robot.active_wheel.push_angle
            goals[: c - 1] = joint_angles[: c - 1]
            wheel_speed = self.robot.active_wheel.spin_speed
            message = f"pushing, bump joint {c}"
        elif self.phase is Phase.LIFTING:
            goals[: n - 1] = joint_angles[: n - 1]
            goals[n - 1] = lift
            message = "lifting the active wheel"
        elif self.phase is Phase.SETTLING:
            torque[: n - 1] = False
            goals[: n - 1] = joint_angles[: n - 1]
            goals[n - 1] = lift
            message = "settling with torques off"
        else:
            assert self.initial_shape is not None
            goals[:] = self.initial_shape
            message = "initial shape recorded"
        names = (*self.robot.pitch_names, "active_wheel")
        modes = np.array([MODE_POSITION] * n + [MODE_VELOCITY], dtype=np.uint8)
        command = JointCommand(stamp=t, name=names, mode=modes, goal=np.append(goals, wheel_speed))
        return ClimbOutput(torque=torque, command=command, phase=self.phase, message=message)
