"""The twin as users run it: a recorded in-process trial of each controller next to its physics floor, and the lockstep node."""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import Figures, figure, main
from _floor import capture, replay

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))

from snake_bringup.inprocess import TrialSpec, run_trial
from snake_core.config import SnakeConfig, load_config
from snake_core.signals import MODE_POSITION
from snake_hw.twin import Twin

# The controllers issue 14 judges (the P+BC family shares one fit; P+HC+AP (A) and (B) one loop).
CONTROLLERS = ("P", "P+HC", "P+HC+AP(A)", "P+BC(A)")
GOALS = {"P": 0.6, "P+HC": 0.6, "P+HC+AP(A)": 0.6, "P+BC(A)": 0.4}


def wave_goals(shape: np.ndarray, t: float) -> np.ndarray:
    """A stand-in controller for the lockstep figure: a small travelling wave on joints 1..9 (cheap)."""
    return shape[:9] + 0.1 * np.sin(2.0 * np.pi * 0.2 * t - 0.6 * np.arange(9))


def _trial(
    config: SnakeConfig, controller: str, case: str, out: Path, max_duration: float, n: int
) -> tuple[float, float]:
    """Wall and CPU seconds of one recorded in-process trial, exactly as `snake campaign` runs it."""
    spec = TrialSpec(controller, case, 0, out / f"run{n}", max_duration=max_duration, record=True)
    start, cpu = time.perf_counter(), time.process_time()
    run_trial(spec, config)
    return time.perf_counter() - start, time.process_time() - cpu


def bench_trials(controllers: tuple[str, ...], case: str, max_duration: float, repeats: int) -> Figures:
    config = load_config()
    figures: Figures = {}
    with tempfile.TemporaryDirectory(prefix="bench_twin_") as tmp:
        out = Path(tmp)
        for name in controllers:
            cap = capture(
                lambda name=name: run_trial(  # type: ignore[misc]
                    TrialSpec(name, case, 0, out / "capture", max_duration=max_duration, record=True), config
                )
            )
            trials, floors, trial_cpu, floor_cpu, same = [], [], [], [], True
            for n in range(repeats):  # interleaved, so both see the same load
                wall, cpu = _trial(config, name, case, out / name, max_duration, n)
                trials.append(wall)
                trial_cpu.append(cpu)
                wall, bitwise = replay(cap)
                floors.append(wall)
                floor_cpu.append(replay(cap, time.process_time)[0])
                same = same and bitwise
            sim = cap.sim_seconds
            trial_rtf, floor_rtf = sim / statistics.median(trials), sim / statistics.median(floors)
            key = f"twin.trial.{name}.case_{case}"
            figures[f"{key}.rtf"] = figure(
                trial_rtf, "x", f"ratio >= {GOALS.get(name, 0.6)}", floor=floor_rtf, ratio=trial_rtf / floor_rtf
            )
            # CPU seconds: the same ratio with what the other engineers' load takes out
            cpu_rtf, cpu_floor = sim / statistics.median(trial_cpu), sim / statistics.median(floor_cpu)
            figures[f"{key}.rtf_cpu"] = figure(cpu_rtf, "x", "", floor=cpu_floor, ratio=cpu_rtf / cpu_floor)
            figures[f"{key}.sim_seconds"] = figure(sim, "s")
            figures[f"{key}.floor_bitwise"] = figure(float(same), "bool", "1")
    return figures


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
        # named as the stack's controller: the mock takes motor commands from /controller and the supervisor only
        ctrl = Node("controller", context=context)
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
    controllers = tuple(args.controllers.split(",")) if args.controllers else CONTROLLERS
    figures = bench_trials(controllers, "i", 20.0 if args.quick else 0.0, 1 if args.quick else args.repeats)
    if not args.no_lockstep:
        lock_rtf, timeouts = bench_lockstep(5.0 if args.quick else 20.0)
        figures["twin.lockstep.rtf"] = figure(lock_rtf, "x")
        figures["twin.lockstep.timeouts"] = figure(timeouts, "periods", "0")
    return figures


def extra(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--controllers", default="", help="comma-separated (default: " + ",".join(CONTROLLERS) + ")")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved trial/floor pairs per controller")
    parser.add_argument("--no-lockstep", action="store_true", help="skip the ROS lockstep figure")


if __name__ == "__main__":
    main(run, __doc__ or "", extra)
