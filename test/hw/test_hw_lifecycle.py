"""Issue 12 item 3: the bus node and the bridge as lifecycle nodes, driven through their ROS services."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest

from snake_bringup.lifecycle import ASK_AGAIN
from snake_core.config import load_config
from snake_hw.dynamixel import control_table as ct
from snake_hw.emulators.host import hosted_board, hosted_chain

pytestmark = pytest.mark.ros

CFG = load_config()
PITCH = list(CFG.motors.pitch_ids)


# The state each transition ends in when it succeeds (lifecycle_msgs/State primary ids).
GOALS = {"configure": 2, "activate": 3, "deactivate": 2, "cleanup": 1}
TRANSITION_STATES = range(10, 16)  # configuring .. errorprocessing: the node is still in a transition


def _transition(listener: Any, node: str, label: str) -> Any:
    """Change the node's state; an answer rmw_fastrtps lost is replaced by what get_state then says.

    The answer to a fresh client is dropped when the server has not yet matched the client's reply
    reader ("failed to send response (timeout)"; a loaded make test lost a configure's answer here).
    The request itself arrived, so the transition ran: get_state, answered only once it is over (the
    lifecycle services share one exclusive group), says how it ended.
    """
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState

    ids = {
        "configure": Transition.TRANSITION_CONFIGURE,
        "activate": Transition.TRANSITION_ACTIVATE,
        "deactivate": Transition.TRANSITION_DEACTIVATE,
        "cleanup": Transition.TRANSITION_CLEANUP,
    }
    req = ChangeState.Request()
    req.transition.id = ids[label]
    change = listener.node.create_client(ChangeState, f"/{node}/change_state")
    get = listener.node.create_client(GetState, f"/{node}/get_state")
    try:
        assert change.wait_for_service(timeout_sec=30.0) and get.wait_for_service(timeout_sec=30.0), node
        future = change.call_async(req)
        deadline = time.monotonic() + 30.0
        query = None
        asked = time.monotonic()
        state = None
        while time.monotonic() < deadline:
            if future.done():
                return future.result()
            if query is not None and query.done():
                state = query.result().current_state.id
                if state == GOALS[label]:  # done; a state short of it may predate the request, so ask on
                    return ChangeState.Response(success=True)
                query = None
            if time.monotonic() - asked >= ASK_AGAIN and (query is None or not query.done()):
                query, asked = get.call_async(GetState.Request()), time.monotonic()
            time.sleep(0.01)
        if state is not None and state not in TRANSITION_STATES:
            return ChangeState.Response(success=False)  # ran and failed: the node is back where it was
        raise AssertionError(f"/{node}/change_state ({label}) and get_state did not answer within 30 s")
    finally:
        listener.node.destroy_client(change)
        listener.node.destroy_client(get)


def _state(listener: Any, node: str) -> str:
    """The node's state label; a lost answer (see _transition) is asked for again every ASK_AGAIN s."""
    from lifecycle_msgs.srv import GetState

    get = listener.node.create_client(GetState, f"/{node}/get_state")
    try:
        assert get.wait_for_service(timeout_sec=10.0), node
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            future = get.call_async(GetState.Request())
            again = time.monotonic() + ASK_AGAIN
            while not future.done() and time.monotonic() < min(again, deadline):
                time.sleep(0.01)
            if future.done():
                return str(future.result().current_state.label)
        raise AssertionError(f"/{node}/get_state did not answer within 30 s")
    finally:
        listener.node.destroy_client(get)


def test_bus_node_lifecycle_against_the_emulated_chain(listener, start_node, tmp_path: Path, config_copy) -> None:
    with hosted_chain(tmp_path / "ttyDXL", CFG) as chain:
        params = {"port": str(chain.path), "config_dir": str(config_copy), "autostart": "false"}
        node = start_node("dynamixel_bus_node", params)
        assert _state(listener, "dynamixel_bus") == "unconfigured"
        assert not listener.get("/motor_states")
        # configure: port opened, every servo pinged and configured, torque still off, watchdog armed
        assert _transition(listener, "dynamixel_bus", "configure").success
        assert _state(listener, "dynamixel_bus") == "inactive"
        s1 = chain.servo(PITCH[0])
        assert not any(chain.servo(i).torque for i in PITCH)
        assert s1.table[ct.RETURN_DELAY_TIME] == 0 and s1.table[ct.BUS_WATCHDOG] == 5
        # activate: torque on from goal = present, /motor_states streaming
        t = time.monotonic()
        assert _transition(listener, "dynamixel_bus", "activate").success
        assert all(chain.servo(i).torque for i in PITCH)
        assert listener.wait_for(lambda: [m for m in listener.get("/motor_states", t) if all(m.valid)], 10.0)
        # deactivate: the safe state (hold at the present angle, watchdog armed), streaming stops
        assert _transition(listener, "dynamixel_bus", "deactivate").success
        assert _state(listener, "dynamixel_bus") == "inactive"
        assert s1.torque and abs(s1.get(ct.GOAL_POSITION, 4, signed=True) - s1.position) < 3
        time.sleep(0.5)
        t = time.monotonic()
        time.sleep(0.5)
        assert not listener.get("/motor_states", t)
        assert s1.table[ct.BUS_WATCHDOG] in (5, 0xFF)  # armed; tripped once the node fell silent
        # cleanup closes the port: configure works again afterwards
        assert _transition(listener, "dynamixel_bus", "cleanup").success
        # a failed configure's reason is in the node's log (seen once in a loaded run, cause unknown)
        assert _transition(listener, "dynamixel_bus", "configure").success, node.stop()[-3000:]
        node.stop()


def test_a_failed_configure_names_the_missing_device(listener, start_node, tmp_path: Path, config_copy) -> None:
    missing = tmp_path / "no-such-tty"
    start_node("dynamixel_bus_node", {"port": str(missing), "config_dir": str(config_copy), "autostart": "false"})
    answer = _transition(listener, "dynamixel_bus", "configure")
    assert not answer.success
    assert _state(listener, "dynamixel_bus") == "unconfigured"
    loop = listener.wait_for(
        lambda: [
            s
            for s in listener.statuses("dynamixel_bus: loop")
            if s.level == b"\x02" and str(missing) in s.message and "cannot open" in s.message
        ],
        5.0,
    )
    assert loop, [s.message for s in listener.statuses("dynamixel_bus: loop")][-3:]
    assert {kv.key: kv.value for kv in loop[-1].values}["fault"] == "port_lost"


def test_bridge_lifecycle(listener, start_node, tmp_path: Path, config_copy) -> None:
    with hosted_board(tmp_path / "ttyACM", CFG) as board:
        params = {"port": str(board.path), "config_dir": str(config_copy), "autostart": "false"}
        start_node("fsr_imu_bridge_node", params)
        assert _state(listener, "fsr_imu_bridge") == "unconfigured"
        assert _transition(listener, "fsr_imu_bridge", "configure").success  # the board's first line came
        t = time.monotonic()
        time.sleep(0.5)
        assert not listener.get("/contact_forces", t)  # inactive: nothing published
        assert _transition(listener, "fsr_imu_bridge", "activate").success
        assert listener.wait_for(lambda: listener.get("/contact_forces", t), 5.0)
        assert _transition(listener, "fsr_imu_bridge", "deactivate").success
