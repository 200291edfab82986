"""Typed loading of YAML config into frozen dataclasses, with unit conversion and clear errors."""

from __future__ import annotations

import dataclasses
import difflib
import math
import reprlib
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

T = TypeVar("T")


# Bounds on what an error message repeats of hostile input, so a message stays short (< 2 kB) and
# cheap to build whatever the file holds.
MAX_FILE_TEXT = 300
MAX_KEY_TEXT = 200
MAX_FOUND_TEXT = 200
MAX_ALLOWED_TEXT = 900


def clip(text: str, limit: int) -> str:
    """text, or its head and tail around an ellipsis when longer than limit."""
    if len(text) <= limit:
        return text
    keep = max(limit - 25, 10)
    return f"{text[: keep * 2 // 3]}...({len(text)} chars)...{text[-(keep // 3) :]}"


class ConfigError(Exception):
    """A config value is missing, misspelt, of the wrong type or unit, or out of range."""

    def __init__(self, file: str, key: str, found: str, allowed: str) -> None:
        self.file = clip(str(file), MAX_FILE_TEXT)
        self.key = clip(str(key), MAX_KEY_TEXT)
        self.found = clip(str(found), MAX_FOUND_TEXT)
        self.allowed = clip(str(allowed), MAX_ALLOWED_TEXT)
        super().__init__(f"{self.file}: {self.key}: found {self.found}; allowed: {self.allowed}")


_REPR = reprlib.Repr()
_REPR.maxlevel = 2
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 4
_REPR.maxstring = _REPR.maxother = 80
_REPR.maxlong = 40


def short_repr(value: object) -> str:
    """A repr of at most ~100 characters whose cost does not grow with the value (an alias bomb, a huge int)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"an integer of {value.bit_length()} bits"
    try:
        return clip(_REPR.repr(value), 120)
    except (ValueError, RecursionError):
        return f"a {type(value).__name__}"


# Units a quantity may be written in, per SI unit; values convert to the SI unit on load.
UNITS: dict[str, dict[str, float]] = {
    "m": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "rad": {"rad": 1.0, "deg": math.pi / 180.0},
    "s": {"s": 1.0, "ms": 1e-3, "min": 60.0},
    "N": {"N": 1.0, "mN": 1e-3},
    "kg": {"kg": 1.0, "g": 1e-3},
    "A": {"A": 1.0, "mA": 1e-3},
    "V": {"V": 1.0, "mV": 1e-3},
    "ohm": {"ohm": 1.0, "kohm": 1e3},
    "rad/s": {"rad/s": 1.0, "deg/s": math.pi / 180.0, "rpm": 2.0 * math.pi / 60.0},
    "m/s": {"m/s": 1.0, "mm/s": 1e-3},
    "N*m": {"N*m": 1.0, "N.m": 1.0},
    "Hz": {"Hz": 1.0},
    "N*m/A": {"N*m/A": 1.0},
}


def spec(
    default: Any = dataclasses.MISSING,
    *,
    unit: str | None = None,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    length: int | None = None,
    unit_required: bool = False,
    doc: str = "",
) -> Any:
    """A dataclass field with the unit, bounds and documentation the loader checks.

    ``unit_required``: a plain nonzero number is refused, because people write this quantity in a
    unit other than the SI one (``stuck_distance: 5`` meant 5 mm, not 5 m).
    """
    metadata = {
        "unit": unit,
        "ge": ge,
        "gt": gt,
        "le": le,
        "lt": lt,
        "length": length,
        "unit_required": unit_required,
        "doc": doc,
    }
    if isinstance(default, (list, dict)):
        frozen = tuple(default) if isinstance(default, list) else default
        return dataclasses.field(default_factory=lambda: frozen, metadata=metadata, kw_only=True)
    if dataclasses.is_dataclass(default):
        return dataclasses.field(default_factory=lambda: default, metadata=metadata, kw_only=True)
    return dataclasses.field(default=default, metadata=metadata, kw_only=True)


def _allowed_range(meta: Mapping[str, Any]) -> str:
    parts = []
    if meta.get("gt") is not None:
        parts.append(f"> {meta['gt']:g}")
    if meta.get("ge") is not None:
        parts.append(f">= {meta['ge']:g}")
    if meta.get("lt") is not None:
        parts.append(f"< {meta['lt']:g}")
    if meta.get("le") is not None:
        parts.append(f"<= {meta['le']:g}")
    text = " and ".join(parts) if parts else "any finite number"
    unit = meta.get("unit")
    return f"{text} ({unit})" if unit else text


def _describe(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if origin is tuple:
        return f"a list of {_describe(get_args(tp)[0])}"
    if origin is dict:
        return f"a mapping of name to {_describe(get_args(tp)[1])}"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in get_args(tp))
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    if tp is type(None):
        return "null"
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(tp, str(tp))


# Integers beyond this lose their value as floats; none of our settings comes near it.
MAX_INT = 2**53

_BOUNDS: dict[str, typing.Callable[[float, float], bool]] = {
    "gt": lambda x, b: x > b,
    "ge": lambda x, b: x >= b,
    "lt": lambda x, b: x < b,
    "le": lambda x, b: x <= b,
}


class Note(str):
    """A description of what was found, shown as is rather than quoted."""

    __slots__ = ()


class _Loader:
    def __init__(self, file: str) -> None:
        self.file = file

    def fail(self, key: str, found: object, allowed: str) -> typing.NoReturn:
        raise ConfigError(self.file, key, found if isinstance(found, Note) else short_repr(found), allowed)

    def quantity(self, value: Any, key: str, meta: Mapping[str, Any]) -> float:
        unit = meta.get("unit")
        if isinstance(value, bool):
            self.fail(key, value, "a number" + (f" in {unit}" if unit else ""))
        if isinstance(value, (int, float)):
            try:
                number = float(value)
            except OverflowError:
                self.fail(key, value, "a finite number")
            if meta.get("unit_required") and number != 0 and math.isfinite(number):
                example = ", ".join(f"'{number:g} {u}'" for u in UNITS.get(unit or "", {}))
                self.fail(key, value, f"a quantity with its unit, one of {example} (a plain number is ambiguous here)")
        elif isinstance(value, str):
            text = value.strip()
            head, _, tail = text.partition(" ")
            choices = UNITS.get(unit or "", {unit: 1.0} if unit else {})
            try:
                number = float(head)
            except ValueError:
                self.fail(key, value, f"a number, optionally followed by one of: {', '.join(choices) or 'no unit'}")
            tail = tail.strip()
            if tail:
                if tail not in choices:
                    allowed_units = ", ".join(choices) if choices else "no unit (a plain number)"
                    self.fail(key, value, f"a {unit or 'dimensionless'} quantity; units: {allowed_units}")
                number *= choices[tail]
        else:
            self.fail(key, value, "a number" + (f" in {unit}" if unit else ""))
        if not math.isfinite(number):
            self.fail(key, value, "a finite number")
        for name, ok in _BOUNDS.items():
            bound = meta.get(name)
            if bound is not None and not ok(number, bound):
                self.fail(key, value, _allowed_range(meta))
        return number

    def value(self, tp: Any, value: Any, key: str, meta: Mapping[str, Any]) -> Any:
        origin = get_origin(tp)
        if origin in (typing.Union, types.UnionType):
            args = get_args(tp)
            if value is None and type(None) in args:
                return None
            inner = [a for a in args if a is not type(None)]
            return self.value(inner[0], value, key, meta)
        if origin is Literal:
            # YAML 1.1 reads a bare off/on (and no/yes) as a boolean; take it back as the word it was
            if isinstance(value, bool):
                spelled = {False: ("off", "no"), True: ("on", "yes")}[value]
                value = next((w for w in spelled if w in get_args(tp)), value)
            if value not in get_args(tp):
                self.fail(key, value, _describe(tp))
            return value
        if dataclasses.is_dataclass(tp):
            return self.dataclass(typing.cast(type, tp), value, key)
        if origin is tuple:
            if not isinstance(value, Sequence) or isinstance(value, str):
                self.fail(key, value, _describe(tp))
            length = meta.get("length")
            if length is not None and len(value) != length:
                self.fail(key, Note(f"{len(value)} entries"), f"exactly {length} entries")
            inner = get_args(tp)[0]
            return tuple(self.value(inner, item, f"{key}[{i}]", meta) for i, item in enumerate(value))
        if origin is dict:
            if not isinstance(value, Mapping):
                self.fail(key, value, _describe(tp))
            inner = get_args(tp)[1]
            return {str(k): self.value(inner, v, f"{key}.{k}", meta) for k, v in value.items()}
        if tp is float:
            return self.quantity(value, key, meta)
        if tp is int:
            if isinstance(value, bool) or not isinstance(value, int):
                self.fail(key, value, "an integer")
            if abs(value) > MAX_INT:
                self.fail(key, value, f"an integer of magnitude at most 2**53 ({_allowed_range(meta)})")
            self.quantity(value, key, meta)
            return value
        if tp is bool:
            if not isinstance(value, bool):
                self.fail(key, value, "true or false")
            return value
        if tp is str:
            if not isinstance(value, str):
                self.fail(key, value, "a string")
            return value
        if tp is Any:
            return value
        raise TypeError(f"unsupported config type {tp!r} at {key}")

    def dataclass(self, cls: type[T], data: Any, key: str) -> T:
        prefix = f"{key}." if key else ""
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            self.fail(key or "(top level)", data, "a mapping of keys to values")
        fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        hints = get_type_hints(cls)
        for name in data:
            if name not in fields:
                close = difflib.get_close_matches(clip(str(name), 60), fields, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                self.fail(f"{prefix}{name}", Note("an unknown key"), "the keys " + ", ".join(fields) + hint)
        kwargs: dict[str, Any] = {}
        for name, field in fields.items():
            if name in data:
                kwargs[name] = self.value(hints[name], data[name], f"{prefix}{name}", field.metadata)
            elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
                self.fail(
                    f"{prefix}{name}",
                    Note("nothing (the key is missing)"),
                    _describe(hints[name]) + (f" in {field.metadata['unit']}" if field.metadata.get("unit") else ""),
                )
        obj = cls(**kwargs)
        check = getattr(obj, "check", None)
        if check is not None:
            for sub, found, allowed in check():
                self.fail(f"{prefix}{sub}", Note(found), allowed)
        return obj


def load_dataclass(cls: type[T], data: Any, file: str | Path, key: str = "") -> T:
    """Build ``cls`` from plain YAML data, raising ConfigError that names ``file`` and the key."""
    return _Loader(str(file)).dataclass(cls, data, key)


def to_plain(obj: Any) -> Any:
    """The dataclass tree as plain dicts, lists and numbers (SI units), for showing and hashing."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_plain(v) for k, v in obj.items()}
    return obj
