"""The trial as a ROS-free state machine: snapshots and events in, actions out (docs/trials.md, "The engine").

Stages, in order: WAITING (the runner assembles the graph or the twin) -> SETUP (settle onto the terrain,
or the S2.2 climb) -> CONDITIONS (plate removed, backward load on: S2.3) -> STARTING (the controller
starts) -> RUNNING (the S2.3 end rules) -> STOPPING (the controller stops) -> SAFING (the robot's safe
state) -> DONE (the result). Every way out of a stage before RUNNING ends goes through STOPPING and
SAFING as well, so every trial, however it ends, leaves a safe robot and a result.

The engine owns no clock and no I/O. A runner calls ``tick`` on the trial clock at ``trial.status_rate``
with what the robot reports, ``poll`` on the wall clock (deadlines that must pass while the trial clock
stands still), and ``handle`` with each event; it executes the returned actions and reports back the
ones that complete asynchronously (``Done``, ``Settled``, ``ControllerStarted``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import Enum, IntEnum

import numpy as np
from numpy.typing import NDArray

from snake_bringup.climb import ClimbError, ClimbSequence, Phase
from snake_bringup.engine.records import TrialId, TrialResult, make_result, utc_now
from snake_bringup.rules import ABORTED, Ending, Snapshot, TrialRules
from snake_controllers.loop import ControllerState
from snake_core.config import SnakeConfig
from snake_core.config.trial import TrialConfig
from snake_core.signals import JointCommand
from snake_core.terrain import Terrain

FloatArray = NDArray[np.float64]

START_MODES = ("settle", "climb", "none")
# How long the engine keeps asking a controller that is not ready yet (right after settling it may lack
# a sensor for a tick or two), and how long the whole end sequence may take before it is cut short.
START_RETRY = 5.0  # s, wall clock
END_TIMEOUT = 9.0  # s, wall clock: three service calls of 3 s
# A safe state whose service failed is asked for again (torque off names the servos still powered,
# and a second call reaches those a lost reply missed) before the result says it was not reached.
SAFE_ATTEMPTS = 2
FAULT_SAFE_STATE = "safe_state"
SETUP_TIMEOUT = 60.0  # s, wall clock, for one setup step (settling, conditions) to answer
# Before the trial begins an ERROR only holds the start (hardware that is still coming up, a servo
# that misses a few cycles on a loaded machine); one that does not clear in this long refuses the trial.
START_BLOCK = 10.0  # s, wall clock


class EngineError(Exception):
    """The trial cannot be set up as asked (unknown start mode, bad case)."""


class Stage(Enum):
    WAITING = "waiting for the graph"
    SETUP = "setting up"
    CONDITIONS = "applying the trial conditions"
    STARTING = "starting the controller"
    RUNNING = "running"
    STOPPING = "stopping the controller"
    SAFING = "going to the safe state"
    DONE = "done"


class TrialPhase(IntEnum):
    """TrialStatus.PHASE_* values, mirrored ROS-free (a test checks they agree)."""

    IDLE = 0
    CLIMBING = 1
    SETTLING = 2
    RUNNING = 3
    ENDED = 4


# ---- what the engine is told ------------------------------------------------------------------------


@dataclass(frozen=True)
class Sample:
    """What the robot reports at one tick of the trial clock; None where nothing has arrived yet."""

    t: float  # s, trial clock (simulated time on the twin)
    joint_angles: FloatArray | None = None  # rad, pitch joints 1..10
    hardware_error: NDArray[np.int64] | None = None  # per pitch joint, Dynamixel addr 70 bits
    wheel_forces: FloatArray | None = None  # N, wheels 1..10
    link_pitches: FloatArray | None = None  # rad, links 0..10
    wheel_x: FloatArray | None = None  # m, wheels 1..10 (twin only)
    wheel_z: FloatArray | None = None
    controller_state: int | None = None  # ControllerState
    controller_reason: str = ""


@dataclass(frozen=True)
class Ready:
    """The runner has everything a trial needs (nodes up, the recorder recording)."""


@dataclass(frozen=True)
class Settled:
    """The twin settled onto the terrain: the initial shape, and the trial time it resumes at."""

    shape: list[float] | None
    t: float


@dataclass(frozen=True)
class ControllerStarted:
    ok: bool
    message: str = ""


@dataclass(frozen=True)
class Diagnostic:
    """One DiagnosticStatus (contract 1): ``name`` starts with the component, ``fault`` is the code."""

    name: str
    level: int  # 0 OK, 1 WARN, 2 ERROR, 3 STALE (diagnostic_msgs/DiagnosticStatus)
    message: str
    fault: str = ""

    @property
    def component(self) -> str:
        return self.name.split(":", 1)[0].strip() or self.name


@dataclass(frozen=True)
class NodeLost:
    """A node of the trial stopped (it exited, or its topics went silent)."""

    why: str


@dataclass(frozen=True)
class Conflict:
    """Someone else acts on this robot: a second supervisor, a foreign commander, a second clock."""

    what: str
    fault: str = ""


@dataclass(frozen=True)
class Interrupt:
    """Ctrl-C, SIGTERM, or the operator's abort."""

    reason: str


@dataclass(frozen=True)
class Done:
    """An asynchronous action finished (``ok`` False: it failed or its service is missing)."""

    action: Action
    ok: bool = True
    message: str = ""


Event = Ready | Settled | ControllerStarted | Diagnostic | NodeLost | Conflict | Interrupt | Done

DIAG_ERROR = 2


# ---- what the engine asks for -----------------------------------------------------------------------


@dataclass(frozen=True)
class Settle:
    """Put the twin back at its placement and settle it with the bending joints limp; answer Settled."""


@dataclass(frozen=True)
class SetTorque:
    names: tuple[str, ...]
    enable: bool


@dataclass(frozen=True)
class Command:
    """A goal for the motors from the engine itself (the climb); the controller sends its own."""

    command: JointCommand


@dataclass(frozen=True)
class ApplyConditions:
    """S2.3: the case-iv plate removed, the backward load on (cases ii, iii). On the robot: the operator's."""

    remove_plate: bool
    backward_load: float  # N


@dataclass(frozen=True)
class StartController:
    """Start the controller from the present joint angles; answer ControllerStarted."""


@dataclass(frozen=True)
class StopController:
    """The controller stops commanding; answer Done."""


@dataclass(frozen=True)
class SafeState:
    """``hold``: position hold at the present angles; ``off``: torque off. Answer Done."""

    mode: str


@dataclass(frozen=True)
class Finish:
    """Write the result (atomically), publish the last status, stop the recorder (``stop_recorder``).

    A trial refused before it began (another supervisor's trial holds the robot) leaves the recorder,
    which may be the other trial's, alone.
    """

    result: TrialResult
    stop_recorder: bool = True


Action = Settle | SetTorque | Command | ApplyConditions | StartController | StopController | SafeState | Finish


@dataclass(frozen=True)
class Status:
    """The trial's progress as /trial_status carries it."""

    phase: TrialPhase
    outcome: str
    reason: str
    elapsed: float
    distance: float
    stalls: int


@dataclass(frozen=True)
class TrialSetup:
    """One trial: who, where, how it starts, and which runner hosts it."""

    ident: TrialId
    config: SnakeConfig
    hardware: str = "sim"  # sim | real
    start: str = "settle"  # settle | climb | none
    max_duration: float = 0.0  # s; 0 keeps trial.max_duration
    record: bool = True

    def trial_config(self) -> TrialConfig:
        trial = self.config.trial
        return trial if self.max_duration <= 0 else replace(trial, max_duration=self.max_duration)


@dataclass
class _Waiting:
    """An asynchronous step in flight, and the wall time it must have answered by."""

    what: str
    deadline: float


@dataclass
class TrialEngine:
    """One trial's stages, end rules and result; see the module docstring."""

    setup: TrialSetup
    stage: Stage = Stage.WAITING
    ending: Ending | None = None
    fault: str = ""
    initial_shape: list[float] | None = None
    message: str = "waiting for the graph"
    started_at: str = field(default_factory=utc_now)
    rules: TrialRules = field(init=False)
    climb: ClimbSequence | None = field(init=False, default=None)
    terrain: Terrain = field(init=False)
    trial: TrialConfig = field(init=False)
    _last: Sample | None = None
    _resume_at: float | None = None
    _start_wanted: bool = False
    _start_retry_until: float | None = None
    _torque: NDArray[np.bool_] | None = None
    _wall: float = 0.0
    _wall_start: float | None = None
    _pending: _Waiting | None = None
    _end_deadline: float = math.inf
    _errors: dict[str, Diagnostic] = field(default_factory=dict)  # statuses now at ERROR, by name
    _blocked_since: float | None = None
    _safe_attempts: int = 0

    def __post_init__(self) -> None:
        s = self.setup
        if s.start not in START_MODES:
            raise EngineError(f"start {s.start!r} is not one of {', '.join(START_MODES)}")
        try:
            case = s.config.case(s.ident.case)
        except Exception as exc:
            raise EngineError(str(exc)) from exc
        self.trial = s.trial_config()
        self.terrain = Terrain(s.config.terrain, case)
        self.rules = TrialRules(self.trial, s.config.robot, self.terrain)
        if s.start == "climb":
            self.climb = ClimbSequence(s.config.robot, self.trial)

    # ---- inputs -----------------------------------------------------------------------------------

    @property
    def done(self) -> bool:
        return self.stage is Stage.DONE

    @property
    def ended(self) -> bool:
        return self.ending is not None

    @property
    def commanding(self) -> bool:
        """True while the engine itself commands the motors (the climb): tick it at the controller's rate,
        since its goals must come faster than the hardware's command timeout (hardware.command_timeout)."""
        return self.stage is Stage.SETUP and self.climb is not None and not self.ended

    def handle(self, event: Event, t: float | None = None) -> list[Action]:
        """React to one event; ``t`` is the trial clock now (the last tick's when not given)."""
        now = self._now(t)
        match event:
            case Ready():
                return self._on_ready(now)
            case Settled(shape=shape, t=resume):
                self._pending = None
                if shape is not None:
                    self.initial_shape = [float(v) for v in shape]
                self._resume_at = resume
                self.stage = Stage.CONDITIONS
                self.message = "settled; applying the trial conditions"
                return self._conditions(now)
            case ControllerStarted(ok=ok, message=message):
                return self._on_started(now, ok, message)
            case Diagnostic() as d:
                if d.level != DIAG_ERROR:
                    self._errors.pop(d.name, None)
                    return []
                if self.stage is Stage.WAITING:
                    self._errors[d.name] = d
                    return []
                return self._fault_ending(d, now)
            case NodeLost(why=why):
                return self.end(Ending(ABORTED, why, now), fault="node_lost")
            case Conflict(what=what, fault=fault):
                return self.end(Ending(ABORTED, what, now), fault=fault or "conflict")
            case Interrupt(reason=reason):
                return self.end(Ending(ABORTED, reason, now), fault="interrupted")
            case Done(action=action, ok=ok, message=message):
                return self._on_done(now, action, ok, message)
        return []

    def tick(self, sample: Sample) -> list[Action]:
        """One tick of the trial clock: climb, start when due, check the end rules."""
        self._last = sample
        t = sample.t
        try:
            if self.stage is Stage.SETUP and self.climb is not None:
                return self._climb_tick(sample)
            if self.stage is Stage.CONDITIONS and self._pending is None and self._start_wanted:
                return self._start(t)
            if self.stage is Stage.STARTING and self._start_wanted and self._pending is None:
                return self._start(t)
            if self.stage is Stage.RUNNING and self.rules.t0 is not None:
                return self._run_tick(sample)
        except ClimbError as exc:
            return self.end(Ending(ABORTED, f"climb failed: {exc}", t), fault="climb")
        return []

    def poll(self, wall: float) -> list[Action]:
        """Wall-clock deadlines: a setup step that never answers, an end sequence that hangs."""
        self._wall = wall
        if self._wall_start is None:
            self._wall_start = wall
        if self.stage in (Stage.STOPPING, Stage.SAFING) and wall > self._end_deadline:
            self.message = f"end sequence cut short after {END_TIMEOUT:.0f} s ({self.stage.value})"
            return self._finish()
        if self._blocked_since is not None and self._errors and wall - self._blocked_since > START_BLOCK:
            d = next(iter(self._errors.values()))
            return self._fault_ending(
                replace(d, message=f"{d.message} (for {START_BLOCK:.0f} s before the start)"), 0.0
            )
        if self._pending is not None and wall > self._pending.deadline and not self.ended:
            what = self._pending.what
            self._pending = None
            return self.end(Ending(ABORTED, f"{what}: no answer in {SETUP_TIMEOUT:.0f} s", self._now(None)))
        return []

    def trigger(self, t: float) -> tuple[bool, str]:
        """The operator's fallback for the climb's FSR trigger (/climb/trigger_propagation)."""
        if self.climb is None or self.stage is not Stage.SETUP or self.climb.phase is not Phase.PUSHING:
            return False, "no climb in progress"
        self.climb.trigger(t)
        return True, f"pattern propagated to joint {self.climb.bump_joint}"

    # ---- outputs ----------------------------------------------------------------------------------

    def status(self, t: float) -> Status:
        phase = {
            Stage.WAITING: TrialPhase.IDLE,
            Stage.RUNNING: TrialPhase.RUNNING,
            Stage.STOPPING: TrialPhase.ENDED,
            Stage.SAFING: TrialPhase.ENDED,
            Stage.DONE: TrialPhase.ENDED,
        }.get(self.stage, TrialPhase.SETTLING)
        if self.commanding:  # pushing, lifting the active wheel, and the climb's own settling
            phase = TrialPhase.CLIMBING
        if self.ending is not None:
            outcome, reason = self.ending.outcome, self.ending.reason
        else:
            outcome, reason = "", self.message
        return Status(
            phase, outcome, reason, float(self.rules.elapsed(t)), float(self.rules.distance), self.rules.stalls
        )

    def result(self) -> TrialResult:
        ending = self.ending or Ending(ABORTED, "the trial did not end", self._now(None))
        s = self.setup
        return make_result(
            s.ident,
            s.config,
            hardware=s.hardware,
            outcome=ending.outcome,
            reason=ending.reason,
            started_at=self.started_at,
            duration=self.rules.elapsed(ending.t),
            distance=self.rules.distance,
            stalls=self.rules.stalls,
            initial_shape=self.initial_shape,
            wall_time=(self._wall - self._wall_start) if self._wall_start is not None else None,
            bag="bag" if s.record else "",
            fault=self.fault,
        )

    def end(self, ending: Ending, fault: str = "") -> list[Action]:
        """End the trial now (the first ending wins): stop the controller, then the safe state, then the result."""
        if self.ending is not None:
            return []
        self.ending = self.rules.ending = ending
        self.fault = fault
        self._pending = None
        if self.stage is Stage.WAITING:
            # nothing was started or commanded: nothing to stop, and the graph may be someone else's
            self.stage = Stage.DONE
            return [Finish(self.result(), stop_recorder=False)]
        self.stage = Stage.STOPPING
        self._end_deadline = self._wall + END_TIMEOUT
        return [StopController()]

    # ---- stages -----------------------------------------------------------------------------------

    def _now(self, t: float | None) -> float:
        if t is not None:
            return t
        return self._last.t if self._last is not None else 0.0

    def _fault_ending(self, d: Diagnostic, t: float) -> list[Action]:
        return self.end(Ending(ABORTED, f"{d.component}: {d.message}", t), fault=d.fault or d.component)

    def _on_ready(self, t: float) -> list[Action]:
        if self.stage is not Stage.WAITING or self.ended:
            return []
        if self._errors:
            d = next(iter(self._errors.values()))
            if self._blocked_since is None:
                self._blocked_since = self._wall
            self.message = f"waiting for {d.component} to recover: {d.message}"
            return []
        self._blocked_since = None
        self.stage = Stage.SETUP
        if self.setup.start == "settle":
            self.message = "settling onto the terrain"
            self._pending = _Waiting("settling", self._wall + SETUP_TIMEOUT)
            return [Settle()]
        if self.setup.start == "climb":
            self.message = "climbing to the start position (S2.2)"
            return []
        self.stage = Stage.CONDITIONS
        self._resume_at = t
        return self._conditions(t)

    def _conditions(self, t: float) -> list[Action]:
        case = self.terrain.case
        self._pending = _Waiting("applying the trial conditions", self._wall + SETUP_TIMEOUT)
        return [ApplyConditions(remove_plate=bool(case.plate), backward_load=float(case.backward_load))]

    def _start(self, t: float) -> list[Action]:
        if self._resume_at is not None and t < self._resume_at - 1e-6:
            return []  # this runner's clock has not caught up with the settled twin yet
        self._start_wanted = False
        self.stage = Stage.STARTING
        self.message = "starting the controller"
        self._pending = _Waiting("starting the controller", self._wall + SETUP_TIMEOUT)
        return [StartController()]

    def _on_started(self, t: float, ok: bool, message: str) -> list[Action]:
        if self.stage is not Stage.STARTING or self.ended:
            return []
        self._pending = None
        if not ok:
            if self._start_retry_until is None:
                self._start_retry_until = self._wall + START_RETRY
            if self._wall < self._start_retry_until:
                self._start_wanted = True  # ask again next tick
                self.message = f"controller not ready ({message or 'no answer'}); retrying"
                return []
            return self.end(Ending(ABORTED, f"controller did not start: {message or 'no answer'}", t), "start")
        wheel_x = self._last.wheel_x if self._last is not None else None
        self.rules.start(t, wheel_x)
        self.stage = Stage.RUNNING
        self.message = "controller running"
        return []

    def _on_done(self, t: float, action: Action, ok: bool, message: str) -> list[Action]:
        match action:
            case ApplyConditions():
                if self.stage is not Stage.CONDITIONS or self.ended:
                    return []
                self._pending = None
                if not ok:
                    return self.end(Ending(ABORTED, f"trial conditions not applied: {message}", t), "setup")
                self._start_wanted = True
                return self._start(t) if self._last is not None else []
            case Settle():
                if not ok and not self.ended:
                    return self.end(Ending(ABORTED, f"setup failed: {message}", t), "setup")
            case SetTorque():
                if not ok:
                    self._torque = None  # ask again on the next tick
            case StopController():
                if self.stage is Stage.STOPPING:
                    self.stage = Stage.SAFING
                    return [SafeState(self.trial.safe_state)]
            case SafeState():
                if self.stage is not Stage.SAFING:
                    return []
                self._safe_attempts += 1
                if not ok and self._safe_attempts < SAFE_ATTEMPTS:
                    return [action]
                if not ok and self.ending is not None:
                    # the robot is not in the safe state the trial ends in: the result says so
                    self.ending = self.rules.ending = replace(
                        self.ending, reason=f"{self.ending.reason}; safe state {action.mode} not reached: {message}"
                    )
                    self.fault = self.fault or FAULT_SAFE_STATE
                return self._finish()
        return []

    def _finish(self) -> list[Action]:
        self.stage = Stage.DONE
        return [Finish(self.result())]

    def _climb_tick(self, s: Sample) -> list[Action]:
        assert self.climb is not None
        if s.joint_angles is None:
            self.message = "waiting for motor states"
            return []
        n = self.setup.config.robot.n_wheels
        forces = s.wheel_forces if s.wheel_forces is not None else np.zeros(n)
        out = self.climb.update(s.t, s.joint_angles, forces)
        actions: list[Action] = []
        if self._torque is None or not np.array_equal(out.torque, self._torque):
            names = self.setup.config.robot.pitch_names
            for enable in (True, False):
                chosen = tuple(nm for nm, w in zip(names, out.torque, strict=True) if bool(w) == enable)
                if chosen:
                    actions.append(SetTorque(chosen, enable))
            self._torque = out.torque.copy()
        actions.append(Command(out.command))
        self.message = out.message
        if out.phase is Phase.DONE and self.climb.initial_shape is not None:
            self.initial_shape = [float(v) for v in self.climb.initial_shape]
            self.stage = Stage.CONDITIONS
            self._resume_at = s.t
            actions += self._conditions(s.t)
        return actions

    def _run_tick(self, s: Sample) -> list[Action]:
        if s.controller_state == ControllerState.FAULT:
            return self.end(Ending(ABORTED, f"controller fault: {s.controller_reason}", s.t), "controller")
        if s.joint_angles is None or s.hardware_error is None:
            return []
        snapshot = Snapshot(
            t=s.t,
            joint_angles=s.joint_angles,
            hardware_error=s.hardware_error,
            controller_finished=s.controller_state == ControllerState.FINISHED,
            link_pitches=s.link_pitches,
            wheel_x=s.wheel_x,
            wheel_z=s.wheel_z,
        )
        ending = self.rules.update(snapshot)
        if ending is not None:
            return self.end(ending)
        return []
