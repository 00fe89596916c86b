"""A study: what is drawn, how many cases, which planner settings; and one case run (pure).

A study is a YAML file (``config/studies/robustness.yaml`` is the shipped one)::

    name: robustness
    seed: 2026                # case k of the study is scenario k of this seed
    cases: 1000
    robot: ../sphere.yaml     # the planner's robot (a parameter file; relative to this file)
    robot_error:              # the true robot around it (uniform)
      inertia: 0.10           #   relative half-width of each principal moment
      mass: 0.10              #   relative half-width
      axis_angle_deg: 5.0     #   each rotor axis turned up to this
    rotors:
      servo_max: 0.05         # first-order servo time constant, 0 .. this [s]
      command_delay_max: 0.02 # [s]
    sensors:
      rate_hz: [50, 50]       # odometry and joint-states rate [Hz] (a range, or one value)
      odom_delay_max: 0.03    # [s]
      joint_states_delay_max: 0.03
      jitter_max: 0.005       # [s]
      noise_position_max: 0.001     # [m]
      noise_angle_deg_max: 0.3
    floor:
      rolling_resistance_max: 0.01  # [N m s]
      spin_resistance_max: 0.001    # [N m s]
    push:
      impulse: [0.02, 0.2]    # [N s], once, in a random direction, during the goal
    goals:
      length: [0.5, 2.0]      # [m]
      corner_share: 0.5       # paths with corners (the rest smooth); orientation uniform
    planner:                  # planner parameter settings compared on the same cases
      grid:                   #   every combination of these lists, or
        feedback.reserve: [0.2, 0.3]
      settings:               #   a list of settings (both may be given: list, then grid)
        - {}

Every section and key is optional (the defaults are those of
:class:`sphere_harness.scenarios.Ranges`, the issue-24 scenarios); an unknown key is an error
that names the known ones. Case ``k`` is :func:`sphere_harness.scenarios.generate` of the
study's robot, seed and ``k``: the same on every machine and in every worker, so a study
and a case index are all a case needs (``sphere_sweep replay``). Each (case, setting) pair
is one run, one row of the results.

:func:`run_case` runs one pair through :func:`sphere_harness.scenario_run.run_scenario` (the
planner's own goal executor against the simulator) and returns its row; a case that raises
returns a row with the error instead, so a study never dies of one case.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
import hashlib
import itertools
import json
import math
import os
from pathlib import Path
import socket
import time
import traceback
from typing import Any, Callable

import numpy as np

from sphere_common.errors import ParameterError
from sphere_common.param_table import validate_values
from sphere_common.params_file import read_yaml
from sphere_common.robot import RobotParams
from sphere_harness.robots import load_robot_file
from sphere_harness.scenarios import generate, Ranges, Scenario

#: The study file's sections and keys, each with the Ranges field it sets and a conversion.
_DEG = math.radians
SECTIONS: dict[str, dict[str, tuple[str, Callable[[Any], Any]]]] = {
    'robot_error': {'inertia': ('inertia', float), 'mass': ('mass', float),
                    'axis_angle_deg': ('axis_angle', lambda v: _DEG(float(v)))},
    'rotors': {'servo_max': ('servo', float), 'command_delay_max': ('command_delay', float)},
    'sensors': {'rate_hz': ('publish_rate', lambda v: _pair(v, 'sensors.rate_hz')),
                'odom_delay_max': ('odom_delay', float),
                'joint_states_delay_max': ('joint_states_delay', float),
                'jitter_max': ('jitter', float),
                'noise_position_max': ('noise_position', float),
                'noise_angle_deg_max': ('noise_angle', lambda v: _DEG(float(v)))},
    'floor': {'rolling_resistance_max': ('rolling_resistance', float),
              'spin_resistance_max': ('spin_resistance', float)},
    'push': {'impulse': ('push', lambda v: _pair(v, 'push.impulse'))},
    'goals': {'length': ('length', lambda v: _pair(v, 'goals.length')),
              'corner_share': ('corner_share', float)},
}
TOP_KEYS = ('name', 'seed', 'cases', 'robot', 'planner', *SECTIONS)


def _pair(value: Any, where: str) -> tuple[float, float]:
    """Return a range [low, high] (or one value: low = high)."""
    if isinstance(value, (int, float)):
        return float(value), float(value)
    if not (isinstance(value, (list, tuple)) and len(value) == 2):
        raise ParameterError(f'{where}: give [low, high] or one number, got {value!r}')
    low, high = float(value[0]), float(value[1])
    if not low <= high:
        raise ParameterError(f'{where}: low {low:g} is above high {high:g}')
    return low, high


@dataclass(frozen=True)
class Study:
    """A parsed study (see the module docstring)."""

    name: str
    seed: int
    cases: int
    robot_file: str                     #: the planner's parameter file (absolute)
    ranges: Ranges
    settings: tuple[dict[str, Any], ...]   #: planner parameter overrides, one per setting
    source: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def runs(self) -> int:
        return self.cases * len(self.settings)

    @cached_property
    def digest(self) -> str:
        """A hash of what decides the cases and settings (a study's results carry it)."""
        text = json.dumps({'seed': self.seed, 'cases': self.cases, 'robot': repr(self.robot()),
                           'ranges': repr(self.ranges), 'settings': self.settings},
                          sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def robot(self) -> RobotParams:
        """Return the planner's robot, read from its file once.

        (It travels with the study to the workers, which need not have the file.)
        """
        return self._robot

    @cached_property
    def _robot(self) -> RobotParams:
        return load_robot_file(self.robot_file)

    def scenario(self, case: int, robot: RobotParams | None = None) -> Scenario:
        """Case ``case`` of the study (the same everywhere)."""
        if not 0 <= case < self.cases:
            raise ParameterError(f'case {case} is not in the study ({self.cases} cases: '
                                 f'0 .. {self.cases - 1})')
        return generate(robot or self.robot(), self.seed, case, self.ranges)

    def label(self, setting: int) -> str:
        """Return a short text naming setting ``setting`` (its overrides, or 'defaults')."""
        values = self.settings[setting]
        return ', '.join(f'{k}={v}' for k, v in sorted(values.items())) or 'defaults'

    def pairs(self) -> list[tuple[int, int]]:
        """Every (case, setting) of the study, case by case."""
        return [(c, s) for c in range(self.cases) for s in range(len(self.settings))]


def _settings(raw: Any) -> tuple[dict[str, Any], ...]:
    from sphere_control.planner_params import PLANNER_TABLE
    known = {spec.name: spec for spec in PLANNER_TABLE}
    if raw is None:
        return ({},)
    if not isinstance(raw, dict) or set(raw) - {'grid', 'settings'}:
        raise ParameterError("planner: give 'grid' (lists to combine) and/or 'settings' "
                             '(a list of parameter maps)')
    listed = raw.get('settings') or []
    grid = raw.get('grid') or {}
    if not isinstance(listed, list) or not all(isinstance(s, dict) for s in listed):
        raise ParameterError('planner.settings: a list of parameter maps')
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        raise ParameterError('planner.grid: a map of parameter names to non-empty lists')
    combos = [dict(zip(grid, values)) for values in itertools.product(*grid.values())] \
        if grid else []
    out = []
    for setting in [*listed, *combos] or [{}]:
        unknown = sorted(set(setting) - set(known))
        if unknown:
            raise ParameterError(f'planner: unknown parameter(s) {", ".join(unknown)} '
                                 f'(see docs/parameters.md)')
        if any(name.startswith('robot.') for name in setting):
            raise ParameterError("planner: the robot comes from the study's robot file, "
                                 'not from a setting')
        validate_values([known[n] for n in setting], setting)
        out.append(dict(setting))
    return tuple(out)


def parse(raw: Any, base: Path = Path('.')) -> Study:
    """Build a study from its parsed YAML (``base``: where relative paths start)."""
    if not isinstance(raw, dict):
        raise ParameterError('a study is a YAML map (see config/studies/robustness.yaml)')
    unknown = sorted(set(raw) - set(TOP_KEYS))
    if unknown:
        raise ParameterError(f'unknown study key(s) {", ".join(unknown)}; known: '
                             f'{", ".join(TOP_KEYS)}')
    fields: dict[str, Any] = {}
    for section, keys in SECTIONS.items():
        given = raw.get(section) or {}
        if not isinstance(given, dict):
            raise ParameterError(f'{section}: a map of {", ".join(keys)}')
        for key, value in given.items():
            if key not in keys:
                raise ParameterError(f'{section}.{key} is not a study key; known: '
                                     f'{", ".join(keys)}')
            name, convert = keys[key]
            try:
                fields[name] = convert(value)
            except (TypeError, ValueError) as exc:
                raise ParameterError(f'{section}.{key}: {exc}') from None
    for name, value in fields.items():
        values = value if isinstance(value, tuple) else (value,)
        if not all(math.isfinite(v) and v >= 0.0 for v in values):
            raise ParameterError(f'{name}: must be finite and not negative, got {value!r}')
    if fields.get('corner_share', 0.0) > 1.0:
        raise ParameterError('goals.corner_share: a share, 0 .. 1')
    if fields.get('publish_rate', (50.0, 50.0))[0] <= 0.0:
        raise ParameterError('sensors.rate_hz: must be positive')
    if fields.get('length', (0.5, 2.0))[0] <= 0.0:
        raise ParameterError('goals.length: must be positive')
    try:
        seed, cases = int(raw.get('seed', 0)), int(raw.get('cases', 100))
    except (TypeError, ValueError):
        raise ParameterError('seed and cases: integers') from None
    if cases < 1:
        raise ParameterError(f'cases: at least 1, got {cases}')
    robot = Path(str(raw.get('robot', 'config/sphere.yaml')))
    robot = robot if robot.is_absolute() else (base / robot)
    if not robot.exists():
        raise ParameterError(f'robot: {robot} not found (a parameter file with a '
                             'sphere_planner section)')
    study = Study(str(raw.get('name', 'study')), seed, cases, str(robot.resolve()),
                  Ranges(**fields), _settings(raw.get('planner')), raw)
    study.robot()       # read now: an unreadable robot file fails here, not in every worker
    return study


def load(path: str | Path) -> Study:
    """Read a study file (relative paths in it start at its folder)."""
    path = Path(path)
    return parse(read_yaml(path, 'study'), path.parent)


# -- one case ---------------------------------------------------------------------------------

def describe(scenario: Scenario, nominal: RobotParams) -> dict[str, Any]:
    """Return the drawn quantities of a case, flat (one column each; what the report varies)."""
    inertia = np.array(scenario.robot.inertia) / np.array(nominal.inertia) - 1.0
    axes = [math.degrees(math.acos(min(1.0, abs(float(np.dot(a, b)) / (
        np.linalg.norm(a) * np.linalg.norm(b))))))
        for a, b in zip(scenario.robot.rotor_axes, nominal.rotor_axes)]
    return {
        'inertia_error': float(np.abs(inertia).max()),
        'mass_error': scenario.robot.mass / nominal.mass - 1.0,
        'axis_angle_deg': float(max(axes)),
        'servo_time_constant': scenario.servo_time_constant,
        'command_delay': scenario.command_delay,
        'odom_delay': scenario.odom_delay,
        'joint_states_delay': scenario.joint_states_delay,
        'delay_jitter': scenario.delay_jitter,
        'rolling_resistance': scenario.rolling_resistance,
        'spin_resistance': scenario.spin_resistance,
        'odom_noise_position': scenario.odom_noise_position,
        'odom_noise_angle_deg': math.degrees(scenario.odom_noise_angle),
        'push_impulse': float(np.hypot(*scenario.push_impulse)),
        'push_after': scenario.push_after,
        'length': scenario.length,
        'corners': scenario.corners,
        'publish_rate': scenario.publish_rate,
    }


#: The varied quantities of :func:`describe`, in the report's order.
VARIED = ('inertia_error', 'mass_error', 'axis_angle_deg', 'servo_time_constant',
          'command_delay', 'odom_delay', 'joint_states_delay', 'delay_jitter',
          'rolling_resistance', 'spin_resistance', 'odom_noise_position',
          'odom_noise_angle_deg', 'push_impulse', 'push_after', 'length', 'corners',
          'publish_rate')
#: The outcome columns of a row (NaN / '' in a row whose case raised).
OUTCOME = ('state', 'message', 'passed', 'settled', 'position_error', 'orientation_error_deg',
           'time_to_end', 'corrections', 'settle_motion', 'settle_rotation_deg', 'saturated',
           'voltage_saturated', 'estimated_time_constant', 'estimated_delay',
           'estimated_m_r2', 'rotor_momentum', 'cpu_planning', 'cpu_ticks', 'cpu_simulation',
           'cpu_estimation', 'cpu_total')


def row_head(study: Study, case: int, setting: int, error: str = '') -> dict[str, Any]:
    """Return the columns that name a run (and its error, if it has one)."""
    label = study.label(setting) if 0 <= setting < len(study.settings) else ''
    return {'case': case, 'setting': setting, 'setting_label': label, 'seed': study.seed,
            'digest': study.digest, 'error': error, 'worker': ''}


def run_case(study: Study, case: int, setting: int,
             observer: Callable[[str, float, Any], None] | None = None) -> dict[str, Any]:
    """Run (case, setting) of ``study`` and return its row (an error row if it raised)."""
    from sphere_harness.scenario_run import run_scenario
    started = time.perf_counter()
    row = row_head(study, case, setting)
    row['worker'] = f'{socket.gethostname()}:{os.getpid()}'
    try:
        nominal = study.robot()
        scenario = study.scenario(case, nominal)
        row.update(describe(scenario, nominal))
        result = run_scenario(scenario, nominal, study.settings[setting], observer=observer)
        full = result.row()
        row.update({k: full[k] for k in OUTCOME})
    except Exception as exc:      # a case that raises is a row, not a dead study
        text = ''.join(traceback.format_exception_only(type(exc), exc)).strip()
        where = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        row['error'] = text + (f' ({Path(where.filename).name}:{where.lineno})' if where else '')
        row['state'] = 'error'
    row['wall'] = time.perf_counter() - started
    return row
