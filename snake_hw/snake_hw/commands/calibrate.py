"""`snake calibrate fsr`: the S1.5 calibration of each FSR, step by step, written as config/fsr_calibration.yaml."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import IO

import serial

from snake_core.argtypes import duration, existing_dir, existing_path
from snake_core.config import ConfigError, load_config
from snake_core.fsr import G, resistance_from_voltage
from snake_hw.bridge.protocol import (
    N_FSR,
    ST_CALIBRATING,
    LineError,
    LineSplitter,
    Reply,
    format_command,
    parse_message,
)

HELP = "calibrate sensors: `snake calibrate fsr` runs the S1.5 FSR procedure"
STEP = 0.98  # N, one 100 g mass
TOP = 5.88  # N, six masses


class CalibrationError(Exception):
    """The board gave no usable reading, or too few loaded points to fit a line."""


def load_sequence() -> list[float]:
    """0 -> 5.88 N in 0.98 N steps and back down (S1.5)."""
    up = [round(k * STEP, 2) for k in range(round(TOP / STEP) + 1)]
    return up + up[-2::-1]


def fit_log_log(forces: Sequence[float], resistances: Sequence[float]) -> tuple[float, float, float]:
    """Least squares of ln F - ln g = k ln R + b over the loaded points; returns (k, b, r2)."""
    pts = [
        (math.log(r), math.log(f) - math.log(G))
        for f, r in zip(forces, resistances, strict=True)
        if f > 0.0 and math.isfinite(r) and r > 0.0
    ]
    if len(pts) < 3:
        raise CalibrationError(f"only {len(pts)} loaded points with a finite resistance; a fit needs 3")
    n = len(pts)
    mx = sum(x for x, _ in pts) / n
    my = sum(y for _, y in pts) / n
    sxx = sum((x - mx) ** 2 for x, _ in pts)
    if sxx == 0.0:
        raise CalibrationError("the resistance did not change with the load: is the sensor connected?")
    k = sum((x - mx) * (y - my) for x, y in pts) / sxx
    b = my - k * mx
    ss_res = sum((y - (k * x + b)) ** 2 for x, y in pts)
    ss_tot = sum((y - my) ** 2 for _, y in pts)
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else 0.0
    return k, b, max(0.0, min(1.0, r2))


class BoardReader:
    """Averages one FSR's voltage over a window of lines from the board.

    Boards running firmware/ are put in calibration mode (``$CAL,<fsr>``: that FSR oversampled 16 times
    a line); a board that does not acknowledge it (the Python emulator, older sketches) is read as is."""

    def __init__(self, port: str, baud: int, out: IO[str] | None = None) -> None:
        try:
            self.serial = serial.Serial(port, baud, timeout=0.05)
        except (serial.SerialException, OSError) as exc:
            raise CalibrationError(f"cannot open the FSR board at {port}: {exc}") from exc
        self.splitter = LineSplitter()
        self.out = out
        self.selected = 0
        self.cal_mode: bool | None = None  # None until the board has answered (or not) one CAL command

    def _select(self, fsr: int) -> None:
        """Ask for calibration mode on ``fsr`` (0 ends it); waits up to 1 s for the board's $ACK."""
        if self.cal_mode is False or fsr == self.selected:
            return
        self.serial.write(format_command("CAL", fsr))
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            for line in self.splitter.feed(self.serial.read(4096)):
                try:
                    msg = parse_message(line)
                except LineError:
                    continue
                if isinstance(msg, Reply) and msg.tag == "ACK" and msg.fields[:2] == ("CAL", str(fsr)):
                    self.cal_mode = True
                    self.selected = fsr
                    return
                if isinstance(msg, Reply) and msg.tag == "ERR":
                    raise CalibrationError(f"the board refused calibration mode: {','.join(msg.fields)}")
        if self.cal_mode is None and self.out is not None:
            print("  (the board has no calibration mode: plain 23 Hz lines are averaged)", file=self.out)
        self.cal_mode = False

    def voltage(self, fsr: int, window: float) -> float:
        self._select(fsr)
        self.serial.reset_input_buffer()
        self.splitter = LineSplitter()
        values: list[float] = []
        deadline = time.monotonic() + max(window, 0.05)
        hard = deadline + 2.0
        while time.monotonic() < deadline or (not values and time.monotonic() < hard):
            for line in self.splitter.feed(self.serial.read(4096)):
                try:
                    msg = parse_message(line)
                except LineError:
                    continue
                if isinstance(msg, Reply) or (self.cal_mode and not msg.status & ST_CALIBRATING):
                    continue  # a line sampled before the mode switch
                values.append(msg.voltages[fsr - 1])
        if not values:
            raise CalibrationError("no valid line from the FSR board in 2 s: check the port and the board")
        return sum(values) / len(values)

    def close(self) -> None:
        if self.cal_mode:
            with contextlib.suppress(CalibrationError, serial.SerialException, OSError):
                self._select(0)
        self.serial.close()


def calibrate_sensor(
    fsr: int,
    read_voltage: Callable[[int], float],
    ask: Callable[[str], None],
    settle: float,
    v_ref: float,
    r_m: float,
    out: IO[str],
) -> tuple[float, float, float]:
    loads = load_sequence()
    forces, resistances = [], []
    side = "left" if fsr % 2 else "right"
    for step, load in enumerate(loads, 1):
        grams = round(load / STEP) * 100
        ask(f"FSR {fsr} (wheel {(fsr + 1) // 2} {side}) step {step}/{len(loads)}: load {load:.2f} N ({grams} g)")
        time.sleep(settle)  # S1.5: the reading is taken 5 s after the load changed
        v = read_voltage(fsr)
        r = resistance_from_voltage(v, v_ref, r_m)
        forces.append(load)
        resistances.append(r)
        print(f"  V = {v:.4f} V, R = {r:.0f} ohm", file=out, flush=True)
    k, b, r2 = fit_log_log(forces, resistances)
    print(f"FSR {fsr}: k = {k:.4f}, b = {b:.4f}, r2 = {r2:.4f}", file=out, flush=True)
    return k, b, r2


def write_calibration(path: Path, fits: Sequence[tuple[float, float, float | None]], date: str) -> None:
    lines = [
        "# FSR calibration (S1.5): ln F = k ln R + ln g + b with F in N, R in ohm; FSR 2k-1 is the left and",
        "# FSR 2k the right sensor of wheel k. Written by `snake calibrate fsr`; r2 is the log-log fit quality.",
        "fsr_calibration:",
        f"  date: {date!r}",
        "  sensors:",
    ]
    for i, (k, b, r2) in enumerate(fits, 1):
        side = "left" if i % 2 else "right"
        quality = f", r2: {r2:.4f}" if r2 is not None else ""
        lines.append(f"    - {{k: {k:.4f}, b: {b:.4f}{quality}}}   # FSR {i}, wheel {(i + 1) // 2} {side}")
    path.write_text("\n".join(lines) + "\n")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("what", choices=["fsr"], help="what to calibrate")
    parser.add_argument("--port", default=None, help="serial device of the FSR board (default: sensors.port)")
    parser.add_argument(
        "--config-dir", type=existing_dir, default=None, help="config directory (default: the shipped one)"
    )
    parser.add_argument("--sensors", default="1-20", help="FSRs to calibrate, e.g. 1-20 or 3,4")
    parser.add_argument("--settle", type=duration, default=5.0, help="s to wait after each load change (S1.5: 5)")
    parser.add_argument("--window", type=duration, default=0.5, help="s of lines averaged per reading")
    parser.add_argument(
        "--answers", type=existing_path, default=None, help="file answering each prompt (default: stdin)"
    )
    parser.add_argument(
        "--output", type=Path, default=None, help="where to write (default: <config>/fsr_calibration.yaml)"
    )


def _sensors(text: str) -> list[int]:
    chosen: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        try:
            if len(part) > 12:
                raise ValueError
            a, b = int(lo), int(hi or lo)
        except ValueError:
            raise CalibrationError(
                f"--sensors {text[:40]!r}: {part[:20]!r} is not a number or a range like 3-4"
            ) from None
        if not (1 <= a <= N_FSR and 1 <= b <= N_FSR):  # before expanding: 1-999999999 must not fill memory
            raise CalibrationError(
                f"--sensors {text[:40]!r}: FSR {a if not 1 <= a <= N_FSR else b} is outside 1..{N_FSR}"
            )
        chosen += range(a, b + 1)
    bad = [i for i in chosen if not 1 <= i <= N_FSR]
    if bad:
        raise CalibrationError(f"--sensors {text!r}: FSR {bad[0]} is outside 1..{N_FSR}")
    return chosen


def main(args: argparse.Namespace) -> int:
    try:
        cfg = load_config(args.config_dir)
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return 2
    try:
        sensors = _sensors(args.sensors)
    except CalibrationError as exc:
        print(exc, file=sys.stderr)
        return 2
    answers: IO[str] = args.answers.open() if args.answers else sys.stdin
    out = sys.stdout

    def ask(prompt: str) -> None:
        print(f"{prompt}, then press Enter", file=out, flush=True)
        if not answers.readline():
            raise CalibrationError("no more answers: calibration stopped before the end, nothing written")

    port = args.port or cfg.sensors.port
    fsr = cfg.sensors.fsr
    fits: list[tuple[float, float, float | None]] = [(s.k, s.b, s.r2) for s in cfg.fsr_calibration.sensors]
    try:
        reader = BoardReader(port, cfg.sensors.baud, out)
        try:
            for i in sensors:
                fits[i - 1] = calibrate_sensor(
                    i, lambda n: reader.voltage(n, args.window), ask, args.settle, fsr.v_ref, fsr.r_m, out
                )
        finally:
            reader.close()
    except CalibrationError as exc:
        print(f"calibration failed: {exc}", file=sys.stderr)
        return 1
    target = args.output or (args.config_dir or Path(cfg_dir())) / "fsr_calibration.yaml"
    write_calibration(target, fits, datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"))
    print(f"wrote {target}", file=out)
    return 0


def cfg_dir() -> Path:
    from snake_core.config import config_dir

    return config_dir()


if __name__ == "__main__":
    cli = argparse.ArgumentParser(prog="snake calibrate", description=HELP)
    add_arguments(cli)
    raise SystemExit(main(cli.parse_args()))
