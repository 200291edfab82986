"""Gains and end rules as ROS parameters: descriptors, the schema's refusals, export-params, `ros2 run` from an install."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from snake_core.config import load_config

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
VENV_BIN = Path(sys.executable).parent
SNAKE = str(VENV_BIN / "snake")
GAIN_FIELDS = ["period", "gain", "target_force", "max_force_error", "snapshot"]  # PHcParams


def _spin_until(executor: Any, done: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not done():
        executor.spin_once(timeout_sec=0.05)
    assert done(), f"timed out waiting for {what}"


def _call(executor: Any, client: Any, request: Any, timeout: float = 20.0) -> Any:
    assert client.wait_for_service(timeout_sec=timeout), f"no service {client.srv_name}"
    future = client.call_async(request)
    _spin_until(executor, future.done, timeout, client.srv_name)
    return future.result()


class ParamClient:
    """rcl_interfaces parameter services of one node, as `ros2 param` calls them."""

    def __init__(self, context: Any, node_name: str) -> None:
        from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.node = Node("param_client", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.list = self.node.create_client(ListParameters, f"/{node_name}/list_parameters")
        self.describe = self.node.create_client(DescribeParameters, f"/{node_name}/describe_parameters")
        self.get = self.node.create_client(GetParameters, f"/{node_name}/get_parameters")
        self.set = self.node.create_client(SetParameters, f"/{node_name}/set_parameters")

    def names(self, prefix: str) -> list[str]:
        from rcl_interfaces.srv import ListParameters

        result = _call(self.executor, self.list, ListParameters.Request(prefixes=[prefix], depth=0)).result
        return list(result.names)

    def descriptors(self, names: list[str]) -> dict[str, Any]:
        from rcl_interfaces.srv import DescribeParameters

        reply = _call(self.executor, self.describe, DescribeParameters.Request(names=names))
        return {d.name: d for d in reply.descriptors}

    def value(self, name: str) -> Any:
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        (v,) = _call(self.executor, self.get, GetParameters.Request(names=[name])).values
        return parameter_value_to_python(v)

    def put(self, name: str, value: Any) -> Any:
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        (result,) = _call(
            self.executor, self.set, SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        ).results
        return result

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


def test_export_params_writes_the_params_file_ros_reads(tmp_path: Path) -> None:
    out = tmp_path / "params.yaml"
    run = subprocess.run(
        [SNAKE, "config", "export-params", "--controller", "P+HC", "-o", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    doc = yaml.safe_load(out.read_text())
    config = load_config()
    ctrl = doc["controller"]["ros__parameters"]
    assert ctrl["controller"] == "P+HC"
    assert list(ctrl["gains"]) == GAIN_FIELDS
    assert ctrl["gains"]["gain"] == pytest.approx(0.4) and ctrl["gains"]["period"] == pytest.approx(8.0)
    rules = doc["trial_supervisor"]["ros__parameters"]["rules"]
    assert rules["stuck_distance"] == pytest.approx(config.trial.stuck_distance)  # SI: 5 mm -> 0.005
    assert rules["climb_pitch"] == pytest.approx(config.trial.climb_pitch)  # SI: 30 deg -> rad
    bad = subprocess.run(
        [SNAKE, "config", "export-params", "--controller", "nope"], capture_output=True, text=True, check=False
    )
    assert bad.returncode == 2 and "no controller 'nope' is registered" in bad.stderr and "Traceback" not in bad.stderr


@pytest.fixture(scope="module")
def install(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A colcon install of the controller's packages (the venv already holds snake_msgs)."""
    ws = tmp_path_factory.mktemp("ws")
    prefix = str(Path(sys.executable).parents[1])
    env = {
        **os.environ,
        "AMENT_PREFIX_PATH": prefix,
        "CMAKE_PREFIX_PATH": prefix,
        "PATH": f"{VENV_BIN}{os.pathsep}{os.environ['PATH']}",
    }
    paths = [str(REPO / p) for p in ("snake_core", "snake_ros", "snake_controllers")]
    run = subprocess.run(
        [str(VENV_BIN / "colcon"), "--log-base", "log", "build", "--base-paths", *paths],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return ws / "install"


def _ros2_run(install: Path, package: str, executable: str) -> list[str]:
    """What `ros2 run package executable` runs: lib/<package>/<executable> of the package's prefix (ament index)."""
    marker = install / package / "share" / "ament_index" / "resource_index" / "packages" / package
    assert marker.is_file(), f"{package} is not in the ament index of {install}"
    exe = install / package / "lib" / package / executable
    assert os.access(exe, os.X_OK), f"{exe} is not an executable"
    assert exe.read_text().startswith(f"#!{VENV_BIN}"), "the node script runs with the environment it was built in"
    return ["bash", "-c", f'source "{install}/setup.bash" && exec "{exe}" "$@"', executable]


@pytest.fixture
def controller_process(install: Path, tmp_path: Path) -> Iterator[Callable[..., subprocess.Popen[str]]]:
    started: list[subprocess.Popen[str]] = []

    def start(*args: str) -> subprocess.Popen[str]:
        proc = subprocess.Popen(
            [*_ros2_run(install, "snake_controllers", "controller_node"), "--ros-args", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        started.append(proc)
        return proc

    yield start
    for proc in started:
        if proc.poll() is None:
            proc.send_signal(2)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def test_ros2_run_controller_node_shows_every_gain_and_refuses_out_of_range(
    controller_process: Callable[..., subprocess.Popen[str]], ros_context: Any, tmp_path: Path
) -> None:
    params = tmp_path / "params.yaml"
    subprocess.run([SNAKE, "config", "export-params", "-o", str(params)], check=True, capture_output=True)
    text = params.read_text().replace("gain: 0.4", "gain: 0.5")  # the file's values are the node's
    params.write_text(text)
    proc = controller_process("-p", "controller:=P+HC", "--params-file", str(params))
    client = ParamClient(ros_context, "controller")
    try:
        names = client.names("gains")
        assert sorted(names) == sorted(f"gains.{f}" for f in GAIN_FIELDS)
        described = client.descriptors(names)
        gain = described["gains.gain"]
        assert "k_1 of Eq. 3" in gain.description and "[rad/(s*N)]" in gain.description
        assert gain.additional_constraints.startswith("allowed: >= 0 and <= 10 (rad/(s*N))")
        assert "allowed: > 0 and <= 600 (s)" in described["gains.period"].additional_constraints
        assert "one of 'goal', 'measured'" in described["gains.snapshot"].additional_constraints
        assert all(d.description for d in described.values())
        assert client.descriptors(["controller"])["controller"].read_only
        assert client.value("gains.gain") == pytest.approx(0.5)
        refused = client.put("gains.gain", 20.0)
        assert not refused.successful
        assert refused.reason == "ROS parameter: gains.gain: found 20.0; allowed: >= 0 and <= 10 (rad/(s*N))"
        assert client.value("gains.gain") == pytest.approx(0.5)
        wrong = client.put("gains.snapshot", "sometimes")
        assert not wrong.successful and "one of 'goal', 'measured'" in wrong.reason
        assert client.put("gains.period", 4.0).successful
        assert client.value("gains.period") == pytest.approx(4.0)
    finally:
        client.close()
    assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""


def test_a_gain_out_of_range_on_the_command_line_is_a_clear_exit(
    controller_process: Callable[..., subprocess.Popen[str]],
) -> None:
    proc = controller_process("-p", "controller:=P+HC", "-p", "gains.max_force_error:=0.0")
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2, out
    assert "gains.max_force_error: found 0.0; allowed: > 0 and <= 20 (N)" in out and "Traceback" not in out


def test_gains_are_refused_while_a_trial_runs_and_rebuild_the_controller_after(ros_context: Any) -> None:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    from snake_controllers.controller_node import ControllerNode
    from snake_core.signals import MotorReadings
    from snake_msgs.msg import MotorStates
    from snake_ros import msgconv, topics

    node = ControllerNode(context=ros_context, parameter_overrides=[Parameter("controller", value="P+HC")])
    io = Node("test_io", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(io)
    pub = io.create_publisher(MotorStates, topics.MOTOR_STATES, topics.SENSOR_QOS)
    start, stop = (
        io.create_client(Trigger, topics.SRV_CONTROLLER_START),
        io.create_client(Trigger, topics.SRV_CONTROLLER_STOP),
    )
    names = tuple(f"pitch_{j}" for j in range(1, 11))
    try:

        def feed() -> bool:
            r = MotorReadings.empty(names, tuple(range(1, 11)), stamp=float(io.get_clock().now().nanoseconds) * 1e-9)
            r.valid[:] = True
            r.position[:] = np.radians(10.0)
            pub.publish(msgconv.motor_states_to_msg(r))
            return node.builder.has_motors

        _spin_until(executor, feed, 10.0, "motor states at the controller")
        assert _call(executor, start, Trigger.Request()).success
        result = node.set_parameters([Parameter("gains.gain", value=0.3)])[0]
        assert not result.successful and "refused while controller P+HC runs a trial" in result.reason
        assert node.controller.params.gain == pytest.approx(0.4)
        assert _call(executor, stop, Trigger.Request()).success
        assert node.set_parameters([Parameter("gains.gain", value=0.3)])[0].successful
        assert node.controller.params.gain == pytest.approx(0.3)
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        io.destroy_node()


def test_supervisor_declares_every_end_rule_with_its_descriptor(ros_context: Any) -> None:
    exe = shutil.which("supervisor_node", path=str(VENV_BIN))
    assert exe is not None
    bad = subprocess.run(
        [exe, "--ros-args", "-p", "rules.stuck_time:=-1.0"], capture_output=True, text=True, timeout=60, check=False
    )
    assert bad.returncode != 0 and "rules.stuck_time: found -1.0; allowed: > 0 (s)" in bad.stdout + bad.stderr
    proc = subprocess.Popen(
        [exe, "--ros-args", "-p", "record:=false"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    client = ParamClient(ros_context, "trial_supervisor")
    try:
        names = client.names("rules")
        for rule in (
            "max_duration",
            "stuck_time",
            "stuck_distance",
            "periodic_cycles",
            "stall_wait",
        ):
            assert f"rules.{rule}" in names
        d = client.descriptors(["rules.climb_pitch", "rules.stuck_distance"])
        assert "[rad]" in d["rules.climb_pitch"].description and "[m]" in d["rules.stuck_distance"].description
        refused = client.put("rules.max_duration", 5000.0)
        assert not refused.successful and "rules.max_duration: found" in refused.reason
        assert "allowed: > 0 and <= 3600 (s)" in refused.reason
        assert client.put("rules.stuck_time", 20.0).successful  # the trial has not started: the graph is not there
    finally:
        client.close()
        proc.send_signal(2)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
