"""Top-level planning: waypoints or a paper example in, a timed :class:`Plan` out.

This is the pure API the node and the offline tool call. Choices (see the README):

- Free final orientation: the ball curve is ``no_spin`` (k_b = k_p: the ball rolls like a
  rubber ball, Omega_gamma = 0, the least rotor effort about the vertical) or ``great_circle``
  (k_b = 0, as in the paper's examples: the contact point stays on one great circle of the
  shell per piece, and the ball spins about the vertical at the rate s' k_p).
- Required final orientation (problem (3.2)): one ball curve of the whole path's length from
  the initial to the final contact point (:mod:`sphere_control.curves.connect`), split at the
  corners; a spin aligns the tangents first and another sets the final heading.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.errors import PlanningError
from sphere_common.robot import RobotParams
from sphere_common.rotations import parse_quaternion, quat_to_matrix, rot_z
from sphere_control.control_law import aligned_rotation
from sphere_control.curves.ball import BallCurve, great_circle, NoSpinTrace, ReparamBall
from sphere_control.curves.connect import connecting_curves
from sphere_control.curves.plane import CirclePath, PlanePath, SlalomPath
from sphere_control.curves.waypoints import PATH_MODES, split_pieces
from sphere_control.maneuver import BallPiece, chain, Phase, Plan, RollPhase
from sphere_control.maneuver import schedule, SpinPhase
from sphere_control.motor import MOTOR_LAWS
from sphere_control.timing import Profile, PROFILES

Vec = NDArray[np.float64]
BALL_CURVES = ('no_spin', 'great_circle')
EXAMPLES = ('circle', 'slalom')


@dataclass(frozen=True)
class PlanOptions:
    """How to plan.

    :param ball_curve: for a free final orientation, one of :data:`BALL_CURVES`.
    :param path_mode: one of ``auto``, ``smooth``, ``corners``.
    :param corner_angle: turning angle that makes a corner in ``auto`` mode [rad].
    :param profile: law of motion, one of :data:`PROFILES`.
    :param motor_law: ``exact`` or ``paper`` voltages.
    :param duration: total duration [s], or None for the shortest feasible.
    """

    ball_curve: str = 'no_spin'
    path_mode: str = 'auto'
    corner_angle: float = field(default=float(np.radians(30.0)))
    profile: str = 'cycloidal'
    motor_law: str = 'exact'
    duration: float | None = None

    def __post_init__(self) -> None:
        for name, value, allowed in (('ball_curve', self.ball_curve, BALL_CURVES),
                                     ('path_mode', self.path_mode, PATH_MODES),
                                     ('profile', self.profile, PROFILES),
                                     ('motor_law', self.motor_law, MOTOR_LAWS)):
            if value not in allowed:
                raise PlanningError(f'{name} {value!r} is not one of {", ".join(allowed)}')
        if not (0 < self.corner_angle <= np.pi):
            raise PlanningError('corner_angle must be in (0, pi] rad')


def _tangent3(path: PlanePath, tau: float) -> Vec:
    r1 = path.jet(np.array([tau]))[1, 0]
    t = np.array([r1[0], r1[1], 0.0])
    return t / np.linalg.norm(t)


def _free_pieces(pieces: list[PlanePath], rq0: Vec, robot: RobotParams,
                 kind: str) -> list[tuple[PlanePath, BallCurve]]:
    """Ball curves for a free final orientation, turning at corners like a rubber ball."""
    out: list[tuple[PlanePath, BallCurve]] = []
    rq = rq0
    for k, path in enumerate(pieces):
        if k > 0:
            before, after = _tangent3(pieces[k - 1], pieces[k - 1].end), _tangent3(path, 0.0)
            turn = np.arctan2(before[0] * after[1] - before[1] * after[0], before @ after)
            rq = rot_z(turn) @ rq
        ball: BallCurve
        if kind == 'no_spin':
            ball = NoSpinTrace(path, rq, robot.radius)
        else:
            direction = -(rq.T @ _tangent3(path, 0.0))
            ball = great_circle(rq[2, :], direction, robot.radius, path.end)
        out.append((path, ball))
        r_end, g_end = path.jet(np.array([path.end])), ball.jet(np.array([path.end]))
        rq = aligned_rotation(r_end[1], g_end[0], g_end[1])[0]
    return out


def _spin_cost(phases: list[Phase]) -> float:
    return float(sum(abs(p.angle) for p in phases
                     if isinstance(p, SpinPhase) and p.kind in ('spin_start', 'spin_end')))


def plan_pieces(pieces: list[PlanePath], robot: RobotParams, q0: ArrayLike,
                qf: ArrayLike | None, options: PlanOptions) -> Plan:
    """Plan a rest-to-rest maneuver along plane path pieces (corners between them)."""
    rq0 = quat_to_matrix(parse_quaternion(q0, 'initial orientation'))
    profile = Profile(options.profile)
    if qf is None:
        phases = chain(_free_pieces(pieces, rq0, robot, options.ball_curve), rq0, profile)
    else:
        rqf = quat_to_matrix(parse_quaternion(qf, 'final orientation'))
        lengths = np.array([p.end for p in pieces])
        offsets = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
        hint = -(rq0.T @ _tangent3(pieces[0], 0.0))
        best: list[Phase] | None = None
        for curve in connecting_curves(rq0[2, :], rqf[2, :], float(lengths.sum()),
                                       robot.radius, hint):
            pairs = [(p, BallPiece(curve, off, p.end)) for p, off in zip(pieces, offsets)]
            candidate = chain(pairs, rq0, profile, rqf)
            if best is None or _spin_cost(candidate) < _spin_cost(best):
                best = candidate
        assert best is not None
        phases = best
    return schedule(robot, phases, options.motor_law, options.duration)


def plan_waypoints(points: ArrayLike, robot: RobotParams,
                   q0: ArrayLike = (1.0, 0.0, 0.0, 0.0), qf: ArrayLike | None = None,
                   options: PlanOptions = PlanOptions()) -> Plan:
    """Plan from rest at the first waypoint to rest at the last.

    :param points: (n, 2) waypoints in the fixed frame [m].
    :param robot: robot parameters (limits included).
    :param q0: initial orientation (w, x, y, z), body -> fixed.
    :param qf: required final orientation, or None for a free one.
    :param options: see :class:`PlanOptions`.
    :raises PlanningError: with a one-line reason for every input that cannot be planned.
    """
    pieces = split_pieces(points, options.path_mode, options.corner_angle)
    return plan_pieces(pieces, robot, q0, qf, options)


def example_phase(name: str, radius: float) -> tuple[RollPhase, Vec]:
    """Return the paper's example roll (Sec. 5.1 circle or 5.2 slalom) and its start rotation.

    Both use the ball curve (5.1)/(5.3), gamma(s) = (sin(s/R), cos(s/R), 0), and the law
    sin^2(pi t / 2) of (5.4)/(5.11) over duration 1.
    """
    if name not in EXAMPLES:
        raise PlanningError(f'unknown example {name!r}; use one of {", ".join(EXAMPLES)}')
    path: PlanePath
    if name == 'circle':
        path = CirclePath(radius=0.5, end=np.pi)
        ball: BallCurve = great_circle([0.0, 1.0, 0.0], [1.0, 0.0, 0.0], radius, path.end)
    else:
        path = SlalomPath(rho=2.0, nu=1.0, periods=2.0)
        ball = ReparamBall(great_circle([0.0, 1.0, 0.0], [1.0, 0.0, 0.0], radius,
                                        path.length), path)
    r, g = path.jet(np.array([0.0])), ball.jet(np.array([0.0]))
    rq0 = aligned_rotation(r[1], g[0], g[1])[0]
    return RollPhase(path, ball, Profile('sin2')), rq0


def plan_example(name: str, robot: RobotParams, motor_law: str = 'exact') -> Plan:
    """Return the paper's example as a one-phase plan of duration 1 (limits are checked)."""
    phase, _ = example_phase(name, robot.radius)
    return schedule(robot, [phase], motor_law, duration=1.0)
