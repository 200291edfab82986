"""A pseudo-terminal standing in for a USB serial device, reachable by a stable path that a 'cable pull' removes."""

from __future__ import annotations

import contextlib
import os
import select
import sys
import threading
import time
import tty
from pathlib import Path
from typing import Self

# A real servo or sensor board answers within its own return delay whatever the PC is doing; an
# emulated one is a thread that must take the GIL from the process's other threads (the test's ROS
# listener, above all), which Python hands over every switch interval (5 ms by default). Measured
# with three busy loops on two cores, a thread answering a pty from a process whose main thread
# computes: round trip p50 5.2 ms, p99 21-26 ms, max 38-251 ms at 5 ms; 1.9 ms, 9-10 ms, 12-14 ms
# at 0.5 ms. The loaded fault matrix and bus-node tests lost servos to the long tail.
GIL_SWITCH = 0.0005  # s


class PtyError(Exception):
    """The pseudo-terminal could not be created or written."""


class PtyDevice:
    """The device end (master) of a pty; ``path`` is a symlink to the slave that a driver opens like /dev/ttyUSB0."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.master: int | None = None
        self._slave: int | None = None
        self._retired: list[int] = []  # descriptors of pulled ptys, closed only by close()
        self.plug()

    @property
    def plugged(self) -> bool:
        return self.master is not None

    def plug(self) -> None:
        """Create a fresh pty and point ``path`` at it, as udev does when the cable comes back."""
        if self.master is not None:
            return
        master, slave = os.openpty()
        # raw from the start: no echo or newline translation before the driver configures the port
        tty.setraw(slave)
        tty.setraw(master)
        os.set_blocking(master, False)
        self.master, self._slave = master, slave
        tmp = self.path.with_name(self.path.name + ".new")
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        tmp.symlink_to(os.ttyname(slave))
        tmp.replace(self.path)

    def pull(self) -> None:
        """The cable is pulled: the device path disappears and the driver's open descriptor hangs up.

        The pty's ends are released by pointing their descriptors at /dev/null (dup2), not by closing
        them: a serving thread may be inside select() or read() on the number, and a closed number is
        given to the next file this process opens, which that thread would then read from or write to
        (a config file read empty was seen in the fault matrix). close() frees the numbers.
        """
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        held = [fd for fd in (self.master, self._slave) if fd is not None]
        self.master = self._slave = None
        if not held:
            return
        null = os.open(os.devnull, os.O_RDWR)
        try:
            for fd in held:
                with contextlib.suppress(OSError):
                    os.dup2(null, fd)  # the pty end's last reference goes: the driver's side hangs up
                self._retired.append(fd)
        finally:
            os.close(null)

    def read(self, timeout: float) -> bytes:
        """Whatever the driver sent, waiting up to ``timeout`` s; b'' when nothing came or unplugged."""
        fd = self.master
        if fd is None:
            time.sleep(timeout)  # unplugged: nothing comes, as a select() that times out
            return b""
        try:
            ready, _, _ = select.select([fd], [], [], timeout)
            if not ready:
                return b""
            return os.read(fd, 65536)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            return b""

    def write(self, data: bytes) -> None:
        fd = self.master
        if fd is None:
            return
        view = memoryview(data)
        while view:
            try:
                n = os.write(fd, view)
            except BlockingIOError:
                # nobody reads the other end and the pty buffer is full: drop the rest, as a UART would
                _, writable, _ = select.select([], [fd], [], 0.05)
                if not writable:
                    return
                continue
            except OSError as exc:
                raise PtyError(f"writing to {self.path} failed: {exc}") from exc
            view = view[n:]

    def close(self) -> None:
        """Pull the cable and free every descriptor (call once no thread serves the device)."""
        self.pull()
        for fd in self._retired:
            with contextlib.suppress(OSError):
                os.close(fd)
        self._retired.clear()


class EmulatedDevice:
    """A device behind a PtyDevice, served by its own thread; subclasses write ``_run``."""

    def __init__(self, path: Path, thread_name: str) -> None:
        self.device = PtyDevice(path)
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=thread_name, daemon=True)

    def _run(self) -> None:
        raise NotImplementedError

    @property
    def path(self) -> Path:
        return self.device.path

    def start(self) -> Self:
        """Serve the device; the process's GIL switch interval drops to GIL_SWITCH (see there)."""
        if sys.getswitchinterval() > GIL_SWITCH:
            sys.setswitchinterval(GIL_SWITCH)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.device.close()

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()

    def pull_cable(self) -> None:
        with self.lock:
            self.device.pull()

    def plug_cable(self) -> None:
        with self.lock:
            self.device.plug()
