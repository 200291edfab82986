"""The launcher's ear on the graph: /trial_status and /diagnostics, heard in a thread of the launcher process."""

from __future__ import annotations

import contextlib
import threading
from dataclasses import replace
from typing import Any

from snake_bringup.monitor import Snapshot
from snake_ros import topics

HARDWARE_COMPONENTS = topics.HARDWARE_NODES
PORT_FAULTS = ("port_lost", "port_busy")


class TrialWatch:
    """Subscribes in its own rclpy context; ``snapshot()`` and ``port_fault()`` are safe from any thread."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self._lock = threading.Lock()
        self._snap = Snapshot()
        self._dropped: dict[str, int] = {}
        self._port: str | None = None
        self._context = Context()
        rclpy.init(context=self._context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self._node = rclpy.create_node("snake_trial_watch", context=self._context)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        from diagnostic_msgs.msg import DiagnosticArray

        from snake_msgs.msg import TrialStatus

        self._node.create_subscription(TrialStatus, topics.TRIAL_STATUS, self._on_status, topics.SUB_QOS)
        self._node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics, topics.SUB_QOS)
        self._thread = threading.Thread(target=self._spin, name="trial-watch", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            while self._context.ok():
                self._executor.spin_once(timeout_sec=0.1)
        except (ExternalShutdownException, KeyboardInterrupt):
            pass
        except Exception:  # the context was shut down under the executor: the watch is over
            pass

    def _on_status(self, msg: Any) -> None:
        with self._lock:
            self._snap = replace(
                self._snap,
                phase=int(msg.phase),
                elapsed=float(msg.elapsed),
                distance=float(msg.distance),
                stalls=int(msg.stalls),
                heard=True,
            )

    def _on_diagnostics(self, msg: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus

        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            component = str(status.name).split(":", 1)[0].strip()
            for key in ("dropped", "dropped_lines"):
                if key in values:
                    with contextlib.suppress(ValueError):
                        self._dropped[f"{component}.{key}"] = int(values[key])
            fault = values.get("fault", "")
            if (
                status.level == DiagnosticStatus.ERROR
                and component in HARDWARE_COMPONENTS
                and fault.split(":", 1)[0] in PORT_FAULTS
            ):
                with self._lock:
                    if self._port is None:
                        self._port = f"{component}: {status.message}"
        with self._lock:
            self._snap = replace(self._snap, dropped=sum(self._dropped.values()))

    def snapshot(self) -> Snapshot:
        with self._lock:
            return self._snap

    def port_fault(self) -> str | None:
        """The first 'a port cannot be opened' error a hardware node reported, if any."""
        with self._lock:
            return self._port

    def close(self) -> None:
        import rclpy

        try:
            self._executor.shutdown(timeout_sec=1.0)
            self._node.destroy_node()
        finally:
            if self._context.ok():
                rclpy.shutdown(context=self._context)
            self._thread.join(timeout=2.0)
