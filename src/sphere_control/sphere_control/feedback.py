"""Closed-loop tracking of a plan from odometry (pure; no ROS).

The rolling ball is fully actuated in Omega at every instant: with the momentum about the
contact point M = A(gamma) Omega + K (2.9), a gyrostatic momentum K = M - A(gamma) Omega_d gives
the ball the angular velocity Omega_d at once (M does not change when the rotors change K; only
the floor and pushes change it). So, each command period,

- M is estimated from the measured Omega (odometry twist, body axes) and the measured rotor
  speeds (joint_states): M = A(gamma) Omega + i N^T omega;
- the desired angular velocity in fixed axes is the plan's, Omega_ref(t + dt/2) (half a period
  ahead: the command is held for dt), plus a rolling correction that drives the contact point
  to the plan: v_c = k_p (r_ref - r) + k_i integral(r_ref - r) (the contact point moves with
  R (Omega_y, -Omega_x) in fixed axes), plus a spin k_psi e_z that turns the heading toward the
  plan's (e_z: vertical part of the orientation error's rotation vector);
- K = M - A(gamma) R^T Omega_d, rotor speeds omega = N^-T K / i, voltages by the exact motor
  law from the change of the commanded omega and the plan's Omega' (for a simulator or robot
  driven by voltage);
- path-velocity control: the plan is followed on its own clock tau, which advances at a rate
  lambda in [LAMBDA_MIN, 1] of the node clock, and the plan's part of Omega_d is lambda
  Omega_ref(tau). Rolling without slipping is rate independent (the same path, orientation and
  spin along it, only slower), so when the rotors cannot give the plan's K (the momentum a
  rolling resistance leaves in the rotors, a push, a model error) the ball slows down along its
  path instead of leaving it: each period lambda is the largest value in [LAMBDA_MIN, 1] for
  which every rotor speed stays within SPEED_MARGIN of the limit (omega is affine in lambda to
  first order; the final command is computed again at that lambda), and it recovers at
  LAMBDA_RECOVERY per second. The voltages likewise: when the motor law asks more than
  VOLTAGE_MARGIN of the voltage limit (motors weaker than the plan assumed, a model error, a
  correction), lambda is the largest in [LAMBDA_MIN, 1] that keeps every voltage within it
  (u is affine in lambda through omega and omega'; :func:`largest_rate_within`), or the one
  that exceeds it least when none can (lambda cannot drop by much in one period without a
  step of omega that itself costs voltage). Only what is still out of bounds then is clipped
  and counted as saturated; the integral term does not wind up meanwhile.

The orientation is the non-holonomic part: tilts cannot be corrected while the contact point is
held on the plan. When the plan requires a final orientation, the tracker hands back to the
planner after the plan: a corrective maneuver is planned from the measured state (see
:class:`sphere_control.execution.Execution`).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from sphere_common.rotations import angle_between, matrix_to_quat, quat_multiply
from sphere_common.rotations import quat_to_matrix, quat_to_rotvec, rotvec_to_quat
from sphere_control.control_law import contact_matrix
from sphere_control.maneuver import Plan
from sphere_control.motor import held_voltages, voltages
from sphere_control.reference import DenseReference

Vec = NDArray[np.float64]

#: The planner's one at-rest rule: the ball is at rest when its motion |v| + |Omega| (m/s plus
#: rad/s, less what the odometry's noise explains) is at most this. A plan starts only from
#: rest, and a closed-loop goal counts as reached (before its settle time is over) only at rest.
REST_MOTION = 1e-3
#: Standard deviations of the odometry's noise per component that the at-rest test forgives.
REST_NOISE_SIGMAS = 4.0
#: A held ball farther from the goal than this many standard deviations of its odometry's
#: position gets the full gains, not the slow ones for noisy odometry.
HOLD_NOISE_SIGMAS = 4.0
#: Time constant of the momentum filter while the ball is held still [s].
STILL_FILTER = 0.25
#: Slowest rate of the plan's clock against the node clock (path-velocity control).
LAMBDA_MIN = 0.25
#: Fastest recovery of the rate [1/s] (from LAMBDA_MIN back to 1 in 0.75 s).
LAMBDA_RECOVERY = 1.0
#: Fraction of the rotor speed limit path-velocity control keeps the commands within.
SPEED_MARGIN = 0.98
#: Fraction of the voltage limit path-velocity control keeps the voltages within.
VOLTAGE_MARGIN = 0.98
#: Two rotors: the weight of the spin (against 1 for the rolling components) when the live
#: rotors' momentum is fitted to the desired angular velocity (:meth:`Tracker._rotor_speeds`).
SPIN_WEIGHT = 0.3


def live_fit(robot, dead: int, a: Vec, gamma: Vec, target: Vec, om_d: Vec) -> Vec:
    """Rotor speeds of the two live rotors whose Omega = A^-1 (target - K) is nearest om_d.

    All in body axes; ``target`` is the momentum the live rotors' K is taken from (M less the
    dead rotor's). Least squares with the rolling components weighted 1 and the spin about
    gamma :data:`SPIN_WEIGHT`: two rotors give a 2-dimensional set of Omega, so the spin is
    what gives way (away from the turning circle the rolling part is met exactly).
    """
    n = np.asarray(robot.N, dtype=float)
    live = [j for j in range(3) if j != dead]
    weight = np.eye(3) - (1.0 - SPIN_WEIGHT) * np.outer(gamma, gamma)
    a_inv = np.linalg.inv(a)
    columns = weight @ a_inv @ (robot.rotor_inertia * n[live].T)
    rhs = weight @ (a_inv @ target - om_d)
    x, *_ = np.linalg.lstsq(columns, rhs, rcond=None)
    w = np.zeros(3)
    w[live] = x
    return w


def largest_rate_within(u0: Vec, u1: Vec, high: float, low: float, bound: float) -> float:
    """Return the largest rate in [low, high] whose values u(rate) stay within +-bound.

    u is taken affine in the rate, u(rate) = u0 + rate (u1 - u0) / high (``u0`` at rate 0,
    ``u1`` at ``high``). When no rate in [low, high] keeps every component within the bound,
    the rate there with the smallest largest |u| (the violation the limits leave, clipped
    by the caller).
    """
    u0 = np.asarray(u0, dtype=float)
    slope = (np.asarray(u1, dtype=float) - u0) / high
    lo, hi = low, high
    for a, b in zip(u0, slope):
        if b == 0.0:
            if abs(a) > bound:
                lo, hi = high, low          # (no rate helps this component)
            continue
        ends = sorted(((-bound - a) / b, (bound - a) / b))
        lo, hi = max(lo, ends[0]), min(hi, ends[1])
    if lo <= hi:
        return float(hi)
    # max_k |u_k| is convex and piecewise linear in the rate: its least is at an end of
    # [low, high] or where two of the lines +-u_k cross; of equal ones the faster
    candidates = [low, high]
    for j in range(u0.size):
        for k in range(j, u0.size):
            for sign in (1.0, -1.0):
                db = slope[j] - sign * slope[k]
                if db != 0.0:
                    r = (sign * u0[k] - u0[j]) / db
                    if low <= r <= high:
                        candidates.append(float(r))

    def worst(rate: float) -> float:
        return float(np.abs(u0 + rate * slope).max())
    return float(min(candidates, key=lambda r: (round(worst(r), 12), -r)))


def measured_motion(speed: float, rate: float, speed_sigma: float = 0.0,
                    rate_sigma: float = 0.0) -> float:
    """Return the motion |v| + |Omega| of a measurement, less what its noise explains.

    ``speed`` = |v| [m/s] and ``rate`` = |Omega| [rad/s] as measured, with the largest standard
    deviation of one component of each; REST_NOISE_SIGMAS sigma per component are taken off (the
    norm of three components of that size: sqrt(3) times it), so that a ball at rest with noisy
    odometry counts as at rest.
    """
    motion = float(speed) + float(rate)
    return max(0.0, motion - REST_NOISE_SIGMAS * math.sqrt(3.0) * (speed_sigma + rate_sigma))


def _std(covariance) -> list[float]:
    """Return the six standard deviations of a 6x6 row-major covariance (zeros if unusable)."""
    cov = list(map(float, covariance))
    if len(cov) == 36 and all(map(math.isfinite, cov)):
        return [math.sqrt(c) if c > 0.0 else 0.0 for c in cov[::7]]
    return [0.0] * 6


def measurement_from_odometry(stamp: float, p: Sequence[float], q_wxyz: Sequence[float],
                              v: Sequence[float], w: Sequence[float], pose_covariance,
                              twist_covariance, received: float, now: float) -> Measurement:
    """Return the planner's view of one odometry reading (the fields of nav_msgs/Odometry).

    One conversion for planning and the closed loop, for the node
    (:mod:`sphere_control.ros_conversions`) and the pure harness alike: contact point,
    orientation, Omega in body axes (twist.angular), the motion that decides rest (|v| +
    |omega| less what the twist covariance explains, :func:`measured_motion`), its stamp
    (``now`` when it has none), its arrival time on the steady clock, and the position and angle
    standard deviations of the pose covariance (the averaging at rest needs them).
    """
    twist_sigma = _std(twist_covariance)
    motion = measured_motion(math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2),
                             math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2),
                             max(twist_sigma[:3]), max(twist_sigma[3:]))
    sigma = _std(pose_covariance)
    qw, qx, qy, qz = (float(c) for c in q_wxyz)
    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    # (a zero or non-finite quaternion stays non-finite: the closed loop then aborts)
    q = np.array([qw, qx, qy, qz]) / norm if norm > 0 else np.full(4, np.nan)
    return Measurement(stamp if stamp > 0 else now, np.array([p[0], p[1]], dtype=float), q,
                       np.array(w, dtype=float), None, motion, max(sigma[:2]), max(sigma[3:]),
                       received)


def at_rest(motion: float) -> bool:
    """Say whether a measured motion (:func:`measured_motion`) is at rest (:data:`REST_MOTION`)."""
    return motion <= REST_MOTION


#: Conjugation of a unit quaternion (w, x, y, z): the inverse rotation.
CONJ = np.array([1.0, -1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Gains:
    """Feedback gains.

    :param position: k_p [1/s], contact-point error to rolling velocity.
    :param integral: k_i [1/s^2] (steady floor resistance).
    :param heading: k_psi [1/s], heading error to spin rate.
    :param max_correction: largest correction speed [m/s] (keeps a push from saturating).
    :param orientation: k_o [1/s], predicted final orientation error to spin rate (plans that
        end in a required orientation).
    :param max_spin: largest spin correction [rad/s].
    :param hold_noise_gain: [1/s] the position and spin gains while the ball is held after the
        plan with noisy odometry (a pose covariance declared): each command then moves the
        ball by gain x noise x dt, so the held ball wanders by sigma sqrt(gain dt / 2) (0.1 mm,
        0.04 degree for 2 mm noise at 0.5/s and 100 Hz instead of 0.3 mm at 4/s, plus the
        integral's share); no integral term then (a ball at rest meets no rolling resistance).
    :param rotor_time_constant: tau_r [s] of the rotors' first-order speed servo
        (omega' = (omega_c - omega) / tau_r), 0 for rotors that follow a command at once, and
    :param rotor_delay: d [s] before a command reaches them (the bus). A command sent now
        shows in the ball's motion d + tau_r later (the lag of a first-order servo behind a
        ramp is tau_r), so the feedforward is taken that much ahead on the plan, and the
        orientation the rotor speeds are computed for is carried forward along the plan to
        then (the commands in flight steer the ball along it). The feedback itself is not
        inverted through the servo: its 1 / (1 - exp(-dt / tau_r)) gain amplified the delay
        into an instability.
    """

    position: float = 4.0
    integral: float = 4.0
    heading: float = 2.0
    max_correction: float = 0.3
    orientation: float = 2.0
    max_spin: float = 1.0
    rotor_time_constant: float = 0.0
    hold_noise_gain: float = 0.5
    rotor_delay: float = 0.0


@dataclass(frozen=True)
class Measurement:
    """A measured state: one odometry message, and the rotor speeds when they are known.

    :param t: the odometry's stamp [s] (node clock).
    :param xy: contact point [m]; :param quat: unit orientation (w, x, y, z);
        :param omega: body angular velocity [rad/s].
    :param rotor_speed: rotor speeds [rad/s] (joint_states), None in an odometry sample alone.
    :param motion: |v| + |Omega| less what the twist covariance explains
        (:func:`measured_motion`), which decides rest.
    :param position_sigma: standard deviation of the measured position [m] and
        :param angle_sigma: of one orientation angle [rad] (the pose covariance; 0 when it
        declares none).
    :param received: arrival time on the steady clock [s] (for the watchdogs).
    """

    t: float
    xy: Vec
    quat: Vec
    omega: Vec
    rotor_speed: Vec | None
    motion: float
    position_sigma: float = 0.0
    angle_sigma: float = 0.0
    received: float = 0.0
    #: the rotor speeds are measured (joint states), not the last command standing in
    rotor_speed_measured: bool = True

    def paired(self, rotor_speed: Vec | None, received: float | None = None,
               measured: bool = True) -> Measurement:
        """Return this odometry with ``rotor_speed`` (and another arrival time).

        What ``dataclasses.replace`` does, at a tenth of its cost (twice per command).
        ``measured``: the speeds come from joint states (not the last command standing in).
        """
        return Measurement(self.t, self.xy, self.quat, self.omega, rotor_speed, self.motion,
                           self.position_sigma, self.angle_sigma,
                           self.received if received is None else received, measured)


#: The pose averaged at rest is trusted once its error is 1/7 of the tolerance or less (rms of
#: three angles), i.e. over the last 150 (sigma / tolerance)^2 samples, and once the two halves
#: of those samples agree (the held ball has stopped settling); at most this many samples.
REST_SAMPLES_MAX = 500
#: Samples per (sigma / tolerance)^2.
REST_SAMPLES = 150.0


def samples_needed(m: Measurement, position_tolerance: float, angle_tolerance: float) -> int:
    """Return how many samples at rest make the mean pose good enough for the tolerances.

    REST_SAMPLES (sigma / tolerance)^2 for the position and for the orientation, the larger,
    at least 1 and at most REST_SAMPLES_MAX. One means the odometry is precise enough as it
    is (a simulator without noise still declares a variance of 1e-9).
    """
    ratio = max(m.angle_sigma / angle_tolerance if angle_tolerance > 0 else 0.0,
                m.position_sigma / position_tolerance if position_tolerance > 0 else 0.0)
    return int(min(REST_SAMPLES_MAX, max(1, math.ceil(REST_SAMPLES * ratio ** 2))))


class RestAverage:
    """The pose of a ball at rest, averaged over the last measurements.

    A held ball does not move, so the mean of its noisy odometry is its pose to sigma / sqrt(n):
    the planner judges a reached goal's orientation, and plans a corrective maneuver, from this
    mean rather than from one noisy sample. The mean runs over the last :attr:`needed` samples
    (REST_SAMPLES (sigma / tolerance)^2, for the position and for the orientation), and counts
    as :attr:`ready` only when the means of their first and second halves agree within twice
    their noise: right after a plan the held ball still settles by a millimetre or so, which
    turns it by a few tenths of a degree (a roll of x turns it by x / R), and a mean over that
    would be biased. A measurement in motion (:func:`at_rest` false) starts again.
    Quaternions are averaged with their signs aligned to the first, then normalised.
    """

    def __init__(self) -> None:
        self._xy: list[Vec] = []
        self._quat: list[Vec] = []
        self.needed = 1
        self._angle_sigma = 0.0
        self._position_sigma = 0.0
        self._last_stamp = -np.inf

    @property
    def count(self) -> int:
        """Samples in the window."""
        return len(self._xy)

    def reset(self) -> None:
        """Forget the samples (the ball moved)."""
        self._xy, self._quat = [], []
        self._last_stamp = -np.inf

    def add(self, m: Measurement, position_tolerance: float, angle_tolerance: float) -> None:
        """Add a measurement at rest, or start again when it moves.

        The tolerances set how many samples make the mean good enough (:attr:`ready`).
        """
        if not at_rest(m.motion):
            self.reset()
            return
        if m.t == self._last_stamp:
            return      # the same odometry again (commands are faster than odometry)
        self._last_stamp = m.t
        q = np.asarray(m.quat, dtype=float)
        if self._quat and q @ self._quat[0] < 0:
            q = -q
        self._xy.append(np.asarray(m.xy, dtype=float))
        self._quat.append(q)
        self._angle_sigma, self._position_sigma = m.angle_sigma, m.position_sigma
        self.needed = samples_needed(m, position_tolerance, angle_tolerance)
        while len(self._xy) > self.needed:
            self._xy.pop(0)
            self._quat.pop(0)

    @property
    def ready(self) -> bool:
        """Say whether the window is full and stationary (its two halves agree)."""
        n = self.count
        if n < self.needed:
            return False
        if n < 4:
            return True
        half = n // 2
        xy = np.asarray(self._xy)
        q = np.asarray(self._quat)
        q = q * np.where(q @ q[-1] < 0, -1.0, 1.0)[:, None]
        q1, q2 = q[:half].sum(axis=0), q[half:].sum(axis=0)
        turn = angle_between(q1 / np.linalg.norm(q1), q2 / np.linalg.norm(q2))
        shift = float(np.linalg.norm(xy[:half].mean(axis=0) - xy[half:].mean(axis=0)))
        # the difference of two half means: rms sqrt(3) sigma sqrt(4 / n) (three angles),
        # sqrt(2) sigma sqrt(4 / n) (two coordinates)
        spread = np.sqrt(4.0 / n)
        return bool(turn <= 2.0 * np.sqrt(3.0) * self._angle_sigma * spread + 1e-12
                    and shift <= 2.0 * np.sqrt(2.0) * self._position_sigma * spread + 1e-15)

    @property
    def angle_uncertainty(self) -> float:
        """Return the rms angle error [rad] of the mean orientation, sqrt(3) sigma / sqrt(n)."""
        return float(np.sqrt(3.0) * self._angle_sigma / np.sqrt(max(self.count, 1)))

    def pose(self) -> tuple[Vec, Vec]:
        """Return the mean contact point and orientation (needs one sample at least)."""
        if not self._xy:
            raise ValueError('no measurement at rest yet')
        q = np.asarray(self._quat)
        q = q * np.where(q @ q[-1] < 0, -1.0, 1.0)[:, None]
        mean = q.sum(axis=0)
        return np.mean(self._xy, axis=0), mean / np.linalg.norm(mean)


def rotation_error(q_ref: Vec, q: Vec) -> Vec:
    """Rotation vector (fixed axes) of q_ref q^-1: the rotation that takes q to q_ref."""
    return quat_to_rotvec(quat_multiply(q_ref, q * np.array([1.0, -1.0, -1.0, -1.0])))


class Tracker:
    """Tracks ``plan`` started at ``t0`` (node clock) with the command period ``dt``."""

    def __init__(self, plan: Plan, t0: float, dt: float, gains: Gains = Gains()) -> None:
        self.plan, self.t0, self.dt, self.gains = plan, t0, dt, gains
        #: the plan as read each command: exact on a fine grid, splines between
        self.dense = DenseReference(plan)
        self.robot = plan.robot
        self.integral = np.zeros(2)
        self.last_w = np.zeros(3)
        #: commands clipped to the rotor speed limit / to the voltage limit so far
        self.saturated = 0
        self.voltage_saturated = 0
        #: commands with the plan slowed down (rate < 1) so far, and the slowest rate
        self.slowed = 0
        self.min_rate = 1.0
        #: the plan's clock tau [s] at the last command, its rate, and that command's time
        self.tau = 0.0
        self.rate = 1.0
        self._last_now: float | None = None
        #: node time at which tau reached the plan's end (None before)
        self.ended_at: float | None = None
        self._end = None
        self._end_rq: Vec | None = None
        self.ticks = 0
        #: the odometry is noisy against the goal's tolerances (set by the execution from the
        #: measurements' covariance, :func:`samples_needed`): hold slowly after the plan
        self.noisy = False
        #: holding still (set by the execution once the held ball has come to rest at the
        #: goal): no feedback on the noisy pose, Omega_d = 0 from the filtered momentum
        self.still = False
        self._m_still: Vec | None = None
        #: the odometry stamp and the time of the still loop's last step, and its command
        self._still_t, self._still_now = -np.inf, -np.inf
        self._still_last: tuple[Vec, Vec, bool] = (np.zeros(3), np.zeros(3), False)
        #: a failed rotor (0..2) or None, and its latest measured speed [rad/s]: the commands
        #: are then fitted to the two live rotors (:func:`live_fit`)
        self.dead: int | None = None
        self.dead_speed = 0.0

    def carry_from(self, other: 'Tracker', now: float) -> None:
        """Take over the state of the tracker of the plan this one replaces at speed, at ``now``.

        The integral correction, the last command and the clock's rate go on, and this plan's
        clock starts at 0 now (it starts where the old plan's clock has the ball now, so its
        reference continues the old one's).
        """
        self.integral = other.integral.copy()
        self.last_w = other.last_w.copy()
        self.rate = other.rate
        self.tau, self._last_now = 0.0, now
        self.ticks = other.ticks        # (the rotor acceleration of the first command: from
        #                                 the last one's)

    def plan_time(self, now: float) -> float:
        """Return the plan's clock tau at node time ``now`` (in [0, duration])."""
        if self._last_now is None:
            return float(np.clip(now - self.t0, 0.0, self.plan.duration))
        tau = self.tau + self.rate * max(0.0, now - self._last_now)
        return float(min(tau, self.plan.duration))

    def reference(self, t: float) -> tuple[Vec, Vec, Vec]:
        """Return the plan's position, orientation and fixed-axes angular velocity at plan time t.

        They are held at the ends.
        """
        tab = self._sample(np.array([t]))
        rq = quat_to_matrix(tab.quat[0])
        return tab.position[0], tab.quat[0], rq @ tab.omega[0]

    def _sample(self, t: Vec):
        """Return the plan at plan times t, clipped to the plan.

        After its end the (constant) final sample is reused, so holding a goal costs no plan
        evaluation.
        """
        s = np.clip(np.asarray(t, dtype=float), 0.0, self.plan.duration)
        if s.min() >= self.plan.duration:
            if self._end is None:
                self._end = self.plan.sample(np.array([self.plan.duration]))
                self.dense.release()        # (a held goal keeps no grid)
            return self._end
        return self.dense.sample(s)

    def _orientation_spin(self, ref_q: Vec, rq: Vec) -> float:
        """Return the spin rate [rad/s] that steers the predicted final orientation to the plan's.

        With the measured rotation Rq and the rest of the plan's rotation U = Rq_end Rq_ref^T,
        the ball would end in U Rq; its error e = log(Rq_end (U Rq)^T) (fixed axes). A spin
        delta about the vertical now turns the end rotation by U z delta, so the spin rate
        k_o (U z . e) reduces e along U z. As the ball rolls, U z sweeps the directions the
        rest of the path can still correct; at the end U = I and this is the heading hold.
        """
        if self._end_rq is None:
            end = self.plan.sample(np.array([self.plan.duration])).quat[0]
            self._end_rq = quat_to_matrix(end)
        u = self._end_rq @ quat_to_matrix(ref_q).T
        e = quat_to_rotvec(matrix_to_quat(self._end_rq @ (u @ rq).T))
        spin = self.gains.orientation * float(u[:, 2] @ e)
        return min(max(spin, -self.gains.max_spin), self.gains.max_spin)

    def _rotor_speeds(self, om_d: Vec, momentum: Vec, q_now: Vec) -> Vec:
        """Return the rotor speeds that give the ball Omega_d (fixed axes) half a period ahead.

        M (fixed axes) is conserved while the command is held; there the body has Omega_d when
        K = M - A(gamma) Omega_d, all in the body axes of that instant (K is fixed in the body
        while the rotor speeds are held). The present gamma with the midpoint's Omega_d would
        bias every command by dt/2 A' Omega, which adds up to millimetres along a path.
        """
        robot = self.robot
        rq_mid = quat_to_matrix(quat_multiply(rotvec_to_quat(0.5 * self.dt * om_d), q_now))
        a = contact_matrix(robot.I, robot.D, rq_mid[2])
        if self.dead is not None:
            k_dead = robot.rotor_inertia * self.dead_speed * np.asarray(robot.N)[self.dead]
            return live_fit(robot, self.dead, a, rq_mid[2], rq_mid.T @ momentum - k_dead,
                            rq_mid.T @ om_d)
        k = rq_mid.T @ momentum - a @ (rq_mid.T @ om_d)
        return robot.rotor_speeds(k)

    def _voltages(self, w: Vec, domega: Vec, rate: float) -> Vec:
        """Voltages for the rotor speeds ``w`` sent now (the plan's motor law).

        omega' from the change since the last command, Omega' the plan's ``domega`` at the
        plan's clock rate ``rate`` (it goes as rate^2).
        """
        robot = self.robot
        dw = (w - self.last_w) / self.dt if self.ticks else np.zeros(3)
        return voltages(robot, robot.momentum(w)[None], robot.momentum(dw)[None],
                        (domega * rate ** 2)[None], self.plan.motor_law)[0]

    def _advance(self, now: float) -> float:
        """Advance the plan's clock to ``now`` with the last rate; return the elapsed time."""
        end = self.plan.duration
        if self._last_now is None:
            tau, start, rate, elapsed = now - self.t0, self.t0, 1.0, self.dt
        else:
            elapsed = max(0.0, now - self._last_now)
            tau, start, rate = self.tau + self.rate * elapsed, self._last_now, self.rate
        if self.ended_at is None and tau >= end:
            # when the clock reached the end, between the last command and this one
            self.ended_at = min(now, start + max(0.0, end - self.tau) / rate) \
                if self._last_now is not None else self.t0 + end
        self.tau = min(max(float(tau), 0.0), end)
        self._last_now = now
        return elapsed

    def hold_still(self, on: bool) -> None:
        """Hold the ball still (True) or go back to the feedback on its pose (False)."""
        if on != self.still:
            self.still, self._m_still = on, None
        if on:
            self.dense.release()        # (a ball held still reads no plan)

    def repeats(self, m: Measurement) -> bool:
        """Say whether the ball is held still and ``m`` is the odometry its command came from.

        Then :meth:`command` repeats that command (see :meth:`_still_command`).
        """
        return self.still and self._m_still is not None and m.t == self._still_t

    def _still_command(self, now: float, m: Measurement) -> tuple[Vec, Vec, bool]:
        """Rotor speeds that keep a ball at rest at rest: Omega = 0.

        Omega = A^-1 (M - K) in body axes; a ball at rest meets no torque about its contact
        point (no rolling, so no rolling resistance) and does not turn, so M is constant in the
        body too, and the ball stays at rest exactly while K = M. K starts at the measured M
        (K of the measured rotor speeds plus A Omega) and follows the measured Omega,
        K += A Omega dt / STILL_FILTER, an integral loop that drives Omega to zero also where
        the config's A and rotor axes are a few per cent off the robot's. All in body axes:
        the orientation's noise (a fraction of a degree, times a rotor momentum that may be
        large at rest) never enters. Nothing is fed back from the position or the
        orientation: the noise of those would move the ball by gain x noise x dt per command.
        The loop steps once per odometry sample (dt: the time since the last step); a
        command period without a new one repeats the speeds (the voltages without the
        acceleration term), which is what a held ball costs between two samples.
        """
        robot = self.robot
        if self.repeats(m):
            w, u, saturated = self._still_last
            self.saturated += saturated
            self.last_w = w
            self.ticks += 1
            return w, u, saturated
        drive = contact_matrix(robot.I, robot.D, quat_to_matrix(m.quat)[2]) @ m.omega
        if self._m_still is None:
            self._m_still = robot.momentum(m.rotor_speed) + drive
        else:
            step = max(self.dt, now - self._still_now)
            self._m_still = self._m_still + drive * min(1.0, step / STILL_FILTER)
        self._still_t, self._still_now = m.t, now
        if self.dead is None:
            w = robot.rotor_speeds(self._m_still)
        else:       # (Omega = 0 nearest, with the live rotors)
            gamma = quat_to_matrix(m.quat)[2]
            k_dead = robot.rotor_inertia * float(m.rotor_speed[self.dead]) \
                * np.asarray(robot.N)[self.dead]
            w = live_fit(robot, self.dead, contact_matrix(robot.I, robot.D, gamma), gamma,
                         self._m_still - k_dead, np.zeros(3))
        limit = robot.rotor_speed_limit
        saturated = bool(np.abs(w).max() > limit)
        if saturated:
            w = np.clip(w, -limit, limit)
            self.saturated += 1
        dw = (w - self.last_w) / self.dt if self.ticks else np.zeros(3)
        u = np.clip(held_voltages(robot, w, dw), -robot.voltage_limit, robot.voltage_limit)
        self._still_last = (w, np.clip(held_voltages(robot, w, np.zeros(3)),
                                       -robot.voltage_limit, robot.voltage_limit), saturated)
        self.last_w = w
        self.ticks += 1
        return w, u, saturated

    def command(self, now: float, m: Measurement) -> tuple[Vec, Vec, bool]:
        """(rotor speeds, voltages, saturated) to send now (one plan sample per call)."""
        robot, g = self.robot, self.gains
        r = robot.radius
        elapsed = self._advance(now)
        if self.still and self.ended_at is not None:
            return self._still_command(now, m)
        # row 0: the reference at the measurement's time (position, orientation); row 1: half
        # a period ahead (angular velocity and its rate, held for the period)
        # the plan's clock at the measurement's time (held at the end once it got there)
        if self.ended_at is not None:
            tau_m = self.plan.duration - self.rate * max(0.0, self.ended_at - m.t)
        else:
            tau_m = self.tau - self.rate * max(0.0, now - m.t)
        lead = g.rotor_delay + g.rotor_time_constant
        if lead > 0:
            # rows: the measurement's time, now, now + lead (when a command sent now has taken
            # effect: the delay plus the servo's lag) and half a period past that
            tab = self._sample(np.array([tau_m, self.tau, self.tau + self.rate * lead,
                                         self.tau + self.rate * (lead + 0.5 * self.dt)]))
        else:
            tab = self._sample(np.array([tau_m, self.tau + 0.5 * self.dt * self.rate]))
        row = tab.t.size - 1
        ref_xy, ref_q = tab.position[0], tab.quat[0]
        om_ref = quat_to_matrix(tab.quat[row]) @ tab.omega[row]
        err = ref_xy - m.xy
        # holding at the end with odometry noisy against the tolerances: slow, proportional
        # feedback only (Gains.hold_noise_gain)
        # (far off the goal, farther than the noise explains, the full gains act)
        noisy_hold = self.ended_at is not None and self.noisy \
            and math.hypot(err[0], err[1]) <= HOLD_NOISE_SIGMAS * m.position_sigma
        k_p = min(g.position, g.hold_noise_gain) if noisy_hold else g.position
        v_c = k_p * err + (0.0 if noisy_hold else g.integral) * self.integral
        speed = math.hypot(v_c[0], v_c[1])
        limited = speed > g.max_correction
        if limited:
            v_c *= g.max_correction / speed
        rq = quat_to_matrix(m.quat)
        if self.plan.required_orientation:
            spin = self._orientation_spin(ref_q, rq)
        else:
            spin = g.heading * rotation_error(ref_q, m.quat)[2]
        if noisy_hold:
            spin *= min(1.0, g.hold_noise_gain / max(g.orientation, g.heading, 1e-12))
        om_fb = np.array([-v_c[1] / r, v_c[0] / r, spin])
        k_meas = robot.momentum(m.rotor_speed)
        if self.dead is not None and m.rotor_speed is not None:
            self.dead_speed = float(m.rotor_speed[self.dead])
        momentum = rq @ (contact_matrix(robot.I, robot.D, rq[2]) @ m.omega + k_meas)
        # the measurement may be older than now (odometry slower than the commands): carry its
        # orientation forward with its own angular velocity first
        age = max(0.0, now - m.t)
        q_now = quat_multiply(rotvec_to_quat(age * (rq @ m.omega)), m.quat)
        if lead > 0 and tab.t.size > 2:
            # and on to now + lead as the plan turns meanwhile (the commands in flight steer
            # the ball along it)
            q_now = quat_multiply(quat_multiply(tab.quat[2], tab.quat[1] * CONJ), q_now)
        limit = robot.rotor_speed_limit
        rate = min(1.0, self.rate + LAMBDA_RECOVERY * elapsed)
        w = self._rotor_speeds(om_fb + rate * om_ref, momentum, q_now)
        w0 = None       # the rotor speeds at lambda = 0 (the feedback's part), when needed
        bound = SPEED_MARGIN * limit
        if np.abs(w).max() > bound and self.tau < self.plan.duration:
            # path-velocity control: omega(lambda) ~ w0 + lambda (w - w0); the largest lambda
            # with every |omega_i| within the bound (where w0 itself is within it)
            w0 = self._rotor_speeds(om_fb, momentum, q_now)
            d = (w - w0) / rate
            best = 1.0
            for w0_i, d_i in zip(w0, d):
                if abs(w0_i) > bound or d_i == 0.0:
                    continue
                edge = (np.sign(d_i) * bound - w0_i) / d_i
                best = min(best, max(edge, 0.0))
            rate = float(np.clip(best, LAMBDA_MIN, rate))
            w = self._rotor_speeds(om_fb + rate * om_ref, momentum, q_now)
        # the plan's motor law (sphere_control.motor), with omega' from the change of the
        # command and Omega' the plan's (smooth; the measured one is noisy), scaled to the rate
        u = self._voltages(w, tab.domega[row], rate)
        volt_bound = VOLTAGE_MARGIN * robot.voltage_limit
        if np.abs(u).max() > volt_bound and self.ticks and self.tau < self.plan.duration:
            # the same for the voltages: slower along the path rather than clipped (u affine in
            # lambda to first order, through omega and omega'; the Omega' term goes as
            # lambda^2 and is small beside them)
            if w0 is None:
                w0 = self._rotor_speeds(om_fb, momentum, q_now)
            slower = largest_rate_within(self._voltages(w0, tab.domega[row], 0.0), u, rate,
                                         min(LAMBDA_MIN, rate), volt_bound)
            if slower < rate:
                rate = slower
                w = self._rotor_speeds(om_fb + rate * om_ref, momentum, q_now)
                u = self._voltages(w, tab.domega[row], rate)
        self.rate = rate
        if rate < 1.0:
            self.slowed += 1
            self.min_rate = min(self.min_rate, rate)
        saturated = bool(np.abs(w).max() > limit)
        if saturated:
            w = np.clip(w, -limit, limit)
            self.saturated += 1
            u = self._voltages(w, tab.domega[row], rate)
        if not (limited or saturated or rate < 1.0):
            self.integral += err * self.dt       # no wind-up while a limit is reached
        if np.abs(u).max() > robot.voltage_limit:
            u = np.clip(u, -robot.voltage_limit, robot.voltage_limit)
            self.voltage_saturated += 1
        self.last_w = w
        self.ticks += 1
        return w, u, saturated
