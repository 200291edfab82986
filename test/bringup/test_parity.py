"""One trial (controller, case, seed) run in-process and through ROS: the same bag, and the same robot motion.

Both runners drive the one engine (snake_bringup.engine) and the one controller loop
(snake_controllers.loop), so the bags must carry the same topics and types, /controller_status the
same states, reasons, values and sensor ages, /trial_status the same phases and ending. The head
wheel's trajectories, from each trial's own start, must agree within HEAD_TOLERANCE.

Why they can differ at all: MuJoCo is deterministic, but in the graph the controller ticks on /clock
while the twin's sensor messages travel over DDS beside it, so a tick can compute on a reading one
31 Hz motor period older than in process, and the controller starts at the supervisor's first tick
after its clock reached the settled twin rather than at the in-process runner's. Each such difference
moves a joint goal by what the joint travels in one reading period (~0.03 s at the controllers'
rates), which moves the head by well under a millimetre over the trial.

HEAD_TOLERANCE is trial.stuck_distance, 5 mm (config/trial.yaml): the smallest displacement S2.3's
end rules distinguish (stuck, moved backward). Two trajectories closer than that cannot end
differently by any position rule, which is what "the same trial" has to mean for a campaign run
in-process to stand for the trials `snake trial` runs. The measured gap is printed in the assertion.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from snake_bringup.inprocess import TrialSpec, run_trial
from snake_core.config import load_config
from snake_core.names import trial_slug

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SNAKE = str(Path(sys.executable).with_name("snake"))
CONTROLLER, CASE, SEED, DURATION = "P+HC", "ii", 2, 5.0
HEAD_TOLERANCE = load_config().trial.stuck_distance  # m, see the module docstring
# Sensor ages: one motor-state period (31 Hz) is the most a reading can lag in the graph and not in process.
AGE_TOLERANCE = 1.0 / 31.0 + 1e-3  # s


def _stamp(msg: Any) -> float:
    return float(msg.header.stamp.sec) + float(msg.header.stamp.nanosec) * 1e-9


def read_bag(bag: Path) -> tuple[dict[str, str], dict[str, list[Any]]]:
    from rosbags.highlevel import AnyReader

    from snake_analysis.bag import snake_typestore

    types: dict[str, str] = {}
    messages: dict[str, list[Any]] = {}
    with AnyReader([bag], default_typestore=snake_typestore()) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, _t, raw in reader.messages():
            messages.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return types, messages


def _runs(seq: list[Any]) -> list[Any]:
    """``seq`` with repeats collapsed: a, a, b, a -> a, b, a."""
    return [v for i, v in enumerate(seq) if i == 0 or v != seq[i - 1]]


def _head(messages: dict[str, list[Any]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Head wheel x and z against time since the controller's first RUNNING tick."""
    status = messages["/controller_status"]
    t0 = min(_stamp(m) for m in status if m.state == 1)
    track = messages["/wheel_tracking"]
    t = np.array([_stamp(m) for m in track]) - t0
    x = np.array([m.x[0] for m in track])
    z = np.array([m.z[0] for m in track])
    keep = t >= 0
    return t[keep], x[keep], z[keep]


def _received(ages: np.ndarray[Any, Any], field: str) -> np.ndarray[Any, Any]:
    """The ages from the first reading on: -1 (never received) may only come before it.

    A controller that does not need a sensor runs before its first message (seen in a loaded run:
    P's first RUNNING tick of the graph came before the first /imu, the bridge's 23 Hz).
    """
    first = next((i for i, a in enumerate(ages) if a >= 0), len(ages))
    assert np.all(ages[:first] == -1.0), (field, ages[:first])
    assert first < len(ages) and np.all(ages[first:] >= 0), (field, ages[first:])
    return ages[first:]


def test_the_same_trial_in_process_and_through_ros(tmp_path: Path) -> None:
    inproc = run_trial(TrialSpec(CONTROLLER, CASE, SEED, tmp_path / "inproc", max_duration=DURATION), load_config())
    run = subprocess.run(
        [
            SNAKE,
            "trial",
            "--controller",
            CONTROLLER,
            "--case",
            CASE,
            "--seed",
            str(SEED),
            "--max-duration",
            str(DURATION),
            "--no-picture",
            "--out",
            str(tmp_path / "ros"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    name = trial_slug(CONTROLLER, CASE, SEED)
    ros = json.loads((tmp_path / "ros" / name / "result.json").read_text())

    # the same ending, by the same rule, and the same start pose (the seed places and settles the twin)
    assert (
        (ros["outcome"], ros["reason"])
        == (inproc.outcome, inproc.reason)
        == ("failure", "maximum trial duration reached")
    )
    assert ros["initial_shape"] == pytest.approx(inproc.initial_shape, abs=1e-9)
    assert ros["duration"] == pytest.approx(inproc.duration, abs=0.15)  # the rules run at 10 Hz

    ros_types, ros_msgs = read_bag(tmp_path / "ros" / name / "bag")
    in_types, in_msgs = read_bag(tmp_path / "inproc" / name / "bag")
    assert in_types == ros_types  # the same topics with the same types

    # /controller_status: the same states, reasons and value names, sensor ages within one reading period
    def states(msgs: dict[str, list[Any]]) -> list[tuple[int, str]]:
        return _runs([(m.state, m.reason) for m in msgs["/controller_status"]])

    # the graph's controller waits (for motor states, then for /controller/start) before it runs; after
    # that both tell the same story
    ros_states, in_states = states(ros_msgs), states(in_msgs)
    assert ros_states[ros_states.index((1, "")) :] == in_states[in_states.index((1, "")) :]
    assert {s for s, _ in ros_states} == {s for s, _ in in_states}
    running = {
        label: [m for m in msgs["/controller_status"] if m.state == 1]
        for label, msgs in (("ros", ros_msgs), ("in", in_msgs))
    }
    assert (
        Counter(tuple(kv.key for kv in m.values) for m in running["ros"]).keys()
        == Counter(tuple(kv.key for kv in m.values) for m in running["in"]).keys()
    )
    for field in ("motor_state_age", "contact_age", "imu_age"):
        ros_age = _received(np.array([getattr(m, field) for m in running["ros"]]), field)
        in_age = _received(np.array([getattr(m, field) for m in running["in"]]), field)
        assert abs(np.median(ros_age) - np.median(in_age)) <= AGE_TOLERANCE, field
        assert abs(ros_age.max() - in_age.max()) <= AGE_TOLERANCE, field

    # /trial_status: settling, running, ended, and the same last word (the graph also says IDLE while it waits)
    def phases(msgs: dict[str, list[Any]]) -> list[int]:
        return _runs([m.phase for m in msgs["/trial_status"] if m.phase != 0])

    assert phases(ros_msgs) == phases(in_msgs) == [2, 3, 4]
    for msgs in (ros_msgs, in_msgs):
        last = msgs["/trial_status"][-1]
        assert (last.outcome, last.reason) == ("failure", "maximum trial duration reached")

    # the head wheel's trajectory from the controller's start
    t_r, x_r, z_r = _head(ros_msgs)
    t_i, x_i, z_i = _head(in_msgs)
    end = min(t_r[-1], t_i[-1])
    assert end > DURATION - 0.5
    grid = np.arange(0.0, end, 0.05)
    dx = np.abs(np.interp(grid, t_r, x_r) - np.interp(grid, t_i, x_i))
    dz = np.abs(np.interp(grid, t_r, z_r) - np.interp(grid, t_i, z_i))
    moved = float(np.ptp(x_i))
    assert moved > 0.01  # the head went somewhere, so agreeing is not trivial
    print(
        f"parity {CONTROLLER} case {CASE} seed {SEED}: head |dx| max {dx.max() * 1e3:.3f} mm, |dz| max "
        f"{dz.max() * 1e3:.3f} mm over {end:.1f} s (head moved {moved * 1e3:.1f} mm); tolerance {HEAD_TOLERANCE * 1e3:.1f} mm"
    )
    assert dx.max() < HEAD_TOLERANCE and dz.max() < HEAD_TOLERANCE, (
        f"head trajectories differ by up to {dx.max() * 1e3:.2f} mm in x, {dz.max() * 1e3:.2f} mm in z "
        f"(tolerance {HEAD_TOLERANCE * 1e3:.1f} mm; the head moved {moved * 1e3:.1f} mm)"
    )
