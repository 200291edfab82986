"""Sensor-to-command latency through the graph: a sensor message published to the command that uses it (goal p99 <= 20 ms).

A bench node plays the hardware on the wall clock (motor states at 31 Hz, FSRs and IMU at 23 Hz, as
the bus node and bridge publish them) to the real controller node, started as its own process and
running P+HC at 100 Hz. For every motor-state message, the latency runs from its publication to
the arrival back at the bench node of the first command computed with it (the controller's status
names, by its motor_state_age, which sample each tick used): DDS both ways, the wait for the next
100 Hz tick, and the controller's compute.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import Figures, figure, main


def run(args: argparse.Namespace) -> Figures:
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(120, 200)))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu
    from std_srvs.srv import Trigger

    from snake_core.config import load_config
    from snake_core.kinematics import quaternion_from_imu_pitch
    from snake_core.signals import ContactReadings, ImuReading, MotorReadings
    from snake_msgs.msg import ContactForces, ControllerStatus, MotorCommand, MotorStates
    from snake_ros import msgconv, topics

    config = load_config()
    duration = 10.0 if args.quick else 60.0
    exe = str(Path(sys.executable).with_name("controller_node"))
    proc = subprocess.Popen(
        [exe, "--ros-args", "-p", "controller:=P+HC", "-p", "use_sim_time:=false"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    rclpy.init()
    node = rclpy.create_node("latency_bench")
    published: dict[int, float] = {}  # motor-state stamp (ns) -> wall time of publication
    arrivals: dict[int, float] = {}  # command stamp (ns) -> wall time of arrival
    used: dict[int, int] = {}  # tick stamp (ns) -> stamp (ns) of the motor states that tick used
    try:
        motor_pub = node.create_publisher(MotorStates, topics.MOTOR_STATES, topics.DATA_QOS)
        contact_pub = node.create_publisher(ContactForces, topics.CONTACT_FORCES, topics.DATA_QOS)
        imu_pub = node.create_publisher(Imu, topics.IMU, topics.DATA_QOS)

        def ns(stamp: object) -> int:
            return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)  # type: ignore[attr-defined]

        def on_command(msg: MotorCommand) -> None:
            if len(msg.goal):
                arrivals[ns(msg.header.stamp)] = time.monotonic()

        def on_status(msg: ControllerStatus) -> None:
            if msg.state == ControllerStatus.STATE_RUNNING and msg.motor_state_age >= 0:
                tick = ns(msg.header.stamp)
                used[tick] = tick - round(msg.motor_state_age * 1e9)

        node.create_subscription(MotorCommand, topics.MOTOR_COMMANDS, on_command, topics.SUB_QOS)
        node.create_subscription(ControllerStatus, topics.CONTROLLER_STATUS, on_status, topics.SUB_QOS)
        start_client = node.create_client(Trigger, "/controller/start")
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        names = (*config.robot.pitch_names, *(f"yaw_{j}" for j in range(1, 10)))
        theta = np.zeros(19)
        theta[:10] = np.radians([10, -20, 15, 5, 0, 0, 5, -10, 0, 75])
        # node clock and time.monotonic differ by a constant; learn it to compare stamps with arrivals
        offset = node.get_clock().now().nanoseconds * 1e-9 - time.monotonic()

        def publish_sensors(now_wall: float, k_motor: int, k_fsr: int) -> None:
            stamp = now_wall + offset
            if k_motor:
                r = MotorReadings.empty(names, tuple(range(1, 20)), stamp=stamp)
                r.valid[:] = True
                r.position[:] = theta
                r.torque_enabled[:] = True
                msg = msgconv.motor_states_to_msg(r)
                published[ns(msg.header.stamp)] = time.monotonic()
                motor_pub.publish(msg)
            if k_fsr:
                f = np.full(10, 0.6)
                contact_pub.publish(
                    msgconv.contact_to_msg(ContactReadings(stamp, 0, stamp, f, f / 2, f / 2, f, f, f > 0))
                )
                phi = math.pi - config.robot.imu.offset
                imu_pub.publish(msgconv.imu_to_msg(ImuReading(stamp, quaternion_from_imu_pitch(phi), phi)))

        t0 = time.monotonic()
        next_motor = next_fsr = t0
        started = False
        start_future = None
        retry_at = 0.0
        measure_from = math.inf
        end = t0 + duration + 15.0
        while time.monotonic() < end:
            now = time.monotonic()
            due_m, due_f = now >= next_motor, now >= next_fsr
            if due_m or due_f:
                publish_sensors(now, due_m, due_f)
                if due_m:
                    next_motor += 1 / 31.0
                if due_f:
                    next_fsr += 1 / 23.0
            if not started and start_client.service_is_ready() and (start_future is None or start_future.done()):
                if start_future is not None and start_future.result() is not None and start_future.result().success:
                    started = True
                    measure_from = time.monotonic() + 1.0
                    end = measure_from + duration
                elif time.monotonic() >= retry_at:
                    # the controller starts once it has motor states for every joint: ask until it does
                    start_future = start_client.call_async(Trigger.Request())
                    retry_at = time.monotonic() + 0.2
            executor.spin_once(timeout_sec=max(0.0, min(next_motor, next_fsr) - time.monotonic()))
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        node.destroy_node()
        rclpy.try_shutdown()
    if not started:
        raise SystemExit("bench_latency: the controller node never offered /controller/start")
    # the status gives the used sample's age as a float: match it to the nearest published stamp
    stamps = np.array(sorted(published))
    first_use: dict[int, int] = {}
    for tick in sorted(used):
        i = int(np.clip(np.searchsorted(stamps, used[tick]), 1, stamps.size - 1))
        nearest = int(stamps[i] if abs(stamps[i] - used[tick]) < abs(stamps[i - 1] - used[tick]) else stamps[i - 1])
        if abs(nearest - used[tick]) < 100_000:  # 0.1 ms
            first_use.setdefault(nearest, tick)
    lat = [
        arrivals[tick] - published[sample]
        for sample, tick in first_use.items()
        if tick in arrivals and published[sample] >= measure_from
    ]
    lat_ms = np.array(lat) * 1e3
    return {
        "latency.sensor_to_command.median_ms": figure(float(np.median(lat_ms)), "ms"),
        "latency.sensor_to_command.p99_ms": figure(float(np.percentile(lat_ms, 99)), "ms", "p99 <= 20 ms"),
        "latency.commands_measured": figure(float(lat_ms.size), "commands"),
    }


if __name__ == "__main__":
    main(run, __doc__.splitlines()[0])
