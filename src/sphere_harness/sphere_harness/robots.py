"""The robots of the repository's ``config/`` files, read as the planner reads them."""

from __future__ import annotations

from pathlib import Path

from sphere_common.errors import ParameterError
from sphere_common.param_table import validate_values
from sphere_common.params_file import load_node_params
from sphere_common.robot import robot_from_flat, ROBOT_TABLE, RobotParams

#: The repository (this package is used from its source tree: an editable or symlink install).
ROOT = Path(__file__).resolve().parents[3]
CONFIG = ROOT / 'config'


def load_robot(name: str) -> RobotParams:
    """Robot parameters of ``config/<name>.yaml`` as the planner reads them."""
    path = CONFIG / f'{name}.yaml'
    if not path.exists():
        raise ParameterError(f'{path} not found: sphere_harness runs from the repository '
                             '(an editable or symlink install)')
    return load_robot_file(path)


def load_robot_file(path: str | Path) -> RobotParams:
    """Robot parameters of any parameter file as the planner reads them (sphere_planner)."""
    values = load_node_params(Path(path), 'sphere_planner')
    robot_values = {k: v for k, v in values.items() if k.startswith('robot.')}
    return robot_from_flat(validate_values(ROBOT_TABLE, robot_values))
