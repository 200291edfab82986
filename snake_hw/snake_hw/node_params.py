"""Range checks of the hardware nodes' ROS parameters: a bad value is a one-line message, never a traceback or a busy loop."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor  # type: ignore[import-untyped]

MAX_RATE = 500.0  # Hz, the schema's ceiling for motors.rate and sensors.rate
MAX_PERIOD = 60.0  # s


class ParamError(Exception):
    """A node parameter has a value the node cannot run with; the message names it and what is allowed."""


def _number(name: str, value: object, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamError(f"parameter {name}: {value!r} is not a number of {unit}")
    number = float(value)
    if not math.isfinite(number):
        raise ParamError(f"parameter {name}: {value!r} is not a finite number of {unit}")
    return number


def check_rate(name: str, value: object) -> float:
    """0 (take the config's rate) or a rate in (0, MAX_RATE] Hz."""
    rate = _number(name, value, "Hz")
    if rate < 0.0 or rate > MAX_RATE:
        raise ParamError(
            f"parameter {name}: {value!r} Hz is out of range; use 0 (the config's rate) or a rate in (0, {MAX_RATE:g}] Hz"
        )
    return rate


def check_period(name: str, value: object) -> float:
    """A period in (0, MAX_PERIOD] s: 0 would be a timer firing in a busy loop."""
    period = _number(name, value, "seconds")
    if not 0.0 < period <= MAX_PERIOD:
        raise ParamError(
            f"parameter {name}: {value!r} s is out of range; a period in (0, {MAX_PERIOD:g}] s "
            "(0 would report in a busy loop)"
        )
    return period


def check_timeout(name: str, value: object, low: float = 0.02, high: float = 1.0) -> float:
    """0 (take the config's value) or a timeout in [low, high] s."""
    timeout = _number(name, value, "seconds")
    if timeout != 0.0 and not low <= timeout <= high:
        raise ParamError(
            f"parameter {name}: {value!r} s is out of range; use 0 (the config's value) or [{low:g}, {high:g}] s"
        )
    return timeout


def string_list(name: str, value: object) -> list[str]:
    """A non-empty list of non-empty strings."""
    if isinstance(value, str) or not isinstance(value, Sequence) or not value:
        raise ParamError(f"parameter {name}: {value!r} is not a non-empty list of names")
    out = [str(v) for v in value]
    if not all(out):
        raise ParamError(f"parameter {name}: {value!r} has an empty name")
    return out


def declare_number(node: Any, name: str, default: float) -> object:
    """Declare a numeric parameter that takes ints and floats alike (`rate:=-5` reaches the range check)."""
    return node.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True)).value
