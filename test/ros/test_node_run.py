"""snake_ros.node.run: a signal during a node's close neither cuts the close short nor prints a traceback."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros]

# A node whose close() is hit by a SIGINT and a SIGTERM half-way, as a killed launcher's children are.
_PROGRAM = textwrap.dedent(
    """
    import os, signal, sys, time
    from rclpy.node import Node
    from snake_ros.node import run

    marker = sys.argv[1]

    class Quick(Node):
        def __init__(self):
            super().__init__("node_run_probe")
            self.create_timer(0.05, lambda: os.kill(os.getpid(), signal.SIGINT))

    def close(node):
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.2)  # the signals are handled in here
        with open(marker, "w") as f:
            f.write("closed")

    sys.exit(run("node_run_probe", Quick, args=[], close=close, graceful={graceful}))
    """
)


@pytest.mark.parametrize("graceful", [False, True])
def test_a_signal_during_close_lets_the_close_finish(tmp_path: Path, graceful: bool) -> None:
    marker = tmp_path / "closed"
    run = subprocess.run(
        [sys.executable, "-c", _PROGRAM.format(graceful=graceful), str(marker)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    assert marker.read_text() == "closed"
    assert "Traceback" not in run.stderr, run.stderr
