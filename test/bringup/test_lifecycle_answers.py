"""The supervisor's lifecycle manager over real rclpy: lost service answers are asked again or seen done."""

from __future__ import annotations

import threading
import time
from typing import Any

import pytest

pytestmark = [pytest.mark.ros]


class _Node:
    """A lifecycle node's two services, whose first answers of each kind are lost (never sent)."""

    def __init__(self, context: Any, lose_get: int, lose_transitions: int, between: int = 0) -> None:
        from lifecycle_msgs.msg import State, Transition
        from lifecycle_msgs.srv import ChangeState, GetState
        from rclpy.callback_groups import ReentrantCallbackGroup
        from rclpy.node import Node

        self.node = Node("fake_hw", context=context)
        self.state = State.PRIMARY_STATE_UNCONFIGURED
        self.lose_get, self.lose_transitions = lose_get, lose_transitions
        self.between = between  # the first answers of get_state name a transition state (configuring)
        self.gets = 0
        self.transitions: list[int] = []
        self._after = {
            Transition.TRANSITION_CONFIGURE: State.PRIMARY_STATE_INACTIVE,
            Transition.TRANSITION_ACTIVATE: State.PRIMARY_STATE_ACTIVE,
        }
        # reentrant: a request whose answer is lost must not hold up the next one (a mutually exclusive
        # group would, and that is a busy node, not a lost answer)
        group = ReentrantCallbackGroup()
        self.node.create_service(GetState, "/fake_hw/get_state", self._get, callback_group=group)
        self.node.create_service(ChangeState, "/fake_hw/change_state", self._change, callback_group=group)

    async def _lost(self) -> None:
        from rclpy.task import Future

        await Future()  # never done: the answer is never sent, as rmw drops one to an unmatched reader

    async def _get(self, _request: Any, response: Any) -> Any:
        self.gets += 1
        if self.lose_get > 0:
            self.lose_get -= 1
            await self._lost()
        response.current_state.id = self.state
        if self.between > 0:
            from lifecycle_msgs.msg import State

            self.between -= 1
            response.current_state.id = State.TRANSITION_STATE_CONFIGURING
        return response

    async def _change(self, request: Any, response: Any) -> Any:
        self.transitions.append(request.transition.id)
        self.state = self._after[request.transition.id]  # the node does it; only the answer may be lost
        if self.lose_transitions > 0:
            self.lose_transitions -= 1
            await self._lost()
        response.success = True
        return response


def _bring_up(context: Any, fake: _Node, within: float) -> tuple[bool, str, list[str]]:
    """Poll a HardwareLifecycle from a timer of its node (as the supervisor does) until ready or refused."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from snake_bringup.lifecycle import HardwareLifecycle

    manager = Node("lifecycle_manager", context=context)
    lifecycle = HardwareLifecycle(manager, ("fake_hw",), manage=True, last_words=lambda _name: "")
    result: dict[str, Any] = {}

    def tick() -> None:
        if not result:
            ready, _waiting, refusal = lifecycle.poll()
            if ready or refusal:
                result.update(ready=ready, refusal=refusal)

    manager.create_timer(0.1, tick)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(manager)
    executor.add_node(fake.node)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + within
        while not result and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        stop.set()
        thread.join(timeout=5.0)
        executor.shutdown()
        manager.destroy_node()
        fake.node.destroy_node()
    return bool(result.get("ready")), str(result.get("refusal", "no result")), lifecycle.log


def test_a_lost_state_answer_is_asked_again(ros_context: Any) -> None:
    fake = _Node(ros_context, lose_get=2, lose_transitions=0)
    # 2 lost answers cost 2 x ASK_AGAIN (4 s); the old manager waited its 30 s and refused the trial
    ready, refusal, log = _bring_up(ros_context, fake, within=20.0)
    assert ready, refusal
    assert log == ["fake_hw: configure", "fake_hw: activate"]
    assert fake.gets >= 3


def test_a_transition_whose_answer_is_lost_is_seen_done_and_never_sent_twice(ros_context: Any) -> None:
    from lifecycle_msgs.msg import Transition

    fake = _Node(ros_context, lose_get=0, lose_transitions=2)
    ready, refusal, log = _bring_up(ros_context, fake, within=20.0)
    assert ready, refusal
    assert log == ["fake_hw: configure", "fake_hw: activate"]
    # each transition went once: a second configure would have failed on an inactive node
    assert fake.transitions == [Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE]


def test_a_node_that_never_answers_is_still_refused_by_name(ros_context: Any, monkeypatch: Any) -> None:
    from snake_bringup import lifecycle

    monkeypatch.setattr(lifecycle, "CALL_TIMEOUT", 3.0)
    fake = _Node(ros_context, lose_get=1_000_000, lose_transitions=0)
    ready, refusal, _log = _bring_up(ros_context, fake, within=20.0)
    assert not ready
    assert refusal == "fake_hw: no answer to get in 3 s"


def test_a_state_answer_naming_a_transition_state_is_asked_again(ros_context: Any) -> None:
    """A node seen mid-transition (configuring) is neither refused nor sent a transition: asked again."""
    from lifecycle_msgs.msg import Transition

    fake = _Node(ros_context, lose_get=0, lose_transitions=0, between=2)
    ready, refusal, log = _bring_up(ros_context, fake, within=20.0)
    assert ready, refusal
    assert log == ["fake_hw: configure", "fake_hw: activate"]
    assert fake.transitions == [Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE]
    assert fake.gets >= 3
