"""Config dataclasses as flat ROS parameters: names, types, descriptors and validation by the config schema (ROS-free)."""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, get_args, get_origin, get_type_hints

import yaml

from snake_core.config._load import ConfigError, _allowed_range, _describe, load_dataclass, to_plain

# What a parameter holds, in rcl_interfaces/ParameterType terms
BOOL, INTEGER, DOUBLE, STRING, DOUBLE_ARRAY = "bool", "integer", "double", "string", "double_array"


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: ``<prefix>.<field>``, its value in SI units and what the schema allows."""

    name: str
    field: str
    kind: str
    value: Any
    unit: str
    description: str
    allowed: str
    low: float | None = None  # inclusive bounds for the descriptor's range (None: unbounded)
    high: float | None = None

    @property
    def descriptor_text(self) -> str:
        unit = f" [{self.unit}]" if self.unit else ""
        return f"{self.description}{unit}" if self.description else f"{self.field}{unit}"


def _kind(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal or tp is str:
        return STRING
    if origin is tuple:
        return DOUBLE_ARRAY
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in get_args(tp) if a is not type(None)]
        return _kind(inner[0])
    return {bool: BOOL, int: INTEGER, float: DOUBLE}.get(tp, STRING)


def _bounds(meta: Mapping[str, Any]) -> tuple[float | None, float | None]:
    low = meta.get("ge") if meta.get("ge") is not None else meta.get("gt")
    high = meta.get("le") if meta.get("le") is not None else meta.get("lt")
    return low, high


def param_specs(cls: type[Any], values: Any, prefix: str) -> list[ParamSpec]:
    """The parameters of one config dataclass (flat fields only), with their current ``values``."""
    hints = get_type_hints(cls)
    specs = []
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp) or get_origin(tp) is dict:
            continue  # nested sections are not parameters
        meta = f.metadata
        kind = _kind(tp)
        allowed = _describe(tp) if kind in (STRING, BOOL) else _allowed_range(meta)
        low, high = _bounds(meta) if kind in (DOUBLE, INTEGER, DOUBLE_ARRAY) else (None, None)
        value = to_plain(getattr(values, f.name))
        if value is None:
            pass  # an optional field left at its default: a declared parameter with no value yet
        elif kind == DOUBLE_ARRAY:
            value = [float(v) for v in value]
        elif kind == DOUBLE:
            value = float(value)
        specs.append(
            ParamSpec(
                name=f"{prefix}.{f.name}",
                field=f.name,
                kind=kind,
                value=value,
                unit=str(meta.get("unit") or ""),
                description=str(meta.get("doc") or ""),
                allowed=allowed,
                low=low,
                high=high,
            )
        )
    return specs


def validate(cls: type[Any], current: Any, changes: Mapping[str, Any], prefix: str, origin: str) -> Any:
    """``current`` with ``changes`` (field -> new value, SI), checked by the schema: ConfigError names the parameter."""
    data = {k: v for k, v in to_plain(current).items()}
    for field, value in changes.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(origin, f"{prefix}.{field}", repr(value), "a finite number")
        data[field] = list(value) if isinstance(value, (list, tuple)) else value
    # parameters are SI numbers; where the schema wants a written unit, write the SI one
    for f in dataclasses.fields(cls):
        unit = f.metadata.get("unit")
        if f.metadata.get("unit_required") and unit and f.name in data:
            data[f.name] = _with_unit(data[f.name], unit)
    return load_dataclass(cls, data, origin, prefix)


def _with_unit(value: Any, unit: str) -> Any:
    if isinstance(value, list):
        return [_with_unit(v, unit) for v in value]
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return f"{value!r} {unit}"
    return value


def params_yaml(nodes: Mapping[str, Mapping[str, Any]]) -> str:
    """A --params-file YAML: ``{node: {ros__parameters: {...}}}``, dotted names nested as ROS reads them."""
    doc: dict[str, Any] = {}
    for node, params in nodes.items():
        tree: dict[str, Any] = {}
        for name, value in params.items():
            if value is None:
                continue  # a params file cannot leave a value unset; the node's default applies
            *path, leaf = name.split(".")
            branch = tree
            for part in path:
                branch = branch.setdefault(part, {})
            branch[leaf] = value
        doc[node] = {"ros__parameters": tree}
    return str(yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))
