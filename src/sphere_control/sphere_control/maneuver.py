"""The rest-to-rest maneuver of Sec. 4.2 (problem (3.2)): phases, timing and sampling.

A plan is a sequence of phases, each starting and ending at rest (but the first, when the plan
takes over from a moving ball: :func:`sphere_control.planning.plan_from_motion`):

- ``spin_start``: spin in place (4.6) about the vertical so that the tangent of the ball curve
  and of the plane path agree (Remark after (4.5)); also used at the corners of a polyline.
- ``roll``: roll along a plane path and a ball curve of the same length with the law
  (4.7)/(5.9) and a law of motion with tau' = 0 at both ends (4.10).
- ``spin_end``: spin in place to the required final heading.

All phases keep the momentum about the contact point at zero (M = 0), so the ball is at rest
whenever the rotors are.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.errors import PlanningError
from sphere_common.robot import RobotParams
from sphere_common.rotations import matrix_to_quat, rot_z, wrap_angle
from sphere_control.control_law import aligned_rotation, roll_angular_velocity
from sphere_control.control_law import roll_momentum, RollJets, spin_momentum
from sphere_control.curves.ball import BallCurve, NoSpinTrace
from sphere_control.curves.jets import Stretch
from sphere_control.curves.plane import PlanePath, SubPath
from sphere_control.motor import voltage_terms
from sphere_control.timing import DurationBound, min_duration, Profile

Vec = NDArray[np.float64]
PHASES = ('spin_start', 'roll', 'spin_end')

#: Spins smaller than this [rad] are left out.
MIN_SPIN = 1e-12
#: Samples per phase used to find the shortest feasible duration (refined near the peaks,
#: see :func:`phase_bound`).
LIMIT_SAMPLES = 801
#: Samples whose load is at least this fraction of the largest are refined.
REFINE_LOAD = 0.5
#: Subdivisions of each refined sample interval.
REFINE_FACTOR = 16
#: A phase from a moving start keeps its own duration; its limit check may find it short by
#: this share (its start may be 1 % over the limits: speed_law.START_TOLERANCE) [-].
MOVING_START_SLACK = 0.01


@dataclass(frozen=True)
class MotionStart:
    """A rolling ball's state where a new plan takes over from it (fixed frame).

    :param position: contact point (x, y) [m]; :param rotation: Rq, body -> fixed (3, 3).
    :param velocity: the contact point's velocity (2,) [m/s] (its direction the path's
        tangent there).
    :param curvature: r_ss (2,) of the path it rolls along there [1/m] (the new path starts
        with it, so that the curvature is continuous).
    :param spin: angular velocity about the vertical [rad/s] (0 for a rubber-ball roll).
    :param ahead: the rest of the path the ball rolls along (from its contact point, by arc
        length), or None: the new plan may roll on along it before it turns off.
    :param along: the contact point's parameter on the path of the phase it rolls in.
    """

    position: Vec
    rotation: Vec
    velocity: Vec
    curvature: Vec
    spin: float = 0.0
    ahead: PlanePath | None = None
    along: float = 0.0


@dataclass(frozen=True)
class PhaseState:
    """Planned state at n instants of one phase (all arrays have n rows).

    :param position: contact point (x, y) in the fixed frame [m].
    :param rotation: Rq, body -> fixed (n, 3, 3).
    :param omega: body angular velocity [rad/s]; :param domega: its derivative [rad/s^2].
    :param momentum: gyrostatic momentum K [N m s]; :param dmomentum: K' [N m].
    :param speed: speed of the ball centre [m/s].
    """

    position: Vec
    rotation: Vec
    omega: Vec
    domega: Vec
    momentum: Vec
    dmomentum: Vec
    speed: Vec


class BallPiece(Stretch, BallCurve):
    """The part [offset, offset + end] of a longer ball curve, re-based to start at 0."""


@dataclass(frozen=True)
class RollPhase:
    """Roll along ``path`` and ``ball`` (same parameter) by the law (4.7)/(5.9)."""

    path: PlanePath
    ball: BallCurve
    profile: Profile
    duration: float = 1.0
    kind: str = 'roll'

    def state(self, robot: RobotParams, t: Vec) -> PhaseState:
        """Planned state at phase-local times t in [0, duration]."""
        tau, tau_d, tau_dd = self.profile.law(t, self.duration, self.path.end)
        tau = np.clip(tau, 0.0, self.path.end)
        r = self.path.jet(tau)
        # (a trace of this very path evaluates it at tau too: it is given the jet)
        g = self.ball.jet(tau, r) if isinstance(self.ball, NoSpinTrace) \
            and self.ball.path is self.path else self.ball.jet(tau)
        jets = RollJets(r, g, robot.radius)
        k, dk = roll_momentum(robot.I, robot.D, jets, tau_d, tau_dd)
        om, dom = roll_angular_velocity(jets, tau_d, tau_dd)
        rot = aligned_rotation(r[1], g[0], g[1])
        speed = np.linalg.norm(r[1], axis=1) * np.abs(tau_d)
        return PhaseState(r[0], rot, om, dom, k, dk, speed)


@dataclass(frozen=True)
class SpinPhase:
    """Spin in place (4.6) by ``angle`` about the vertical, starting from ``rq_start``."""

    kind: str
    position: tuple[float, float]
    rq_start: Vec = field(repr=False)
    angle: float
    profile: Profile
    duration: float = 1.0

    def state(self, robot: RobotParams, t: Vec) -> PhaseState:
        phi, mu, dmu = self.profile.law(t, self.duration, self.angle)
        gamma0 = self.rq_start[2, :]
        k, dk = spin_momentum(robot.I, gamma0, mu, dmu)
        n = np.size(t)
        rot = rot_z(phi) @ self.rq_start
        pos = np.broadcast_to(np.asarray(self.position, dtype=float), (n, 2)).copy()
        return PhaseState(pos, rot, mu[:, None] * gamma0, dmu[:, None] * gamma0, k, dk,
                          np.zeros(n))


Phase = RollPhase | SpinPhase


def heading_change(rq_from: Vec, rq_to: Vec) -> float:
    """Angle of the rotation about the fixed vertical taking rq_from to rq_to [rad].

    Both must share the contact point (the same gamma = Rq^T z); this is the atan2 form of the
    paper's psi (Sec. 4.2), which picks the right branch for every sign of the denominator.
    """
    m = rq_to @ rq_from.T
    return float(np.arctan2(m[1, 0] - m[0, 1], m[0, 0] + m[1, 1]))


@dataclass(frozen=True)
class PlanTable:
    """Sampled plan: the contract of ``sphere_plan``'s CSV (one row per instant)."""

    t: Vec
    phase: NDArray[np.str_]
    position: Vec
    quat: Vec
    omega: Vec
    momentum: Vec
    dmomentum: Vec
    rotor_speed: Vec
    voltage: Vec
    domega: Vec
    speed: Vec


@dataclass(frozen=True)
class Plan:
    """A timed rest-to-rest plan.

    :param robot: parameters the plan was made for.
    :param phases: consecutive phases.
    :param motor_law: ``exact`` or ``paper`` voltages.
    :param notes: what the user should know about how it was planned (e.g. a slower kind of
        plan than asked for), logged and shown on /diagnostics by the planner node.
    """

    robot: RobotParams
    phases: tuple[Phase, ...]
    motor_law: str = 'exact'
    notes: tuple[str, ...] = ()
    #: the plan ends in an orientation that was asked for (the closed loop then steers it)
    required_orientation: bool = False

    @property
    def starts(self) -> Vec:
        """Start time of each phase [s]."""
        return np.concatenate([[0.0], np.cumsum([p.duration for p in self.phases])[:-1]])

    @property
    def duration(self) -> float:
        """Total duration [s]."""
        return float(sum(p.duration for p in self.phases))

    @property
    def path_length(self) -> float:
        """Length of the rolled path [m]."""
        return float(sum(p.path.length for p in self.phases if isinstance(p, RollPhase)))

    def sample(self, t: ArrayLike) -> PlanTable:
        """Evaluate the plan at times t (clipped to [0, duration])."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        starts = self.starts
        idx = np.clip(np.searchsorted(starts, t, side='right') - 1, 0, len(self.phases) - 1)
        n = t.size
        pos, quat = np.empty((n, 2)), np.empty((n, 4))
        om, dom, k, dk = (np.empty((n, 3)) for _ in range(4))
        speed = np.empty(n)
        names = np.empty(n, dtype='<U10')
        for j, phase in enumerate(self.phases):
            sel = idx == j
            if not np.any(sel):
                continue
            st = phase.state(self.robot, t[sel] - starts[j])
            pos[sel], quat[sel] = st.position, matrix_to_quat(st.rotation)
            om[sel], dom[sel], k[sel], dk[sel] = st.omega, st.domega, st.momentum, st.dmomentum
            speed[sel] = st.speed
            names[sel] = phase.kind
        return self._table(t, names, pos, quat, om, dom, k, dk, speed)

    def sample_phase(self, j: int, local: ArrayLike) -> PlanTable:
        """Evaluate phase ``j`` alone at its local times (in [0, its duration], not clipped).

        At a phase's end this is that phase's own state, where :meth:`sample` takes the next
        phase's start (equal in position and orientation: the phases join at rest).
        """
        local = np.atleast_1d(np.asarray(local, dtype=float))
        phase = self.phases[j]
        st = phase.state(self.robot, local)
        names = np.full(local.size, phase.kind, dtype='<U10')
        return self._table(local + self.starts[j], names, st.position,
                           matrix_to_quat(st.rotation), st.omega, st.domega, st.momentum,
                           st.dmomentum, st.speed)

    def _table(self, t, names, pos, quat, om, dom, k, dk, speed) -> PlanTable:
        w = self.robot.rotor_speeds(k)
        a, b = voltage_terms(self.robot, k, dk, dom, self.motor_law)
        return PlanTable(t, names, pos, quat, om, k, dk, w, a + b, dom, speed)

    def motion_at(self, t: float) -> 'MotionStart | None':
        """Return the planned motion at time t as a start for another plan, or None.

        None where the ball does not roll along a path then (a spin in place, the end, rest).
        """
        t = float(np.clip(t, 0.0, self.duration))
        j = int(np.clip(np.searchsorted(self.starts, t, side='right') - 1, 0,
                        len(self.phases) - 1))
        phase = self.phases[j]
        if not isinstance(phase, RollPhase):
            return None
        local = np.array([t - self.starts[j]])
        tau, tau_d, _ = phase.profile.law(local, phase.duration, phase.path.end)
        jet = phase.path.jet(np.clip(tau, 0.0, phase.path.end))
        st = phase.state(self.robot, local)
        left = float(phase.path.end - tau[0])
        ahead = SubPath(phase.path, float(tau[0]), left) if left > 1e-9 else None
        return MotionStart(jet[0, 0].copy(), st.rotation[0].copy(), jet[1, 0] * tau_d[0],
                           jet[2, 0].copy(), float(st.omega[0] @ st.rotation[0][2, :]), ahead,
                           float(tau[0]))

    def times(self, dt: float) -> Vec:
        """T = 0, dt, 2 dt, ... and the final time."""
        if not (dt > 0 and np.isfinite(dt)):
            raise PlanningError(f'dt must be positive, got {dt!r}')
        t = np.arange(0.0, self.duration, dt)
        if t.size == 0 or self.duration - t[-1] > 1e-12 * max(1.0, self.duration):
            t = np.append(t, self.duration)
        else:
            t[-1] = self.duration
        return t


def _bound_at(robot: RobotParams, unit: Phase, t: Vec, law: str
              ) -> tuple[DurationBound, Vec, Vec, Vec, Vec]:
    """Return the duration bound from unit-duration samples at t.

    The samples give the rotor speeds, the voltage terms a (~1/T^2) and b (~1/T), and the ball
    speeds.
    """
    st = unit.state(robot, t)
    a, b = voltage_terms(robot, st.momentum, st.dmomentum, st.domega, law)
    w = robot.rotor_speeds(st.momentum)
    return (min_duration(w, a, b, st.speed, robot.rotor_speed_limit, robot.voltage_limit,
                         robot.speed_limit), w, a, b, st.speed)


def phase_bound(robot: RobotParams, phase: Phase, law: str, samples: int = LIMIT_SAMPLES,
                refine: int = REFINE_FACTOR) -> DurationBound:
    """Shortest duration of one phase under the robot's limits (fixed-shape time scaling).

    The unit-duration phase is sampled at ``samples`` points; around every local maximum of
    the load (the largest ratio of a quantity to its limit at the resulting duration) that
    reaches REFINE_LOAD of the largest, the two neighbouring intervals are sampled
    ``refine`` times finer, and the bound is taken over all samples. Near the peaks this is
    as fine as ``refine`` x ``samples`` uniform samples, at a fraction of their cost.
    """
    unit = replace(phase, duration=1.0)
    t = np.linspace(0.0, 1.0, samples)
    bound, w, a, b, v = _bound_at(robot, unit, t, law)
    x = 1.0 / bound.duration if bound.duration > 0 else 0.0
    load = np.max(np.abs(w), axis=1, initial=0.0) * x / robot.rotor_speed_limit
    load = np.maximum(load, np.max(np.abs(a * x * x + b * x), axis=1, initial=0.0)
                      / robot.voltage_limit)
    if robot.speed_limit > 0:
        load = np.maximum(load, np.abs(v) * x / robot.speed_limit)
    peak = np.r_[load[0] >= load[1], (load[1:-1] >= load[:-2]) & (load[1:-1] >= load[2:]),
                 load[-1] >= load[-2]]
    near = np.flatnonzero(peak & (load >= REFINE_LOAD * load.max(initial=0.0)))
    if near.size == 0 or bound.duration <= 0:
        return bound
    starts = np.unique(np.clip(np.concatenate([near - 1, near]), 0, t.size - 2))
    frac = np.linspace(0.0, 1.0, refine + 1)[1:-1]
    fine = (t[starts, None] + (t[starts + 1] - t[starts])[:, None] * frac[None]).ravel()
    fine_bound = _bound_at(robot, unit, fine, law)[0]
    return max(bound, fine_bound, key=lambda item: item.duration)


def schedule(robot: RobotParams, phases: Sequence[Phase], law: str,
             duration: float | None = None, samples: int = LIMIT_SAMPLES,
             refine: int = REFINE_FACTOR) -> Plan:
    """Give every phase its duration: the shortest feasible, or a share of ``duration``.

    :param duration: requested total [s]; None for the shortest feasible plan. A request below
        the shortest is rejected with the binding limit and the minimum.
    :param samples, refine: per phase, where the limits are checked (:func:`phase_bound`).
    :raises PlanningError: when the requested duration violates a limit.
    """
    bounds = [phase_bound(robot, p, law, samples, refine) for p in phases]
    total = float(sum(b.duration for b in bounds))
    if duration is None:
        scale = 1.0
    else:
        if not (np.isfinite(duration) and duration > 0):
            raise PlanningError(f'duration must be positive, got {duration!r}')
        if duration < total * (1 - 1e-12):
            binding = max(bounds, key=lambda b: b.duration).limit
            raise PlanningError(f'duration {duration:.6g} s violates the {binding}; the '
                                f'shortest feasible duration is {total:.6g} s')
        scale = duration / total if total > 0 else 1.0
    if total <= 0:
        raise PlanningError('the plan has no motion')
    timed = []
    for p, b in zip(phases, bounds):
        if _moving_start(p):
            # its time is not scaled (that would change the speed it starts at): it keeps its
            # law's duration, which must hold the limits
            if b.duration > p.duration * (1.0 + MOVING_START_SLACK):
                raise PlanningError(f'from the speed it starts at, the plan would exceed the '
                                    f'{b.limit} (it needs {b.duration / p.duration - 1:.2%} '
                                    'more time)')
            if duration is not None:
                raise PlanningError('a plan from a moving start takes its shortest duration; '
                                    'a requested duration cannot be kept')
            timed.append(p)
        else:
            timed.append(replace(p, duration=b.duration * scale))
    return Plan(robot, tuple(timed), law)


def _moving_start(phase: Phase) -> bool:
    """Return whether a phase starts moving (a time-optimal law from a non-zero speed)."""
    return getattr(phase.profile, 'start_speed', 0.0) > 0.0


def spin_to(kind: str, position: Vec, rq_from: Vec, rq_to: Vec,
            profile: Profile) -> SpinPhase | None:
    """Return a spin phase from rq_from to rq_to (same contact point), or None if not needed."""
    angle = heading_change(rq_from, rq_to)
    if abs(angle) < MIN_SPIN:
        return None
    return SpinPhase(kind, (float(position[0]), float(position[1])), rq_from,
                     float(wrap_angle(angle)), profile)


def chain(pieces: Sequence[tuple[PlanePath, BallCurve]], rq0: Vec, profile: Profile,
          rq_final: Vec | None = None) -> list[Phase]:
    """Untimed phases rolling each piece in turn, with the spins needed between them.

    :param pieces: (plane path, ball curve) pairs; each ball curve must start at the contact
        point where the previous one ended.
    :param rq0: initial rotation (body -> fixed).
    :param rq_final: required final rotation, or None for a free final orientation.
    """
    phases: list[Phase] = []
    rq = np.asarray(rq0, dtype=float)
    for path, ball in pieces:
        r = path.jet(np.array([0.0]))
        g = ball.jet(np.array([0.0]))
        if np.linalg.norm(g[0, 0] - rq[2, :]) > 1e-7:
            raise PlanningError('internal: ball curve does not start at the contact point')
        aligned = aligned_rotation(r[1], g[0], g[1])[0]
        spin = spin_to('spin_start', r[0, 0], rq, aligned, profile)
        if spin is not None:
            phases.append(spin)
        phases.append(RollPhase(path, ball, profile))
        end = np.array([path.end])
        r_end, g_end = path.jet(end), ball.jet(end)
        rq = aligned_rotation(r_end[1], g_end[0], g_end[1])[0]
    if rq_final is not None:
        gap = float(np.linalg.norm(rq_final[2, :] - rq[2, :]))
        if gap > 1e-6:
            raise PlanningError(f'internal: final contact point missed by {gap:.3g}')
        last = phases[-1]
        pos = last.path.jet(np.array([last.path.end]))[0, 0] if isinstance(last, RollPhase) \
            else np.asarray(last.position)
        spin = spin_to('spin_end', pos, rq, rq_final, profile)
        if spin is not None:
            phases.append(spin)
    return phases
