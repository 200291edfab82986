"""The ROS-free command guard (contract 4): goal lifetime, hold, and who may command."""

from __future__ import annotations

import numpy as np
import pytest

from snake_core.signals import JointCommand
from snake_hw.command_guard import CommandGuard, CommandGuardError, qualified

COMMANDERS = ("/controller", "/trial_supervisor")


def _cmd(*names: str) -> JointCommand:
    n = len(names)
    return JointCommand(stamp=0.0, name=names, mode=np.zeros(n, np.uint8), goal=np.full(n, 0.3))


def test_a_goal_lives_the_timeout_then_its_joint_is_held_once() -> None:
    guard = CommandGuard(timeout=0.1, commanders=COMMANDERS)
    assert guard.accept(_cmd("pitch_1", "pitch_2"), now=1.0)
    assert guard.due(1.09) == []  # not past the timeout yet
    guard.accept(_cmd("pitch_2"), now=1.05)
    assert guard.due(1.1001) == ["pitch_1"]
    assert guard.due(1.12) == []  # held already: not returned twice
    assert guard.due(1.16) == ["pitch_2"]
    assert not guard.verdict(now=1.5).error  # WARN first: the joints are held already
    assert guard.verdict(now=2.11).error  # ERROR once held for ERROR_AFTER (1 s from 1.1001)
    verdict = guard.verdict()
    assert verdict.fault == "command_timeout" and verdict.held == ("pitch_1", "pitch_2")
    assert "position hold" in verdict.message and "100 ms" in verdict.message
    guard.accept(_cmd("pitch_1", "pitch_2"), now=2.0)
    assert guard.verdict().fault == "" and guard.timeouts == 2


def test_a_joint_told_to_stop_is_held_without_a_fault() -> None:
    # the climb hands the active wheel over stopped (velocity 0): its commander asked for rest
    guard = CommandGuard(timeout=0.1, commanders=COMMANDERS)
    stop = JointCommand(stamp=0.0, name=("active_wheel",), mode=np.array([1], np.uint8), goal=np.zeros(1))
    assert guard.accept(stop, now=1.0) and guard.accept(_cmd("pitch_1"), now=1.0)
    guard.accept(_cmd("pitch_1"), now=1.08)
    assert guard.due(1.15) == ["active_wheel"]  # still held: a goal never outlives its sender
    assert guard.verdict(now=5.0).fault == "" and guard.timeouts == 0
    assert guard.due(1.2) == ["pitch_1"]  # a joint commanded to move still times out, named alone
    verdict = guard.verdict(now=2.2)
    assert verdict.held == ("pitch_1",) and verdict.error
    # a moving goal for the parked joint makes it an ordinary one again
    spin = JointCommand(stamp=0.0, name=("active_wheel",), mode=np.array([1], np.uint8), goal=np.ones(1))
    guard.accept(spin, now=3.0)
    assert guard.due(3.2) == ["active_wheel"] and "active_wheel" in guard.verdict(now=3.2).held


def test_nothing_is_due_before_the_first_command() -> None:
    guard = CommandGuard(timeout=0.1, commanders=COMMANDERS)
    assert guard.due(1e6) == [] and guard.verdict().fault == ""


def test_only_the_named_commanders_may_command() -> None:
    guard = CommandGuard(timeout=0.1, commanders=("controller", "/trial_supervisor"))
    assert guard.check_publishers(["/controller", "/trial_supervisor"]) == ""
    assert guard.accept(_cmd("pitch_1"), now=0.0)
    problem = guard.check_publishers(["/controller", "/intruder"])
    assert "/intruder" in problem and guard.verdict().fault == "foreign_commander"
    assert not guard.accept(_cmd("pitch_1"), now=0.05) and guard.refused == 1
    assert guard.hold_all() == ["pitch_1"]
    # two controllers of one name: a second trial on the same robot
    assert "2 nodes named /controller" in guard.check_publishers(["/controller", "/controller"])
    # a writer whose node is not discovered yet is judged later, not refused
    assert guard.check_publishers(["/controller", "_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_"]) == ""
    assert guard.unknown and not guard.accept(_cmd("pitch_1"), now=0.9)  # refused until it has a name
    assert guard.check_publishers(["/controller"]) == "" and guard.accept(_cmd("pitch_1"), now=1.0)


@pytest.mark.parametrize("timeout", [0.0, -1.0, float("nan"), float("inf")])
def test_a_timeout_that_disables_the_guard_is_refused(timeout: float) -> None:
    with pytest.raises(CommandGuardError, match="not a positive number"):
        CommandGuard(timeout=timeout, commanders=COMMANDERS)


def test_names_are_qualified() -> None:
    assert qualified("controller") == "/controller"
    assert qualified("controller", "/robot") == "/robot/controller"
    assert qualified("controller", "/robot/") == "/robot/controller"


def test_a_command_without_the_token_refuses_every_command_for_a_while() -> None:
    # the graph lists a new writer only after its first samples can arrive: each sample is judged itself
    guard = CommandGuard(timeout=0.1, commanders=COMMANDERS, token="trial-1")
    assert not guard.check_token("trial-1", now=1.0) and guard.accept(_cmd("pitch_1"), now=1.0)
    assert not guard.stray_active(1.01)
    stray = guard.check_token("", now=1.01)
    assert stray.began and "without this trial's command token" in stray.why and "''" in stray.why
    assert not guard.check_token("", now=1.02).began  # the spell goes on: the joints are held already
    assert guard.stray_active(1.01) and not guard.accept(_cmd("pitch_1"), now=1.02)  # ours too, for now
    assert guard.hold_all() == ["pitch_1"]  # what the node does as the refusal begins
    verdict = guard.verdict(now=1.5)
    assert verdict.fault == "foreign_commander" and not verdict.error and "every joint held" in verdict.message
    assert "'trial-2'" in guard.check_token("trial-2", now=1.6).why  # a second trial's token is a stranger's too
    assert guard.verdict(now=2.55).fault == "foreign_commander"  # STRAY_HOLD after the last one
    assert guard.verdict(now=2.61).fault == "command_timeout"  # held, until the trial's next command
    assert guard.accept(_cmd("pitch_1"), now=2.61) and guard.verdict(now=2.61).fault == ""
    assert guard.refused == 4  # three strangers' commands and one of ours while refusing


def test_without_a_token_the_graph_alone_judges() -> None:
    # a bench's own commander (ros2 run, no launcher) sends no token and needs none
    guard = CommandGuard(timeout=0.1, commanders=COMMANDERS)
    assert not guard.check_token("", now=1.0) and not guard.check_token("anything", now=1.0)
    assert guard.accept(_cmd("pitch_1"), now=1.0) and guard.verdict(now=1.0).fault == ""
