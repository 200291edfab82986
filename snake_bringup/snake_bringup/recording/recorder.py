"""The recorder's writer thread: callbacks hand bytes to a queue and never wait on the disk."""

from __future__ import annotations

import queue
import threading
from collections.abc import Sequence
from dataclasses import dataclass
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


class ThreadedRecorder:
    """Owns a BagWriter on a thread of its own; `submit` only appends to an in-memory queue.

    The queue is bounded in bytes (not messages) so a burst of small messages is never dropped;
    a message refused because the queue is full is counted as dropped, never silently lost.
    """

    def __init__(self, writer: BagWriter, max_queue_bytes: int = 256 * 1024 * 1024, idle_poll: float = 0.05) -> None:
        self.writer = writer
        self.max_queue_bytes = max_queue_bytes
        self.idle_poll = idle_poll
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
        self._thread = threading.Thread(target=self._run, name="bag-writer", daemon=True)
        self._thread.start()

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
            )

    def _fail(self, exc: Exception, lost: int) -> None:
        with self._lock:
            self._error = self._error or str(exc)
            self._dropped += lost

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
                    self._fail(exc, 0)
                continue
            self._write(item)

    def _write(self, item: _Message) -> None:
        try:
            if self._error:
                raise RecorderError(self._error)
            self.writer.write(item.topic, item.data, item.log_time, item.publish_time)
            ok = True
        except (BagWriterError, RecorderError, OSError) as exc:
            self._fail(exc, 1)
            ok = False
        with self._lock:
            self._queued -= 1
            self._queued_bytes -= len(item.data)
            if ok:
                self._written += 1

    def _poll(self) -> None:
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
            try:
                self._summary = self.writer.close()
            except (BagWriterError, OSError) as exc:
                self._fail(exc, 0)
                raise RecorderError(f"closing {self.writer.path}: {exc}") from exc
        return self._summary

    @property
    def stopped(self) -> bool:
        return self._stopped
