"""Which stream a running trial has gone without: the supervisor's watchdog decision, ROS-free."""

from __future__ import annotations

from collections.abc import Mapping

# (stream, what the reason calls it), the controller first: on the twin a silent controller stops
# the lockstep twin with it, so when both are silent the controller is the likelier cause
STREAMS = (("status", "controller status came"), ("motor", "motor states came"))


def silent_stream(
    last_seen: Mapping[str, float],
    last_stamp: Mapping[str, float],
    since: float,
    now: float,
    timeout: float,
    both_within: float,
    clock: float | None = None,
) -> str | None:
    """The stream (of STREAMS) that has been silent for ``timeout`` s of wall time, or None.

    ``last_seen`` is when each stream's last message arrived (wall s; a stream never heard counts
    from ``since``, the trial's start), ``last_stamp`` that message's own stamp (the node's clock).
    When the other stream has stopped too (silent for ``both_within`` s or more), both stopped
    together, and the one whose last message is older in the stamps' time stopped first: arrival
    order says little on a loaded machine, where the two topics' deliveries interleave late (seen in
    CI: a frozen controller named as "no motor states" because its last statuses arrived after the
    twin's last motor states, which the twin had stamped 0.1 s later).

    ``clock`` is the newest time of the twin's /clock, published by the same node as its motor
    states (None on the robot). The twin publishes motor states at 31 Hz but steps at 100 Hz, once
    per lockstep timeout (1 s) without its controller, so a frozen controller's last status can be
    stamped after the twin's last motor state. A clock past that status shows the twin went on
    after the controller's last word: the controller stopped first. A hung twin's clock stands at
    the controller's last tick.
    """
    silent = {name: now - last_seen.get(name, since) for name, _ in STREAMS}
    late = [name for name, _ in STREAMS if silent[name] >= timeout]
    if not late:
        return None
    if all(s >= both_within for s in silent.values()) and all(name in last_stamp for name, _ in STREAMS):
        if clock is not None and clock > last_stamp["status"]:
            return "status"
        return min((name for name, _ in STREAMS), key=lambda name: last_stamp[name])
    return late[0]
