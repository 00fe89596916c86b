"""Shared fixtures: repository paths and the two robots of config/."""

from pathlib import Path

import pytest

from sphere_common.param_table import validate_values
from sphere_common.params_file import load_node_params
from sphere_common.robot import robot_from_flat, ROBOT_TABLE, RobotParams

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / 'config'


def load_robot(name: str) -> RobotParams:
    """Robot parameters of config/<name>.yaml as the planner reads them."""
    values = load_node_params(CONFIG / f'{name}.yaml', 'sphere_planner')
    robot_values = {k: v for k, v in values.items() if k.startswith('robot.')}
    return robot_from_flat(validate_values(ROBOT_TABLE, robot_values))


@pytest.fixture(scope='session')
def paper_robot() -> RobotParams:
    return load_robot('paper')


@pytest.fixture(scope='session')
def sphere_robot() -> RobotParams:
    return load_robot('sphere')
