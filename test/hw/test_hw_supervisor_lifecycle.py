"""Issue 12 item 3: the supervisor drives the robot's lifecycle nodes to active, or refuses the trial, named.

The nodes run as on the robot (autostart:=false, as the bringup starts them) against the pty emulators;
the supervisor is started on its own, so its refusal and exit code are seen directly.
"""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from snake_core.config import load_config
from snake_hw.emulators.host import RemoteBoard, RemoteChain, hosted_board, hosted_chain

pytestmark = [pytest.mark.ros, pytest.mark.slow]

CFG = load_config()
EXIT_ABORTED = 3


# each in a process of its own, as the devices of the robot are (threads of this process starve with it)
def _board(tmp_path: Path) -> contextlib.AbstractContextManager[RemoteBoard]:
    return hosted_board(tmp_path / "ttyACM", CFG, {fsr: 1.0 for fsr in range(1, 21)})


def _chain(tmp_path: Path) -> contextlib.AbstractContextManager[RemoteChain]:
    return hosted_chain(tmp_path / "ttyDXL", CFG)


def _supervise(start_node: Callable[..., Any], trial_dir: Path, config: Path, **extra: str) -> tuple[int, str, dict]:
    params = {
        "controller": "P",
        "case": "i",
        "hardware": "real",
        "start": "none",
        "record": "false",
        "max_duration": "1.0",
        "trial_dir": str(trial_dir),
        "config_dir": str(config),
        **extra,
    }
    supervisor = start_node("supervisor_node", params)
    try:
        code = supervisor.proc.wait(timeout=120)
    finally:
        out = supervisor.stop()
    return code, out, json.loads((trial_dir / "result.json").read_text())


def _nodes(start_node: Callable[..., Any], config: Path, port: str, acm: str) -> None:
    common = {"config_dir": str(config), "autostart": "false"}
    start_node("dynamixel_bus_node", {**common, "port": port})
    start_node("fsr_imu_bridge_node", {**common, "port": acm})
    start_node("controller_node", {"config_dir": str(config), "controller": "P"})


def test_the_supervisor_brings_the_robot_up_and_runs_the_trial(start_node, tmp_path: Path, config_copy) -> None:
    with _chain(tmp_path) as chain, _board(tmp_path) as board:
        _nodes(start_node, config_copy, str(chain.path), str(board.path))
        code, out, result = _supervise(start_node, tmp_path / "trial", config_copy)
    assert code == 0, out
    assert result["reason"] == "maximum trial duration reached", result
    # configure, then activate, each node once, in that order (the supervisor's log)
    steps = [line.split("lifecycle: ", 1)[1] for line in out.splitlines() if "lifecycle: " in line]
    for node in ("dynamixel_bus", "fsr_imu_bridge"):
        assert [s for s in steps if s.endswith(f"/{node}")] == [f"configure /{node}", f"activate /{node}"], steps


def test_a_failed_configure_refuses_the_trial_naming_the_device(start_node, tmp_path: Path, config_copy) -> None:
    missing = tmp_path / "no-such-tty"
    with _board(tmp_path) as board:
        _nodes(start_node, config_copy, str(missing), str(board.path))
        t0 = time.monotonic()
        code, out, result = _supervise(start_node, tmp_path / "trial", config_copy)
    assert code == EXIT_ABORTED, out
    assert result["fault"] == "lifecycle" and result["initial_shape"] is None, result
    reason = result["reason"]
    assert reason.startswith("refused to start: dynamixel_bus: configure failed"), reason
    assert str(missing) in reason, reason  # the bus node's own words: which device it could not open
    assert time.monotonic() - t0 < 90


def test_an_unmanaged_node_left_inactive_is_refused(start_node, tmp_path: Path, config_copy) -> None:
    with _chain(tmp_path) as chain, _board(tmp_path) as board:
        _nodes(start_node, config_copy, str(chain.path), str(board.path))
        code, out, result = _supervise(start_node, tmp_path / "trial", config_copy, manage_lifecycle="false")
    assert code == EXIT_ABORTED, out
    assert result["fault"] == "lifecycle", result
    assert "is unconfigured (lifecycle): configure it (ros2 lifecycle set" in result["reason"], result
    assert "manage_lifecycle:=true" in result["reason"]
