"""The URDF from config: it parses with urdf_parser_py, and its kinematics are the twin's MJCF kinematics."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from urdf_parser_py.urdf import URDF

from snake_core.config import load_config
from snake_core.kinematics import imu_pitch_from_link, quaternion_from_imu_pitch
from snake_core.robot_state import Pose, fit_base, tracked_chain_points
from snake_core.urdf import BASE_LINK, IMU_FRAME, JointTree, base_transform, robot_urdf
from snake_hw.twin.model import build_mjcf

N_CONFIGS = 1000
TOL = 1e-4  # m: 0.1 mm


def _rot_rpy(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _rot_axis(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def _tree_order(joints: list, root: str) -> list:  # type: ignore[type-arg]
    """Joints ordered parent before child."""
    known, order, pending = {root}, [], list(joints)
    while pending:
        ready = [j for j in pending if j.parent in known]
        assert ready, "the joints do not form a tree"
        for j in ready:
            known.add(j.child)
            order.append(j)
            pending.remove(j)
    return order


def _library_fk(robot: URDF, order: list, base: np.ndarray, q: dict[str, float]) -> dict[str, np.ndarray]:  # type: ignore[type-arg]
    """World 4x4 of every link, from the joints as urdf_parser_py read them (matrices, not our quaternions)."""
    out = {robot.get_root(): base}
    for joint in order:
        local = np.eye(4)
        origin = joint.origin
        local[:3, :3] = _rot_rpy(*(origin.rpy if origin and origin.rpy else [0, 0, 0]))
        local[:3, 3] = origin.xyz if origin and origin.xyz else [0, 0, 0]
        if joint.type in ("revolute", "continuous"):
            motion = np.eye(4)
            motion[:3, :3] = _rot_axis(np.array(joint.axis, dtype=float), q[joint.name])
            local = local @ motion
        out[joint.child] = out[joint.parent] @ local
    return out


def _base_matrix(x: float, z: float, phi0: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = _rot_axis(np.array([0.0, 1.0, 0.0]), -phi0)
    m[:3, 3] = (x, 0.0, z)
    return m


def _pose_matrix(p: Pose) -> np.ndarray:
    x, y, z, w = p.rotation
    m = np.eye(4)
    m[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    m[:3, 3] = p.translation
    return m


@pytest.fixture(scope="module")
def config():  # type: ignore[no-untyped-def]
    return load_config()


def test_urdf_parses_with_the_ros_library_and_names_every_part(config) -> None:  # type: ignore[no-untyped-def]
    robot = URDF.from_xml_string(robot_urdf(config))
    assert robot.get_root() == BASE_LINK
    links = {link.name for link in robot.links}
    assert {f"link_{k}" for k in range(11)} <= links
    assert {f"wheel_{k}" for k in range(1, 11)} | {"tail_wheel", "active_wheel", IMU_FRAME} <= links
    pitch = {j.name: j for j in robot.joints if j.type == "revolute"}
    assert sorted(pitch) == sorted(config.robot.pitch_names)
    for k, name in enumerate(config.robot.pitch_names):
        assert pitch[name].limit.lower == pytest.approx(config.robot.joint_limits.lower[k])
        assert pitch[name].limit.upper == pytest.approx(config.robot.joint_limits.upper[k])
        assert pitch[name].axis == [0.0, 1.0, 0.0]
    by_name = {link.name: link for link in robot.links}
    total = sum(link.inertial.mass for link in robot.links if link.inertial is not None)
    assert total == pytest.approx(config.robot.total_mass)
    for k in range(11):
        link = by_name[f"link_{k}"]
        assert link.visual is not None and link.collision is not None
        assert link.inertial.inertia.ixx > 0
    assert by_name["wheel_1"].collision.geometry.radius == pytest.approx(config.robot.wheels.radius)


def test_urdf_follows_the_config_when_lengths_and_masses_change(config) -> None:  # type: ignore[no-untyped-def]
    links = dataclasses.replace(config.robot.links, length=(0.12,) * 10 + (0.09,), mass=(0.3,) * 10 + (0.6,))
    changed = dataclasses.replace(config, robot=dataclasses.replace(config.robot, links=links))
    robot = URDF.from_xml_string(robot_urdf(changed))
    j = {joint.name: joint for joint in robot.joints}
    assert j["pitch_3"].origin.xyz == pytest.approx([-0.12, 0.0, 0.0])
    assert j["active_wheel_mount"].origin.xyz == pytest.approx([-0.09, 0.0, 0.0])
    assert sum(link.inertial.mass for link in robot.links if link.inertial) == pytest.approx(3.6)


def test_urdf_and_mjcf_forward_kinematics_agree_on_1000_random_configurations(config) -> None:  # type: ignore[no-untyped-def]
    urdf = robot_urdf(config)
    library = URDF.from_xml_string(urdf)
    tree = JointTree(urdf)
    order = _tree_order(list(library.joints), library.get_root())
    model = mujoco.MjModel.from_xml_string(build_mjcf(config, config.case("i")))
    data = mujoco.MjData(model)
    names = config.robot.pitch_names
    qadr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in names]
    root = [
        model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)]
        for n in ("root_x", "root_z", "root_pitch")
    ]
    bodies = {f"link_{k}": mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"link_{k}") for k in range(11)}
    bodies["active_wheel"] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "active_wheel")
    # each wheel's geom centre in MuJoCo against the URDF wheel frame
    geoms = {f"wheel_{k}": mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"wheel_{k}") for k in range(1, 11)}
    geoms["tail_wheel"] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tail_wheel")
    rng = np.random.default_rng(12)
    lo, hi = np.array(config.robot.joint_limits.lower), np.array(config.robot.joint_limits.upper)
    imu_body = bodies[f"link_{config.robot.imu.link}"]
    worst = 0.0
    for _ in range(N_CONFIGS):
        theta = rng.uniform(lo, hi)
        x, z, phi0 = rng.uniform(-1, 1), rng.uniform(0, 0.5), rng.uniform(-math.pi, math.pi)
        data.qpos[:] = 0
        data.qpos[root] = x, z, phi0
        data.qpos[qadr] = theta
        mujoco.mj_kinematics(model, data)
        q = dict(zip(names, theta, strict=True))
        q.update({f"wheel_{k}_arm": 0.0 for k in range(1, 11)})  # arms up: the wheel at the joint, as in the MJCF
        frames = _library_fk(library, order, _base_matrix(x, z, phi0), q)
        # our own transforms (what the TF publisher sends) composed the same way
        ours = {BASE_LINK: _pose_matrix(Pose(*_as_pose(base_transform(x, z, phi0))))}
        transforms = {tr.child: tr for tr in tree.fixed_transforms() + tree.moving_transforms(q)}
        for joint in order:
            tr = transforms[joint.child]
            ours[tr.child] = ours[tr.parent] @ _pose_matrix(Pose(tr.translation, tr.rotation))
        for name, b in bodies.items():
            for fk in (frames, ours):
                worst = max(worst, float(np.max(np.abs(fk[name][:3, 3] - data.xpos[b]))))
                assert np.allclose(fk[name][:3, :3], data.xmat[b].reshape(3, 3), atol=1e-9)
        for name, g in geoms.items():
            for fk in (frames, ours):
                worst = max(worst, float(np.max(np.abs(fk[name][:3, 3] - data.geom_xpos[g]))))
        # the IMU frame is the orientation the twin reports for that link's pitch (S1.2)
        xm = data.xmat[imu_body]
        w, qx, qy, qz = quaternion_from_imu_pitch(
            imu_pitch_from_link(math.atan2(xm[6], xm[0]), config.robot.imu.offset)
        )
        expect = _pose_matrix(Pose((0, 0, 0), (qx, qy, qz, w)))[:3, :3]
        assert np.allclose(frames[IMU_FRAME][:3, :3], expect, atol=1e-9)
        assert np.allclose(ours[IMU_FRAME][:3, :3], expect, atol=1e-9)
    assert worst < TOL, f"URDF and MJCF differ by {worst * 1e3:.4f} mm"


def _as_pose(tr):  # type: ignore[no-untyped-def]
    return tr.translation, tr.rotation


def test_base_fit_recovers_the_pose_exactly_and_spreads_quantisation(config) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(3)
    lengths = config.robot.links.length
    lo, hi = np.array(config.robot.joint_limits.lower), np.array(config.robot.joint_limits.upper)
    for _ in range(200):
        theta = rng.uniform(lo, hi) * 0.5
        x, z, phi0 = rng.uniform(-1, 1), rng.uniform(0, 0.5), rng.uniform(-3, 3)
        model = tracked_chain_points(theta, lengths)
        c, s = math.cos(phi0), math.sin(phi0)
        seen = model @ np.array([[c, s], [-s, c]]) + (x, z)
        fx, fz, fphi = fit_base(theta, lengths, seen[:, 0], seen[:, 1])
        assert (fx, fz) == pytest.approx((x, z), abs=1e-12)
        assert math.remainder(fphi - phi0, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(Exception, match="finite"):
        fit_base(np.zeros(10), lengths, [math.nan] * 10 + [0.0], [0.0] * 11)


def test_arm_drops_are_found_from_the_tracked_wheels(config) -> None:  # type: ignore[no-untyped-def]
    from snake_core.robot_state import fit_base_and_arms

    rng = np.random.default_rng(5)
    lengths = config.robot.links.length
    travel = config.robot.wheels.arm_travel
    for _ in range(100):
        theta = rng.uniform(-0.5, 0.5, 10)
        x, z, phi0 = rng.uniform(-1, 1), rng.uniform(0, 0.5), rng.uniform(-0.5, 0.5)
        drops = np.where(rng.random(10) < 0.5, rng.uniform(0, travel, 10), 0.0)
        phi = np.concatenate([[0.0], -np.cumsum(theta)])
        normal = np.stack([-np.sin(phi[:10]), np.cos(phi[:10])], axis=1)
        model = tracked_chain_points(theta, lengths)
        model[:10] -= drops[:, None] * normal
        c, s = math.cos(phi0), math.sin(phi0)
        seen = model @ np.array([[c, s], [-s, c]]) + (x, z)
        fx, fz, fphi, found = fit_base_and_arms(theta, lengths, seen[:, 0], seen[:, 1], travel)
        # a drop shared by every hanging wheel looks like a move of the whole body, so the pose is only
        # known to within the arm's travel; what TF shows, joint plus drop, is the tracked wheel
        assert abs(fx - x) < travel and abs(fz - z) < travel and abs(fphi - phi0) < 0.01
        assert np.all((found >= 0) & (found <= travel))
        c, s = math.cos(fphi), math.sin(fphi)
        rebuilt = tracked_chain_points(theta, lengths)
        rebuilt[:10] -= found[:, None] * normal
        rebuilt = rebuilt @ np.array([[c, s], [-s, c]]) + (fx, fz)
        assert np.abs(rebuilt - seen).max() < 5e-4


def test_arm_fit_on_floats_matches_the_fit_written_with_arrays(config) -> None:  # type: ignore[no-untyped-def]
    """fit_base_and_arms' split sums give, fit by fit, what fit_base on the shifted joints gives."""
    from snake_core.robot_state import DROP_SETTLED, fit_base_and_arms

    rng = np.random.default_rng(11)
    lengths = config.robot.links.length
    travel = config.robot.wheels.arm_travel

    def reference(theta, x, z, initial, iterations):  # type: ignore[no-untyped-def]
        phi = np.concatenate([[0.0], -np.cumsum(theta)])
        normal = np.stack([-np.sin(phi[:10]), np.cos(phi[:10])], axis=1)
        drops = np.clip(initial, 0.0, travel)
        for _ in range(iterations):
            shift = np.zeros((11, 2))
            shift[:10] = -drops[:, None] * normal
            bx, bz, bphi = fit_base(theta, lengths, x, z, shift)
            c, s = math.cos(bphi), math.sin(bphi)
            joints = tracked_chain_points(theta, lengths)[:10] @ np.array([[c, s], [-s, c]]) + (bx, bz)
            turned = normal @ np.array([[c, s], [-s, c]])
            off = np.sum((np.column_stack([x, z])[:10] - joints) * turned, axis=1)
            new = np.clip(np.where(np.isnan(off), 0.0, -off), 0.0, travel)
            settled = np.all(np.abs(new - drops) <= DROP_SETTLED)
            drops = new
            if settled:
                break
        return bx, bz, bphi, drops

    for trial in range(200):
        theta = rng.uniform(-0.5, 0.5, 10)
        model = tracked_chain_points(theta, lengths)
        x, z = model[:, 0] + rng.normal(0, 0.002, 11), model[:, 1] - rng.uniform(0, travel, 11)
        if trial % 3 == 0:
            x[rng.integers(0, 10)] = math.nan  # a wheel the tracking lost
        initial = rng.uniform(-0.001, travel + 0.001, 10)
        iterations = int(rng.integers(1, 11))
        got = fit_base_and_arms(theta, lengths, x, z, travel, iterations=iterations, initial=initial)
        want = reference(theta, x, z, initial, iterations)
        assert got[:3] == pytest.approx(want[:3], abs=1e-12)
        np.testing.assert_allclose(got[3], want[3], atol=1e-12)
