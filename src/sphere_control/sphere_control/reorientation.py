"""A final reorientation maneuver planned from the measured state: roll, turn, roll back, turn.

When a goal with a required orientation ends off it (a model error, rotor lag, a push), the
ball stands at (or within millimetres of) the goal's point p with rotation Rq_m (body -> fixed)
and should have Rq_f. The correction C = Rq_f Rq_m^T (fixed axes) is made of four rest-to-rest
phases whose size scales with the error, so that what goes wrong while they run is a fraction
of it, and repeating them converges:

1. roll a distance s = alpha R straight along d: the ball turns by alpha about a = z x d;
2. spin in place by phi about the vertical (the spin-in-place law (4.6));
3. roll the same distance back along -d: it turns by -alpha about a, and is back at p;
4. spin in place by psi.

Writing a = R_z(eta) e_x, the net rotation is

    R_z(psi) R_a(-alpha) R_z(phi) R_a(alpha) = R_z(psi + eta) G R_z(-eta),
    G = R_x(-alpha) R_z(phi) R_x(alpha),

a rotation by phi about the axis R_a(-alpha) z, tilted alpha from the vertical, between two
turns about the vertical. In z-x-z angles, C = R_z(c1) R_x(theta) R_z(c3), with theta the angle
between the vertical and where C takes it (the "tilt" of the correction, what only rolling can
change), and G = R_z(g1) R_x(beta) R_z(g3) with cos beta = cos^2 alpha + sin^2 alpha cos phi,
i.e. sin(beta / 2) = sin(alpha) sin(phi / 2). So beta = theta fixes alpha for a chosen phi,
then eta = g3 - c3 and psi = c1 - g1 - eta: exact, for every C. The spin phi is chosen by
:func:`turn_angle` (about sqrt(2 theta): a 0.5 degree tilt is a 7.6 degree spin between two
rolls of 9.9 mm for a 0.15 m ball). A correction with no tilt is a spin in place alone.

A ball that stands a little off p first rolls to p (the rotation of that roll is accounted
for), so the maneuver corrects the position too.
"""

from __future__ import annotations

from dataclasses import replace
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.errors import PlanningError
from sphere_common.robot import RobotParams
from sphere_common.rotations import quat_to_matrix, rot_z
from sphere_control.curves.ball import NoSpinTrace
from sphere_control.curves.plane import StraightPath
from sphere_control.maneuver import chain, Phase, Plan, spin_to
from sphere_control.planning import PlanOptions, time_phases
from sphere_control.timing import Profile

Vec = NDArray[np.float64]

#: A tilt smaller than this [rad] is left to the spin in place alone.
MIN_TILT = 1e-7
#: A ball closer than this to the goal's point [m] does not roll to it first.
MIN_OFFSET = 1e-6


def _rot_x(angle: float) -> Vec:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def zxz_angles(m: Vec) -> tuple[float, float, float]:
    """Return (a, b, c) with m = R_z(a) R_x(b) R_z(c), b in [0, pi].

    For b = 0 (or pi) a and c are not separate; a carries the whole turn and c = 0.
    """
    b = math.atan2(math.hypot(m[0, 2], m[1, 2]), m[2, 2])     # (acos loses small angles)
    if math.sin(b) < 1e-12:
        return math.atan2(m[1, 0], m[0, 0]) if m[2, 2] > 0 else math.atan2(-m[1, 0], m[0, 0]), \
            b, 0.0
    return math.atan2(m[0, 2], -m[1, 2]), b, math.atan2(m[2, 0], m[2, 1])


def rot_about(axis: Vec, angle: float) -> Vec:
    """Rotation matrix by ``angle`` about the unit ``axis`` (Rodrigues)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]],
                  [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def turn_angle(theta: float) -> float:
    """Return the spin phi [rad] between the rolls for a tilt ``theta`` [rad].

    What goes wrong while the maneuver runs grows with its motion, the spin phi and the rolls
    2 alpha with alpha phi ~ theta for small angles; phi = sqrt(2 theta) makes the sum least
    (for equal costs per radian of rolling and of spinning), so a correction of a few tenths
    of a degree is a spin of a few degrees and rolls of a few millimetres, and its errors
    shrink with it. At least theta (a tilt of theta needs phi >= theta), at most pi.
    """
    return float(min(math.pi, max(theta * (1.0 + 1e-9), math.sqrt(2.0 * theta))))


def decompose(correction: Vec, phi: float | None = None
              ) -> tuple[float, float, float, float]:
    """Return (eta, alpha, psi, phi) with correction = R_z(psi) R_a(-alpha) R_z(phi) R_a(alpha).

    a = R_z(eta) e_x; phi is :func:`turn_angle` of the tilt unless given. alpha = 0 (and
    eta = 0) when the correction has no tilt.
    """
    c1, theta, c3 = zxz_angles(correction)
    if theta < MIN_TILT:
        return 0.0, 0.0, math.atan2(correction[1, 0], correction[0, 0]), 0.0
    if phi is None:
        phi = turn_angle(theta)
    s = math.sin(theta / 2.0) / math.sin(abs(phi) / 2.0)
    if s > 1.0 + 1e-12:
        raise PlanningError(f'a turn of {math.degrees(phi):.1f} deg between the rolls cannot '
                            f'tilt the ball by {math.degrees(theta):.1f} deg')
    alpha = math.asin(min(1.0, s))
    g1, _, g3 = zxz_angles(_rot_x(-alpha) @ rot_z(phi) @ _rot_x(alpha))
    eta = g3 - c3
    return eta, alpha, c1 - g1 - eta, phi


def reorientation_phases(xy: ArrayLike, rq_m: Vec, point: ArrayLike, rq_f: Vec,
                         radius: float, profile: Profile = Profile()) -> list[Phase]:
    """Untimed phases from the ball at ``xy`` with ``rq_m`` to rest at ``point`` with ``rq_f``.

    :raises PlanningError: when there is nothing to do.
    """
    xy, p = np.asarray(xy, dtype=float), np.asarray(point, dtype=float)
    pieces = []
    rq = np.asarray(rq_m, dtype=float)
    if np.hypot(*(p - xy)) > MIN_OFFSET:
        line = StraightPath(tuple(xy), tuple(p))
        trace = NoSpinTrace(line, rq, radius)
        pieces.append((line, trace))
        rq = trace.rotation(np.array([line.end]))[0]
    eta, alpha, _, phi = decompose(rq_f @ rq.T)
    phases: list[Phase] = []
    if alpha > 0.0:
        d = np.array([math.sin(eta), -math.cos(eta)])     # a x z, a = (cos eta, sin eta, 0)
        out = StraightPath(tuple(p), tuple(p + alpha * radius * d))
        first = NoSpinTrace(out, rq, radius)
        rq_out = first.rotation(np.array([out.end]))[0]
        back = StraightPath(tuple(p + alpha * radius * d), tuple(p))
        pieces += [(out, first), (back, NoSpinTrace(back, rot_z(phi) @ rq_out, radius))]
    if pieces:
        phases = chain(pieces, rq_m, profile, rq_f)
    else:
        spin = spin_to('spin_end', p, rq, rq_f, profile)
        phases = [spin] if spin is not None else []
    if not phases:
        raise PlanningError('the ball is already in the required pose')
    return phases


def plan_reorientation(xy: ArrayLike, q_m: ArrayLike, point: ArrayLike, q_f: ArrayLike,
                       robot: RobotParams, options: PlanOptions,
                       min_duration: float = 0.0) -> Plan:
    """Plan the maneuver, at least ``min_duration`` [s] long.

    Time-optimal phases under ``robot``'s limits, as the planner's; slowed (the same shape) to
    ``min_duration`` when shorter.

    :raises PlanningError: when there is nothing to do.
    """
    rq_m = quat_to_matrix(np.asarray(q_m, dtype=float) / np.linalg.norm(q_m))
    rq_f = quat_to_matrix(np.asarray(q_f, dtype=float) / np.linalg.norm(q_f))
    phases = reorientation_phases(xy, rq_m, point, rq_f, robot.radius)
    options = replace(options, duration=None)
    plan = time_phases(phases, robot, options, (), True)
    if plan.duration < min_duration:
        plan = time_phases(phases, robot, replace(options, duration=min_duration), (), True)
    return plan
