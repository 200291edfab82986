"""The recorder's writer thread: callbacks hand bytes to a queue and never wait on the disk."""

from __future__ import annotations

import contextlib
import errno
import os
import queue
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .bagwriter import BagSummary, BagWriter, BagWriterError
from .qos import QosProfile


class RecorderError(Exception):
    """The recorder was used after it stopped, or its writer thread failed."""


@dataclass(frozen=True)
class RecorderCounts:
    """Messages handed in, written to the bag, and lost on the way (queue full or write failed)."""

    received: int
    written: int
    dropped: int
    queued: int
    queued_bytes: int
    max_queued: int
    error: str
    fault: str = ""  # disk_full or write_error (docs/safety.md), '' while all is well
    closed_at_fault: bool = False  # the bag was closed complete, up to the fault, when it happened


@dataclass(frozen=True)
class _Topic:
    name: str
    type_name: str
    qos: tuple[QosProfile, ...]
    definition: str | None
    type_hash: str | None


@dataclass(frozen=True)
class _Message:
    topic: str
    data: bytes
    log_time: int
    publish_time: int


_STOP = object()
FAULT_DISK_FULL = "disk_full"
FAULT_WRITE_ERROR = "write_error"
RESERVE_NAME = ".disk_reserve"


def free_bytes(path: Path) -> int:
    """Bytes an unprivileged writer may still use on the file system holding ``path``."""
    st = os.statvfs(path)
    return st.f_bavail * st.f_frsize


class ThreadedRecorder:
    """Owns a BagWriter on a thread of its own; `submit` only appends to an in-memory queue.

    The queue is bounded in bytes (not messages) so a burst of small messages is never dropped;
    a message refused because the queue is full is counted as dropped, never silently lost.

    A full disk must not cost the bag (docs/safety.md): a reserve file holds room for the close, and
    free space is checked before every write. Below the margin (two chunks) or on ENOSPC the recorder
    stops taking messages, frees the reserve and closes the bag complete up to the fault; what comes
    later is counted as dropped and the fault is reported (``counts().fault``).
    """

    def __init__(
        self,
        writer: BagWriter,
        max_queue_bytes: int = 256 * 1024 * 1024,
        idle_poll: float = 0.05,
        reserve_bytes: int | None = None,
    ) -> None:
        self.writer = writer
        self.max_queue_bytes = max_queue_bytes
        self.idle_poll = idle_poll
        chunk = max(int(writer.options.chunk_size), 64 * 1024)
        self.margin = 2 * chunk + 256 * 1024
        self.reserve_bytes = self.margin if reserve_bytes is None else reserve_bytes
        self._reserve = writer.path / RESERVE_NAME
        self._fault = ""
        self._closed_at_fault = False
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._received = 0
        self._written = 0
        self._dropped = 0
        self._queued = 0
        self._queued_bytes = 0
        self._max_queued = 0
        self._error = ""
        self._stopped = False
        self._summary: BagSummary | None = None
        self._make_reserve()
        self._thread = threading.Thread(target=self._run, name="bag-writer", daemon=True)
        self._thread.start()

    # -- the disk ------------------------------------------------------------------------------

    def _make_reserve(self) -> None:
        if self.reserve_bytes <= 0:
            return
        try:
            fd = os.open(self._reserve, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            try:
                os.posix_fallocate(fd, 0, self.reserve_bytes)
            finally:
                os.close(fd)
        except OSError as exc:
            with contextlib.suppress(OSError):
                self._reserve.unlink()
            code = FAULT_DISK_FULL if exc.errno == errno.ENOSPC else FAULT_WRITE_ERROR
            self._fail_fault(code, f"cannot reserve {self.reserve_bytes} bytes for closing the bag: {exc}")

    def _release_reserve(self) -> None:
        with contextlib.suppress(OSError):
            self._reserve.unlink()

    def _disk_ok(self) -> bool:
        """Free space for the next chunk and the close; else the fault is raised and the bag closed."""
        try:
            free = free_bytes(self.writer.path)
        except OSError:
            return True  # cannot tell: the write itself will say
        if free >= self.margin:
            return True
        self._fault_close(FAULT_DISK_FULL, f"disk full: {free} bytes left on the bag's disk (need {self.margin})")
        return False

    def _fault_close(self, code: str, why: str) -> None:
        """Stop taking messages, free the reserve, close the bag so it is complete up to here."""
        self._fail_fault(code, why)
        self._release_reserve()
        if self._summary is not None:
            return
        try:
            self._summary = self.writer.close()
            with self._lock:
                self._closed_at_fault = True
        except (BagWriterError, OSError) as exc:
            self._fail_fault(code, f"{why}; closing the bag failed too ({exc}): `snake bag repair` recovers its chunks")

    def _fail_fault(self, code: str, why: str) -> None:
        with self._lock:
            self._fault = self._fault or code
            self._error = self._error or why

    def add_topic(
        self,
        name: str,
        type_name: str,
        qos: Sequence[QosProfile] = (),
        definition: str | None = None,
        type_hash: str | None = None,
    ) -> None:
        """Register a topic; it is registered in the bag before any message submitted after this call."""
        with self._lock:
            if self._stopped:
                raise RecorderError("the recorder has stopped")
            self._queue.put(_Topic(name, type_name, tuple(qos), definition, type_hash))

    def submit(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None) -> bool:
        """Queue one serialized message; False (and counted as dropped) if it cannot be kept."""
        size = len(data)
        with self._lock:
            self._received += 1
            if self._stopped or self._error or self._queued_bytes + size > self.max_queue_bytes:
                self._dropped += 1
                return False
            self._queued += 1
            self._queued_bytes += size
            self._max_queued = max(self._max_queued, self._queued)
            # Inside the lock: a message accepted here is always ahead of stop()'s end marker.
            self._queue.put(_Message(topic, data, log_time, log_time if publish_time is None else publish_time))
        return True

    def counts(self) -> RecorderCounts:
        with self._lock:
            return RecorderCounts(
                received=self._received,
                written=self._written,
                dropped=self._dropped,
                queued=self._queued,
                queued_bytes=self._queued_bytes,
                max_queued=self._max_queued,
                error=self._error,
                fault=self._fault,
                closed_at_fault=self._closed_at_fault,
            )

    def _fail(self, exc: Exception, lost: int, close: bool = True) -> None:
        full = isinstance(exc, OSError) and exc.errno == errno.ENOSPC
        code, why = (FAULT_DISK_FULL, f"disk full: {exc}") if full else (FAULT_WRITE_ERROR, f"write error: {exc}")
        with self._lock:
            self._dropped += lost
        if close:
            self._fault_close(code, why)
        else:
            self._fail_fault(code, why)

    def _run(self) -> None:
        while True:
            try:
                item = self._queue.get(timeout=self.idle_poll)
            except queue.Empty:
                self._poll()
                continue
            if item is _STOP:
                return
            if isinstance(item, _Topic):
                try:
                    self.writer.add_topic(item.name, item.type_name, item.qos, item.definition, item.type_hash)
                except BagWriterError as exc:
                    self._fail(exc, 0, close=False)
                continue
            self._write(item)

    def _write(self, item: _Message) -> None:
        ok = False
        if self._error or not self._disk_ok():
            with self._lock:
                self._dropped += 1
        else:
            try:
                self.writer.write(item.topic, item.data, item.log_time, item.publish_time)
                ok = True
            except OSError as exc:
                # the message was in the chunk whose flush failed: the close at the fault writes it
                self._fail(exc, 0)
                ok = self._closed_at_fault
                if not ok:
                    with self._lock:
                        self._dropped += 1
            except (BagWriterError, RecorderError) as exc:
                self._fail(exc, 1)
        with self._lock:
            self._queued -= 1
            self._queued_bytes -= len(item.data)
            if ok:
                self._written += 1

    def _poll(self) -> None:
        if self._summary is not None:
            return
        try:
            self.writer.poll()
        except (BagWriterError, OSError) as exc:
            self._fail(exc, 0)

    def stop(self, timeout: float = 60.0) -> BagSummary:
        """Refuse new messages, write every queued one, close the bag. Safe to call twice."""
        with self._lock:
            already = self._stopped
            self._stopped = True
        if not already:
            self._queue.put(_STOP)
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise RecorderError(f"the writer thread did not finish its queue within {timeout} s")
        if self._summary is None:
            self._release_reserve()  # its room is for this close
            try:
                self._summary = self.writer.close()
            except (BagWriterError, OSError) as exc:
                with self._lock:
                    self._error = self._error or str(exc)
                    self._fault = self._fault or (
                        FAULT_DISK_FULL if isinstance(exc, OSError) and exc.errno == errno.ENOSPC else FAULT_WRITE_ERROR
                    )
                raise RecorderError(f"closing {self.writer.path}: {exc}") from exc
        self._release_reserve()
        return self._summary

    @property
    def stopped(self) -> bool:
        return self._stopped
