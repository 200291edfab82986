"""The trial engine, ROS-free: its stages in order, faults and conflicts ending the trial named, the result."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from snake_bringup.engine import (
    ApplyConditions,
    Command,
    Conflict,
    ControllerStarted,
    ControllerState,
    Diagnostic,
    Done,
    EngineError,
    Finish,
    Interrupt,
    NodeLost,
    Ready,
    ResultError,
    SafeState,
    Sample,
    Settle,
    Settled,
    SetTorque,
    Stage,
    StartController,
    StopController,
    TrialEngine,
    TrialPhase,
    TrialResult,
    TrialSetup,
    bag_metadata,
    make_result,
    trial_id,
)
from snake_bringup.engine.core import END_TIMEOUT, FAULT_SAFE_STATE, START_BLOCK, START_RETRY
from snake_core.config import SnakeConfig, load_config


@pytest.fixture(scope="module")
def config() -> SnakeConfig:
    return load_config()


def sample(config: SnakeConfig, t: float, state: int = ControllerState.RUNNING, reason: str = "") -> Sample:
    n = config.robot.n_pitch
    return Sample(
        t=t,
        joint_angles=np.zeros(n),
        hardware_error=np.zeros(n, dtype=np.int64),
        wheel_forces=np.zeros(config.robot.n_wheels),
        wheel_x=np.linspace(0.3, -0.5, config.robot.n_wheels),
        wheel_z=np.full(config.robot.n_wheels, 0.03),
        controller_state=state,
        controller_reason=reason,
    )


def running(config: SnakeConfig, case: str = "i", **kw: object) -> TrialEngine:
    """An engine taken through settle, conditions and start, as a runner would."""
    engine = TrialEngine(TrialSetup(trial_id("P", case, 1), config, **kw))  # type: ignore[arg-type]
    engine.poll(100.0)
    assert engine.handle(Ready(), 0.0) == [Settle()]
    assert engine.status(0.0).phase is TrialPhase.SETTLING
    (conditions,) = engine.handle(Settled([0.1] * 10, 3.0), 0.0)
    assert isinstance(conditions, ApplyConditions)
    assert engine.handle(Done(conditions), 0.0) == []  # no tick yet: the start waits for one
    assert engine.tick(sample(config, 2.9, ControllerState.WAITING)) == []  # the runner's clock lags the twin
    assert engine.tick(sample(config, 3.0, ControllerState.WAITING)) == [StartController()]
    assert engine.handle(ControllerStarted(True, "started"), 3.0) == []
    assert engine.stage is Stage.RUNNING and engine.rules.t0 == 3.0
    return engine


def end_sequence(engine: TrialEngine, t: float) -> TrialResult:
    """Stop -> safe state -> result, answering each step as a runner does."""
    assert engine.stage is Stage.STOPPING and engine.status(t).phase is TrialPhase.ENDED
    (safe,) = engine.handle(Done(StopController()), t)
    assert safe == SafeState(engine.trial.safe_state)
    (finish,) = engine.handle(Done(safe), t)
    assert isinstance(finish, Finish) and finish.stop_recorder and engine.done
    return finish.result


def test_stages_in_order_and_the_case_conditions(config: SnakeConfig) -> None:
    engine = running(config, "iv")
    assert engine.initial_shape == [0.1] * 10
    # case iv: the plate goes; case ii: the backward load of config/trackway.yaml
    fresh = TrialEngine(TrialSetup(trial_id("P", "ii", 0), config))
    fresh.handle(Ready(), 0.0)
    (ii,) = fresh.handle(Settled(None, 0.0), 0.0)
    assert ii == ApplyConditions(remove_plate=False, backward_load=config.case("ii").backward_load)
    assert ii.backward_load > 0
    iv = TrialEngine(TrialSetup(trial_id("P", "iv", 0), config))
    iv.handle(Ready(), 0.0)
    assert iv.handle(Settled(None, 0.0), 0.0) == [ApplyConditions(remove_plate=True, backward_load=0.0)]
    # the end rule of S2.3: the maximum duration, on the trial clock from the controller's start
    engine = running(config, "i", max_duration=2.0)
    assert engine.tick(sample(config, 4.9)) == []
    assert engine.tick(sample(config, 5.0)) == [StopController()]
    result = end_sequence(engine, 5.0)
    assert (result.outcome, result.reason, result.duration) == ("failure", "maximum trial duration reached", 2.0)
    assert result.fault == "" and result.trial_id == "P_i_s0001" and result.initial_shape == [0.1] * 10


def test_an_error_diagnostic_ends_the_trial_naming_the_component(config: SnakeConfig) -> None:
    engine = running(config)
    warn = Diagnostic("dynamixel_bus: pitch_3", 1, "hot", "")
    assert engine.handle(warn, 4.0) == [] and engine.stage is Stage.RUNNING  # WARN never ends a trial
    error = Diagnostic("dynamixel_bus: chain", 2, "servos 4..11 silent", "chain_break:4")
    assert engine.handle(error, 4.5) == [StopController()]
    # what comes after does not replace the first reason
    assert engine.handle(Interrupt("interrupted (SIGINT)"), 4.6) == []
    assert engine.handle(NodeLost("no motor states came"), 4.7) == []
    assert engine.tick(sample(config, 4.8, ControllerState.FAULT, "boom")) == []
    result = end_sequence(engine, 5.0)
    assert result.outcome == "aborted" and result.reason == "dynamixel_bus: servos 4..11 silent"
    assert result.fault == "chain_break:4" and result.duration == pytest.approx(1.5)


def test_an_error_before_the_start_holds_it_until_it_clears_or_refuses(config: SnakeConfig) -> None:
    engine = TrialEngine(TrialSetup(trial_id("P", "i", 0), config))
    engine.poll(0.0)
    error = Diagnostic("dynamixel_bus: pitch_1", 2, "no status from pitch_1 (ID 1) for 5 cycle(s)", "servo_silent:1")
    assert engine.handle(error, 0.0) == [] and engine.handle(Ready(), 0.0) == []
    assert "dynamixel_bus to recover" in engine.status(0.0).reason
    engine.handle(Diagnostic("dynamixel_bus: pitch_1", 0, "ok"), 0.0)  # it recovered: the trial starts
    assert engine.handle(Ready(), 0.0) == [Settle()]
    stuck = TrialEngine(TrialSetup(trial_id("P", "i", 0), config))
    stuck.poll(0.0)
    stuck.handle(error, 0.0)
    stuck.handle(Ready(), 0.0)
    assert stuck.poll(START_BLOCK - 1) == []
    (finish,) = stuck.poll(START_BLOCK + 1)
    assert isinstance(finish, Finish) and not finish.stop_recorder
    assert (
        finish.result.reason.startswith("dynamixel_bus: no status from pitch_1")
        and finish.result.fault == "servo_silent:1"
    )


def test_controller_fault_node_loss_and_interrupts_are_named(config: SnakeConfig) -> None:
    engine = running(config)
    assert engine.tick(sample(config, 3.5, ControllerState.FAULT, "P raised ValueError: x")) == [StopController()]
    assert end_sequence(engine, 3.5).reason == "controller fault: P raised ValueError: x"
    engine = running(config)
    engine.handle(NodeLost("controller_node exited with code -9"), 4.0)
    assert end_sequence(engine, 4.0).fault == "node_lost"
    engine = running(config)
    engine.handle(Conflict("foreign publisher of /motor_commands: node /intruder", "foreign_commander"), 4.0)
    result = end_sequence(engine, 4.0)
    assert "/intruder" in result.reason and result.fault == "foreign_commander"


def test_a_conflict_before_the_start_touches_nothing(config: SnakeConfig) -> None:
    engine = TrialEngine(TrialSetup(trial_id("P", "i", 0), config))
    engine.poll(1.0)
    (finish,) = engine.handle(Conflict("refused to start: a second trial supervisor", "second_supervisor"), 0.0)
    # nothing of this trial was started, and the controller and recorder may be the other trial's
    assert isinstance(finish, Finish) and not finish.stop_recorder and engine.done
    assert finish.result.outcome == "aborted" and finish.result.fault == "second_supervisor"
    assert engine.handle(Ready(), 0.0) == []


def test_a_controller_not_ready_is_asked_again_then_given_up(config: SnakeConfig) -> None:
    engine = TrialEngine(TrialSetup(trial_id("P", "i", 0), config, start="none"))
    engine.poll(10.0)
    (conditions,) = engine.handle(Ready(), 0.0)
    engine.tick(sample(config, 0.0, ControllerState.WAITING))
    assert engine.handle(Done(conditions), 0.0) == [StartController()]
    assert engine.handle(ControllerStarted(False, "no motor states"), 0.0) == []
    assert "retrying" in engine.status(0.0).reason
    assert engine.tick(sample(config, 0.1, ControllerState.WAITING)) == [StartController()]
    engine.poll(10.0 + START_RETRY + 0.1)
    assert engine.handle(ControllerStarted(False, "no motor states"), 0.2) == [StopController()]
    assert engine.ending is not None and engine.ending.reason == "controller did not start: no motor states"


def test_a_hung_end_sequence_still_leaves_a_result(config: SnakeConfig) -> None:
    engine = running(config)
    engine.handle(Interrupt("interrupted (SIGTERM)"), 4.0)
    assert engine.poll(100.0 + END_TIMEOUT - 1) == []
    (finish,) = engine.poll(100.0 + END_TIMEOUT + 1)  # the controller never answered /controller/stop
    assert isinstance(finish, Finish) and finish.result.reason == "interrupted (SIGTERM)"


def test_a_safe_state_that_fails_is_asked_again_then_named_in_the_result(config: SnakeConfig) -> None:
    why = "pitch_1 (ID 1) refused a write of 0 to addr 64"
    # failed once: asked for again, and the second call's success ends the trial as before
    engine = running(config)
    engine.handle(Interrupt("interrupted (SIGINT)"), 4.0)
    (safe,) = engine.handle(Done(StopController()), 4.0)
    assert engine.handle(Done(safe, False, why), 4.0) == [safe]
    (finish,) = engine.handle(Done(safe), 4.0)
    assert isinstance(finish, Finish) and finish.result.reason == "interrupted (SIGINT)"
    # failed every time: the result names it (a fault's own code stays; without one it is safe_state)
    engine = running(config)
    engine.handle(Interrupt("interrupted (SIGINT)"), 4.0)
    (safe,) = engine.handle(Done(StopController()), 4.0)
    assert engine.handle(Done(safe, False, why), 4.0) == [safe]
    (finish,) = engine.handle(Done(safe, False, why), 4.0)
    assert isinstance(finish, Finish)
    assert finish.result.reason == f"interrupted (SIGINT); safe state {safe.mode} not reached: {why}"
    assert finish.result.fault == "interrupted" and FAULT_SAFE_STATE == "safe_state"


def test_the_climb_is_a_stage_of_its_own(config: SnakeConfig) -> None:
    engine = TrialEngine(TrialSetup(trial_id("P", "i", 0), config, start="climb"))
    engine.poll(0.0)
    assert engine.handle(Ready(), 0.0) == []
    actions = engine.tick(sample(config, 0.1, ControllerState.WAITING))
    torque = [a for a in actions if isinstance(a, SetTorque)]
    assert [a.enable for a in torque] == [True] and isinstance(actions[-1], Command)
    assert engine.status(0.1).phase is TrialPhase.CLIMBING
    # unchanged torques are not asked for again; the goals go out every tick
    again = engine.tick(sample(config, 0.2, ControllerState.WAITING))
    assert len(again) == 1 and isinstance(again[0], Command)
    ok, message = engine.trigger(0.25)
    assert ok and "joint 2" in message
    assert engine.trigger(0.25)[0] and not TrialEngine(TrialSetup(trial_id("P", "i", 0), config)).trigger(0.0)[0]
    with pytest.raises(EngineError, match="start"):
        TrialEngine(TrialSetup(trial_id("P", "i", 0), config, start="jump"))


def test_ros_free_mirrors_agree_with_the_messages() -> None:
    from snake_msgs.msg import ControllerStatus, TrialStatus

    for phase in TrialPhase:
        assert getattr(TrialStatus, f"PHASE_{phase.name}") == phase.value
    for state in ControllerState:
        assert getattr(ControllerStatus, f"STATE_{state.name}") == state.value


def test_records_have_one_factory_each(config: SnakeConfig, tmp_path: Path) -> None:
    ident = trial_id("P+HC", "iii", 7)
    assert ident.name == str(ident) == "P+HC_iii_s0007"
    meta = bag_metadata(ident, config, hardware="sim", runner="in-process", started_at="2026-01-01T00:00:00Z")
    assert all(isinstance(v, str) for v in meta.values())
    assert meta["seed"] == "7" and meta["config_digest"] == config.digest() and meta["runner"] == "in-process"
    result = make_result(ident, config, hardware="sim", outcome="failure", reason="r", started_at="x", fault="f")
    path = result.write(tmp_path / "trial")
    assert json.loads(path.read_text())["fault"] == "f" and TrialResult.read(tmp_path / "trial") == result
    assert sorted(p.name for p in (tmp_path / "trial").iterdir()) == ["result.json"]  # no temporary left


def test_a_result_that_cannot_be_written_says_so(config: SnakeConfig, tmp_path: Path) -> None:
    in_the_way = tmp_path / "runs"
    in_the_way.write_text("a file where the trial folder should be")
    result = make_result(trial_id("P", "i", 0), config, hardware="sim", outcome="x", reason="y", started_at="z")
    with pytest.raises(ResultError, match=r"cannot write .*result\.json"):
        result.write(in_the_way / "P_i_s0000")
    with pytest.raises(ResultError, match="cannot read"):
        TrialResult.read(tmp_path)
