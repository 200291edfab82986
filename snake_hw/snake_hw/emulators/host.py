"""The emulated chain and board in a process of their own, driven from another through a line protocol.

Emulators that run as threads of a test process share its interpreter lock with everything else that
process does (a ROS node spinning, polling, assertions). On a loaded machine that starved the chain
for over a second, which a servo on the robot's bus never is (CI: "no servo has answered for 1.10 s"
in rows whose fault was elsewhere). In a process of its own the chain competes for a core like any
node, not for a lock.

Protocol: the parent writes one JSON object per line to the host's stdin and reads one per line
from its stdout: ``{"op": ...}`` in, ``{"ok": true, "value": ...}`` or ``{"ok": false, "error":
"..."}`` out. The first line in is the spec (which devices, where); the first line out says ready.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Self

from snake_hw.emulators.arduino import ArduinoBoard
from snake_hw.emulators.dynamixel_chain import DynamixelChain, EmulatedServo

if TYPE_CHECKING:
    from snake_core.config import SnakeConfig

# What the parent may change or call: the faults the tests inject, nothing else.
# ``position`` is a joint moved by hand (a test's start pose), not a register the bus could write.
SERVO_ATTRS = frozenset(
    {"no_reply", "bad_crc", "offline_until", "load", "late_replies", "late_by", "mode_writes", "position"}
)
SERVO_METHODS = frozenset({"overload", "overheat"})
DEVICE_METHODS = frozenset({"pull_cable", "plug_cable"})
BOARD_METHODS = DEVICE_METHODS | {"set_load", "set_imu_pitch"}
BOARD_ATTRS = frozenset({"garbage_next", "cut_next", "bad_checksum_next", "skip_next"})
START_TIMEOUT = 60.0  # s: a spawned interpreter imports numpy and the config on a loaded machine
ANSWER_TIMEOUT = 30.0  # s


class HostError(Exception):
    """The host process did not start, did not answer, or refused a request."""


@dataclass(frozen=True)
class ChainSpec:
    path: Path
    ids: list[int]
    wheel_id: int
    firmware: int = 48

    @classmethod
    def for_config(cls, path: Path, cfg: SnakeConfig) -> ChainSpec:
        """Every pitch and yaw servo of the config and its active wheel, on the pty at ``path``."""
        return cls(path, [*cfg.motors.pitch_ids, *cfg.motors.yaw_ids], cfg.motors.active_wheel_id)


@dataclass(frozen=True)
class BoardSpec:
    path: Path
    fits: list[tuple[float, float]]
    v_ref: float
    r_m: float
    loads: dict[int, float] = field(default_factory=dict)  # FSR 1..20 -> N

    @classmethod
    def for_config(cls, path: Path, cfg: SnakeConfig, loads: dict[int, float] | None = None) -> BoardSpec:
        """The config's FSR circuit and calibration on the pty at ``path``; ``loads`` FSR 1..20 -> N."""
        return cls(path, cfg.fsr_calibration.fits, cfg.sensors.fsr.v_ref, cfg.sensors.fsr.r_m, dict(loads or {}))


# -- the host process ---------------------------------------------------------------------------


def _handle(req: dict[str, Any], chain: DynamixelChain | None, board: ArduinoBoard | None) -> Any:
    op = req.get("op")
    if op == "servos":
        if chain is None:
            raise HostError("no chain")
        return [
            {"id": s.id, "table": bytes(s.table).hex(), "position": s.position, "mode_writes": s.mode_writes}
            for s in (chain.servo(int(i)) for i in req["ids"])
        ]
    if op == "servo_set":
        if chain is None or req["attr"] not in SERVO_ATTRS:
            raise HostError(f"cannot set servo attribute {req.get('attr')!r}")
        setattr(chain.servo(int(req["id"])), req["attr"], req["value"])
        return None
    if op == "servo_call":
        if chain is None or req["method"] not in SERVO_METHODS:
            raise HostError(f"cannot call servo method {req.get('method')!r}")
        getattr(chain.servo(int(req["id"])), req["method"])()
        return None
    if op == "chain_call":
        if chain is None or req["method"] not in DEVICE_METHODS:
            raise HostError(f"cannot call chain method {req.get('method')!r}")
        getattr(chain, req["method"])()
        return None
    if op == "board_call":
        if board is None or req["method"] not in BOARD_METHODS:
            raise HostError(f"cannot call board method {req.get('method')!r}")
        getattr(board, req["method"])(*req.get("args", []))
        return None
    if op == "board_set":
        if board is None or req["attr"] not in BOARD_ATTRS:
            raise HostError(f"cannot set board attribute {req.get('attr')!r}")
        value = req["value"]
        with board.lock:
            setattr(board, req["attr"], bytes.fromhex(value) if req["attr"] == "garbage_next" else value)
        return None
    raise HostError(f"unknown op {op!r}")


def _raise_priority() -> None:
    """Nice -10 where allowed (root, as in CI), else nothing.

    On the robot the servos and the board are hardware of their own that nothing on the PC can starve.
    Here they share the cores, and a loaded `make test` starved this process for about a second
    (2026-12-24: the board silent for 1 s and a servo's Bus Watchdog tripped in the stale-commander
    row, as the controller switched seven servos to current mode). A higher priority keeps the
    emulated devices running as devices do; the host is light (20 servos at 31 Hz, a 23 Hz board).
    """
    with contextlib.suppress(OSError):
        os.nice(-10)


def serve(lines: Any, out: Any) -> int:
    """The host: read the spec, run the devices, answer requests until "stop" or the end of input."""
    _raise_priority()
    spec = json.loads(lines.readline() or "{}")
    chain = board = None
    if spec.get("chain"):
        c = spec["chain"]
        chain = DynamixelChain.for_config(Path(c["path"]), list(c["ids"]), int(c["wheel_id"]), int(c["firmware"]))
    if spec.get("board"):
        b = spec["board"]
        board = ArduinoBoard(Path(b["path"]), [tuple(f) for f in b["fits"]], float(b["v_ref"]), float(b["r_m"]))
        for fsr, newtons in b["loads"].items():
            board.set_load(int(fsr), float(newtons))
    devices = [d for d in (chain, board) if d is not None]
    for d in devices:
        d.start()
    try:
        ready = {"order": chain.order if chain else [], "pid": os.getpid()}
        out.write(json.dumps({"ok": True, "value": ready}) + "\n")
        out.flush()
        for line in lines:
            req = json.loads(line)
            if req.get("op") == "stop":
                break
            try:
                answer = {"ok": True, "value": _handle(req, chain, board)}
            except Exception as exc:  # every refusal goes back to the parent as words, the host stays up
                answer = {"ok": False, "error": f"{type(exc).__name__}: {exc}"}
            out.write(json.dumps(answer) + "\n")
            out.flush()
    finally:
        for d in devices:
            d.stop()
    return 0


# -- the parent's side --------------------------------------------------------------------------


class EmulatorHost:
    """Start the host process, inject faults into it, read its servos' registers; a context manager."""

    def __init__(self, chain: ChainSpec | None = None, board: BoardSpec | None = None) -> None:
        self.chain = chain
        self.board = board
        self.order: list[int] = []
        self.pid = 0  # the host process, once started
        self._proc: subprocess.Popen[bytes] | None = None
        self._buffer = b""
        self._lock = threading.Lock()

    def start(self) -> Self:
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "snake_hw.emulators.host"], stdin=subprocess.PIPE, stdout=subprocess.PIPE
        )
        spec: dict[str, Any] = {}
        if self.chain is not None:
            c = self.chain
            spec["chain"] = {"path": str(c.path), "ids": c.ids, "wheel_id": c.wheel_id, "firmware": c.firmware}
        if self.board is not None:
            b = self.board
            spec["board"] = {
                "path": str(b.path),
                "fits": [list(f) for f in b.fits],
                "v_ref": b.v_ref,
                "r_m": b.r_m,
                "loads": {str(k): v for k, v in b.loads.items()},
            }
        self._send(spec)
        ready = self._receive(START_TIMEOUT)
        self.order = list(ready["order"])
        self.pid = int(ready["pid"])
        return self

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()

    def stop(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if proc.poll() is None:
            try:
                assert proc.stdin is not None
                proc.stdin.write(b'{"op": "stop"}\n')
                proc.stdin.close()
                proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                proc.kill()
                proc.wait(timeout=10)
        if proc.stdout is not None:
            proc.stdout.close()

    def _send(self, obj: Any) -> None:
        proc = self._proc
        if proc is None or proc.stdin is None or proc.poll() is not None:
            raise HostError("the emulator host is not running")
        try:
            proc.stdin.write(json.dumps(obj).encode() + b"\n")
            proc.stdin.flush()
        except OSError as exc:
            raise HostError(f"the emulator host is gone: {exc}") from exc

    def _receive(self, timeout: float) -> Any:
        proc = self._proc
        assert proc is not None and proc.stdout is not None
        fd = proc.stdout.fileno()
        end = time.monotonic() + timeout
        while b"\n" not in self._buffer:
            left = end - time.monotonic()
            ready, _, _ = select.select([fd], [], [], max(0.0, left))
            if not ready:
                raise HostError(f"the emulator host did not answer in {timeout:.0f} s")
            chunk = os.read(fd, 65536)
            if not chunk:
                raise HostError(f"the emulator host exited (code {proc.wait(timeout=10)})")
            self._buffer += chunk
        line, self._buffer = self._buffer.split(b"\n", 1)
        answer = json.loads(line)
        if not answer.get("ok"):
            raise HostError(str(answer.get("error")))
        return answer.get("value")

    def ask(self, **request: Any) -> Any:
        """One request, one answer (requests from several threads are taken one at a time)."""
        with self._lock:
            self._send(request)
            return self._receive(ANSWER_TIMEOUT)

    # the faults and views the tests use

    def set_servo(self, sid: int, attr: str, value: Any) -> None:
        self.ask(op="servo_set", id=sid, attr=attr, value=value)

    def servo_call(self, sid: int, method: str) -> None:
        self.ask(op="servo_call", id=sid, method=method)

    def chain_call(self, method: str) -> None:
        self.ask(op="chain_call", method=method)

    def board_call(self, method: str, *args: Any) -> None:
        self.ask(op="board_call", method=method, args=list(args))

    def set_board(self, attr: str, value: Any) -> None:
        """A one-shot line fault of the board (``garbage_next`` bytes, ``cut_next``, ``skip_next`` ...)."""
        self.ask(op="board_set", attr=attr, value=value.hex() if isinstance(value, bytes) else value)

    def servos(self, ids: list[int]) -> list[EmulatedServo]:
        """A copy of each servo's control table and position, read at one instant of the chain."""
        out = []
        for entry in self.ask(op="servos", ids=ids):
            s = EmulatedServo(int(entry["id"]))
            s.table[:] = bytes.fromhex(entry["table"])
            s.position = float(entry["position"])
            s.mode_writes = [int(m) for m in entry["mode_writes"]]
            out.append(s)
        return out


class RemoteServo:
    """One hosted servo as the in-process one reads: every attribute read is a fresh copy of its registers.

    Setting an attribute the host allows (``SERVO_ATTRS``) injects it; ``overload()`` and ``overheat()``
    are called in the host. A test written against :class:`EmulatedServo` runs unchanged, except that
    a list it reads (``mode_writes``) is a copy: assign to change it.
    """

    def __init__(self, host: EmulatorHost, sid: int) -> None:
        object.__setattr__(self, "_host", host)
        object.__setattr__(self, "id", sid)

    def __getattr__(self, name: str) -> Any:
        if name in SERVO_METHODS:
            return lambda: self._host.servo_call(self.id, name)
        return getattr(self._host.servos([self.id])[0], name)

    def __setattr__(self, name: str, value: Any) -> None:
        self._host.set_servo(self.id, name, value)


class RemoteChain:
    """The chain of a host as the in-process :class:`DynamixelChain` reads: ``path``, ``servo(id)``, the cable."""

    def __init__(self, host: EmulatorHost) -> None:
        if host.chain is None:
            raise HostError("the host runs no chain")
        self.host = host
        self.path = host.chain.path

    def servo(self, sid: int) -> RemoteServo:
        return RemoteServo(self.host, sid)

    def pull_cable(self) -> None:
        self.host.chain_call("pull_cable")

    def plug_cable(self) -> None:
        self.host.chain_call("plug_cable")


class RemoteBoard:
    """The board of a host as the in-process :class:`ArduinoBoard` reads: ``path``, loads, IMU, cable, line faults."""

    def __init__(self, host: EmulatorHost) -> None:
        if host.board is None:
            raise HostError("the host runs no board")
        object.__setattr__(self, "host", host)
        object.__setattr__(self, "path", host.board.path)

    def __getattr__(self, name: str) -> Any:
        if name in BOARD_METHODS:
            return lambda *args: self.host.board_call(name, *args)
        raise AttributeError(f"a hosted board has no {name!r} the parent may use")

    def __setattr__(self, name: str, value: Any) -> None:
        self.host.set_board(name, value)


@contextlib.contextmanager
def hosted_chain(path: Path, cfg: SnakeConfig) -> Iterator[RemoteChain]:
    """The robot's chain of ``cfg`` on ``path``, in a host process for the ``with`` block."""
    with EmulatorHost(ChainSpec.for_config(path, cfg)) as host:
        yield RemoteChain(host)


@contextlib.contextmanager
def hosted_board(path: Path, cfg: SnakeConfig, loads: dict[int, float] | None = None) -> Iterator[RemoteBoard]:
    """The sensor board of ``cfg`` on ``path`` (FSR loads in N by number), in a host process for the block."""
    with EmulatorHost(board=BoardSpec.for_config(path, cfg, loads)) as host:
        yield RemoteBoard(host)


if __name__ == "__main__":
    raise SystemExit(serve(sys.stdin, sys.stdout))
