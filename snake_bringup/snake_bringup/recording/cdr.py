"""Trim the padding rclpy.serialization.serialize_message leaves after a CDR message, so strict readers accept it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from .msgdefs import MessageDefinitions, MsgDefError


class CdrError(Exception):
    """Bytes that do not deserialize as the named message type."""


@dataclass
class CdrTrimmer:
    """Cuts each message at the end of its last field.

    rmw_serialize sizes the buffer with an alignment estimate that pads before every empty
    sequence of 8-byte elements, and rclpy returns the whole buffer: up to 4 bytes per such field
    trail the message. DDS delivers the exact bytes; rosbags rejects more than 3 trailing bytes.
    """

    definitions: MessageDefinitions = field(default_factory=MessageDefinitions)
    _store: Any = field(default=None, init=False, repr=False)
    _known: set[str] = field(default_factory=set, init=False, repr=False)

    def _msgdef(self, type_name: str) -> Any:
        if self._store is None:
            self._store = get_typestore(Stores.EMPTY)
        if type_name not in self._known:
            try:
                text = self.definitions.full_text(type_name)
            except MsgDefError as exc:
                raise CdrError(str(exc)) from exc
            types = get_types_from_msg(text, type_name)
            self._store.register({k: v for k, v in types.items() if k not in self._store.fielddefs})
            self._known.add(type_name)
        return self._store.get_msgdef(type_name)

    def size(self, type_name: str, data: bytes) -> int:
        """Length of the message in `data`, encapsulation header included."""
        if len(data) < 4 or data[:2] not in {b"\x00\x00", b"\x00\x01"}:
            raise CdrError(f"{type_name}: not a CDR encapsulation (first bytes {data[:4].hex()})")
        msgdef = self._msgdef(type_name)
        func = msgdef.deserialize_cdr_le if data[1] else msgdef.deserialize_cdr_be
        try:
            _, pos = func(memoryview(data)[4:], 0, msgdef.cls, self._store)
        except Exception as exc:
            raise CdrError(f"{type_name}: bytes do not deserialize ({exc})") from exc
        return int(pos) + 4

    def trim(self, type_name: str, data: bytes) -> bytes:
        """`data` without what follows the message's last field."""
        end = self.size(type_name, data)
        return data if end >= len(data) else data[:end]
