"""The supervisor's lifecycle manager: the robot's hardware nodes brought to active before a trial, or a refusal."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node

# The transition that takes a node one step towards active (lifecycle_msgs/Transition ids).
NEXT = {
    State.PRIMARY_STATE_UNCONFIGURED: ("configure", Transition.TRANSITION_CONFIGURE),
    State.PRIMARY_STATE_INACTIVE: ("activate", Transition.TRANSITION_ACTIVATE),
}
# The primary state each of those transitions ends in when it succeeds.
GOAL = {
    State.PRIMARY_STATE_UNCONFIGURED: State.PRIMARY_STATE_INACTIVE,
    State.PRIMARY_STATE_INACTIVE: State.PRIMARY_STATE_ACTIVE,
}
LABELS = {
    State.PRIMARY_STATE_UNKNOWN: "unknown",
    State.PRIMARY_STATE_UNCONFIGURED: "unconfigured",
    State.PRIMARY_STATE_INACTIVE: "inactive",
    State.PRIMARY_STATE_ACTIVE: "active",
    State.PRIMARY_STATE_FINALIZED: "finalized",
}
CALL_TIMEOUT = 30.0  # s of wall time for one transition (a bus node's configure opens and pings: ~15 s at most)
UNMANAGED_GRACE = 5.0  # s of wall time an unmanaged node may take to become active before the refusal
ASK_EVERY = 0.5  # s of wall time between state queries while a node is not active
# A service's answer is lost when the client's reply reader has not been matched yet: rmw_fastrtps waits for
# it, then drops the answer ("failed to send response (timeout)" in the node's log; a loaded CI run lost a
# bus node's get_state answer and refused the trial after 30 s). An unanswered state query is sent again
# this often, and a transition whose answer is late is followed by state queries, which see it done.
ASK_AGAIN = 2.0  # s of wall time


@dataclass
class _Managed:
    name: str
    get: Any
    change: Any
    state: int | None = None
    busy: str = ""  # the call in flight: "get", "configure" or "activate"
    busy_since: float = 0.0
    asked: float = -1e9
    goal: int | None = None  # the state a transition in flight ends in
    calls: int = 0  # transitions sent; an answer to one that a state query has already seen done is ignored
    not_active_since: float | None = None


class HardwareLifecycle:
    """Brings each named lifecycle node to active (``manage``), or waits for someone else to (not ``manage``).

    :meth:`poll` is called from the supervisor's wall-clock timer while it waits for the graph; it
    returns ``(ready, message, refusal)``: all active; what it is waiting for; or why the trial must
    not start (a transition failed, a node finalized, an unmanaged node stayed inactive).
    ``last_words(name)`` gives the node's own latest complaint (its /diagnostics), named in a refusal.
    """

    def __init__(self, node: Node, names: tuple[str, ...], manage: bool, last_words: Callable[[str], str]) -> None:
        self.node = node
        self.manage = manage
        self.last_words = last_words
        self.nodes = [
            _Managed(
                n,
                node.create_client(GetState, f"/{n}/get_state"),
                node.create_client(ChangeState, f"/{n}/change_state"),
            )
            for n in names
        ]
        self.refusal = ""
        self.log: list[str] = []  # the transitions this manager made, for the supervisor's log

    def poll(self, wall: float | None = None) -> tuple[bool, str, str]:
        now = time.monotonic() if wall is None else wall
        waiting = ""
        for m in self.nodes:
            if self.refusal:
                break
            if m.state == State.PRIMARY_STATE_ACTIVE:
                continue
            waiting = waiting or self._step(m, now)
        if self.refusal:
            return False, "", self.refusal
        return not waiting, waiting, ""

    def _step(self, m: _Managed, now: float) -> str:
        if m.busy and m.busy != "get" and m.state == m.goal:
            m.busy = ""  # the transition's answer was lost, and a state query has seen it done
        if m.busy:
            if now - m.busy_since > CALL_TIMEOUT:
                self.refusal = f"{m.name}: no answer to {m.busy} in {CALL_TIMEOUT:.0f} s"
            elif now - m.asked >= ASK_AGAIN:
                self._query(m, now)
            return f"waiting for {m.name} to {m.busy}" if m.busy != "get" else f"asking {m.name} for its state"
        if not m.get.service_is_ready():
            return f"waiting for {m.name} (a lifecycle node: /{m.name}/get_state)"
        if m.state is None or now - m.asked >= ASK_EVERY:
            self._ask(m, now)
            return f"asking {m.name} for its state"
        label = LABELS.get(m.state, str(m.state))
        if m.state not in NEXT:
            self.refusal = f"{m.name} is {label}: restart it"
            return ""
        if m.not_active_since is None:
            m.not_active_since = now
        if not self.manage:
            if now - m.not_active_since > UNMANAGED_GRACE:
                verb = NEXT[m.state][0]
                self.refusal = (
                    f"{m.name} is {label} (lifecycle): {verb} it (ros2 lifecycle set /{m.name} {verb}) "
                    "or let the supervisor manage it (manage_lifecycle:=true)"
                )
            return f"waiting for {m.name} to become active (it is {label})"
        self._transition(m, now)
        return f"{m.name}: {NEXT[m.state][0]}"

    def _ask(self, m: _Managed, now: float) -> None:
        m.busy, m.busy_since = "get", now
        self._query(m, now)

    def _query(self, m: _Managed, now: float) -> None:
        """Ask the node's state; the answer (of this query or of an earlier one) sets ``m.state``."""
        m.asked = now

        def done(future: Any) -> None:
            response = future.result()
            if response is None:
                return
            state = int(response.current_state.id)
            if state not in LABELS:
                # a transition state (configuring, activating...): the node is between primary states, of
                # its own accord or by a transition of ours; the next query (ASK_AGAIN) sees where it ends
                return
            m.state = state
            if m.busy == "get":
                m.busy = ""

        m.get.call_async(GetState.Request()).add_done_callback(done)

    def _transition(self, m: _Managed, now: float) -> None:
        verb, transition = NEXT[m.state]  # type: ignore[index]
        if not m.change.service_is_ready():
            return
        m.busy, m.busy_since, m.asked, m.goal = verb, now, now, GOAL[m.state]  # type: ignore[index]
        m.calls += 1
        call = m.calls
        self.log.append(f"{m.name}: {verb}")
        self.node.get_logger().info(f"lifecycle: {verb} /{m.name}")

        def done(future: Any) -> None:
            if m.busy != verb or m.calls != call:
                return  # a state query saw this transition done, and the manager has moved on
            m.busy = ""
            response = future.result()
            if response is None or not response.success:
                why = self.last_words(m.name)
                self.refusal = f"{m.name}: {verb} failed" + (f": {why}" if why else " (see its log)")
                return
            m.state = None  # ask again: the transition's end state is the node's to say
            m.asked = -1e9

        request = ChangeState.Request()
        request.transition.id = transition
        m.change.call_async(request).add_done_callback(done)
