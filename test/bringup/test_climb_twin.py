"""The S2.2 climb on the MuJoCo twin: from behind the bump to the start pose, and a trial started by climbing."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from snake_bringup.climb import Phase
from snake_bringup.engine import Action, Command, Stage
from snake_bringup.inprocess import InProcessError, InProcessTrial, TrialSpec, run_trial
from snake_core.config import SnakeConfig, load_config
from snake_hw.twin import Twin, energy_bound


@pytest.fixture(scope="module")
def config() -> SnakeConfig:
    return load_config()


def active_wheel_contacts(twin: Twin) -> int:
    g = mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_GEOM, "active_wheel")
    return sum(1 for i in range(twin.data.ncon) if g in (twin.data.contact[i].geom1, twin.data.contact[i].geom2))


def test_behind_bump_placement_is_straight_on_the_ground(config: SnakeConfig) -> None:
    twin = Twin(config, "i", 0, placement="behind_bump")
    r = config.robot.wheels.radius
    track = twin.wheel_track()
    gap = config.sim.placement.behind_bump_gap
    assert -gap - config.sim.placement.jitter <= track.x[0] <= -gap + config.sim.placement.jitter
    assert track.x[0] + r < 0.0  # the head wheel is short of the bump's rear edge
    # placed 1 mm up; the unloaded passive wheels hang on their arms down to the ground (S1.4)
    np.testing.assert_allclose(track.z[:10], r, atol=1e-6)
    assert track.z[10] == pytest.approx(r + config.sim.placement.drop, abs=1e-6)  # the active wheel has no arm
    np.testing.assert_allclose(twin.joint_angles(), 0.0, atol=1e-9)


def test_climb_propagates_the_pattern_and_ends_in_the_start_pose(config: SnakeConfig, tmp_path: Path) -> None:
    # the engine's climb stage, run by the in-process runner, watched action by action
    trial = InProcessTrial(TrialSpec("P", "i", 0, tmp_path, record=False, start="climb"), config)
    twin, seq = trial.twin, trial.engine.climb
    assert seq is not None
    r = config.robot.wheels.radius
    # at each propagation: the wheel that triggered it (at the old bump joint) and where it was
    at_trigger: list[tuple[int, float, float]] = []
    aw_contact_while_pushing: list[int] = []
    bump_joints = [(twin.time, seq.bump_joint)]
    last: list[Any] = [seq.bump_joint, seq.phase]

    def on_action(action: Action) -> None:
        if not isinstance(action, Command):
            return
        if seq.phase is Phase.PUSHING:
            aw_contact_while_pushing.append(active_wheel_contacts(twin))
        if seq.bump_joint != last[0] or (seq.phase is not last[1] and seq.phase is Phase.LIFTING):
            wheel = last[0] + 1
            track = twin.wheel_track()
            at_trigger.append((wheel, float(track.x[wheel - 1]), float(track.z[wheel - 1])))
        if seq.bump_joint != bump_joints[-1][1]:
            bump_joints.append((twin.time, seq.bump_joint))
        last[:] = [seq.bump_joint, seq.phase]

    trial.on_action = on_action
    trial.run_setup()
    assert trial.engine.initial_shape is not None
    initial_shape = np.array(trial.engine.initial_shape)

    # one propagation per wheel from wheel 2 to wheel 8 (the last one starts the lift), in order
    assert seq.propagations == config.trial.climb_last_wheel - 1
    assert [j for _, j in bump_joints] == list(range(1, config.trial.climb_last_wheel))
    assert [w for w, _, _ in at_trigger] == list(range(2, config.trial.climb_last_wheel + 1))
    times = [t for t, _ in bump_joints]
    assert all(b > a for a, b in itertools.pairwise(times))
    for wheel, x, z in at_trigger:
        # the wheel is at the bump's rear edge, pressed against it and starting up it, not on the flat
        assert -r <= x <= 0.05, (wheel, x)
        assert z > r + 0.005, (wheel, z)
    assert sum(aw_contact_while_pushing) > 0.9 * len(aw_contact_while_pushing)  # the wheel pushes on the ground

    # the start pose: wheel 8 on the bump's rear slope, wheel 9 behind it, the active wheel lifted and clear
    track = twin.wheel_track()
    assert 0.0 <= track.x[7] <= 0.05 and track.z[7] > r + 0.01
    assert track.x[8] < 0.0
    lift = config.robot.active_wheel.lift_angle
    assert abs(initial_shape[9] - lift) < math.radians(3.0)
    assert seq.phase is Phase.DONE and twin.torque_on.all() and twin.wheel_speed == 0.0
    # then the engine's next stages, at the same tick: the conditions of case i (no load), the controller
    assert trial.engine.stage is Stage.RUNNING and twin.backward_load == 0.0 and trial.loop.running
    assert active_wheel_contacts(twin) == 0
    assert track.z[10] - twin.terrain.height(np.array([track.x[10]]))[0] > r + 0.03
    # the initial shape conforms to the terrain: every passive wheel within a few mm of it
    assert np.all(np.abs(twin.clearance()) < 0.003), twin.clearance()
    assert twin.stalls == 0


def test_a_trial_that_starts_by_climbing(config: SnakeConfig, tmp_path: Path) -> None:
    result = run_trial(TrialSpec("P", "i", 4, tmp_path, max_duration=3.0, start="climb"), config)
    assert result.outcome != "aborted", result.reason
    assert result.duration == pytest.approx(3.0, abs=0.05)
    assert result.initial_shape is not None and len(result.initial_shape) == 10
    assert abs(result.initial_shape[9] - config.robot.active_wheel.lift_angle) < math.radians(3.0)
    # the bent shape over the bump, not the straight robot it started as
    assert max(abs(v) for v in result.initial_shape[:9]) > math.radians(10.0)
    with pytest.raises(InProcessError, match="start"):
        run_trial(TrialSpec("P", "i", 4, tmp_path / "x", max_duration=1.0, start="jump"), config)


def climb_timeline(config: SnakeConfig, tmp_path: Path, seed: int) -> list[float]:
    """When each propagation (and the lift) of an in-process climb of case i came, twin time."""
    trial = InProcessTrial(TrialSpec("P", "i", seed, tmp_path, record=False, start="climb"), config)
    seq = trial.engine.climb
    assert seq is not None
    times: list[float] = []

    def each() -> None:
        if seq.propagations > len(times):
            times.append(trial.twin.time)

    trial.run_setup(each)
    assert trial.engine.ending is None, trial.engine.ending
    return times


def test_the_physics_step_is_fine_enough_for_the_climb(config: SnakeConfig, tmp_path: Path) -> None:
    # The step is a numerical choice, so it is judged by convergence: the climb at the configured step
    # follows the same climb at a quarter of 2 ms. Within half a second of it at every propagation, an
    # eighth of the ~4.2 s between them. At 5 ms the second propagation came 2.9 s early; at 2.5 ms the
    # third came 0.8 s early (wheel 4 knocked onto the flat by the tyre's impacts) and the rest up to
    # 1.5 s late (docs/twin.md, "Step").
    fine = load_config(overrides={"sim.timestep": "0.5 ms"})
    reference = climb_timeline(fine, tmp_path / "fine", 0)
    timeline = climb_timeline(config, tmp_path / "configured", 0)
    assert len(reference) == len(timeline) == config.trial.climb_last_wheel - 1
    late = np.abs(np.array(timeline) - np.array(reference))
    assert late.max() < 0.5, (config.sim.timestep, timeline, reference)


@pytest.mark.parametrize("seed", [9, 16])
def test_the_climb_never_throws_the_robot(config: SnakeConfig, tmp_path: Path, seed: int) -> None:
    # At a 5 ms step these two climbs of case i were thrown by their own impacts (docs/twin.md, "Step"):
    # seed 16 leapt 13 cm clear of the ground at the first propagation (4.2 J), seed 9 slid 15 cm back
    # down the bump and folded (3.2 J), and each climb then stalled; the climbs that went well peaked at
    # 0.2-0.75 J. energy_bound is what the servos can give at most.
    trial = InProcessTrial(TrialSpec("P", "i", seed, tmp_path, record=False, start="climb"), config)
    twin, seq = trial.twin, trial.engine.climb
    assert seq is not None
    peaks: list[tuple[float, float]] = []
    trial.run_setup(lambda: peaks.append((twin.kinetic_energy(), twin.time)))
    peak, bound = max(peaks), energy_bound(config)
    assert peak[0] < bound, f"{peak[0]:.2f} J at {peak[1]:.2f} s (bound {bound:.2f} J); {trial.engine.ending}"
    assert trial.engine.ending is None, trial.engine.ending
    assert seq.phase is Phase.DONE and seq.propagations == config.trial.climb_last_wheel - 1
