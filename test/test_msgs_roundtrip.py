"""Every snake_msgs message and service goes from one node to another over Fast DDS and arrives intact."""

from __future__ import annotations

import math
import time
from typing import Any

import pytest

pytestmark = pytest.mark.ros


def _sample(cls: type) -> Any:
    """An instance with every field set to a distinctive value of its type."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import KeyValue
    from std_msgs.msg import Header

    msg = cls()
    for i, (field, typ) in enumerate(cls.get_fields_and_field_types().items()):
        if typ == "std_msgs/Header":
            value: Any = Header(stamp=Time(sec=12, nanosec=345), frame_id="trackway")
        elif typ.startswith("sequence<string"):
            value = [f"{field}_a", f"{field}_b"]
        elif typ.startswith("sequence<double"):
            value = [0.5 + i, -1.25 * i]
        elif typ.startswith("sequence<uint8"):
            value = [i % 256, 7]
        elif typ.startswith("sequence<boolean"):
            value = [True, False]
        elif typ.startswith("sequence<diagnostic_msgs/KeyValue"):
            value = [KeyValue(key="k", value="v")]
        elif typ == "string":
            value = f"text-{field}"
        elif typ == "double":
            value = 3.5 + i
        elif typ in ("uint8", "uint32"):
            value = i + 1
        elif typ == "boolean":
            value = True
        else:
            raise AssertionError(f"no sample for field {field} of type {typ}")
        setattr(msg, field, value)
    return msg


def _equal(a: Any, b: Any) -> bool:
    for field in type(a).get_fields_and_field_types():
        va, vb = getattr(a, field), getattr(b, field)
        if hasattr(va, "get_fields_and_field_types"):
            if not _equal(va, vb):
                return False
        elif isinstance(va, float):
            if not math.isclose(va, vb):
                return False
        elif list(va) != list(vb) if not isinstance(va, (str, int, bool)) else va != vb:
            return False
    return True


MESSAGES = [
    "MotorStates",
    "MotorCommand",
    "ContactForces",
    "LinkPitches",
    "WheelTracking",
    "TerrainProfile",
    "ControllerStatus",
    "TrialStatus",
]
SERVICES = ["SetTorque", "RebootMotors", "SetOperatingMode"]


@pytest.mark.parametrize("name", MESSAGES)
def test_message_round_trip_between_two_nodes(ros_context: Any, name: str) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    import snake_msgs.msg

    cls = getattr(snake_msgs.msg, name)
    sent = _sample(cls)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    talker = rclpy.create_node("talker", context=ros_context)
    listener = rclpy.create_node("listener", context=ros_context)
    received: list[Any] = []
    listener.create_subscription(cls, f"/roundtrip/{name}", received.append, qos)
    pub = talker.create_publisher(cls, f"/roundtrip/{name}", qos)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(talker)
    executor.add_node(listener)
    try:
        deadline = time.monotonic() + 15.0
        while not received and time.monotonic() < deadline:
            if pub.get_subscription_count() > 0:
                pub.publish(sent)
            executor.spin_once(timeout_sec=0.1)
        assert received, f"{name} never arrived over DDS"
        assert _equal(sent, received[0])
    finally:
        executor.shutdown()
        talker.destroy_node()
        listener.destroy_node()


@pytest.mark.parametrize("name", SERVICES)
def test_service_round_trip_between_two_nodes(ros_context: Any, name: str) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    import snake_msgs.srv

    cls = getattr(snake_msgs.srv, name)
    request = _sample(cls.Request)
    server_node = rclpy.create_node("server", context=ros_context)
    client_node = rclpy.create_node("client", context=ros_context)
    seen: list[Any] = []

    def handle(req: Any, resp: Any) -> Any:
        seen.append(req)
        resp.success = True
        resp.message = f"handled {len(req.name)} names"
        return resp

    server_node.create_service(cls, f"/roundtrip/{name}", handle)
    client = client_node.create_client(cls, f"/roundtrip/{name}")
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(server_node)
    executor.add_node(client_node)
    try:
        deadline = time.monotonic() + 15.0
        while not client.service_is_ready() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        future = client.call_async(request)
        executor.spin_until_future_complete(future, timeout_sec=15.0)
        response = future.result()
        assert response is not None and response.success
        assert response.message == "handled 2 names"
        assert _equal(request, seen[0])
    finally:
        executor.shutdown()
        server_node.destroy_node()
        client_node.destroy_node()
