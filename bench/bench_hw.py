"""Bench of the hardware side: bus transactions, bytes and wire-time ceilings per cycle, driver CPU, cycle rate
against the emulated chain, and longer fuzzing of the packet decoder and the line parser."""

from __future__ import annotations

import argparse
import random
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import contextlib

from _common import Figures, figure, main

from snake_core.config import load_config
from snake_hw.bridge.protocol import LineError, parse_line
from snake_hw.dynamixel import protocol
from snake_hw.dynamixel.client import DynamixelBus
from snake_hw.emulators.dynamixel_chain import DynamixelChain


def _fuzz(n: int) -> tuple[float, float]:
    rng = random.Random(4)
    t = time.perf_counter()
    for _ in range(n):
        data = protocol.HEADER + rng.randbytes(rng.randrange(0, 48))
        with contextlib.suppress(protocol.ProtocolError):
            protocol.decode(data)
    decode_us = (time.perf_counter() - t) / n * 1e6
    t = time.perf_counter()
    for _ in range(n):
        with contextlib.suppress(LineError):
            parse_line(b"$SNK," + rng.randbytes(rng.randrange(0, 200)))
    return decode_us, (time.perf_counter() - t) / n * 1e6


def run(args: argparse.Namespace) -> Figures:
    cfg = load_config()
    cycles = 100 if args.quick else 600
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ttyDXL"
        chain = DynamixelChain.for_config(
            path, [*cfg.motors.pitch_ids, *cfg.motors.yaw_ids], cfg.motors.active_wheel_id
        )
        with chain:
            bus = DynamixelBus(cfg.motors, cfg.robot, port=str(path))
            bus.open()
            n_servos = len(bus.servos)
            for _ in range(20):  # warm up, and past the first housekeeping read
                bus.cycle(time.monotonic)
            port = bus.port
            assert port is not None
            tx0, b0 = bus.stats.transactions, port.bytes_in + port.bytes_out
            cpu0, wall0 = time.thread_time(), time.perf_counter()
            for _ in range(cycles):
                bus.cycle(time.monotonic)
            cpu = (time.thread_time() - cpu0) / cycles  # this thread only: the emulator runs in its own
            wall = (time.perf_counter() - wall0) / cycles
            tx = (bus.stats.transactions - tx0) / cycles
            steady_bytes = bus.stats.last_cycle_bytes
            avg_bytes = (port.bytes_in + port.bytes_out - b0) / cycles
            bus.close("off")
    decode_us, parse_us = _fuzz(20_000 if args.quick else 200_000)
    bits = 10.0 * steady_bytes
    return {
        "hw.bus.servos": figure(n_servos, "servos", "20 on the bus (19 read, wheel written on change)"),
        "hw.bus.transactions_per_cycle": figure(tx, "transactions", "2 (1 read + 1 write); housekeeping amortised"),
        "hw.bus.bytes_per_cycle": figure(steady_bytes, "B", "one Fast Sync Read + one Sync Write"),
        "hw.bus.bytes_per_cycle_avg": figure(avg_bytes, "B", "with 1 Hz temperature/voltage reads"),
        "hw.bus.wire_ceiling_1mbps": figure(1e6 / bits, "Hz", ">= 31 Hz"),
        "hw.bus.wire_ceiling_4mbps": figure(4e6 / bits, "Hz", ""),
        "hw.bus.cpu_per_cycle_ms": figure(cpu * 1e3, "ms", "driver thread CPU; < 3 ms"),
        "hw.bus.cycle_rate_emulated": figure(1.0 / wall, "Hz", ">= 31 Hz back to back"),
        "hw.fuzz.packet_decode_us": figure(decode_us, "us", "per random packet"),
        "hw.fuzz.line_parse_us": figure(parse_us, "us", "per random line"),
    }


if __name__ == "__main__":
    main(run, __doc__ or "")
