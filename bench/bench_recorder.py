"""Recorder throughput and dropped messages over a 10-minute simulated trial at full rates (issue 6)."""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from _common import Figures, figure, main

REPO = Path(__file__).resolve().parents[1]
RECORDER = REPO / ".venv" / "bin" / "recorder_node"
DT = 0.01  # s, one control period of simulated time
T0 = 1000.0
RATES = {
    "/motor_states": 31.0,
    "/motor_commands": 100.0,
    "/controller_status": 100.0,
    "/contact_forces": 23.0,
    "/imu": 23.0,
    "/link_pitches": 23.0,
    "/wheel_tracking": 60.0,
    "/trial_status": 10.0,
    "/diagnostics": 1.0,
}
# Messages the bench may have in flight beyond what the recorder has taken from DDS. It stays below
# the publishers' keep-last depth (200), so DDS itself never has to discard a sample: whatever goes
# missing is the recorder's doing.
WINDOW = 300


def messages() -> dict[str, Any]:
    """One message per topic, sized like the real trial's (19 servos, 10 wheels, 11 links)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from sensor_msgs.msg import Imu

    from snake_msgs.msg import (
        ContactForces,
        ControllerStatus,
        LinkPitches,
        MotorCommand,
        MotorStates,
        TrialStatus,
        WheelTracking,
    )

    joints = [f"pitch_{j}" for j in range(1, 11)] + [f"yaw_{j}" for j in range(1, 10)]
    n = len(joints)
    return {
        "/motor_states": MotorStates(
            name=joints,
            id=list(range(1, n + 1)),
            valid=[True] * n,
            position=[0.1] * n,
            velocity=[0.0] * n,
            current=[0.2] * n,
            effort=[0.3] * n,
            operating_mode=[0] * n,
            torque_enabled=[True] * n,
            hardware_error=[0] * n,
            alert=[False] * n,
            temperature=[35.0] * n,
            voltage=[12.0] * n,
        ),
        "/motor_commands": MotorCommand(name=joints[:9], mode=[0] * 9, goal=[0.1] * 9),
        "/controller_status": ControllerStatus(controller="P+HC", state=1, values=[KeyValue(key="n", value="0")]),
        "/contact_forces": ContactForces(
            force=[1.0] * 10,
            force_left=[0.5] * 10,
            force_right=[0.5] * 10,
            voltage_left=[1.0] * 10,
            voltage_right=[1.0] * 10,
            contact=[True] * 10,
        ),
        "/imu": Imu(),
        "/link_pitches": LinkPitches(pitch=[0.0] * 11),
        "/wheel_tracking": WheelTracking(
            name=[f"wheel_{k}" for k in range(1, 11)] + ["active_wheel"], x=[0.0] * 11, z=[0.0] * 11
        ),
        "/trial_status": TrialStatus(trial_id="P+HC_i_s0000", controller="P+HC", case_name="i", phase=3),
        "/diagnostics": DiagnosticArray(
            status=[
                DiagnosticStatus(name=f"servo {j}", values=[KeyValue(key="temperature", value="35")]) for j in joints
            ]
        ),
    }


def run(args: argparse.Namespace) -> Figures:
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(101, 200)))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from snake_bringup.recording.repair import scan
    from snake_ros.topics import DATA_QOS

    sim_seconds = 60.0 if args.quick else args.sim_seconds
    steps = round(sim_seconds / DT)
    work = Path(tempfile.mkdtemp(prefix="bench_recorder_"))
    bag = work / "bag"
    rclpy.init()
    node = Node("bench_recorder")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    msgs = messages()
    pubs = {t: node.create_publisher(type(m), t, DATA_QOS) for t, m in msgs.items()}
    clock_pub = node.create_publisher(Clock, "/clock", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    progress: dict[str, int] = {"received": 0, "dropped": 0, "own": 0}

    def on_diag(m: DiagnosticArray) -> None:
        for s in m.status:
            if s.name == "recorder":
                kv = {v.key: v.value for v in s.values}
                progress["received"] = max(progress["received"], int(kv["received"]))
                progress["dropped"] = int(kv["dropped"])
                progress["own"] += 1

    def taken() -> int:
        # The recorder also records its own diagnostics; those are not the bench's messages.
        return progress["received"] - progress["own"]

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 100)
    log = (work / "recorder.log").open("wb")
    proc = subprocess.Popen(
        [
            str(RECORDER),
            "--ros-args",
            "-p",
            f"output:={bag}",
            "-p",
            "use_sim_time:=true",
            "-p",
            "diagnostics_period:=0.02",
            "-p",
            "discovery_period:=0.2",
            "-p",
            f"metadata:={json.dumps({'controller': 'bench', 'case': 'i', 'seed': 0})}",
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    sent = dict.fromkeys(msgs, 0)
    sent_clock = 0
    try:
        deadline = time.monotonic() + 30
        while not all(p.get_subscription_count() > 0 for p in [*pubs.values(), clock_pub]):
            if time.monotonic() > deadline:
                raise RuntimeError("the recorder did not subscribe within 30 s")
            executor.spin_once(timeout_sec=0.05)

        def stamp(t: float) -> Time:
            return Time(sec=int(t), nanosec=round((t - int(t)) * 1e9))

        clock = Clock()
        for k in range(20):  # let the recorder's clock start before the data
            clock.clock = stamp(T0 - (20 - k) * DT)
            clock_pub.publish(clock)
            sent_clock += 1
        time.sleep(0.3)
        start = time.monotonic()
        waited = 0.0
        for step in range(1, steps + 1):
            t = T0 + step * DT
            st = stamp(t)
            clock.clock = st
            clock_pub.publish(clock)
            sent_clock += 1
            for topic, rate in RATES.items():
                due = int((step * DT + 1e-9) * rate)
                while sent[topic] < due:
                    m = msgs[topic]
                    m.header.stamp = st
                    pubs[topic].publish(m)
                    sent[topic] += 1
            total = sum(sent.values()) + sent_clock
            # Flow control: the graph's pace is the recorder's, as the lockstep twin's is the controller's.
            if total - taken() > WINDOW:
                w0 = time.monotonic()
                while total - taken() > WINDOW // 2:
                    executor.spin_once(timeout_sec=0.005)
                    if time.monotonic() - w0 > 30:
                        raise RuntimeError(f"the recorder stopped taking messages at {progress['received']}")
                waited += time.monotonic() - w0
            elif step % 20 == 0:
                executor.spin_once(timeout_sec=0)
        total = sum(sent.values()) + sent_clock
        deadline = time.monotonic() + 60
        while taken() < total and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        took = time.monotonic() - start
        proc.send_signal(signal.SIGINT)
        code = proc.wait(120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        node.destroy_node()
        rclpy.try_shutdown()

    read = scan(bag / "bag_0.mcap")
    counts = read.topic_counts()
    recorded = counts.get("/clock", 0) + sum(counts.get(t, 0) for t in msgs)
    # The recorder's own /diagnostics are in the bag too; count only what this bench published.
    own = max(0, counts.get("/diagnostics", 0) - sent["/diagnostics"])
    published = sum(sent.values()) + sent_clock
    dropped = published - (recorded - own)
    size_mb = (bag / "bag_0.mcap").stat().st_size / 1e6
    if code != 0 or not read.complete:
        raise RuntimeError(f"recorder exited {code}, bag complete={read.complete} ({read.error}); log in {work}")
    shutil.rmtree(work, ignore_errors=True)
    return {
        "recorder.throughput_msgs_per_s": figure(
            published / took, "msg/s", f">= {sum(RATES.values()) + 100:.0f} (full rates)"
        ),
        "recorder.dropped": figure(max(dropped, progress["dropped"]), "messages", "0"),
        "recorder.messages": figure(published, "messages"),
        "recorder.sim_seconds": figure(sim_seconds, "s"),
        "recorder.real_time_factor": figure(sim_seconds / took, "x", ">= 1"),
        "recorder.bag_size_mb": figure(size_mb, "MB"),
        "recorder.flow_control_wait_s": figure(waited, "s"),
    }


def extra(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sim-seconds", type=float, default=600.0, help="simulated trial length (s)")


if __name__ == "__main__":
    main(run, __doc__ or "", extra)
