"""snake_core.shape's physical end rules (S2.3) on constructed shapes: statics, geometry, the trackway."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_core import shape
from snake_core.config import SnakeConfig, load_config
from snake_core.kinematics import chain_points
from snake_core.terrain import Terrain


@pytest.fixture(scope="module")
def config() -> SnakeConfig:
    return load_config()


def straight(config: SnakeConfig, head_x: float = 0.0) -> np.ndarray:
    phi = np.zeros(11)
    return chain_points((head_x, config.robot.wheels.radius), phi, config.robot.links.length)


def test_centre_of_mass_of_a_straight_body(config: SnakeConfig) -> None:
    points = straight(config)
    com = shape.centre_of_mass(points, config.robot.links.mass)
    lengths = np.asarray(config.robot.links.length)
    mids = -(np.cumsum(lengths) - lengths / 2)
    expected = float(np.dot(config.robot.links.mass, mids) / sum(config.robot.links.mass))
    assert com[0] == pytest.approx(expected) and com[1] == pytest.approx(config.robot.wheels.radius)


def test_flip_is_the_centre_of_mass_outside_the_supports() -> None:
    assert not shape.flips_over(0.5, [0.0, 1.0])
    assert not shape.flips_over(1.0, [0.0, 1.0])  # over the last support: still balanced
    assert shape.flips_over(1.01, [0.0, 1.0])
    assert shape.flips_over(-0.2, [0.0, 0.3, 1.0])
    assert shape.flips_over(0.0, [])  # nothing holds it


def test_fold_onto_itself_collides_and_a_bend_does_not(config: SnakeConfig) -> None:
    h, r = config.robot.links.height, config.robot.wheels.radius
    lengths = config.robot.links.length
    assert not shape.self_collisions(straight(config), h, r)
    # links 0..3 folded back over links 5.. by joints 4 and 5 (95 deg each)
    phi = np.zeros(11)
    phi[:4] = math.radians(190)
    phi[4] = math.radians(95)
    hits = shape.self_collisions(chain_points((0.0, 0.2), phi, lengths), h, r)
    assert hits and all(a != b for a, b in hits)
    # one joint at 100 deg, the old angle rule's limit, brings no two parts together
    phi = np.zeros(11)
    phi[:5] = math.radians(100)
    assert not shape.self_collisions(chain_points((0.0, 0.2), phi, lengths), h, r)


def test_the_circle_cut_finds_the_pairs_every_separating_axis_test_finds(config: SnakeConfig) -> None:
    h, r = config.robot.links.height, config.robot.wheels.radius
    lengths = config.robot.links.length
    rng = np.random.default_rng(4)
    found = 0
    for _ in range(300):
        phi = np.concatenate([[0.0], -np.cumsum(rng.uniform(-2.2, 2.2, 10))])
        points = chain_points((0.0, 0.3), phi, lengths)
        rects = shape._rectangles(points, h / 2.0)
        i, j = np.triu_indices(len(lengths), k=2)
        touching = ~shape._separated_pairs(rects[i], rects[j])
        every = {(f"link_{a}", f"link_{b}") for a, b in zip(i[touching], j[touching], strict=True)}
        links = {hit for hit in shape.self_collisions(points, h, r) if hit[0].startswith("link_")}
        assert links == every
        found += bool(every)
    assert found > 30  # the random folds do collide, often


def test_wheels_two_joints_apart_meet_when_the_joint_between_closes(config: SnakeConfig) -> None:
    r = config.robot.wheels.radius
    length = config.robot.links.length[0]
    # wheels 3 and 5 (joints 2 and 4) are 2 L cos(theta / 2) apart across joint 3
    closing = 2.0 * math.degrees(math.acos(r / length))
    for theta, collides in ((closing - 2.0, False), (closing + 2.0, True)):
        phi = np.zeros(11)
        phi[:3] = math.radians(theta)
        hits = shape.self_collisions(chain_points((0.0, 0.5), phi, config.robot.links.length), 0.001, r)
        assert (("wheel_3", "wheel_5") in hits) is collides, theta


def test_traversed_when_the_rear_passes_the_last_bump(config: SnakeConfig) -> None:
    for case in ("i", "v"):
        terrain = Terrain(config.terrain, config.case(case))
        assert terrain.finish_x == pytest.approx(terrain.bumps[-1].x1)  # no margin
        tail_to_head = sum(config.robot.links.length[:10])
        head = terrain.finish_x + tail_to_head
        points = straight(config, head + 0.001)
        assert shape.rear_support(points) == pytest.approx(terrain.finish_x + 0.001)  # the tail pair
        assert shape.traversed(shape.rear_support(points), terrain.finish_x)
        points = straight(config, head - 0.001)
        assert not shape.traversed(shape.rear_support(points), terrain.finish_x)


def test_points_from_tracked_wheels_match_the_chain(config: SnakeConfig) -> None:
    phi = np.array([0.3, 0.1, -0.2, -0.4, -0.4, 0.0, 0.2, 0.5, 0.1, 0.0, -1.2])
    points = chain_points((0.7, 0.1), phi, config.robot.links.length)
    theta = phi[:-1] - phi[1:]
    rebuilt = shape.points_from_wheels(points[:10, 0], points[:10, 1], theta, config.robot.links.length)
    np.testing.assert_allclose(rebuilt, points, atol=1e-12)
    with pytest.raises(shape.ShapeError):
        shape.points_from_wheels(points[:9, 0], points[:9, 1], theta, config.robot.links.length)
