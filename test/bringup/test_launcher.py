"""The trial plan: which nodes start with which parameters, and a folder of its own for every run."""

from __future__ import annotations

import json
from pathlib import Path

from snake_bringup.launcher import NodeSpec, TrialPlan
from snake_core.config import load_config


def test_twin_trial_nodes_and_parameters(tmp_path: Path) -> None:
    plan = TrialPlan("P+BC(A)", "v", seed=7, out=tmp_path)
    plan.claim_folder()
    specs = {s.executable: s.params for s in plan.nodes(load_config())}
    assert list(specs) == [
        "recorder_node",
        "robot_state_node",
        "mock_hardware_node",
        "controller_node",
        "supervisor_node",
    ]
    assert specs["robot_state_node"]["use_sim_time"] is True  # TF stamped on the twin's clock
    assert specs["mock_hardware_node"]["lockstep"] is True and specs["mock_hardware_node"]["auto_start"] is False
    assert specs["mock_hardware_node"]["use_sim_time"] is False  # the twin is the clock
    assert all(specs[n]["use_sim_time"] is True for n in ("recorder_node", "controller_node", "supervisor_node"))
    assert specs["supervisor_node"]["start"] == "settle" and specs["supervisor_node"]["trial_dir"] == str(
        tmp_path / "p-bc-a_v_s0007"
    )
    meta = json.loads(str(specs["recorder_node"]["metadata"]))
    assert (
        meta["controller"] == "P+BC(A)"
        and meta["seed"] == "7"
        and meta["runner"] == "ros"
        and meta["config_digest"] == load_config().digest()
    )


def test_robot_trial_climbs_by_default(tmp_path: Path) -> None:
    specs = {s.executable: s.params for s in TrialPlan("P", "i", hardware="real", out=tmp_path).nodes(load_config())}
    assert "dynamixel_bus_node" in specs and "fsr_imu_bridge_node" in specs and "mock_hardware_node" not in specs
    assert specs["supervisor_node"]["start"] == "climb" and specs["controller_node"]["use_sim_time"] is False


def test_a_repeated_trial_gets_its_own_folder(tmp_path: Path) -> None:
    first = TrialPlan("P", "i", out=tmp_path).claim_folder()
    second = TrialPlan("P", "i", out=tmp_path).claim_folder()
    third = TrialPlan("P", "i", out=tmp_path).claim_folder()
    assert [first.name, second.name, third.name] == ["p_i_s0000", "p_i_s0000-2", "p_i_s0000-3"]


def test_node_arguments_are_ros_parameters() -> None:
    argv = NodeSpec("snake_bringup", "supervisor_node", {"a": True, "b": 1.5, "c": "x y"}).argv()
    assert argv[0].endswith("supervisor_node") and argv[1] == "--ros-args"
    assert argv[2:] == ["-p", "a:=true", "-p", "b:=1.5", "-p", "c:=x y"]


def test_the_fallback_never_replaces_a_real_end_reason(tmp_path: Path) -> None:
    from snake_bringup.engine import make_result, trial_id
    from snake_bringup.launcher import TrialLauncher

    config = load_config()
    plan = TrialPlan("P", "i", out=tmp_path)
    plan.claim_folder()

    def ended(reason: str, died: str, after_end: bool) -> str:
        result = make_result(
            trial_id("P", "i", 0), config, hardware="sim", outcome="aborted", reason=reason, started_at="t"
        )
        result.write(plan.trial_dir)
        launcher = TrialLauncher(plan, config)
        launcher.died, launcher.died_after_end = died, after_end
        return launcher._result(0.0).reason

    died = "recorder_node exited with code -11 (see logs/recorder_node.log)"
    # the supervisor found the fault itself: it stands, whatever dies afterwards
    assert ended("dynamixel_bus: servo 3 silent", died, after_end=False) == "dynamixel_bus: servo 3 silent"
    # a node that crashes on its way out, after the result was written, changes nothing
    assert ended("interrupted (SIGINT)", died, after_end=True) == "interrupted (SIGINT)"
    # the launcher's own interrupt, sent because a node died, is replaced by what died
    assert ended("interrupted (SIGINT)", died, after_end=False) == died
    # no result at all: the launcher's own, naming the supervisor's exit
    (plan.trial_dir / "result.json").unlink()
    launcher = TrialLauncher(plan, config)
    assert "before writing a result" in launcher._result(0.0).reason


def test_a_result_the_supervisor_could_not_write_is_an_error_not_a_fallback(tmp_path: Path) -> None:
    import subprocess
    import sys

    import pytest

    from snake_bringup.engine import ResultError
    from snake_bringup.launcher import EXIT_NO_RESULT, Running, TrialLauncher

    plan = TrialPlan("P", "i", out=tmp_path)
    plan.claim_folder()
    launcher = TrialLauncher(plan, load_config())
    # a supervisor that exits as supervisor_node does when result.json cannot be written
    process = subprocess.Popen([sys.executable, "-c", f"raise SystemExit({EXIT_NO_RESULT})"])
    process.wait(timeout=30)
    launcher.running.append(Running(NodeSpec("snake_bringup", "supervisor_node"), process, tmp_path / "s.log"))
    with pytest.raises(ResultError, match="could not write"):
        launcher._result(0.0)
    assert not (plan.trial_dir / "result.json").exists()  # no made-up result in its place
