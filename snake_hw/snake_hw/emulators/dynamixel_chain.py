"""A chain of emulated XM430 servos speaking Protocol 2.0 on a pseudo-terminal, with simple dynamics and faults."""

from __future__ import annotations

import argparse
import contextlib
import math
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from snake_hw.dynamixel import control_table as ct
from snake_hw.dynamixel.protocol import (
    BROADCAST_ID,
    ERROR_ALERT,
    INST_FAST_SYNC_READ,
    INST_PING,
    INST_READ,
    INST_REBOOT,
    INST_SYNC_READ,
    INST_SYNC_WRITE,
    INST_WRITE,
    Packet,
    ProtocolError,
    Status,
    decode,
    encode_fast_sync_status,
    encode_status,
    take_packet,
)
from snake_hw.emulators.pty_device import EmulatedDevice, PtyError

ERR_RESULT_FAIL = 1
ERR_INSTRUCTION = 2
ERR_DATA_RANGE = 4
ERR_ACCESS = 7
TICKS_PER_RAD = ct.TICKS_PER_REV / (2.0 * math.pi)


class EmulatorError(Exception):
    """The emulator was asked for a servo it does not have."""


@dataclass
class EmulatedServo:
    """One servo: a 256-byte control table, a position state and the faults injected into it."""

    id: int
    model: int = 1020
    firmware: int = 48
    position: float = 2048.0  # ticks
    velocity: float = 0.0  # ticks/s
    table: bytearray = field(default_factory=lambda: bytearray(256))
    no_reply: bool = False
    bad_crc: bool = False
    offline_until: float = 0.0
    last_rx: float = field(default_factory=time.monotonic)
    load: float = 0.0  # A, an external load's current draw in position mode
    late_replies: int = 0  # the next N status packets leave late_by s late (a starved or slow bus)
    late_by: float = 0.08
    # every Operating Mode (addr 11) the bus wrote, in order: a test sees a mode that lasted one cycle
    mode_writes: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.factory()

    def factory(self) -> None:
        t = self.table
        t[:] = bytes(256)
        self.put(ct.MODEL_NUMBER, 2, self.model)
        self.put(ct.FIRMWARE_VERSION, 1, self.firmware)
        self.put(ct.ID, 1, self.id)
        self.put(ct.BAUD_RATE, 1, 3)
        self.put(ct.RETURN_DELAY_TIME, 1, 250)
        self.put(ct.OPERATING_MODE, 1, 3)
        self.put(ct.CURRENT_LIMIT, 2, 1193)
        self.reset_ram()

    def reset_ram(self) -> None:
        # RAM (addr 64 on) comes back at its defaults after power-up or Reboot
        self.table[64:] = bytes(256 - 64)
        self.put(ct.POSITION_P_GAIN, 2, 800)
        self.put(ct.PRESENT_INPUT_VOLTAGE, 2, 120)
        self.put(ct.PRESENT_TEMPERATURE, 1, 35)
        self.put(ct.GOAL_POSITION, 4, round(self.position))
        self.velocity = 0.0
        self._publish(0)

    def get(self, address: int, size: int, signed: bool = False) -> int:
        return int.from_bytes(self.table[address : address + size], "little", signed=signed)

    def put(self, address: int, size: int, value: int) -> None:
        self.table[address : address + size] = (value & ((1 << (8 * size)) - 1)).to_bytes(size, "little")

    @property
    def torque(self) -> bool:
        return bool(self.table[ct.TORQUE_ENABLE])

    @property
    def hardware_error(self) -> int:
        return self.table[ct.HARDWARE_ERROR_STATUS]

    def error_byte(self) -> int:
        return ERROR_ALERT if self.hardware_error else 0

    def overload(self) -> None:
        """An overload: Hardware Error Status bit 5 and, as Shutdown (addr 63) says by default, torque off."""
        self.table[ct.HARDWARE_ERROR_STATUS] |= 0x20
        self.table[ct.TORQUE_ENABLE] = 0

    def overheat(self) -> None:
        self.table[ct.HARDWARE_ERROR_STATUS] |= 0x04
        self.put(ct.PRESENT_TEMPERATURE, 1, 82)
        self.table[ct.TORQUE_ENABLE] = 0

    def _publish(self, current_units: int) -> None:
        self.put(ct.PRESENT_POSITION, 4, round(self.position))
        self.put(ct.PRESENT_VELOCITY, 4, round(self.velocity / TICKS_PER_RAD / ct.RAD_S_PER_UNIT))
        self.put(ct.PRESENT_CURRENT, 2, current_units)

    def step(self, dt: float, now: float) -> None:
        """Advance the motor by dt: position mode tracks the goal at up to 6 rad/s, current mode accelerates."""
        watchdog = self.table[ct.BUS_WATCHDOG]
        if self.torque and 0 < watchdog <= 127 and now - self.last_rx > watchdog * ct.WATCHDOG_STEP:
            self.table[ct.BUS_WATCHDOG] = 0xFF  # tripped: the servo stops until the host writes 0
        stopped = not self.torque or self.table[ct.BUS_WATCHDOG] == 0xFF
        mode = self.table[ct.OPERATING_MODE]
        current = 0
        if stopped:
            self.velocity = 0.0
        elif mode == 3:
            error = self.get(ct.GOAL_POSITION, 4, signed=True) - self.position
            # a first-order approach to the goal (0.05 s), at most 6 rad/s, taken exactly: a starved
            # emulator's long step must not overshoot the goal and ring about it
            v_max = 6.0 * TICKS_PER_RAD
            move = error * -math.expm1(-dt / 0.05) if dt > 0 else 0.0
            move = max(-v_max * dt, min(v_max * dt, move))
            self.velocity = move / dt if dt > 0 else 0.0
            current = round(max(-1193, min(1193, error * 2.0 + self.load / ct.AMPERE_PER_UNIT)))
        elif mode == 0:
            current = self.get(ct.GOAL_CURRENT, 2, signed=True)
            self.velocity = max(-2000.0, min(2000.0, self.velocity + current * 20.0 * dt)) * math.exp(-dt / 0.2)
        elif mode == 1:
            self.velocity = self.get(ct.GOAL_VELOCITY, 4, signed=True) * ct.RAD_S_PER_UNIT * TICKS_PER_RAD
        self.position += self.velocity * dt
        self._publish(current)


class DynamixelChain(EmulatedDevice):
    """Servos on one RS485 bus behind an emulated U2D2 at ``path``."""

    def __init__(self, path: Path, servos: list[EmulatedServo]) -> None:
        super().__init__(path, "dynamixel-emulator")
        self.servos = {s.id: s for s in servos}
        self.order = [s.id for s in servos]
        self.counts: Counter[str] = Counter()
        self.garbage_next = False

    @classmethod
    def for_config(cls, path: Path, ids: list[int], wheel_id: int, firmware: int = 48) -> DynamixelChain:
        servos = [EmulatedServo(i, firmware=firmware) for i in ids]
        servos.append(EmulatedServo(wheel_id, model=1030, firmware=firmware))
        return cls(path, servos)

    def servo(self, sid: int) -> EmulatedServo:
        if sid not in self.servos:
            raise EmulatorError(f"no emulated servo with ID {sid}; the chain has {sorted(self.servos)}")
        return self.servos[sid]

    # ------------------------------------------------------------------ the loop

    def _run(self) -> None:
        buffer = bytearray()
        last = time.monotonic()
        while not self._stop.is_set():
            data = self.device.read(0.002)
            now = time.monotonic()
            with self.lock:
                # packets first: what waited in the pty while this thread was starved arrived in time, and a
                # servo's watchdog (addr 98) counts from the packets it got, not from this thread's schedule
                if data:
                    buffer += data
                    while (raw := take_packet(buffer)) is not None:
                        try:
                            packet = decode(raw)
                        except ProtocolError:
                            self.counts["bad_packet"] += 1  # a servo ignores a packet whose CRC fails
                            continue
                        try:
                            self._handle(packet, now)
                        except PtyError:
                            break
                elif not self.device.plugged:
                    buffer.clear()
                for s in self.servos.values():
                    s.step(now - last, now)
                last = now

    def _send(self, data: bytes) -> None:
        if self.garbage_next:
            self.garbage_next = False
            data = b"\x13\xff\xfd" + data
        self.device.write(data)

    def _status(self, s: EmulatedServo, error: int, params: bytes = b"") -> None:
        packet = self._status_now(s, error, params)
        if packet:
            self._send(packet)

    def _status_now(self, s: EmulatedServo, error: int, params: bytes = b"") -> bytes:
        """The status packet to send at once; b'' when this servo's reply is due late (sent by a timer)."""
        packet = bytearray(encode_status(s.id, error | s.error_byte(), params))
        if s.bad_crc:
            packet[-1] ^= 0x5A
        if s.late_replies > 0:
            s.late_replies -= 1
            timer = threading.Timer(s.late_by, self._send_late, (bytes(packet),))
            timer.daemon = True
            timer.start()
            return b""
        return bytes(packet)

    def _send_late(self, data: bytes) -> None:
        with self.lock, contextlib.suppress(PtyError):
            self._send(data)

    def _alive(self, s: EmulatedServo, now: float) -> bool:
        return not s.no_reply and now >= s.offline_until

    def _handle(self, p: Packet, now: float) -> None:
        self.counts[f"0x{p.instruction:02x}"] += 1
        targets = (
            list(self.servos.values()) if p.id == BROADCAST_ID else [self.servos[p.id]] if p.id in self.servos else []
        )
        for s in targets:
            if now >= s.offline_until:
                s.last_rx = now
        if p.instruction in (INST_SYNC_READ, INST_FAST_SYNC_READ, INST_SYNC_WRITE):
            self._handle_sync(p, now)
            return
        if p.id == BROADCAST_ID or not targets:
            return
        s = targets[0]
        if not self._alive(s, now):
            return
        if p.instruction == INST_PING:
            self._status(s, 0, s.get(ct.MODEL_NUMBER, 2).to_bytes(2, "little") + bytes([s.firmware]))
        elif p.instruction == INST_READ and len(p.params) == 4:
            address = p.params[0] | p.params[1] << 8
            length = p.params[2] | p.params[3] << 8
            if address + length > 256:
                self._status(s, ERR_DATA_RANGE)
            else:
                self._status(s, 0, bytes(s.table[address : address + length]))
        elif p.instruction == INST_WRITE and len(p.params) >= 3:
            address = p.params[0] | p.params[1] << 8
            self._status(s, self._write(s, address, p.params[2:]))
        elif p.instruction == INST_REBOOT:
            self._status(s, 0)
            s.reset_ram()
            s.offline_until = now + 0.1  # the firmware restarts: no answers for a moment
        else:
            self._status(s, ERR_INSTRUCTION)

    def _write(self, s: EmulatedServo, address: int, data: bytes) -> int:
        if address + len(data) > 256:
            return ERR_DATA_RANGE
        if address < ct.TORQUE_ENABLE and s.torque:
            return ERR_ACCESS  # EEPROM is locked while torque is on
        if ct.GOAL_CURRENT <= address < ct.PRESENT_CURRENT and s.table[ct.BUS_WATCHDOG] == 0xFF:
            return ERR_RESULT_FAIL  # goals are refused until the tripped watchdog is cleared
        if address <= ct.HARDWARE_ERROR_STATUS < address + len(data) or address >= ct.PRESENT_CURRENT:
            return ERR_ACCESS  # read-only registers
        if address == ct.TORQUE_ENABLE and data[0] and s.hardware_error:
            return ERR_RESULT_FAIL  # torque stays off until a reboot clears the hardware error
        s.table[address : address + len(data)] = data
        if address <= ct.OPERATING_MODE < address + len(data):
            s.mode_writes.append(data[ct.OPERATING_MODE - address])
        return 0

    def _handle_sync(self, p: Packet, now: float) -> None:
        if len(p.params) < 4:
            return
        address = p.params[0] | p.params[1] << 8
        length = p.params[2] | p.params[3] << 8
        rest = p.params[4:]
        if p.instruction == INST_SYNC_WRITE:
            step = 1 + length
            for i in range(0, len(rest) - step + 1, step):
                sid = rest[i]
                if sid in self.servos and self._alive(self.servos[sid], now):
                    self._write(self.servos[sid], address, bytes(rest[i + 1 : i + step]))
            return
        ids = [i for i in rest if i in self.servos]
        if p.instruction == INST_SYNC_READ:
            # the servos answer back to back on the wire: one write, so this thread cannot be preempted
            # between two replies for longer than the bus node waits for the next one
            replies = b"".join(
                self._status_now(s, 0, bytes(s.table[address : address + length]))
                for s in (self.servos[sid] for sid in ids)
                if self._alive(s, now)
            )
            if replies:
                self._send(replies)
            return
        entries = []
        for sid in ids:
            s = self.servos[sid]
            if not self._alive(s, now):
                break  # the servos after a silent one never get their turn: the packet is cut short
            entries.append(Status(sid, s.error_byte(), bytes(s.table[address : address + length])))
        packet = bytearray(encode_fast_sync_status(entries)) if entries else bytearray()
        if len(entries) < len(ids) and packet:
            packet = packet[:-2]  # cut short where the silent servo should have spoken
        if any(self.servos[e.id].bad_crc for e in entries) and packet:
            packet[-1] ^= 0x5A
        if packet:
            self._send(bytes(packet))


def main(argv: list[str] | None = None) -> int:
    """Run a chain for manual tests: ``python -m snake_hw.emulators.dynamixel_chain /tmp/ttyDXL``."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("path", type=Path)
    parser.add_argument("--firmware", type=int, default=48)
    args = parser.parse_args(argv)
    from snake_core.config import load_config

    cfg = load_config().motors
    chain = DynamixelChain.for_config(args.path, [*cfg.pitch_ids, *cfg.yaw_ids], cfg.active_wheel_id, args.firmware)
    with chain:
        print(f"Dynamixel chain of {len(chain.servos)} servos at {args.path}; Ctrl-C to stop", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
