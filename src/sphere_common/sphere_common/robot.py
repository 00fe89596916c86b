"""Physical parameters of the ball with three rotors (pure, numpy only).

Symbols follow docs/model.md and Borisov, Kilin, Mamaev (2012), Sec. 2:

- ``R`` ball radius [m]; ``m`` total mass of shell and rotors [kg]; ``D = m R^2`` [kg m^2].
- ``I = diag(I1, I2, I3)`` central inertia of the whole system in its principal body axes
  [kg m^2].
- ``i`` axial inertia of each rotor [kg m^2]; ``N`` the 3x3 matrix whose ROWS are the unit rotor
  axes ``n_k`` in body axes, so the gyrostatic momentum is ``K = i N^T omega``.
- Motor model ``i omega_k' = c_u u_k - c_v omega_k``: ``c_u`` [N m / V], ``c_v`` [N m s].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.errors import ParameterError
from sphere_common.param_table import ParamSpec, validate_values

Vec = NDArray[np.float64]

#: Smallest |det N| accepted: unit axes closer to coplanar than this make N^-T ill-conditioned.
MIN_AXES_DET = 0.05
#: Tolerance on the length of a rotor axis as written in a file; the axis is then normalised.
AXIS_NORM_TOL = 1e-4

ROBOT_TABLE: tuple[ParamSpec, ...] = (
    ParamSpec('robot.radius', 0.15, 'ball radius R [m]', low=1e-6, read_only=True),
    ParamSpec('robot.mass', 3.0, 'total mass m of shell and rotors [kg]', low=1e-9,
              read_only=True),
    ParamSpec('robot.inertia', (0.0135, 0.02025, 0.027),
              'principal central inertia I1, I2, I3 of the whole system [kg m^2]',
              kind='double_array', low=1e-12, length=3, read_only=True),
    ParamSpec('robot.rotor_inertia', 5.7e-4, 'axial inertia i of each rotor [kg m^2]',
              low=1e-12, read_only=True),
    ParamSpec('robot.rotor_axes', (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
              'rotor axes n_1, n_2, n_3 in body axes, row by row (unit, non-coplanar) [1]',
              kind='double_array', low=-1.0, high=1.0, length=9, read_only=True),
    ParamSpec('robot.rotor_speed_limit', 550.0, 'largest rotor speed |omega_k| [rad/s]',
              low=1e-9, read_only=True),
    ParamSpec('robot.voltage_limit', 24.0, 'largest motor voltage |u_k| [V]', low=1e-9,
              read_only=True),
    ParamSpec('robot.c_u', 0.025, 'motor torque per volt c_u [N m/V]', low=1e-12,
              read_only=True),
    ParamSpec('robot.c_v', 7e-4, 'motor back-EMF and viscous coefficient c_v [N m s]',
              low=0.0, read_only=True),
    ParamSpec('robot.speed_limit', 0.0,
              'largest speed of the ball centre, 0 for none [m/s]', low=0.0, read_only=True),
)


@dataclass(frozen=True)
class RobotParams:
    """Validated physical parameters (SI units, see module docstring for the symbols).

    :param radius: R [m].
    :param mass: m [kg].
    :param inertia: (I1, I2, I3) [kg m^2].
    :param rotor_inertia: i [kg m^2].
    :param rotor_axes: N, rows n_k [1]; normalised on construction.
    :param rotor_speed_limit: [rad/s].
    :param voltage_limit: [V].
    :param c_u: [N m/V].
    :param c_v: [N m s].
    :param speed_limit: ball centre speed limit, 0 for none [m/s].
    """

    radius: float
    mass: float
    inertia: tuple[float, float, float]
    rotor_inertia: float
    rotor_axes: tuple[tuple[float, float, float], ...] = field(
        default=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))
    rotor_speed_limit: float = 550.0
    voltage_limit: float = 24.0
    c_u: float = 0.025
    c_v: float = 7e-4
    speed_limit: float = 0.0

    def __post_init__(self) -> None:
        for name in ('radius', 'mass', 'rotor_inertia', 'rotor_speed_limit', 'voltage_limit',
                     'c_u'):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise ParameterError(f'robot.{name} must be positive and finite, got {value!r}')
        for name in ('c_v', 'speed_limit'):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0.0:
                raise ParameterError(f'robot.{name} must be >= 0 and finite, got {value!r}')
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape != (3,) or not np.all(np.isfinite(inertia)) or np.any(inertia <= 0):
            raise ParameterError(f'robot.inertia must be three positive moments, got '
                                 f'{self.inertia!r}')
        i1, i2, i3 = inertia
        scale = 1e-12 * float(inertia.max())
        for a, b, c, label in ((i1, i2, i3, 'I1 + I2 >= I3'), (i2, i3, i1, 'I2 + I3 >= I1'),
                               (i3, i1, i2, 'I3 + I1 >= I2')):
            if a + b < c - scale:
                raise ParameterError(f'robot.inertia {tuple(inertia)} violates the triangle '
                                     f'inequality {label} (no rigid body has these moments)')
        axes = np.asarray(self.rotor_axes, dtype=float)
        if axes.shape != (3, 3) or not np.all(np.isfinite(axes)):
            raise ParameterError('robot.rotor_axes must be three finite 3-vectors')
        norms = np.linalg.norm(axes, axis=1)
        for k, norm in enumerate(norms):
            if abs(norm - 1.0) > AXIS_NORM_TOL:
                raise ParameterError(f'robot.rotor_axes: axis n_{k + 1} = {axes[k].tolist()} has '
                                     f'length {norm:.6g}, not 1 (tolerance {AXIS_NORM_TOL:g})')
        axes = axes / norms[:, None]
        det = float(np.linalg.det(axes))
        if abs(det) < MIN_AXES_DET:
            raise ParameterError(f'robot.rotor_axes are (nearly) coplanar: |det N| = '
                                 f'{abs(det):.3g} < {MIN_AXES_DET:g}')
        shell = np.diag(inertia) - self.rotor_inertia * axes.T @ axes
        if np.linalg.eigvalsh(shell).min() <= 0.0:
            raise ParameterError('robot.rotor_inertia too large: I - i N^T N is not positive '
                                 'definite (the shell would have no inertia left)')
        object.__setattr__(self, 'inertia', tuple(float(v) for v in inertia))
        object.__setattr__(self, 'rotor_axes', tuple(tuple(float(v) for v in row)
                                                     for row in axes))

    # (the matrices are computed once per robot: the closed loop needs them every command;
    # read-only, as the robot is)
    @property
    def D(self) -> float:  # noqa: N802 - the paper's symbol
        """D = m R^2 [kg m^2]."""
        return self.mass * self.radius ** 2

    @cached_property
    def I(self) -> Vec:  # noqa: N802,E743 - the paper's symbol
        """Principal central inertia as a diagonal matrix [kg m^2]."""
        return _read_only(np.diag(np.asarray(self.inertia, dtype=float)))

    @cached_property
    def N(self) -> Vec:  # noqa: N802 - the paper's symbol
        """Rotor axis matrix, rows n_k [1]."""
        return _read_only(np.asarray(self.rotor_axes, dtype=float))

    @cached_property
    def _speeds_of_momentum(self) -> Vec:
        """(i N^T)^-1 = N^-T / i, the map from K to rotor speeds."""
        return _read_only(np.linalg.inv(self.N.T) / self.rotor_inertia)

    def momentum(self, rotor_speeds: ArrayLike) -> Vec:
        """Return the gyrostatic momentum K = i N^T omega [kg m^2/s] in body axes.

        :param rotor_speeds: omega, the rotor speeds relative to the shell [rad/s], shape (3,)
            or (n, 3) (then K is (n, 3)).
        """
        return self.rotor_inertia * (np.asarray(rotor_speeds, dtype=float) @ self.N)

    def rotor_speeds(self, momentum: ArrayLike) -> Vec:
        """Return the rotor speeds omega = N^-T K / i [rad/s] that give K, (3,) or (n, 3)."""
        return np.asarray(momentum, dtype=float) @ self._speeds_of_momentum.T

    def to_flat(self) -> dict[str, Any]:
        """Dotted ROS parameter names -> values (the inverse of :func:`robot_from_flat`)."""
        return {
            'robot.radius': self.radius, 'robot.mass': self.mass,
            'robot.inertia': tuple(self.inertia), 'robot.rotor_inertia': self.rotor_inertia,
            'robot.rotor_axes': tuple(v for row in self.rotor_axes for v in row),
            'robot.rotor_speed_limit': self.rotor_speed_limit,
            'robot.voltage_limit': self.voltage_limit, 'robot.c_u': self.c_u,
            'robot.c_v': self.c_v, 'robot.speed_limit': self.speed_limit,
        }

    def replace(self, **changes: Any) -> 'RobotParams':
        """Return a copy with some fields changed (validated again)."""
        values = {name: getattr(self, name) for name in self.__dataclass_fields__}
        values.update(changes)
        return RobotParams(**values)


def _read_only(a: Vec) -> Vec:
    a.setflags(write=False)
    return a


def robot_from_flat(values: Mapping[str, Any]) -> RobotParams:
    """Build :class:`RobotParams` from dotted ``robot.*`` parameters.

    :param values: mapping that may hold other parameters too; missing robot parameters take
        the table defaults.
    :raises ParameterError: on an invalid value, with the parameter's name.
    """
    robot_values = {k: v for k, v in values.items() if k.startswith('robot.')}
    merged = validate_values(ROBOT_TABLE, robot_values)
    axes = merged['robot.rotor_axes']
    return RobotParams(
        radius=merged['robot.radius'], mass=merged['robot.mass'],
        inertia=tuple(merged['robot.inertia']),
        rotor_inertia=merged['robot.rotor_inertia'],
        rotor_axes=(tuple(axes[0:3]), tuple(axes[3:6]), tuple(axes[6:9])),
        rotor_speed_limit=merged['robot.rotor_speed_limit'],
        voltage_limit=merged['robot.voltage_limit'], c_u=merged['robot.c_u'],
        c_v=merged['robot.c_v'], speed_limit=merged['robot.speed_limit'])
