"""What the operator sees during `snake trial`: a live line on a terminal, plain lines in a pipe, a fast clear no-robot exit."""

from __future__ import annotations

import io
import os
import pty
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest

from snake_bringup.monitor import Console, LineLimiter, Snapshot, log_event, status_text
from snake_bringup.preflight import check_port

SNAKE = str(Path(sys.executable).with_name("snake"))


def test_status_text_names_its_clocks() -> None:
    s = Snapshot(phase=3, elapsed=12.34, distance=0.042, stalls=1, dropped=2, heard=True)
    text = status_text(s, "sim clock", 30.0)
    assert text.startswith("RUNNING") and "trial time   12.3 s (sim clock)" in text
    assert "head   +4.2 cm" in text and "stalls 1" in text and "dropped 2" in text and "s wall clock]" in text
    assert "(wall clock)" in status_text(Snapshot(), "sim clock", 1.0)


def test_piped_console_prints_plain_lines_on_phase_changes() -> None:
    out = io.StringIO()
    c = Console(out, "sim", tty=False)
    c.status(Snapshot())  # first line
    for _ in range(50):  # no change, no time passed: nothing more
        c.status(Snapshot(phase=2, heard=True))
    c.status(Snapshot(phase=3, heard=True, elapsed=1.0))
    c.line("bus WARN: slow")
    c.close()
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue() and "\x1b" not in out.getvalue()
    assert [ln.split()[0] for ln in lines] == ["starting", "SETTLING", "RUNNING", "bus"]


def test_repeated_lines_are_rate_limited() -> None:
    t = [0.0]
    lim = LineLimiter(period=10.0, now=lambda: t[0])
    shown = []
    for _ in range(43):  # the bus node's 43 identical INFO lines of issue 13, one every 0.5 s
        shown.append(lim.admit("port /dev/ttyUSB0 is not a USB-serial device"))
        t[0] += 0.5
    printed = [s for s in shown if s is not None]
    assert len(printed) == 3 and printed[0] == "port /dev/ttyUSB0 is not a USB-serial device"
    assert printed[1].endswith("(repeated 19 more times in 10 s)")
    assert lim.admit("another line") == "another line"


def test_ros_log_lines_lose_their_epoch_stamp() -> None:
    line = "[ERROR] [1797371510.073386991] [dynamixel_bus]: cannot open /dev/ttyUSB0"
    assert log_event(line) == ("ERROR", "dynamixel_bus", "cannot open /dev/ttyUSB0")
    assert log_event("[INFO] [1797371510.0] [dynamixel_bus]: fine") is None


def test_port_checks_name_the_fix(tmp_path: Path) -> None:
    missing = check_port("motors.port", str(tmp_path / "ttyUSB9"), "Dynamixel (U2D2)", "plug in the U2D2")
    assert missing is not None and "no such device" in missing.message() and "motors.port" in missing.message()
    plain = tmp_path / "file"
    plain.write_text("")
    p = check_port("sensors.port", str(plain), "Arduino", "plug it in")
    assert p is not None and p.problem == "not a serial device"
    assert check_port("motors.port", os.ttyname(pty.openpty()[1]), "x", "y") is None


def test_no_robot_attached_exits_fast_with_one_clear_message(tmp_path: Path, config_copy: Path) -> None:
    hardware = config_copy / "hardware.yaml"
    text = hardware.read_text()
    assert "port: /dev/ttyUSB0" in text and "port: /dev/ttyACM0" in text
    gone = tmp_path / "dev"  # ports that surely are not there, whatever this machine has plugged in
    hardware.write_text(
        text.replace("/dev/ttyUSB0", str(gone / "ttyUSB0")).replace("/dev/ttyACM0", str(gone / "ttyACM0"))
    )
    runs = tmp_path / "runs"
    # the interpreter's own start-up is the floor; the trial command must add under 5 s to it
    t0 = time.monotonic()
    subprocess.run([SNAKE, "trial", "--help"], capture_output=True, timeout=120, check=True)
    floor = time.monotonic() - t0
    t0 = time.monotonic()
    run = subprocess.run(
        [
            SNAKE,
            "trial",
            "--hardware",
            "real",
            "--controller",
            "P",
            "--case",
            "i",
            "--out",
            str(runs),
            "--config-dir",
            str(config_copy),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    took = time.monotonic() - t0
    assert run.returncode == 1
    lines = [ln for ln in (run.stdout + run.stderr).splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert "cannot open the Dynamixel (U2D2) port" in lines[0] and "Fix:" in lines[0]
    assert "Traceback" not in run.stderr
    assert took < floor + 5.0, (took, floor)
    assert not runs.exists() or not any(runs.iterdir())  # no trial folder: no trial began


@pytest.mark.ros
def test_snake_trial_on_a_terminal_shows_the_live_line(tmp_path: Path) -> None:
    master, slave = pty.openpty()
    proc = subprocess.Popen(
        [
            SNAKE,
            "trial",
            "--controller",
            "P",
            "--case",
            "i",
            "--out",
            str(tmp_path),
            "--max-duration",
            "3",
            "--no-picture",
        ],
        stdin=slave,
        stdout=slave,
        stderr=slave,
        close_fds=True,
    )
    os.close(slave)
    chunks = []
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 1.0)
            if ready:
                try:
                    data = os.read(master, 65536)
                except OSError:  # EIO: the child closed the terminal
                    break
                if not data:
                    break
                chunks.append(data)
            elif proc.poll() is not None:
                break
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=30)
        os.close(master)
    text = b"".join(chunks).decode("utf-8", "replace")
    assert proc.returncode == 0, text[-3000:]
    # redrawn in place: carriage return and erase-line before each state of the line
    assert "\r\x1b[2K" in text
    live = [part for part in text.split("\r\x1b[2K") if part.startswith("RUNNING")]
    assert live, text[-3000:]
    assert "(sim clock)" in live[-1] and "head" in live[-1] and "stalls" in live[-1] and "dropped" in live[-1]
    assert "outcome    FAILURE" in text  # the summary follows on a fresh line


def test_campaign_lists_take_commas_and_spaces_from_the_subcommands_parser(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from snake_bringup.cli import build_parser

    parser = build_parser()
    a = parser.parse_args(["campaign", "--cases", "i", "ii,iii", "--controllers", "P,P+HC", "P+BC(A)"])
    assert a.cases == ["i", "ii", "iii"] and a.controllers == ["P", "P+HC", "P+BC(A)"]
    assert parser.parse_args(["campaign"]).cases == ["i", "ii", "iii", "iv", "v"]
    assert parser.parse_args(["sweep", "--cases", "iv", "v"]).cases == ["iv", "v"]
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(["campaign", "--cases", ",,"])
    assert exc.value.code == 2 and "snake campaign: error: argument --cases" in capsys.readouterr().err
