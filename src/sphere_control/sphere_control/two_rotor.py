"""Driving the ball with two rotors when one has failed (pure; see docs/two_rotors.md).

With rotor c dead at zero speed relative to the shell, the gyrostatic momentum K = i (omega_a
n_a + omega_b n_b) lies in the plane of the two live axes: (K, e) = 0 for the unit normal e of
that plane (body axes). At zero momentum about the contact point (M = 0, the ball started from
rest: docs/model.md) Omega = -A(gamma)^-1 K, so the ball can only turn with angular velocities
that satisfy

    (A(gamma) Omega, e) = 0,   i.e.   (Omega, g(gamma)) = 0,   g = I e + D (e - (gamma, e) gamma),

one linear condition on Omega (A is symmetric). Two motions of the three-rotor plans keep it:

- **a straight roll without spin** (the law (4.7) on a straight line and a great circle of the
  ball): Omega = w h with h horizontal, so A Omega = w (I + D E) h and the condition is
  (h, f) = 0 with f = (I + D E) e. With gamma also perpendicular to h, h is along f x gamma:
  at every orientation the ball can roll straight along one line only, the horizontal part
  of f seen in the fixed frame (both ways). Rolling about h keeps h in the body, so the roll
  may go on for any length.
- **a spin in place** (4.6), K = -mu I gamma: the condition is (I gamma, e) = 0, so the ball can
  spin in place only while gamma lies on the great circle C = {gamma : (gamma, I e) = 0} of the
  body (the "turning circle"). A spin keeps gamma, so it stays on C.

A straight roll moves gamma along a great circle of the body, which meets C twice per turn:
from any orientation the ball reaches C by rolling straight less than pi R (forward or back).
A position goal (free final orientation) is therefore reached by at most three phases: roll
straight to C, spin in place until the one allowed line points at the goal, roll straight to
it (:func:`plan_two_rotor`). Every phase is one the three-rotor planner already times and
samples (:class:`sphere_control.maneuver.RollPhase`, :class:`~sphere_control.maneuver.SpinPhase`),
so the limits, the time-optimal law, the motor law and the tracking are those of any plan; the
dead rotor's planned speed is zero to round-off.

It fails (:class:`~sphere_common.errors.PlanningError`) only where a roll would be degenerate:
never for a balanced ball with distinct live axes (f is never vertical on C, since
(f, I e) = |I e|^2 + D (e, I e) > 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev as cheb
from numpy.typing import ArrayLike, NDArray

from sphere_common.errors import PlanningError
from sphere_common.robot import RobotParams
from sphere_common.rotations import quat_to_matrix, rot_z, wrap_angle
from sphere_control.control_law import aligned_rotation
from sphere_control.curves.ball import great_circle
from sphere_control.curves.connect import geodesic_angle
from sphere_control.curves.plane import PlanePath, StraightPath
from sphere_control.maneuver import heading_change, Phase, Plan, RollPhase, SpinPhase
from sphere_control.planning import PlanOptions, time_phases
from sphere_control.timing import Profile

Vec = NDArray[np.float64]

#: Rolls and spins shorter than this are left out [m] / [rad].
MIN_ROLL = 1e-9
MIN_SPIN = 1e-9
#: A turning roll keeps |(gamma, I e)| at least this share of |I e| (its forced spin grows as
#: the inverse of it) [-].
ARC_MARGIN = 0.08
#: Angles from the turning circle [rad] tried for the end of the turning roll.
END_ANGLES = (0.25, 0.5, 0.8, 1.1, 1.4, 1.8, 2.2, 2.6)
#: Candidate maneuvers timed for a full pose (the cheapest by a length estimate) [-].
TIMED_CANDIDATES = 3
#: Local full-pose corrections (:func:`local_pose_phases`): the loop sizes tried, in units of
#: the square root of the gap [-], and the orientations tried at each size.
LOOP_SCALES = (0.5, 1.0)
LOOP_STARTS = 6
#: A full pose is tried by :func:`local_pose_phases` when its gap (distance / R, heading
#: change and tilt, [rad]) is at most this; farther, loops are not shorter than the maneuver.
LOCAL_GAP = 0.6
#: Finite-difference step of the local searches [rad].
STEP = 1e-7
#: Chebyshev degree of each piece of a turning roll's plane path, and the piece length in
#: ball radii.
ARC_DEGREE = 24
ARC_PIECE = 0.25
_GAUSS = np.polynomial.legendre.leggauss(ARC_DEGREE)


@dataclass(frozen=True)
class LivePlane:
    """What two live rotors can do (body axes).

    :param dead: index of the dead rotor (0..2).
    :param e: unit normal of the plane of the live rotors' axes.
    :param f: (I + D E) e: a straight roll turns about an axis perpendicular to it.
    :param u: I e: the turning circle C is gamma perpendicular to it.
    """

    dead: int
    e: Vec
    f: Vec
    u: Vec

    def on_turning_circle(self, gamma: ArrayLike, tol: float = 1e-9) -> bool:
        """Whether the ball can spin in place with this gamma."""
        return abs(float(np.dot(self.u, gamma))) <= tol * float(np.linalg.norm(self.u))

    def roll_direction(self, gamma: ArrayLike) -> Vec:
        """Return the unit body direction of the one straight roll (or its opposite).

        The horizontal part of f at this gamma (perpendicular to gamma).
        """
        gamma = np.asarray(gamma, dtype=float)
        fh = self.f - np.dot(self.f, gamma) * gamma
        norm = float(np.linalg.norm(fh))
        if norm < 1e-12 * float(np.linalg.norm(self.f)):
            raise PlanningError('two rotors: f is vertical, every straight roll is allowed')
        return fh / norm


class TurningArc(PlanePath):
    """Plane path of a roll whose ball curve is a great-circle arc off the turning circle.

    The ball curve gamma(s) = cos(s/R) gamma0 + sin(s/R) w0 keeps the roll axis h =
    gamma x tau_b = w0 x gamma0 in the body; the two rotors then force the spin
    Omega_gamma = -(s'/R) (h, f) / (gamma, u) (module docstring), so by Lemma 1 (k_b = 0)
    the plane curvature is

        k_p(s) = -(h, f) / (R (gamma(s), u)) = kappa / cos(s/R - phi),

    with (gamma(s), u) = c cos(s/R - phi), kappa = -(h, f) / (R c). The heading integrates in
    closed form (the integral of the secant), psi(s) = psi0 + kappa R sgn (asinh tan(s/R - phi)
    - asinh tan(-phi)), sgn the sign of the cosine on the arc; the position is the integral
    of (cos psi, sin psi), piecewise Chebyshev (degree :data:`ARC_DEGREE`, exact to round-off).
    """

    def __init__(self, p0: ArrayLike, psi0: float, gamma0: Vec, w0: Vec, angle: float,
                 live: LivePlane, radius: float) -> None:
        self.radius = float(radius)
        self.end = float(radius * angle)
        self.psi0 = float(psi0)
        a, b = float(np.dot(gamma0, live.u)), float(np.dot(w0, live.u))
        self.c = float(np.hypot(a, b))
        self.phi = float(np.arctan2(b, a))
        h = np.cross(w0, gamma0)
        self.kappa = -float(np.dot(h, live.f)) / (self.radius * self.c)
        self.sgn = 1.0
        x = np.linspace(0.0, angle, 64) - self.phi
        cos = np.cos(x)
        if np.min(np.abs(cos)) <= 0 or np.ptp(np.sign(cos)) > 0:
            raise PlanningError('internal: a turning roll crosses the turning circle')
        self.sgn = float(np.sign(cos[0]))
        pieces = max(1, int(np.ceil(angle / ARC_PIECE)))
        self.edges = np.linspace(0.0, self.end, pieces + 1)
        self.p0 = np.asarray(p0, dtype=float)
        self._coef: list[tuple[Vec, Vec]] | None = None

    @property
    def coef(self) -> list[tuple[Vec, Vec]]:
        """Chebyshev coefficients of x(s) and y(s) on each piece (built when first needed)."""
        if self._coef is None:
            self._coef = []
            start = self.p0
            nodes = np.cos(np.pi * (np.arange(ARC_DEGREE + 1) + 0.5) / (ARC_DEGREE + 1))
            for lo, hi in zip(self.edges[:-1], self.edges[1:]):
                s = 0.5 * (lo + hi) + 0.5 * (hi - lo) * nodes
                psi = self._psi(s)
                cx = cheb.chebint(cheb.chebfit(nodes, np.cos(psi), ARC_DEGREE),
                                  scl=0.5 * (hi - lo), lbnd=-1.0, k=start[0])
                cy = cheb.chebint(cheb.chebfit(nodes, np.sin(psi), ARC_DEGREE),
                                  scl=0.5 * (hi - lo), lbnd=-1.0, k=start[1])
                self._coef.append((cx, cy))
                start = np.array([cheb.chebval(1.0, cx), cheb.chebval(1.0, cy)])
        return self._coef

    def end_state(self, rq0: Vec) -> tuple[Vec, Vec]:
        """Return the contact point and Rq at the arc's end (``rq0``: Rq at its start).

        The position by Gauss-Legendre quadrature of (cos psi, sin psi) on each piece (the
        Chebyshev pieces agree to round-off); the rotation in closed form: with the spin equal
        to psi' (a great circle of the ball, Lemma 1), Rq(s) = R_z(psi(s) - psi0) X(s) Rq0 with
        X the rotation by s / R about the fixed axis z x t0 (t0 the start's direction).
        """
        nodes, weights = _GAUSS
        p = self.p0.copy()
        for lo, hi in zip(self.edges[:-1], self.edges[1:]):
            psi = self._psi(0.5 * (lo + hi) + 0.5 * (hi - lo) * nodes)
            p = p + 0.5 * (hi - lo) * np.array([weights @ np.cos(psi), weights @ np.sin(psi)])
        axis = np.array([-np.sin(self.psi0), np.cos(self.psi0), 0.0])
        turn = float(self._psi(np.array([self.end]))[0]) - self.psi0
        return p, rot_z(turn) @ _axis_angle(axis, self.end / self.radius) @ rq0

    def _psi(self, s: Vec) -> Vec:
        x = s / self.radius - self.phi
        return self.psi0 + self.kappa * self.radius * self.sgn * (
            np.arcsinh(np.tan(x)) - np.arcsinh(np.tan(-self.phi)))

    def curvature(self, s: ArrayLike) -> Vec:
        """k_p(s) [1/m]."""
        return self.kappa / np.cos(np.asarray(s, dtype=float) / self.radius - self.phi)

    def jet(self, tau: ArrayLike) -> Vec:
        s = np.clip(np.atleast_1d(np.asarray(tau, dtype=float)), 0.0, self.end)
        out = np.empty((4, s.size, 2))
        k = np.clip(np.searchsorted(self.edges, s, side='right') - 1, 0, self.edges.size - 2)
        for j in np.unique(k):
            sel = k == j
            lo, hi = self.edges[j], self.edges[j + 1]
            x = (2.0 * s[sel] - lo - hi) / (hi - lo)
            cx, cy = self.coef[j]
            out[0, sel, 0] = cheb.chebval(x, cx)
            out[0, sel, 1] = cheb.chebval(x, cy)
        psi = self._psi(s)
        x = s / self.radius - self.phi
        kp = self.kappa / np.cos(x)
        dkp = self.kappa * np.sin(x) / (self.radius * np.cos(x) ** 2)
        t = np.stack([np.cos(psi), np.sin(psi)], axis=1)
        n = np.stack([-np.sin(psi), np.cos(psi)], axis=1)
        out[1] = t
        out[2] = kp[:, None] * n
        out[3] = dkp[:, None] * n - (kp ** 2)[:, None] * t
        return out


def live_plane(robot: RobotParams, dead: int) -> LivePlane:
    """Return the constraint of the two rotors other than ``dead``."""
    if dead not in (0, 1, 2):
        raise PlanningError(f'dead rotor must be 0, 1 or 2, got {dead!r}')
    n = np.asarray(robot.N, dtype=float)
    a, b = (n[k] for k in range(3) if k != dead)
    e = np.cross(a, b)
    norm = float(np.linalg.norm(e))
    if norm < 1e-9:
        raise PlanningError('two rotors: the live rotors are parallel')
    e = e / norm
    inertia = np.asarray(robot.I, dtype=float)
    return LivePlane(dead, e, (inertia + robot.D * np.eye(3)) @ e, inertia @ e)


def _roll(p0: Vec, rq: Vec, t_body: Vec, length: float, radius: float,
          profile: Profile) -> tuple[RollPhase, Vec, Vec]:
    """Return a straight roll of ``length`` along body direction ``t_body``, its end xy and Rq."""
    d = (rq @ t_body)[:2]
    d = d / np.linalg.norm(d)
    p1 = p0 + length * d
    path = StraightPath((float(p0[0]), float(p0[1])), (float(p1[0]), float(p1[1])))
    ball = great_circle(rq[2], -t_body, radius, path.end)
    end = np.array([path.end])
    rq_end = aligned_rotation(path.jet(end)[1], ball.jet(end)[0], ball.jet(end)[1])[0]
    return RollPhase(path, ball, profile), p1, rq_end


def _to_turning_circle(live: LivePlane, gamma: Vec, t_body: Vec) -> float:
    """Angle [rad] in [0, pi) to roll along ``t_body`` until gamma reaches the turning circle.

    Rolling by theta takes gamma to cos(theta) gamma - sin(theta) t_body (the contact point
    moves along the roll's direction over the shell).
    """
    return float(np.arctan2(np.dot(live.u, gamma), np.dot(live.u, t_body)) % np.pi)


def two_rotor_phases(goal: ArrayLike, live: LivePlane, robot: RobotParams, xy0: ArrayLike,
                     rq0: Vec, profile: Profile, forward: bool) -> list[Phase]:
    """Untimed phases from (xy0, rq0) at rest to the position ``goal``.

    :param forward: roll to the turning circle along +f (else along -f) seen from the start.
    """
    p0 = np.asarray(xy0, dtype=float)
    target = np.asarray(goal, dtype=float)
    rq = np.asarray(rq0, dtype=float)
    phases: list[Phase] = []
    radius = robot.radius
    gamma = rq[2]
    if not live.on_turning_circle(gamma):
        t_body = live.roll_direction(gamma) * (1.0 if forward else -1.0)
        length = radius * _to_turning_circle(live, gamma, t_body)
        if length > MIN_ROLL:
            roll, p0, rq = _roll(p0, rq, t_body, length, radius, profile)
            phases.append(roll)
    more, _, _ = _spin_and_roll(live, p0, rq, target, radius, profile)
    return phases + more


def _spin_and_roll(live: LivePlane, p0: Vec, rq: Vec, target: Vec, radius: float,
                   profile: Profile) -> tuple[list[Phase], Vec, Vec]:
    """On the turning circle: spin until the allowed line points at ``target``, roll there.

    Of the line's two ways the one with the smaller spin. Returns (phases, end xy, end Rq).
    """
    phases: list[Phase] = []
    away = np.asarray(target, dtype=float) - p0
    distance = float(np.hypot(*away))
    if distance <= MIN_ROLL:
        return phases, p0, rq
    fh = live.roll_direction(rq[2])
    d1 = (rq @ fh)[:2]
    turn = float(np.arctan2(d1[0] * away[1] - d1[1] * away[0], d1 @ away))
    sign = 1.0
    if abs(turn) > np.pi / 2:           # roll the other way along the line: a smaller spin
        turn, sign = float(wrap_angle(turn - np.pi)), -1.0
    if abs(turn) > MIN_SPIN:
        phases.append(SpinPhase('spin_start', (float(p0[0]), float(p0[1])), rq, turn, profile))
        rq = rot_z(turn) @ rq
    roll, p1, rq1 = _roll(p0, rq, sign * fh, distance, radius, profile)
    phases.append(roll)
    return phases, p1, rq1


def _turning_arc(live: LivePlane, p0: Vec, rq: Vec, target: Vec, radius: float
                 ) -> tuple[TurningArc, Vec]:
    """Return the plane path of the roll from (p0, rq) along a great circle to ``target``.

    Returns it and the unit direction w in which gamma leaves gamma0 (body).
    """
    g0 = rq[2]
    w = target - np.dot(target, g0) * g0
    w = w / np.linalg.norm(w)
    angle = float(np.arccos(np.clip(np.dot(g0, target), -1.0, 1.0)))
    d = (rq @ -w)[:2]                   # the contact point moves against gamma's motion
    return TurningArc(p0, float(np.arctan2(d[1], d[0])), g0, w, angle, live, radius), w


def _turning_roll(live: LivePlane, p0: Vec, rq: Vec, target: Vec, radius: float,
                  profile: Profile) -> tuple[RollPhase, Vec, Vec]:
    """Roll from (p0, rq) along the great-circle arc of the ball to gamma = ``target``.

    Both ends must be on one side of the turning circle; returns (phase, end xy, end Rq).
    """
    path, w = _turning_arc(live, p0, rq, target, radius)
    ball = great_circle(rq[2], w, radius, path.end)
    end = np.array([path.end])
    rq_end = aligned_rotation(path.jet(end)[1], ball.jet(end)[0], ball.jet(end)[1])[0]
    return RollPhase(path, ball, profile), path.jet(end)[0, 0], rq_end


def _arc_margin(live: LivePlane, g0: Vec, g1: Vec) -> float:
    """Smallest |(gamma, u)| / |u| on the great-circle arc from g0 to g1 (0 if it crosses)."""
    x = np.linspace(0.0, 1.0, 65)
    angle = np.arccos(np.clip(np.dot(g0, g1), -1.0, 1.0))
    if angle < 1e-12:
        return abs(float(np.dot(g0, live.u))) / float(np.linalg.norm(live.u))
    w = g1 - np.dot(g1, g0) * g0
    w = w / np.linalg.norm(w)
    gam = np.cos(angle * x)[:, None] * g0 + np.sin(angle * x)[:, None] * w
    dots = gam @ live.u / np.linalg.norm(live.u)
    if np.ptp(np.sign(dots)) > 0:
        return 0.0
    return float(np.min(np.abs(dots)))


def _axis_angle(axis: Vec, angle: float) -> Vec:
    """Rotation matrix by ``angle`` about unit ``axis``."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def _approach(live: LivePlane, goal: Vec, rqf: Vec, radius: float, sign: float
              ) -> tuple[Vec, Vec, float, Vec]:
    """Where the last straight roll to (goal, rqf) starts on the turning circle.

    Rolled back from the goal along ``sign`` times the allowed line until gamma reaches the
    circle. Returns (start xy, start Rq, length [m], body direction of travel at the start).
    """
    gf = rqf[2]
    t_end = sign * live.roll_direction(gf)          # travel direction at the goal (body)
    theta = float(np.arctan2(-np.dot(live.u, gf), np.dot(live.u, t_end)) % np.pi)
    d_fixed = rqf @ t_end
    h_fixed = rqf @ np.cross(gf, t_end)             # the roll's axis (fixed and body)
    rq_b = _axis_angle(h_fixed, -theta) @ rqf
    start = goal - radius * theta * d_fixed[:2]
    return start, rq_b, radius * theta, rq_b.T @ d_fixed


def _translate(live: LivePlane, p0: Vec, rq: Vec, target: Vec, radius: float,
               profile: Profile) -> tuple[list[Phase], Vec, Vec]:
    """On the turning circle, move to ``target`` and come back to the same gamma.

    Pairs of straight rolls of pi R (each takes gamma to its antipode on the circle) with the
    spins between them: a pair reaches any point within 2 pi R (two equal links).
    """
    phases: list[Phase] = []
    gap = np.asarray(target, dtype=float) - p0
    distance = float(np.hypot(*gap))
    if distance <= MIN_ROLL:
        return phases, p0, rq
    step = np.pi * radius
    pairs = int(np.ceil(distance / (2.0 * step * (1.0 - 1e-9))))
    chord = gap / pairs
    half = 0.5 * float(np.hypot(*chord))
    side = np.array([-chord[1], chord[0]]) / (2.0 * half)
    rise = float(np.sqrt(max(step * step - half * half, 0.0)))
    p = p0
    for k in range(pairs):
        a = p0 + k * chord
        mid = a + 0.5 * chord + rise * side
        for point in (mid, a + chord):
            more, p, rq = _spin_and_roll(live, p, rq, point, radius, profile)
            phases += more
    return phases, p, rq


def two_rotor_pose_phases(goal: ArrayLike, rqf: Vec, live: LivePlane, robot: RobotParams,
                          xy0: ArrayLike, rq0: Vec, profile: Profile) -> list[list[Phase]]:
    """Candidate untimed maneuvers from rest at (xy0, rq0) to the full pose (goal, rqf).

    Each: (off the turning circle if the start is on it) a turning roll along a great-circle
    arc of the ball to a point of the straight-roll circle through the approach's gamma, a
    straight roll along it onto the turning circle, the translation there (pairs of pi R rolls),
    a spin to the approach's heading and the last straight roll to the goal. Cheapest first by
    the length rolled plus R times the angles spun, each turning roll's length weighed by the
    inverse of its margin from the turning circle.
    """
    goal = np.asarray(goal, dtype=float)
    radius = robot.radius
    unit_u = live.u / np.linalg.norm(live.u)
    scored: list[tuple[float, list[Phase]]] = []
    for sign in (1.0, -1.0):
        p_b, rq_b, last, _ = _approach(live, goal, rqf, radius, sign)
        g_b = rq_b[2]
        t_b = live.roll_direction(g_b)
        p, rq = np.asarray(xy0, dtype=float), np.asarray(rq0, dtype=float)
        lead: list[Phase] = []
        side = float(np.dot(rq[2], unit_u))
        if abs(side) < ARC_MARGIN:          # on (or near) the circle: roll off it first
            t0 = live.roll_direction(rq[2])
            t0 = t0 if np.dot(t0, unit_u) <= 0 else -t0     # gamma moves along -t0
            roll, p, rq = _roll(p, rq, t0, 0.5 * radius, radius, profile)
            lead.append(roll)
            side = float(np.dot(rq[2], unit_u))
        for angle in END_ANGLES:
            theta = angle * float(np.sign(side) * np.sign(np.dot(t_b, unit_u)))
            g_end = np.cos(theta) * g_b + np.sin(theta) * t_b
            margin = _arc_margin(live, rq[2], g_end)
            if margin < ARC_MARGIN:
                continue
            phases = list(lead)
            arc_angle = float(np.arccos(np.clip(np.dot(rq[2], g_end), -1.0, 1.0)))
            p1, rq1 = p, rq
            if arc_angle > 1e-9:
                turning, p1, rq1 = _turning_roll(live, p, rq, g_end, radius, profile)
                phases.append(turning)
            # straight along the circle through g_b, back onto g_b
            t_body = float(np.sign(theta)) * (np.cos(theta) * t_b - np.sin(theta) * g_b)
            straight, p2, rq2 = _roll(p1, rq1, t_body, radius * abs(theta), radius, profile)
            phases.append(straight)
            moves, p3, rq3 = _translate(live, p2, rq2, p_b, radius, profile)
            phases += moves
            turn = heading_change(rq3, rq_b)
            if abs(turn) > MIN_SPIN:
                phases.append(SpinPhase('spin_end', (float(p3[0]), float(p3[1])), rq3,
                                        float(wrap_angle(turn)), profile))
            if last > MIN_ROLL:
                t_start = rq_b.T @ np.append((goal - p_b) / np.hypot(*(goal - p_b)), 0.0)
                final, _, _ = _roll(p3, rq_b, t_start, last, radius, profile)
                phases.append(final)
            cost = radius * arc_angle / (margin / ARC_MARGIN) ** 0.5 + sum(
                ph.path.length for ph in phases if isinstance(ph, RollPhase)) + radius * sum(
                abs(ph.angle) for ph in phases if isinstance(ph, SpinPhase))
            scored.append((cost, phases))
    if not scored:
        raise PlanningError('two rotors: no turning roll keeps clear of the turning circle')
    scored.sort(key=lambda item: item[0])
    return [phases for _, phases in scored]


def _arc_to(live: LivePlane, p0: Vec, rq: Vec, g1: Vec, radius: float, profile: Profile
            ) -> tuple[RollPhase, Vec, Vec] | None:
    """Return a turning roll from (p0, rq) to gamma = ``g1`` clear of the turning circle.

    None when the arc comes nearer the circle than :data:`ARC_MARGIN` (or has no length).
    """
    if not _arc_clear(live, rq[2], g1, radius):
        return None
    return _turning_roll(live, p0, rq, g1, radius, profile)


def _arc_clear(live: LivePlane, g0: Vec, g1: Vec, radius: float) -> bool:
    """Say whether the arc g0 -> g1 has a length and keeps :data:`ARC_MARGIN` off the circle."""
    return geodesic_angle(g0, g1) > MIN_ROLL / radius and _arc_margin(live, g0, g1) >= ARC_MARGIN


def _arc_end(live: LivePlane, p0: Vec, rq: Vec, g1: Vec, radius: float
             ) -> tuple[Vec, Vec] | None:
    """Return the end (contact point, Rq) of the roll :func:`_arc_to` would return, or None.

    Without building the roll's phase (the searches below call this thousands of times).
    """
    if not _arc_clear(live, rq[2], g1, radius):
        return None
    return _turning_arc(live, p0, rq, g1, radius)[0].end_state(rq)


def _jacobian(residual, x: Vec, r: Vec) -> Vec | None:
    """Return the forward-difference Jacobian of ``residual`` at x (r = residual(x)), or None.

    None when a step leaves the feasible set (``residual`` returned None there).
    """
    jac = np.empty((r.size, x.size))
    for j in range(x.size):
        dx = np.zeros(x.size)
        dx[j] = STEP
        moved = residual(x + dx)
        if moved is None:
            return None
        jac[:, j] = (moved - r) / STEP
    return jac


def _tangent_point(g0: Vec, rq: Vec, x: Vec) -> Vec:
    """Return the point of the body sphere reached from g0 along the geodesic with tangent x.

    ``x`` is (a, b) in the fixed frame's horizontal axes seen in the body (rq^T e_x, rq^T e_y):
    its direction the arc's, its length the arc's angle.
    """
    v = x[0] * rq[0] + x[1] * rq[1]      # (rows of rq: the fixed axes in body coordinates)
    angle = float(np.linalg.norm(v))
    if angle < 1e-15:
        return g0.copy()
    return np.cos(angle) * g0 + np.sin(angle) * v / angle


def _build(live: LivePlane, p0: Vec, rq: Vec, points: list[Vec], radius: float,
           profile: Profile) -> list[Phase]:
    """Return the turning rolls from (p0, rq) through the shell points ``points`` in turn."""
    phases: list[Phase] = []
    for g in points:
        arc = _arc_to(live, p0, rq, g, radius, profile)
        if arc is not None:
            phase, p0, rq = arc
            phases.append(phase)
    return phases


def _gap(goal: ArrayLike, rqf: Vec, xy0: ArrayLike, rq0: Vec, radius: float) -> float:
    """How far a full pose is [rad]: distance / R + heading change + tilt of gamma."""
    g0, gf = np.asarray(rq0)[2], np.asarray(rqf)[2]
    return float(np.hypot(*(np.asarray(goal, dtype=float) - np.asarray(xy0, dtype=float)))
                 / radius + abs(heading_change(np.asarray(rq0), np.asarray(rqf)))
                 + geodesic_angle(g0, gf))


def local_roll_phases(goal: ArrayLike, live: LivePlane, robot: RobotParams, xy0: ArrayLike,
                      rq0: Vec, profile: Profile, iterations: int = 12,
                      tol: float = 1e-9) -> list[Phase] | None:
    """One turning roll from rest at (xy0, rq0) to the position ``goal`` (free orientation).

    Off the turning circle the two rotors roll the ball along any great-circle arc of its
    shell (:class:`TurningArc`, with the spin they force): the arc's direction and angle
    (two numbers) move the contact point to any nearby point, to first order by R times the
    angle along the arc's direction. Newton's method on those two from the straight guess
    (direction to the goal, angle distance / R). For a correction of a few millimetres this
    is a roll of a few millimetres where :func:`two_rotor_phases` would roll to the turning
    circle and back (up to 2 pi R). None when the arc would come near the turning circle or
    Newton's method does not converge.
    """
    goal = np.asarray(goal, dtype=float)
    p0 = np.asarray(xy0, dtype=float)
    rq = np.asarray(rq0, dtype=float)
    radius = robot.radius
    g0 = rq[2]

    def residual(x: Vec) -> Vec | None:
        end = _arc_end(live, p0, rq, _tangent_point(g0, rq, x), radius)
        return None if end is None else end[0] - goal

    # (the contact point moves against gamma's motion over the shell)
    x = -(goal - p0) / radius
    for _ in range(iterations):
        r = residual(x)
        if r is None:
            return None
        if float(np.linalg.norm(r)) <= tol:
            return _build(live, p0, rq, [_tangent_point(g0, rq, x)], radius, profile)
        jac = _jacobian(residual, x, r)
        if jac is None:
            return None
        x = x - np.linalg.solve(jac, r)
    return None


def local_pose_phases(goal: ArrayLike, rqf: Vec, live: LivePlane, robot: RobotParams,
                      xy0: ArrayLike, rq0: Vec, profile: Profile, iterations: int = 40,
                      tol: float = 1e-9) -> list[Phase] | None:
    """Three turning rolls from rest at (xy0, rq0) to the full pose (goal, rqf), or None.

    The ball's shell point goes gamma0 -> gamma1 -> gamma2 -> gammaf along three great-circle
    arcs (each a :class:`TurningArc`); gamma1 and gamma2 (four numbers, in the tangent plane
    at gamma0) are found by Levenberg-Marquardt steps of least norm on the three conditions
    left, the contact point (two) and the heading (one) at gammaf. Near the goal these are
    small loops of the shell whose net effect is second order in their size (the Lie bracket
    of the two rolls the rotors allow: a loop enclosing the solid angle a turns the ball by
    about a), so the search starts from loops of the size that effect needs, in several
    orientations, and keeps the shortest solution. For a correction this replaces a whole
    maneuver (rolls of pi R on the turning circle) by three short rolls. None when the gap
    (:func:`_gap`) exceeds :data:`LOCAL_GAP`, every start fails or the arcs would come near the
    turning circle.
    """
    goal = np.asarray(goal, dtype=float)
    p0 = np.asarray(xy0, dtype=float)
    rq = np.asarray(rq0, dtype=float)
    rqf = np.asarray(rqf, dtype=float)
    radius = robot.radius
    g0, gf = rq[2], rqf[2]

    def points(x: Vec) -> list[Vec]:
        return [_tangent_point(g0, rq, x[:2]), _tangent_point(g0, rq, x[2:]), gf]

    def residual(x: Vec) -> Vec | None:
        p, r = p0, rq
        for g in points(x):
            if geodesic_angle(r[2], g) <= MIN_ROLL / radius:
                continue
            end = _arc_end(live, p, r, g, radius)
            if end is None:
                return None
            p, r = end
        return np.array([*(p - goal), radius * heading_change(r, rqf)])

    def length(x: Vec) -> float:
        g = [g0, *points(x)]
        return sum(geodesic_angle(a, b) for a, b in zip(g, g[1:]))

    gap = _gap(goal, rqf, p0, rq, radius)
    if gap > LOCAL_GAP:
        return None
    best: Vec | None = None
    for scale, k in ((scale, k) for scale in LOOP_SCALES for k in range(LOOP_STARTS)):
        size = max(scale * np.sqrt(gap), 1e-3)
        a = 2.0 * np.pi * k / LOOP_STARTS
        x = size * np.array([np.cos(a), np.sin(a), np.cos(a + 2.0), np.sin(a + 2.0)])
        r = residual(x)
        damping = 1e-3
        for _ in range(iterations):
            if r is None:
                break
            if float(np.linalg.norm(r)) <= tol * radius:
                if best is None or length(x) < length(best):
                    best = x
                break
            jac = _jacobian(residual, x, r)
            if jac is None:
                break
            # a damped step of least norm, kept only if it helps (near a closed loop the map
            # is second order: undamped Gauss-Newton steps overshoot)
            while damping < 1e6:
                step = jac.T @ np.linalg.solve(jac @ jac.T + damping * np.eye(3), r)
                trial = residual(x - step)
                if trial is not None and np.linalg.norm(trial) < np.linalg.norm(r):
                    x, r, damping = x - step, trial, max(damping / 10.0, 1e-9)
                    break
                damping *= 10.0
            else:
                break
    return None if best is None else _build(live, p0, rq, points(best), radius, profile)


def plan_two_rotor(goal: ArrayLike, robot: RobotParams, dead: int,
                   xy0: ArrayLike = (0.0, 0.0), q0: ArrayLike = (1.0, 0.0, 0.0, 0.0),
                   options: PlanOptions = PlanOptions(), qf: ArrayLike | None = None) -> Plan:
    """Plan from rest at (xy0, q0) to the position ``goal`` with rotor ``dead`` at zero speed.

    Free final orientation (``qf`` None): the shorter in time of the two ways to the turning
    circle (forward or back along the one line the ball can roll on), each: roll to the
    circle, spin in place to face the goal, roll straight to it (module docstring). With
    ``qf``: the shortest in time of the :data:`TIMED_CANDIDATES` cheapest maneuvers of
    :func:`two_rotor_pose_phases`. Timed as every plan is (``options.profile``, the robot's
    limits, ``options.motor_law``); a requested duration is kept when feasible.

    :raises PlanningError: when there is nothing to do, or nothing is feasible.
    """
    live = live_plane(robot, dead)
    q0 = np.asarray(q0, dtype=float)
    rq0 = quat_to_matrix(q0 / np.linalg.norm(q0))
    profile = Profile('cycloidal' if options.profile == 'topp' else options.profile)
    if qf is not None:
        qf = np.asarray(qf, dtype=float)
        rqf = quat_to_matrix(qf / np.linalg.norm(qf))
        candidates = two_rotor_pose_phases(goal, rqf, live, robot, xy0, rq0, profile)
        plans = [time_phases(c, robot, options, required_orientation=True)
                 for c in candidates[:TIMED_CANDIDATES]]
        local = local_pose_phases(goal, rqf, live, robot, xy0, rq0, profile)
        if local:
            plans.append(time_phases(local, robot, options, required_orientation=True))
        return min(plans, key=lambda plan: plan.duration)
    if np.hypot(*(np.asarray(goal, dtype=float) - np.asarray(xy0, dtype=float))) <= MIN_ROLL:
        raise PlanningError('the goal is where the ball is')
    best: Plan | None = None
    local = local_roll_phases(goal, live, robot, xy0, rq0, profile)
    if local:
        best = time_phases(local, robot, options)
    for forward in (True, False):
        phases = two_rotor_phases(goal, live, robot, xy0, rq0, profile, forward)
        plan = time_phases(phases, robot, options)
        if best is None or plan.duration < best.duration:
            best = plan
    assert best is not None
    return best


def live_speeds(robot: RobotParams, dead: int, k: ArrayLike) -> Vec:
    """Rotor speeds of the live rotors that give the momentum ``k`` (the dead one's: zero).

    Exact when ``k`` lies in the live plane; else its least-squares part in the plane.
    """
    n = np.asarray(robot.N, dtype=float)
    live = [j for j in range(3) if j != dead]
    coef, *_ = np.linalg.lstsq(robot.rotor_inertia * n[live].T, np.asarray(k, dtype=float),
                               rcond=None)
    w = np.zeros(3)
    w[live] = coef
    return w


def still_momentum(robot: RobotParams, dead: int, gamma: ArrayLike, m_body: ArrayLike,
                   dead_speed: float) -> tuple[Vec, float]:
    """Return the live rotors' momentum that keeps the ball from rolling, and its spin [rad/s].

    The ball's momentum about the contact point is m_body (body axes; zero when nothing
    pushed it), the dead rotor holds i omega_c n_c. With K = K_live + i omega_c n_c and
    Omega = A^-1 (m_body - K), the ball does not roll when Omega = sigma gamma, i.e.
    K_live = m_body - sigma I gamma - i omega_c n_c (A gamma = I gamma), and K_live must lie in
    the live plane: sigma = (m_body - i omega_c n_c, e) / (I gamma, e). With the dead rotor at
    rest and m_body = 0 this is the ball at rest; with a rotor stuck at a speed the ball can only
    spin in place (sigma != 0). On the turning circle ((I gamma, e) = 0) no spin holds it: sigma
    is then 0 and K_live the part of the target in the live plane.
    """
    plane = live_plane(robot, dead)
    gamma = np.asarray(gamma, dtype=float)
    k_dead = robot.rotor_inertia * dead_speed * np.asarray(robot.N, dtype=float)[dead]
    rest = np.asarray(m_body, dtype=float) - k_dead
    inertia = np.asarray(robot.I, dtype=float)
    denominator = float(np.dot(inertia @ gamma, plane.e))
    sigma = 0.0
    if abs(denominator) > 1e-3 * float(np.linalg.norm(inertia @ gamma)):
        sigma = float(np.dot(rest, plane.e)) / denominator
    k_live = rest - sigma * inertia @ gamma
    return k_live - np.dot(k_live, plane.e) * plane.e, sigma
