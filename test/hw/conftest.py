"""Fixtures of the hardware tests: emulated devices on ptys, node processes, and a listener over real DDS."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

BIN = Path(sys.executable).parent


class Listener:
    """A test-side rclpy node that records what the node under test publishes and calls its services."""

    def __init__(self, context: Any) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import Imu

        from snake_msgs.msg import ContactForces, LinkPitches, MotorCommand, MotorStates
        from snake_ros import topics

        self.node = rclpy.create_node("hw_test_listener", context=context)
        self.lock = threading.Lock()
        self.msgs: dict[str, list[tuple[float, Any]]] = {}
        for name, kind in (
            (topics.MOTOR_STATES, MotorStates),
            (topics.DIAGNOSTICS, DiagnosticArray),
            (topics.CONTACT_FORCES, ContactForces),
            (topics.IMU, Imu),
            (topics.LINK_PITCHES, LinkPitches),
        ):
            self.msgs[name] = []
            self.node.create_subscription(kind, name, self._keep(name), topics.SUB_QOS)
        self.commands = self.node.create_publisher(MotorCommand, topics.MOTOR_COMMANDS, topics.DATA_QOS)
        self.states_pub = self.node.create_publisher(MotorStates, topics.MOTOR_STATES, topics.DATA_QOS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.running = True
        self.thread.start()

    def _spin(self) -> None:
        while self.running:
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:
                if not self.running:
                    return
                raise

    def _keep(self, name: str) -> Callable[[Any], None]:
        def keep(msg: Any) -> None:
            with self.lock:
                self.msgs[name].append((time.monotonic(), msg))

        return keep

    def get(self, name: str, since: float = 0.0) -> list[Any]:
        with self.lock:
            return [m for t, m in self.msgs[name] if t >= since]

    def wait_for(self, predicate: Callable[[], Any], timeout: float) -> Any:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = predicate()
            if value:
                return value
            time.sleep(0.02)
        return predicate()

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 10.0) -> Any:
        """The service's answer; the request is sent again every ASK_AGAIN s until one comes.

        rmw_fastrtps drops the answer to a fresh client whose reply reader the server has not yet
        matched (snake_bringup.lifecycle.ASK_AGAIN says more). The services called through here leave
        the robot the same when a request comes twice (torque, mode; a second reboot finds no servo in
        error), but a repeated reboot's answer lists no servo: a test that checks it fails as before.
        """
        from snake_bringup.lifecycle import ASK_AGAIN

        client = self.node.create_client(srv_type, name)
        try:
            assert client.wait_for_service(timeout_sec=timeout), f"service {name} never appeared"
            deadline = time.monotonic() + timeout
            futures = [client.call_async(request)]
            again = time.monotonic() + ASK_AGAIN
            while time.monotonic() < deadline:
                done = [f for f in futures if f.done()]
                if done:
                    return done[0].result()
                if time.monotonic() >= again:
                    futures.append(client.call_async(request))
                    again = time.monotonic() + ASK_AGAIN
                time.sleep(0.01)
            raise AssertionError(f"service {name} did not answer within {timeout} s ({len(futures)} requests)")
        finally:
            self.node.destroy_client(client)

    def statuses(self, name_part: str, since: float = 0.0) -> list[Any]:
        return [s for arr in self.get("/diagnostics", since) for s in arr.status if name_part in s.name]

    def close(self) -> None:
        self.running = False
        self.thread.join(timeout=2.0)
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def listener(ros_context: Any) -> Iterator[Listener]:
    lst = Listener(ros_context)
    try:
        yield lst
    finally:
        lst.close()


class NodeProcess:
    """A node started from its console script, exactly as a launch file starts it on the robot."""

    def __init__(self, script: str, params: dict[str, str]) -> None:
        args = [str(BIN / script), "--ros-args"]
        for key, value in params.items():
            args += ["-p", f"{key}:={value}"]
        self.proc = subprocess.Popen(
            args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=os.environ.copy()
        )
        self.output = ""

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=8.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5.0)
        assert self.proc.stdout is not None
        self.output = self.proc.stdout.read()
        return self.output


@pytest.fixture
def start_node() -> Iterator[Callable[[str, dict[str, str]], NodeProcess]]:
    started: list[NodeProcess] = []

    def start(script: str, params: dict[str, str]) -> NodeProcess:
        node = NodeProcess(script, params)
        started.append(node)
        return node

    yield start
    for node in started:
        node.stop()
