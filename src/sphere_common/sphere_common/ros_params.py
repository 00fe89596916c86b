"""Declare a node's parameters from its table and validate every change (ROS side).

The table (:class:`sphere_common.param_table.ParamSpec`) gives each parameter a descriptor with
its description, unit, range and read-only flag. Scalars get ROS ranges, so declaring an out of
range value raises and setting one returns ``successful=False``; arrays, choices and
cross-parameter checks are enforced by the ``on_set_parameters`` callback installed here.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from sphere_common.errors import SphereError
from sphere_common.param_table import ParamSpec, validate_value

_TYPES = {
    'double': ParameterType.PARAMETER_DOUBLE,
    'integer': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL,
    'string': ParameterType.PARAMETER_STRING,
    'double_array': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'string_array': ParameterType.PARAMETER_STRING_ARRAY,
}

#: ``check(values) -> None`` raises a SphereError when a whole set of values is inconsistent.
CrossCheck = Callable[[Mapping[str, Any]], None]


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """Build the ROS descriptor of one parameter."""
    text = spec.description
    if spec.range_text:
        text += f' range {spec.range_text}'
    desc = ParameterDescriptor(name=spec.name, type=_TYPES[spec.kind], description=text,
                               read_only=spec.read_only)
    if spec.choices:
        desc.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    if spec.kind == 'double' and (spec.low is not None or spec.high is not None):
        desc.floating_point_range = [FloatingPointRange(
            from_value=-math.inf if spec.low is None else float(spec.low),
            to_value=math.inf if spec.high is None else float(spec.high), step=0.0)]
    if spec.kind == 'integer' and (spec.low is not None or spec.high is not None):
        desc.integer_range = [IntegerRange(
            from_value=-2 ** 63 if spec.low is None else int(spec.low),
            to_value=2 ** 63 - 1 if spec.high is None else int(spec.high), step=1)]
    return desc


def plain_value(value: Any) -> Any:
    """ROS arrays arrive as array.array or lists; compare them as tuples."""
    if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
        return tuple(value)
    return value


def declare_table(node: Node, table: Sequence[ParamSpec],
                  cross_check: CrossCheck | None = None) -> dict[str, Any]:
    """Declare every parameter of ``table`` on ``node`` and validate future changes.

    :param node: the node (parameter overrides from ``--params-file`` or
        ``parameter_overrides=`` apply as usual).
    :param table: the node's parameter table.
    :param cross_check: optional whole-set check, run at start-up and on every change.
    :returns: name -> value after declaration.
    :raises SphereError: when the start-up values are invalid (the message names the
        parameter).
    """
    by_name = {spec.name: spec for spec in table}

    def current() -> dict[str, Any]:
        return {name: plain_value(node.get_parameter(name).value) for name in by_name}

    def on_set(params: list[Parameter]) -> SetParametersResult:
        values = current()
        for param in params:
            spec = by_name.get(param.name)
            if spec is None:
                continue
            value = plain_value(param.value)
            problem = validate_value(spec, value)
            if problem is not None:
                return SetParametersResult(successful=False, reason=problem)
            values[param.name] = value
        if cross_check is not None:
            try:
                cross_check(values)
            except SphereError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    for spec in table:
        default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
        desc = descriptor(spec)
        if isinstance(default, list) and not default:
            # rclpy types an empty list as a byte array; let the table's validation check
            # the element type instead of the descriptor
            desc.dynamic_typing = True
        node.declare_parameter(spec.name, default, desc)
    values = current()
    for name, value in values.items():
        problem = validate_value(by_name[name], value)
        if problem is not None:
            raise SphereError(problem)
    if cross_check is not None:
        cross_check(values)
    node.add_on_set_parameters_callback(on_set)
    return values
