"""The ROS-free Dynamixel bus client on dynamixel-sdk: start-up checks, one read and one write per cycle, faults."""

from __future__ import annotations

import contextlib
import fcntl
import math
import os
import select
import termios
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import serial
from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, GroupSyncWrite, PacketHandler, PortHandler

from snake_core.config.hardware import MotorsConfig
from snake_core.config.robot import RobotConfig
from snake_core.signals import (
    HW_ERROR_OVERHEATING,
    HW_ERROR_OVERLOAD,
    MODE_CURRENT,
    MODE_POSITION,
    MODE_VELOCITY,
    JointCommand,
    MotorReadings,
)
from snake_hw.dynamixel import control_table as ct
from snake_hw.dynamixel.protocol import ERROR_ALERT, ProtocolError, decode_fast_sync_status, signed, u16, u32

STARTUP_SLACK_MS = 20.0
ROLE_PITCH = "pitch"
ROLE_YAW = "yaw"
ROLE_WHEEL = "wheel"
MODE_NAMES = {MODE_CURRENT: "current", MODE_VELOCITY: "velocity", MODE_POSITION: "position"}
ALLOWED_MODES = {ROLE_PITCH: (MODE_POSITION, MODE_CURRENT), ROLE_YAW: (MODE_POSITION,), ROLE_WHEEL: (MODE_VELOCITY,)}
# a hung-up tty raises any of these, termios.error from tcflush among them
SERIAL_ERRORS = (serial.SerialException, OSError, termios.error)


class BusError(Exception):
    """The bus cannot do what was asked: a servo is missing or wrong, the port is lost, or a goal is bad.

    ``fault`` is the short code of docs/safety.md (port_lost, port_busy, chain_break:<id>, ...), or ''.
    """

    def __init__(self, message: str, fault: str = "") -> None:
        super().__init__(message)
        self.fault = fault


FAULT_PORT_LOST = "port_lost"
FAULT_PORT_BUSY = "port_busy"


def port_holders(port: str) -> list[str]:
    """'pid (name)' of every other process that has ``port`` open: what a busy port's message names."""
    target = os.path.realpath(port)
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            fds = list((entry / "fd").iterdir())
            if any(os.path.realpath(fd) == target for fd in fds):
                name = (entry / "comm").read_text().strip()
                found.append(f"pid {entry.name} ({name})")
        except OSError:
            continue
    return found


def set_latency_timer(port: str, seconds: float) -> tuple[float, str]:
    """Ask the USB-serial driver for a short latency timer; return the latency in effect and what happened."""
    tty = os.path.basename(os.path.realpath(port))
    path = Path("/sys/bus/usb-serial/devices") / tty / "latency_timer"
    want = max(1, round(seconds * 1000.0))
    if not path.exists():
        return 0.0, f"{port} ({os.path.realpath(port)}) is not a USB-serial device: it has no latency timer to set"
    try:
        current = int(path.read_text().strip())
    except (OSError, ValueError) as exc:
        return 0.016, f"cannot read {path} ({exc}); reply timeouts assume 16 ms"
    if current == want:
        return want / 1000.0, f"latency timer of {tty} is {want} ms"
    try:
        path.write_text(f"{want}\n")
        current = int(path.read_text().strip())
    except (OSError, ValueError) as exc:
        return current / 1000.0, (
            f"cannot set the latency timer of {tty} to {want} ms ({exc}); it stays {current} ms, which caps the "
            "cycle rate: install the udev rule of docs/hardware.md"
        )
    return current / 1000.0, f"latency timer of {tty} set to {current} ms"


class _Port(PortHandler):  # type: ignore[misc]
    """The SDK's port, counting bytes, with reply timeouts from the real latency and no busy spinning."""

    is_open: bool
    tx_time_per_byte: float

    def __init__(self, name: str, latency: float) -> None:
        super().__init__(name)
        self.latency_ms = latency * 1000.0
        self.slack_ms = 0.0  # extra reply wait while bringing the bus up, where no cycle deadline runs
        self.bytes_out = 0
        self.bytes_in = 0

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 - SDK name
        # The SDK assumes its 16 ms LATENCY_TIMER; with the timer at 1 ms a silent servo costs ~4 ms, not 34.
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 3.0 + self.slack_ms

    def readPort(self, length: int) -> Any:  # noqa: N802 - SDK name
        # The SDK polls a timeout=0 port in a loop; wait on the descriptor instead so a reply wait costs no CPU.
        if self.ser.in_waiting == 0:
            select.select([self.ser.fileno()], [], [], 0.0005)
        data = self.ser.read(length)
        self.bytes_in += len(data)
        return data

    def drain(self) -> int:
        """Discard what arrives until the line has been quiet for a while; returns the bytes dropped.

        Protocol 2.0 replies carry no request number: after a request needed a retry, the late reply of
        an earlier attempt would be taken for the next request to that servo (seen under CI load at start-up:
        the Firmware Version read as the Baud Rate). Quiet means three times the start-up slack (60
        ms); at most 0.25 s.
        """
        quiet = max(0.005, 3.0 * self.slack_ms / 1000.0)
        dropped = 0
        end = time.monotonic() + 0.25
        while time.monotonic() < end:
            ready, _, _ = select.select([self.ser.fileno()], [], [], quiet)
            if not ready:
                break
            data = self.ser.read(max(1, self.ser.in_waiting))
            dropped += len(data)
            self.bytes_in += len(data)
        return dropped

    def writePort(self, packet: Any) -> Any:  # noqa: N802 - SDK name
        written = self.ser.write(bytes(packet))
        self.bytes_out += written or 0
        return written

    def setupPort(self, cflag_baud: int) -> bool:  # noqa: N802 - SDK name
        # One bus node per bus: two would both execute every command. pyserial's exclusive=True takes an
        # flock(LOCK_EX|LOCK_NB) on the tty (other processes' opens fail at once); TIOCEXCL then refuses
        # further opens of the tty by anyone without CAP_SYS_ADMIN, even those that never take the flock.
        if self.is_open:
            self.closePort()
        try:
            self.ser = serial.Serial(
                port=self.port_name, baudrate=self.baudrate, bytesize=serial.EIGHTBITS, timeout=0, exclusive=True
            )
        except serial.SerialException as exc:
            if "exclusively lock" in str(exc):
                holders = port_holders(self.port_name)
                raise BusError(
                    f"the Dynamixel port {self.port_name} is in use by "
                    + (", ".join(holders) if holders else "another process")
                    + ": a second bus node on one bus would double every command; stop the other one first",
                    FAULT_PORT_BUSY,
                ) from exc
            raise
        with contextlib.suppress(OSError):
            fcntl.ioctl(self.ser.fileno(), termios.TIOCEXCL)
        self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True


@dataclass
class Servo:
    """What the client knows of one servo: its joint, mode, goals and last readings."""

    joint: ct.JointMap
    role: str
    lower: float
    upper: float
    mode: int
    torque: bool = False
    torque_wanted: bool = False
    goal_position: float = 0.0  # rad
    goal_current: float = 0.0  # A
    goal_velocity: float = 0.0  # rad/s
    current_limit: float = 0.0  # A, min(config, Current Limit addr 38)
    model: int = 0
    firmware: int = 0
    valid: bool = False
    position: float = 0.0
    velocity: float = 0.0
    current: float = 0.0
    error: int = 0  # last status error byte
    hardware_error: int = 0
    temperature: float = math.nan
    voltage: float = math.nan
    misses: int = 0  # consecutive cycles without a usable answer
    last_seen: float = -math.inf
    last_problem: str = ""

    @property
    def name(self) -> str:
        return self.joint.name

    @property
    def id(self) -> int:
        return self.joint.id

    def label(self) -> str:
        return f"{self.name} (ID {self.id})"


@dataclass
class BusStats:
    """Counters for /diagnostics and the bench."""

    cycles: int = 0
    transactions: int = 0
    comm_errors: int = 0
    retries: int = 0
    fast_fallbacks: int = 0
    reopens: int = 0
    rejected_commands: int = 0
    watchdog_rearms: int = 0  # cycles after a host silence near the Bus Watchdog time
    last_gap: float = 0.0  # s, the longest such silence seen last
    last_cycle_transactions: int = 0
    last_cycle_bytes: int = 0
    events: list[str] = field(default_factory=list)


class DynamixelBus:
    """The snake's RS485 bus: pitch servos 1..10, yaw servos 1..9 and the active wheel (config/hardware.yaml)."""

    def __init__(
        self,
        motors: MotorsConfig,
        robot: RobotConfig,
        port: str | None = None,
        log: Callable[[str], None] | None = None,
    ) -> None:
        self.cfg = motors
        self.port_name = port or motors.port
        self.log = log or (lambda _msg: None)
        self.servos: list[Servo] = []
        limits = robot.joint_limits
        for j, sid in enumerate(motors.pitch_ids):
            jm = ct.JointMap(f"pitch_{j + 1}", sid, motors.pitch_zero[j], motors.pitch_direction[j])
            self.servos.append(Servo(jm, ROLE_PITCH, limits.lower[j], limits.upper[j], MODE_POSITION))
        for j, sid in enumerate(motors.yaw_ids):
            jm = ct.JointMap(f"yaw_{j + 1}", sid, motors.yaw_zero[j], motors.yaw_direction[j])
            self.servos.append(Servo(jm, ROLE_YAW, -motors.yaw_limit, motors.yaw_limit, MODE_POSITION))
        wheel = ct.JointMap("active_wheel", motors.active_wheel_id, 0, motors.active_wheel_direction)
        self.servos.append(Servo(wheel, ROLE_WHEEL, -math.inf, math.inf, MODE_VELOCITY))
        self.by_name = {s.name: s for s in self.servos}
        self.readable = [s for s in self.servos if s.role != ROLE_WHEEL]
        self.wheel = self.servos[-1]
        self.ph: Any = PacketHandler(2.0)
        self.port: _Port | None = None
        self.latency = 0.016
        self.latency_note = ""
        self.fast = False
        self._fast_retry_at = 0.0
        self._wheel_dirty = False
        self._last_housekeeping = -math.inf
        self._last_any_answer = -math.inf
        self._last_cycle = math.inf
        self._writers: dict[tuple[int, int], Any] = {}
        self.stats = BusStats()

    # ---------------------------------------------------------------- start-up

    @property
    def is_open(self) -> bool:
        return self.port is not None

    def open(self, enable_torque: bool = True) -> None:
        """Open the port and bring every servo up: ping, check, configure, goals = present, watchdog armed.

        Torque comes on (where ``torque_on_start``) only with ``enable_torque``; else see ``activate``.
        """
        self.latency, self.latency_note = set_latency_timer(self.port_name, self.cfg.latency_timer)
        self.log(self.latency_note)
        port = _Port(self.port_name, self.latency)
        try:
            opened = port.setBaudRate(self.cfg.baud)
        except SERIAL_ERRORS as exc:
            raise BusError(f"cannot open the Dynamixel port {self.port_name}: {exc}", FAULT_PORT_LOST) from exc
        if not opened:
            raise BusError(f"baud rate {self.cfg.baud} is not one the U2D2 port supports")
        self.port = port
        self._readers: dict[bool, Any] = {}
        self._writers = {}
        # a late reply to one start-up read would be taken for the next one (same ID): wait long enough
        port.slack_ms = STARTUP_SLACK_MS
        try:
            self._bring_up(enable_torque)
        except SERIAL_ERRORS as exc:
            self._drop_port()
            raise BusError(f"lost the Dynamixel port {self.port_name} during start-up: {exc}", FAULT_PORT_LOST) from exc
        except BusError:
            self._drop_port()
            raise
        port.slack_ms = 0.0
        self._last_any_answer = time.monotonic()
        self._last_cycle = math.inf  # armed just now: the first cycle needs no re-arm

    def _bring_up(self, enable_torque: bool) -> None:
        missing, wrong, silent = [], [], []
        for s in self.servos:
            model = self._ping(s, attempts=3)
            if model is None:
                missing.append(s.label())
                silent.append(s.id)
                continue
            expected = self.cfg.active_wheel_model if s.role == ROLE_WHEEL else self.cfg.pitch_model
            if model != expected:
                wrong.append(f"{s.label()} is model {model}, config expects {expected}")
            s.model = model
        if missing:
            raise BusError(
                f"no reply from {', '.join(missing)} on {self.port_name}: check the 12 V supply, the daisy chain, "
                f"the IDs in config/hardware.yaml and that every servo runs at {self.cfg.baud} baud (addr 8)",
                silence_fault(silent, [s.id for s in self.servos]),
            )
        if wrong:
            raise BusError("; ".join(wrong))
        code = ct.BAUD_CODES.get(self.cfg.baud)
        for s in self.servos:
            s.firmware = self._read(s, ct.FIRMWARE_VERSION, 1)  # Firmware Version, addr 6
            if s.firmware < self.cfg.min_firmware:
                raise BusError(f"{s.label()} runs firmware v{s.firmware}; at least v{self.cfg.min_firmware} is needed")
            baud = self._read(s, ct.BAUD_RATE, 1)  # Baud Rate, addr 8
            if code is not None and baud != code:
                raise BusError(f"{s.label()} has baud code {baud} (addr 8), config baud {self.cfg.baud} is code {code}")
        self.fast = self.cfg.fast_sync_read and all(s.firmware >= ct.FAST_SYNC_FIRMWARE for s in self.readable)
        self.log(
            "Fast Sync Read (0x8A) per cycle"
            if self.fast
            else "Sync Read (0x82) per cycle"
            + ("" if not self.cfg.fast_sync_read else f": some firmware is older than v{ct.FAST_SYNC_FIRMWARE}")
        )
        for s in self.servos:
            self._configure(s, restore_goals=False)
            s.torque_wanted = self.cfg.torque_on_start and enable_torque
        for s in self.servos:
            if s.torque_wanted:
                self._torque(s, True)
        # armed whatever the torque: it only watches while torque is on (e-manual, addr 98), and then always
        self._arm_all()

    def _arm_all(self) -> None:
        """Bus Watchdog (addr 98) of every servo armed in one Sync Write, then checked; a servo that missed it
        is armed on its own (a verified write)."""
        self._rearm_watchdogs()
        steps = max(1, min(round(self.cfg.bus_watchdog / ct.WATCHDOG_STEP), 127))
        armed = self._sync_read_bytes(ct.BUS_WATCHDOG, 1)
        for s in self.servos:
            if s.role == ROLE_WHEEL or armed.get(s.id) != bytes([steps]):
                self._arm_watchdog(s)  # the wheel is not in the Sync Read: write and check it alone

    def activate(self) -> None:
        """Torque on where ``torque_on_start``, from goals = present angles, the watchdog freshly armed."""
        port = self._need_port()
        port.slack_ms = STARTUP_SLACK_MS  # no cycle runs yet: replies may take their time
        try:
            for s in self.servos:
                self._write(s, ct.BUS_WATCHDOG, 1, 0)  # Bus Watchdog, addr 98: clear a trip while we were idle
                s.goal_current = 0.0
                s.goal_velocity = 0.0
                if s.role != ROLE_WHEEL:
                    s.goal_position = self._clamp_position(s, self._present_angle(s))
                self._write_goals(s)
                s.torque_wanted = self.cfg.torque_on_start
                if s.torque_wanted:
                    self._torque(s, True)
            # all at once: armed one by one, the first would starve while the others are set up, and trip
            self._arm_all()
        except SERIAL_ERRORS as exc:
            self._drop_port()
            raise BusError(f"lost the Dynamixel port {self.port_name} ({exc})", FAULT_PORT_LOST) from exc
        finally:
            port.slack_ms = 0.0
        self._last_cycle = math.inf

    def _configure(self, s: Servo, restore_goals: bool) -> None:
        """Torque off, EEPROM settings, gains, goals; the order the e-manual requires for EEPROM writes."""
        self._torque(s, False)
        self._write(s, ct.BUS_WATCHDOG, 1, 0)  # Bus Watchdog, addr 98: 0 clears a tripped watchdog
        if self._read(s, ct.RETURN_DELAY_TIME, 1) != 0:  # Return Delay Time, addr 9: answer at once
            self._write(s, ct.RETURN_DELAY_TIME, 1, 0)
        if self._read(s, ct.OPERATING_MODE, 1) != s.mode:  # Operating Mode, addr 11 (EEPROM: write on change)
            self._write(s, ct.OPERATING_MODE, 1, s.mode)
        limit_units = self._read(s, ct.CURRENT_LIMIT, 2)  # Current Limit, addr 38
        s.current_limit = min(self.cfg.current_limit, limit_units * ct.AMPERE_PER_UNIT)
        if s.role != ROLE_WHEEL:
            self._write(s, ct.POSITION_D_GAIN, 2, self.cfg.position_d_gain)  # addr 80
            self._write(s, ct.POSITION_I_GAIN, 2, self.cfg.position_i_gain)  # addr 82
            self._write(s, ct.POSITION_P_GAIN, 2, self.cfg.position_p_gain)  # addr 84
        # Profile Acceleration / Velocity (addr 108, 112) = 0: no profile, and the Sync Write span may cover them
        self._write(s, ct.PROFILE_ACCELERATION, 4, 0)
        self._write(s, ct.PROFILE_VELOCITY, 4, 0)
        if not restore_goals:
            s.goal_current = 0.0
            s.goal_velocity = 0.0
            if s.role != ROLE_WHEEL:
                s.goal_position = self._present_angle(s)
        self._write_goals(s)

    def _present_angle(self, s: Servo) -> float:
        ticks = self._read(s, ct.PRESENT_POSITION, 4, signed_value=True)  # Present Position, addr 132
        s.position = s.joint.angle(ticks)
        return s.position

    def _write_goals(self, s: Servo) -> None:
        if s.role == ROLE_WHEEL:
            self._write(s, ct.GOAL_VELOCITY, 4, s.joint.velocity_units(s.goal_velocity))  # Goal Velocity, addr 104
            return
        self._write(s, ct.GOAL_CURRENT, 2, s.joint.current_units(s.goal_current))  # Goal Current, addr 102
        self._write(s, ct.GOAL_POSITION, 4, s.joint.ticks(s.goal_position))  # Goal Position, addr 116

    def _arm_watchdog(self, s: Servo) -> None:
        # never 0 (which disables it): at least one 20 ms step
        steps = max(1, min(round(self.cfg.bus_watchdog / ct.WATCHDOG_STEP), 127))
        self._write(s, ct.BUS_WATCHDOG, 1, steps)  # Bus Watchdog, addr 98

    # ---------------------------------------------------------------- single-servo transactions

    def _need_port(self) -> _Port:
        if self.port is None:
            raise BusError(f"the Dynamixel port {self.port_name} is not open")
        return self.port

    def _ping(self, s: Servo, attempts: int) -> int | None:
        port = self._need_port()
        # a ping's status may carry an error bit (an alert): the servo answered all the same
        model, _result, _error, answered = self._request(attempts, lambda: self.ph.ping(port, s.id), errors=False)
        return int(model) if answered else None

    def _request(
        self, attempts: int, call: Callable[[], tuple[Any, int, int]], errors: bool = True
    ) -> tuple[Any, int, int, bool]:
        """One start-up request tried up to ``attempts`` times: (value, result, error of the last, answered).

        With ``errors`` a status packet whose error byte is set (bits 0-6; bit 7 is the alert) is a
        failed attempt too.
        """
        result, error = COMM_SUCCESS, 0
        for attempt in range(attempts):
            self.stats.transactions += 1
            try:
                value, result, error = call()
            except (IndexError, ValueError):  # a garbled or misplaced reply the SDK could not unpack
                self.stats.comm_errors += 1
                continue
            if result == COMM_SUCCESS and not (errors and error & 0x7F):
                self._clean_after(attempt > 0)
                return value, result, error, True
            self.stats.comm_errors += 1
        self._clean_after(attempts > 0)
        return None, result, error, False

    def _clean_after(self, retried: bool) -> None:
        """A start-up request is done after failed attempts (``retried``): drop their replies still on the way.

        Only while the bus comes up (one request after another to the same servo, no cycle deadline):
        once cycles run, the cycle's own reads carry on past a miss, and a drain there cost the
        bus-node tests their timing under load.
        """
        port = self._need_port()
        if retried and port.slack_ms > 0.0:
            port.drain()

    def _read(self, s: Servo, address: int, size: int, signed_value: bool = False, attempts: int = 3) -> int:
        port = self._need_port()
        fn = {1: self.ph.read1ByteTxRx, 2: self.ph.read2ByteTxRx, 4: self.ph.read4ByteTxRx}[size]
        value, result, error, answered = self._request(attempts, lambda: fn(port, s.id, address))
        if not answered:
            raise BusError(f"{s.label()} did not answer a read of addr {address}: {self._why(result, error)}")
        value = int(value)
        if signed_value and value >= 1 << (8 * size - 1):
            value -= 1 << (8 * size)
        return value

    def _write(self, s: Servo, address: int, size: int, value: int, attempts: int = 3) -> None:
        port = self._need_port()
        fn = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx, 4: self.ph.write4ByteTxRx}[size]
        raw = value & ((1 << (8 * size)) - 1)
        _none, result, error, answered = self._request(attempts, lambda: (None, *fn(port, s.id, address, raw)))
        if not answered:
            raise BusError(f"{s.label()} refused a write of {value} to addr {address}: {self._why(result, error)}")

    def _why(self, result: int, error: int) -> str:
        if result != COMM_SUCCESS:
            return str(self.ph.getTxRxResult(result)).replace("[TxRxResult] ", "")
        return str(self.ph.getRxPacketError(error)).replace("[RxPacketError] ", "")

    def _torque(self, s: Servo, enable: bool) -> None:
        if enable and s.role != ROLE_WHEEL and s.mode == MODE_POSITION:
            # copy Present Position into Goal Position so enabling torque never jumps
            s.goal_position = self._clamp_position(s, self._present_angle(s))
            self._write(s, ct.GOAL_POSITION, 4, s.joint.ticks(s.goal_position))  # Goal Position, addr 116
        self._write(s, ct.TORQUE_ENABLE, 1, int(enable))  # Torque Enable, addr 64
        s.torque = enable

    # ---------------------------------------------------------------- the cycle

    def cycle(self, clock: Callable[[], float]) -> MotorReadings:
        """One bus cycle: the Sync Read of present current/velocity/position, then the Sync Write of goals.

        ``clock`` gives the stamp, read when the Sync Read completed (docs/conventions.md, Time).
        """
        port = self._need_port()
        before = self.stats.transactions
        bytes_before = port.bytes_in + port.bytes_out
        start = time.monotonic()
        gap = start - self._last_cycle
        self._last_cycle = start
        try:
            if gap > 0.5 * self.cfg.bus_watchdog:
                # this host was silent about as long as the Bus Watchdog: the servos may have stopped (addr 98
                # reads -1 and goals are read-only); clear and re-arm so the fresh goals of this cycle act
                self._rearm_watchdogs()
                self.stats.watchdog_rearms += 1
                self.stats.last_gap = gap
            self._read_states()
            stamp = clock()
            self._write_cycle()
            self._housekeeping()
        except SERIAL_ERRORS as exc:
            self._drop_port()
            raise BusError(f"lost the Dynamixel port {self.port_name} ({exc}); will reopen", FAULT_PORT_LOST) from exc
        self.stats.cycles += 1
        self.stats.last_cycle_transactions = self.stats.transactions - before
        self.stats.last_cycle_bytes = port.bytes_in + port.bytes_out - bytes_before
        now = time.monotonic()
        if now - self._last_any_answer > self.cfg.lost_after:
            self._drop_port()
            raise BusError(
                f"no servo has answered for {now - self._last_any_answer:.2f} s on {self.port_name}: "
                "check the U2D2 cable, the RS485 chain and the 12 V supply",
                f"chain_break:{min(s.id for s in self.servos)}",
            )
        return self.readings(stamp)

    def _rearm_watchdogs(self) -> None:
        steps = max(1, min(round(self.cfg.bus_watchdog / ct.WATCHDOG_STEP), 127))
        for value in (0, steps):  # Bus Watchdog, addr 98: 0 clears a trip, then armed again
            group = GroupSyncWrite(self._need_port(), self.ph, ct.BUS_WATCHDOG, 1)
            for s in self.servos:
                group.addParam(s.id, [value])
            self.stats.transactions += 1
            if group.txPacket() != COMM_SUCCESS:
                self.stats.comm_errors += 1

    def _reader(self, fast: bool) -> Any:
        if fast not in self._readers:
            group = GroupSyncRead(self.port, self.ph, ct.STATE_START, ct.STATE_LENGTH)
            for s in self.readable:
                group.addParam(s.id)
            self._readers[fast] = group
        return self._readers[fast]

    def _read_states(self) -> None:
        port = self._need_port()
        deadline = time.monotonic() + self.cfg.retry_budget
        while True:
            now = time.monotonic()
            use_fast = self.fast and now >= self._fast_retry_at
            answers = self._fast_sync_read() if use_fast else self._sync_read()
            if use_fast and answers is None:
                # a Fast Sync Read fails as a whole when one servo is silent or garbled: learn which one with
                # a plain Sync Read now, and stay on it for a second
                self.stats.fast_fallbacks += 1
                self._fast_retry_at = now + 1.0
                answers = self._sync_read()
            if answers or time.monotonic() >= deadline:
                break
            self.stats.retries += 1
            port.clearPort()
        self._apply(answers or {})

    def _fast_sync_read(self) -> dict[int, tuple[int, bytes]] | None:
        port = self._need_port()
        group = self._reader(True)
        self.stats.transactions += 1
        if group.fastSyncReadTxPacket() != COMM_SUCCESS:
            self.stats.comm_errors += 1
            return None
        raw, result = self.ph.rxPacket(port, True)
        if result != COMM_SUCCESS:
            self.stats.comm_errors += 1
            return None
        try:
            entries = decode_fast_sync_status(bytes(raw), ct.STATE_LENGTH)
        except ProtocolError:
            self.stats.comm_errors += 1
            return None
        wanted = {s.id for s in self.readable}
        return {e.id: (e.error, e.data) for e in entries if e.id in wanted}

    def _sync_read(self) -> dict[int, tuple[int, bytes]]:
        port = self._need_port()
        group = self._reader(False)
        self.stats.transactions += 1
        if group.txPacket() != COMM_SUCCESS:
            self.stats.comm_errors += 1
            return {}
        # Read the status packets ourselves: GroupSyncRead stops at the first silent servo and drops error bytes.
        pending = {s.id for s in self.readable}
        answers: dict[int, tuple[int, bytes]] = {}
        hard_stop = time.monotonic() + 0.05
        while pending and time.monotonic() < hard_stop:
            packet, result = self.ph.rxPacket(port, False)
            if result == COMM_SUCCESS:
                sid = packet[4]
                if sid in pending and len(packet) >= 11 + ct.STATE_LENGTH:
                    answers[sid] = (packet[8], bytes(packet[9 : 9 + ct.STATE_LENGTH]))
                    pending.discard(sid)
                continue
            self.stats.comm_errors += 1
            if port.packet_timeout == 0:  # the SDK zeroes it once the wait ran out
                break
        return answers

    def _apply(self, answers: dict[int, tuple[int, bytes]]) -> None:
        now = time.monotonic()
        if answers:
            self._last_any_answer = now
        for s in self.readable:
            got = answers.get(s.id)
            if got is None:
                s.valid = False
                s.misses += 1
                s.last_problem = f"no status from {s.label()} for {s.misses} cycle(s)"
                continue
            error, data = got
            s.error = error
            if error & 0x7F:
                # the servo refused the read: its data field is not the present values
                s.valid = False
                s.misses += 1
                s.last_problem = f"{s.label()} answered with error {error & 0x7F}"
                continue
            s.valid = True
            s.misses = 0
            s.last_seen = now
            s.current = s.joint.amperes(signed(data, 0, 2))  # Present Current, addr 126
            s.velocity = s.joint.rad_s(signed(data, 2, 4))  # Present Velocity, addr 128
            s.position = s.joint.angle(signed(data, 6, 4))  # Present Position, addr 132
            if not error & ERROR_ALERT and s.hardware_error:
                s.hardware_error = 0  # alert cleared (after a reboot): the error is gone

    def _write_cycle(self) -> None:
        port = self._need_port()
        servos = self.readable
        start = min(ct.GOAL_SPAN[s.mode][0] for s in servos)
        end = max(sum(ct.GOAL_SPAN[s.mode]) for s in servos)
        key = (start, end)
        group = self._writers.get(key)
        if group is None:
            group = GroupSyncWrite(port, self.ph, start, end - start)
            self._writers[key] = group
        group.clearParam()
        for s in servos:
            block = (
                u16(s.joint.current_units(s.goal_current))  # Goal Current, addr 102
                + u32(0)  # Goal Velocity, addr 104: unused by pitch and yaw servos
                + u32(0)  # Profile Acceleration, addr 108, kept 0
                + u32(0)  # Profile Velocity, addr 112, kept 0
                + u32(s.joint.ticks(s.goal_position))  # Goal Position, addr 116
            )
            group.addParam(s.id, list(block[start - ct.GOAL_CURRENT : end - ct.GOAL_CURRENT]))
        self.stats.transactions += 1
        if group.txPacket() != COMM_SUCCESS:
            self.stats.comm_errors += 1
        if self._wheel_dirty:
            self._wheel_dirty = False
            try:
                self._write(self.wheel, ct.GOAL_VELOCITY, 4, self.wheel.joint.velocity_units(self.wheel.goal_velocity))
            except BusError as exc:
                self.stats.events.append(str(exc))

    def _housekeeping(self) -> None:
        """Temperature and voltage now and then; Hardware Error Status and torque of any servo raising the alert."""
        now = time.monotonic()
        for s in self.readable:
            if s.valid and s.error & ERROR_ALERT and (s.hardware_error == 0 or now - self._last_housekeeping > 1.0):
                try:
                    block = self._read_block(s, ct.TORQUE_ENABLE, 7)  # Torque Enable 64 .. Hardware Error Status 70
                except BusError as exc:
                    s.last_problem = str(exc)
                    continue
                bits = block[ct.HARDWARE_ERROR_STATUS - ct.TORQUE_ENABLE]
                if bits != s.hardware_error:
                    s.hardware_error = bits
                    s.last_problem = f"{s.label()}: hardware error {ct.describe_hardware_error(bits)} (addr 70)"
                    self.stats.events.append(s.last_problem)
                    self.log(s.last_problem)
                s.torque = bool(block[0])
        if now - self._last_housekeeping < self.cfg.housekeeping_period:
            return
        self._last_housekeeping = now
        for sid, data in self._sync_read_bytes(ct.PRESENT_INPUT_VOLTAGE, 3).items():
            s = next(x for x in self.readable if x.id == sid)
            s.voltage = (data[0] | data[1] << 8) * ct.VOLT_PER_UNIT  # Present Input Voltage, addr 144
            s.temperature = float(data[2])  # Present Temperature, addr 146
        # Bus Watchdog, addr 98: a servo that tripped (-1) while this host was slow stopped and refuses goals
        watchdogs = self._sync_read_bytes(ct.BUS_WATCHDOG, 1)
        tripped = [x for x in self.readable if watchdogs.get(x.id) == b"\xff"]
        if tripped:
            self._rearm_watchdogs()
            self.stats.watchdog_rearms += 1
            self.stats.events.append(f"Bus Watchdog had tripped in {', '.join(x.label() for x in tripped)}: re-armed")

    def _sync_read_bytes(self, address: int, length: int) -> dict[int, bytes]:
        """One Sync Read of ``length`` bytes at ``address`` from every readable servo: {id: data} of those that answered."""
        port = self._need_port()
        group = GroupSyncRead(port, self.ph, address, length)
        for s in self.readable:
            group.addParam(s.id)
        self.stats.transactions += 1
        if group.txPacket() != COMM_SUCCESS:
            return {}
        pending = {s.id for s in self.readable}
        found: dict[int, bytes] = {}
        hard_stop = time.monotonic() + 0.05
        while pending and time.monotonic() < hard_stop:
            packet, result = self.ph.rxPacket(port, False)
            if result != COMM_SUCCESS:
                if port.packet_timeout == 0:
                    break
                continue
            sid = packet[4]
            if sid in pending and len(packet) >= 11 + length:
                pending.discard(sid)
                found[sid] = bytes(packet[9 : 9 + length])
        return found

    def _read_block(self, s: Servo, address: int, length: int) -> bytes:
        port = self._need_port()
        self.stats.transactions += 1
        data, result, error = self.ph.readTxRx(port, s.id, address, length)
        if result != COMM_SUCCESS or error & 0x7F:
            self.stats.comm_errors += 1
            raise BusError(f"{s.label()} did not answer a read of addr {address}: {self._why(result, error)}")
        return bytes(data)

    # ---------------------------------------------------------------- readings

    def readings(self, stamp: float) -> MotorReadings:
        servos = self.readable
        r = MotorReadings.empty(tuple(s.name for s in servos), tuple(s.id for s in servos), stamp)
        r.valid[:] = [s.valid for s in servos]
        r.position[:] = [s.position for s in servos]
        r.velocity[:] = [s.velocity for s in servos]
        r.current[:] = [s.current for s in servos]
        r.effort[:] = r.current * self.cfg.torque_constant
        r.operating_mode[:] = [s.mode for s in servos]
        r.torque_enabled[:] = [s.torque for s in servos]
        r.hardware_error[:] = [s.hardware_error for s in servos]
        r.alert[:] = [bool(s.error & ERROR_ALERT) for s in servos]
        r.temperature[:] = [s.temperature for s in servos]
        r.voltage[:] = [s.voltage for s in servos]
        return r

    # ---------------------------------------------------------------- commands

    def _clamp_position(self, s: Servo, angle: float) -> float:
        return min(max(angle, s.lower), s.upper)

    def _servo(self, name: str) -> Servo:
        s = self.by_name.get(name)
        if s is None:
            raise BusError(f"unknown joint {name!r}: the bus has {', '.join(self.by_name)}")
        return s

    def check_command(self, cmd: JointCommand) -> None:
        """Raise BusError naming the joint when a command cannot be applied as a whole."""
        try:
            cmd.check()
        except ValueError as exc:
            raise BusError(f"command rejected: {exc}") from exc
        for name, mode in zip(cmd.name, cmd.mode, strict=True):
            s = self._servo(name)
            if int(mode) not in ALLOWED_MODES[s.role]:
                allowed = " or ".join(MODE_NAMES[m] for m in ALLOWED_MODES[s.role])
                raise BusError(
                    f"command rejected: joint {name}: {MODE_NAMES[int(mode)]} mode, {s.role} joints take {allowed}"
                )

    def set_goals(self, cmd: JointCommand) -> list[str]:
        """Apply a command: switch modes where it asks, clamp to limits; returns what was clamped."""
        self.check_command(cmd)
        clamped = []
        for name, mode, goal in zip(cmd.name, cmd.mode, cmd.goal, strict=True):
            s = self.by_name[name]
            if int(mode) != s.mode:
                self.set_mode([name], int(mode))
            elif s.torque_wanted and not s.torque and not s.hardware_error and s.role != ROLE_WHEEL:
                self._torque(s, True)  # a mode switch cut short by a missed reply left it limp
            value = float(goal)
            if s.mode == MODE_POSITION:
                s.goal_position = self._clamp_position(s, value)
                limit = (s.goal_position, "rad")
            elif s.mode == MODE_CURRENT:
                s.goal_current = min(max(value, -s.current_limit), s.current_limit)
                limit = (s.goal_current, "A")
            else:
                s.goal_velocity = min(max(value, -self.cfg.velocity_limit), self.cfg.velocity_limit)
                limit = (s.goal_velocity, "rad/s")
                self._wheel_dirty = True
            if limit[0] != value:
                clamped.append(f"{name}: {value:.4g} clamped to {limit[0]:.4g} {limit[1]}")
        return clamped

    def set_mode(self, names: Sequence[str], mode: int) -> None:
        """Switch Operating Mode (addr 11) of the named joints: torque off, change, restore torque."""
        servos = [self._servo(n) for n in names]
        for s in servos:
            if mode not in ALLOWED_MODES[s.role]:
                raise BusError(f"joint {s.name}: {s.role} joints cannot run in mode {mode}")
        try:
            for s in servos:
                if s.mode == mode:
                    continue
                was_on = s.torque
                if was_on:
                    self._write(s, ct.TORQUE_ENABLE, 1, 0)  # Torque Enable, addr 64: EEPROM addr 11 needs it off
                    s.torque = False
                self._write(s, ct.OPERATING_MODE, 1, mode)  # Operating Mode, addr 11
                s.mode = mode
                s.goal_current = 0.0
                s.goal_position = self._clamp_position(s, self._present_angle(s))
                self._write_goals(s)
                if was_on:
                    self._write(s, ct.TORQUE_ENABLE, 1, 1)  # Torque Enable, addr 64
                    s.torque = True
                self.log(f"{s.label()} switched to {MODE_NAMES[mode]} mode")
        except SERIAL_ERRORS as exc:
            self._drop_port()
            raise BusError(f"lost the Dynamixel port {self.port_name} ({exc})", FAULT_PORT_LOST) from exc

    def set_torque(self, names: Sequence[str], enable: bool) -> None:
        """Torque Enable (addr 64) of the named joints (all when empty).

        Every servo is tried, whichever does not answer: torque off is the safe state a trial ends in,
        and one lost reply must not leave the servos after it powered (seen in a loaded run: the first
        servo's write failed and all 19 stayed on). Those that failed are tried again, with the
        start-up reply slack (a service call runs between cycles, not against one), and named.
        """
        pending = [self._servo(n) for n in names] if names else list(self.servos)
        port = self._need_port()
        failed: list[tuple[Servo, BusError]] = []
        try:
            for s in pending:
                s.torque_wanted = enable
            for slack in (0.0, STARTUP_SLACK_MS):  # a second pass only for those that failed the first
                port.slack_ms, failed = slack, []
                for s in pending:
                    try:
                        self._torque(s, enable)
                    except BusError as exc:
                        failed.append((s, exc))
                pending = [s for s, _ in failed]
                if not pending:
                    break
        except SERIAL_ERRORS as exc:
            self._drop_port()
            raise BusError(f"lost the Dynamixel port {self.port_name} ({exc})", FAULT_PORT_LOST) from exc
        finally:
            port.slack_ms = 0.0
        if failed:
            raise BusError("; ".join(str(exc) for _, exc in failed))

    def reboot(self, names: Iterable[str]) -> list[str]:
        """Reboot (0x08) the named servos (those with a hardware error when empty), then restore mode and goals."""
        chosen = list(names)
        servos = (
            [self._servo(n) for n in chosen]
            if chosen
            else [s for s in self.servos if s.hardware_error or s.error & ERROR_ALERT]
        )
        port = self._need_port()
        done = []
        try:
            for s in servos:
                self.stats.transactions += 1
                for attempt in (1, 2):
                    result, _error = self.ph.reboot(port, s.id)
                    deadline = time.monotonic() + 2.0
                    while self._ping(s, attempts=1) is None:
                        if time.monotonic() > deadline:
                            raise BusError(f"{s.label()} did not come back within 2 s of its reboot")
                        time.sleep(0.02)
                    if result == COMM_SUCCESS:
                        break
                    # no status packet: a lost reply, or a lost instruction. Hardware Error Status
                    # (addr 70) tells them apart: a servo that rebooted has none. Read with retries:
                    # the reply that was lost may be the first of several (a loaded make test lost this one too)
                    if self._read(s, ct.HARDWARE_ERROR_STATUS, 1) == 0:
                        break
                    if attempt == 2:
                        raise BusError(f"{s.label()} did not acknowledge the reboot: {self._why(result, 0)}")
                s.hardware_error = 0
                s.error = 0
                s.torque = False
                self._configure(s, restore_goals=True)
                if s.torque_wanted:
                    self._write(s, ct.TORQUE_ENABLE, 1, 1)  # Torque Enable, addr 64, goals restored above
                    s.torque = True
                self._arm_watchdog(s)
                done.append(s.name)
                self.log(f"{s.label()} rebooted; {MODE_NAMES[s.mode]} mode and goals restored")
        except SERIAL_ERRORS as exc:
            self._drop_port()
            raise BusError(f"lost the Dynamixel port {self.port_name} ({exc})", FAULT_PORT_LOST) from exc
        return done

    # ---------------------------------------------------------------- faults and shutdown

    def problems(self) -> list[tuple[Servo, int, str]]:
        """(servo, level 0 ok / 1 warn / 2 error, message) for /diagnostics."""
        out = []
        for s in self.servos:
            if s.role == ROLE_WHEEL:
                out.append((s, 0, f"{MODE_NAMES[s.mode]} mode, goal {s.goal_velocity:.3g} rad/s (not read back)"))
                continue
            if s.hardware_error:
                kinds = ct.describe_hardware_error(s.hardware_error)
                serious = s.hardware_error & (HW_ERROR_OVERLOAD | HW_ERROR_OVERHEATING)
                out.append(
                    (
                        s,
                        2,
                        f"hardware error: {kinds} (addr 70 = 0x{s.hardware_error:02x})"
                        + ("; torque cut by the servo, reboot to recover" if serious else ""),
                    )
                )
            elif s.error & ERROR_ALERT:
                # WARN until Hardware Error Status (addr 70), read on the next housekeeping, names the error
                out.append((s, 1, "alert bit set in the status packet: reading Hardware Error Status (addr 70)"))
            elif not s.valid:
                out.append((s, 2 if self._silent(s) else 1, s.last_problem or "no reading yet"))
            else:
                out.append((s, 0, f"{MODE_NAMES[s.mode]} mode, torque {'on' if s.torque else 'off'}"))
        return out

    def _drop_port(self) -> None:
        port, self.port = self.port, None
        for s in self.readable:
            s.valid = False
        if port is not None:
            with contextlib.suppress(*SERIAL_ERRORS):
                port.closePort()

    def reopen(self) -> None:
        """Reopen after the USB cable came back: the servos kept power, so restore their modes, goals and torque."""
        self.stats.reopens += 1
        wanted = {s.name: s.torque_wanted for s in self.servos}
        self.open()
        for s in self.servos:
            s.torque_wanted = wanted[s.name]
            if s.torque != s.torque_wanted:
                self._torque(s, s.torque_wanted)

    def hold(self, names: Sequence[str] = ()) -> list[str]:
        """Position hold at the present angle (all joints when empty); the wheel stops. Returns what failed.

        A current-mode joint switches to position mode first: holding never means keeping a current.
        Goals are written at once (not at the next cycle), so a hold reaches the servos even if no cycle
        follows. A servo that did not answer is returned for the caller to try again; the others go on.
        """
        servos = [self._servo(n) for n in names] if names else self.servos
        failed = []
        for s in servos:
            try:
                if s.role == ROLE_WHEEL:
                    s.goal_velocity = 0.0
                    self._write(s, ct.GOAL_VELOCITY, 4, 0)  # Goal Velocity, addr 104
                    continue
                if s.mode != MODE_POSITION:
                    self.set_mode([s.name], MODE_POSITION)  # goal = present angle, torque restored
                else:
                    angle = s.position if s.valid else self._present_angle(s)
                    s.goal_position = self._clamp_position(s, angle)
                    self._write(s, ct.GOAL_POSITION, 4, s.joint.ticks(s.goal_position))  # Goal Position, addr 116
                if s.torque_wanted and not s.torque and not s.hardware_error:
                    self._torque(s, True)  # a switch cut short left it limp: hold it, from goal = present
            except BusError as exc:
                if not self.is_open:
                    raise
                s.last_problem = f"{s.label()}: hold not applied yet ({exc})"
                failed.append(s.name)
            except SERIAL_ERRORS as exc:
                self._drop_port()
                raise BusError(f"lost the Dynamixel port {self.port_name} ({exc})", FAULT_PORT_LOST) from exc
        return failed

    def _silent(self, s: Servo) -> bool:
        """Silent, not just late: more than 2 cycles missed and nothing heard for motors.silent_after (a
        stalled host or a starved emulator misses cycles, not a quarter second)."""
        return not s.valid and s.misses > 2 and time.monotonic() - s.last_seen > self.cfg.silent_after

    def faults(self) -> list[tuple[str, str]]:
        """(code, message) of every fault that must end a trial (docs/safety.md), worst first."""
        out: list[tuple[str, str]] = []
        overloaded = [s for s in self.readable if s.hardware_error & HW_ERROR_OVERLOAD]
        if overloaded:
            out.append(
                (
                    "overload:" + ",".join(str(s.id) for s in overloaded),
                    f"overload (addr 70) in {', '.join(s.label() for s in overloaded)}: torque cut by the servo",
                )
            )
        other = [s for s in self.readable if s.hardware_error and not s.hardware_error & HW_ERROR_OVERLOAD]
        if other:
            out.append(
                (
                    "hardware_error:" + ",".join(str(s.id) for s in other),
                    "hardware error (addr 70): "
                    + ", ".join(f"{s.label()} {ct.describe_hardware_error(s.hardware_error)}" for s in other),
                )
            )
        silent = [s.id for s in self.readable if self._silent(s)]
        if silent and self.is_open:
            code = silence_fault(silent, [s.id for s in self.readable])
            if code.startswith("chain_break"):
                message = f"chain break: servos from ID {min(silent)} on are silent ({len(silent)} servos)"
            else:
                message = f"servo(s) silent: ID {', '.join(map(str, silent))}"
            out.append((code, message))
        return out

    def close(self, policy: str | None = None) -> None:
        """Leave the servos as ``motors.shutdown_torque`` says: hold (position hold at the present angle) or off.

        The Bus Watchdog (addr 98) stays armed either way: once this node is silent the servos stop.
        """
        policy = policy or self.cfg.shutdown_torque
        if self.port is None:
            return
        try:
            if policy == "off":
                for s in self.servos:
                    self._write(s, ct.TORQUE_ENABLE, 1, 0, attempts=2)  # Torque Enable, addr 64
                    s.torque = False
            else:
                self.hold()
        except (BusError, *SERIAL_ERRORS) as exc:
            self.log(f"shutdown policy {policy!r} not fully applied: {exc}")
        finally:
            self._drop_port()


def silence_fault(silent: Sequence[int], chain: Sequence[int]) -> str:
    """chain_break:<first id> when every servo from the first silent one on (ID order, head to tail) is silent.

    The daisy chain runs head to tail in ID order (docs/hardware.md): a broken link silences its whole tail.
    """
    order = sorted(chain)
    quiet = set(silent)
    first = min(quiet)
    tail = {i for i in order if i >= first}
    if len(quiet) > 1 and quiet == tail:
        return f"chain_break:{first}"
    return "servo_silent:" + ",".join(str(i) for i in sorted(quiet))


def wire_bytes_per_cycle(n_servos: int, fast: bool, goal_bytes: int = 4) -> int:
    """Bytes on the wire of one read (instruction + status) and one Sync Write for n servos."""
    read_inst = 14 + n_servos
    read_status = 8 + n_servos * (ct.STATE_LENGTH + 4) if fast else n_servos * (11 + ct.STATE_LENGTH)
    write = 14 + n_servos * (1 + goal_bytes)
    return read_inst + read_status + write


def readings_array(r: MotorReadings, names: Sequence[str]) -> np.ndarray[Any, np.dtype[np.float64]]:
    """Joint positions of ``names`` from readings (a convenience for the bridge and tests)."""
    return r.select(tuple(names), r.position)
