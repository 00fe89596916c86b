"""Motor model: rotor speeds and motor voltages from the planned K(t) (pure numpy).

Symbols: ``N`` (3, 3) rotor axes as rows n_k; ``i`` rotor axial inertia [kg m^2];
``c_u`` [N m/V], ``c_v`` [N m s]; ``K`` gyrostatic momentum [N m s] (body axes);
``Omega'`` body angular acceleration [rad/s^2].

- Rotor speeds: K = i N^T omega, so omega = N^-T K / i [rad/s] (RobotParams.rotor_speeds).
- Paper's law (Sec. 3, remark; N^-1 corrected to N^-T): u = c_u^-1 N^-T (K' + (c_v / i) K).
- Exact law (from the kinetic energy (2.4): the rotor's axial momentum is
  i (omega_k + (n_k, Omega))): u = c_u^-1 [N^-T (K' + (c_v / i) K) + i N Omega'].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sphere_common.robot import RobotParams

Vec = NDArray[np.float64]

MOTOR_LAWS = ('exact', 'paper')


def voltage_terms(robot: RobotParams, momentum: Vec, dmomentum: Vec, domega: Vec,
                  law: str = 'exact') -> tuple[Vec, Vec]:
    """Return the two parts of the motor voltage: the acceleration part and the back-EMF part.

    :returns: (a, b) with u = a + b; ``a`` holds the K' (and i N Omega') terms, ``b`` the
        (c_v / i) K term. Kept apart because they scale differently with the duration.
    """
    if law not in MOTOR_LAWS:
        raise ValueError(f'unknown motor law {law!r}; use one of {MOTOR_LAWS}')
    i = robot.rotor_inertia
    a = i * robot.rotor_speeds(dmomentum)          # N^-T K'
    if law == 'exact':
        a = a + i * domega @ robot.N.T
    b = robot.c_v * robot.rotor_speeds(momentum)   # N^-T (c_v / i) K
    return a / robot.c_u, b / robot.c_u


def voltages(robot: RobotParams, momentum: Vec, dmomentum: Vec, domega: Vec,
             law: str = 'exact') -> Vec:
    """Motor voltages u (n, 3) [V] by the chosen law."""
    a, b = voltage_terms(robot, momentum, dmomentum, domega, law)
    return a + b


def held_voltages(robot: RobotParams, w: Vec, dw: Vec) -> Vec:
    """Motor voltages (3,) [V] for rotor speeds ``w`` changing at ``dw`` while Omega' = 0.

    Both laws in rotor coordinates (K = i N^T omega): u = c_u^-1 (i omega' + c_v omega); the
    exact law's i N Omega' vanishes. The command of a ball held still (no plan to sample).
    """
    return (robot.rotor_inertia * dw + robot.c_v * w) / robot.c_u
