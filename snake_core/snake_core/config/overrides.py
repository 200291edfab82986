"""Dotted-key overrides (``sim.placement.jitter=3 mm``) of the raw config YAML, and ``--vary KEY=LO:HI`` sampling."""

from __future__ import annotations

import difflib
import hashlib
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from snake_core.config._load import ConfigError
from snake_core.config._yaml import parse_yaml

OVERRIDE_FILE = "(override)"


class OverrideError(Exception):
    """An override or a --vary range that is not KEY=VALUE / KEY=LO:HI, or names no config key."""


def parse_value(text: str) -> Any:
    """A value as a YAML file would hold it: '0.12' is a number, '3 mm' a quantity string, '[1, 2]' a list."""
    if not text.strip():
        return text
    try:  # the strict reader: an alias bomb or deep nesting typed on the command line is refused, bounded
        return parse_yaml(text, OVERRIDE_FILE)
    except ConfigError as exc:
        if exc.key == "(syntax)":
            return text
        raise


def parse_override(text: str) -> tuple[str, Any]:
    """'KEY=VALUE' as (dotted key, YAML value)."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key or not value.strip():
        raise OverrideError(f"override {text!r} is not KEY=VALUE (for example sim.placement.jitter=3 mm)")
    return key, parse_value(value)


def _path(key: str) -> list[str]:
    parts = key.split(".")
    if any(not p for p in parts) or len(parts) < 2:
        raise OverrideError(f"key {key!r} is not a dotted config key SECTION.KEY[.KEY...] (for example sim.seed)")
    return parts


def apply_overrides(
    sections: Mapping[str, tuple[Any, Any]], overrides: Mapping[str, Any]
) -> dict[str, tuple[Any, Any]]:
    """The raw sections ({name: (file, data)}) with each dotted key replaced; data is copied, never mutated.

    The key must already exist in the files (a typo is an error naming the closest key, not a
    silently ignored setting); the new value is then validated with the rest of the file. A list
    entry is addressed by its index (``sim.contact.solimp.0``).
    """
    out = dict(sections)
    for key, value in overrides.items():
        parts = _path(key)
        name = parts[0]
        if name not in out:
            close = difflib.get_close_matches(name, list(out), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(OVERRIDE_FILE, key, "an unknown section", "the sections " + ", ".join(out) + hint)
        origin, data = out[name]
        data = _copy(data)
        node = data
        for depth, part in enumerate(parts[1:], start=1):
            last = depth == len(parts) - 1
            where = ".".join(parts[: depth + 1])
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise ConfigError(str(origin), where, "no such list entry", f"an index 0..{len(node) - 1}")
                index = int(part)
                if last:
                    node[index] = value
                else:
                    node = node[index]
                continue
            if not isinstance(node, dict) or part not in node:
                keys = list(node) if isinstance(node, dict) else []
                close = difflib.get_close_matches(part, keys, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                allowed = ("the keys " + ", ".join(map(str, keys)) + hint) if keys else "a key inside a mapping"
                raise ConfigError(str(origin), where, "no such key in the config files", allowed)
            if last:
                node[part] = value
            else:
                node = node[part]
        out[name] = (origin, data)
    return out


def _copy(data: Any) -> Any:
    if isinstance(data, dict):
        return {k: _copy(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_copy(v) for v in data]
    return data


_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([^\s:]*)\s*$")


@dataclass(frozen=True)
class Vary:
    """One varied key: values drawn uniformly in [lo, hi] (in the unit given, '' for plain numbers)."""

    key: str
    lo: float
    hi: float
    unit: str = ""

    def value(self, x: float) -> Any:
        """The override value for the number x: a plain float, or a quantity string the loader converts."""
        return float(x) if not self.unit else f"{float(x)!r} {self.unit}"

    def sample(self, seed: int) -> Any:
        """This key's value for a trial's seed: the same on every machine and in every worker."""
        digest = hashlib.sha256(self.key.encode()).digest()
        rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, int.from_bytes(digest[:4], "little")])
        return self.value(self.lo + (self.hi - self.lo) * float(rng.random()))

    def grid(self, n: int) -> list[Any]:
        """n evenly spaced values from lo to hi (n = 1: the middle)."""
        if n <= 1:
            return [self.value(0.5 * (self.lo + self.hi))]
        return [self.value(float(x)) for x in np.linspace(self.lo, self.hi, n)]


def _bound(text: str, what: str, spec_text: str) -> tuple[float, str]:
    match = _QUANTITY.match(text)
    if match is None:
        raise OverrideError(f"--vary {spec_text!r}: {what} {text!r} is not a number with an optional unit")
    number = float(match.group(1))
    if not math.isfinite(number):
        raise OverrideError(f"--vary {spec_text!r}: {what} {text!r} is not finite")
    return number, match.group(2)


def parse_vary(text: str, documented: Mapping[str, str] | None = None) -> Vary:
    """'KEY=LO:HI' (units allowed, the same on both: '1 mm:4 mm'), or 'KEY' with its documented range."""
    key, sep, rng = text.partition("=")
    key = key.strip()
    _path(key)
    if not sep:
        ranges = documented or {}
        if key not in ranges:
            close = difflib.get_close_matches(key, list(ranges), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            known = ", ".join(sorted(ranges)) or "none yet"
            raise OverrideError(f"--vary {key}: no documented range (sim.vary in config/sim.yaml has {known}){hint}")
        rng = ranges[key]
    lo_text, colon, hi_text = rng.partition(":")
    if not colon:
        raise OverrideError(f"--vary {text!r} is not KEY=LO:HI (for example sim.placement.jitter=1 mm:4 mm)")
    lo, lo_unit = _bound(lo_text, "LO", text)
    hi, hi_unit = _bound(hi_text, "HI", text)
    unit = hi_unit or lo_unit
    if lo_unit and hi_unit and lo_unit != hi_unit:
        raise OverrideError(f"--vary {text!r}: LO and HI are in different units ({lo_unit}, {hi_unit})")
    if hi < lo:
        raise OverrideError(f"--vary {text!r}: HI {hi} is below LO {lo}")
    return Vary(key, lo, hi, unit)


def sample_overrides(varies: Sequence[Vary], seed: int) -> dict[str, Any]:
    """The overrides of one trial: each varied key drawn for the trial's seed."""
    return {v.key: v.sample(seed) for v in varies}


def describe(overrides: Mapping[str, Any]) -> str:
    """'key=value,key=value', stable, for trial metadata and folder names."""
    return ",".join(f"{k}={overrides[k]}" for k in sorted(overrides))


def check_keys(varies: Iterable[Vary], config_dir: Any = None) -> None:
    """Load the config once with each varied key at its low end, so a bad key fails before any trial runs."""
    from snake_core.config import load_config

    load_config(config_dir, overrides={v.key: v.value(v.lo) for v in varies})
    load_config(config_dir, overrides={v.key: v.value(v.hi) for v in varies})
