"""The planner's goals (pure, no ROS): one state machine for every goal, whatever its source.

A goal arrives from the ``goal_path`` topic or the ``follow_path`` action and gets an id
(1, 2, 3, ... in order of arrival); every status report and every event names it. States
(:class:`GoalState`)::

    waiting --> planning --> executing --> succeeded | aborted | canceled
       |            |            |
       +------------+------------+--> preempted (a newer valid goal)     rejected (from any
                                      canceled   (cancel request)        of the first two)

- **waiting**: for the first odometry, or for the ball to come to rest after the stop ramp of
  the goal this one preempted or while the closed loop holds it at a reached goal
  (:data:`PREEMPT_REST_TIMEOUT`, then rejected). A ball that moves while nothing controls it
  rejects the goal at once.
- **planning**: on the plan worker's thread (:class:`sphere_control.plan_worker.PlanWorker`);
  a newer goal supersedes the job, whose result is then dropped.
- **executing**: :class:`sphere_control.execution.Execution` produces the commands at each
  :meth:`GoalExecutor.tick`; the goal ends as the execution does (``succeeded``; ``aborted``
  for a missed goal, a command beyond the limits or lost odometry).
- A goal whose message is invalid (frame, size, points, orientation) is **rejected** at once
  and does not disturb the active goal; a goal that cannot be planned is rejected when the
  planner says so. An empty path cancels the active goal, or is rejected when there is none.
- **Cancelling** an executing goal ramps the rotors to zero; the goal ends ``canceled`` when
  the ramp has ended. **Preempting** one ends it at once (``preempted``) and the new goal
  waits for the ramp and for rest.

After a closed-loop success the ball is held at the goal (station keeping) until the next goal
or until odometry stops. The node converts messages, calls these methods, publishes the
command a tick returns and turns the drained :meth:`GoalExecutor.events` into log lines,
status messages and action results.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
import math
import time
from typing import Any, Callable, Protocol

import numpy as np
from numpy.typing import NDArray

from sphere_common.errors import PlanningError, SphereError
from sphere_common.robot import RobotParams
from sphere_common.rotations import parse_quaternion
from sphere_control.correction import loop_path, MAX_CORRECTIONS
from sphere_control.correction import orientation_error, orientation_reached
from sphere_control.curves.waypoints import clean_points
from sphere_control.execution import Execution, Feedback, prepare
from sphere_control.feedback import at_rest, Measurement
from sphere_control.maneuver import Plan
from sphere_control.planning import PlanOptions

Vec = NDArray[np.float64]

#: How long a preempting goal waits for the ball to come to rest after the stop ramp [s]
#: (the ramp itself is at most a few seconds, plus the time the ball takes to settle).
PREEMPT_REST_TIMEOUT = 13.0
#: Odometry older than this [s] (or than odom_timeout, if longer) ends holding a reached goal.
HOLD_ODOM_TIMEOUT = 0.5


class GoalState(StrEnum):
    """The state of one goal (the strings are what /diagnostics and ~/goal_status show)."""

    IDLE = 'idle'               # (no goal yet)
    WAITING = 'waiting'
    PLANNING = 'planning'
    EXECUTING = 'executing'
    SUCCEEDED = 'succeeded'
    ABORTED = 'aborted'
    REJECTED = 'rejected'
    CANCELED = 'canceled'
    PREEMPTED = 'preempted'


#: States in which a goal has ended.
FINAL = frozenset({GoalState.SUCCEEDED, GoalState.ABORTED, GoalState.REJECTED,
                   GoalState.CANCELED, GoalState.PREEMPTED})


@dataclass(frozen=True)
class GoalPath:
    """A goal path as the planner uses it.

    :param frame_id: the path's header frame.
    :param points: waypoints (n, 2) [m].
    :param last_quat: the last pose's orientation (w, x, y, z), None for an empty path.
    :param stamp: the path's header stamp (sec, nanosec), echoed in every status.
    """

    frame_id: str
    points: Vec
    last_quat: Vec | None
    stamp: tuple[int, int] = (0, 0)

    @property
    def size(self) -> int:
        return int(self.points.shape[0])


def check_goal(goal: GoalPath, frame: str, max_points: int) -> None:
    """Frame and size of a goal (validity of the points is checked by the planner).

    :raises PlanningError: on a wrong frame or too many poses.
    """
    if goal.frame_id and goal.frame_id != frame:
        raise PlanningError(f'goal path is in frame {goal.frame_id!r}, but the odometry '
                            f'frame is {frame!r} (no tf here): publish it in {frame!r}')
    if goal.size > max_points:
        raise PlanningError(f'goal path has {goal.size} poses, more than max_waypoints = '
                            f'{max_points}')


@dataclass(frozen=True)
class GoalSettings:
    """What a goal is planned with (the planner's parameters when it is planned)."""

    robot: RobotParams
    options: PlanOptions
    feedback: Feedback | None       # None: open loop
    frame_id: str
    max_waypoints: int
    orientation_required: bool      # for topic goals (parameter final_orientation == 'path')
    trajectory_rate: float          # [Hz] of the timed plan published in open loop


@dataclass(frozen=True)
class OdomSample:
    """One odometry message as the planner uses it.

    :param motion: |v| + |Omega| less what the twist covariance explains (see
        :func:`sphere_control.ros_conversions.odometry_from_msg`).
    :param received: arrival time on the steady clock [s] (for the watchdogs).
    """

    t: float
    xy: Vec
    quat: Vec
    omega: Vec
    motion: float
    received: float
    #: standard deviations of the position [m] and of one orientation angle [rad], from the
    #: pose covariance (0 when it declares none)
    position_sigma: float = 0.0
    angle_sigma: float = 0.0


@dataclass
class GoalRecord:
    """One goal and what became of it."""

    goal_id: int
    source: str                     # 'topic' or 'action'
    path: GoalPath
    orientation_required: bool | None   # None: the planner's parameter decides
    state: GoalState = GoalState.WAITING
    message: str = ''
    point: Vec | None = None        # the goal's last point [m]
    quat: Vec | None = None         # the required final orientation, or None
    plan_duration: float = 0.0
    notes: tuple[str, ...] = ()     # the plan's notes (shown on /diagnostics, logged)
    corrections: int = 0            # corrective maneuvers for the orientation so far
    started: float = math.nan       # node time the plan started [s]
    canceling: str = ''             # why, while a cancel ramp runs
    waiting_since: float = 0.0      # node time it arrived (or the clock changed) [s]
    after_preemption: bool = False  # it preempted a moving goal: it waits for rest
    token: int = 0                  # the plan worker's job
    final_xy: Vec | None = None
    final_quat: Vec | None = None

    @property
    def active(self) -> bool:
        return self.state not in FINAL


@dataclass(frozen=True)
class Log:
    """A line for the node's log."""

    level: str                      # 'info', 'warning' or 'error'
    text: str


@dataclass(frozen=True)
class StatusChanged:
    """A goal changed state (or its message changed)."""

    record: GoalRecord


@dataclass(frozen=True)
class GoalEnded:
    """A goal reached a final state."""

    record: GoalRecord


@dataclass(frozen=True)
class PlanStarted:
    """A plan started: the node publishes its messages (timed plan in open loop)."""

    record: GoalRecord
    plan: Plan
    trajectory_rate: float | None   # None in closed loop (no timed plan is sent)


Event = Log | StatusChanged | GoalEnded | PlanStarted


class Worker(Protocol):
    """What the executor needs of :class:`sphere_control.plan_worker.PlanWorker`."""

    def submit(self, job: Callable[[], Any]) -> int: ...

    def cancel(self) -> None: ...

    def is_current(self, token: int) -> bool: ...


class GoalExecutor:
    """Every goal of one planner.

    :param worker: runs planning jobs off the caller's thread; results come back through
        :meth:`on_plan_ready` (on the caller's thread).
    :param settings: called when a goal is checked and planned: the current settings.
    """

    def __init__(self, worker: Worker, settings: Callable[[], GoalSettings]) -> None:
        self.worker = worker
        self.settings = settings
        self.execution = Execution()
        self.current: GoalRecord | None = None      # the latest goal that was not rejected
        self.latest: GoalRecord | None = None       # the latest goal, rejected or not
        self.odom: OdomSample | None = None
        self.rotor_speeds: Vec | None = None
        self.clock_problem = ''
        self._next_id = 1
        self._events: list[Event] = []
        self._plan_started_steady = 0.0     # steady-clock time the current plan started

    # -- queries ---------------------------------------------------------------------------
    def events(self) -> list[Event]:
        """Return the events since the last call (oldest first)."""
        out, self._events = self._events, []
        return out

    @property
    def reported(self) -> GoalRecord | None:
        """The goal /diagnostics describes: the active one, else the latest."""
        if self.current is not None and self.current.active:
            return self.current
        return self.latest

    @property
    def needs_tick(self) -> bool:
        """True while ticks have work.

        Commands (a plan, a ramp, a held goal) or a goal that waits for odometry or rest.
        """
        return (self.execution.moving or self.execution.holding
                or (self.current is not None and self.current.state == GoalState.WAITING))

    def progress(self, record: GoalRecord | None, now: float) -> float:
        """Fraction of the goal's plan time elapsed, in [0, 1].

        Never decreasing for one goal: during a corrective loop (the goal's own path is done)
        it stays 1.
        """
        if record is None:
            return 0.0
        if record.state == GoalState.SUCCEEDED or record.corrections > 0:
            return 1.0
        if record.plan_duration <= 0 or math.isnan(record.started):
            return 0.0
        if record is self.current and self.execution.plan is not None \
                and self.execution.state == 'executing':
            return self.execution.progress(now)     # the plan's clock (slower at a limit)
        return float(np.clip((now - record.started) / record.plan_duration, 0.0, 1.0))

    def distance_to_goal(self, record: GoalRecord | None) -> float:
        """From the ball's contact point to the goal's last point [m] (NaN when unknown)."""
        if record is None or self.odom is None:
            return math.nan
        point = record.point if record.point is not None else (
            record.path.points[-1] if record.path.size else None)
        if point is None:
            return math.nan
        return float(np.linalg.norm(self.odom.xy - point))

    def tracking_error(self, now: float) -> float:
        """From the ball's contact point to where the executing plan has it now [m]."""
        ex = self.execution
        if self.odom is None or ex.plan is None or ex.state != 'executing':
            return math.nan
        t = ex.plan_time(now)
        xy = ex.plan.sample(np.array([t])).position[0]
        return float(np.linalg.norm(self.odom.xy - xy))

    def measurement(self) -> Measurement | None:
        """Return the closed loop's measurement.

        The latest odometry with the rotor speeds of joint_states (the last command while none has
        arrived).
        """
        if self.odom is None:
            return None
        o = self.odom
        speeds = self.rotor_speeds if self.rotor_speeds is not None else self.execution.last
        return Measurement(o.t, o.xy, o.quat / np.linalg.norm(o.quat), o.omega, speeds,
                           o.motion, o.position_sigma, o.angle_sigma)

    # -- inputs ----------------------------------------------------------------------------
    def on_odometry(self, sample: OdomSample) -> None:
        self.odom = sample

    def on_rotor_speeds(self, speeds: Vec) -> None:
        self.rotor_speeds = speeds

    def set_clock_problem(self, problem: str) -> None:
        """Record that the planner clock and the odometry disagree ('': they agree).

        Goals are refused meanwhile.
        """
        self.clock_problem = problem

    def clock_changed(self, now: float) -> None:
        """Restart a waiting goal's wait at ``now``: the node clock switched time base."""
        if self.current is not None and self.current.state == GoalState.WAITING:
            self.current.waiting_since = now

    def on_goal(self, path: GoalPath, now: float, source: str = 'topic',
                orientation_required: bool | None = None) -> GoalRecord:
        """Return a goal arrived.

        An empty path on the topic cancels the active goal (and returns its record; it is no goal
        itself) or, with none active, is rejected; an invalid goal is rejected; a valid one
        preempts the active goal and is planned as soon as the ball is at rest. Returns the goal's
        record.
        """
        active = self.current if self.current is not None and self.current.active else None
        if path.size == 0 and active is not None and source == 'topic':
            # a cancel request, not a goal: it gets no id of its own
            self.cancel(active.goal_id, now, 'goal cancelled by an empty path')
            return active
        record = GoalRecord(self._next_id, source, path, orientation_required,
                            waiting_since=now)
        self._next_id += 1
        self.latest = record
        try:
            self._check(record)
        except (SphereError, ValueError) as exc:
            # ValueError: numerical input checks of numpy on a degenerate goal
            self._end(record, GoalState.REJECTED, f'goal rejected: {exc}')
            return record
        if active is not None:
            self._preempt(active, record, now)
        self.current = record
        self._emit(Log('info', f'goal {record.goal_id} received ({source}, {path.size} poses)'))
        self._try_plan(record, now)
        return record

    def on_unreadable_goal(self, reason: str, source: str = 'topic') -> GoalRecord:
        """Return a goal message that could not be read: it gets an id and is rejected."""
        record = GoalRecord(self._next_id, source, GoalPath('', np.zeros((0, 2)), None), None)
        self._next_id += 1
        self.latest = record
        self._end(record, GoalState.REJECTED, f'goal rejected: {reason}')
        return record

    def cancel(self, goal_id: int, now: float, reason: str = 'goal canceled') -> bool:
        """Cancel goal ``goal_id`` if it is the active one.

        A goal not yet executing ends at once, an executing one when its stop ramp has ended.
        Returns whether it was active.
        """
        record = self.current
        if record is None or record.goal_id != goal_id or not record.active:
            return False
        if record.state == GoalState.EXECUTING:
            if not record.canceling:
                record.canceling = reason
                self.execution.stop(now)
                record.message = f'{reason}: bringing the ball to rest'
                self._emit(Log('info', f'goal {goal_id}: {record.message}'))
                self._emit(StatusChanged(record))
            return True
        if record.state == GoalState.PLANNING:
            self.worker.cancel()
        self._end(record, GoalState.CANCELED, f'{reason} before it started', level='info')
        return True

    def on_plan_ready(self, token: int, result: Any, now: float, steady: float) -> None:
        """Start the plan of a finished planning job at ``now``, or reject the goal.

        The first command follows at once from :meth:`tick`; a rejection carries the planner's
        reason.
        """
        record = self.current
        if record is None or record.state != GoalState.PLANNING or token != record.token \
                or not self.worker.is_current(token):
            return
        if isinstance(result, (SphereError, ValueError)):
            self._end(record, GoalState.REJECTED, f'goal rejected: {result}')
            return
        if isinstance(result, Exception):
            self._end(record, GoalState.REJECTED,
                      f'goal rejected: planning failed: {type(result).__name__}: {result}')
            return
        if self.clock_problem:
            self._end(record, GoalState.REJECTED, f'goal rejected: {self.clock_problem}')
            return
        (plan, point), settings, planning_time = result
        self.execution.begin(plan, point, now, settings.feedback)
        self._plan_started_steady = steady
        record.point, record.plan_duration, record.started = point, plan.duration, now
        record.state, record.message = GoalState.EXECUTING, self.execution.message
        self._emit(Log('info', f'goal {record.goal_id} executing: {len(plan.phases)} phases, '
                               f'{plan.path_length:.3f} m in {plan.duration:.3f} s (planned '
                               f'in {planning_time * 1e3:.0f} ms)'))
        record.notes = plan.notes
        for note in plan.notes:     # e.g. a slower kind of plan than asked for: say so
            record.message += f'; {note}'
            self._emit(Log('warning', f'goal {record.goal_id}: {note}'))
        self._emit(StatusChanged(record))
        self._emit(PlanStarted(record, plan,
                               None if settings.feedback else settings.trajectory_rate))

    def tick(self, now: float, steady: float, odom_timeout: float
             ) -> tuple[Vec, Vec] | None:
        """Return the command to send now (rotor speeds, voltages), or None; advance every goal."""
        ex = self.execution
        if ex.holding and self.odom is not None \
                and steady - self.odom.received > max(odom_timeout, HOLD_ODOM_TIMEOUT):
            ex.holding = False
            self._emit(Log('warning', 'odometry lost: no longer holding the ball at the goal'))
        command = ex.command(now, self.measurement())
        record = self.current
        if record is not None and record.state == GoalState.EXECUTING:
            if record.canceling and ex.ramp is None:
                self._end(record, GoalState.CANCELED,
                          f'{record.canceling}: ball brought to rest', level='info')
            elif not record.canceling and ex.state in ('succeeded', 'aborted'):
                state, message = GoalState(ex.state), ex.message
                if state == GoalState.SUCCEEDED and record.quat is not None \
                        and ex.feedback is not None:
                    state, message = self._orientation_outcome(record, message)
                if state != GoalState.PLANNING:
                    self._end(record, state, message,
                              level='info' if state == GoalState.SUCCEEDED else 'error')
        if record is not None and record.state == GoalState.WAITING and ex.ramp is None:
            self._try_plan(record, now)
        return command

    def _orientation_outcome(self, record: GoalRecord, message: str
                             ) -> tuple[GoalState, str]:
        """Return how a closed-loop goal with a required orientation ends, or plan a correction.

        Within the closed loop's ``orientation_tolerance``: succeeded. Else a
        corrective loop is planned from the measured state (state PLANNING; the ball is held
        meanwhile), at most MAX_CORRECTIONS times; then aborted, saying how far off it is.
        """
        assert self.odom is not None and record.quat is not None and record.point is not None
        _, quat = self._rest_pose()
        error = orientation_error(quat, record.quat)
        spread = self.execution.rest_uncertainty
        told = (f'{message}; orientation {np.degrees(error):.2f} deg off the required one'
                + (f' (+- {np.degrees(spread):.2f} deg, the mean of the odometry at rest)'
                   if spread > 0 else '')
                + (f' after {record.corrections} corrective loops' if record.corrections
                   else ''))
        assert self.execution.feedback is not None
        if orientation_reached(error, spread, self.execution.feedback.orientation_tolerance):
            return GoalState.SUCCEEDED, told
        if record.corrections >= MAX_CORRECTIONS:
            return GoalState.ABORTED, told.replace('goal reached', 'orientation missed', 1)
        record.corrections += 1
        plan = self.execution.plan
        direction = np.array([1.0, 0.0])
        if plan is not None:
            ends = plan.sample(np.array([max(0.0, plan.duration - 0.05), plan.duration]))
            direction = ends.position[1] - ends.position[0]
        settings = self.settings()
        self._submit(record, loop_path(record.point, direction, settings.robot.radius),
                     settings, f'orientation {np.degrees(error):.2f} deg off the required one: '
                     f'planning corrective loop {record.corrections} (goal {record.goal_id})')
        self._emit(Log('info', record.message))
        return GoalState.PLANNING, record.message

    def _rest_pose(self) -> tuple[Vec, Vec]:
        """Return the ball's pose: averaged at rest after a closed-loop plan, else the odometry's.

        The average (:class:`sphere_control.feedback.RestAverage`) is sigma / sqrt(n) off where
        one noisy sample is sigma off.
        """
        assert self.odom is not None
        rest = self.execution.rest_pose() if self.execution.state == 'succeeded' else None
        if rest is not None:
            return rest
        return self.odom.xy, self.odom.quat / np.linalg.norm(self.odom.quat)

    def _submit(self, record: GoalRecord, points: Vec, settings: GoalSettings,
                message: str) -> None:
        """Plan ``points`` for ``record`` from the ball's pose on the worker (PLANNING).

        The pose is the one averaged at rest after a closed-loop plan (a corrective loop), else
        the latest odometry's.
        """
        xy, quat = self._rest_pose()
        args = (points, xy.copy(), quat.copy(), record.quat, settings.robot,
                settings.options, settings.feedback)

        def job() -> tuple[tuple[Plan, Vec], GoalSettings, float]:
            start = time.perf_counter()
            prepared = prepare(*args)
            return prepared, settings, time.perf_counter() - start

        record.state, record.message = GoalState.PLANNING, message
        record.token = self.worker.submit(job)
        self._emit(StatusChanged(record))

    def watchdog(self, now: float, steady: float, odom_timeout: float) -> None:
        """Abort an executing goal whose odometry stopped (steady clock).

        An executing goal without odometry for ``odom_timeout`` (counted from the later of the last
        odometry and the plan's start) is aborted and the rotors ramp to zero.
        """
        record = self.current
        if odom_timeout <= 0 or self.odom is None or record is None \
                or record.state != GoalState.EXECUTING or record.canceling \
                or not self.execution.moving:
            return
        age = steady - max(self.odom.received, self._plan_started_steady)
        if age > odom_timeout:
            message = (f'aborted: no odometry for {age:.2f} s (odom_timeout '
                       f'{odom_timeout:g} s); rotors ramped to zero')
            self.execution.stop(now, 'aborted', message)
            self._end(record, GoalState.ABORTED, message)

    # -- internals -------------------------------------------------------------------------
    def _emit(self, event: Event) -> None:
        self._events.append(event)

    def _end(self, record: GoalRecord, state: GoalState, message: str,
             level: str = 'error') -> None:
        record.state, record.message = state, message
        if self.odom is not None:
            record.final_xy, record.final_quat = self.odom.xy.copy(), self.odom.quat.copy()
        self._emit(Log(level, f'goal {record.goal_id} {state}: {message}'))
        self._emit(StatusChanged(record))
        self._emit(GoalEnded(record))

    def _check(self, record: GoalRecord) -> None:
        """Check a goal's message as far as it needs no odometry (raise on a bad goal)."""
        settings = self.settings()
        path = record.path
        check_goal(path, settings.frame_id, settings.max_waypoints)
        clean_points(path.points)
        required = settings.orientation_required if record.orientation_required is None \
            else record.orientation_required
        if required:
            record.quat = parse_quaternion(path.last_quat, 'final orientation (last pose)')

    def _preempt(self, active: GoalRecord, new: GoalRecord, now: float) -> None:
        if active.canceling:
            self._end(active, GoalState.CANCELED, f'{active.canceling}: superseded by goal '
                      f'{new.goal_id} during the stop', level='info')
        else:
            if active.state == GoalState.PLANNING:
                self.worker.cancel()
            self._end(active, GoalState.PREEMPTED, f'preempted by goal {new.goal_id}',
                      level='info')
        if self.execution.moving and self.execution.ramp is None:
            self.execution.stop(now)
        if self.execution.ramp is not None:
            new.after_preemption = True
            new.message = (f'goal {active.goal_id} preempted: bringing the ball to rest '
                           'before planning')

    def _try_plan(self, record: GoalRecord, now: float) -> None:
        """Plan ``record`` if the ball is known and at rest.

        Else wait (or give up after :data:`PREEMPT_REST_TIMEOUT`).
        """
        if self.execution.ramp is not None:
            record.after_preemption = True
            self._wait(record, record.message or 'waiting for the stop ramp to end before '
                       'planning')
            return
        if self.clock_problem:
            self._end(record, GoalState.REJECTED, f'goal rejected: {self.clock_problem}')
            return
        late = now - record.waiting_since > PREEMPT_REST_TIMEOUT
        if self.odom is None:
            if late:
                self._end(record, GoalState.REJECTED,
                          'goal rejected: no odometry received on odom')
            else:
                self._wait(record, 'goal received: waiting for odometry on odom')
            return
        if not at_rest(self.odom.motion):
            # The planner brings the ball to rest itself (a stop ramp ended, or it holds a
            # reached goal): wait for it; a ball nobody controls is not waited for.
            settling = record.after_preemption or self.execution.holding
            if not settling:
                self._end(record, GoalState.REJECTED, f'goal rejected: the ball is moving '
                          f'(|v| + |Omega| = {self.odom.motion:.3g}); a plan starts at rest')
            elif late:
                self._end(record, GoalState.REJECTED, 'goal rejected: the ball did not come '
                          'to rest' + (' after the preemption' if record.after_preemption
                                       else ' at the reached goal'))
            else:
                self._wait(record, record.message or 'waiting for the ball to come to rest '
                           'at the reached goal before planning')
            return
        self._submit(record, record.path.points, self.settings(),
                     f'planning a goal of {record.path.size} poses (goal {record.goal_id})')

    def _wait(self, record: GoalRecord, message: str) -> None:
        changed = record.state != GoalState.WAITING or record.message != message
        record.state, record.message = GoalState.WAITING, message
        if changed:
            self._emit(StatusChanged(record))


@dataclass
class FakeWorker:
    """A worker that runs jobs when asked (for tests and offline use).

    ``run()`` runs the latest job and returns (token, result), as the thread would deliver it.
    """

    jobs: list[tuple[int, Callable[[], Any]]] = field(default_factory=list)
    token: int = 0

    def submit(self, job: Callable[[], Any]) -> int:
        self.token += 1
        self.jobs = [(self.token, job)]
        return self.token

    def cancel(self) -> None:
        self.token += 1
        self.jobs = []

    def is_current(self, token: int) -> bool:
        return token == self.token

    def run(self) -> tuple[int, Any] | None:
        if not self.jobs:
            return None
        token, job = self.jobs.pop()
        try:
            return token, job()
        except Exception as exc:  # noqa: B902 - as the thread does: hand every failure on
            return token, exc
