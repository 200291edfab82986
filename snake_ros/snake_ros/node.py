"""One main() for every node: rclpy up, Ctrl-C and SIGTERM handled alike, a clear exit code, rclpy down.

A node that must end gracefully (the supervisor ends its trial, the recorder drains and closes its
bag) defines ``on_interrupt(reason)``: the first SIGINT/SIGTERM calls it and the node's ``spin``
function decides when to return; a second signal stops that at once. Any other node stops at the first
signal. Once the loop has ended, ``close`` and the node's destruction run to the end whatever signals
come (the recorder's bag gets its summary; SIGKILL still stops anything). KeyboardInterrupt and
ExternalShutdownException (rclpy shut down from elsewhere) are a normal end, never a traceback. Exit
codes: 0 normal, 2 bad configuration or parameter (``user_errors``, NodeError), 1 anything unexpected
(one line on stderr naming the program).
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable, Sequence
from types import FrameType
from typing import TypeVar

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import ok, try_shutdown

N = TypeVar("N", bound=Node)

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_USAGE = 2


class NodeError(Exception):
    """A node cannot start as configured (a bad parameter, a missing device); the message says why."""


class Stop:
    """The stop signals a node has received."""

    def __init__(self) -> None:
        self.signals: list[int] = []

    @property
    def requested(self) -> bool:
        return bool(self.signals)

    @property
    def reason(self) -> str:
        return f"interrupted ({signal.Signals(self.signals[0]).name})" if self.signals else ""


def run(
    program: str,
    make: Callable[[], N],
    *,
    args: Sequence[str] | None = None,
    executor: Callable[[], Executor] | None = None,
    spin: Callable[[N, Executor, Stop], int | None] | None = None,
    close: Callable[[N], None] | None = None,
    user_errors: tuple[type[BaseException], ...] = (),
    graceful: bool = False,
) -> int:
    """Run the node ``make()`` builds until it is done or stopped; returns the process exit code.

    ``spin(node, executor, stop)`` replaces the default loop (spin until a stop signal) and may return
    an exit code; ``close(node)`` runs before the node is destroyed, however the run ended. ``graceful``
    (or a node with ``on_interrupt``): the first signal only sets ``stop``, ``spin`` winds down.
    """
    rclpy.init(args=list(sys.argv if args is None else args), signal_handler_options=SignalHandlerOptions.NO)
    stop = Stop()
    built: list[N] = []
    closing = threading.Event()

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stop.signals.append(signum)
        if closing.is_set():
            # A KeyboardInterrupt here would cut a bag's close short and print a traceback (seen when
            # a killed launcher's children got a second signal while closing, 2026-12-23).
            return
        hook = getattr(built[0], "on_interrupt", None) if built else None
        if (hook is None and not graceful) or len(stop.signals) > 1:
            raise KeyboardInterrupt
        if hook is not None:
            hook(stop.reason)

    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, on_signal)
    code = EXIT_OK
    try:
        node = make()
        built.append(node)
        ex = executor() if executor is not None else SingleThreadedExecutor()
        ex.add_node(node)
        if spin is not None:
            code = spin(node, ex, stop) or EXIT_OK
        else:
            while ok() and not stop.requested:
                ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except NodeError as exc:
        print(f"{program}: {exc}", file=sys.stderr)
        code = EXIT_USAGE
    except user_errors as exc:
        print(f"{program}: {exc}", file=sys.stderr)
        code = EXIT_USAGE
    except Exception as exc:
        print(f"{program}: unexpected {type(exc).__name__}: {exc}", file=sys.stderr)
        code = EXIT_ERROR
    finally:
        closing.set()
        try:
            if built:
                if close is not None:
                    try:
                        close(built[0])
                    except Exception as exc:
                        print(f"{program}: while stopping: {type(exc).__name__}: {exc}", file=sys.stderr)
                        code = code or EXIT_ERROR
                built[0].destroy_node()
        finally:
            try_shutdown()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    return code
