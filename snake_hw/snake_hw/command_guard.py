"""The ROS-free command guard of the bus and mock nodes: a goal lives a few cycles, only the trial's commanders may set it."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from snake_core.signals import MODE_VELOCITY, JointCommand

FAULT_TIMEOUT = "command_timeout"
# A timeout is reported WARN at once (the joints are already held) and ERROR, ending the trial, once it has
# lasted this long: a commander that died is then named by whoever saw it die, a hung one by this guard.
ERROR_AFTER = 1.0  # s of the node's clock
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # what the rmw graph says of a writer whose participant is not yet discovered
FAULT_FOREIGN = "foreign_commander"
# After a command without the trial's token every command is refused for this long after the last one:
# a stranger that publishes once still leaves every joint held for a second, and the supervisor time to
# end the trial on the WARN. Chosen (0.5-5 s): long against a 20-100 ms command period, short for a bench.
STRAY_HOLD = 1.0  # s of the node's clock


@dataclass(frozen=True)
class Stray:
    """What :meth:`CommandGuard.check_token` found: false for the trial's own command."""

    why: str = ""
    began: bool = False  # the first sample of a refusal

    def __bool__(self) -> bool:
        return bool(self.why)


class CommandGuardError(Exception):
    """The guard was configured with a timeout or commander list it cannot work with."""


def qualified(name: str, namespace: str = "/") -> str:
    """A node's fully qualified name, '/ns/name', the way the commander list spells it."""
    ns = namespace.rstrip("/")
    return f"{ns}/{name}" if not name.startswith("/") else name


@dataclass
class GuardVerdict:
    """What the guard said about the command stream at one moment, for /diagnostics."""

    fault: str = ""  # "", command_timeout or foreign_commander
    message: str = ""
    held: tuple[str, ...] = ()
    error: bool = False  # ERROR (the trial must end) rather than WARN


@dataclass
class CommandGuard:
    """Holds each joint's goal for at most ``timeout`` s of the node's clock after the command that set it.

    Past the timeout a joint is *held*: the node puts it in position hold at its present angle (a
    current-mode joint too: holding never means keeping a current). Commands are taken only while
    every publisher of the command topic is one of ``commanders`` (one node each); a foreign or
    duplicate publisher makes the guard refuse every command until it is gone, so the joints fall
    back to hold within the timeout. With a ``token`` (the trial's, docs/safety.md) a command must
    also carry it: the graph names a new writer only some time after its first samples can arrive,
    and the token judges each sample itself.
    """

    timeout: float
    commanders: Sequence[str]  # fully qualified node names (snake_ros.topics.COMMANDERS in the nodes)
    fresh: dict[str, float] = field(default_factory=dict)  # joint -> node time of its last goal
    held: set[str] = field(default_factory=set)
    # joints whose last goal was a stop (velocity 0): held like any other past the timeout, but not a
    # fault, since their commander asked for rest (the active wheel after the S2.2 climb hands over)
    parked: set[str] = field(default_factory=set)
    foreign: str = ""
    unknown: bool = False  # some publisher's node name is not known yet: look again
    refused: int = 0
    timeouts: int = 0
    timed_out_at: float = -math.inf
    held_since: float = math.inf  # node time the current run of held joints began
    token: str = ""  # the trial's command token; '' judges the senders by the graph alone
    stray: str = ""  # the last command without the token, described
    stray_until: float = -math.inf  # node time until which every command is refused because of it

    def __post_init__(self) -> None:
        if not (math.isfinite(self.timeout) and self.timeout > 0.0):
            raise CommandGuardError(f"command timeout {self.timeout!r} s is not a positive number of seconds")
        self.commanders = tuple(qualified(c) for c in self.commanders if c)
        if not self.commanders:
            raise CommandGuardError("the commander list is empty: no node could command the joints")

    # ---- senders

    def check_publishers(self, publishers: Iterable[str]) -> str:
        """Judge the publishers of the command topic (fully qualified node names); returns the problem or ''."""
        # DDS may list a writer before its node's name is known: judge it once the name arrives
        counts = Counter(p for p in publishers if UNKNOWN_NODE not in p)
        self.unknown = any(UNKNOWN_NODE in p for p in publishers)
        strangers = sorted(n for n in counts if n not in self.commanders)
        doubles = sorted(n for n, k in counts.items() if k > 1 and n in self.commanders)
        problem = ""
        if strangers:
            problem = f"foreign commands refused: {', '.join(strangers)} publish(es) motor commands (allowed: "
            problem += f"{', '.join(self.commanders)})"
        elif doubles:
            problem = (
                f"foreign commands refused: {', '.join(f'{counts[n]} nodes named {n}' for n in doubles)} publish motor "
            )
            problem += "commands (a second trial on this robot?)"
        self.foreign = problem
        return problem

    def check_token(self, token: str, now: float) -> Stray:
        """Empty for a command of this trial; otherwise why not, and every command is refused for STRAY_HOLD s.

        ``began`` says this sample starts a refusal: the caller holds every joint then.
        """
        if not self.token or token == self.token:
            return Stray()
        began = not self.stray_active(now)
        self.refused += 1
        self.stray_until = now + STRAY_HOLD
        shown = repr(token) if len(token) <= 40 else repr(token[:37] + "...")
        self.stray = f"foreign commands refused: a motor command without this trial's command token (frame_id {shown})"
        return Stray(self.stray, began)

    def stray_active(self, now: float) -> bool:
        """A command without the token came less than STRAY_HOLD s ago."""
        return now < self.stray_until

    # ---- goals

    def accept(self, cmd: JointCommand, now: float) -> bool:
        """Take a command's joints as fresh at ``now``; False (and counted) when commands are refused."""
        # an unnamed new publisher may be anyone: wait for its name
        if self.foreign or self.unknown or self.stray_active(now):
            self.refused += 1
            return False
        for name, mode, goal in zip(cmd.name, cmd.mode, cmd.goal, strict=True):
            self.fresh[name] = now
            self.held.discard(name)
            if int(mode) == MODE_VELOCITY and goal == 0.0:
                self.parked.add(name)
            else:
                self.parked.discard(name)
        if not self.held - self.parked:
            self.held_since = math.inf
        return True

    def due(self, now: float) -> list[str]:
        """Joints whose goal just outlived the timeout: the caller holds them (each is returned once)."""
        late = [n for n, t in self.fresh.items() if n not in self.held and now - t > self.timeout]
        if any(n not in self.parked for n in late):
            if not self.held - self.parked:
                self.held_since = now
            self.timeouts += 1
            self.timed_out_at = now
        self.held.update(late)
        return late

    def hold_all(self) -> list[str]:
        """Every joint ever commanded and not yet held (a foreign commander appeared): hold them now."""
        late = [n for n in self.fresh if n not in self.held]
        self.held.update(late)
        return late

    def verdict(self, now: float = math.inf) -> GuardVerdict:
        """The guard's fault for /diagnostics; a foreign commander is WARN (the supervisor names the conflict)."""
        if self.foreign:
            return GuardVerdict(FAULT_FOREIGN, self.foreign, tuple(sorted(self.held)))
        if self.stray_active(now):
            return GuardVerdict(FAULT_FOREIGN, f"{self.stray}; every joint held", tuple(sorted(self.held)))
        if self.held - self.parked:
            names = sorted(self.held - self.parked)
            shown = ", ".join(names[:4]) + (f" and {len(names) - 4} more" if len(names) > 4 else "")
            message = f"no command for {self.timeout * 1000:.0f} ms: {shown} in position hold at the present angle"
            return GuardVerdict(FAULT_TIMEOUT, message, tuple(names), error=now - self.held_since >= ERROR_AFTER)
        return GuardVerdict()

    def reset(self) -> None:
        """Forget every goal (the node deactivated): nothing is due until the next command."""
        self.fresh.clear()
        self.held.clear()
        self.parked.clear()
