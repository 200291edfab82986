"""`snake trial --start climb` on the twin: the supervisor climbs (S2.2) through the ROS graph, then runs the trial."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from snake_core.config import load_config

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SNAKE = str(Path(sys.executable).with_name("snake"))


def _stamp(msg: Any) -> float:
    stamp = msg.header.stamp
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def test_trial_started_by_climbing_through_the_graph(tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    from snake_analysis.bag import snake_typestore
    from snake_msgs.msg import TrialStatus

    config = load_config()
    cmd = [SNAKE, "trial", "--controller", "P", "--case", "i", "--start", "climb", "--max-duration", "3"]
    run = subprocess.run(
        [*cmd, "--out", str(tmp_path), "--no-picture"], capture_output=True, text=True, timeout=240, check=False
    )
    assert run.returncode == 0, run.stdout + run.stderr
    trial = tmp_path / "p_i_s0000"
    result = json.loads((trial / "result.json").read_text())
    assert result["reason"] == "maximum trial duration reached", result
    # the supervisor judges the end rules on its 10 Hz tick of /clock, and the twin steps with the
    # controller, not with it: on a loaded machine the tick can come a period or two of sim time late
    assert 3.0 - 1e-6 <= result["duration"] <= 3.0 + 0.35
    lift = config.robot.active_wheel.lift_angle
    assert abs(result["initial_shape"][9] - lift) < math.radians(3.0)

    messages: dict[str, list[Any]] = {}
    with AnyReader([trial / "bag"], default_typestore=snake_typestore()) as reader:
        for conn, _t, raw in reader.messages():
            messages.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))

    # climbing, then running: the controller started only after the climb
    phases = [(_stamp(m), m.phase) for m in messages["/trial_status"]]
    climbing = [t for t, p in phases if p == TrialStatus.PHASE_CLIMBING]
    running = [t for t, p in phases if p == TrialStatus.PHASE_RUNNING]
    assert climbing and running and min(running) > max(climbing)

    # the supervisor's climbing commands: the joint at the bump (goal = climb_pitch) advanced 1, 2, ... 7
    # while the active wheel spun, then the wheel stopped and joint 10 lifted it
    climb_cmds = [m for m in messages["/motor_commands"] if "active_wheel" in m.name]
    bump_joints: list[int] = []
    for m in climb_cmds:
        goal = np.asarray(m.goal)
        if goal[-1] > 0:
            (at,) = np.flatnonzero(np.isclose(goal[:9], config.trial.climb_pitch, atol=1e-9))
            if not bump_joints or bump_joints[-1] != at + 1:
                bump_joints.append(int(at) + 1)
    assert bump_joints == list(range(1, config.trial.climb_last_wheel))
    last = np.asarray(climb_cmds[-1].goal)
    assert last[-1] == 0.0 and last[9] == pytest.approx(result["initial_shape"][9], abs=1e-9)

    # where the robot was when the controller started: wheel 8 on the bump's rear slope, active wheel lifted
    tracks = [m for m in messages["/wheel_tracking"] if _stamp(m) <= min(running)]
    w = tracks[-1]
    r = config.robot.wheels.radius
    assert 0.0 <= w.x[7] <= 0.05 and w.z[7] > r + 0.01
    assert w.x[8] < 0.0
    assert w.z[10] > r + 0.03
