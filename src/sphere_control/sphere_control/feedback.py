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
- K = M - A(gamma) R^T Omega_d, rotor speeds omega = N^-T K / i, clipped to the speed limit
  (saturation is reported), voltages by the exact motor law from the change of the commanded
  omega and the plan's Omega' (for a simulator or robot driven by voltage).

The orientation is the non-holonomic part: tilts cannot be corrected while the contact point is
held on the plan. When the plan requires a final orientation, the tracker hands back to the
planner after the plan: a corrective maneuver is planned from the measured state (see
:class:`sphere_control.execution.Execution`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sphere_common.rotations import matrix_to_quat, quat_multiply, quat_to_matrix
from sphere_common.rotations import rotvec_to_quat
from sphere_control.control_law import contact_matrix
from sphere_control.maneuver import Plan
from sphere_control.motor import voltages

Vec = NDArray[np.float64]

#: The planner's one at-rest rule: the ball is at rest when its motion |v| + |Omega| (m/s plus
#: rad/s, less what the odometry's noise explains) is at most this. A plan starts only from
#: rest, and a closed-loop goal counts as reached (before its settle time is over) only at rest.
REST_MOTION = 1e-3


def measured_motion(speed: float, rate: float, speed_sigma: float = 0.0,
                    rate_sigma: float = 0.0) -> float:
    """Return the motion |v| + |Omega| of a measurement, less what its noise explains.

    ``speed`` = |v| [m/s] and ``rate`` = |Omega| [rad/s] as measured, with the largest standard
    deviation of one component of each; 4 sigma per component (of three) are taken off, so
    that a ball at rest with noisy odometry counts as at rest.
    """
    motion = float(speed) + float(rate)
    return max(0.0, motion - 4.0 * np.sqrt(3.0) * (speed_sigma + rate_sigma))


def at_rest(motion: float) -> bool:
    """Say whether a measured motion (:func:`measured_motion`) is at rest (:data:`REST_MOTION`)."""
    return motion <= REST_MOTION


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
    """

    position: float = 3.0
    integral: float = 1.0
    heading: float = 2.0
    max_correction: float = 0.3
    orientation: float = 2.0
    max_spin: float = 1.0


@dataclass
class Measurement:
    """A measured state.

    Contact point, orientation, body angular velocity, rotor speeds, and the motion that decides
    rest (:func:`measured_motion`).
    """

    t: float
    xy: Vec
    quat: Vec
    omega: Vec
    rotor_speed: Vec
    motion: float


def rotation_error(q_ref: Vec, q: Vec) -> Vec:
    """Rotation vector (fixed axes) of q_ref q^-1: the rotation that takes q to q_ref."""
    rel = quat_multiply(q_ref, q * np.array([1.0, -1.0, -1.0, -1.0]))
    if rel[0] < 0:
        rel = -rel
    s = np.linalg.norm(rel[1:])
    if s < 1e-15:
        return 2.0 * rel[1:]
    return 2.0 * np.arctan2(s, rel[0]) * rel[1:] / s


class Tracker:
    """Tracks ``plan`` started at ``t0`` (node clock) with the command period ``dt``."""

    def __init__(self, plan: Plan, t0: float, dt: float, gains: Gains = Gains()) -> None:
        self.plan, self.t0, self.dt, self.gains = plan, t0, dt, gains
        self.robot = plan.robot
        self.integral = np.zeros(2)
        self.last_w = np.zeros(3)
        #: commands clipped to the rotor speed limit / to the voltage limit so far
        self.saturated = 0
        self.voltage_saturated = 0
        self._end = None
        self._end_rq: Vec | None = None
        self.ticks = 0
        self.max_error = 0.0

    def reference(self, t: float) -> tuple[Vec, Vec, Vec]:
        """Return the plan's position, orientation and fixed-axes angular velocity at node time t.

        They are held at the ends.
        """
        tab = self._sample(np.array([t]))
        rq = quat_to_matrix(tab.quat[0])
        return tab.position[0], tab.quat[0], rq @ tab.omega[0]

    def _sample(self, t: Vec):
        """Return the plan at node times t, clipped to the plan.

        After its end the (constant) final sample is reused, so holding a goal costs no plan
        evaluation.
        """
        s = np.clip(np.asarray(t, dtype=float) - self.t0, 0.0, self.plan.duration)
        if s.min() >= self.plan.duration:
            if self._end is None:
                self._end = self.plan.sample(np.array([self.plan.duration]))
            return self._end
        return self.plan.sample(s)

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
        e = rotation_error(matrix_to_quat(self._end_rq), matrix_to_quat(u @ rq))
        spin = self.gains.orientation * float(u[:, 2] @ e)
        return float(np.clip(spin, -self.gains.max_spin, self.gains.max_spin))

    def command(self, now: float, m: Measurement) -> tuple[Vec, Vec, bool]:
        """(rotor speeds, voltages, saturated) to send now (one plan sample per call)."""
        robot, g = self.robot, self.gains
        r = robot.radius
        # row 0: the reference at the measurement's time (position, orientation); row 1: half
        # a period ahead (angular velocity and its rate, held for the period)
        tab = self._sample(np.array([m.t, now + 0.5 * self.dt]))
        row = min(1, tab.t.size - 1)
        ref_xy, ref_q = tab.position[0], tab.quat[0]
        om_ref = quat_to_matrix(tab.quat[row]) @ tab.omega[row]
        err = ref_xy - m.xy
        self.max_error = max(self.max_error, float(np.hypot(*err)))
        v_c = g.position * err + g.integral * self.integral
        speed = float(np.hypot(*v_c))
        if speed > g.max_correction:
            v_c *= g.max_correction / speed
        else:
            self.integral += err * self.dt       # no wind-up while the correction saturates
        rq = quat_to_matrix(m.quat)
        if self.plan.required_orientation:
            spin = self._orientation_spin(ref_q, rq)
        else:
            spin = g.heading * rotation_error(ref_q, m.quat)[2]
        om_d = om_ref + np.array([-v_c[1] / r, v_c[0] / r, spin])
        n = np.asarray(robot.N)
        k_meas = robot.rotor_inertia * n.T @ m.rotor_speed
        # M in fixed axes (conserved while the command is held), and the orientation half a
        # period ahead: there the body has Omega_d when K = M - A(gamma) Omega_d, all in the
        # body axes of that instant (K is fixed in the body while the rotor speeds are held).
        # The present gamma with the midpoint's Omega_d would bias every command by
        # dt/2 A' Omega, which adds up to millimetres along a path.
        momentum = rq @ (contact_matrix(robot.I, robot.D, rq[2]) @ m.omega + k_meas)
        # the measurement may be older than now (odometry slower than the commands): carry its
        # orientation forward with its own angular velocity first
        age = max(0.0, now - m.t)
        q_now = quat_multiply(rotvec_to_quat(age * (rq @ m.omega)), m.quat)
        rq_mid = quat_to_matrix(quat_multiply(rotvec_to_quat(0.5 * self.dt * om_d), q_now))
        a = contact_matrix(robot.I, robot.D, rq_mid[2])
        k = rq_mid.T @ momentum - a @ (rq_mid.T @ om_d)
        w = np.linalg.solve(n.T, k) / robot.rotor_inertia
        limit = robot.rotor_speed_limit
        saturated = bool(np.abs(w).max() > limit)
        if saturated:
            w = np.clip(w, -limit, limit)
            self.saturated += 1
        # the plan's motor law (sphere_control.motor), with omega' from the change of the
        # command and Omega' the plan's (smooth; the measured one is noisy)
        dw = (w - self.last_w) / self.dt if self.ticks else np.zeros(3)
        dom = tab.domega[row]
        u = voltages(robot, (robot.rotor_inertia * n.T @ w)[None],
                     (robot.rotor_inertia * n.T @ dw)[None], dom[None], self.plan.motor_law)[0]
        if np.abs(u).max() > robot.voltage_limit:
            u = np.clip(u, -robot.voltage_limit, robot.voltage_limit)
            self.voltage_saturated += 1
        self.last_w = w
        self.ticks += 1
        return w, u, saturated
