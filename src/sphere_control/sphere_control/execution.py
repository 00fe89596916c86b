"""One goal's motion on a clock: where the rotor commands come from (pure, no ROS).

This is not a state machine of goals: a goal's states and sub-states are
:mod:`sphere_control.goal_executor`'s alone. An :class:`Execution` knows only the *source* of
the commands (:class:`Source`), which outlives a goal (the ball is held after a success, the
stop ramp of a preempted goal runs while the next one waits), and it reports the end of a plan
as an :class:`Outcome` that the goal executor turns into a goal's transition.

- **PLAN**: :meth:`Execution.command` gives the rotor speeds and voltages of the plan at the
  current time. Open loop, after the plan's end it gives zeros once, with the outcome
  "reached", and the source becomes NONE. Closed loop (``feedback``), the commands come from a
  :class:`sphere_control.feedback.Tracker` fed with measurements; after the plan's time (the
  end of the plan's own clock, which runs slower while the rotors are at their limit) the
  tracker holds the goal until the ball is within ``tolerance`` of it and at rest, or
  ``settle_time`` has passed: the outcome ("reached" or, missed, not), and the source becomes
  HOLD. Meanwhile the pose is averaged while the ball is at rest
  (:class:`sphere_control.feedback.RestAverage`, :meth:`Execution.rest_pose`); a plan that ends
  in a required orientation waits for that average (past the settle time if the ball is at
  rest), so that the goal is judged, and a corrective loop planned, from it.
- **HOLD**: station keeping at the reached goal (after a push the rotors must keep K = M) until
  the next plan, a stop, or :meth:`Execution.release` (odometry lost).
- **RAMP**: :meth:`Execution.stop` brings the ball to rest smoothly from wherever it is: the
  rotor speeds ramp from their last command to zero by the cycloidal profile (speed and
  acceleration continuous), slowly enough for the voltage limit; with M = 0 the ball stops with
  its rotors. Then NONE.
- A command that is not finite or exceeds a limit is never returned: the execution ramps to zero
  and reports the outcome "not reached" with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import StrEnum
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.robot import RobotParams
from sphere_common.rotations import quat_to_matrix
from sphere_control.control_law import contact_matrix
from sphere_control.correction import ORIENTATION_TOLERANCE
from sphere_control.curves.waypoints import clean_points
from sphere_control.feedback import at_rest, Gains, Measurement, REST_MOTION, RestAverage
from sphere_control.feedback import HOLD_NOISE_SIGMAS, samples_needed, STILL_FILTER, Tracker
from sphere_control.maneuver import MotionStart, Plan
from sphere_control.motor import voltages
from sphere_control.planning import plan_continuation, plan_from_motion, plan_lead_in
from sphere_control.planning import plan_rest, plan_waypoints, PlanOptions
from sphere_control.timing import Profile
from sphere_control.two_rotor import live_speeds, plan_two_rotor, still_momentum

Vec = NDArray[np.float64]

#: A goal whose first point is farther than this from the ball [m] gets the ball's position
#: prepended (the ball first rolls to the path); closer, the first point is the ball's.
START_SNAP = 1e-3
#: Relative slack on limits for round-off in the sampled commands.
LIMIT_SLACK = 1e-9
#: A stop ramp aims at the measured momentum only with a measurement at most this old [s].
RAMP_MEASUREMENT_AGE = 0.2
#: A plan to begin at t0 (:meth:`Execution.begin_at`) begins at a command this close before
#: it [s] (float sums of the command clock).
SWITCH_SLACK = 1e-9
#: Shortest stop ramp [s].
MIN_STOP = 0.2
#: Factor on the shortest stop ramp for the coupling term the ramp's voltages neglect.
STOP_MARGIN = 1.5


@dataclass(frozen=True)
class Feedback:
    """Closed-loop settings.

    Gains, command period [s], settle time [s], goal tolerance [m]; at rest is
    :func:`sphere_control.feedback.at_rest`.
    """

    gains: Gains
    dt: float
    settle_time: float = 3.0
    tolerance: float = 0.005
    #: fraction of the rotor speed and voltage limits kept free for the feedback: the plan is
    #: made for limits (1 - reserve) times the robot's; the tracker clips at the real ones
    reserve: float = 0.2
    #: largest final orientation error of a goal with a required orientation [rad]; beyond it
    #: corrective loops follow (:mod:`sphere_control.correction`)
    orientation_tolerance: float = ORIENTATION_TOLERANCE
    #: share of the config's inertia and m R^2 an estimate may differ by before it is reported
    inertia_tolerance: float = 0.03


@dataclass(frozen=True)
class Ramp:
    """Rotor speeds w0 at t0 ramped to zero over ``duration`` (cycloidal profile)."""

    t0: float
    w0: Vec
    duration: float

    def at(self, t: float) -> tuple[Vec, Vec, bool]:
        """(speeds, accelerations, finished) at time t."""
        sig, dsig = self.progress(t)
        return self.w0 * (1 - sig), -self.w0 * dsig, sig >= 1.0

    def progress(self, t: float) -> tuple[float, float]:
        """Return the share of the ramp done at time t (0 to 1) and its rate [1/s]."""
        u = (t - self.t0) / self.duration
        if u >= 1.0:
            return 1.0, 0.0
        sig, dsig, _ = Profile('cycloidal')(np.array([max(u, 0.0)]))
        return float(sig[0]), float(dsig[0]) / self.duration


def stop_duration(robot: RobotParams, w0: Vec) -> float:
    """Return a ramp time for which the voltage of the stop stays within the limit.

    Per rotor the voltage is about (i w' + c_v w) / c_u plus the coupling. A stop only brakes:
    w falls from w0 to 0 with w' of the opposite sign, at most 2 |w0| / T with the cycloidal
    profile, so the back-EMF term c_v w helps, and the braking voltage needs
    i 2 |w0| / T <= c_u U: T = 2 i |w0| / (c_u U), with a factor STOP_MARGIN for the coupling
    term i N Omega' neglected here. (The start, w' = 0, needs c_v |w0| <= c_u U, true of any
    speed the motors can hold; beyond it the ramp's first voltages are clipped.)
    """
    peak = float(np.abs(w0).max(initial=0.0))
    return max(MIN_STOP, STOP_MARGIN * 2 * robot.rotor_inertia * peak
               / (robot.c_u * robot.voltage_limit))


class Source(StrEnum):
    """Where the rotor commands come from."""

    NONE = 'none'       # nothing is sent
    PLAN = 'plan'       # a plan (open or closed loop)
    HOLD = 'hold'       # the reached goal held in closed loop
    RAMP = 'ramp'       # a stop ramp to zero
    STILL = 'still'     # after a stop ramp: the ball held still by its measured momentum


@dataclass(frozen=True)
class Run:
    """A plan started at ``t0`` (node clock [s]) towards ``point`` (its goal's last point [m]).

    One object, held by the goal's record and by the execution that runs it.
    """

    plan: Plan
    point: Vec
    t0: float

    @property
    def duration(self) -> float:
        return self.plan.duration


#: A held ball counts as stopped after this long held still at rest [s] (the rotors' servo
#: settles meanwhile).
STILL_TIME = 0.5
#: Largest motion (|v| + |Omega|, less what the odometry's declared noise explains) of a ball
#: that counts as stopped: 0.05 mm and 0.01 degree in 2 s are 2.5e-5 m/s and 8.7e-5 rad/s.
STOPPED_MOTION = 5e-5
#: How much longer than the settle time a ball within the tolerance may take to stop [s].
STILL_EXTRA = 2.0
#: How long the feedback holds the ball after the plan's end (or after a push) before it is
#: held still, if it has not come to rest by then [s] (with noisy odometry it never looks at
#: rest while the feedback acts on the noise).
HOLD_FEEDBACK_TIME = 1.0
#: How near the goal [m] a noiseless ball must be before it is held still (with noisy odometry:
#: HOLD_NOISE_SIGMAS of its standard deviations).
HOLD_PRECISION = 1e-6
#: Motion (|v| + |Omega|, as :func:`sphere_control.feedback.at_rest` measures it) of a ball
#: held still that counts as pushed: the feedback on the pose takes over again.
PUSH_MOTION = 10 * REST_MOTION
#: ... and only when it moves this many times faster than it did at its slowest since it
#: was set still (it may have been set still while still moving).
PUSH_FACTOR = 3.0


@dataclass(frozen=True)
class Outcome:
    """How a plan ended: reached or not, and the message that says so."""

    reached: bool
    message: str
    #: closed loop: the ball was held still at rest when it ended (a missed goal can then be
    #: corrected from its averaged pose)
    stopped: bool = False


def planning_robot(robot: RobotParams, feedback: Feedback | None) -> RobotParams:
    """Return the robot a plan is made for.

    Closed loop: ``feedback.reserve`` of the rotor-speed and voltage limits kept free for the
    feedback (the plan is executed with the real ones).
    """
    if feedback is None or feedback.reserve <= 0:
        return robot
    return robot.replace(rotor_speed_limit=robot.rotor_speed_limit * (1 - feedback.reserve),
                         voltage_limit=robot.voltage_limit * (1 - feedback.reserve))


def start_route(points: ArrayLike, xy: Vec) -> tuple[Vec, tuple[str, ...]]:
    """Return a goal's waypoints from the ball's position ``xy``, and notes for its plan.

    The ball's position becomes the first waypoint. A path that starts farther than
    START_SNAP from the ball is reached by a roll from the ball to its first point, and the
    notes say so, with the detour's length.
    """
    # The goal itself must be a valid path (two distinct finite points at least) before
    # the ball's own position joins it.
    pts = clean_points(points)
    detour = float(np.linalg.norm(pts[0] - xy))
    if detour > START_SNAP:
        return np.vstack([xy, pts]), (f'the path starts {detour:.3f} m from the ball: it rolls '
                                      'to the first point first',)
    return np.vstack([xy, pts[1:]]), ()


def prepare(points: ArrayLike, xy: Vec, q0: Vec, qf: Vec | None, robot: RobotParams,
            options: PlanOptions, feedback: Feedback | None = None) -> tuple[Plan, Vec]:
    """Plan a goal from the ball's state.

    No execution state is touched: safe to run on a worker thread while the node keeps commanding.

    :param points: goal waypoints (n, 2) [m], from the ball (:func:`start_route`).
    :param q0: the ball's orientation (w, x, y, z); :param qf: required final one, or None.
    :param feedback: closed-loop settings; the plan is then made with ``feedback.reserve`` of
        the rotor-speed and voltage limits kept free, and executed with the real ones.
    :returns: (plan, goal point).
    :raises PlanningError: when the goal cannot be planned.
    """
    pts, notes = start_route(points, xy)
    planner = planning_robot(robot, feedback)
    plan = plan_waypoints(pts, planner, q0 / np.linalg.norm(q0), qf, options)
    if planner is not robot:
        plan = replace(plan, robot=robot)   # executed (and clipped) with the real limits
    if notes:
        plan = replace(plan, notes=notes + plan.notes)
    return plan, pts[-1].copy()


def prepare_lead_in(route: Vec, q0: Vec, robot: RobotParams, options: PlanOptions,
                    feedback: Feedback | None = None) -> tuple[Plan, Vec]:
    """Plan the lead-in of a goal from rest (:func:`sphere_control.planning.plan_lead_in`).

    :param route: the goal's waypoints from the ball (:func:`start_route`).
    :returns: (plan, the lead-in's end point).
    """
    planner = planning_robot(robot, feedback)
    plan = plan_lead_in(route, planner, q0 / np.linalg.norm(q0), options)
    if planner is not robot:
        plan = replace(plan, robot=robot)
    return plan, plan.sample([plan.duration]).position[0].copy()


def prepare_rest(route: Vec, lead_in: Plan, robot: RobotParams, options: PlanOptions,
                 feedback: Feedback | None = None) -> tuple[Plan, Vec]:
    """Plan the rest of a goal from rest at its lead-in's end (:func:`planning.plan_rest`)."""
    planner = planning_robot(robot, feedback)
    end = lead_in.sample([lead_in.duration])
    plan = plan_rest(route, planner, quat_to_matrix(end.quat[0]),
                     lead_in.phases[-1].path.end, options)
    if planner is not robot:
        plan = replace(plan, robot=robot)
    return plan, np.asarray(route[-1], dtype=float).copy()


def prepare_continuation(route: Vec, start: MotionStart, robot: RobotParams,
                         options: PlanOptions, feedback: Feedback | None = None
                         ) -> tuple[Plan, Vec]:
    """Plan the rest of a goal from its lead-in's motion at ``start`` (like :func:`prepare`).

    :func:`sphere_control.planning.plan_continuation` with the closed loop's reserve.
    :raises PlanningError: when it cannot take over at speed (the lead-in ends at rest).
    """
    planner = planning_robot(robot, feedback)
    plan = plan_continuation(route, planner, start, start.along, None, options)
    if planner is not robot:
        plan = replace(plan, robot=robot)
    return plan, np.asarray(route[-1], dtype=float).copy()


def prepare_from_motion(points: ArrayLike, start: MotionStart, qf: Vec | None,
                        robot: RobotParams, options: PlanOptions,
                        feedback: Feedback | None = None) -> tuple[Plan, Vec]:
    """Plan a goal from a rolling ball, to take over from it at speed (like :func:`prepare`).

    :func:`sphere_control.planning.plan_from_motion` with the closed loop's reserve.
    :raises PlanningError: when the ball cannot be taken over at speed (it must stop first).
    """
    pts = clean_points(points)
    planner = planning_robot(robot, feedback)
    plan = plan_from_motion(pts, planner, start, qf, options)
    if planner is not robot:
        plan = replace(plan, robot=robot)
    return plan, pts[-1].copy()


def prepare_two_rotor(points: ArrayLike, xy: Vec, q0: Vec, qf: Vec | None, robot: RobotParams,
                      options: PlanOptions, dead: int, feedback: Feedback | None = None
                      ) -> tuple[Plan, Vec]:
    """Plan a goal's end pose with rotor ``dead`` failed (like :func:`prepare`).

    Two rotors cannot follow a path: the plan goes to the path's last point (with ``qf``
    when given) by the rolls and spins of :func:`sphere_control.two_rotor.plan_two_rotor`, and
    its notes say so.
    """
    pts = clean_points(points)
    planner = planning_robot(robot, feedback)
    plan = plan_two_rotor(pts[-1], planner, dead, xy, q0 / np.linalg.norm(q0), options, qf)
    note = (f'two-rotor mode (rotor {dead + 1} failed): the ball rolls straight and spins '
            "in place to the path's end; the path between is not followed",)
    plan = replace(plan, robot=robot, notes=note + plan.notes)
    return plan, pts[-1].copy()


class Execution:
    """The source of the rotor commands and the plan it runs (see the module's docstring)."""

    def __init__(self) -> None:
        self.source = Source.NONE
        self.run: Run | None = None
        self.ramp: Ramp | None = None
        self.last = np.zeros(3)
        self.feedback: Feedback | None = None
        self.tracker: Tracker | None = None
        #: after a stop ramp: the momentum the rotors hold [N m s] and the stamp it was last
        #: moved to a measurement at [s] (:meth:`_still_command`)
        self._still_k = np.zeros(3)
        self._still_t = -math.inf
        #: a plan to begin a moment ahead (:meth:`begin_at`): it, its feedback and the
        #: running plan's time to begin at (None: at its t0); or None
        self.pending: tuple[Run, Feedback | None, float | None] | None = None
        #: the pose averaged while the ball is at rest after a closed-loop plan
        self.rest = RestAverage()
        #: when the held ball was last set still, and when the feedback took over after a
        #: push (node clock)
        self.still_since = 0.0
        self.feedback_since = -np.inf
        #: the slowest motion of the ball since it was set still
        self.still_motion = 0.0
        #: a failed rotor (0..2) or None: it is commanded zero, and holding the ball uses the
        #: other two (:func:`sphere_control.two_rotor.still_momentum`)
        self.dead: int | None = None

    @property
    def plan(self) -> Plan | None:
        """The plan being followed (None while holding, ramping or idle)."""
        return self.run.plan if self.run is not None and self.source == Source.PLAN else None

    @property
    def robot(self) -> RobotParams | None:
        """The robot of the latest plan (its limits hold for the stop ramp too)."""
        return self.run.plan.robot if self.run is not None else None

    @property
    def moving(self) -> bool:
        """Say whether a plan or a stop ramp produces the commands (holding does not count)."""
        return self.source in (Source.PLAN, Source.RAMP)

    @property
    def holding(self) -> bool:
        return self.source == Source.HOLD

    def start(self, points: ArrayLike, xy: Vec, q0: Vec, qf: Vec | None, robot: RobotParams,
              options: PlanOptions, now: float, feedback: Feedback | None = None) -> Plan:
        """Plan from the ball's state and start executing at ``now``.

        :func:`prepare` then :meth:`begin`.
        """
        plan, goal = prepare(points, xy, q0, qf, robot, options, feedback)
        self.begin(Run(plan, goal, now), feedback)
        return plan

    def begin_at(self, run: Run, feedback: Feedback | None = None,
                 at: float | None = None) -> None:
        """Start ``run`` a moment ahead: until then the running plan goes on.

        A plan that takes over a rolling ball starts where the running plan has it at its plan
        time ``at``: in closed loop it begins when the running tracker's clock (which path-
        velocity control may slow) gets there, its own clock starting at 0 then; in open loop
        (or with ``at`` None) at ``run.t0``.
        """
        self.pending = (run, feedback, at)

    def begin(self, run: Run, feedback: Feedback | None = None) -> None:
        """Start executing a prepared plan at ``run.t0``.

        The time the plan is ready, so the first command samples the plan at its start however
        long planning took.
        """
        self.run, self.ramp, self.feedback, self.pending = run, None, feedback, None
        self.tracker = Tracker(run.plan, run.t0, feedback.dt, feedback.gains) if feedback \
            else None
        if self.tracker is not None:
            self.tracker.dead = self.dead
        self.rest = RestAverage()
        self.source = Source.PLAN

    @property
    def message(self) -> str:
        """What the execution does, for a goal's status."""
        if self.source != Source.PLAN or self.run is None:
            return str(self.source)
        return self.message_of(self.run)

    def message_of(self, run: Run) -> str:
        """Return what the execution does with ``run`` (the running or the pending one)."""
        pending = self.pending is not None and self.pending[0] is run
        feedback = self.pending[1] if pending and self.pending is not None else self.feedback
        loop = 'closed loop' if feedback else 'open loop'
        return (f'executing a {run.plan.path_length:.3f} m plan of {run.plan.duration:.3f} s '
                f'({loop})')

    def stop(self, now: float) -> None:
        """Ramp the rotors to zero from the last command (a ramp already running goes on)."""
        self.tracker, self.pending = None, None
        if self.ramp is None and self.robot is not None and np.any(self.last != 0):
            self.ramp = Ramp(now, self.last.copy(), stop_duration(self.robot, self.last))
        self.source = Source.RAMP if self.ramp is not None else Source.NONE

    def release(self) -> None:
        """Stop holding the ball (odometry lost): no more commands."""
        if self.source == Source.HOLD:
            self.source = Source.NONE

    def command(self, now: float, measurement: Measurement | None = None
                ) -> tuple[tuple[Vec, Vec] | None, Outcome | None]:
        """Return ((rotor speeds, voltages) to send now, or None) and the plan's outcome, if now.

        Closed loop needs ``measurement``; without one (no odometry yet) the last command is
        held. A failed rotor (:attr:`dead`) is always commanded zero speed and voltage.
        """
        command, outcome = self._command(now, measurement)
        if command is not None and self.dead is not None:
            w, u = (np.array(c, dtype=float) for c in command)
            w[self.dead] = 0.0
            u[self.dead] = 0.0
            self.last[self.dead] = 0.0
            command = (w, u)
        return command, outcome

    def _command(self, now: float, measurement: Measurement | None = None
                 ) -> tuple[tuple[Vec, Vec] | None, Outcome | None]:
        if self.pending is not None:
            run, feedback, at = self.pending
            if self.tracker is not None and at is not None:
                due = self.tracker.plan_time(now) >= at - SWITCH_SLACK
            else:
                due = now >= run.t0 - SWITCH_SLACK
            if due:
                replaced = self.tracker
                self.begin(run, feedback)
                if replaced is not None and self.tracker is not None:
                    self.tracker.carry_from(replaced, now)
        if self.source == Source.RAMP:
            return self._ramp_command(now, measurement), None
        if self.source == Source.STILL:
            return self._still_command(now, measurement), None
        if self.source == Source.NONE or self.run is None:
            return None, None
        if self.tracker is not None:
            return self._closed_loop_command(now, measurement)
        plan = self.run.plan
        t = now - self.run.t0
        if t >= plan.duration:
            self.source = Source.NONE
            self.last = np.zeros(3)
            return (np.zeros(3), np.zeros(3)), Outcome(True, 'goal reached (open loop)')
        tab = plan.sample(np.array([max(t, 0.0)]))
        w, u = tab.rotor_speed[0], tab.voltage[0]
        robot = plan.robot
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(u))) \
                or np.abs(w).max() > robot.rotor_speed_limit * (1 + LIMIT_SLACK) \
                or np.abs(u).max() > robot.voltage_limit * (1 + LIMIT_SLACK):
            return self._abort(now, 'aborted: the plan produced a command beyond the limits')
        self.last = w.copy()
        return (w, u), None

    def _abort(self, now: float, message: str
               ) -> tuple[tuple[Vec, Vec], Outcome]:
        """Ramp to zero after a bad command; never send the bad one."""
        self.stop(now)
        command = self._ramp_command(now) if self.ramp is not None else (np.zeros(3),
                                                                         np.zeros(3))
        return command, Outcome(False, message)

    def _closed_loop_command(self, now: float, m: Measurement | None
                             ) -> tuple[tuple[Vec, Vec], Outcome | None]:
        assert self.tracker is not None and self.feedback is not None and self.run is not None
        if m is None:
            return (self.last.copy(), np.zeros(3)), None
        fb = self.feedback
        tracker = self.tracker
        if self.source == Source.HOLD and tracker.repeats(m):
            # held still, no new odometry since the last command: the same command again
            # (nothing below would change; half the ticks of a held goal at 50 Hz odometry)
            w, u, _ = tracker.command(now, m)
            self.last = w.copy()
            return (w, u), None
        tracker.noisy = samples_needed(m, fb.tolerance, fb.orientation_tolerance) > 1
        w, u, _ = tracker.command(now, m)
        if not (np.isfinite(w).all() and np.isfinite(u).all()):
            return self._abort(now, 'aborted: the feedback produced a non-finite command '
                               '(bad odometry?)')
        self.last = w.copy()
        ended = tracker.ended_at
        if ended is None:
            return (w, u), None
        resting = at_rest(m.motion)
        if not tracker.still:
            # after the plan (or a push) the feedback brings the ball to the goal; once it is
            # at rest there (as near as the odometry's noise tells), or HOLD_FEEDBACK_TIME
            # later, or the settle time later wherever it is, it is held still
            waited = now - max(ended, self.feedback_since)
            near = float(np.hypot(*(m.xy - self.run.point))) <= max(
                HOLD_PRECISION, HOLD_NOISE_SIGMAS * m.position_sigma)
            if (near and (resting or waited >= HOLD_FEEDBACK_TIME)) \
                    or waited >= fb.settle_time:
                tracker.hold_still(True)
                self.still_since = now
                self.still_motion = m.motion
                self.rest.reset()
        elif m.motion > max(PUSH_MOTION, PUSH_FACTOR * self.still_motion):
            tracker.hold_still(False)       # moving faster while held still: pushed
            self.feedback_since = now
            self.rest.reset()
        if tracker.still:
            self.still_motion = min(self.still_motion, m.motion)
        # the pose is averaged only while the ball is held still (and the servo has settled)
        if tracker.still and now - self.still_since >= STILL_TIME:
            self.rest.add(m, fb.tolerance, fb.orientation_tolerance)
        if self.source != Source.PLAN:
            return (w, u), None
        # reached means stopped: held still, at rest, its averaged pose known (a required
        # orientation is judged from it too) and within the tolerance
        stopped = tracker.still and now - self.still_since >= STILL_TIME \
            and m.motion <= STOPPED_MOTION and self.rest.ready
        xy = self.rest.pose()[0] if self.rest.count else m.xy
        err = float(np.hypot(*(xy - self.run.point)))
        if not (stopped or now - ended >= fb.settle_time + STILL_EXTRA):
            return (w, u), None
        self.source = Source.HOLD
        return (w, u), Outcome(err <= fb.tolerance and stopped, self._judgement(err, stopped),
                               stopped)

    def _judgement(self, err: float, stopped: bool = True) -> str:
        """Return the message of a closed-loop plan's end, ``err`` [m] from the goal."""
        assert self.tracker is not None
        tracker = self.tracker
        if err <= self.feedback.tolerance and stopped:
            text = f'goal reached (closed loop): {err * 1000:.2f} mm from the goal'
        elif err <= self.feedback.tolerance:
            text = (f'goal missed (closed loop): the ball did not come to rest within the '
                    f'settle time (+ {STILL_EXTRA:g} s), {err * 1000:.2f} mm from the goal')
        else:
            text = (f'goal missed (closed loop): {err * 1000:.2f} mm from the goal after the '
                    'settle time')
        if tracker.slowed:
            text += (f'; slowed down along the path in {tracker.slowed} commands (to '
                     f'{tracker.min_rate:.2f} of the plan speed) to stay within the rotor '
                     'speed and voltage limits')
        if tracker.saturated:
            text += f'; rotor speeds saturated in {tracker.saturated} commands'
        if tracker.voltage_saturated:
            text += f'; voltages saturated in {tracker.voltage_saturated} commands'
        return text

    @property
    def rest_uncertainty(self) -> float:
        """Rms angle error [rad] of :meth:`rest_pose`'s orientation (0 without noise)."""
        return self.rest.angle_uncertainty

    def rest_pose(self) -> tuple[Vec, Vec] | None:
        """Return the pose (contact point, orientation) averaged at rest after the plan, or None.

        Closed loop only; the average runs from the plan's end while the ball stays at rest
        (:class:`sphere_control.feedback.RestAverage`).
        """
        return self.rest.pose() if self.rest.count else None

    @property
    def saturated(self) -> int:
        """Closed-loop commands clipped to the rotor speed limit so far."""
        return self.tracker.saturated if self.tracker is not None else 0

    @property
    def voltage_saturated(self) -> int:
        """Closed-loop commands whose voltages were clipped to the voltage limit so far."""
        return self.tracker.voltage_saturated if self.tracker is not None else 0

    def _ramp_command(self, now: float, m: Measurement | None = None) -> tuple[Vec, Vec]:
        """Return the stop ramp's command at ``now``.

        It ramps the rotors from the last command to the speeds that hold the ball's measured
        momentum about the contact point, K = A(gamma) Omega + i N^T omega in body axes
        (Omega = 0 then: the ball stops), or to zero without a measurement of the rotors. With
        M = 0 (every plan keeps it) that is zero; after a push it is not, and rotors ramped to
        zero would leave the ball rolling.
        """
        assert self.ramp is not None and self.robot is not None
        w, dw, done = self.ramp.at(now)
        hold = self._holding_speeds(m, now)
        if hold is not None:
            sig, dsig = self.ramp.progress(now)
            w, dw = w + sig * hold, dw + dsig * hold
        k = self.robot.momentum(w)
        dk = self.robot.momentum(dw)
        motor_law = self.run.plan.motor_law if self.run is not None else 'exact'
        # (Omega' of the stop is not planned: its i N Omega' term is left to the clip)
        u = voltages(self.robot, k[None], dk[None], np.zeros((1, 3)), motor_law)[0]
        u = np.clip(u, -self.robot.voltage_limit, self.robot.voltage_limit)
        self.last = w.copy()
        if done:
            self.ramp = None
            self.source = Source.NONE
            if hold is not None:        # (the ball is held still from here: _still_command)
                self.source, self._still_k, self._still_t = Source.STILL, k.copy(), m.t
        return w, u

    def _still_command(self, now: float, m: Measurement | None) -> tuple[Vec, Vec] | None:
        """Hold the ball still after a stop ramp: K follows its measured momentum.

        K = A(gamma) Omega + i N^T omega, the body's momentum about the contact point, is what
        the rotors hold when the ball is at rest; K moves toward each new measurement of it
        by dt / STILL_FILTER (the held goal's still loop, without a plan), so Omega goes to
        zero whatever momentum a push left. Without a fresh measurement nothing more is sent.
        """
        assert self.robot is not None
        if m is None or m.rotor_speed is None or not m.rotor_speed_measured \
                or now - m.t > RAMP_MEASUREMENT_AGE:
            self.source = Source.NONE
            return None
        robot = self.robot
        if m.t > self._still_t:
            gamma = quat_to_matrix(m.quat)[2]
            target = contact_matrix(robot.I, robot.D, gamma) @ m.omega \
                + robot.momentum(m.rotor_speed)
            if self.dead is not None:   # (the live rotors' share, the ball spinning at most)
                target, _ = still_momentum(robot, self.dead, gamma, target,
                                           float(m.rotor_speed[self.dead]))
            share = min(1.0, (m.t - self._still_t) / STILL_FILTER)
            self._still_k = self._still_k + share * (target - self._still_k)
            self._still_t = m.t
        speeds = robot.rotor_speeds(self._still_k) if self.dead is None \
            else live_speeds(robot, self.dead, self._still_k)
        w = np.clip(speeds, -robot.rotor_speed_limit, robot.rotor_speed_limit)
        motor_law = self.run.plan.motor_law if self.run is not None else 'exact'
        u = voltages(robot, robot.momentum(w)[None], np.zeros((1, 3)), np.zeros((1, 3)),
                     motor_law)[0]
        self.last = w.copy()
        return w, np.clip(u, -robot.voltage_limit, robot.voltage_limit)

    def _holding_speeds(self, m: Measurement | None, now: float) -> Vec | None:
        """Rotor speeds that hold the measured momentum (the ball at rest), or None.

        None without a measurement of the rotors (joint states: the last command standing in
        for them does not tell the momentum), or one older than RAMP_MEASUREMENT_AGE (a ramp
        after lost odometry goes to zero).
        """
        if m is None or m.rotor_speed is None or not m.rotor_speed_measured \
                or self.robot is None or now - m.t > RAMP_MEASUREMENT_AGE:
            return None
        robot = self.robot
        gamma = quat_to_matrix(m.quat)[2]
        k = contact_matrix(robot.I, robot.D, gamma) @ m.omega + robot.momentum(m.rotor_speed)
        if self.dead is None:
            w = robot.rotor_speeds(k)
        else:       # the live rotors hold what the dead one does not: the ball at most spins
            k, _ = still_momentum(robot, self.dead, gamma, k, float(m.rotor_speed[self.dead]))
            w = live_speeds(robot, self.dead, k)
        if not np.all(np.isfinite(w)):
            return None
        return np.clip(w, -robot.rotor_speed_limit, robot.rotor_speed_limit)

    def plan_time(self, now: float) -> float:
        """Return where on the plan's clock the execution is at ``now`` [s], in [0, duration].

        Open loop: ``now`` less the start; closed loop: the tracker's clock, which runs slower
        while the rotors are at their limit (:class:`sphere_control.feedback.Tracker`).
        """
        if self.run is None:
            return 0.0
        if self.tracker is not None:
            return self.tracker.plan_time(now)
        return float(np.clip(now - self.run.t0, 0.0, self.run.plan.duration))

    def progress(self, now: float) -> float:
        """Fraction of the plan's time elapsed, in [0, 1] (NaN without a plan)."""
        if self.run is None:
            return math.nan
        return float(np.clip(self.plan_time(now) / self.run.plan.duration, 0.0, 1.0))
