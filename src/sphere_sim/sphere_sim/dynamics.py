"""Equations of motion of the ball with three rotors rolling without slip: the one statement.

Borisov, Kilin, Mamaev (2012), (2.6) in its corrected form and (2.7); see docs/model.md.
Written from the equations, independently of the planner's control law. The right-hand side is
:func:`rhs_kernel`, compiled by numba; every integrator calls it (scipy's DOP853 and the Python
RK4 through :meth:`sphere_sim.integrators.Model.rhs`, the compiled Dormand-Prince and RK4 of
:mod:`sphere_sim.compiled` directly), and the helpers below (A(gamma), kinematics, momentum,
energy, pushes) use its pieces.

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

Input modes: ``speed`` (rotor speeds and their derivatives prescribed), ``servo`` (rotor speed
setpoints followed by a first-order servo of time constant tau: omega' = (setpoint - omega) /
tau) and ``voltage`` (motor voltages, the exact rotor equation).

The quaternion enters the right-hand side normalised, so its norm drifts without affecting the
rotation; outputs are normalised (the direction of q is what the equations integrate).
"""

from __future__ import annotations

from dataclasses import dataclass

from numba import njit
import numpy as np
from numpy.typing import NDArray

from sphere_common.errors import SimulationError
from sphere_common.robot import RobotParams
from sphere_common.rotations import quat_to_matrix

Vec = NDArray[np.float64]

# -- state slots ---------------------------------------------------------------------------
STATE_SIZE = 15
XY = slice(0, 2)                #: contact point (x, y) [m]
QUAT = slice(2, 6)              #: quaternion (w, x, y, z), body -> fixed
OMEGA = slice(6, 9)             #: body angular velocity [rad/s]
ROTOR_ANGLE = slice(9, 12)      #: rotor angles relative to the shell [rad]
ROTOR_SPEED = slice(12, 15)     #: rotor speeds relative to the shell [rad/s]
S_Q, S_OMEGA, S_ANGLE, S_SPEED = 2, 6, 9, 12    # first index of each (for the kernels)

# -- parameter slots (pack) ------------------------------------------------------------------
P_INERTIA = 0                   #: I1, I2, I3
P_D = 3                         #: D = m R^2
P_RADIUS = 4                    #: R
P_AXES = 5                      #: N row by row (n_1, n_2, n_3), 9 entries
P_ROTOR_INERTIA = 14            #: i
P_C_U = 15                      #: c_u
P_DAMPING = 16                  #: c_v + b (back-EMF and bearing friction)
P_ROLL = 17                     #: c_roll
P_SPIN = 18                     #: c_spin
P_TAU = 19                      #: servo time constant
P_FAULT = 20                    #: fault kind of each rotor (FAULT_*), 3 entries
P_FREE_FRICTION = 23            #: a free-running rotor's friction [N m s], 3 entries
P_SIZE = 26

# -- rotor faults (sphere_sim.faults) ---------------------------------------------------------
#: healthy: the rotor does what the input mode says; stuck: its speed relative to the shell
#: is held (omega_k' = 0, whatever the command); free: no motor torque, only its friction
#: (i (omega_k' + (n_k, Omega')) = -b_k omega_k)
FAULT_NONE, FAULT_STUCK, FAULT_FREE = 0, 1, 2

# -- input modes -------------------------------------------------------------------------------
MODE_SPEED, MODE_VOLTAGE, MODE_SERVO = 0, 1, 2
INPUT_MODES = ('speed', 'servo', 'voltage')
#: Default time constant of the rotors' first-order speed servo [s] (mode 'servo'), the one
#: default of the simulator's model, its real-time settings and its node parameter.
SERVO_TIME_CONSTANT = 0.02
MODE_CODES = {'speed': MODE_SPEED, 'voltage': MODE_VOLTAGE, 'servo': MODE_SERVO}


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


def pack(robot: RobotParams, floor: Floor = Floor(), servo_tau: float = SERVO_TIME_CONSTANT,
         faults: tuple[tuple[int, float], ...] = ()) -> Vec:
    """Return the parameter vector of the kernels (slots ``P_*``).

    ``faults``: (kind, friction) of each rotor (``FAULT_*``; the friction of a free-running
    one), or empty: all healthy.
    """
    p = np.empty(P_SIZE)
    p[P_INERTIA:P_INERTIA + 3] = robot.inertia
    p[P_D] = robot.D
    p[P_RADIUS] = robot.radius
    p[P_AXES:P_AXES + 9] = np.asarray(robot.N, dtype=float).ravel()
    p[P_ROTOR_INERTIA] = robot.rotor_inertia
    p[P_C_U] = robot.c_u
    p[P_DAMPING] = robot.c_v + floor.bearing_friction
    p[P_ROLL] = floor.rolling_resistance
    p[P_SPIN] = floor.spin_resistance
    p[P_TAU] = servo_tau
    p[P_FAULT:P_FAULT + 3] = FAULT_NONE
    p[P_FREE_FRICTION:P_FREE_FRICTION + 3] = 0.0
    for k, (kind, friction) in enumerate(faults):
        p[P_FAULT + k] = kind
        p[P_FREE_FRICTION + k] = friction
    return p


@njit(cache=True)
def _contact(p, g0, g1, g2, a):
    """Return a = A(gamma) = I + D (E - gamma gamma^T).

    For the helpers below; the kernel has the same entries as scalars.
    """
    d = p[P_D]
    a[0, 0] = p[P_INERTIA] + d * (1 - g0 * g0)
    a[1, 1] = p[P_INERTIA + 1] + d * (1 - g1 * g1)
    a[2, 2] = p[P_INERTIA + 2] + d * (1 - g2 * g2)
    a[0, 1] = a[1, 0] = -d * g0 * g1
    a[0, 2] = a[2, 0] = -d * g0 * g2
    a[1, 2] = a[2, 1] = -d * g1 * g2


@njit(cache=True, inline='always')
def _rotor(y, p, mode, k, u, v):
    """Rotor k's (speed, rate, torque-driven flag) at this instant.

    The rate is its acceleration when prescribed (speed and servo input, stuck) and the torque
    on it [N m] when torque-driven (flag 1.0: voltage input, free-running).
    """
    kind = p[P_FAULT + k]
    w = y[S_SPEED + k]
    if kind == FAULT_STUCK:
        return w, 0.0, 0.0
    if kind == FAULT_FREE:
        return w, -p[P_FREE_FRICTION + k] * w, 1.0
    if mode == MODE_SPEED:
        return u, v, 0.0
    if mode == MODE_SERVO:
        return w, (u - w) / p[P_TAU], 0.0
    return w, p[P_C_U] * u - p[P_DAMPING] * w, 1.0


@njit(cache=True, inline='always')
def rhs_core(y, p, mode, u0, u1, u2, v0, v1, v2, out):
    """dy/dt of the 15-entry state into ``out``: (2.6) (or its voltage form) and (2.7).

    The input at this instant, as scalars: ``MODE_SPEED``: (u0, u1, u2) rotor speeds and
    (v0, v1, v2) their derivatives; ``MODE_SERVO``: u the speed setpoints (omega' =
    (u - omega) / tau); ``MODE_VOLTAGE``: u the motor voltages (v unused). No allocation: the
    integrators call this in their inner loop.
    """
    qw, qx, qy, qz = y[S_Q], y[S_Q + 1], y[S_Q + 2], y[S_Q + 3]
    qn = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    w0, x0, y0, z0 = qw / qn, qx / qn, qy / qn, qz / qn
    # rows of Rq (body -> fixed): alpha, beta, gamma
    r00 = 1 - 2 * (y0 * y0 + z0 * z0)
    r01 = 2 * (x0 * y0 - w0 * z0)
    r02 = 2 * (x0 * z0 + w0 * y0)
    r10 = 2 * (x0 * y0 + w0 * z0)
    r11 = 1 - 2 * (x0 * x0 + z0 * z0)
    r12 = 2 * (y0 * z0 - w0 * x0)
    g0 = 2 * (x0 * z0 - w0 * y0)
    g1 = 2 * (y0 * z0 + w0 * x0)
    g2 = 1 - 2 * (x0 * x0 + y0 * y0)
    o0, o1, o2 = y[S_OMEGA], y[S_OMEGA + 1], y[S_OMEGA + 2]
    ri = p[P_ROTOR_INERTIA]
    n0, n1, n2 = p[P_AXES], p[P_AXES + 1], p[P_AXES + 2]          # n_1
    n3, n4, n5 = p[P_AXES + 3], p[P_AXES + 4], p[P_AXES + 5]      # n_2
    n6, n7, n8 = p[P_AXES + 6], p[P_AXES + 7], p[P_AXES + 8]      # n_3
    # each rotor's speed wr, and its acceleration (prescribed: speed, servo, stuck; t = 0) or
    # the torque on it (voltage, free-running; t = 1) dr
    wr0, dr0, t0 = _rotor(y, p, mode, 0, u0, v0)
    wr1, dr1, t1 = _rotor(y, p, mode, 1, u1, v1)
    wr2, dr2, t2 = _rotor(y, p, mode, 2, u2, v2)
    # K = i N^T omega (N rows are the axes); K' = i N^T omega' for the prescribed rotors,
    # N^T tau for the torque-driven ones (their rotor equation enters A below)
    k0 = ri * (n0 * wr0 + n3 * wr1 + n6 * wr2)
    k1 = ri * (n1 * wr0 + n4 * wr1 + n7 * wr2)
    k2 = ri * (n2 * wr0 + n5 * wr1 + n8 * wr2)
    s0, s1, s2 = 1.0 - t0, 1.0 - t1, 1.0 - t2
    dk0 = ri * (n0 * s0 * dr0 + n3 * s1 * dr1 + n6 * s2 * dr2) + \
        (n0 * t0 * dr0 + n3 * t1 * dr1 + n6 * t2 * dr2)
    dk1 = ri * (n1 * s0 * dr0 + n4 * s1 * dr1 + n7 * s2 * dr2) + \
        (n1 * t0 * dr0 + n4 * t1 * dr1 + n7 * t2 * dr2)
    dk2 = ri * (n2 * s0 * dr0 + n5 * s1 * dr1 + n8 * s2 * dr2) + \
        (n2 * t0 * dr0 + n5 * t1 * dr1 + n8 * t2 * dr2)
    m0 = p[P_INERTIA] * o0 + k0
    m1 = p[P_INERTIA + 1] * o1 + k1
    m2 = p[P_INERTIA + 2] * o2 + k2
    spin = o0 * g0 + o1 * g1 + o2 * g2
    c_roll, c_spin = p[P_ROLL], p[P_SPIN]
    b0 = m1 * o2 - m2 * o1 - dk0 - c_roll * (o0 - spin * g0) - c_spin * spin * g0
    b1 = m2 * o0 - m0 * o2 - dk1 - c_roll * (o1 - spin * g1) - c_spin * spin * g1
    b2 = m0 * o1 - m1 * o0 - dk2 - c_roll * (o2 - spin * g2) - c_spin * spin * g2
    # A(gamma) = I + D (E - gamma gamma^T), symmetric; minus i n_k n_k^T for each
    # torque-driven rotor (all of them in the voltage form: A - i N^T N)
    d = p[P_D]
    a00 = p[P_INERTIA] + d * (1 - g0 * g0)
    a11 = p[P_INERTIA + 1] + d * (1 - g1 * g1)
    a22 = p[P_INERTIA + 2] + d * (1 - g2 * g2)
    a01 = -d * g0 * g1
    a02 = -d * g0 * g2
    a12 = -d * g1 * g2
    if t0 + t1 + t2 > 0.0:
        a00 -= ri * (t0 * n0 * n0 + t1 * n3 * n3 + t2 * n6 * n6)
        a11 -= ri * (t0 * n1 * n1 + t1 * n4 * n4 + t2 * n7 * n7)
        a22 -= ri * (t0 * n2 * n2 + t1 * n5 * n5 + t2 * n8 * n8)
        a01 -= ri * (t0 * n0 * n1 + t1 * n3 * n4 + t2 * n6 * n7)
        a02 -= ri * (t0 * n0 * n2 + t1 * n3 * n5 + t2 * n6 * n8)
        a12 -= ri * (t0 * n1 * n2 + t1 * n4 * n5 + t2 * n7 * n8)
    # Omega' = A^-1 b (adjugate; A is well conditioned)
    c00 = a11 * a22 - a12 * a12
    c01 = a12 * a02 - a01 * a22
    c02 = a01 * a12 - a11 * a02
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    dom0 = (c00 * b0 + c01 * b1 + c02 * b2) / det
    dom1 = (c01 * b0 + c11 * b1 + c12 * b2) / det
    dom2 = (c02 * b0 + c12 * b1 + c22 * b2) / det
    # (2.7): contact point and quaternion
    of0 = r00 * o0 + r01 * o1 + r02 * o2
    of1 = r10 * o0 + r11 * o1 + r12 * o2
    rad = p[P_RADIUS]
    out[0] = rad * of1
    out[1] = -rad * of0
    out[S_Q] = 0.5 * (-qx * o0 - qy * o1 - qz * o2)
    out[S_Q + 1] = 0.5 * (qw * o0 + qy * o2 - qz * o1)
    out[S_Q + 2] = 0.5 * (qw * o1 + qz * o0 - qx * o2)
    out[S_Q + 3] = 0.5 * (qw * o2 + qx * o1 - qy * o0)
    out[S_OMEGA] = dom0
    out[S_OMEGA + 1] = dom1
    out[S_OMEGA + 2] = dom2
    out[S_ANGLE] = wr0
    out[S_ANGLE + 1] = wr1
    out[S_ANGLE + 2] = wr2
    # torque-driven: omega' = tau / i - (n_k, Omega'); prescribed: omega' as given
    out[S_SPEED] = dr0 / ri - (n0 * dom0 + n1 * dom1 + n2 * dom2) if t0 > 0.0 else dr0
    out[S_SPEED + 1] = dr1 / ri - (n3 * dom0 + n4 * dom1 + n5 * dom2) if t1 > 0.0 else dr1
    out[S_SPEED + 2] = dr2 / ri - (n6 * dom0 + n7 * dom1 + n8 * dom2) if t2 > 0.0 else dr2


@njit(cache=True)
def rhs_kernel(y, p, mode, u, v, out):
    """:func:`rhs_core` with the input as arrays.

    ``u`` rotor speeds, setpoints or voltages, ``v`` the rotor speeds' derivatives (speed mode).
    """
    rhs_core(y, p, mode, u[0], u[1], u[2], v[0], v[1], v[2], out)


_ZERO3 = np.zeros(3)


def rhs(robot: RobotParams, floor: Floor, y: Vec, mode: str, u0: Vec,
        u1: Vec = _ZERO3, servo_tau: float = SERVO_TIME_CONSTANT,
        params: Vec | None = None) -> Vec:
    """Return dy/dt by :func:`rhs_kernel`.

    ``params`` is a :func:`pack` of robot and floor, to skip packing on every call.
    """
    p = pack(robot, floor, servo_tau) if params is None else params
    out = np.empty(STATE_SIZE)
    rhs_kernel(np.asarray(y, dtype=float), p, MODE_CODES[mode],
               np.asarray(u0, dtype=float), np.asarray(u1, dtype=float), out)
    return out


def rotation(q: Vec) -> Vec:
    """Rotation matrix Rq (body -> fixed) of a (not necessarily unit) quaternion."""
    q = np.asarray(q, dtype=float)
    return quat_to_matrix(q / np.sqrt(q @ q))


def contact_matrix(robot: RobotParams, gamma: Vec) -> Vec:
    """A(gamma) = I + D (E - gamma gamma^T) (the kernel's own)."""
    a = np.empty((3, 3))
    _contact(pack(robot), float(gamma[0]), float(gamma[1]), float(gamma[2]), a)
    return a


def kinematics(robot: RobotParams, y: Vec) -> tuple[Vec, Vec]:
    """(2.7): derivatives of the contact point and of the quaternion (the kernel's)."""
    d = rhs(robot, Floor(), y, 'speed', np.asarray(y)[ROTOR_SPEED])
    return d[XY], d[QUAT]


def momentum_fixed(robot: RobotParams, y: Vec) -> Vec:
    """Momentum about the contact point M = A(gamma) Omega + K in fixed axes (2.9), (2.10)."""
    rq = rotation(y[QUAT])
    m_body = contact_matrix(robot, rq[2]) @ y[OMEGA] \
        + robot.momentum(y[ROTOR_SPEED])
    return rq @ m_body


def energy(robot: RobotParams, y: Vec) -> float:
    """(1/2)(Omega, A(gamma) Omega): conserved at constant rotor speeds (corrected remark)."""
    gamma = rotation(y[QUAT])[2]
    om = y[OMEGA]
    return 0.5 * float(om @ contact_matrix(robot, gamma) @ om)


def slip(robot: RobotParams, y: Vec, dxy: Vec) -> float:
    """No-slip residual |V + Omega x r| [m/s] (2.1), V the centre's velocity in body axes."""
    rq = rotation(y[QUAT])
    v_body = rq.T @ np.array([dxy[0], dxy[1], 0.0])
    r = -robot.radius * rq[2]
    return float(np.linalg.norm(v_body + np.cross(y[OMEGA], r)))


def push_jump(robot: RobotParams, y: Vec, impulse: Vec) -> Vec:
    """State just after a horizontal impulse J [N s] (fixed frame) applied at the centre.

    The momentum about the contact point jumps by (R z) x J; the rotors keep their speeds, so
    Omega jumps by A(gamma)^-1 times that change (in body axes).
    """
    rq = rotation(y[QUAT])
    dm_fixed = np.cross(np.array([0.0, 0.0, robot.radius]),
                        np.array([impulse[0], impulse[1], 0.0]))
    out = y.copy()
    out[OMEGA] = y[OMEGA] + np.linalg.solve(contact_matrix(robot, rq[2]), rq.T @ dm_fixed)
    return out


def rotor_jump(robot: RobotParams, y: Vec, new_speeds: Vec, free: tuple[int, ...] = ()) -> Vec:
    """State just after the rotor speeds step to ``new_speeds`` with M conserved (ideal streaming).

    Omega changes by -A(gamma)^-1 (change of K). The rotors in ``free`` (free-running: no
    motor torque) are not stepped: their axial momentum i (omega_k + (n_k, Omega)) is kept, so
    their speed relative to the shell changes by -(n_k, change of Omega), and the change of
    Omega solves (A - i sum_free n_k n_k^T) dOmega = -i sum_others n_k d omega_k.
    """
    out = y.copy()
    new_speeds = np.array(new_speeds, dtype=float)
    gamma = rotation(y[QUAT])[2]
    a = contact_matrix(robot, gamma)
    step = new_speeds - y[ROTOR_SPEED]
    n = np.asarray(robot.N, dtype=float)
    for k in free:
        step[k] = 0.0
        a = a - robot.rotor_inertia * np.outer(n[k], n[k])
    d_omega = -np.linalg.solve(a, robot.momentum(step))
    out[OMEGA] = y[OMEGA] + d_omega
    for k in free:
        new_speeds[k] = y[ROTOR_SPEED][k] - n[k] @ d_omega
    out[ROTOR_SPEED] = new_speeds
    return out


def rest_state(x: float = 0.0, y: float = 0.0,
               quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)) -> Vec:
    """Return a state at rest (rotors at rest) at (x, y) with orientation ``quat``."""
    out = np.zeros(STATE_SIZE)
    out[0], out[1] = x, y
    out[QUAT] = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return out
