"""Read ROS 2 parameter YAML files without ROS (for the offline tools and the tests).

A ROS parameter file maps node-name patterns to ``{ros__parameters: {...}}``. This module
reads the sections that apply to one node the way ``rcl`` does for the patterns we use:
``/**`` (every node), ``/**/NAME`` (the node in any namespace), ``NAME`` and ``/NAME``;
later, more specific sections override earlier ones.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import yaml

from sphere_common.errors import ParameterError
from sphere_common.param_table import flatten, ParamSpec, validate_values

WILDCARD = '/**'


def read_yaml(path: str | Path, what: str) -> Any:
    """Return the YAML document in ``path``.

    :param what: what the file is, for the messages ("parameter file", "study").
    :raises ParameterError: when the file cannot be read or is not YAML.
    """
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ParameterError(f'cannot read {what} {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        raise ParameterError(f'{what} {path} is not valid YAML: {exc}') from None


def read_sections(path: str | Path) -> dict[str, dict[str, Any]]:
    """Return pattern -> flat parameters for every section of a parameter file.

    :raises ParameterError: when the file is missing, not YAML or not in ``ros__parameters``
        form.
    """
    path = Path(path)
    tree = read_yaml(path, 'parameter file')
    if not isinstance(tree, dict):
        raise ParameterError(f'{path}: expected a mapping of node names to ros__parameters')
    sections: dict[str, dict[str, Any]] = {}
    for pattern, body in tree.items():
        if not isinstance(body, dict) or set(body) != {'ros__parameters'}:
            raise ParameterError(f'{path}: section {pattern!r} must hold only ros__parameters')
        params = body['ros__parameters']
        if not isinstance(params, dict):
            raise ParameterError(f'{path}: {pattern}.ros__parameters must be a mapping')
        sections[str(pattern)] = flatten(params)
    return sections


def section_applies(pattern: str, node_name: str) -> bool:
    """Return True when a section pattern selects the node ``node_name`` (in any namespace)."""
    return pattern in (WILDCARD, f'/**/{node_name}', node_name, f'/{node_name}')


def load_node_params(path: str | Path, node_name: str) -> dict[str, Any]:
    """Merge the sections of a parameter file that apply to ``node_name``.

    :param path: YAML file in ``ros__parameters`` form.
    :param node_name: bare node name, e.g. ``sphere_planner``.
    :returns: flat dotted name -> value; wildcard sections first, specific ones override.
    """
    sections = read_sections(path)
    merged: dict[str, Any] = {}
    ordered = sorted(sections.items(), key=lambda item: item[0] != WILDCARD)
    for pattern, params in ordered:
        if section_applies(pattern, node_name):
            merged.update(params)
    return merged


def load_table_values(path: str | Path, node_name: str, table: Sequence[ParamSpec]) -> dict:
    """Return the node's validated parameters from a file, as the node would get them.

    Keys of other nodes (in ``/**``) are left out, as ROS leaves undeclared overrides unused;
    the test of config/ checks that every key belongs to some node's table.
    """
    names = {spec.name for spec in table}
    values = {k: v for k, v in load_node_params(path, node_name).items() if k in names}
    return validate_values(table, values)
