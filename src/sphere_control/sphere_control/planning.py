"""Top-level planning: waypoints or a paper example in, a timed :class:`Plan` out.

This is the pure API the node and the offline tool call. Choices (see the README):

- Free final orientation: the ball curve is ``no_spin`` (k_b = k_p: the ball rolls like a
  rubber ball, Omega_gamma = 0, the least rotor effort about the vertical) or ``great_circle``
  (k_b = 0, as in the paper's examples: the contact point stays on one great circle of the
  shell per piece, and the ball spins about the vertical at the rate s' k_p).
- Required final orientation (problem (3.2)): the rubber ball's roll with a spin spread along
  the path that makes it end in the required orientation
  (:mod:`sphere_control.curves.orientation`; several solutions, the shortest plan under the
  limits is kept). When none is found (a path barely longer than the minimum), one ball curve
  of the path's length from the initial to the final contact point
  (:mod:`sphere_control.curves.connect`) with spins at the ends, and the plan says so in its
  ``notes``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.errors import PlanningError
from sphere_common.polyline import ahead_of
from sphere_common.robot import RobotParams
from sphere_common.rotations import parse_quaternion, quat_to_matrix, rot_z
from sphere_control.control_law import aligned_rotation
from sphere_control.curves.ball import BallCurve, great_circle, NoSpinTrace, ReparamBall
from sphere_control.curves.connect import connecting_curves
from sphere_control.curves.orientation import CachedPath, corner_turns, NoConvergence
from sphere_control.curves.orientation import polish, spin_solutions, spin_traces
from sphere_control.curves.plane import CirclePath, PlanePath, SlalomPath
from sphere_control.curves.plane import SubPath
from sphere_control.curves.rounding import CompositePath, HermiteBlend
from sphere_control.curves.waypoints import clean_points, CORNER_TOLERANCE, PATH_MODES
from sphere_control.curves.waypoints import split_pieces
from sphere_control.maneuver import BallPiece, chain, MotionStart, Phase, Plan, RollPhase
from sphere_control.maneuver import schedule, SpinPhase
from sphere_control.motor import MOTOR_LAWS
from sphere_control.speed_law import InfeasibleStart, raw_duration, time_optimal
from sphere_control.timing import Profile, PROFILES

Vec = NDArray[np.float64]
BALL_CURVES = ('no_spin', 'great_circle')
EXAMPLES = ('circle', 'slalom')
ORIENTATION_METHODS = ('spread', 'wound')


@dataclass(frozen=True)
class PlanOptions:
    """How to plan.

    :param ball_curve: for a free final orientation, one of :data:`BALL_CURVES`.
    :param path_mode: one of ``auto``, ``smooth``, ``corners``, ``rounded``.
    :param corner_angle: turning angle that makes a corner in ``auto`` and ``rounded`` modes
        [rad].
    :param corner_tolerance: ``rounded`` mode: how far the path may pass from a corner
        waypoint [m].
    :param profile: law of motion, one of :data:`PROFILES`: ``topp`` (time-optimal under the
        limits, :mod:`sphere_control.speed_law`) or a fixed shape scaled to the worst point.
    :param motor_law: ``exact`` or ``paper`` voltages.
    :param duration: total duration [s], or None for the shortest feasible.
    :param orientation_method: for a required final orientation, one of
        :data:`ORIENTATION_METHODS`: ``spread`` (a spin spread along the roll) or ``wound``
        (the wound connecting ball curve with spins at the ends: the earlier planner).
    """

    ball_curve: str = 'no_spin'
    path_mode: str = 'auto'
    corner_angle: float = field(default=float(np.radians(30.0)))
    corner_tolerance: float = CORNER_TOLERANCE
    profile: str = 'topp'
    motor_law: str = 'exact'
    duration: float | None = None
    orientation_method: str = 'spread'

    def __post_init__(self) -> None:
        for name, value, allowed in (('ball_curve', self.ball_curve, BALL_CURVES),
                                     ('path_mode', self.path_mode, PATH_MODES),
                                     ('profile', self.profile, PROFILES),
                                     ('motor_law', self.motor_law, MOTOR_LAWS),
                                     ('orientation_method', self.orientation_method,
                                      ORIENTATION_METHODS)):
            if value not in allowed:
                raise PlanningError(f'{name} {value!r} is not one of {", ".join(allowed)}')
        if not (0 < self.corner_angle <= np.pi):
            raise PlanningError('corner_angle must be in (0, pi] rad')
        if not self.corner_tolerance > 0:
            raise PlanningError('corner_tolerance must be positive [m]')


def _tangent3(path: PlanePath, tau: float) -> Vec:
    r1 = path.jet(np.array([tau]))[1, 0]
    t = np.array([r1[0], r1[1], 0.0])
    return t / np.linalg.norm(t)


def _free_pieces(pieces: list[PlanePath], rq0: Vec, robot: RobotParams,
                 kind: str) -> list[tuple[PlanePath, BallCurve]]:
    """Ball curves for a free final orientation, turning at corners like a rubber ball."""
    out: list[tuple[PlanePath, BallCurve]] = []
    rq = rq0
    for path, turn in zip(pieces, corner_turns(pieces)):
        if turn:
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


def plan_pieces(pieces: list[PlanePath], robot: RobotParams, q0: ArrayLike,
                qf: ArrayLike | None, options: PlanOptions) -> Plan:
    """Plan a rest-to-rest maneuver along plane path pieces (corners between them)."""
    rq0 = quat_to_matrix(parse_quaternion(q0, 'initial orientation'))
    topp = options.profile == 'topp'
    # phases are built with a fixed shape; the time-optimal law replaces it below
    profile = Profile('cycloidal' if topp else options.profile)
    notes: tuple[str, ...] = ()
    if qf is None:
        phases = chain(_free_pieces(pieces, rq0, robot, options.ball_curve), rq0, profile)
    else:
        rqf = quat_to_matrix(parse_quaternion(qf, 'final orientation'))
        phases, notes = _required_phases(pieces, rq0, rqf, robot, profile, options)
    return time_phases(phases, robot, options, notes, qf is not None)


def time_phases(phases: list[Phase], robot: RobotParams, options: PlanOptions,
                notes: tuple[str, ...] = (), required_orientation: bool = False) -> Plan:
    """Return the plan of untimed phases.

    Each gets its law of motion (time-optimal, or the fixed profile) and its duration
    (:func:`sphere_control.maneuver.schedule`).
    """
    if options.profile == 'topp':
        timed = [time_optimal(robot, p, options.motor_law) for p in phases]
        phases = [phase for phase, _ in timed]
        notes += tuple(dict.fromkeys(note for _, note in timed if note))
    return replace(schedule(robot, phases, options.motor_law, options.duration), notes=notes,
                   required_orientation=required_orientation)


def _by_duration(candidates: list[list[Phase]], robot: RobotParams, options: PlanOptions
                 ) -> list[int]:
    """Return the candidates' indices, shortest duration under the limits first."""
    if options.profile == 'topp':
        durations = [sum(raw_duration(robot, p, options.motor_law) for p in c)
                     for c in candidates]
    else:
        durations = [schedule(robot, c, options.motor_law).duration for c in candidates]
    return [int(k) for k in np.argsort(durations, kind='stable')]


def _shortest(candidates: list[list[Phase]], robot: RobotParams, options: PlanOptions) -> int:
    """Return the index of the candidate with the shortest duration under the limits."""
    return _by_duration(candidates, robot, options)[0]


def _required_phases(pieces: list[PlanePath], rq0: Vec, rqf: Vec, robot: RobotParams,
                     profile: Profile, options: PlanOptions
                     ) -> tuple[list[Phase], tuple[str, ...]]:
    """Return untimed phases that end in rotation ``rqf``, and notes for the plan.

    ``orientation_method`` ``spread``: the rubber ball's roll with a spin spread along the path
    (:mod:`sphere_control.curves.orientation`), the candidate with the shortest duration; only
    when none is found, the wound connecting curves, and the note says why (a user asking for
    an orientation must learn that the plan is a slower kind). ``wound``: the connecting curves
    with the least spinning (the planner before the spread rolls, kept for comparison). The
    minimum-length rule is checked first, with its clear error.
    """
    lengths = np.array([p.end for p in pieces])
    hint = -(rq0.T @ _tangent3(pieces[0], 0.0))
    # raises with the minimum length when the path is too short for the contact point
    curves = connecting_curves(rq0[2, :], rqf[2, :], float(lengths.sum()), robot.radius, hint)
    offsets = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    wound = [chain([(p, BallPiece(curve, off, p.end)) for p, off in zip(pieces, offsets)],
                   rq0, profile, rqf) for curve in curves]
    if options.orientation_method == 'wound':
        return min(wound, key=_spin_cost), ()
    # the solver and the comparison evaluate the path again and again: remember its jets
    cached = [CachedPath(p, 64) for p in pieces]
    # candidates to 1e-6 rad (coarse trace), compared by duration; only the kept one is
    # polished to 1e-12 rad with the fine trace (the next one if its polish fails)
    densities, why = spin_solutions(cached, rq0, rqf, robot.radius, polished=False)

    def roll(paths: list[PlanePath], density, end: Vec | None = rqf) -> list[Phase]:
        traces, _ = spin_traces(paths, rq0, robot.radius, density)
        return chain(list(zip(paths, traces)), rq0, profile, end)

    if densities:
        # (unpolished, a candidate ends ~1e-6 off rqf: compared without the end check)
        order = _by_duration([roll(cached, d, None) for d in densities], robot, options)
        reasons = []
        for k in order:
            try:
                return roll(pieces, polish(cached, rq0, rqf, robot.radius, densities[k])), ()
            except NoConvergence as exc:
                reasons.append(str(exc))
        why = '; '.join(sorted(set(reasons + ([why] if why else []))))
    note = (f'no spin spread along the path reaches the required orientation ({why}); '
            'planned with a wound ball curve and spins in place, which is slower')
    return wound[_shortest(wound, robot, options)], (note,)


def _spin_cost(phases: list[Phase]) -> float:
    return float(sum(abs(p.angle) for p in phases
                     if isinstance(p, SpinPhase) and p.kind in ('spin_start', 'spin_end')))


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
    pieces = split_pieces(points, options.path_mode, options.corner_angle,
                          options.corner_tolerance)
    return plan_pieces(pieces, robot, q0, qf, options)


#: A ball slower than this [m/s] is planned for from rest (nothing to keep moving).
MIN_MOVING_SPEED = 1e-3
#: A spin about the vertical above this [rad/s] cannot be taken over: the new plan's roll
#: starts without one, so the rotor speeds would jump.
MAX_TAKEOVER_SPIN = 0.05
#: Where the connecting curve from the moving ball joins the new path: this far along it past
#: the ball's nearest point (at least JOIN_MIN [m], JOIN_TIME [s] at the ball's speed, and
#: twice the ball's distance from the path), at most JOIN_SHARE of the path's first piece.
JOIN_MIN = 0.05
JOIN_TIME = 0.5
JOIN_SHARE = 0.5
#: Joins tried, as multiples of the first (until the limits can be kept from the ball's speed).
JOIN_FACTORS = (1.0, 2.0, 4.0, 8.0)
#: Before turning onto the new path the ball may first roll on along its own for these
#: times [s] at its speed (where it can brake within the limits it already keeps), at most
#: LEAD_SHARE of what is left of that path.
LEAD_TIMES = (0.25, 0.5, 1.0)
LEAD_SHARE = 0.8
#: The new path may leave in a direction at most this far from the ball's motion [rad].
MAX_JOIN_TURN = float(np.radians(90.0))


def plan_from_motion(points: ArrayLike, robot: RobotParams, start: MotionStart,
                     qf: ArrayLike | None = None, options: PlanOptions = PlanOptions()) -> Plan:
    """Plan from a rolling ball to rest at the last waypoint, without stopping it first.

    The momentum about the contact point is zero in every plan (M = 0), so a ball rolling
    along a plan is the same inverse problem as a resting one with a non-zero Omega, and the
    law (4.7) gives the rotors' momentum K = -A(gamma) Omega from the new motion as from any
    other. The new contact path starts at the ball's contact point, tangent to its velocity and
    with its path's curvature: a connecting curve (the corner blend of
    :mod:`sphere_control.curves.rounding`: quintic Hermite, matching position, tangent and
    curvature at both ends) joins the waypoints' path a little ahead of the ball's nearest
    point on it (:data:`JOIN_MIN`, :data:`JOIN_TIME`), and the rest is planned as usual (corners,
    a required final orientation). The first roll's time-optimal law starts at the ball's
    speed (:func:`sphere_control.speed_law.time_optimal`), so Omega, and with it the rotor
    speeds, continue those of the motion the ball has.

    :param start: the ball's state where the new plan takes over (no spin about the vertical:
        at most :data:`MAX_TAKEOVER_SPIN`).
    :raises PlanningError: when the ball cannot be taken over at speed: it is not moving, it
        spins, the path ends behind it or turns back from its motion, or the limits cannot be
        kept from its speed; the caller then stops the ball first.
    """
    if options.profile != 'topp':
        raise PlanningError(f'only the time-optimal law starts at speed (profile is '
                            f'{options.profile!r})')
    if qf is None and options.ball_curve != 'no_spin':
        raise PlanningError('only the no_spin ball curve is taken over at speed')
    velocity = np.asarray(start.velocity, dtype=float)
    speed = float(np.hypot(*velocity))
    if speed < MIN_MOVING_SPEED:
        raise PlanningError(f'the ball is not moving ({speed:.2g} m/s)')
    if abs(start.spin) > MAX_TAKEOVER_SPIN:
        raise PlanningError(f'the ball spins at {start.spin:.3g} rad/s about the vertical')
    tangent = velocity / speed
    pts = clean_points(points)
    ahead = start.ahead
    leads = [0.0] + [t * speed for t in LEAD_TIMES if ahead is not None
                     and t * speed <= LEAD_SHARE * ahead.end]
    why = ''
    for lead in leads:
        if lead > 0.0:
            prefix = SubPath(ahead, 0.0, lead)
            here, tan, curv = ahead.jet(np.array([lead]))[:3, 0]
        else:
            prefix, here = None, np.asarray(start.position, dtype=float)
            tan, curv = tangent, np.asarray(start.curvature, dtype=float)
        rest, gap = ahead_of(here, pts)
        if len(rest) < 2 or np.hypot(*(rest[-1] - here)) < JOIN_MIN:
            raise PlanningError('the path ends at or behind the ball')
        pieces = split_pieces(rest, options.path_mode, options.corner_angle,
                              options.corner_tolerance)
        base = max(JOIN_MIN, JOIN_TIME * speed, 2.0 * gap)
        for factor in JOIN_FACTORS:     # a longer connecting curve bends less
            join = min(factor * base, JOIN_SHARE * pieces[0].end)
            try:
                return _plan_joined(pieces, join, prefix, (here, tan, curv), start.rotation,
                                    robot, speed, qf, options)
            except InfeasibleStart as exc:
                why = str(exc)
            if join >= JOIN_SHARE * pieces[0].end:
                break
    raise PlanningError(f'{why}: the ball would have to stop first')


def _plan_joined(pieces: list[PlanePath], join: float, prefix: PlanePath | None,
                 start_jet: tuple[Vec, Vec, Vec], rotation: Vec, robot: RobotParams,
                 speed: float, qf: ArrayLike | None, options: PlanOptions) -> Plan:
    """Return the plan of :func:`plan_from_motion` for one way of joining the new path.

    :param join: the join's distance along the new path's first piece [m].
    :param prefix: the stretch of the ball's own path rolled first, or None.
    :param start_jet: position, unit tangent and r_ss where the connecting curve starts.
    :raises InfeasibleStart: when the limits cannot be kept from the ball's speed.
    """
    first = pieces[0]
    at = first.jet(np.array([join]))[:3, 0]
    turn = float(np.arccos(np.clip(start_jet[1] @ at[1], -1.0, 1.0)))
    if turn > MAX_JOIN_TURN:
        raise PlanningError(f'the new path leaves {np.degrees(turn):.0f} degrees from the '
                            "ball's motion")
    connector = HermiteBlend(np.array(start_jet), at)
    parts = ([prefix] if prefix is not None else []) + [
        connector, SubPath(first, join, first.end - join)]
    return _plan_moving([CompositePath(parts)] + pieces[1:], rotation, robot, speed, qf,
                        options)


def _plan_moving(pieces: list[PlanePath], rotation: Vec, robot: RobotParams, speed: float,
                 qf: ArrayLike | None, options: PlanOptions) -> Plan:
    """Plan ``pieces`` from a ball rolling along the first one's start at ``speed``.

    :raises InfeasibleStart: when the limits cannot be kept from the ball's speed.
    """
    rq0 = np.asarray(rotation, dtype=float)
    profile = Profile('cycloidal')
    notes: tuple[str, ...] = ()
    if qf is None:
        phases = chain(_free_pieces(pieces, rq0, robot, 'no_spin'), rq0, profile)
    else:
        rqf = quat_to_matrix(parse_quaternion(qf, 'final orientation'))
        phases, notes = _required_phases(pieces, rq0, rqf, robot, profile, options)
    if not isinstance(phases[0], RollPhase):
        raise PlanningError('the plan from the moving ball would start by spinning in place')
    first_phase, note = time_optimal(robot, phases[0], options.motor_law, start_speed=speed)
    timed = [first_phase] + [time_optimal(robot, p, options.motor_law)[0] for p in phases[1:]]
    notes += (note,) if note else ()
    plan = schedule(robot, timed, options.motor_law)
    return replace(plan, notes=notes, required_orientation=qf is not None)


#: A goal from rest may start with a lead-in (:func:`plan_lead_in`): at most this many ball
#: radii of its path's first piece, timed on a grid of LEAD_IN_GRID intervals with the limits
#: checked at LEAD_IN_SAMPLES samples (LEAD_IN_ROUNDS of derating) and LEAD_IN_LIMIT_SAMPLES
#: refined LEAD_IN_REFINE times near the peaks (the schedule, which scales the time so that
#: they hold).
LEAD_IN_RADII = 10.0
LEAD_IN_GRID = 200
LEAD_IN_SAMPLES = 400
LEAD_IN_ROUNDS = 1
LEAD_IN_LIMIT_SAMPLES = 201
LEAD_IN_REFINE = 4


def plan_lead_in(points: ArrayLike, robot: RobotParams, q0: ArrayLike = (1.0, 0.0, 0.0, 0.0),
                 options: PlanOptions = PlanOptions()) -> Plan:
    """Plan a quick first stretch of a goal from rest: the start of its path, rest to rest.

    A goal's first command need not wait for its whole plan. The lead-in rolls the first
    min(L, LEAD_IN_RADII R) of the path's first piece like a rubber ball (no spin about the
    vertical; the geometry is the whole plan's over that stretch, its rotation too), timed
    time-optimally on a coarse grid (a per cent or so slower than the fine one, every limit
    held: the schedule checks them). Planning it costs what that stretch costs, not what the
    path does: ~10-20 ms here, against 60-300 ms for a whole 1,000-pose path. While it runs,
    :func:`plan_continuation` plans the rest from where the lead-in will have the ball and
    takes over at speed; if that cannot be done, the lead-in ends at rest on the path.

    :param points: the goal's waypoints (n, 2), from the ball's position.
    :raises PlanningError: for a path that cannot be planned (as :func:`plan_waypoints`).
    """
    if options.profile != 'topp':
        raise PlanningError(f'a lead-in is timed by the time-optimal law (profile is '
                            f'{options.profile!r})')
    pieces = split_pieces(points, options.path_mode, options.corner_angle,
                          options.corner_tolerance)
    first = pieces[0]
    stretch = SubPath(first, 0.0, min(first.end, LEAD_IN_RADII * robot.radius))
    rq0 = quat_to_matrix(parse_quaternion(q0, 'initial orientation'))
    phases = chain([(stretch, NoSpinTrace(stretch, rq0, robot.radius))], rq0,
                   Profile('cycloidal'))
    timed = [time_optimal(robot, p, options.motor_law, LEAD_IN_GRID, samples=LEAD_IN_SAMPLES,
                          rounds=LEAD_IN_ROUNDS)[0] for p in phases]
    return schedule(robot, timed, options.motor_law, samples=LEAD_IN_LIMIT_SAMPLES,
                    refine=LEAD_IN_REFINE)


def plan_continuation(points: ArrayLike, robot: RobotParams, start: MotionStart,
                      along: float, qf: ArrayLike | None = None,
                      options: PlanOptions = PlanOptions()) -> Plan:
    """Plan the rest of a goal from its lead-in's rolling ball, on the same path.

    :param points: the waypoints the lead-in was planned from (its path is their first
        piece's start).
    :param start: the lead-in's motion where this plan takes over (:meth:`Plan.motion_at`).
    :param along: the arc length there along the path's first piece [m].
    :raises PlanningError: when it cannot take over at speed (the lead-in then ends at rest).

    The ball rolls on along the very path it is on (no connecting curve): the rest of the
    first piece, then the other pieces, the first roll's time-optimal law starting at the
    ball's speed, as :func:`plan_from_motion` does.
    """
    if options.profile != 'topp':
        raise PlanningError(f'only the time-optimal law starts at speed (profile is '
                            f'{options.profile!r})')
    speed = float(np.hypot(*np.asarray(start.velocity, dtype=float)))
    if speed < MIN_MOVING_SPEED:
        raise PlanningError(f'the ball is not moving ({speed:.2g} m/s)')
    pieces = split_pieces(points, options.path_mode, options.corner_angle,
                          options.corner_tolerance)
    first = pieces[0]
    if not 0.0 <= along < first.end - 1e-9:
        raise PlanningError(f'the lead-in is {along:.3f} m along a {first.end:.3f} m first '
                            'piece: at its end')
    gap = float(np.linalg.norm(first.jet(np.array([along]))[0, 0] - start.position))
    if gap > 1e-6:
        raise PlanningError(f'internal: the lead-in is {gap:.3g} m off its path')
    rest = [SubPath(first, along, first.end - along)] + pieces[1:]
    try:
        return _plan_moving(rest, start.rotation, robot, speed, qf, options)
    except InfeasibleStart as exc:
        raise PlanningError(f'{exc}: the lead-in ends at rest first') from exc


def plan_rest(points: ArrayLike, robot: RobotParams, rotation: ArrayLike, along: float,
              options: PlanOptions = PlanOptions()) -> Plan:
    """Plan the rest of a goal from rest where its lead-in ends (free final orientation).

    :param points: the waypoints the lead-in was planned from.
    :param rotation: the ball's rotation Rq (body -> fixed) at the lead-in's end.
    :param along: the lead-in's length along the path's first piece [m]; at the piece's end
        (a corner) the plan turns there and goes on as the whole plan would (the same turn
        like a rubber ball, :func:`_free_pieces`), else it rolls on along the first piece.
    :raises PlanningError: when the lead-in ends at the path's end (nothing is left).
    """
    pieces = split_pieces(points, options.path_mode, options.corner_angle,
                          options.corner_tolerance)
    first = pieces[0]
    rq = np.asarray(rotation, dtype=float)
    if along < first.end - 1e-9:
        rest, turned = [SubPath(first, along, first.end - along)] + pieces[1:], rq
    elif len(pieces) > 1:
        rest, turned = pieces[1:], rot_z(corner_turns(pieces)[1]) @ rq
    else:
        raise PlanningError('the lead-in ends at the end of the path')
    profile = Profile('cycloidal' if options.profile == 'topp' else options.profile)
    return time_phases(chain(_free_pieces(rest, turned, robot, options.ball_curve), rq,
                             profile), robot, options)


def warm_up(robot: RobotParams, options: PlanOptions = PlanOptions()) -> float:
    """Plan a small goal the ways a goal may be planned; return the time it took [s].

    The planner's compiled kernels (the phase-plane passes, the spline pieces and their arc
    length) are compiled at their first call, or loaded from numba's cache: seconds on a
    first start, which a node does here on its worker at start-up rather than at its first
    goal (whose first command would wait).
    """
    import time
    clock = time.perf_counter()
    points = np.array([[0.0, 0.0], [0.3, 0.05], [0.6, 0.0], [0.9, 0.1]])
    lead = plan_lead_in(points, robot, options=options)
    start = lead.motion_at(0.5 * lead.duration)
    if start is not None:
        try:
            plan_continuation(points, robot, start, start.along, options=options)
            plan_from_motion(points + [0.0, 0.05], robot, start, options=options)
        except PlanningError:       # (a robot too weak for this goal: warm enough)
            pass
    return time.perf_counter() - clock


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
