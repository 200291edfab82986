"""The physics floor of a trial: its own mj_step calls, captured from a real run, replayed alone on a copy of its model.

A trial is deterministic for its seed, so one run captures what each mj_step call saw (the
controls, the applied forces, every model number the twin may change between steps (MODEL_FIELDS:
actuator gains, joint damping and friction, contact switches), and the state wherever something
other than mj_step moved it) and the replay repeats exactly those calls with nothing
else around them. The replay must end bitwise where the trial ended: then it is the same physics,
and its wall time is what the trial would take if messages, sensors, controller and bag cost nothing.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

import snake_hw.twin.twin as twin_module

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
# Model arrays a twin may write between steps: servo torque and mode (gains), the back-EMF damping it
# switches with torque (docs/twin.md, "Servos"), gear losses, the plate's contact.
MODEL_FIELDS = (
    "actuator_gainprm",
    "actuator_biasprm",
    "actuator_ctrlrange",
    "actuator_forcerange",
    "dof_damping",
    "dof_frictionloss",
    "dof_armature",
    "jnt_stiffness",
    "qpos_spring",
    "geom_contype",
    "geom_conaffinity",
    "geom_friction",
    "eq_data",
)


@dataclass
class _Call:
    nstep: int
    ctrl: np.ndarray
    xfrc: np.ndarray | None = None
    model: dict[str, np.ndarray] = field(default_factory=dict)
    state: np.ndarray | None = None


@dataclass
class Capture:
    """Every mj_step call of one run, and the state it ended in."""

    model: Any = None
    data: Any = None
    calls: list[_Call] = field(default_factory=list)
    final_qpos: np.ndarray | None = None
    final_qvel: np.ndarray | None = None
    steps: int = 0
    timestep: float = 0.0
    _m: Any = None
    _d: Any = None
    _last: tuple[np.ndarray, np.ndarray, float] | None = None
    _model: dict[str, np.ndarray] = field(default_factory=dict)
    _xfrc: np.ndarray | None = None

    @property
    def sim_seconds(self) -> float:
        return self.steps * self.timestep

    def record(self, m: Any, d: Any, nstep: int) -> None:
        if self._m is None:
            self._m, self._d = m, d
            self.model, self.data = copy.deepcopy(m), copy.deepcopy(d)
            self.timestep = float(m.opt.timestep)
        if m is not self._m or d is not self._d:
            raise RuntimeError("the run stepped a second MuJoCo model; a floor is one trial's")
        call = _Call(nstep, d.ctrl.copy())
        # Only what changed since the previous call is stored: the replay repeats the trial's
        # writes, not a copy of everything before each step.
        if self._last is not None:
            q, v, t = self._last
            if not (np.array_equal(q, d.qpos) and np.array_equal(v, d.qvel) and t == d.time):
                state = np.empty(mujoco.mj_stateSize(m, _STATE))
                mujoco.mj_getState(m, d, state, _STATE)
                call.state = state
        for name in MODEL_FIELDS:
            value = getattr(m, name, None)
            if value is None:
                continue
            last = self._model.get(name)
            if last is None or not np.array_equal(value, last):
                call.model[name] = self._model[name] = np.array(value, copy=True)
        if self._xfrc is None or not np.array_equal(d.xfrc_applied, self._xfrc):
            call.xfrc = self._xfrc = d.xfrc_applied.copy()
        self.calls.append(call)

    def after(self, d: Any, nstep: int) -> None:
        self.steps += nstep
        self._last = (d.qpos.copy(), d.qvel.copy(), float(d.time))
        self.final_qpos, self.final_qvel = self._last[0], self._last[1]


class _Recording:
    """Stands in for the mujoco module inside snake_hw.twin.twin: mj_step records, the rest is mujoco's."""

    def __init__(self, capture: Capture) -> None:
        self._capture = capture

    def mj_step(self, m: Any, d: Any, nstep: int = 1) -> None:
        self._capture.record(m, d, nstep)
        mujoco.mj_step(m, d, nstep=nstep)
        self._capture.after(d, nstep)

    def __getattr__(self, name: str) -> Any:
        return getattr(mujoco, name)


@contextmanager
def capturing() -> Iterator[Capture]:
    """Within the block, every twin's mj_step calls are captured (one twin at a time)."""
    capture = Capture()
    saved = twin_module.mujoco
    twin_module.mujoco = _Recording(capture)  # type: ignore[assignment]
    try:
        yield capture
    finally:
        twin_module.mujoco = saved


def capture(run: Callable[[], object]) -> Capture:
    """Run once with mj_step captured."""
    with capturing() as cap:
        run()
    if not cap.calls:
        raise RuntimeError("the run made no mj_step call")
    return cap


def replay(cap: Capture, clock: Callable[[], float] = time.perf_counter) -> tuple[float, bool]:
    """Seconds (wall, or the clock given) of the captured calls replayed alone, and whether they end bitwise where the run did."""
    m, d = copy.deepcopy(cap.model), copy.deepcopy(cap.data)
    calls = cap.calls
    step, set_state = mujoco.mj_step, mujoco.mj_setState
    ctrl, xfrc = d.ctrl, d.xfrc_applied
    start = clock()
    for c in calls:
        if c.state is not None:
            set_state(m, d, c.state, _STATE)
        for name, value in c.model.items():
            getattr(m, name)[...] = value
        if c.xfrc is not None:
            xfrc[:] = c.xfrc
        ctrl[:] = c.ctrl
        step(m, d, nstep=c.nstep)
    wall = clock() - start
    same = bool(np.array_equal(d.qpos, cap.final_qpos) and np.array_equal(d.qvel, cap.final_qvel))
    return wall, same
