"""Equations of motion of the ball with three rotors rolling without slip (pure numpy).

Borisov, Kilin, Mamaev (2012), (2.6) in its corrected form and (2.7); see docs/model.md.
Written from the equations, independently of the planner's control law.

State vector ``y`` (15 entries, SI units):

- ``y[0:2]`` contact point (x, y) in the fixed frame [m] (= the centre's horizontal position);
- ``y[2:6]`` unit quaternion (w, x, y, z), body -> fixed (its matrix is Rq = Q^T);
- ``y[6:9]`` body angular velocity Omega [rad/s];
- ``y[9:12]`` rotor angles relative to the shell [rad];
- ``y[12:15]`` rotor speeds omega relative to the shell [rad/s].

Equations (body axes, gamma = Rq^T z, A(gamma) = I + D (E - gamma gamma^T)):

- (2.6): A(gamma) Omega' = (I Omega + K) x Omega - K' + T_ext, K = i N^T omega.
- Voltage input (exact rotor equation): i (omega_k' + (n_k, Omega')) = c_u u_k - c_v omega_k
  - b omega_k, so (A - i N^T N) Omega' = (I Omega + K) x Omega - N^T (c_u u - (c_v + b) omega)
  + T_ext.
- (2.7): Rq' = Rq [Omega]x (alpha' = alpha x Omega, ...), x' = R (beta, Omega),
  y' = -R (alpha, Omega), where alpha, beta are the first two rows of Rq.
- T_ext: rolling resistance -c_roll (Omega - Omega_gamma gamma) and spin resistance
  -c_spin Omega_gamma gamma [N m], torques of the floor about the contact point.

The quaternion enters the right-hand side normalised, so its norm drifts without affecting the
rotation; outputs are normalised (the direction of q is what the equations integrate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sphere_common.errors import SimulationError
from sphere_common.robot import RobotParams

Vec = NDArray[np.float64]

STATE_SIZE = 15
INPUT_MODES = ('speed', 'servo', 'voltage')


@dataclass(frozen=True)
class Floor:
    """Dissipation, all zero by default.

    :param rolling_resistance: c_roll, torque per horizontal angular velocity [N m s].
    :param spin_resistance: c_spin, torque per vertical angular velocity [N m s].
    :param bearing_friction: b, rotor bearing viscous friction [N m s] (voltage input only: with
        prescribed speeds the rotor servo overcomes it).
    """

    rolling_resistance: float = 0.0
    spin_resistance: float = 0.0
    bearing_friction: float = 0.0

    def __post_init__(self) -> None:
        for name in ('rolling_resistance', 'spin_resistance', 'bearing_friction'):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise SimulationError(f'{name} must be >= 0, got {value!r}')


def rotation(q: Vec) -> Vec:
    """Rotation matrix Rq (body -> fixed) of a (not necessarily unit) quaternion."""
    w, x, y, z = q / np.sqrt(q @ q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def contact_matrix(robot: RobotParams, gamma: Vec) -> Vec:
    """A(gamma) = I + D (E - gamma gamma^T)."""
    return robot.I + robot.D * (np.eye(3) - np.outer(gamma, gamma))


def floor_torque(floor: Floor, omega: Vec, gamma: Vec) -> Vec:
    """Torque of the floor about the contact point, in body axes [N m]."""
    spin = omega @ gamma
    return -floor.rolling_resistance * (omega - spin * gamma) \
        - floor.spin_resistance * spin * gamma


def kinematics(robot: RobotParams, y: Vec) -> tuple[Vec, Vec]:
    """(2.7): derivatives of the contact point and of the quaternion."""
    q = y[2:6]
    om = y[6:9]
    rq = rotation(q)
    om_fixed = rq @ om
    dxy = robot.radius * np.array([om_fixed[1], -om_fixed[0]])
    w, x, yy, z = q
    a, b, c = om
    dq = 0.5 * np.array([-x * a - yy * b - z * c, w * a + yy * c - z * b,
                         w * b + z * a - x * c, w * c + x * b - yy * a])
    return dxy, dq


def rhs_speed(robot: RobotParams, floor: Floor, y: Vec, omega_r: Vec, domega_r: Vec) -> Vec:
    """dy/dt with the rotor speeds and their derivatives given (speed and servo inputs)."""
    om = y[6:9]
    gamma = rotation(y[2:6])[2]
    k = robot.rotor_inertia * robot.N.T @ omega_r
    dk = robot.rotor_inertia * robot.N.T @ domega_r
    rhs = np.cross(robot.I @ om + k, om) - dk + floor_torque(floor, om, gamma)
    dom = np.linalg.solve(contact_matrix(robot, gamma), rhs)
    dxy, dq = kinematics(robot, y)
    return np.concatenate([dxy, dq, dom, omega_r, domega_r])


def rhs_voltage(robot: RobotParams, floor: Floor, y: Vec, u: Vec) -> Vec:
    """dy/dt with motor voltages u [V] (ball and rotors integrated together)."""
    om = y[6:9]
    w_r = y[12:15]
    gamma = rotation(y[2:6])[2]
    n = robot.N
    i = robot.rotor_inertia
    k = i * n.T @ w_r
    torque = robot.c_u * u - (robot.c_v + floor.bearing_friction) * w_r
    lhs = contact_matrix(robot, gamma) - i * n.T @ n
    rhs = np.cross(robot.I @ om + k, om) - n.T @ torque + floor_torque(floor, om, gamma)
    dom = np.linalg.solve(lhs, rhs)
    dw = torque / i - n @ dom
    dxy, dq = kinematics(robot, y)
    return np.concatenate([dxy, dq, dom, w_r, dw])


def momentum_fixed(robot: RobotParams, y: Vec) -> Vec:
    """Momentum about the contact point M = A(gamma) Omega + K in fixed axes (2.9), (2.10)."""
    rq = rotation(y[2:6])
    gamma = rq[2]
    m_body = contact_matrix(robot, gamma) @ y[6:9] + robot.rotor_inertia * robot.N.T @ y[12:15]
    return rq @ m_body


def energy(robot: RobotParams, y: Vec) -> float:
    """(1/2)(Omega, A(gamma) Omega): conserved at constant rotor speeds (corrected remark)."""
    gamma = rotation(y[2:6])[2]
    om = y[6:9]
    return 0.5 * float(om @ contact_matrix(robot, gamma) @ om)


def slip(robot: RobotParams, y: Vec, dxy: Vec) -> float:
    """No-slip residual |V + Omega x r| [m/s] (2.1), V the centre's velocity in body axes."""
    rq = rotation(y[2:6])
    v_body = rq.T @ np.array([dxy[0], dxy[1], 0.0])
    r = -robot.radius * rq[2]
    return float(np.linalg.norm(v_body + np.cross(y[6:9], r)))


def push_jump(robot: RobotParams, y: Vec, impulse: Vec) -> Vec:
    """State just after a horizontal impulse J [N s] (fixed frame) applied at the centre.

    The momentum about the contact point jumps by (R z) x J; the rotors keep their speeds, so
    Omega jumps by A(gamma)^-1 times that change (in body axes).
    """
    rq = rotation(y[2:6])
    dm_fixed = np.cross(np.array([0.0, 0.0, robot.radius]),
                        np.array([impulse[0], impulse[1], 0.0]))
    out = y.copy()
    out[6:9] = y[6:9] + np.linalg.solve(contact_matrix(robot, rq[2]), rq.T @ dm_fixed)
    return out


def rest_state(x: float = 0.0, y: float = 0.0,
               quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)) -> Vec:
    """A state at rest (rotors at rest) at (x, y) with orientation ``quat``."""
    out = np.zeros(STATE_SIZE)
    out[0], out[1] = x, y
    out[2:6] = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return out
