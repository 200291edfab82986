"""The S2.2 climb run against the in-process twin: ClimbSequence fed from twin.read(), applied with set_torque/write."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from snake_bringup.climb import ClimbSequence, Phase
from snake_core.signals import JointCommand
from snake_hw.twin.twin import Twin, TwinReadings

FloatArray = NDArray[np.float64]


class TwinClimbError(Exception):
    """The twin cannot climb: no readings arrived, or a torque change was refused."""


@dataclass
class ClimbResult:
    """How the climb went: the recorded initial shape and the sequence's own account."""

    initial_shape: FloatArray  # theta_1..theta_10 as the encoders read them, rad
    propagations: int
    started: float  # twin time, s
    finished: float
    log: list[str] = field(default_factory=list)
    bump_joints: list[tuple[float, int]] = field(default_factory=list)  # (time, bump joint) at each change

    @property
    def duration(self) -> float:
        return self.finished - self.started


def climb_on_twin(
    twin: Twin,
    sequence: ClimbSequence | None = None,
    *,
    on_read: Callable[[TwinReadings], None] | None = None,
    on_command: Callable[[JointCommand], None] | None = None,
) -> ClimbResult:
    """Run the climb from the twin's placement (``behind_bump``) to Phase.DONE, every control period.

    Each period the twin steps, the newest encoder angles and FSR wheel forces go into the sequence,
    its torque pattern goes to ``twin.set_torque`` (on a change only, as the supervisor's service calls)
    and its command to ``twin.write``. Then, as ``Twin.start`` after its settling, the case-iv plate is
    removed and the backward load applied. ``on_read`` gets every reading (a runner records them);
    ``on_command`` every command written. Raises ClimbError when the climb times out.
    """
    config = twin.config
    seq = sequence or ClimbSequence(config.robot, config.trial)
    names = config.robot.pitch_names
    period = 1.0 / config.controllers.rate
    angles: FloatArray | None = None
    forces = np.zeros(config.robot.n_wheels)
    torque: NDArray[np.bool_] | None = None
    started = twin.time
    bump_joints = [(started, seq.bump_joint)]
    while True:
        readings = twin.read()
        if on_read is not None:
            on_read(readings)
        if readings.motors:
            m = readings.motors[-1]
            angles = np.asarray(m.select(names, m.position), dtype=float)
        if readings.contacts:
            forces = np.asarray(readings.contacts[-1].force, dtype=float)
        if angles is None:
            if twin.time - started > 1.0:
                raise TwinClimbError("no motor readings from the twin after 1 s")
            twin.step(period)
            continue
        t = twin.time
        out = seq.update(t, angles, forces)
        if torque is None or not np.array_equal(out.torque, torque):
            for enable in (True, False):
                chosen = tuple(n for n, w in zip(names, out.torque, strict=True) if bool(w) == enable)
                if chosen:
                    ok, message = twin.set_torque(chosen, enable)
                    if not ok:
                        raise TwinClimbError(f"torque {'on' if enable else 'off'} refused: {message}")
            torque = out.torque.copy()
        twin.write(out.command)
        if on_command is not None:
            on_command(out.command)
        if seq.bump_joint != bump_joints[-1][1]:
            bump_joints.append((t, seq.bump_joint))
        if out.phase is Phase.DONE:
            break
        twin.step(period)
    assert seq.initial_shape is not None
    shape = np.array(seq.initial_shape, dtype=float)
    twin.initial_shape = shape.copy()
    twin.remove_plate()
    twin.set_backward_load(twin.case.backward_load)
    return ClimbResult(
        initial_shape=shape,
        propagations=seq.propagations,
        started=started,
        finished=twin.time,
        log=list(seq.log),
        bump_joints=bump_joints,
    )
