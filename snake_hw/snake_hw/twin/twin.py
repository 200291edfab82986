"""The physics twin: the robot on the trackway in MuJoCo behind the hardware's read()/write() (docs/twin.md)."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from snake_core.config import SnakeConfig
from snake_core.kinematics import imu_pitch_from_link, link_pitches_from_imu, quaternion_from_imu_pitch, wrap
from snake_core.signals import (
    HW_ERROR_OVERLOAD,
    MODE_CURRENT,
    MODE_POSITION,
    MODE_VELOCITY,
    MODES,
    ContactReadings,
    ImuReading,
    JointCommand,
    LinkPitchEstimate,
    MotorReadings,
    WheelTrack,
)
from snake_core.terrain import Terrain
from snake_hw.twin.model import ModelOptions, build_mjcf, servo_gains
from snake_hw.twin.placement import lay_behind_bump, lay_on_terrain, lay_straight
from snake_hw.twin.sensors import FsrBoard

FloatArray = NDArray[np.float64]

ANCHOR_WHEEL = 8  # S2.2: the third wheel from the tail rests on the bump
ACTIVE_WHEEL = "active_wheel"


class TwinError(Exception):
    """A request the twin cannot carry out (unknown joint, bad mode, bad case)."""


@dataclass
class TwinReadings:
    """Everything that fell due since the last read(), oldest first."""

    motors: list[MotorReadings] = field(default_factory=list)
    contacts: list[ContactReadings] = field(default_factory=list)
    imu: list[ImuReading] = field(default_factory=list)
    link_pitches: list[LinkPitchEstimate] = field(default_factory=list)
    tracks: list[WheelTrack] = field(default_factory=list)


@dataclass(frozen=True)
class Trip:
    """One overload shutdown."""

    time: float
    joint: str


class _Stream:
    """Samples at n / rate seconds, each on the first physics step at or after it."""

    def __init__(self, rate: float, dt: float) -> None:
        self.rate = rate
        self.dt = dt
        self.n = 0

    def due_step(self) -> int:
        return math.ceil(self.n / self.rate / self.dt - 1e-9)

    def advance_to(self, step: int) -> None:
        while self.due_step() < step:
            self.n += 1


class Twin:
    """The robot and trackway of one case, seeded; see docs/twin.md for the API and the chosen numbers.

    ``placement``: "trackway" lays the robot over the main bump with wheel 8 on it (S2.2);
    "straight" lays it straight on the ground with the head wheel at ``head_x`` (S1.3 experiments).
    ``simulate_ros``: add the DDS hops of the ROS graph to the readings and commands (in process, and in
    lockstep where the graph's hops take no simulated time); False where they are real (docs/twin.md).
    """

    def __init__(
        self,
        config: SnakeConfig,
        case: str = "i",
        seed: int | None = None,
        *,
        placement: str = "trackway",
        head_x: float = 0.0,
        head_z: float | None = None,
        options: ModelOptions | None = None,
        simulate_ros: bool = True,
    ) -> None:
        try:
            self.case = config.case(case)
        except KeyError as exc:
            raise TwinError(str(exc)) from exc
        if placement not in ("trackway", "straight", "behind_bump"):
            raise TwinError(f"placement {placement!r} is not 'trackway', 'straight' or 'behind_bump'")
        self.config = config
        self.case_name = case
        self.seed = config.sim.seed if seed is None else seed
        self.options = options or ModelOptions()
        self.placement = placement
        self.head_x = head_x
        self.head_z = head_z
        robot = config.robot
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(config, self.case, self.options))
        self.data = mujoco.MjData(self.model)
        self.dt = float(self.model.opt.timestep)
        self.terrain = Terrain(config.terrain, self.case, with_plate=False)
        self.terrain_with_plate = Terrain(config.terrain, self.case, with_plate=True)
        m = self.model

        def jid(name: str) -> int:
            return int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name))

        def bid(name: str) -> int:
            return int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name))

        def gid(name: str) -> int:
            return int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name))

        n = robot.n_pitch
        self.pitch_names = robot.pitch_names
        self.yaw_names = tuple(f"yaw_{j}" for j in range(1, n))
        self.motor_names = self.pitch_names + self.yaw_names
        self.motor_ids = tuple(config.motors.pitch_ids) + tuple(config.motors.yaw_ids)
        n_yaw = len(self.yaw_names)
        self._yaw_zeros = np.zeros(n_yaw)
        self._yaw_modes = np.full(n_yaw, MODE_POSITION, dtype=np.uint8)
        self._yaw_errors = np.zeros(n_yaw, dtype=np.uint8)
        self._all_valid = np.ones(len(self.motor_names), dtype=bool)
        self._temperature = np.full(len(self.motor_names), config.sim.servo.temperature)
        self._voltage = np.full(len(self.motor_names), config.motors.supply_voltage)
        joints = [jid(name) for name in self.pitch_names]
        self._qadr = np.array([m.jnt_qposadr[j] for j in joints])
        self._dadr = np.array([m.jnt_dofadr[j] for j in joints])
        self._n = n
        self._act = np.arange(n)
        # joint name -> pitch index 0..9, -1 for the active wheel, -2 for a yaw joint
        self._code = {name: i for i, name in enumerate(self.pitch_names)}
        self._code[ACTIVE_WHEEL] = -1
        self._codes: dict[tuple[str, ...], NDArray[np.int_]] = {}
        # per name set: where its pitch goals sit in a command, their joints, and whether it names the wheel
        self._routes: dict[tuple[str, ...], tuple[NDArray[np.intp], NDArray[np.int_], bool]] = {}
        self._code.update({f"yaw_{j}": -2 for j in range(1, n)})
        self._aw_act = n
        self._aw_dof = int(m.jnt_dofadr[jid(ACTIVE_WHEEL)])
        self._root = np.array([m.jnt_qposadr[jid(name)] for name in ("root_x", "root_z", "root_pitch")])
        self._link_bodies = np.array([bid(f"link_{k}") for k in range(robot.n_links)])
        self._aw_body = bid(ACTIVE_WHEEL)
        self._tail_body = bid(f"link_{robot.n_links - 1}")
        # geom id -> wheel index 0..9 (wheel k+1), -1 for other geoms
        self._wheel_of_geom = np.full(m.ngeom, -1, dtype=int)
        for k in range(robot.n_wheels):
            self._wheel_of_geom[gid(f"wheel_{k + 1}")] = k
        self._plate_geom = gid("plate")
        self._wheel_bodies = self._link_bodies[: robot.n_wheels]
        self._track_bodies = np.append(self._wheel_bodies, self._aw_body)
        self._imu_body = int(self._link_bodies[robot.imu.link])
        self.wheel_names = (*robot.wheel_names, ACTIVE_WHEEL)

        servo = config.sim.servo
        self.gains = servo_gains(config)
        self.kp, self.ki = self.gains.kp, self.gains.ki
        # the velocity loop (mode 1) is not used on the pitch joints; a stiff-enough stand-in
        self.kv_velocity = self.gains.kd + servo.stall_torque / servo.no_load_speed
        self.stall_torque = servo.stall_torque
        self.drive_limit = self.gains.drive_limit
        self._gear_damping = servo.damping
        self.k_tau = config.motors.torque_constant
        self.lower = np.array(robot.joint_limits.lower)
        self.upper = np.array(robot.joint_limits.upper)
        self.tick = 2 * math.pi / servo.encoder_ticks

        self.rng = np.random.default_rng(self.seed)
        self.fsr = FsrBoard(config, self.rng)
        self._motor_stream = _Stream(config.motors.rate, self.dt)
        self._sensor_stream = _Stream(config.sensors.rate, self.dt)
        self._track_stream = _Stream(config.sim.tracking_rate, self.dt)
        self._step = 0
        self._next_event = 0
        self._overload_pending = False
        self._overload_torque = config.sim.servo.overload_fraction * self.drive_limit
        self._out = TwinReadings()
        self._contact_seq = 0
        self._last_positions: FloatArray | None = None
        self.last_contact_truth = np.zeros(robot.n_wheels)
        self.trips: list[Trip] = []
        self.initial_shape: FloatArray | None = None
        self.backward_load = 0.0
        self.plate_present = self._plate_geom >= 0
        self.lockstep_timeouts = 0
        timing = config.sim.timing
        self.timing = timing
        self.simulate_ros = simulate_ros
        # the hops' jitter has its own stream, so the sensor noise of a seed does not depend on it
        self._hop_rng = np.random.default_rng([self.seed, 0x70F])
        self._motor_queue: deque[tuple[float, MotorReadings]] = deque()
        self._sensor_queue: deque[tuple[float, ContactReadings, ImuReading, LinkPitchEstimate]] = deque()
        self._pending: deque[tuple[int, JointCommand, NDArray[np.int_]]] = deque()
        self._reset_servos()
        self._place()

    # ----- state ---------------------------------------------------------------------------------

    @property
    def time(self) -> float:
        return self._step * self.dt

    @property
    def stalls(self) -> int:
        """Overload trips so far."""
        return len(self.trips)

    def _reset_servos(self) -> None:
        n = self.config.robot.n_pitch
        self.mode = np.full(n, MODE_POSITION, dtype=np.uint8)
        self.torque_on = np.zeros(n, dtype=bool)
        self.hw_error = np.zeros(n, dtype=np.uint8)
        self.goal_position = np.zeros(n)
        self.goal_current = np.zeros(n)
        self.goal_velocity = np.zeros(n)
        self._overload = np.zeros(n)
        self._integral = np.zeros(n)
        self._saved_torque = np.zeros(n, dtype=bool)
        self.wheel_speed = 0.0

    def _place(self) -> None:
        """Lay the robot on the terrain (placement jitter from the seed), joint 10 lifted (S2.2)."""
        robot = self.config.robot
        r = robot.wheels.radius
        lift = robot.active_wheel.lift_angle
        if self.placement == "straight":
            z = r if self.head_z is None else self.head_z
            points, theta = lay_straight(self.head_x, z, robot.links.length, lift)
        elif self.placement == "behind_bump":
            # S2.2: straight behind the bump, to climb it with the active wheel (docs/twin.md)
            p = self.config.sim.placement
            gap = p.behind_bump_gap + float(self.rng.uniform(-p.jitter, p.jitter))
            points, theta = lay_behind_bump(gap, r, robot.links.length)
        else:
            p = self.config.sim.placement
            x = p.wheel8_x + float(self.rng.uniform(-p.jitter, p.jitter))
            terrain = self.terrain_with_plate if self.plate_present else self.terrain
            points, theta = lay_on_terrain(terrain, r, robot.links.length, ANCHOR_WHEEL, x, lift)
        d = self.data
        mujoco.mj_resetData(self.model, d)
        drop = self.config.sim.placement.drop
        d.qpos[self._root] = points[0, 0], points[0, 1] + drop, math.atan2(*(points[0] - points[1])[::-1])
        d.qpos[self._qadr] = theta
        if self.options.drag_mass > 0:
            d.qpos[self.model.jnt_qposadr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "drag_weight")]] = (
                d.qpos[self._root[0]]
            )
        mujoco.mj_forward(self.model, d)
        if self.options.clamp_link is not None:
            # weld relpose: the world's pose in the clamped link's frame, so the weld holds it where it is
            eq = int(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_EQUALITY, "clamp"))
            b = int(self._link_bodies[self.options.clamp_link])
            rot = d.xmat[b].reshape(3, 3)
            self.model.eq_data[eq, 3:6] = -rot.T @ d.xpos[b]
            quat = np.zeros(4)
            mujoco.mju_negQuat(quat, d.xquat[b])
            self.model.eq_data[eq, 6:10] = quat
        self.goal_position[:] = theta
        # Joint 10 holds the active wheel lifted; the bending joints start limp (S2.2).
        self.torque_on[-1] = True
        self._apply()
        # the forward pass above ran with the model's default (position-mode) gains, so the first motor
        # reading would report stall currents on the limp servos; recompute with the servos as set
        mujoco.mj_forward(self.model, d)

    def reset(self) -> None:
        """Back to the placement before settling (time keeps running; the plate is put back)."""
        self._reset_servos()
        self._pending.clear()
        self._motor_queue.clear()
        self._sensor_queue.clear()
        self.initial_shape = None
        self.set_backward_load(0.0)
        if self._plate_geom >= 0:
            self._set_plate(True)
        self._place()

    # ----- the start sequence (S2.2-S2.3) ---------------------------------------------------------

    def start(self, settle_time: float | None = None) -> FloatArray:
        """``settle`` then ``apply_conditions``: the whole start sequence at once (a trial's engine does them as stages).

        Returns the initial shape theta_1..theta_10 (rad, as the encoders report it).
        """
        shape = self.settle(settle_time)
        self.apply_conditions()
        return shape

    def settle(self, settle_time: float | None = None) -> FloatArray:
        """Settle with the bending joints limp, record the shape, torque back on; returns the shape (rad)."""
        self.set_torque(self.pitch_names[:-1], False)
        self.step(self.config.trial.settle_time if settle_time is None else settle_time)
        shape = self._quantise(self.data.qpos[self._qadr])
        self.initial_shape = shape
        self.set_torque((), True)
        return shape.copy()

    def apply_conditions(self, remove_plate: bool = True, backward_load: float | None = None) -> None:
        """The case's trial conditions (S2.3): the plate removed (case iv), the backward load on (ii, iii), in N."""
        if remove_plate:
            self.remove_plate()
        self.set_backward_load(self.case.backward_load if backward_load is None else backward_load)

    def _set_plate(self, present: bool) -> None:
        """The plate's contact switched on or off: MuJoCo cannot delete a geom, but can stop testing it."""
        self.model.geom_contype[self._plate_geom] = 1 if present else 0
        self.plate_present = present

    def remove_plate(self) -> None:
        if self._plate_geom >= 0:
            self._set_plate(False)

    def set_backward_load(self, force: float) -> None:
        """A horizontal pull toward -x on the active-wheel axle (the pulley string, S2.3), in N."""
        if not math.isfinite(force) or force < 0:
            raise TwinError(f"backward load {force!r} N is not a non-negative number")
        self.backward_load = force
        if force == 0.0:
            self.data.xfrc_applied[self._tail_body] = 0.0

    def _update_load(self) -> None:
        if self.backward_load == 0.0:
            return
        d = self.data
        f = np.array([-self.backward_load, 0.0, 0.0])
        arm = d.xpos[self._aw_body] - d.xipos[self._tail_body]
        d.xfrc_applied[self._tail_body, :3] = f
        d.xfrc_applied[self._tail_body, 3:] = np.cross(arm, f)

    # ----- servos --------------------------------------------------------------------------------

    def _apply(self) -> None:
        """Write the servo state into the actuators' gains (on a torque or mode change only)."""
        m = self.model
        live = self.torque_on & (self.hw_error == 0)
        pos = live & (self.mode == MODE_POSITION)
        cur = live & (self.mode == MODE_CURRENT)
        vel = live & (self.mode == MODE_VELOCITY)
        self._live, self._pos, self._cur, self._vel = live, pos, cur, vel
        # position goals only (the usual trial): ctrl is the masked goal, no current or velocity terms
        self._pos_only = not (cur.any() or vel.any())
        self._pos_mask = pos.astype(float)
        self._all_position = bool((self.mode == MODE_POSITION).all())
        # the servo-state columns of the motor readings change only here (prebuilt once per change)
        n_yaw = len(self.yaw_names)
        self._mode_column = np.concatenate((self.mode, self._yaw_modes))
        self._torque_column = np.concatenate((self.torque_on, np.ones(n_yaw, dtype=bool)))
        self._error_column = np.concatenate((self.hw_error, self._yaw_errors))
        self._alert_column = np.concatenate((self.hw_error != 0, self._yaw_errors.astype(bool)))
        g = self.gains
        m.actuator_gainprm[self._act, 0] = pos * self.kp + cur * 1.0 + vel * self.kv_velocity
        m.actuator_biasprm[self._act, 1] = pos * -self.kp
        # inside the PWM limit: the position D term; the current and velocity loops cancel the back-EMF
        # (they raise the PWM to hold their goal) until the drive saturates
        m.actuator_biasprm[self._act, 2] = pos * -g.kd + cur * g.back_emf + vel * (g.back_emf - self.kv_velocity)
        # a driven winding brakes with its back-EMF; a servo with torque off leaves it open
        m.dof_damping[self._dadr] = self._gear_damping + live * g.back_emf
        self._back_emf = live * g.back_emf
        self._apply_ctrl()

    def _apply_ctrl(self) -> None:
        """Write the goals into ctrl (vectorised; runs per command, not per physics step)."""
        d = self.data
        target = self.goal_position + self._integral / self.kp if self.ki > 0 else self.goal_position
        if self._pos_only:
            np.multiply(self._pos_mask, target, out=d.ctrl[: self._n])
        else:
            # the current loop's goal torque; the actuator's force range is the drive limit (PWM at 100 %)
            torque = self.k_tau * self.goal_current
            d.ctrl[: self._n] = self._pos * target + self._cur * torque + self._vel * self.goal_velocity
        d.ctrl[self._aw_act] = self.wheel_speed

    def _quantise(self, theta: FloatArray) -> FloatArray:
        out: FloatArray = np.round(np.asarray(theta) / self.tick) * self.tick
        return out

    def _check_overload(self, elapsed: float) -> None:
        """A drive held at its PWM limit for overload_time shuts down (addr 70 bit 5, docs/twin.md "Overload").

        The e-manual's Overload Error detects a persistent load beyond the maximum output; the Shutdown
        register (addr 63, default 0x34) includes bit 5, so torque goes off until a reboot. The time at
        the limit is a leaky count: time below it drains the count at the same rate.
        """
        force = self.data.actuator_force[: self._n]
        if self.ki > 0:
            err = self.goal_position - self.data.qpos[self._qadr]
            self._integral = np.where(self._pos, self._integral + self.ki * err * elapsed, 0.0)
            self._apply_ctrl()
        if not self._overload_pending and float(np.abs(force).max()) < self._overload_torque:
            return
        saturated = (np.abs(force) >= self._overload_torque) & self._live
        self._overload = np.where(saturated, self._overload + elapsed, np.maximum(self._overload - elapsed, 0.0))
        self._overload_pending = bool(self._overload.any())
        tripped = np.flatnonzero(self._overload >= self.config.sim.servo.overload_time)
        if tripped.size:
            for i in tripped:
                self.trips.append(Trip(self.time, self.pitch_names[i]))
            self.hw_error[tripped] |= HW_ERROR_OVERLOAD
            self._saved_torque[tripped] = self.torque_on[tripped]
            self.torque_on[tripped] = False
            self._overload[tripped] = 0.0
            self._apply()

    def _names_to_index(self, names: Sequence[str]) -> tuple[list[int], bool, list[str]]:
        """Pitch indices, whether the active wheel is named, and yaw names (held straight, no state)."""
        pitch: list[int] = []
        wheel = False
        yaw: list[str] = []
        for name in names:
            if name in self.pitch_names:
                pitch.append(self.pitch_names.index(name))
            elif name == ACTIVE_WHEEL:
                wheel = True
            elif name in self.yaw_names:
                yaw.append(name)
            else:
                raise TwinError(f"unknown joint {name!r}; joints are pitch_1..pitch_10, yaw_1..yaw_9, active_wheel")
        return pitch, wheel, yaw

    def _hop(self) -> float:
        """One simulated DDS hop (s): the configured latency plus an exponential tail; 0 when the hops are real."""
        if not self.simulate_ros:
            return 0.0
        t = self.timing
        return t.ros_hop + (float(self._hop_rng.exponential(t.ros_hop_jitter)) if t.ros_hop_jitter > 0 else 0.0)

    def write(self, command: JointCommand) -> None:
        """Send goals (rad, A or rad/s by mode) the way the bus node does; bad input raises, changes nothing.

        The goals reach the servos when the next 31 Hz bus cycle that starts after they arrive (after the
        simulated DDS hop) has read the states and written them (Sync Write): docs/twin.md, "Timing".
        """
        codes = self._check_command(command)
        arrive = self.time + self._hop()
        rate = self.config.motors.rate
        cycle = math.ceil(arrive * rate - 1e-9) / rate
        act = cycle + self.timing.bus_read + self.timing.bus_write
        step = max(math.ceil(act / self.dt - 1e-9), self._step)
        self._pending.append((step, command, codes))
        self._next_event = min(self._next_event, step)

    def _check_command(self, command: JointCommand) -> NDArray[np.int_]:
        """What the bus node refuses: a bad command is rejected whole (ValueError or TwinError); its joint codes."""
        goals = np.asarray(command.goal, dtype=float)
        modes = np.asarray(command.mode, dtype=np.uint8)
        if not (len(command.name) == modes.size == goals.size) or not (
            np.isfinite(goals).all() and ((modes == 0) | (modes == 1) | (modes == 3)).all()
        ):
            command.check()  # names the joint and what was wrong
        codes = self._codes.get(command.name)
        if codes is None:
            try:
                codes = np.array([self._code[name] for name in command.name], dtype=int)
            except KeyError as exc:
                raise TwinError(
                    f"unknown joint {exc.args[0]!r}; joints are pitch_1..pitch_10, yaw_1..yaw_9, active_wheel"
                ) from None
            if len(self._codes) < 64:  # a controller sends one name set; a stray sender cannot grow it
                self._codes[command.name] = codes
        wheel = codes == -1
        if wheel.any() and np.any(modes[wheel] != MODE_VELOCITY):
            raise TwinError("joint active_wheel: the active wheel takes velocity goals (mode 1)")
        return codes

    def _apply_command(self, command: JointCommand, codes: NDArray[np.int_]) -> None:
        """The goals of a checked command (``codes`` from _check_command) act now; a mode change switches the servo."""
        if self._position_goals(command, codes):
            return
        goals = np.asarray(command.goal, dtype=float)
        modes = np.asarray(command.mode, dtype=np.uint8)
        wheel = codes == -1
        if wheel.any():
            self.wheel_speed = float(goals[wheel][-1])
        sel = codes >= 0
        idx, modes, goals = codes[sel], modes[sel], goals[sel]
        changed = modes != self.mode[idx]
        if changed.any():
            # A mode change restarts the servo's loop from where it is (the bus node's switch, addr 11).
            ci = idx[changed]
            self.mode[ci] = modes[changed]
            self.goal_position[ci] = self.data.qpos[self._qadr[ci]]
            self.goal_current[ci] = 0.0
            self.goal_velocity[ci] = 0.0
            self._integral[ci] = 0.0
        p = modes == MODE_POSITION
        ip = idx[p]
        self.goal_position[ip] = np.minimum(np.maximum(goals[p], self.lower[ip]), self.upper[ip])
        c = modes == MODE_CURRENT
        limit = self.config.motors.current_limit
        self.goal_current[idx[c]] = np.minimum(np.maximum(goals[c], -limit), limit)
        v = modes == MODE_VELOCITY
        self.goal_velocity[idx[v]] = goals[v]
        if changed.any():
            self._apply()
        else:
            self._apply_ctrl()

    def _position_goals(self, command: JointCommand, codes: NDArray[np.int_]) -> bool:
        """The controller's usual tick, in fewer steps: position goals for pitch servos already in position mode.

        The yaw joints it names are held straight (no state), as in the general path of _apply_command,
        which this gives bit for bit; False (nothing done) for any other command.
        """
        goals = np.asarray(command.goal, dtype=float)
        modes = np.asarray(command.mode, dtype=np.uint8)
        route = self._routes.get(command.name)
        if route is None:
            route = (np.flatnonzero(codes >= 0), codes[codes >= 0], bool((codes == -1).any()))
            if len(self._routes) < 64:
                self._routes[command.name] = route
        at, joints, names_wheel = route
        if not (
            goals.size == codes.size == modes.size
            and joints.size > 0
            and not names_wheel
            and self._all_position
            and not (modes[at] != MODE_POSITION).any()
            and math.isfinite(float(goals[at].sum()))  # NaN or inf anywhere makes the sum non-finite
        ):
            return False
        self.goal_position[joints] = np.minimum(np.maximum(goals[at], self.lower[joints]), self.upper[joints])
        self._apply_ctrl()
        return True

    def set_torque(self, names: Sequence[str], enable: bool) -> tuple[bool, str]:
        """Torque Enable (addr 64) for the named joints, all when empty. A servo in error stays off until a reboot."""
        pitch, wheel, _ = self._names_to_index(names)
        idx = np.arange(self.config.robot.n_pitch) if not names else np.array(pitch, dtype=int)
        refused = [self.pitch_names[i] for i in idx if enable and self.hw_error[i]]
        for i in idx:
            if self.hw_error[i]:
                continue
            if enable and not self.torque_on[i]:
                # No jump on enable: the goal starts at the present position.
                self.goal_position[i] = self.data.qpos[self._qadr[i]]
                self._integral[i] = 0.0
            self.torque_on[i] = enable
        if wheel or not names:
            self.wheel_speed = self.wheel_speed if enable else 0.0
        self._apply()
        if refused:
            return False, "hardware error, reboot first: " + ", ".join(refused)
        return True, ""

    def reboot(self, names: Sequence[str] = ()) -> list[str]:
        """Reboot (0x08) the named servos, or every one in error; mode, goals and torque are restored."""
        pitch, _, _ = self._names_to_index(names)
        idx = [i for i in range(self.config.robot.n_pitch) if self.hw_error[i]] if not names else pitch
        for i in idx:
            self.hw_error[i] = 0
            self._overload[i] = 0.0
            self._integral[i] = 0.0
            if self._saved_torque[i]:
                self.torque_on[i] = True
                self._saved_torque[i] = False
        self._apply()
        return [self.pitch_names[i] for i in idx]

    def set_mode(self, names: Sequence[str], mode: int) -> None:
        """Operating Mode (addr 11): torque off, change, restore; position goals start at the present angle."""
        if mode not in MODES:
            raise TwinError(f"operating mode {mode} is not one of {MODES}")
        pitch, _, _ = self._names_to_index(names)
        idx = range(self.config.robot.n_pitch) if not names else pitch
        q = self.data.qpos[self._qadr]
        for i in idx:
            self.mode[i] = mode
            self.goal_position[i] = q[i]
            self.goal_current[i] = 0.0
            self.goal_velocity[i] = 0.0
            self._integral[i] = 0.0
        self._apply()

    # ----- time ----------------------------------------------------------------------------------

    def step(self, duration: float) -> None:
        """Advance by ``duration`` s (rounded to physics steps), sampling every stream that falls due."""
        target = self._step + max(round(duration / self.dt), 0)
        m, d = self.model, self.data
        while True:
            if self._next_event <= self._step:
                while self._pending and self._pending[0][0] <= self._step:
                    _, cmd, codes = self._pending.popleft()
                    self._apply_command(cmd, codes)
                self._sample_due()
                continue
            if self._step >= target:
                break
            chunk = min(self._next_event, target) - self._step
            if self.backward_load:
                self._update_load()
            mujoco.mj_step(m, d, nstep=chunk)
            self._step += chunk
            self._check_overload(chunk * self.dt)

    def _sample_due(self) -> None:
        now = self._step
        if self._motor_stream.due_step() <= now:
            self._sample_motors()
            self._motor_stream.n += 1
        if self._sensor_stream.due_step() <= now:
            self._sample_sensors()
            self._sensor_stream.n += 1
        if self._track_stream.due_step() <= now:
            self._sample_track()
            self._track_stream.n += 1
        self._next_event = min(s.due_step() for s in (self._motor_stream, self._sensor_stream, self._track_stream))
        if self._pending:
            self._next_event = min(self._next_event, self._pending[0][0])

    def read(self) -> TwinReadings:
        """The records that reached the host since the last read (docs/twin.md, "Timing"), oldest first."""
        now = self.time + 1e-9
        out = self._out
        mq, sq = self._motor_queue, self._sensor_queue
        while mq and mq[0][0] <= now:
            out.motors.append(mq.popleft()[1])
        while sq and sq[0][0] <= now:
            _, contact, imu, pitches = sq.popleft()
            out.contacts.append(contact)
            out.imu.append(imu)
            out.link_pitches.append(pitches)
        self._out = TwinReadings()
        return out

    # ----- sampling ------------------------------------------------------------------------------

    def _sample_motors(self) -> None:
        d = self.data
        n = self._n
        servo = self.config.sim.servo
        vstep, cstep = servo.velocity_step, servo.current_step
        # yaw servos are held straight in position mode: zero angle, speed and current
        values = np.zeros((4, len(self.motor_names)))
        position, velocity, current, effort = values
        position[:n] = np.round(d.qpos[self._qadr] / self.tick) * self.tick
        velocity[:n] = np.round(d.qvel[self._dadr] / vstep) * vstep
        # the winding's current: the drive's torque less the back-EMF braking (the gear losses are after it)
        motor_torque = d.actuator_force[:n] - self._back_emf * d.qvel[self._dadr]
        current[:n] = np.round(motor_torque / self.k_tau / cstep) * cstep
        effort[:n] = self.k_tau * current[:n]
        self._last_positions = position[:n]
        # stamped when the Sync Read completes, published after the cycle's Sync Write (bus_node)
        stamp = self.time + self.timing.bus_read
        deliver = stamp + self.timing.bus_write + self._hop()
        self._motor_queue.append(
            (
                max(deliver, self._motor_queue[-1][0] if self._motor_queue else -math.inf),
                MotorReadings(
                    stamp=stamp,
                    name=self.motor_names,
                    id=self.motor_ids,
                    valid=self._all_valid.copy(),
                    position=position,
                    velocity=velocity,
                    current=current,
                    effort=effort,
                    operating_mode=self._mode_column.copy(),
                    torque_enabled=self._torque_column.copy(),
                    hardware_error=self._error_column.copy(),
                    alert=self._alert_column.copy(),
                    temperature=self._temperature.copy(),
                    voltage=self._voltage.copy(),
                ),
            )
        )

    def kinetic_energy(self) -> float:
        """Kinetic energy of the model now, bodies and rotor armatures (½ q̇ᵀ M q̇), J: ground truth."""
        mv = np.zeros(self.model.nv)
        mujoco.mj_mulM(self.model, self.data, mv, self.data.qvel)
        return 0.5 * float(self.data.qvel @ mv)

    def wheel_contact_forces(self) -> FloatArray:
        """World (x, z) terrain reaction on each passive wheel 1..10, N (ground truth, S3.2).

        Each link body carries exactly one wheel geom and nothing else collides, so the body's
        external contact force is its wheel's (mj_rnePostConstraint fills cfrc_ext: torque, force).
        """
        mujoco.mj_rnePostConstraint(self.model, self.data)
        out: FloatArray = self.data.cfrc_ext[self._wheel_bodies][:, [3, 5]]
        return out

    def wheel_normal_forces(self) -> FloatArray:
        """Each wheel's terrain reaction projected on its link's normal (what its FSR pair feels, S1.4), N >= 0."""
        f = self.wheel_contact_forces()
        xmat = self.data.xmat[self._link_bodies[: self.config.robot.n_wheels]]
        normal = xmat[:, [2, 8]]  # the link's z axis (x and z components): (-sin phi, cos phi)
        out: FloatArray = np.maximum(np.sum(f * normal, axis=1), 0.0)
        return out

    def link_pitches(self) -> FloatArray:
        """True phi_0..phi_10 (rad)."""
        xmat = self.data.xmat[self._link_bodies]
        out: FloatArray = np.arctan2(xmat[:, 6], xmat[:, 0])
        return out

    def _sample_sensors(self) -> None:
        truth = self.wheel_normal_forces()
        self.last_contact_truth = truth
        volts = self.fsr.voltages(truth)
        left, right = self.fsr.convert(volts)
        force = left + right
        board = self.time
        # the bridge stamps a line when it arrives: after the board's ADC sweep and the serial line
        t = board + self.timing.bridge_latency
        contact = ContactReadings(
            stamp=t,
            sequence=self._contact_seq,
            board_time=board,
            force=force,
            force_left=left,
            force_right=right,
            voltage_left=volts[0::2].copy(),
            voltage_right=volts[1::2].copy(),
            contact=force > 0.0,
        )
        self._contact_seq += 1
        imu = self.config.robot.imu
        xm = self.data.xmat[self._imu_body]
        phi_link = math.atan2(xm[6], xm[0]) + float(self.rng.normal(0.0, self.config.sim.noise.imu_pitch))
        phi_imu = imu_pitch_from_link(wrap(phi_link), imu.offset)
        imu_reading = ImuReading(stamp=t, orientation=quaternion_from_imu_pitch(phi_imu), pitch=phi_imu)
        theta = self._last_positions if self._last_positions is not None else self._quantise(self.data.qpos[self._qadr])
        pitches = LinkPitchEstimate(stamp=t, imu_pitch=phi_imu, pitch=link_pitches_from_imu(phi_imu, theta, imu.offset))
        deliver = max(t + self._hop(), self._sensor_queue[-1][0] if self._sensor_queue else -math.inf)
        self._sensor_queue.append((deliver, contact, imu_reading, pitches))

    def wheel_track(self) -> WheelTrack:
        """Wheel centres now (wheel_1..wheel_10, active_wheel), the stand-in for ArUco tracking (S2.4).

        S1.4: a wheel not pressed against the terrain hangs on its arm up to ``robot.wheels.arm_travel``
        below its joint, along the link's normal, or less where the terrain stops it; pressed, its
        centre is at the joint. The arm is light and turns freely, so this changes where the wheel is
        seen, not the forces (docs/twin.md, "Sensors").
        """
        xpos = self.data.xpos
        x = xpos[self._track_bodies, 0].copy()
        z = xpos[self._track_bodies, 2].copy()
        travel = self.config.robot.wheels.arm_travel
        if travel > 0.0:
            n = self.config.robot.n_wheels
            free = self.wheel_normal_forces() <= 0.0
            if free.any():
                terrain = self.terrain_with_plate if self.plate_present else self.terrain
                # the gap under the wheel, vertically: on the trackway's slopes it differs from the
                # normal gap by less than the 3 mm travel's cosine error, and it is cheap
                gap = z[:n][free] - self.config.robot.wheels.radius - terrain.height(x[:n][free])
                drop = np.clip(gap, 0.0, travel)
                normal = self.data.xmat[self._wheel_bodies[free]][:, [2, 8]]  # the link's z axis (x, z)
                x[:n][free] -= drop * normal[:, 0]
                z[:n][free] -= drop * normal[:, 1]
        return WheelTrack(stamp=self.time, name=self.wheel_names, x=x, z=z)

    def _sample_track(self) -> None:
        self._out.tracks.append(self.wheel_track())

    def joint_angles(self) -> FloatArray:
        """True theta_1..theta_10 (rad)."""
        out: FloatArray = self.data.qpos[self._qadr].copy()
        return out

    def clearance(self) -> FloatArray:
        """Closest distance from each passive wheel to the terrain, minus the wheel radius (S3.1.2), m."""
        tr = self.wheel_track()
        terrain = self.terrain_with_plate if self.plate_present else self.terrain
        near = terrain.closest(tr.x[:-1], tr.z[:-1])
        out: FloatArray = near.distance - self.config.robot.wheels.radius
        return out


def energy_bound(config: SnakeConfig) -> float:
    """The most kinetic energy the pitch servos can give the robot, J (docs/twin.md, "Step").

    Every rotor at the no-load speed, and the whole robot as fast as one joint at that speed swings a
    link's tip: more than any real motion, so a twin above it has been thrown by its own numerics.
    """
    servo, robot = config.sim.servo, config.robot
    tip = servo.no_load_speed * max(robot.links.length)
    rotors = robot.n_pitch * 0.5 * servo.armature * servo.no_load_speed**2
    return rotors + 0.5 * sum(robot.links.mass) * tip**2
