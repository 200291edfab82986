"""Recorder node: every topic of the trial, raw CDR, into a rosbag2 MCAP bag (docs/recording.md)."""

from __future__ import annotations

import importlib
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import ok
from std_srvs.srv import Trigger

from snake_bringup.recording.bagwriter import BagOptions, BagSummary, BagWriter, BagWriterError
from snake_bringup.recording.msgdefs import MessageDefinitions, MsgDefError
from snake_bringup.recording.qos import QosProfile as BagQos
from snake_bringup.recording.recorder import RecorderCounts, ThreadedRecorder
from snake_ros.node import Stop
from snake_ros.node import run as run_node
from snake_ros.topics import DATA_QOS, DIAGNOSTICS

EXCLUDED = ("/rosout", "/parameter_events")
# The subscription keeps at least this many samples per topic: DDS acknowledges a sample once it is
# in the reader's history, so a deep history is what lets a briefly busy executor lose nothing.
MIN_DEPTH = 1000
DRAIN_QUIET = 0.3  # s without a callback after a stop request: the DDS queues are empty
DRAIN_MAX = 3.0


def import_message(type_name: str) -> type:
    """The Python class of 'pkg/msg/Type' (rosidl_runtime_py has no wheel)."""
    pkg, sub, name = type_name.split("/")
    module = importlib.import_module(f"{pkg}.{sub}")
    cls: type = getattr(module, name)
    return cls


def bag_qos(profile: QoSProfile) -> BagQos:
    return BagQos(
        history=int(profile.history),
        depth=int(profile.depth),
        reliability=int(profile.reliability),
        durability=int(profile.durability),
        deadline_ns=int(profile.deadline.nanoseconds),
        lifespan_ns=int(profile.lifespan.nanoseconds),
        liveliness=int(profile.liveliness),
        liveliness_lease_duration_ns=int(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def subscription_qos(offered: Sequence[QoSProfile]) -> QoSProfile:
    """What `ros2 bag record` does: reliable/transient-local only if every publisher offers it."""
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    depth = max([MIN_DEPTH, *(int(p.depth) for p in offered)])
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def parse_metadata(text: str) -> dict[str, str]:
    """The `metadata` parameter (a JSON object) as custom_data strings."""
    if not text.strip():
        return {}
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise BagWriterError(f"parameter metadata is not JSON: {exc}; found {text[:80]!r}") from exc
    if not isinstance(data, dict):
        raise BagWriterError(f"parameter metadata must be a JSON object, found {type(data).__name__}")
    return {str(k): v if isinstance(v, str) else json.dumps(v) for k, v in data.items()}


def quote_metadata_args(argv: list[str]) -> list[str]:
    """Make `-p metadata:={...}` a string: rcl parses override values as YAML and refuses a mapping."""
    out = list(argv)
    for i, arg in enumerate(out):
        if i and out[i - 1] in {"-p", "--param"} and arg.startswith("metadata:="):
            value = arg[len("metadata:=") :]
            if value.lstrip().startswith(("{", "[")) or not value:
                out[i] = "metadata:=" + json.dumps(value)
    return out


class RecorderNode(Node):
    """Subscribes raw to every topic it discovers and hands the bytes to the bag's writer thread."""

    def __init__(self) -> None:
        super().__init__("recorder")
        self.declare_parameter("output", "")
        self.declare_parameter("metadata", "{}")
        self.declare_parameter("topics", Parameter.Type.STRING_ARRAY)
        self.declare_parameter("chunk_period", 1.0)
        self.declare_parameter("chunk_size", 512 * 1024)
        self.declare_parameter("discovery_period", 0.5)
        self.declare_parameter("diagnostics_period", 1.0)
        self.declare_parameter("max_queue_mb", 256)
        self.declare_parameter("exit_on_stop", True)
        output = str(self.get_parameter("output").value or "")
        if not output:
            output = f"bag_{time.strftime('%Y%m%d_%H%M%S')}"
        try:
            topics = self.get_parameter("topics").value
        except ParameterUninitializedException:
            topics = []
        self.only: set[str] = {str(t) for t in topics or () if str(t)}
        self.exit_on_stop = bool(self.get_parameter("exit_on_stop").value)
        custom = parse_metadata(str(self.get_parameter("metadata").value))
        options = BagOptions(
            chunk_size=int(self.get_parameter("chunk_size").value),
            chunk_period=float(self.get_parameter("chunk_period").value),
        )
        self.definitions = MessageDefinitions()
        self.writer = BagWriter(Path(output), custom, options, self.definitions)
        self.recorder = ThreadedRecorder(
            self.writer, max_queue_bytes=int(self.get_parameter("max_queue_mb").value) * 1024 * 1024
        )
        self.clock = self.get_clock()
        self.subs: dict[str, Any] = {}
        self.skipped: dict[str, str] = {}
        self.lost = 0
        self.last_callback = time.monotonic()
        self.finished = False
        self.summary: BagSummary | None = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Wall-clock timers: discovery and diagnostics must run while simulated time stands still.
        self.discovery_timer = self.create_timer(
            float(self.get_parameter("discovery_period").value), self.discover, clock=steady
        )
        self.diag_timer = self.create_timer(
            float(self.get_parameter("diagnostics_period").value), self.publish_diagnostics, clock=steady
        )
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, DATA_QOS)
        # a write fault reaches /diagnostics within 0.1 s, not at the next periodic report
        self.fault_seen = ""
        self.fault_timer = self.create_timer(0.1, self.watch_fault, clock=steady)
        self.srv_stop = self.create_service(Trigger, "~/stop", self.on_stop)
        self.srv_status = self.create_service(Trigger, "~/status", self.on_status)
        self.get_logger().info(f"recording to {self.writer.path}")
        self.discover()

    # -- topics ------------------------------------------------------------------------------

    def wanted(self, name: str) -> bool:
        if self.only:
            return name in self.only
        return name not in EXCLUDED

    def discover(self) -> None:
        if self.finished:
            return
        for name, types in self.get_topic_names_and_types():
            if name in self.subs or name in self.skipped or not self.wanted(name):
                continue
            if self.count_publishers(name) == 0:
                continue  # only subscribed to so far: nothing to record, and no QoS offered yet
            if len(types) != 1:
                self.skip(name, f"has {len(types)} types {types}; recording none")
                continue
            self.subscribe(name, types[0])

    def skip(self, name: str, reason: str) -> None:
        self.skipped[name] = reason
        self.get_logger().warning(f"not recording {name}: {reason}")

    def subscribe(self, name: str, type_name: str) -> None:
        try:
            msg_type = import_message(type_name)
            self.definitions.full_text(type_name)
        except (ImportError, AttributeError, ValueError, MsgDefError) as exc:
            self.skip(name, f"type {type_name} is not installed here ({exc})")
            return
        infos = self.get_publishers_info_by_topic(name)
        offered = [info.qos_profile for info in infos]
        hashes = {str(info.topic_type_hash) for info in infos}
        type_hash = next((h for h in hashes if h.startswith("RIHS01_")), None)
        self.recorder.add_topic(name, type_name, [bag_qos(p) for p in offered], type_hash=type_hash)
        submit = self.recorder.submit
        clock = self.clock

        def on_message(data: bytes) -> None:
            self.last_callback = time.monotonic()
            submit(name, data, clock.now().nanoseconds)

        def on_lost(info: Any) -> None:
            self.lost += int(info.total_count_change)

        events = SubscriptionEventCallbacks(message_lost=on_lost)
        try:
            sub = self.create_subscription(
                msg_type, name, on_message, subscription_qos(offered), raw=True, event_callbacks=events
            )
        except Exception:
            # Not every rmw reports lost messages; record without the event then.
            sub = self.create_subscription(msg_type, name, on_message, subscription_qos(offered), raw=True)
        self.subs[name] = sub
        self.get_logger().info(f"recording {name} [{type_name}] from {len(infos)} publisher(s)")

    # -- reporting ---------------------------------------------------------------------------

    def report(self) -> dict[str, Any]:
        c: RecorderCounts = self.recorder.counts()
        counts = self.summary.counts if self.summary else self.writer.summary().counts
        return {
            "bag": str(self.writer.path),
            "received": c.received,
            "written": c.written,
            "dropped": c.dropped + self.lost,
            "lost_in_dds": self.lost,
            "queued": c.queued,
            "max_queued": c.max_queued,
            "complete": self.summary is not None or c.closed_at_fault,
            "error": c.error,
            "fault": c.fault,
            "closed_at_fault": c.closed_at_fault,
            "topics": dict(counts),
            "skipped": dict(self.skipped),
        }

    def publish_diagnostics(self) -> None:
        report = self.report()
        status = DiagnosticStatus()
        status.name = "recorder"
        status.hardware_id = report["bag"]
        if report["error"]:
            status.level = DiagnosticStatus.ERROR
            if report["closed_at_fault"]:
                status.message = (
                    f"{report['error']}; bag closed complete with {report['written']} messages up to the fault, "
                    f"{report['dropped']} dropped after it"
                )
            else:
                status.message = f"bag write failed: {report['error']}"
            status.values.append(KeyValue(key="fault", value=report["fault"] or "write_error"))
        elif report["dropped"]:
            status.level, status.message = DiagnosticStatus.WARN, f"{report['dropped']} messages dropped"
        else:
            status.level, status.message = DiagnosticStatus.OK, "recording" if not self.finished else "bag closed"
        for key in ("received", "written", "dropped", "lost_in_dds", "queued", "max_queued"):
            status.values.append(KeyValue(key=key, value=str(report[key])))
        status.values.append(KeyValue(key="topics", value=str(len(self.subs))))
        status.values.append(KeyValue(key="complete", value=str(report["complete"]).lower()))
        msg = DiagnosticArray()
        msg.header.stamp = self.clock.now().to_msg()
        msg.status.append(status)
        self.diag_pub.publish(msg)

    def watch_fault(self) -> None:
        fault = self.recorder.counts().fault
        if fault != self.fault_seen:
            self.fault_seen = fault
            self.get_logger().error(f"{fault}: {self.recorder.counts().error}")
            self.publish_diagnostics()

    def on_status(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = True
        response.message = json.dumps(self.report())
        return response

    def on_stop(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            self.finish()
            response.success = not self.report()["error"]
        except Exception as exc:
            response.success = False
            self.get_logger().error(f"closing the bag failed: {exc}")
        response.message = json.dumps(self.report())
        return response

    # -- the end -----------------------------------------------------------------------------

    def finish(self) -> BagSummary:
        """Stop taking messages, write what is queued, close the bag. Idempotent."""
        if self.summary is not None:
            return self.summary
        self.finished = True
        for sub in self.subs.values():
            self.destroy_subscription(sub)
        self.summary = self.recorder.stop()
        report = self.report()
        self.get_logger().info(
            f"bag {report['bag']} closed: {report['written']} messages written, {report['dropped']} dropped"
        )
        if self.context.ok():
            self.publish_diagnostics()
        return self.summary


def _spin(node: RecorderNode, executor: Executor, stop: Stop) -> None:
    while ok() and not stop.requested and not (node.finished and node.exit_on_stop):
        executor.spin_once(timeout_sec=0.1)
    if node.finished:
        # Let the stop service's response reach its client before the process goes.
        deadline = time.monotonic() + 0.5
        while ok() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    elif stop.requested:
        # A stop request first drains what DDS already acknowledged (a second signal stops at once).
        node.last_callback = time.monotonic()
        deadline = time.monotonic() + DRAIN_MAX
        while ok() and time.monotonic() < deadline and time.monotonic() - node.last_callback < DRAIN_QUIET:
            executor.spin_once(timeout_sec=0.05)


def _close(node: RecorderNode) -> None:
    try:
        node.finish()
    except Exception as exc:
        raise BagWriterError(f"closing the bag failed: {exc}") from exc


def main(args: list[str] | None = None) -> int:
    argv = quote_metadata_args(list(sys.argv if args is None else args))
    # The C++ events executor: callbacks at a fraction of the Python executor's overhead, so the
    # recorder keeps up with a twin running many times faster than real time.
    return run_node(
        "recorder_node",
        RecorderNode,
        args=argv,
        executor=EventsExecutor,
        spin=_spin,
        close=_close,
        user_errors=(BagWriterError,),
        graceful=True,
    )


if __name__ == "__main__":
    raise SystemExit(main())
