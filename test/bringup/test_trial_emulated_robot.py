"""A trial on the robot's code path: bus node and bridge against the Dynamixel and Arduino emulators on ptys.

The nodes are the ones that run on the robot; only the device paths (in a copied config) differ. The
trial ends by a rule, and the servos are left in the configured safe state.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from snake_core.config import load_config
from snake_hw.emulators.host import BoardSpec, ChainSpec, EmulatorHost

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SNAKE = str(Path(sys.executable).with_name("snake"))
REPO_CONFIG = Path(__file__).resolve().parents[2] / "config"


@pytest.fixture
def robot(tmp_path: Path) -> Iterator[tuple[Path, EmulatorHost]]:
    """The emulated chain and board in a process of their own (EmulatorHost says why), every wheel loaded."""
    cfg = load_config(REPO_CONFIG)
    chain = ChainSpec.for_config(tmp_path / "ttyDXL", cfg)
    loads = dict.fromkeys(range(1, 21), 1.0)  # every wheel on the ground
    board = BoardSpec.for_config(tmp_path / "ttyACM", cfg, loads)
    config_dir = tmp_path / "config"
    shutil.copytree(REPO_CONFIG, config_dir)
    hardware = config_dir / "hardware.yaml"
    text = hardware.read_text().replace("/dev/ttyUSB0", str(chain.path)).replace("/dev/ttyACM0", str(board.path))
    # the robot path runs on the config's own domain: this test run's, so parallel runs never meet
    text = text.replace("domain_id: 57", f"domain_id: {os.environ['ROS_DOMAIN_ID']}")
    hardware.write_text(text)
    with EmulatorHost(chain, board) as devices:
        yield config_dir, devices


def run_trial(config_dir: Path, out: Path, extra: list[str]) -> subprocess.CompletedProcess[str]:
    args = [SNAKE, "trial", "--controller", "P", "--case", "i", "--hardware", "real", "--start", "none"]
    args += ["--config-dir", str(config_dir), "--out", str(out), "--max-duration", "3", "--no-picture", *extra]
    return subprocess.run(args, capture_output=True, text=True, timeout=180, check=False)


def test_robot_trial_against_emulators_holds_at_the_end(tmp_path: Path, robot: tuple[Path, EmulatorHost]) -> None:
    from rosbags.highlevel import AnyReader

    from snake_analysis.bag import snake_typestore

    config_dir, devices = robot
    run = run_trial(config_dir, tmp_path / "runs", [])
    trial = tmp_path / "runs" / "p_i_s0000"
    assert run.returncode == 0, (
        run.stdout + run.stderr + "".join(p.read_text()[-1500:] for p in (trial / "logs").glob("*.log"))
    )
    result = json.loads((trial / "result.json").read_text())
    assert result["hardware"] == "real" and result["outcome"] == "failure"
    assert result["reason"] == "maximum trial duration reached"
    with AnyReader([trial / "bag"], default_typestore=snake_typestore()) as reader:
        topics = {c.topic for c in reader.connections}
        assert {
            "/motor_states",
            "/contact_forces",
            "/imu",
            "/link_pitches",
            "/motor_commands",
            "/trial_status",
        } <= topics
        assert "/wheel_tracking" not in topics  # no camera on the robot
        states = [reader.deserialize(raw, c.msgtype) for c, _t, raw in reader.messages() if c.topic == "/motor_states"]
    assert len(states) > 60  # 31 Hz for more than 3 s
    assert len(states[-1].name) == 19
    # the bus read every servo to the end: none went unread for silent_after, the bus's own rule for a silent
    # servo (one cycle of the emulated chain can come late on a loaded machine: CI once saw only pitch_1 in
    # the very last reading, after a Fast Sync Read reply came too late and its Sync Read fallback too)
    cfg = load_config(config_dir)
    end = _stamp(states[-1])
    recent = [m for m in states if _stamp(m) >= end - cfg.motors.silent_after]
    assert all(any(m.valid[i] for m in recent) for i in range(19)), [list(m.valid) for m in recent]
    # safe state "hold" (config): every pitch servo still has torque when the trial is over
    assert all(s.torque for s in devices.servos(list(cfg.motors.pitch_ids)))


def test_robot_trial_torque_off_at_the_end_when_configured(tmp_path: Path, robot: tuple[Path, EmulatorHost]) -> None:
    config_dir, devices = robot
    trial_yaml = config_dir / "trial.yaml"
    trial_yaml.write_text(trial_yaml.read_text().replace("safe_state: hold", "safe_state: off"))
    run = run_trial(config_dir, tmp_path / "runs", [])
    assert run.returncode == 0, run.stdout + run.stderr
    cfg = load_config(config_dir)
    assert not any(s.torque for s in devices.servos(list(cfg.motors.pitch_ids)))


def _stamp(msg: Any) -> float:
    return float(msg.header.stamp.sec) + float(msg.header.stamp.nanosec) * 1e-9
