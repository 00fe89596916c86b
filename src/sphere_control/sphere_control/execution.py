"""Execution of plans on a clock: the planner node's state machine (pure, no ROS).

The motion of one goal: its plan, the closed loop's tracker, the stop ramp and holding the
ball at a reached goal. Goals themselves (ids, preemption, cancellation, waiting for odometry or
rest, planning off-thread) are :mod:`sphere_control.goal_executor`'s.

States: ``idle``, ``executing``, ``stopping`` (a stop ramp asked for by :meth:`Execution.stop`),
``succeeded``, ``aborted``.

- While executing, :meth:`Execution.command` gives the rotor speeds and voltages at the current
  time; after the plan's end it gives zeros once and the state becomes ``succeeded``.
- :meth:`Execution.stop` brings the ball to rest smoothly from wherever it is: the rotor speeds
  ramp from their last command to zero by the cycloidal profile (speed and acceleration
  continuous), slowly enough for the voltage limit; with M = 0 the ball stops with its rotors.
  Used for preemption by a new goal, cancellation and aborts (odometry lost).
- A command that is not finite or exceeds a limit is never returned: the execution aborts and
  ramps to zero.
- Closed loop (``start(..., feedback=...)``): the commands come from a
  :class:`sphere_control.feedback.Tracker` fed with measurements; after the plan's time (the
  end of the plan's own clock, which runs slower while the rotors are at their limit) the
  tracker holds the goal until the ball is within ``tolerance`` of it and at rest, or
  ``settle_time`` has passed (``succeeded`` or, missed, ``aborted``); then it keeps holding
  the ball there (station keeping: after a push the rotors must keep K = M) until the next
  goal. Meanwhile the pose is averaged while the ball is at rest
  (:class:`sphere_control.feedback.RestAverage`, :meth:`Execution.rest_pose`); a plan that
  ends in a required orientation waits for that average (past the settle time if the ball is
  at rest), so that the goal is judged, and a corrective loop planned, from it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.robot import RobotParams
from sphere_control.correction import ORIENTATION_TOLERANCE
from sphere_control.curves.waypoints import clean_points
from sphere_control.feedback import at_rest, Gains, Measurement, RestAverage
from sphere_control.feedback import samples_needed, Tracker
from sphere_control.maneuver import Plan
from sphere_control.motor import voltages
from sphere_control.planning import plan_waypoints, PlanOptions
from sphere_control.timing import Profile

Vec = NDArray[np.float64]

#: A goal whose first point is farther than this from the ball [m] gets the ball's position
#: prepended (the ball first rolls to the path); closer, the first point is the ball's.
START_SNAP = 1e-3
#: Relative slack on limits for round-off in the sampled commands.
LIMIT_SLACK = 1e-9
#: Shortest stop ramp [s].
MIN_STOP = 0.2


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


@dataclass(frozen=True)
class Ramp:
    """Rotor speeds w0 at t0 ramped to zero over ``duration`` (cycloidal profile)."""

    t0: float
    w0: Vec
    duration: float

    def at(self, t: float) -> tuple[Vec, Vec, bool]:
        """(speeds, accelerations, finished) at time t."""
        u = (t - self.t0) / self.duration
        if u >= 1.0:
            return np.zeros(3), np.zeros(3), True
        sig, dsig, _ = Profile('cycloidal')(np.array([max(u, 0.0)]))
        return self.w0 * (1 - sig[0]), -self.w0 * dsig[0] / self.duration, False


def stop_duration(robot: RobotParams, w0: Vec) -> float:
    """Return a ramp time for which the voltage of the stop stays within the limit.

    Per rotor the voltage is about (i w' + c_v w) / c_u plus the coupling; with the cycloidal
    profile |w'| <= 2 |w0| / T, so T = 2 i |w0| / (c_u U - c_v |w0|), with a factor 1.5 for the
    coupling term i N Omega' neglected here.
    """
    peak = float(np.abs(w0).max(initial=0.0))
    spare = robot.c_u * robot.voltage_limit - robot.c_v * peak
    if spare <= 0:
        return 10.0
    return max(MIN_STOP, 1.5 * 2 * robot.rotor_inertia * peak / spare)


def prepare(points: ArrayLike, xy: Vec, q0: Vec, qf: Vec | None, robot: RobotParams,
            options: PlanOptions, feedback: Feedback | None = None) -> tuple[Plan, Vec]:
    """Plan a goal from the ball's state.

    No execution state is touched: safe to run on a worker thread while the node keeps commanding.

    :param points: goal waypoints (n, 2) [m]; the ball's position ``xy`` becomes the first.
    :param q0: the ball's orientation (w, x, y, z); :param qf: required final one, or None.
    :param feedback: closed-loop settings; the plan is then made with ``feedback.reserve`` of
        the rotor-speed and voltage limits kept free, and executed with the real ones.
    :returns: (plan, goal point).
    :raises PlanningError: when the goal cannot be planned.
    """
    # The goal itself must be a valid path (two distinct finite points at least) before
    # the ball's own position joins it.
    pts = clean_points(points)
    if np.linalg.norm(pts[0] - xy) > START_SNAP:
        pts = np.vstack([xy, pts])
    else:
        pts = np.vstack([xy, pts[1:]])
    planning_robot = robot
    if feedback is not None and feedback.reserve > 0:
        planning_robot = robot.replace(
            rotor_speed_limit=robot.rotor_speed_limit * (1 - feedback.reserve),
            voltage_limit=robot.voltage_limit * (1 - feedback.reserve))
    plan = plan_waypoints(pts, planning_robot, q0 / np.linalg.norm(q0), qf, options)
    if planning_robot is not robot:
        plan = replace(plan, robot=robot)   # executed (and clipped) with the real limits
    return plan, pts[-1].copy()


class Execution:
    """Plan execution state."""

    def __init__(self) -> None:
        self.state = 'idle'
        self.message = ''
        self.plan: Plan | None = None
        self.robot: RobotParams | None = None
        self.ramp: Ramp | None = None
        self.t0 = 0.0
        self.goal = np.zeros(2)
        self.last = np.zeros(3)
        self._finished = False
        self.feedback: Feedback | None = None
        self.tracker: Tracker | None = None
        self.holding = False
        self.motor_law = 'exact'
        #: the pose averaged while the ball is at rest after a closed-loop plan
        self.rest = RestAverage()

    @property
    def duration(self) -> float:
        """Duration of the current plan [s] (0 without one)."""
        return self.plan.duration if self.plan is not None else 0.0

    @property
    def moving(self) -> bool:
        """Say whether rotor commands are being produced.

        A plan or a stop ramp counts; holding the ball at a reached goal does not.
        """
        return self.ramp is not None or (self.state == 'executing' and self.plan is not None)

    def start(self, points: ArrayLike, xy: Vec, q0: Vec, qf: Vec | None, robot: RobotParams,
              options: PlanOptions, now: float, feedback: Feedback | None = None) -> Plan:
        """Plan from the ball's state and start executing at ``now``.

        Closed loop with ``feedback``: :func:`prepare` then :meth:`begin`.
        """
        plan, goal = prepare(points, xy, q0, qf, robot, options, feedback)
        self.begin(plan, goal, now, feedback)
        return plan

    def begin(self, plan: Plan, goal: Vec, now: float, feedback: Feedback | None = None
              ) -> None:
        """Start executing a prepared plan at ``now``.

        The time the plan is ready, so the first command samples the plan at its start however long
        planning took.
        """
        self.plan, self.robot, self.t0, self.goal = plan, plan.robot, now, goal.copy()
        self.motor_law = plan.motor_law
        self.ramp = None
        self.feedback = feedback
        self.tracker = Tracker(plan, now, feedback.dt, feedback.gains) if feedback else None
        self.rest = RestAverage()
        self.holding = False
        self.state = 'executing'
        loop = 'closed loop' if feedback else 'open loop'
        self.message = (f'executing a {plan.path_length:.3f} m plan of {plan.duration:.3f} s '
                        f'({loop})')
        self._finished = False

    def stop(self, now: float, state: str = 'stopping',
             message: str = 'bringing the ball to rest') -> None:
        """Ramp the rotors to zero from the last command (a ramp already running goes on).

        ``state`` is ``stopping`` (it becomes ``idle`` when the ramp ends) or ``aborted``
        (kept).
        """
        self.plan = None
        self.tracker = None
        self.holding = False
        if self.ramp is None and self.robot is not None and np.any(self.last != 0):
            self.ramp = Ramp(now, self.last.copy(), stop_duration(self.robot, self.last))
        self.state, self.message = state, message
        if self.ramp is None and state == 'stopping':
            self.state = 'idle'

    def command(self, now: float, measurement: Measurement | None = None
                ) -> tuple[Vec, Vec] | None:
        """(rotor speeds, voltages) to send now, or None when there is nothing to send.

        Closed loop needs ``measurement``; without one (no odometry yet) the last command is
        held.
        """
        if self.ramp is not None:
            return self._ramp_command(now)
        if self.tracker is not None and (self.state == 'executing' or self.holding):
            return self._closed_loop_command(now, measurement)
        if self.state != 'executing' or self.plan is None:
            return None
        t = now - self.t0
        if t >= self.plan.duration:
            self.state, self.message = 'succeeded', 'goal reached (open loop)'
            self._finished = True
            self.last = np.zeros(3)
            return np.zeros(3), np.zeros(3)
        tab = self.plan.sample(np.array([max(t, 0.0)]))
        w, u = tab.rotor_speed[0], tab.voltage[0]
        robot = self.plan.robot
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(u))) \
                or np.abs(w).max() > robot.rotor_speed_limit * (1 + LIMIT_SLACK) \
                or np.abs(u).max() > robot.voltage_limit * (1 + LIMIT_SLACK):
            self.stop(now, 'aborted', 'aborted: the plan produced a command beyond the limits')
            return self._ramp_command(now) if self.ramp is not None else (np.zeros(3),
                                                                          np.zeros(3))
        self.last = w.copy()
        return w, u

    def _closed_loop_command(self, now: float, m: Measurement | None) -> tuple[Vec, Vec]:
        assert self.tracker is not None and self.feedback is not None
        if m is None:
            return self.last.copy(), np.zeros(3)
        fb = self.feedback
        self.tracker.noisy = samples_needed(m, fb.tolerance, fb.orientation_tolerance) > 1
        w, u, saturated = self.tracker.command(now, m)
        plan = self.tracker.plan
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(u))):
            self.stop(now, 'aborted', 'aborted: the feedback produced a non-finite command '
                      '(bad odometry?)')
            return self._ramp_command(now) if self.ramp is not None else (np.zeros(3),
                                                                          np.zeros(3))
        self.last = w.copy()
        ended = self.tracker.ended_at
        if ended is not None:
            self.rest.add(m, self.feedback.tolerance, self.feedback.orientation_tolerance)
        if self.state == 'executing' and ended is not None:
            fb = self.feedback
            xy = self.rest.pose()[0] if self.rest.count else m.xy
            err = float(np.hypot(*(xy - self.goal)))
            # a required orientation is judged from the pose averaged at rest: wait for it
            # (at most REST_SAMPLES_MAX samples past the settle time while the ball is at rest)
            settled = self.rest.ready or not plan.required_orientation
            over = now - ended >= fb.settle_time and (settled or not at_rest(m.motion))
            if (err <= fb.tolerance and at_rest(m.motion) and settled) or over:
                ok = err <= fb.tolerance
                self.state = 'succeeded' if ok else 'aborted'
                self.message = (f'goal reached (closed loop): {err * 1000:.2f} mm from the goal'
                                if ok else f'goal missed (closed loop): {err * 1000:.2f} mm '
                                f'from the goal after the settle time')
                if self.tracker.slowed:
                    self.message += (f'; slowed down along the path in {self.tracker.slowed} '
                                     f'commands (to {self.tracker.min_rate:.2f} of the plan '
                                     'speed) to stay within the rotor speed limit')
                if self.tracker.saturated:
                    self.message += (f'; rotor speeds saturated in {self.tracker.saturated} '
                                     'commands')
                if self.tracker.voltage_saturated:
                    self.message += (f'; voltages saturated in '
                                     f'{self.tracker.voltage_saturated} commands')
                self.holding = True
                self._finished = True
        return w, u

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

    def _ramp_command(self, now: float) -> tuple[Vec, Vec]:
        assert self.ramp is not None and self.robot is not None
        w, dw, done = self.ramp.at(now)
        k = self.robot.rotor_inertia * (w @ self.robot.N)
        dk = self.robot.rotor_inertia * (dw @ self.robot.N)
        # (Omega' of the stop is not planned: its i N Omega' term is left to the clip)
        u = voltages(self.robot, k[None], dk[None], np.zeros((1, 3)), self.motor_law)[0]
        u = np.clip(u, -self.robot.voltage_limit, self.robot.voltage_limit)
        self.last = w.copy()
        if done:
            self.ramp = None
            if self.state == 'stopping':
                self.state = 'idle'
            self._finished = True
        return w, u

    def just_finished(self) -> bool:
        """Return True once, right after a plan or a stop ramp ended."""
        done, self._finished = self._finished, False
        return done

    def plan_time(self, now: float) -> float:
        """Return where on the plan's clock the execution is at ``now`` [s], in [0, duration].

        Open loop: ``now`` less the start; closed loop: the tracker's clock, which runs slower
        while the rotors are at their limit (:class:`sphere_control.feedback.Tracker`).
        """
        if self.plan is None:
            return 0.0
        if self.tracker is not None:
            return self.tracker.plan_time(now)
        return float(np.clip(now - self.t0, 0.0, self.plan.duration))

    def progress(self, now: float) -> float:
        """Fraction of the plan's time elapsed, in [0, 1]."""
        if self.plan is None:
            return 1.0 if self.state == 'succeeded' else 0.0
        return float(np.clip(self.plan_time(now) / self.plan.duration, 0.0, 1.0))

    def distance_to_goal(self, xy: Vec | None) -> float:
        """Distance from the ball to the goal's last point [m] (NaN when unknown)."""
        if xy is None:
            return float('nan')
        return float(np.linalg.norm(np.asarray(xy) - self.goal))
