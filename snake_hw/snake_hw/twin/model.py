"""The MuJoCo model of the robot on the trackway, generated from config (docs/twin.md, "Model")."""

from __future__ import annotations

import math
from dataclasses import dataclass

from snake_core.config import CaseConfig, SnakeConfig
from snake_core.terrain import Bump, Terrain

# The active wheel's own mass, taken out of link 10's mass (S1.2: link 10 is the whole module).
ACTIVE_WHEEL_MASS = 0.05

# Collision filters: terrain geoms have contype 1, robot wheels conaffinity 1, so only wheel-terrain
# pairs are tested (no self contact, no terrain-terrain).
_TERRAIN = 'contype="1" conaffinity="0"'
_WHEEL = 'contype="0" conaffinity="1"'
_VISUAL = 'contype="0" conaffinity="0" group="2"'


@dataclass(frozen=True)
class ModelOptions:
    """What goes into the model beyond the case: used by the tests' and benches' experiments."""

    flat_ground: bool = False  # no bumps and no plate (S1.3 drag experiment, weight check)
    gravity: bool = True  # False: a bench rig without gravity (torque-speed and hold tests)
    drag_mass: float = 0.0  # kg hanging from the tail over a pulley (S1.3), 0 for none
    clamp_link: int | None = None  # link welded where it was placed, as on the S1.5 calibration beam


def _f(x: float) -> str:
    return f"{x:.9g}"


def _vec(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def _box_inertia(mass: float, lx: float, ly: float, lz: float) -> str:
    return _vec(mass * (ly * ly + lz * lz) / 12, mass * (lx * lx + lz * lz) / 12, mass * (lx * lx + ly * ly) / 12)


def _terrain_geoms(config: SnakeConfig, case: CaseConfig, options: ModelOptions) -> list[str]:
    """Ground and bumps whose cross-section at y = 0 is exactly snake_core.terrain's profile."""
    geoms = [f'<geom name="ground" type="plane" size="0 0 1" {_TERRAIN} friction="0 0 0"/>']
    if options.flat_ground:
        return geoms
    terrain = Terrain(config.terrain, case, with_plate=True, resolution=0.01)
    for i, bump in enumerate(terrain.bumps):
        geoms.append(_bump_geom("main_bump" if i == 0 else "extra_bump", bump))
    if terrain.plate is not None:
        # the leaning plate (snake_core.terrain.lean_plate): a box whose underside is the plate's line
        pl = terrain.plate
        a = pl.angle
        length = math.hypot(pl.x_ground - pl.x_top, pl.z_top)
        t = pl.thickness
        cx = (pl.x_ground + pl.x_top) / 2 + t / 2 * math.sin(a)
        cz = pl.z_top / 2 + t / 2 * math.cos(a)
        # rotation about +y by a takes the box's x axis to (cos a, 0, -sin a): the plate falls toward +x
        quat = _vec(math.cos(a / 2), 0, math.sin(a / 2), 0)
        geoms.append(
            f'<geom name="plate" type="box" pos="{_vec(cx, 0, cz)}" size="{_vec(length / 2, 0.5, t / 2)}" quat="{quat}" '
            f'{_TERRAIN} friction="0 0 0"/>'
        )
    return geoms


def _bump_geom(name: str, bump: Bump) -> str:
    centre = (bump.x0 + bump.x1) / 2
    if bump.shape == "cap":
        # A capsule along y is a cylinder near y = 0: its circle through the bump's two edges and apex
        # is the cap; the part below z = 0 lies under the ground and is never reached.
        r = bump.radius
        return (
            f'<geom name="{name}" type="capsule" pos="{_vec(centre, 0, bump.height - r)}" size="{_vec(r, 1.0)}" '
            f'quat="{_vec(math.cos(math.pi / 4), math.sin(math.pi / 4), 0, 0)}" {_TERRAIN} friction="0 0 0"/>'
        )
    # Half-ellipse profile (snake_core.terrain): an ellipsoid long in y has that cross-section at y = 0.
    half = (bump.x1 - bump.x0) / 2
    return (
        f'<geom name="{name}" type="ellipsoid" pos="{_vec(centre, 0, 0)}" size="{_vec(half, 1.0, bump.height)}" '
        f'{_TERRAIN} friction="0 0 0"/>'
    )


@dataclass(frozen=True)
class ServoGains:
    """The XM430 drive as MuJoCo terms (docs/twin.md, "Servos")."""

    kp: float  # N*m/rad, position P term (inside the drive limit)
    kd: float  # N*m*s/rad, position D term (inside the drive limit)
    ki: float  # N*m/(rad*s), position I term
    back_emf: float  # N*m*s/rad, the motor's speed-torque slope less the gear viscous loss (outside the limit)
    drive_limit: float  # N*m, motor torque at full PWM and zero speed: output stall torque + gear Coulomb friction


def servo_gains(config: SnakeConfig) -> ServoGains:
    """The drive's gains from the e-manual and the data sheet line at the supply voltage.

    The XM430's position PID turns an error in encoder pulses into PWM (KPP = P/128, KPI = I/65536,
    KPD = D/16 per e-manual, output limited at PWM Limit); PWM drives the DC motor, whose torque at the
    output is stall_torque * duty - (stall_torque / no_load_speed) * speed, gear losses included: the
    data sheet's stall torque and no-load speed are measured at the horn. The motor side therefore
    carries the gear Coulomb friction on top of the stall torque, and a back-EMF slope that with the
    gear viscous loss makes the data sheet's slope. The D and I terms are taken per 1 ms servo tick.
    """
    servo = config.sim.servo
    m = config.motors
    per_rad = servo.encoder_ticks / (2 * math.pi)
    limit = servo.stall_torque + servo.friction
    per_pwm = limit / servo.pwm_limit
    kp = per_pwm * (m.position_p_gain / 128.0) * per_rad
    kd = per_pwm * (m.position_d_gain / 16.0) * per_rad * 1e-3
    ki = per_pwm * (m.position_i_gain / 65536.0) * per_rad / 1e-3
    back_emf = max(servo.stall_torque / servo.no_load_speed - servo.damping, 0.0)
    return ServoGains(kp, kd, ki, back_emf, limit)


def build_mjcf(config: SnakeConfig, case: CaseConfig, options: ModelOptions | None = None) -> str:
    """The MJCF text of the robot (links 0..10, docs/conventions.md) on the case's trackway."""
    options = options or ModelOptions()
    robot = config.robot
    sim = config.sim
    servo = sim.servo
    r = robot.wheels.radius
    mu = robot.wheels.friction
    width, height = robot.links.width, robot.links.height
    c = sim.contact
    solref = _vec(c.solref_timeconst, c.solref_dampratio)
    solimp = _vec(*c.solimp)
    wheel_attrs = (
        f'{_WHEEL} condim="3" friction="{_vec(mu, 0, 0)}" solref="{solref}" solimp="{solimp}" margin="{_f(c.margin)}"'
    )
    lengths, masses = robot.links.length, robot.links.mass

    def link_body(k: int) -> str:
        length = lengths[k]
        mass = masses[k] - (ACTIVE_WHEEL_MASS if k == robot.n_links - 1 else 0.0)
        parts = [f'<body name="link_{k}" pos="{_vec(-lengths[k - 1] if k else 0.0, 0, 0)}">']
        if k == 0:
            # Planar root: the head's x, z and pitch phi_0 (hinge about -y, so qpos is nose-up positive).
            parts += [
                '<joint name="root_x" type="slide" axis="1 0 0"/>',
                '<joint name="root_z" type="slide" axis="0 0 1"/>',
                '<joint name="root_pitch" type="hinge" axis="0 -1 0"/>',
            ]
        else:
            # Joint k about +y: qpos = theta_k = phi_{k-1} - phi_k (docs/conventions.md).
            lo, hi = robot.joint_limits.lower[k - 1], robot.joint_limits.upper[k - 1]
            parts.append(
                f'<joint name="pitch_{k}" type="hinge" axis="0 1 0" limited="true" range="{_vec(lo, hi)}" '
                f'armature="{_f(servo.armature)}" damping="{_f(servo.damping)}" frictionloss="{_f(servo.friction)}"/>'
            )
        parts.append(
            f'<inertial pos="{_vec(-length / 2, 0, 0)}" mass="{_f(mass)}" '
            f'diaginertia="{_box_inertia(mass, length, width, height)}"/>'
        )
        parts.append(
            f'<geom name="body_{k}" type="box" pos="{_vec(-length / 2, 0, 0)}" '
            f'size="{_vec(length / 2, width / 2, height / 2)}" {_VISUAL} mass="0"/>'
        )
        if k < robot.n_wheels:
            # Wheel k+1 at this link's anterior end (S1.4: its centre is at the joint when loaded).
            parts.append(f'<geom name="wheel_{k + 1}" type="sphere" size="{_f(r)}" {wheel_attrs} mass="0"/>')
        elif c.tail_wheel:
            parts.append(f'<geom name="tail_wheel" type="sphere" size="{_f(r)}" {wheel_attrs} mass="0"/>')
        if k == robot.n_links - 1:
            ra = robot.active_wheel.diameter / 2
            parts += [
                f'<body name="active_wheel" pos="{_vec(-length, 0, 0)}">',
                f'<joint name="active_wheel" type="hinge" axis="0 1 0" damping="0.001" armature="{_f(servo.active_wheel_armature)}"/>',
                f'<inertial pos="0 0 0" mass="{_f(ACTIVE_WHEEL_MASS)}" diaginertia="{_vec(*(ACTIVE_WHEEL_MASS * ra * ra / 2,) * 3)}"/>',
                f'<geom name="active_wheel" type="sphere" size="{_f(ra)}" {_WHEEL} condim="3" '
                f'friction="{_vec(c.active_wheel_friction, 0, 0)}" solref="{solref}" solimp="{solimp}" mass="0"/>',
                "</body>",
            ]
        return "\n".join(parts)

    bodies = "\n".join(link_body(k) for k in range(robot.n_links)) + "\n" + "</body>" * robot.n_links
    gains = servo_gains(config)
    lim = gains.drive_limit
    # the drive: position (or current) loop inside the PWM limit; the back-EMF slope is joint damping
    # that the Twin switches on with torque (docs/twin.md, "Servos")
    actuators = [
        f'<general name="pitch_{j}" joint="pitch_{j}" biastype="affine" gainprm="{_f(gains.kp)}" '
        f'biasprm="{_vec(0, -gains.kp, -gains.kd)}" forcelimited="true" forcerange="{_vec(-lim, lim)}"/>'
        for j in range(1, robot.n_pitch + 1)
    ]
    g = servo.active_wheel_gain
    actuators.append(
        f'<general name="active_wheel" joint="active_wheel" biastype="affine" gainprm="{_f(g)}" biasprm="{_vec(0, 0, -g)}" '
        f'forcelimited="true" forcerange="{_vec(-servo.active_wheel_torque, servo.active_wheel_torque)}"/>'
    )
    drag = ""
    equality = ""
    if options.drag_mass > 0:
        # S1.3 rig: the string over the pulley ties the hanging mass's height to the robot's x.
        drag = (
            '<body name="drag_weight" pos="0 0.5 1.0"><joint name="drag_weight" type="slide" axis="0 0 1"/>'
            f'<inertial pos="0 0 0" mass="{_f(options.drag_mass)}" diaginertia="1e-4 1e-4 1e-4"/></body>'
        )
        equality = '<equality><joint joint1="drag_weight" joint2="root_x" polycoef="0 1 0 0 0"/></equality>'
    if options.clamp_link is not None:
        # The pose is filled in after placement (Twin), since MuJoCo would otherwise weld at qpos0.
        equality += (
            f'<equality><weld name="clamp" body1="link_{options.clamp_link}" relpose="0 0 0 1 0 0 0"/></equality>'
        )
    return f"""<mujoco model="vertical_bending_snake">
<compiler angle="radian" autolimits="true"/>
<option timestep="{_f(sim.timestep)}" gravity="0 0 {-9.81 if options.gravity else 0.0}" integrator="implicitfast"
  cone="{c.cone}" impratio="{_f(c.impratio)}" iterations="{sim.solver_iterations}" ls_iterations="10"
  noslip_iterations="{c.noslip_iterations}"/>
<size memory="4M"/>
<worldbody>
{chr(10).join(_terrain_geoms(config, case, options))}
{bodies}
{drag}
</worldbody>
{equality}
<actuator>
{chr(10).join(actuators)}
</actuator>
</mujoco>
"""
