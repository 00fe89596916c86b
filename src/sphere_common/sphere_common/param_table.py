"""Parameter tables: one declarative table per node drives descriptors, validation and tests.

Pure module (no ROS imports). A :class:`ParamSpec` says what a parameter is (name, default,
unit, range, choices); :func:`validate_value` checks one value against it and
:func:`validate_values` a whole mapping. The ROS side (``sphere_common.ros_params``) turns the
same table into ``ParameterDescriptor`` objects and an ``on_set_parameters`` callback.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Iterable, Mapping, Sequence

from sphere_common.errors import ParameterError

#: Kinds of value a parameter may hold; mirrors the ROS parameter types we use.
KINDS = ('double', 'integer', 'bool', 'string', 'double_array', 'string_array')


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of a node.

    :param name: dotted ROS parameter name, e.g. ``robot.radius``.
    :param default: default value (a tuple for array kinds).
    :param description: what it means, ending with its unit in brackets.
    :param kind: one of :data:`KINDS`.
    :param low: inclusive lower bound for numbers (and array elements), or None.
    :param high: inclusive upper bound, or None.
    :param choices: allowed strings for a ``string`` parameter, or None.
    :param length: required array length, or None for any length.
    :param read_only: True when the value may not change after start-up.
    """

    name: str
    default: Any
    description: str
    kind: str = 'double'
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    length: int | None = None
    read_only: bool = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f'{self.name}: unknown kind {self.kind!r}')
        problem = validate_value(self, self.default)
        if problem is not None:
            raise ValueError(f'default of {problem}')

    @property
    def range_text(self) -> str:
        """Human-readable allowed range for the README and error messages."""
        if self.choices:
            return ' / '.join(self.choices)
        if self.low is None and self.high is None:
            return ''
        low = '-inf' if self.low is None else f'{self.low:g}'
        high = 'inf' if self.high is None else f'{self.high:g}'
        return f'[{low}, {high}]'


def _number_problem(spec: ParamSpec, value: Any, what: str) -> str | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f'{what} must be a number, got {value!r}'
    if not math.isfinite(float(value)):
        return f'{what} must be finite, got {value!r}'
    if spec.low is not None and value < spec.low:
        return f'{what} = {value!r} is below the minimum {spec.low:g}'
    if spec.high is not None and value > spec.high:
        return f'{what} = {value!r} is above the maximum {spec.high:g}'
    return None


def validate_value(spec: ParamSpec, value: Any) -> str | None:
    """Check one value against its spec.

    :param spec: the parameter's spec.
    :param value: candidate value.
    :returns: None when valid, else a one-line reason naming the parameter.
    """
    name = spec.name
    if spec.kind == 'double':
        return _number_problem(spec, value, name)
    if spec.kind == 'integer':
        if isinstance(value, bool) or not isinstance(value, int):
            return f'{name} must be an integer, got {value!r}'
        return _number_problem(spec, value, name)
    if spec.kind == 'bool':
        return None if isinstance(value, bool) else f'{name} must be true or false'
    if spec.kind == 'string':
        if not isinstance(value, str):
            return f'{name} must be a string, got {value!r}'
        if spec.choices and value not in spec.choices:
            return f'{name} = {value!r} is not one of {", ".join(spec.choices)}'
        return None
    if not isinstance(value, (list, tuple)):
        return f'{name} must be a list, got {value!r}'
    if spec.length is not None and len(value) != spec.length:
        return f'{name} must have {spec.length} elements, got {len(value)}'
    for k, item in enumerate(value):
        if spec.kind == 'string_array':
            if not isinstance(item, str):
                return f'{name}[{k}] must be a string, got {item!r}'
        else:
            problem = _number_problem(spec, item, f'{name}[{k}]')
            if problem is not None:
                return problem
    return None


def defaults(table: Iterable[ParamSpec]) -> dict[str, Any]:
    """Map each parameter name of a table to its default value."""
    return {spec.name: spec.default for spec in table}


def validate_values(table: Sequence[ParamSpec], values: Mapping[str, Any]) -> dict[str, Any]:
    """Check a mapping of values against a table and fill in defaults.

    :param table: the node's parameter table.
    :param values: name -> value; unknown names are an error (a typo in a YAML file should not
        pass silently).
    :returns: a complete name -> value mapping.
    :raises ParameterError: on the first unknown name or invalid value.
    """
    by_name = {spec.name: spec for spec in table}
    unknown = sorted(set(values) - set(by_name))
    if unknown:
        raise ParameterError(f'unknown parameter(s): {", ".join(unknown)}')
    merged = defaults(table)
    for name, value in values.items():
        spec = by_name[name]
        if spec.kind == 'double' and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if spec.kind == 'double_array' and isinstance(value, (list, tuple)):
            value = tuple(float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                          for v in value)
        problem = validate_value(spec, value)
        if problem is not None:
            raise ParameterError(problem)
        merged[name] = tuple(value) if isinstance(value, list) else value
    return merged


def flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Flatten nested YAML mappings into dotted ROS parameter names."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def markdown_table(table: Sequence[ParamSpec]) -> str:
    """Render a table as Markdown rows (used to keep the README true to the code)."""
    rows = ['| name | default | range | description |', '|---|---|---|---|']
    for spec in table:
        default = spec.default
        if isinstance(default, tuple):
            default = '[' + ', '.join(f'{v:g}' if isinstance(v, float) else str(v)
                                      for v in default) + ']'
        note = ' Read-only: set at start-up.' if spec.read_only else ''
        rows.append(f'| `{spec.name}` | `{default}` | {spec.range_text} | {spec.description}'
                    f'{note} |')
    return '\n'.join(rows)
