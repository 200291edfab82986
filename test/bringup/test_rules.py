"""Each S2.3 end rule fires on a situation that triggers it, and not before."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_bringup import rules
from snake_bringup.rules import Snapshot, TrialRules
from snake_core import shape
from snake_core.config import SnakeConfig, load_config
from snake_core.kinematics import chain_points
from snake_core.signals import HW_ERROR_OVERLOAD
from snake_core.terrain import Terrain


@pytest.fixture(scope="module")
def config() -> SnakeConfig:
    return load_config()


def make_rules(config: SnakeConfig, case: str = "i") -> TrialRules:
    return TrialRules(config.trial, config.robot, Terrain(config.terrain, config.case(case)))


def start_x() -> np.ndarray:
    # wheel 1 ahead of the bump, wheel 8 on its rear slope, as at the start of a trial
    return np.array([0.80, 0.70, 0.60, 0.50, 0.40, 0.30, 0.20, 0.08, -0.02, -0.12])


def heights(terrain: Terrain, x: np.ndarray, radius: float) -> np.ndarray:
    return terrain.height(x) + radius


def snap(t: float, x: np.ndarray, config: SnakeConfig, terrain: Terrain, **kw: object) -> Snapshot:
    defaults: dict[str, object] = {
        "joint_angles": np.zeros(10),
        "hardware_error": np.zeros(10, dtype=np.uint8),
        "link_pitches": np.zeros(11),
        "wheel_x": x,
        "wheel_z": heights(terrain, x, config.robot.wheels.radius),
    }
    defaults.update(kw)
    return Snapshot(t=t, **defaults)  # type: ignore[arg-type]


def test_quiet_forward_motion_does_not_end(config: SnakeConfig) -> None:
    r = make_rules(config)
    for i in range(2000):  # 20 s at 100 Hz, 1 cm/s forward
        assert r.update(snap(i * 0.01, start_x() + i * 0.0001, config, r.terrain)) is None
    assert r.distance == pytest.approx(0.1999, abs=1e-3)


def test_traversed(config: SnakeConfig) -> None:
    r = make_rules(config)
    assert r.update(snap(0.0, start_x(), config, r.terrain)) is None
    finish = r.terrain.finish_x
    # the rearmost support is the tail wheel pair, one link behind wheel 10 (snake_core.shape.rear_support)
    rear = config.robot.links.length[9]
    shifted = start_x() - start_x().min() + finish + rear + 0.001
    assert r.update(snap(49.0, shifted - 0.002, config, r.terrain)) is None  # the tail still over the bump
    ending = r.update(snap(50.0, shifted, config, r.terrain))
    assert ending is not None and ending.outcome == rules.SUCCESS and ending.reason == rules.RULE_TRAVERSED


def test_traversal_needs_every_wheel_past_the_finish(config: SnakeConfig) -> None:
    r = make_rules(config, "v")
    r.update(snap(0.0, start_x(), config, r.terrain))
    x = start_x() - start_x().min() + r.terrain.finish_x - 0.01  # wheel 10 1 cm short, the tail further
    assert r.update(snap(50.0, x, config, r.terrain)) is None
    assert r.terrain.finish_x > Terrain(config.terrain, config.case("i")).finish_x  # case v's bump is further


def test_moved_backward_off_the_bump(config: SnakeConfig) -> None:
    r = make_rules(config, "iii")
    r.update(snap(0.0, start_x(), config, r.terrain))
    # slid back: still on the bump -> no ending yet
    assert r.update(snap(5.0, start_x() - 0.02, config, r.terrain)) is None
    # every wheel clear of the main bump (the robot slid back behind it)
    behind = start_x() - 0.85
    ending = r.update(snap(10.0, behind, config, r.terrain))
    assert ending is not None and ending.reason == rules.RULE_BACKWARD and ending.outcome == rules.FAILURE


def test_propagation_finished(config: SnakeConfig) -> None:
    r = make_rules(config)
    r.update(snap(0.0, start_x(), config, r.terrain))
    ending = r.update(snap(80.0, start_x() + 0.1, config, r.terrain, controller_finished=True))
    assert ending is not None and ending.reason == rules.RULE_FINISHED


def _reared(config: SnakeConfig, lift: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A constructed shape on flat ground: links 5..10 lie flat, links 0..4 rise at ``lift`` from joint 5."""
    lengths = np.asarray(config.robot.links.length)
    r = config.robot.wheels.radius
    phi = np.zeros(11)
    phi[:5] = lift
    phi[10] = -config.robot.active_wheel.lift_angle
    points = chain_points((0.0, 0.0), phi, lengths)
    points -= points[5]  # joint 5 on the ground at x = 0 (wheel 6)
    points[:, 0] -= 0.9  # behind the main bump: only ground under the robot
    points[:, 1] += r
    theta = phi[:-1] - phi[1:]
    return points[:10, 0], points[:10, 1], theta


def test_flip_when_the_centre_of_mass_leaves_the_supports(config: SnakeConfig) -> None:
    # the front half rises about wheel 6; the rear half rests on wheels 6..10 and the tail pair
    x, z, theta = _reared(config, math.radians(60))
    r = make_rules(config)
    assert r.update(snap(0.0, x, config, r.terrain, wheel_z=z, joint_angles=theta)) is None  # CoM over the rear
    # the same body with only the head and wheel 6 on the ground: a bridge whose CoM is between them
    r2 = make_rules(config)
    xs, zs, theta2 = _reared(config, 0.0)
    zs = zs.copy()
    zs[1:5] += 0.02  # wheels 2..5 lifted off (a sag-free bridge): supports wheel 1 and 6..10
    assert r2.update(snap(0.0, xs, config, r2.terrain, wheel_z=zs, joint_angles=theta2)) is None
    # rear up past vertical with the rear section lifted too: only wheel 6 bears, the CoM is ahead of it
    r3 = make_rules(config)
    x3, z3, th3 = _reared(config, math.radians(30))
    z3 = z3.copy()
    z3[6:] += 0.05  # wheels 7..10 and (through theta) the tail lifted: wheel 6 and the head section's none
    ending = r3.update(snap(0.0, x3, config, r3.terrain, wheel_z=z3, joint_angles=th3))
    assert ending is not None and ending.reason.startswith(rules.RULE_FLIP), ending


def test_self_collision_when_links_meet(config: SnakeConfig) -> None:
    lengths = np.asarray(config.robot.links.length)
    # a fold: joints 4 and 5 bent 95 deg each bring link 2 onto link 6
    phi = np.zeros(11)
    phi[:4] = math.radians(190)
    phi[4] = math.radians(95)
    phi[10] = -config.robot.active_wheel.lift_angle
    points = chain_points((0.0, 0.2), phi, lengths)
    assert shape.self_collisions(points, config.robot.links.height, config.robot.wheels.radius)
    r = make_rules(config)
    theta = phi[:-1] - phi[1:]
    ending = r.update(
        Snapshot(t=0.0, joint_angles=theta, hardware_error=np.zeros(10, dtype=np.uint8), link_pitches=phi)
    )
    assert ending is not None and ending.reason.startswith(rules.RULE_COLLISION), ending
    # a joint bent 100 deg alone (the old angle rule's limit) folds nothing onto anything
    phi2 = np.zeros(11)
    phi2[:5] = math.radians(100)
    phi2[10] = -config.robot.active_wheel.lift_angle
    assert not shape.self_collisions(
        chain_points((0.0, 0.2), phi2, lengths), config.robot.links.height, config.robot.wheels.radius
    )


def test_joint_10_lift_is_not_a_collision(config: SnakeConfig) -> None:
    r = make_rules(config)
    theta = np.zeros(10)
    theta[9] = math.radians(120)  # the active-wheel lift joint is not under bending control
    assert r.update(snap(1.0, start_x(), config, r.terrain, joint_angles=theta)) is None


def test_no_progress_after_stall(config: SnakeConfig) -> None:
    r = make_rules(config)
    r.update(snap(0.0, start_x(), config, r.terrain))
    err = np.zeros(10, dtype=np.uint8)
    err[2] = HW_ERROR_OVERLOAD
    t = 0.0
    ending = None
    while ending is None and t < config.trial.stall_wait + 2.0:
        t += 0.1
        ending = r.update(snap(t, start_x(), config, r.terrain, hardware_error=err))
    assert ending is not None and ending.reason == rules.RULE_STALL
    assert t == pytest.approx(0.1 + config.trial.stall_wait, abs=0.15)  # the overload bit appeared at 0.1 s
    assert r.stalls == 1


def test_stall_with_progress_does_not_end(config: SnakeConfig) -> None:
    r = make_rules(config)
    err = np.zeros(10, dtype=np.uint8)
    err[2] = HW_ERROR_OVERLOAD
    for i in range(int((config.trial.stall_wait + 5) / 0.1)):
        assert r.update(snap(i * 0.1, start_x() + i * 0.001, config, r.terrain, hardware_error=err)) is None


def test_stuck_after_periodic_motion(config: SnakeConfig) -> None:
    r = make_rules(config)
    ending = None
    t = 0.0
    while ending is None and t < 60.0:
        t += 0.05
        theta = np.zeros(10)
        theta[1] = math.radians(10) * math.sin(2 * math.pi * t / 4.0)  # 4 s up-and-down cycles
        ending = r.update(snap(t, start_x(), config, r.terrain, joint_angles=theta))
    assert ending is not None and ending.reason == rules.RULE_STUCK
    assert t == pytest.approx(config.trial.stuck_time, abs=0.2)


def test_stuck_without_periodic_motion_waits(config: SnakeConfig) -> None:
    r = make_rules(config)
    for i in range(int(30 / 0.05)):
        assert r.update(snap(i * 0.05, start_x(), config, r.terrain)) is None


def test_timeout(config: SnakeConfig) -> None:
    r = make_rules(config)
    r.update(snap(0.0, start_x(), config, r.terrain))
    ending = r.update(snap(config.trial.max_duration, start_x() + 0.3, config, r.terrain))
    assert ending is not None and ending.reason == rules.RULE_TIMEOUT


def test_rules_work_without_tracking(config: SnakeConfig) -> None:
    r = make_rules(config)
    s = Snapshot(t=0.0, joint_angles=np.zeros(10), hardware_error=np.zeros(10, dtype=np.uint8))
    assert r.update(s) is None
    # the IMU pitches alone give the shape (S1.2): a fold is seen without tracking
    phi = np.zeros(11)
    phi[:4] = math.radians(190)
    phi[4] = math.radians(95)
    ending = r.update(
        Snapshot(t=1.0, joint_angles=np.zeros(10), hardware_error=np.zeros(10, dtype=np.uint8), link_pitches=phi)
    )
    assert ending is not None and ending.reason.startswith(rules.RULE_COLLISION)


def test_abort_is_sticky(config: SnakeConfig) -> None:
    r = make_rules(config)
    r.abort(3.0, "interrupted (SIGINT)")
    ending = r.update(snap(4.0, start_x(), config, r.terrain))
    assert ending is not None and ending.outcome == rules.ABORTED and ending.t == 3.0
