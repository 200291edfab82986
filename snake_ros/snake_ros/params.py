"""Config sections as declared ROS parameters: descriptors from the schema, changes checked by it (docs/controllers.md)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from snake_core.config import ConfigError
from snake_core.config.rosparams import BOOL, DOUBLE, DOUBLE_ARRAY, INTEGER, STRING, ParamSpec, param_specs, validate

_TYPES = {
    BOOL: ParameterType.PARAMETER_BOOL,
    INTEGER: ParameterType.PARAMETER_INTEGER,
    DOUBLE: ParameterType.PARAMETER_DOUBLE,
    STRING: ParameterType.PARAMETER_STRING,
    DOUBLE_ARRAY: ParameterType.PARAMETER_DOUBLE_ARRAY,
}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """Description with the unit, and the schema's allowed values as the constraint text.

    No floating_point_range: rclpy would refuse an out-of-range value with its own message before
    the schema is asked, and cannot express the schema's exclusive bounds (> 0).
    """
    return ParameterDescriptor(
        name=spec.name,
        type=_TYPES[spec.kind],
        description=spec.descriptor_text,
        additional_constraints=f"allowed: {spec.allowed}" + (f"; unit: {spec.unit}" if spec.unit else ""),
        # an optional value left unset (None) needs a dynamically typed parameter; the schema checks the type
        dynamic_typing=spec.value is None,
    )


def _value(node: Node, name: str) -> Any:
    try:
        return node.get_parameter(name).value
    except ParameterUninitializedException:
        return None  # an optional value declared without one (the schema's default applies)


class ParameterSection:
    """One config dataclass declared as ``<prefix>.<field>`` parameters of a node.

    A set request is checked by the same schema as the YAML files (ConfigError's message is the
    refusal reason), refused while ``busy()`` says a trial runs, and handed to ``on_change`` as the
    new validated dataclass.
    """

    def __init__(
        self,
        node: Node,
        cls: type[Any],
        values: Any,
        prefix: str,
        *,
        busy: Callable[[], str],
        on_change: Callable[[Any], None],
    ) -> None:
        self.cls = cls
        self.prefix = prefix
        self.values = values
        self.busy = busy
        self.on_change = on_change
        self.specs = {s.name: s for s in param_specs(cls, values, prefix)}
        for spec in self.specs.values():
            node.declare_parameter(spec.name, spec.value, descriptor(spec))
        # values given with --ros-args / --params-file are in now: check them like a set request
        given = {s.field: _value(node, s.name) for s in self.specs.values()}
        self.values = validate(cls, values, given, prefix, "ROS parameters")
        node.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        mine = {p.name[len(self.prefix) + 1 :]: p.value for p in parameters if p.name in self.specs}
        if not mine:
            return SetParametersResult(successful=True)
        why = self.busy()
        if why:
            names = ", ".join(f"{self.prefix}.{k}" for k in mine)
            return SetParametersResult(successful=False, reason=f"{names}: refused while {why}")
        try:
            new = validate(self.cls, self.values, mine, self.prefix, "ROS parameter")
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.values = new
        self.on_change(new)
        return SetParametersResult(successful=True)
