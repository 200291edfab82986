"""A full disk while recording (issue 10): the bag stays complete up to the fault, and the recorder says so.

The disk is a small tmpfs mounted for the test (the suite runs as root, in CI too), filled by another
writer as a full disk fills in the lab.
"""

from __future__ import annotations

import os
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader

from snake_analysis.bag import snake_typestore
from snake_bringup.recording.bagwriter import BagOptions, BagWriter
from snake_bringup.recording.recorder import RESERVE_NAME, ThreadedRecorder
from snake_msgs.msg import MotorStates


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    disk = tmp_path / "disk"
    disk.mkdir()
    mount = ["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(disk)]
    run = subprocess.run(mount, check=False, capture_output=True, text=True)
    assert run.returncode == 0, f"cannot mount a tmpfs for the full-disk test (root needed): {run.stderr}"
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def _fill(disk: Path, leave: int) -> None:
    st = os.statvfs(disk)
    free = st.f_bavail * st.f_frsize
    fd = os.open(disk / "filler", os.O_WRONLY | os.O_CREAT, 0o600)
    try:
        os.write(fd, os.urandom(max(0, free - leave)))
    except OSError:
        pass  # full: that is the point
    finally:
        os.close(fd)


def _record_until_fault(recorder: ThreadedRecorder, n: int) -> tuple[int, int]:
    msg = MotorStates(name=[f"pitch_{j}" for j in range(1, 20)], position=[0.1] * 19, valid=[True] * 19)
    data = serialize_message(msg)
    accepted = 0
    for i in range(n):
        accepted += recorder.submit("/motor_states", data, 1_000_000_000 + i * 10_000_000)
        if i % 50 == 0:
            time.sleep(0.005)  # let the writer thread take the queue, as a 100 Hz stream would
    deadline = time.monotonic() + 10.0
    while recorder.counts().queued and time.monotonic() < deadline:
        time.sleep(0.01)
    return accepted, n


@pytest.mark.parametrize("margin", [None, 0], ids=["below_margin", "raw_enospc"])
def test_full_disk_closes_the_bag_complete_and_names_the_fault(small_disk: Path, margin: int | None) -> None:
    writer = BagWriter(small_disk / "bag", {"trial": "disk"}, BagOptions(chunk_size=64 * 1024, chunk_period=0.05))
    recorder = ThreadedRecorder(writer)
    assert (small_disk / "bag" / RESERVE_NAME).exists()
    if margin is not None:
        recorder.margin = margin  # no early warning: the write itself meets ENOSPC
    recorder.add_topic("/motor_states", "snake_msgs/msg/MotorStates")
    _record_until_fault(recorder, 300)
    before = recorder.counts().written
    assert before == 300 and not recorder.counts().fault
    _fill(small_disk, 256 * 1024 if margin is None else 0)
    _record_until_fault(recorder, 3000)
    counts = recorder.counts()
    assert counts.fault == "disk_full", counts
    assert counts.closed_at_fault, counts.error
    assert "disk full" in counts.error
    assert counts.dropped > 0 and counts.written + counts.dropped == counts.received
    summary = recorder.stop()  # the supervisor's stop later: the bag is already closed, nothing is lost
    assert summary.complete and not (small_disk / "bag" / RESERVE_NAME).exists()
    with AnyReader([small_disk / "bag"], default_typestore=snake_typestore()) as reader:
        got = sum(1 for _ in reader.messages())
    assert got == counts.written >= before  # every message written before the fault reads back
