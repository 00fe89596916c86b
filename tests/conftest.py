"""Shared fixtures: repository paths and the two robots of config/."""

import pytest

from sphere_common.robot import RobotParams
from sphere_harness.robots import load_robot


@pytest.fixture(scope='session')
def paper_robot() -> RobotParams:
    return load_robot('paper')


@pytest.fixture(scope='session')
def sphere_robot() -> RobotParams:
    return load_robot('sphere')
