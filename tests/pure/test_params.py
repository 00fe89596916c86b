"""Parameter tables, robot validation and the config files."""

from pathlib import Path

import numpy as np
import pytest

from sphere_common.errors import ParameterError
from sphere_common.param_table import validate_values
from sphere_common.params_file import load_node_params, read_sections, section_applies
from sphere_common.robot import robot_from_flat, RobotParams
from sphere_control.planner_params import check_planner, PLANNER_TABLE
from sphere_log.log_params import RECORDER_TABLE, REPLAY_TABLE
from sphere_sim.sim_params import check_sim, SIM_TABLE
from sphere_viz.viz_params import BRIDGE_TABLE

CONFIG = Path(__file__).resolve().parents[2] / 'config'
TABLES = {'sphere_planner': (PLANNER_TABLE, check_planner), 'sphere_sim': (SIM_TABLE, check_sim),
          'sphere_recorder': (RECORDER_TABLE, None), 'sphere_replay': (REPLAY_TABLE, None),
          'sphere_bridge': (BRIDGE_TABLE, None)}
GOOD = {'radius': 0.15, 'mass': 3.0, 'inertia': (0.0135, 0.02025, 0.027), 'rotor_inertia': 5.7e-4}


@pytest.mark.parametrize('path', sorted(CONFIG.glob('*.yaml')), ids=lambda p: p.name)
def test_config_files_match_tables(path):
    """Every key of every config file belongs to a node's table; each node's keys validate."""
    sections = read_sections(path)
    known = {spec.name for table, _ in TABLES.values() for spec in table}
    for pattern, params in sections.items():
        assert any(section_applies(pattern, node) for node in TABLES), pattern
        assert not set(params) - known, set(params) - known
    for node, (table, check) in TABLES.items():
        names = {spec.name for spec in table}
        values = {k: v for k, v in load_node_params(path, node).items() if k in names}
        merged = validate_values(table, values)
        if check is not None:
            check(merged)
    for pattern, params in sections.items():
        if pattern != '/**':
            node = pattern.rsplit('/', 1)[-1]
            names = {spec.name for spec in TABLES[node][0]}
            assert not set(params) - names, f'{pattern}: {set(params) - names}'


def test_specific_section_overrides_wildcard():
    """A /**/sphere_sim section overrides /** for the simulator only (the 'true' robot)."""
    base = load_node_params(CONFIG / 'sphere.yaml', 'sphere_sim')
    truth = load_node_params(CONFIG / 'truth_heavier.yaml', 'sphere_sim')
    assert truth['robot.mass'] == pytest.approx(1.1 * base['robot.mass'])
    assert load_node_params(CONFIG / 'truth_heavier.yaml', 'sphere_planner') == {}


@pytest.mark.parametrize('change, words', [
    ({'radius': 0.0}, 'robot.radius must be positive'),
    ({'mass': -1.0}, 'robot.mass must be positive'),
    ({'inertia': (1.0, 1.0, 3.0)}, 'triangle inequality'),
    ({'inertia': (1.0, -1.0, 1.0)}, 'three positive moments'),
    ({'rotor_axes': ((1, 0, 0), (0, 1, 0), (0.7, 0.7, 0))}, 'not 1'),
    ({'rotor_axes': ((1, 0, 0), (0, 1, 0), (np.sqrt(0.5), np.sqrt(0.5), 0))}, 'coplanar'),
    ({'rotor_speed_limit': 0.0}, 'rotor_speed_limit must be positive'),
    ({'rotor_inertia': 1.0}, 'I - i N^T N'),
    ({'c_v': float('nan')}, 'c_v must be >= 0'),
])
def test_robot_validation_messages(change, words):
    """Invalid physical parameters are rejected with a message that names the problem."""
    with pytest.raises(ParameterError, match=words.replace('^', r'\^')):
        RobotParams(**{**GOOD, **change})


def test_robot_flat_round_trip():
    """robot_from_flat(to_flat(p)) == p, and rotor axes are normalised."""
    axes = ((1.0, 0.0, 0.0), (0.6, 0.8, 0.0), (0.0, 0.0, 1.00001))
    robot = RobotParams(**GOOD, rotor_axes=axes)
    assert np.allclose(np.linalg.norm(robot.N, axis=1), 1.0, atol=1e-15)
    assert robot_from_flat(robot.to_flat()) == robot


def test_unknown_and_bad_values_rejected():
    """Typos and out-of-range values in a parameter set raise with the parameter's name."""
    with pytest.raises(ParameterError, match='unknown parameter'):
        validate_values(PLANNER_TABLE, {'robot.radiuss': 1.0})
    with pytest.raises(ParameterError, match='command_rate_hz'):
        validate_values(PLANNER_TABLE, {'command_rate_hz': 0.0})
    with pytest.raises(ParameterError, match='ball_curve'):
        validate_values(PLANNER_TABLE, {'ball_curve': 'spiral'})
    with pytest.raises(ParameterError, match='pushes'):
        check_sim(validate_values(SIM_TABLE, {'pushes': [1.0, 2.0]}))
