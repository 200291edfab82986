"""Real-time factor of the MuJoCo twin: a 100 s trial in-process, and through the mock node in lockstep."""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import Figures, figure, main

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))

from snake_core.config import load_config
from snake_core.signals import MODE_POSITION, JointCommand
from snake_hw.twin import Twin


def wave_goals(shape: np.ndarray, t: float) -> np.ndarray:
    """A stand-in controller: a small travelling wave on joints 1..9 around the initial shape (cheap)."""
    return shape[:9] + 0.1 * np.sin(2.0 * np.pi * 0.2 * t - 0.6 * np.arange(9))


def bench_inprocess(duration: float) -> tuple[float, float, int]:
    config = load_config()
    twin = Twin(config, "i", seed=0)
    shape = twin.start()
    twin.read()
    names = config.robot.pitch_names[:9]
    modes = np.full(9, MODE_POSITION, dtype=np.uint8)
    period = 1.0 / config.controllers.rate
    steps = round(duration / period)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        twin.write(JointCommand(twin.time, names, modes, wave_goals(shape, twin.time)))
        twin.step(period)
        twin.read()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    return duration / wall, duration / cpu, twin.stalls


def bench_lockstep(duration: float) -> tuple[float, int]:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from snake_hw.mock_hardware_node import MockHardware
    from snake_msgs.msg import ControllerStatus, MotorCommand, MotorStates
    from snake_ros import msgconv, topics

    config = load_config()
    context = Context()
    rclpy.init(context=context)
    try:
        twin = Twin(config, "i", seed=0)
        shape = twin.start()
        twin.read()
        mock = Node("mock_hardware", context=context)
        hw = MockHardware(mock, config, twin, lockstep=True, rtf=1.0)
        mock_exec = SingleThreadedExecutor(context=context)
        mock_exec.add_node(mock)
        ctrl = Node("bench_controller", context=context)
        cmd_pub = ctrl.create_publisher(MotorCommand, topics.MOTOR_COMMANDS, topics.DATA_QOS)
        status_pub = ctrl.create_publisher(ControllerStatus, topics.CONTROLLER_STATUS, topics.DATA_QOS)
        names = list(config.robot.pitch_names[:9])

        def on_clock(msg: Clock) -> None:
            t = msgconv.from_time(msg.clock)
            goals = wave_goals(shape, t).tolist()
            cmd_pub.publish(MotorCommand(header=msgconv.header(t), name=names, mode=[MODE_POSITION] * 9, goal=goals))
            status_pub.publish(ControllerStatus(header=msgconv.header(t), state=ControllerStatus.STATE_RUNNING))

        ctrl.create_subscription(
            Clock, topics.CLOCK, on_clock, QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        )
        ctrl.create_subscription(MotorStates, topics.MOTOR_STATES, lambda _m: None, topics.DATA_QOS)
        ctrl_exec = SingleThreadedExecutor(context=context)
        ctrl_exec.add_node(ctrl)
        stop = threading.Event()

        def spin_controller() -> None:
            while not stop.is_set():
                ctrl_exec.spin_once(timeout_sec=0.01)

        spinner = threading.Thread(target=spin_controller, daemon=True)
        spinner.start()
        time.sleep(0.5)  # discovery
        wall0 = time.perf_counter()
        hw.run(mock_exec, duration)
        wall = time.perf_counter() - wall0
        stop.set()
        spinner.join(timeout=5.0)
        return duration / wall, hw.lockstep_timeouts
    finally:
        rclpy.try_shutdown(context=context)


def run(args: argparse.Namespace) -> Figures:
    duration = 10.0 if args.quick else 100.0
    rtf, rtf_cpu, stalls = bench_inprocess(duration)
    lock_duration = 5.0 if args.quick else 20.0
    lock_rtf, timeouts = bench_lockstep(lock_duration)
    return {
        "twin.inprocess.rtf": figure(rtf, "x", ">= 100"),
        "twin.inprocess.rtf_cpu": figure(rtf_cpu, "x", ">= 100"),
        "twin.inprocess.stalls": figure(stalls, "trips"),
        "twin.lockstep.rtf": figure(lock_rtf, "x"),
        "twin.lockstep.timeouts": figure(timeouts, "periods", "0"),
    }


if __name__ == "__main__":
    main(run, __doc__ or "")
