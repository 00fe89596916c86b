"""The planner's goals (pure, no ROS): the one state machine of every goal, whatever its source.

A goal arrives from the ``goal_path`` topic or the ``follow_path`` action and gets an id
(1, 2, 3, ... in order of arrival); every status report and every event names it. A goal's
state (:class:`GoalState`, what ~/goal_status and /diagnostics show) and its sub-state
(:class:`Phase`) change only by :data:`TRANSITIONS`, a table checked at every change::

    (new) --> waiting/odometry | waiting/ramp | waiting/rest --> planning/goal
      |                                                              |
      +--> planning/goal --> executing/plan --> succeeded | aborted  |
      |                          |    ^                              |
      |                          |    +-- planning/correction <------+ (position or required
      |                          +--> executing/canceling --> canceled  orientation missed)
      +--> rejected                  (and from every active state: preempted, canceled, rejected
                                      as the table says)

- **waiting/transform**: the ball is ready but the goal's frame is not (yet) joined to the
  odometry frame by tf (until :data:`TRANSFORM_TIMEOUT` after the goal arrived, then rejected
  with the missing transform's frames);
  **waiting/odometry**: no odometry yet; **waiting/ramp**: the stop ramp of the goal this one
  preempted runs; **waiting/rest**: the ball, which the planner brought to rest itself (after a
  ramp, or while it holds a reached goal), still settles. At most :data:`PREEMPT_REST_TIMEOUT`,
  then rejected. A ball that moves while nothing controls it rejects the goal at once.
- **planning/goal**, **planning/correction**: on the plan worker's thread
  (:class:`sphere_control.plan_worker.PlanWorker`); a newer goal supersedes the job, whose
  result is then dropped.
- **executing/plan**: :class:`sphere_control.execution.Execution` produces the commands at each
  :meth:`GoalExecutor.tick`; the goal ends as the execution's :class:`Outcome` says
  (``succeeded``; ``aborted`` for a missed goal, a command beyond the limits or lost odometry),
  or, with the ball held still but off the goal's position or required orientation, plans a
  correction from its averaged pose (at most MAX_CORRECTIONS).
- **executing/canceling**: a cancel ramps the rotors to zero; ``canceled`` when the ramp has
  ended. Preempting an executing goal ends it at once (``preempted``); the new goal waits for
  the ramp and for rest.
- A goal whose message is invalid (frame, size, points, orientation) is **rejected** at once and
  does not disturb the active goal; a goal that cannot be planned is rejected when the planner
  says so. An empty path cancels the active goal, or is rejected when there is none.

After a closed-loop success the ball is held at the goal (station keeping) until the next goal
or until odometry stops: that is the execution's command source, not a goal's state. The node
converts messages, calls these methods, publishes the command a tick returns and turns the
drained :meth:`GoalExecutor.events` into log lines, status messages and action results.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
from enum import StrEnum
import math
import time
from typing import Any, Callable, Protocol

import numpy as np
from numpy.typing import NDArray

from sphere_common.errors import PlanningError, SphereError
from sphere_common.polyline import ahead_of
from sphere_common.robot import RobotParams
from sphere_common.rotations import parse_quaternion
from sphere_control.correction import MAX_CORRECTIONS
from sphere_control.correction import orientation_error, orientation_reached
from sphere_control.curves.waypoints import clean_points, polyline_gaps, resample, trace
from sphere_control.estimation import BALL_MIN_EXCITATION, BALL_MIN_SAMPLES, BallInertia
from sphere_control.estimation import DELAY_MAX, estimate_ball_inertia
from sphere_control.estimation import estimate_rotor_response, NotIdentifiable, RotorResponse
from sphere_control.execution import Execution, Feedback, Outcome, planning_robot, prepare
from sphere_control.execution import prepare_continuation, prepare_from_motion
from sphere_control.execution import prepare_lead_in, prepare_rest, prepare_two_rotor
from sphere_control.execution import Run, Source, start_route
from sphere_control.feedback import at_rest, Measurement
from sphere_control.frames import MissingTransform, TransformTree
from sphere_control.maneuver import MotionStart, Plan
from sphere_control.planning import MAX_TAKEOVER_SPIN, MIN_MOVING_SPEED, PlanOptions
from sphere_control.reorientation import plan_reorientation
from sphere_control.reserve import feedback_reserve, model_share, rolling_drain
from sphere_control.reserve import rotor_capacity
from sphere_control.rotor_monitor import RotorFailure, RotorMonitor, WINDOW

Vec = NDArray[np.float64]

#: How long a preempting goal waits for the ball to come to rest after the stop ramp [s]
#: (the ramp itself is at most a few seconds, plus the time the ball takes to settle).
PREEMPT_REST_TIMEOUT = 13.0
#: How long a goal in another frame waits for tf to join it to the odometry frame [s] (a goal
#: sent as the first transforms arrive, or at the first goal in another frame, before the
#: planner has heard its new tf subscription).
TRANSFORM_TIMEOUT = 3.0
#: Odometry older than this [s] (or than odom_timeout, if longer) ends holding a reached goal.
HOLD_ODOM_TIMEOUT = 0.5
#: Odometry samples and joint states kept to pair them by stamp (0.4 s at 50 Hz: more than
#: any bus delays one stream against the other).
PAIRING_SAMPLES = 20
#: Rotor-response estimates (:mod:`sphere_control.estimation`): one every ESTIMATE_PERIOD [s]
#: while there is data, from the last ESTIMATE_WINDOW [s] of commands and joint states.
ESTIMATE_PERIOD = 2.0
ESTIMATE_WINDOW = 4.0
#: An estimate is used once both standard deviations are within this share of the value
#: (or ESTIMATE_SIGMA_FLOOR [s]); it is reported when it differs from the stated lag by more
#: than ESTIMATE_TOLERANCE [s] (and three standard deviations).
ESTIMATE_SIGMA_SHARE = 0.25
ESTIMATE_SIGMA_FLOOR = 0.002
ESTIMATE_TOLERANCE = 0.005
#: The ball's inertia and m R^2 estimated from odometry and joint states
#: (:func:`sphere_control.estimation.estimate_ball_inertia`) count as precise (and are
#: reported when off the config) once each standard deviation is within this share of its
#: value; odometry samples kept for it.
BALL_SIGMA_SHARE = 0.01
BALL_SAMPLES = 1000
#: The ball's estimate uses the odometry of the last BALL_WINDOW seconds (a short goal's
#: whole motion), when the ball turned in the newest ESTIMATE_PERIOD of it.
BALL_WINDOW = 8.0
#: A window is estimated from only when the commands of its newest ESTIMATE_PERIOD (what the
#: last estimate did not see) range over this much [rad/s] on some rotor (largest less
#: smallest): a held ball's commands follow the odometry's noise, which summed over a window
#: looked like movement, and windows that only repeat a plan already used cost a third of
#: the holding planner's CPU.
ESTIMATE_MIN_MOVE = 5.0
#: Shortest reorientation maneuver [s]: slower than the time-optimal law (about 1.4 s for a
#: few degrees), so that lag of the rotors the planner does not know matters less.
CORRECTION_MIN_DURATION = 4.0
#: A path that continues the running plan (:meth:`GoalExecutor.on_goal`) is compared with the
#: plan from UPDATE_LOOKBACK [s] of plan time before the plan's clock (a path computed from
#: where the ball was a moment ago starts behind it) to its end, read at UPDATE_SAMPLES times;
#: both are resampled every UPDATE_SPACING of the tolerance for the distances.
UPDATE_LOOKBACK = 1.0
UPDATE_SAMPLES = 400
UPDATE_SPACING = 0.1
#: Any other goal (goal_update blend) takes over the rolling ball at speed
#: (:func:`sphere_control.planning.plan_from_motion`): planned from where the running plan
#: has the ball a lead after the goal came, and started there if planned by SWITCH_MARGIN
#: [s] before (else planned again, TAKEOVER_TRIES). The lead is SWITCH_LEAD_FACTOR times the
#: longest of the last PLANNING_TIMES planning times (a loaded machine plans slower), within
#: SWITCH_LEAD and SWITCH_LEAD_MAX [s]. The running plan must still roll TAKEOVER_REMAINING
#: [s] after the switch, its clock (path-velocity control) running at TAKEOVER_RATE at least.
SWITCH_LEAD = 0.5
SWITCH_LEAD_MAX = 2.0
SWITCH_LEAD_FACTOR = 2.0
PLANNING_TIMES = 3
#: A takeover planned too late is planned again (with the lead its planning time asks for)
#: up to TAKEOVER_TRIES times in all, then the ball is stopped first.
TAKEOVER_TRIES = 3
SWITCH_MARGIN = 0.02
TAKEOVER_REMAINING = 0.05
TAKEOVER_RATE = 0.5
#: Once the rotors' response is estimated, the rotor monitor allows healthy rotors at least
#: this lag and delay [s] (:class:`sphere_control.rotor_monitor.RotorMonitor`).
MONITOR_TAU = 0.05
MONITOR_DELAY = 0.15
#: Two rotors cannot hold the part of the ball's momentum about the contact point along the
#: normal of their plane (what a rolling resistance or a push left): the ball then spins down
#: slowly by itself. A two-rotor goal is planned once its motion is below this [m/s + rad/s]
#: (the closed loop takes the measured momentum into account from the first command).
TWO_ROTOR_REST = 0.05


@dataclass(frozen=True)
class Estimates:
    """One estimation job's result: each part an estimate, the reason there is none, or None.

    :param rotor: the rotors' lag and delay (:class:`RotorResponse`); :param ball: the ball's
        inertia, m R^2 and floor (:class:`BallInertia`).
    """

    rotor: RotorResponse | str | None
    ball: BallInertia | str | None


def _attempt(estimate: Callable[..., Any], args: tuple | None) -> Any:
    """Return ``estimate(*args)``, the reason it is not identifiable, or None without args."""
    if args is None:
        return None
    try:
        return estimate(*args)
    except NotIdentifiable as exc:
        return str(exc)


class GoalState(StrEnum):
    """The state of one goal (the strings are what /diagnostics and ~/goal_status show)."""

    IDLE = 'idle'               # (no goal yet: what the node reports before the first)
    WAITING = 'waiting'
    PLANNING = 'planning'
    EXECUTING = 'executing'
    SUCCEEDED = 'succeeded'
    ABORTED = 'aborted'
    REJECTED = 'rejected'
    CANCELED = 'canceled'
    PREEMPTED = 'preempted'


class Phase(StrEnum):
    """The sub-state of an active goal ('' in a final state)."""

    NONE = ''
    TRANSFORM = 'transform'     # waiting: for tf to join the goal's frame to the odometry's
    ODOMETRY = 'odometry'       # waiting: for the first odometry
    RAMP = 'ramp'               # waiting: for the stop ramp of the preempted goal
    REST = 'rest'               # waiting: for the ball the planner stopped or holds to settle
    GOAL = 'goal'               # planning the goal's path
    CORRECTION = 'correction'   # planning a correction (position or orientation missed)
    PLAN = 'plan'               # executing: following the plan
    CANCELING = 'canceling'     # executing: the stop ramp of a cancel


#: States in which a goal has ended.
FINAL = frozenset({GoalState.SUCCEEDED, GoalState.ABORTED, GoalState.REJECTED,
                   GoalState.CANCELED, GoalState.PREEMPTED})

_W, _P, _E = GoalState.WAITING, GoalState.PLANNING, GoalState.EXECUTING
_WAITING = ((_W, Phase.TRANSFORM), (_W, Phase.ODOMETRY), (_W, Phase.RAMP), (_W, Phase.REST))
_PLANNING = ((_P, Phase.GOAL), (_P, Phase.CORRECTION))
_ENDS = {state: (state, Phase.NONE) for state in FINAL}
#: Where a goal is (state, phase); NEW before its first state.
NEW = (GoalState.IDLE, Phase.NONE)
#: Every allowed change (from, to) of (state, phase), and nothing else.
TRANSITIONS: frozenset[tuple[tuple[GoalState, Phase], tuple[GoalState, Phase]]] = frozenset(
    [(NEW, to) for to in _WAITING + ((_P, Phase.GOAL), _ENDS[GoalState.REJECTED])]
    + [(at, to) for at in _WAITING for to in ((_P, Phase.GOAL), _ENDS[GoalState.REJECTED],
                                              _ENDS[GoalState.CANCELED],
                                              _ENDS[GoalState.PREEMPTED])]
    + [((_W, Phase.RAMP), (_W, Phase.REST))]
    + [((_W, at), (_W, Phase.TRANSFORM)) for at in (Phase.ODOMETRY, Phase.RAMP, Phase.REST)]
    + [((_W, Phase.TRANSFORM), (_W, Phase.REST))]
    + [(at, to) for at in _PLANNING for to in ((_E, Phase.PLAN), _ENDS[GoalState.REJECTED],
                                               _ENDS[GoalState.CANCELED],
                                               _ENDS[GoalState.PREEMPTED])]
    + [((_E, Phase.PLAN), to) for to in (_ENDS[GoalState.SUCCEEDED], _ENDS[GoalState.ABORTED],
                                         _ENDS[GoalState.PREEMPTED], (_P, Phase.CORRECTION),
                                         (_E, Phase.CANCELING))]
    + [((_E, Phase.CANCELING), _ENDS[GoalState.CANCELED])]
    # a path update that continues the running goal's plan (or its corrective loop)
    + [(NEW, (_E, Phase.PLAN)), (NEW, (_P, Phase.CORRECTION))]
    # a goal planned to take over the rolling ball at speed that cannot: it stops it first
    + [((_P, Phase.GOAL), (_W, Phase.RAMP))]
    # a lead-in that ended at rest (the rest of the plan could not take over at speed)
    + [((_E, Phase.PLAN), (_P, Phase.GOAL))]
    # a rotor failed: a goal being planned (for three rotors) ends at once, an executing one
    # when the ball is at rest (a waiting goal waits on: it is planned for the two left)
    + [(at, _ENDS[GoalState.ABORTED]) for at in _PLANNING]
    + [((_E, Phase.CANCELING), _ENDS[GoalState.ABORTED])])


class IllegalTransition(RuntimeError):
    """A change of a goal's state that :data:`TRANSITIONS` does not allow (a bug)."""


@dataclass(frozen=True)
class GoalPath:
    """A goal path as the planner uses it.

    :param frame_id: the path's header frame.
    :param points: waypoints (n, 2) [m].
    :param last_quat: the last pose's orientation (w, x, y, z), None for an empty path.
    :param stamp: the path's header stamp (sec, nanosec), echoed in every status.
    :param given_frame: the frame the client gave, when the path was transformed from it into
        ``frame_id`` (:mod:`sphere_control.frames`); '' when it came in ``frame_id``.
    """

    frame_id: str
    points: Vec
    last_quat: Vec | None
    stamp: tuple[int, int] = (0, 0)
    given_frame: str = ''

    @property
    def size(self) -> int:
        return int(self.points.shape[0])


def check_goal(goal: GoalPath, frame: str, max_points: int) -> None:
    """Frame and size of a goal (validity of the points is checked by the planner).

    :raises PlanningError: on a wrong frame or too many poses.
    """
    if goal.frame_id and goal.frame_id != frame:
        raise PlanningError(f'the path is in frame {goal.frame_id!r}, but the odometry frame '
                            f'is {frame!r} and no tf is known here: publish it in {frame!r}')
    if goal.size > max_points:
        raise PlanningError(f'the path has {goal.size} poses, more than max_waypoints = '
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
    #: what a goal arriving while a plan runs does (parameters goal_update and
    #: goal_update_tolerance): 'blend', a path that keeps to the running plan within
    #: ``update_tolerance`` [m] and ends where it does continues it, any other takes over the
    #: rolling ball at speed (where it can); 'stop': the ball is brought to rest and the goal
    #: planned from there
    goal_update: str = 'blend'
    update_tolerance: float = 0.02
    #: a goal from rest starts with a lead-in (parameter lead_in): a quick plan of its path's
    #: first stretch, which the whole plan takes over at speed
    #: (:func:`sphere_control.planning.plan_lead_in`)
    lead_in: bool = True


@dataclass
class GoalRecord:
    """One goal and what became of it (its state changes only through the executor)."""

    goal_id: int
    source: str                     # 'topic' or 'action'
    path: GoalPath
    orientation_required: bool | None   # None: the planner's parameter decides
    state: GoalState = GoalState.IDLE
    phase: Phase = Phase.NONE
    message: str = ''
    quat: Vec | None = None         # the required final orientation, or None
    run: Run | None = None          # its latest plan and when it started
    notes: tuple[str, ...] = ()     # the plan's notes (shown on /diagnostics, logged)
    corrections: int = 0            # corrective maneuvers for the orientation so far
    cancel_reason: str = ''         # why it is being canceled (phase CANCELING)
    waiting_since: float = 0.0      # node time it arrived (or the clock changed) [s]
    token: int = 0                  # the plan worker's job
    final_xy: Vec | None = None
    final_quat: Vec | None = None
    #: while its plan is a lead-in (until the rest of the plan takes over): the waypoints
    #: from the ball it was planned from (their last one the goal's point)
    lead_in: Vec | None = None
    #: the lead-in's plan time where the rest of the plan took over [s], or None; the
    #: largest progress reported (progress never decreases)
    lead_time: float | None = None
    progress_seen: float = 0.0
    #: a rotor failed while it executed: it ends aborted (not canceled) when the ball is at rest
    abort_at_rest: bool = False

    @property
    def active(self) -> bool:
        return self.state not in FINAL

    @property
    def plan_duration(self) -> float:
        """Duration of its latest plan [s] (0 before one)."""
        return self.run.duration if self.run is not None else 0.0

    @property
    def point(self) -> Vec | None:
        """Return the goal point [m]: the plan's end, else the path's last one (or None)."""
        if self.lead_in is not None:
            return self.lead_in[-1]
        if self.run is not None:
            return self.run.point
        return self.path.points[-1] if self.path.size else None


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
    run: Run
    trajectory_rate: float | None   # None in closed loop (no timed plan is sent)
    #: a plan that takes over at a switch: the running plan, its plan time now and at the
    #: switch, and the node time now (its planned path is published from now on, so that a
    #: viewer that joins late still has the stretch the ball rolls until the switch)
    prefix: tuple[Plan, float, float, float] | None = None


@dataclass(frozen=True)
class RotorFailed:
    """A rotor was declared failed (the node reports it on /diagnostics as an error)."""

    failure: RotorFailure


Event = Log | StatusChanged | GoalEnded | PlanStarted | RotorFailed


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
    :param on_transition: called as ``(record, before, after)`` at every change of a goal's
        (state, phase) (tests collect them).
    """

    def __init__(self, worker: Worker, settings: Callable[[], GoalSettings],
                 on_transition: Callable[[GoalRecord, tuple, tuple], None] | None = None
                 ) -> None:
        self.worker = worker
        self.settings = settings
        self.execution = Execution()
        self.current: GoalRecord | None = None      # the latest goal that was not rejected
        self.latest: GoalRecord | None = None       # the latest goal, rejected or not
        self.odom: Measurement | None = None
        self.rotor_speeds: Vec | None = None
        #: the latest odometry samples and stamped joint states, to pair them by stamp
        self._odoms: deque[Measurement] = deque(maxlen=PAIRING_SAMPLES)
        self._joints: deque[tuple[float, Vec]] = deque(maxlen=PAIRING_SAMPLES)
        #: the commands sent and the stamped joint states of the last seconds, for estimates
        self._sent: deque[tuple[float, Vec]] = deque(maxlen=1000)
        self._seen: deque[tuple[float, Vec]] = deque(maxlen=500)
        #: the latest usable estimate of the rotors' lag and delay, and when the next is due
        self.rotor_estimate: RotorResponse | None = None
        self._estimate_due = -math.inf
        self._reported_estimate: RotorResponse | None = None
        #: odometry samples paired with the rotor speeds (t, quat, Omega, speeds), the latest
        #: estimate of the ball's inertia, m R^2, floor and M (published), the last reported
        self._paired: deque[tuple[float, Vec, Vec, Vec]] = deque(maxlen=BALL_SAMPLES)
        self.ball_estimate: BallInertia | None = None
        self._reported_ball: BallInertia | None = None
        #: why goals are refused now ('' when the planner clock and the odometry agree)
        self.clock_problem = ''
        self._on_transition = on_transition
        self._next_id = 1
        self._events: list[Event] = []
        #: the transforms goals in other frames are taken through (None: only odom goals)
        self.frames: TransformTree | None = None
        self._plan_started_steady = 0.0     # steady-clock time the current plan started
        #: planning jobs of goals that take over the rolling ball: token -> (switch time,
        #: lead [s], try, the running plan's time at the switch); the latest planning times [s]
        #: (the lead follows them)
        self._switch: dict[int, tuple[float, float, int, float]] = {}
        #: planning jobs of lead-ins (token -> the waypoints from the ball) and of the rest of
        #: the plans that take over from them (tokens)
        self._lead_ins: dict[int, Vec] = {}
        self._refining: set[int] = set()
        #: a lead-in's rest, planned from the second command period on (its planning would
        #: take the interpreter from the first command), or None
        self._refine_due: GoalRecord | None = None
        self._planning_times: deque[float] = deque(maxlen=PLANNING_TIMES)
        #: a fixed takeover lead [s], or None: from the planning times (a fake clock, on
        #: which planning takes no time, fixes it: its runs then do not depend on the
        #: machine's speed)
        self.switch_lead: float | None = None
        #: steady-clock times of the last watchdog call and of the end of the caller's last
        #: stall (odometry that arrived meanwhile may not be read yet)
        self._watchdog_last: float | None = None
        self._stalled_at = 0.0
        #: rotor failures: the monitor, the dead rotor (0..2, or None: three rotors), the
        #: failure declared (None when the dead rotor was set by hand) and one waiting for the
        #: next tick; whether the monitor runs
        self.monitor = RotorMonitor()
        self.dead_rotor: int | None = None
        self.rotor_failure: RotorFailure | None = None
        self._failure_due: RotorFailure | None = None
        self.monitor_enabled = True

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
        return (self.execution.source != Source.NONE
                or (self.current is not None and self.current.state == GoalState.WAITING))

    @property
    def holding(self) -> bool:
        """Say whether the ball is held at a reached goal."""
        return self.execution.holding

    def saturation(self) -> tuple[int, int]:
        """Return the commands clipped to the rotor speed and to the voltage limit in this plan."""
        return self.execution.saturated, self.execution.voltage_saturated

    def progress(self, record: GoalRecord | None, now: float) -> float:
        """Fraction of the goal's plan time elapsed, in [0, 1].

        Never decreasing for one goal: during a correction (the goal's own path is done)
        it stays 1.
        """
        if record is None or record.run is None:
            return 0.0
        if record.state == GoalState.SUCCEEDED or record.corrections > 0:
            return 1.0
        ex, run = self.execution, record.run
        if record.lead_in is not None and self._following(record):
            # a lead-in: its share of the path, as far as its clock has got
            lead = run.plan
            share = lead.path_length / max(lead.path_length, float(np.linalg.norm(
                np.diff(record.lead_in, axis=0), axis=1).sum()))
            value = ex.progress(now) * share
        elif self._following(record):
            value = ex.progress(now)            # the plan's clock (slower at a limit)
            if record.lead_time is not None:    # (after its lead-in: the two plans' time)
                value = (record.lead_time + ex.plan_time(now)) / (record.lead_time
                                                                  + run.duration)
        else:
            value = float(np.clip((now - run.t0) / run.duration, 0.0, 1.0))
        record.progress_seen = max(record.progress_seen, value)
        return record.progress_seen

    def distance_to_goal(self, record: GoalRecord | None) -> float:
        """From the ball's contact point to the goal's last point [m] (NaN when unknown)."""
        point = record.point if record is not None else None
        if point is None or self.odom is None:
            return math.nan
        return float(np.linalg.norm(self.odom.xy - point))

    def tracking_error(self, now: float) -> float:
        """From the ball's contact point to where the executing plan has it now [m]."""
        record = self.current
        if self.odom is None or record is None or not self._following(record):
            return math.nan
        run = record.run
        xy = run.plan.sample(np.array([self.execution.plan_time(now)])).position[0]
        return float(np.linalg.norm(self.odom.xy - xy))

    def _following(self, record: GoalRecord) -> bool:
        """Say whether ``record``'s plan is the one the execution follows now."""
        return (record.phase == Phase.PLAN and record.run is not None
                and self.execution.run is record.run and self.execution.plan is not None)

    def measurement(self) -> Measurement | None:
        """Return the closed loop's measurement: odometry and rotor speeds paired by stamp.

        The momentum M = Rq (A Omega + K) needs Omega (odometry) and K (joint_states) of the
        same instant: paired by arrival, a rotor speed 20 ms older than the odometry's Omega
        made M wrong by 20 ms of rotor acceleration whenever the rotors changed speed, and the
        closed loop went unstable on a bus that delays joint_states more than odometry. So the
        measurement is the latest odometry sample stamped at or before the latest joint
        state, with the rotor speeds interpolated (linearly) to its stamp; while no joint
        state is as recent as any odometry kept, the oldest odometry kept. Joint states without
        a stamp (``None``) pair with the latest odometry; while none has arrived, the last
        command stands in.
        """
        if self.odom is None:
            return None
        if not self._joints:
            if self.rotor_speeds is not None:
                return self.odom.paired(self.rotor_speeds)
            return self.odom.paired(self.execution.last, measured=False)
        t_js = self._joints[-1][0]
        odom = self.odom
        if t_js < odom.t:
            older = [o for o in self._odoms if o.t <= t_js]
            odom = older[-1] if older else self._odoms[0]
            return odom.paired(self._speeds_at(odom.t), self.odom.received)
        return odom.paired(self._speeds_at(odom.t))

    def _speeds_at(self, t: float) -> Vec:
        """Rotor speeds of the joint states kept, interpolated to stamp ``t`` (held outside)."""
        joints = self._joints
        if t >= joints[-1][0] or len(joints) == 1:
            return joints[-1][1]
        ts = np.array([j[0] for j in joints])
        ws = np.array([j[1] for j in joints])
        return np.array([np.interp(t, ts, ws[:, k]) for k in range(ws.shape[1])])

    # -- inputs ----------------------------------------------------------------------------
    def on_odometry(self, sample: Measurement, now: float | None = None) -> None:
        """Take one odometry sample (unit quaternion, stamped, ``rotor_speed`` None).

        With ``now`` (the node clock [s]) a goal waiting for odometry is tried at once, not at
        the next tick (on sim time a clock that stands still, as a simulator in lockstep holds
        it for the first command, brings no tick).
        """
        if self._odoms and sample.t < self._odoms[-1].t:
            self._odoms.clear()         # the clock went back (a replayed bag, a reset sim)
            self._joints.clear()
        self.odom = sample
        self._odoms.append(sample)
        record = self.current
        if now is not None and record is not None and record.state == GoalState.WAITING \
                and record.phase == Phase.ODOMETRY:
            self._try_plan(record, now)

    def on_rotor_speeds(self, speeds: Vec, stamp: float | None = None) -> None:
        """Take the rotor speeds of one joint state, stamped at ``stamp`` [s] (node clock).

        Paired with the odometry of the same instant (:meth:`measurement`); ``None``: the
        speeds are taken as of the latest odometry.
        """
        self.rotor_speeds = speeds
        if stamp is None:
            self._joints.clear()
            return
        if self._joints and stamp < self._joints[-1][0]:
            self._joints.clear()
            self._seen.clear()
            self._sent.clear()
        self._joints.append((float(stamp), np.asarray(speeds, dtype=float)))
        self._seen.append(self._joints[-1])
        # (closed loop only: in open loop the rotors may follow a timed plan published once,
        # which starts when it arrives, not the commands streamed meanwhile)
        if self.monitor_enabled and self.dead_rotor is None and self._sent \
                and self._failure_due is None and self.execution.feedback is not None:
            failure = self.monitor.check(self._recent_sent(float(stamp)), self._seen)
            if failure is not None:
                self._failure_due = failure

    def _recent_sent(self, stamp: float) -> list[tuple[float, Vec]]:
        """Return the commands the monitor needs for the joint state at ``stamp``, oldest first."""
        horizon = stamp - WINDOW - self.monitor.delay_max - 0.05
        recent = []
        for item in reversed(self._sent):
            recent.append(item)
            if item[0] < horizon:
                break
        recent.reverse()
        return recent

    # -- a failed rotor ----------------------------------------------------------------------
    def set_dead_rotor(self, rotor: int | None, now: float, why: str = '') -> None:
        """Drive with the rotors other than ``rotor`` from now on (None: all three again).

        A rotor declared failed by the monitor comes here too; the user may state one (a rotor
        known to be broken) or clear it (repaired). The running goal, if any, is ended (the
        ball brought to rest with the other rotors first) when a rotor is lost.
        """
        if rotor == self.dead_rotor:
            return
        self.dead_rotor = rotor
        self.execution.dead = rotor
        self.monitor.reset()
        if rotor is None:
            self.rotor_failure = None
            self._emit(Log('info', 'all three rotors in use again'))
            return
        reason = why or f'rotor {rotor + 1} stated failed'
        self._emit(Log('error', f'{reason}: from now on goals are driven with rotors '
                       f'{", ".join(str(k + 1) for k in range(3) if k != rotor)} only'))
        record = self.current
        if record is None or not record.active:
            if self.execution.source in (Source.PLAN, Source.HOLD):
                self.execution.stop(now)
            return
        message = f'aborted: {reason}'
        if record.state == GoalState.WAITING:
            return
        if record.state == GoalState.EXECUTING:
            if record.phase != Phase.CANCELING:
                record.cancel_reason = message
                self.execution.stop(now)
                self._go(record, GoalState.EXECUTING, Phase.CANCELING,
                         f'{message}: bringing the ball to rest with the other two rotors')
            record.abort_at_rest = True
            return
        if record.state == GoalState.PLANNING:
            self.worker.cancel()
        if self.execution.source == Source.PLAN:
            self.execution.stop(now)
        self._end(record, GoalState.ABORTED, message)

    def _two_rotor_robot(self, robot: RobotParams) -> RobotParams:
        """Return the robot of two-rotor plans and their tracking: the estimated ball if precise.

        Two rotors spin the ball in place only on the turning circle (gamma, I e) = 0, which
        the inertia places: the config's may be a few per cent off the ball's, the estimate
        (:meth:`on_ball_estimate`) within BALL_SIGMA_SHARE.
        """
        est = self.ball_estimate
        if est is None or not est.precise(BALL_SIGMA_SHARE):
            return robot
        try:
            return robot.replace(inertia=tuple(float(v) for v in est.inertia),
                                 mass=float(est.d) / robot.radius ** 2)
        except SphereError:         # (an estimate no rigid body has: the config's)
            return robot

    def _rotor_failed(self, failure: RotorFailure, now: float) -> None:
        self.rotor_failure = failure
        self._emit(RotorFailed(failure))
        self.set_dead_rotor(failure.rotor, now, failure.describe())

    # -- what the config gets wrong, estimated ----------------------------------------------
    def estimation_job(self, now: float) -> Callable[[], Estimates] | None:
        """Return a job that estimates what the config gets wrong now, or None when not due.

        Every ESTIMATE_PERIOD: the rotors' lag and delay from the commands sent and the stamped
        joint states of the last ESTIMATE_WINDOW seconds, when the commands moved since the
        last estimate (ESTIMATE_MIN_MOVE); the ball's inertia, m R^2 and floor from the
        odometry of the last BALL_WINDOW seconds paired with the rotor speeds, when the ball
        turned since the last estimate (BALL_MIN_EXCITATION).
        A fraction of a second of work: run it off the executor thread. Each part is an
        estimate or the reason there is none.
        """
        if now < self._estimate_due:
            return None
        start = now - ESTIMATE_WINDOW
        rotor = ball = None
        sent = [c for c in self._sent if c[0] >= start - DELAY_MAX]
        seen = [j for j in self._seen if j[0] >= start]
        if len(seen) >= 20 and len(sent) >= 20:
            cmd_t, cmd_u = np.array([c[0] for c in sent]), np.array([c[1] for c in sent])
            new = cmd_u[cmd_t >= now - ESTIMATE_PERIOD]
            # (a held ball: nothing new to learn from, and no CPU spent on it)
            if new.shape[0] >= 2 and float(np.ptp(new, axis=0).max()) >= ESTIMATE_MIN_MOVE:
                js_t, js_w = np.array([j[0] for j in seen]), np.array([j[1] for j in seen])
                if self.dead_rotor is not None:     # (the live rotors only)
                    live = [k for k in range(3) if k != self.dead_rotor]
                    cmd_u, js_w = cmd_u[:, live], js_w[:, live]
                rotor = (cmd_t, cmd_u, js_t, js_w)
        paired = [s for s in self._paired if s[0] >= now - BALL_WINDOW]
        if len(paired) >= BALL_MIN_SAMPLES:
            t = np.array([s[0] for s in paired])
            omega = np.array([s[2] for s in paired])
            recent = omega[t >= now - ESTIMATE_PERIOD]
            if len(recent) >= 2 and float(np.ptp(recent, axis=0).max()) >= BALL_MIN_EXCITATION:
                ball = (t, np.array([s[1] for s in paired]), omega,
                        np.array([s[3] for s in paired]))
        if rotor is None and ball is None:
            return None
        self._estimate_due = now + ESTIMATE_PERIOD
        settings = self.settings()
        robot = settings.robot if settings is not None else None

        def job() -> Estimates:
            return Estimates(_attempt(estimate_rotor_response, rotor),
                             _attempt(estimate_ball_inertia, ball + (robot,))
                             if ball is not None and robot is not None else None)
        return job

    def on_estimates(self, result: Any) -> None:
        """Take an estimation job's result (:meth:`on_rotor_estimate`, :meth:`on_ball_estimate`).

        Anything else (a job that raised) is ignored.
        """
        if isinstance(result, Estimates):
            self.on_rotor_estimate(result.rotor)
            self.on_ball_estimate(result.ball)

    def on_ball_estimate(self, result: Any) -> None:
        """Take a ball-inertia estimate: keep it (it is published), say when it disagrees.

        The log says so when a precise estimate (every standard deviation within
        BALL_SIGMA_SHARE) differs from the config by more than ``feedback.inertia_tolerance``.
        The plans keep the config's inertia: the estimate leans on the config's rotor axes,
        and a few degrees of error there move it by more than the config is off
        (docs/estimation.md); the momentum M it also estimates is what the closed loop
        measures every command period anyway.
        """
        if not isinstance(result, BallInertia):
            return
        self.ball_estimate = result
        settings = self.settings()
        if settings is None or settings.feedback is None or not result.precise(
                BALL_SIGMA_SHARE):
            return
        robot, share = settings.robot, settings.feedback.inertia_tolerance
        last = self._reported_ball
        if result.differs_from(robot, share) and (last is None or any(
                abs(a - b) > share * abs(b) for a, b in zip(
                    (*result.inertia, result.d), (*last.inertia, last.d)))):
            self._reported_ball = result
            inertia = ', '.join(f'{v:.4g} +- {s:.2g}' for v, s in zip(
                result.inertia, result.inertia_sigma))
            self._emit(Log('warning', f'ball inertia estimated from odometry and joint states: '
                           f'I = ({inertia}) kg m^2, m R^2 = {result.d:.4g} +- '
                           f'{result.d_sigma:.2g} kg m^2; the config states I = '
                           f'({", ".join(f"{v:.4g}" for v in robot.inertia)}), m R^2 = '
                           f'{robot.D:.4g} (robot.inertia, robot.mass; more than '
                           f'{100 * share:g} % off, feedback.inertia_tolerance). The plans keep '
                           "the config's: check the rotor axes first (robot.rotor_axes), a few "
                           'degrees there move this estimate by more'))

    def on_rotor_estimate(self, result: Any) -> None:
        """Take an estimation job's result: use it once it is precise, say when it disagrees.

        A usable estimate replaces the stated lag (``feedback.rotor_time_constant``,
        ``feedback.rotor_delay``) in the plans that start from now on (the next goal, the
        corrections); the log says so when they differ by more than ESTIMATE_TOLERANCE.
        """
        if not isinstance(result, RotorResponse):
            return          # none this time, not identifiable, or failed
        tau, delay = result.time_constant, result.delay
        if result.time_constant_sigma > max(ESTIMATE_SIGMA_SHARE * tau, ESTIMATE_SIGMA_FLOOR) \
                or result.delay_sigma > max(ESTIMATE_SIGMA_SHARE * delay, ESTIMATE_SIGMA_FLOOR):
            return
        self.rotor_estimate = result
        # (the monitor allows healthy rotors twice the lag estimated, three sigmas more)
        self.monitor.set_response(
            max(MONITOR_TAU, 2.0 * tau + 3.0 * result.time_constant_sigma),
            max(MONITOR_DELAY, 1.5 * delay + 3.0 * result.delay_sigma + 0.01))
        settings = self.settings()
        feedback = settings.feedback if settings is not None else None
        if feedback is None:
            return
        gains = feedback.gains
        last = self._reported_estimate
        if result.differs_from(gains.rotor_time_constant, gains.rotor_delay,
                               ESTIMATE_TOLERANCE) and (
                last is None or last.differs_from(tau, delay, ESTIMATE_TOLERANCE)):
            self._reported_estimate = result
            self._emit(Log('warning', f'rotor response estimated from joint states: time '
                           f'constant {tau * 1e3:.1f} +- {result.time_constant_sigma * 1e3:.1f}'
                           f' ms, delay {delay * 1e3:.1f} +- {result.delay_sigma * 1e3:.1f} ms; '
                           f'the config states {gains.rotor_time_constant * 1e3:.1f} ms and '
                           f'{gains.rotor_delay * 1e3:.1f} ms (feedback.rotor_time_constant, '
                           'feedback.rotor_delay): the next plans use the estimate'))

    def _with_estimate(self, feedback: Feedback | None) -> Feedback | None:
        """Closed-loop settings with the estimated rotor lag and delay, when there is one."""
        est = self.rotor_estimate
        if feedback is None or est is None:
            return feedback
        return replace(feedback, gains=replace(feedback.gains,
                                               rotor_time_constant=est.time_constant,
                                               rotor_delay=est.delay))

    def _with_reserve(self, record: GoalRecord, feedback: Feedback | None, robot: RobotParams,
                      path_length: float) -> Feedback | None:
        """Closed-loop settings with the reserve the evidence asks for (sphere_control.reserve).

        A precise ball estimate (floor, inertia) can only raise the configured reserve; the log
        says so.
        """
        if feedback is None:
            return None
        est = self.ball_estimate
        if est is not None and not est.precise(BALL_SIGMA_SHARE):
            est = None
        reserve = feedback_reserve(feedback.reserve, robot, est, path_length,
                                   record.quat is not None)
        if reserve <= feedback.reserve:
            return feedback
        assert est is not None
        drained = rolling_drain(est, path_length, robot.radius)
        capacity = rotor_capacity(robot)
        if drained > capacity:
            self._emit(Log('warning', f'goal {record.goal_id}: the estimated rolling '
                           f'resistance {est.floor[0]:.3g} N m s takes up to {drained:.3g} '
                           f'kg m^2/s of momentum over {path_length:.2f} m, and the rotors '
                           f'hold at most {capacity:.3g} (robot.rotor_speed_limit): the goal '
                           'may be missed (shorter goals, or a floor that rolls easier)'))
        self._emit(Log('info', f'goal {record.goal_id}: planned with {100 * reserve:.0f} % of the '
                               f'rotor limits free for the feedback (configured '
                               f'{100 * feedback.reserve:.0f} %): the estimated rolling '
                               f'resistance {est.floor[0]:.3g} N m s over {path_length:.2f} m, '
                               f'the inertia {100 * model_share(robot, est):.1f} % off'))
        return replace(feedback, reserve=reserve)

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
        record = self._new_record(path, source, orientation_required, now)
        try:
            self._check(record)
        except (SphereError, ValueError) as exc:
            # ValueError: numerical input checks of numpy on a degenerate goal
            self._end(record, GoalState.REJECTED, str(exc))
            return record
        if active is not None and self.dead_rotor is not None:
            self._preempt(active, record, now, 'two rotors: the ball is stopped first')
        elif active is not None:
            kept = self._keeps_to_plan(active, record, now)
            if isinstance(kept, float):
                self.current = record
                self._continue(active, record, kept)
                return record
            takeover = self._takeover_start(active, record, now) if kept else None
            if takeover is not None:
                self.current = record
                self._take_over(active, record, now, *takeover, kept)
                return record
            self._preempt(active, record, now, kept)
        self.current = record
        given = record.path.given_frame
        moved = f', transformed from {given!r} to {record.path.frame_id!r}' if given else ''
        self._emit(Log('info', f'goal {record.goal_id} received ({source}, {path.size} poses'
                       f'{moved})'))
        self._try_plan(record, now)
        return record

    def on_unreadable_goal(self, reason: str, source: str = 'topic') -> GoalRecord:
        """Return a goal message that could not be read: it gets an id and is rejected."""
        record = self._new_record(GoalPath('', np.zeros((0, 2)), None), source, None, 0.0)
        self._end(record, GoalState.REJECTED, reason)
        return record

    def cancel(self, goal_id: int, now: float, reason: str = 'goal canceled') -> bool:
        """Cancel goal ``goal_id`` if it is the active one.

        A goal not yet executing ends at once, an executing one when its stop ramp has ended.
        Returns whether it was active.
        """
        record = self.current
        if record is None or record.goal_id != goal_id or not record.active:
            return False
        if record.phase == Phase.CANCELING:
            return True
        if record.state == GoalState.EXECUTING:
            record.cancel_reason = reason
            self.execution.stop(now)
            self._go(record, GoalState.EXECUTING, Phase.CANCELING,
                     f'{reason}: bringing the ball to rest')
            self._emit(Log('info', f'goal {goal_id}: {record.message}'))
            return True
        if record.state == GoalState.PLANNING:
            self.worker.cancel()
        if self.execution.source == Source.PLAN:     # (planned to take over at speed)
            self.execution.stop(now)
        self._end(record, GoalState.CANCELED, f'{reason} before it started', level='info')
        return True

    def on_plan_ready(self, token: int, result: Any, now: float, steady: float) -> None:
        """Start the plan of a finished planning job at ``now``, or reject the goal.

        The first command follows at once from :meth:`tick`; a rejection carries the planner's
        reason.
        """
        record = self.current
        if record is not None and token in self._refining and token == record.token \
                and self.worker.is_current(token):
            self._refined(record, token, result, now)
            return
        if record is None or record.state != GoalState.PLANNING or token != record.token \
                or not self.worker.is_current(token):
            return
        route = self._lead_ins.pop(token, None)
        if isinstance(result, tuple) and route is None:
            # (a lead-in's planning time says nothing of the whole plan's, which the lead
            # of a takeover must cover)
            self._planning_times.append(float(result[2]))
        switch, lead, tries, at = self._switch.pop(token, (None, 0.0, 0, None))
        if switch is not None:
            late = now > switch - SWITCH_MARGIN
            again = self._motion_ahead(record, now) if late and tries < TAKEOVER_TRIES \
                else None
            if again is not None:   # (the lead follows the planning time just measured)
                self._submit_takeover(record, now, *again, tries + 1,
                                      f'planning again from the rolling ball (planned '
                                      f'{(now - switch + lead) * 1e3:.0f} ms after the last '
                                      f'try, later than its {lead * 1e3:.0f} ms)')
                return
            if late or isinstance(result, Exception) or self.execution.source != Source.PLAN:
                why = (f'planned {(now - switch + lead) * 1e3:.0f} ms after it came, '
                       f'later than the {lead * 1e3:.0f} ms it had' if late
                       else str(result) if isinstance(result, Exception)
                       else 'the running plan ended first')
                self.execution.stop(now)
                self._go(record, GoalState.WAITING, Phase.RAMP, 'planned by stopping first: '
                         f'it cannot take over the rolling ball ({why}); bringing the ball '
                         'to rest')
                self._emit(Log('info', f'goal {record.goal_id}: {record.message}'))
                return
        if isinstance(result, (SphereError, ValueError)):
            self._end(record, GoalState.REJECTED, str(result))
            return
        if isinstance(result, Exception):
            self._end(record, GoalState.REJECTED,
                      f'planning failed: {type(result).__name__}: {result}')
            return
        if self.clock_problem:
            self._end(record, GoalState.REJECTED, self.clock_problem)
            return
        (plan, point), settings, planning_time = result
        run = Run(plan, point, now if switch is None else switch)
        if switch is None:
            self.execution.begin(run, self._with_estimate(settings.feedback))
        else:       # the running plan goes on until the switch, where this one has the ball
            self.execution.begin_at(run, self._with_estimate(settings.feedback), at)
        self._plan_started_steady = steady
        record.run, record.notes, record.lead_in = run, plan.notes, route
        message = '; '.join(((f'taking over the rolling ball at speed in '
                              f'{(switch - now) * 1e3:.0f} ms: ' if switch is not None else '')
                             + self.execution.message_of(run),) + plan.notes)
        kind = 'a lead-in of ' if route is not None else ''
        self._emit(Log('info', f'goal {record.goal_id} executing {kind}{len(plan.phases)} '
                               f'phases, {plan.path_length:.3f} m in {plan.duration:.3f} s '
                               f'(planned in {planning_time * 1e3:.0f} ms)'))
        for note in plan.notes:     # e.g. a slower kind of plan than asked for: say so
            self._emit(Log('warning', f'goal {record.goal_id}: {note}'))
        self._go(record, GoalState.EXECUTING, Phase.PLAN, message)
        self._emit(PlanStarted(record, run, None if settings.feedback else
                               settings.trajectory_rate, self._prefix(now, at)
                               if switch is not None else None))
        self._refine_due = record if route is not None else None

    def tick(self, now: float, steady: float, odom_timeout: float
             ) -> tuple[Vec, Vec] | None:
        """Return the command to send now (rotor speeds, voltages), or None; advance every goal."""
        ex = self.execution
        if self._failure_due is not None:
            failure, self._failure_due = self._failure_due, None
            if self.dead_rotor is None:
                self._rotor_failed(failure, now)
        if ex.holding and self.odom is not None \
                and steady - self.odom.received > max(odom_timeout, HOLD_ODOM_TIMEOUT):
            ex.release()
            self._emit(Log('warning', 'odometry lost: no longer holding the ball at the goal'))
        due, self._refine_due = self._refine_due, None
        if due is not None and due is self.current and due.lead_in is not None \
                and (due.state, due.phase) == (GoalState.EXECUTING, Phase.PLAN) \
                and ex.run is due.run:
            if ex.plan_time(now) > 0.0:
                self._refine(due, now, 1, 'the rest of the path')
            else:           # (its first command period: planning must not delay the command)
                self._refine_due = due
        m = self.measurement()
        command, outcome = ex.command(now, m)
        if command is not None and self._joints:
            self._sent.append((now, np.array(command[0], dtype=float)))
        if m is not None and self._joints and (not self._paired or self._paired[-1][0] < m.t):
            self._paired.append((m.t, m.quat, m.omega, m.rotor_speed))
        record = self.current
        if record is not None and record.phase == Phase.CANCELING and ex.source != Source.RAMP:
            if record.abort_at_rest:
                self._end(record, GoalState.ABORTED, f'{record.cancel_reason}; ball brought '
                          'to rest with the other two rotors')
            else:
                self._end(record, GoalState.CANCELED, f'{record.cancel_reason}: ball brought '
                          'to rest', level='info')
        elif record is not None and record.phase == Phase.PLAN and outcome is not None:
            self._plan_ended(record, outcome)
        if record is not None and record.state == GoalState.WAITING:
            self._try_plan(record, now)
        return command

    def _plan_ended(self, record: GoalRecord, outcome: Outcome) -> None:
        """End ``record`` as its plan did, or plan a correction.

        A closed-loop plan ends with the ball held still and its pose averaged at rest. Farther
        than the goal tolerance, or (with a required orientation) more than
        ``orientation_tolerance`` off, a correction is planned from that pose
        (planning/correction; the ball is held still meanwhile), at most MAX_CORRECTIONS times;
        then the goal is aborted, saying how far off it is. Within both it succeeds.
        """
        feedback = self.execution.feedback
        route = record.lead_in
        if route is not None and float(np.linalg.norm(record.run.point - route[-1])) > 1e-9:
            # a lead-in that ran to its end: the rest of the path is planned from there
            record.lead_in = None
            if outcome.reached or outcome.stopped or feedback is None and outcome.reached:
                self._submit(record, self._route_ahead(route), self.settings(), Phase.GOAL,
                             f'the lead-in ended at rest ({outcome.message}): planning the '
                             'rest of the path from there')
                self._emit(Log('info', f'goal {record.goal_id}: {record.message}'))
            else:
                self._end(record, GoalState.ABORTED, outcome.message)
            return
        if not outcome.reached and outcome.stopped and feedback is not None \
                and record.corrections < MAX_CORRECTIONS:
            # held still, but farther than the tolerance: a correction from the averaged pose
            record.corrections += 1
            self._submit_correction(record, self.settings(),
                                    f'{outcome.message}: planning correction '
                                    f'{record.corrections} (goal {record.goal_id})')
            self._emit(Log('info', record.message))
            return
        if not outcome.reached or record.quat is None or feedback is None:
            self._end(record, GoalState.SUCCEEDED if outcome.reached else GoalState.ABORTED,
                      outcome.message, level='info' if outcome.reached else 'error')
            return
        _, quat = self._rest_pose()
        error = orientation_error(quat, record.quat)
        spread = self.execution.rest_uncertainty
        told = (f'{outcome.message}; orientation {np.degrees(error):.2f} deg off the required '
                'one' + (f' (+- {np.degrees(spread):.2f} deg, the mean of the odometry at rest)'
                         if spread > 0 else '')
                + (f' after {record.corrections} corrections' if record.corrections
                   else ''))
        if orientation_reached(error, spread, feedback.orientation_tolerance):
            self._end(record, GoalState.SUCCEEDED, told, level='info')
        elif record.corrections >= MAX_CORRECTIONS:
            self._end(record, GoalState.ABORTED, told.replace('goal reached',
                                                              'orientation missed', 1))
        else:
            settings = self.settings()
            record.corrections += 1
            self._submit_correction(record, settings,
                                    f'orientation {np.degrees(error):.2f} deg off the '
                                    f'required one: planning correction '
                                    f'{record.corrections} (goal {record.goal_id})')
            self._emit(Log('info', record.message))

    def _rest_pose(self) -> tuple[Vec, Vec]:
        """Return the ball's pose: averaged at rest after a closed-loop plan, else the odometry's.

        The average (:class:`sphere_control.feedback.RestAverage`) is sigma / sqrt(n) off where
        one noisy sample is sigma off.
        """
        assert self.odom is not None
        rest = self.execution.rest_pose() if self.execution.holding else None
        if rest is not None:
            return rest
        return self.odom.xy, self.odom.quat

    def _submit(self, record: GoalRecord, points: Vec, settings: GoalSettings, phase: Phase,
                message: str, lead_in: bool = False) -> None:
        """Plan ``points`` for ``record`` from the ball's pose on the worker (planning/phase).

        The pose is the one averaged at rest after a closed-loop plan (a correction), else
        the latest odometry's. ``lead_in``: plan only the path's first stretch
        (:func:`sphere_control.execution.prepare_lead_in`); the rest follows while it runs.
        """
        xy, quat = self._rest_pose()
        route = np.vstack([xy, np.asarray(points, dtype=float).reshape(-1, 2)])
        feedback = self._with_reserve(record, settings.feedback, settings.robot,
                                      float(np.linalg.norm(np.diff(route, axis=0), axis=1).sum()))
        dead = self.dead_rotor
        if dead is not None:
            lead_in = False
        if lead_in:
            route, notes = start_route(points, xy)
            args: tuple = (route, quat.copy(), settings.robot, settings.options, feedback)
            if notes:       # (a path starting away from the ball: planned whole, as before)
                lead_in = False
        if not lead_in:
            args = (points, xy.copy(), quat.copy(), record.quat, settings.robot,
                    settings.options, feedback)

        two = self._two_rotor_robot(settings.robot) if dead is not None else None

        def job() -> tuple[tuple[Plan, Vec], GoalSettings, float]:
            start = time.perf_counter()
            if dead is not None:
                prepared = prepare_two_rotor(*args[:4], two, args[5], dead, args[6])
            else:
                prepared = prepare_lead_in(*args) if lead_in else prepare(*args)
            return prepared, settings, time.perf_counter() - start

        record.token = self.worker.submit(job)
        if lead_in:
            self._lead_ins = {record.token: route}
        self._go(record, GoalState.PLANNING, phase, message)

    def _submit_correction(self, record: GoalRecord, settings: GoalSettings,
                           message: str) -> None:
        """Plan a correction from the pose averaged at rest to the goal, on the worker.

        With a required orientation the final reorientation maneuver
        (:mod:`sphere_control.reorientation`, which rolls to the goal's point first), else a
        roll to the point.
        """
        xy, quat = self._rest_pose()
        point = record.run.point.copy()
        feedback = self._with_reserve(record, settings.feedback, settings.robot,
                                      float(np.linalg.norm(point - xy)))
        args = (xy.copy(), quat.copy(), point, None if record.quat is None
                else record.quat.copy(), settings.robot, settings.options, feedback)
        dead = self.dead_rotor
        two = self._two_rotor_robot(settings.robot) if dead is not None else None

        def job() -> tuple[tuple[Plan, Vec], GoalSettings, float]:
            start = time.perf_counter()
            xy, quat, point, q_f, robot, options, feedback = args
            if dead is not None:
                plan, point = prepare_two_rotor(np.array([xy, point]), xy, quat, q_f, two,
                                                options, dead, feedback)
            elif q_f is None:
                plan, point = prepare(np.array([xy, point]), xy, quat, None, robot, options,
                                      feedback)
            else:
                plan = replace(plan_reorientation(
                    xy, quat, point, q_f, planning_robot(robot, feedback), options,
                    CORRECTION_MIN_DURATION), robot=robot)
            return (plan, point), settings, time.perf_counter() - start

        record.token = self.worker.submit(job)
        self._go(record, GoalState.PLANNING, Phase.CORRECTION, message)

    def watchdog(self, now: float, steady: float, odom_timeout: float) -> None:
        """Abort an executing goal whose odometry stopped (steady clock).

        An executing goal without odometry for ``odom_timeout`` (counted from the later of the last
        odometry and the plan's start) is aborted and the rotors ramp to zero. A call more than
        half ``odom_timeout`` after the previous one means the caller itself was stalled (its
        executor busy, its process starved): the odometry that arrived meanwhile is still
        queued, so the age is counted from the end of the stall, not blamed on the odometry.
        """
        if self._watchdog_last is not None and steady - self._watchdog_last > 0.5 * odom_timeout:
            self._stalled_at = steady
        self._watchdog_last = steady
        record = self.current
        if odom_timeout <= 0 or self.odom is None or record is None \
                or record.phase != Phase.PLAN or not self.execution.moving:
            return
        age = steady - max(self.odom.received, self._plan_started_steady, self._stalled_at)
        if age > odom_timeout:
            self.execution.stop(now)
            self._end(record, GoalState.ABORTED, f'aborted: no odometry for {age:.2f} s '
                      f'(odom_timeout {odom_timeout:g} s); rotors ramped to zero')

    # -- the state machine -----------------------------------------------------------------
    def _go(self, record: GoalRecord, state: GoalState, phase: Phase, message: str) -> None:
        """Move ``record`` to (state, phase) with ``message``, as :data:`TRANSITIONS` allows.

        :raises IllegalTransition: for a change the table does not list.
        """
        before, after = (record.state, record.phase), (state, phase)
        if before != after and (before, after) not in TRANSITIONS:
            raise IllegalTransition(f'goal {record.goal_id}: {before[0]}/{before[1]} -> '
                                    f'{state}/{phase}')
        if before == after and record.message == message:
            return
        record.state, record.phase, record.message = state, phase, message
        if before != after and self._on_transition is not None:
            self._on_transition(record, before, after)
        self._emit(StatusChanged(record))

    def _end(self, record: GoalRecord, state: GoalState, message: str,
             level: str = 'error') -> None:
        if self.odom is not None:
            record.final_xy, record.final_quat = self.odom.xy.copy(), self.odom.quat.copy()
        self._go(record, state, Phase.NONE, message)
        self._emit(Log(level, f'goal {record.goal_id} {state}: {message}'))
        self._emit(GoalEnded(record))

    def _wait(self, record: GoalRecord, phase: Phase, message: str) -> None:
        self._go(record, GoalState.WAITING, phase, message)

    # -- internals -------------------------------------------------------------------------
    def _emit(self, event: Event) -> None:
        self._events.append(event)

    def _new_record(self, path: GoalPath, source: str, orientation_required: bool | None,
                    now: float) -> GoalRecord:
        record = GoalRecord(self._next_id, source, path, orientation_required,
                            waiting_since=now)
        self._next_id += 1
        self.latest = record
        return record

    def _check(self, record: GoalRecord) -> None:
        """Check a goal's message as far as it needs no odometry (raise on a bad goal).

        A goal in another frame is taken into the odometry frame when tf joins the two; while
        it does not, only the frame is left unchecked (the goal waits, :meth:`_try_plan`).
        """
        settings = self.settings()
        path = record.path
        if self._foreign(path, settings) and self.frames is not None:
            try:
                path = record.path = self.frames.goal_in(path, settings.frame_id)
            except MissingTransform:
                path = replace(path, frame_id='')           # (the frame waits for tf)
        check_goal(path, settings.frame_id, settings.max_waypoints)
        clean_points(path.points)
        self._set_required(record, settings)

    @staticmethod
    def _foreign(path: GoalPath, settings: GoalSettings) -> bool:
        """Whether the path is in a frame other than the odometry's."""
        return bool(path.frame_id) and path.frame_id != settings.frame_id

    def _set_required(self, record: GoalRecord, settings: GoalSettings) -> None:
        """Set the goal's required final orientation, when it has one (raise on a bad one)."""
        required = settings.orientation_required if record.orientation_required is None \
            else record.orientation_required
        if required:
            record.quat = parse_quaternion(record.path.last_quat,
                                           'final orientation (last pose)')

    def _resolve_frame(self, record: GoalRecord, now: float, settings: GoalSettings) -> bool:
        """Take a goal that waits for tf into the odometry frame; False while it still waits.

        Rejects it after :data:`TRANSFORM_TIMEOUT` without the transform.
        """
        if not self._foreign(record.path, settings):
            return True
        given = record.path.frame_id
        try:
            record.path = self.frames.goal_in(record.path, settings.frame_id)
            self._set_required(record, settings)
        except MissingTransform as exc:
            if now - record.waiting_since > TRANSFORM_TIMEOUT:
                self._end(record, GoalState.REJECTED, f'{exc} (waited {TRANSFORM_TIMEOUT:g} s)')
            elif record.phase != Phase.TRANSFORM:
                self._wait(record, Phase.TRANSFORM, f'waiting for a transform from frame '
                           f'{given!r} to {settings.frame_id!r} on /tf or /tf_static')
            return False
        except (SphereError, ValueError) as exc:
            self._end(record, GoalState.REJECTED, str(exc))
            return False
        self._emit(Log('info', f'goal {record.goal_id}: transformed from {given!r} to '
                       f'{settings.frame_id!r}'))
        return True

    def _keeps_to_plan(self, active: GoalRecord, new: GoalRecord, now: float) -> float | str:
        """Return how far ``new``'s path strays from the running plan [m], or why it cannot go on.

        The reason is '' where the question does not arise (no plan runs, or goal_update is
        stop). A path may continue the plan (goal_update blend) when ``active`` executes it
        (or is being planned: then its path, as the planner makes it, stands for the plan),
        ``new`` is in the odometry frame, wants the same final orientation (or none), ends
        within the goal tolerance of the plan's end, every point of its path lies within
        goal_update_tolerance of the plan from UPDATE_LOOKBACK before the plan's clock to the
        end, and every point of the plan from where the path starts (the plan's clock, if the
        path starts behind the ball) lies within it of the path.
        """
        settings = self.settings()
        ex = self.execution
        at = (active.state, active.phase)
        # (in its corrective loops a goal's route is the planner's: any path to its end goes on)
        correcting = active.corrections > 0 and at in (
            (GoalState.PLANNING, Phase.CORRECTION), (GoalState.EXECUTING, Phase.PLAN))
        # (a goal still being planned, or running a lead-in, or whose plan takes over at the
        # next switch: the path it is planned along stands for its plan)
        planning = at == (GoalState.PLANNING, Phase.GOAL)
        pending = ex.pending is not None and ex.pending[0] is active.run
        executing = at == (GoalState.EXECUTING, Phase.PLAN) and active.run is not None \
            and (ex.run is active.run or pending)
        by_path = planning or executing and (active.lead_in is not None or pending)
        if settings.goal_update != 'blend' or not (correcting or planning or executing):
            return ''
        tolerance = settings.update_tolerance
        if self._foreign(new.path, settings):
            return 'its frame waits for a transform'
        if (new.quat is None) != (active.quat is None) or (
                new.quat is not None and orientation_error(new.quat, active.quat) > 1e-9):
            return "its final orientation is not the running goal's"
        end_gap = float(np.linalg.norm(new.path.points[-1] - active.point))
        end_tolerance = settings.feedback.tolerance if settings.feedback is not None \
            else tolerance
        if end_gap > end_tolerance:
            return f"it ends {end_gap * 1e3:.1f} mm from the running plan's end"
        if correcting:
            return 0.0
        spacing = UPDATE_SPACING * tolerance
        # the new path as the planner makes it (a spline through dense waypoints is their
        # polyline; through sparse ones it is not), at most UPDATE_SAMPLES points of it (a
        # long path's trace by the tolerance's share would cost the tick it is read in)
        options = settings.options

        def made(points: Vec) -> Vec:
            length = float(np.sum(np.hypot(*np.diff(points, axis=0).T)))
            return trace(points, options.path_mode, options.corner_angle,
                         max(spacing, length / UPDATE_SAMPLES), options.corner_tolerance)
        try:
            points = made(new.path.points)
            if by_path:
                planned = made(active.path.points)
        except PlanningError as exc:
            return str(exc)
        clock = 0
        if not by_path:
            plan = active.run.plan
            tau = ex.plan_time(now)
            times = np.linspace(max(0.0, tau - UPDATE_LOOKBACK), plan.duration, UPDATE_SAMPLES)
            planned = plan.sample(times).position
            clock = int(np.searchsorted(times, tau))
        strays = float(polyline_gaps(points, planned, spacing).max())
        # the plan from its clock, or from where the path starts if that is ahead, must keep
        # to the path
        start = max(clock, int(np.argmin(np.hypot(*(planned - points[0]).T))))
        rest = resample(planned[min(start, len(planned) - 1):], spacing)
        strays = max(strays, float(polyline_gaps(rest, points, spacing).max()))
        if strays > tolerance:
            return (f'its path strays {strays * 1e3:.1f} mm from the running plan (more than '
                    f'goal_update_tolerance, {tolerance * 1e3:g} mm)')
        return strays

    def _continue(self, active: GoalRecord, new: GoalRecord, strays: float) -> None:
        """Let ``new`` take over ``active``'s running plan: ``active`` ends preempted."""
        new.run, new.notes, new.corrections = active.run, active.notes, active.corrections
        # (and the rest of the plan being planned for it, and how far it has got)
        new.lead_in, new.lead_time = active.lead_in, active.lead_time
        new.progress_seen = active.progress_seen
        new.token = active.token            # (a corrective loop being planned is its own now)
        if active.corrections:
            self._go(new, active.state, active.phase, f'continuing goal {active.goal_id} (its '
                     f'corrective loop {active.corrections}): {active.message}')
            self._end(active, GoalState.PREEMPTED, f'continued by goal {new.goal_id}: the '
                      'same end and orientation, during a corrective loop', level='info')
        elif active.state == GoalState.PLANNING:
            self._go(new, GoalState.PLANNING, Phase.GOAL, f'continuing the planning of goal '
                     f'{active.goal_id}: the path keeps to its path within '
                     f'{strays * 1e3:.1f} mm and ends where it does')
            self._end(active, GoalState.PREEMPTED, f'continued by goal {new.goal_id} while '
                      f'being planned: its path keeps to this one within {strays * 1e3:.1f} '
                      'mm', level='info')
        else:
            self._go(new, GoalState.EXECUTING, Phase.PLAN,
                     f'continuing the plan of goal {active.goal_id}: the path keeps to it '
                     f'within {strays * 1e3:.1f} mm and ends where it does')
            self._end(active, GoalState.PREEMPTED, f'continued by goal {new.goal_id}: its '
                      f'path keeps to the plan within {strays * 1e3:.1f} mm', level='info')
        self._emit(Log('info', f'goal {new.goal_id} received ({new.source}, {new.path.size} '
                       f'poses): {new.message}'))

    def _preempt(self, active: GoalRecord, new: GoalRecord, now: float, why: str = '') -> None:
        if active.phase == Phase.CANCELING:
            self._end(active, GoalState.ABORTED if active.abort_at_rest else GoalState.CANCELED,
                      f'{active.cancel_reason}: superseded by goal {new.goal_id} during the '
                      'stop', level='error' if active.abort_at_rest else 'info')
        else:
            if active.state == GoalState.PLANNING or active.token in self._refining:
                self.worker.cancel()
            self._end(active, GoalState.PREEMPTED, f'preempted by goal {new.goal_id}',
                      level='info')
        if self.execution.source == Source.PLAN:
            self.execution.stop(now)
        if self.execution.source == Source.RAMP:
            self._wait(new, Phase.RAMP, f'goal {active.goal_id} preempted: bringing the ball '
                       'to rest before planning' + (f' ({why}: it cannot continue the '
                                                    'running plan)' if why else ''))

    def _takeover_start(self, active: GoalRecord, new: GoalRecord, now: float
                        ) -> tuple[MotionStart, float, float] | None:
        """Return where ``new`` would take over the rolling ball (and when), or None.

        Only from a running plan (no corrective loop) whose clock is not slowed, that still
        rolls :data:`TAKEOVER_REMAINING` after the switch, for a goal in the odometry frame.
        """
        ex = self.execution
        if (active.state, active.phase) != (GoalState.EXECUTING, Phase.PLAN) \
                or active.corrections or ex.run is not active.run:
            return None
        return self._motion_ahead(new, now)

    def _motion_ahead(self, new: GoalRecord, now: float
                      ) -> tuple[MotionStart, float, float] | None:
        """Return where the running plan has the ball a lead from ``now``, or None.

        Also when (node time) and at what time of the running plan's clock.
        """
        ex = self.execution
        if ex.source != Source.PLAN or ex.run is None \
                or self._foreign(new.path, self.settings()) or self.clock_problem:
            return None
        rate = ex.tracker.rate if ex.tracker is not None else 1.0
        if rate < TAKEOVER_RATE:
            return None
        lead = self._switch_lead()
        at = ex.plan_time(now) + rate * lead      # (the clock's rate held till then)
        if at + TAKEOVER_REMAINING > ex.run.plan.duration:
            return None
        start = ex.run.plan.motion_at(at)
        if start is None or float(np.hypot(*start.velocity)) < MIN_MOVING_SPEED \
                or abs(start.spin) > MAX_TAKEOVER_SPIN:
            return None
        return start, now + lead, at

    def _switch_lead(self) -> float:
        """Return how far ahead a takeover at speed is planned for [s] (see SWITCH_LEAD)."""
        if self.switch_lead is not None:
            return self.switch_lead
        longest = max(self._planning_times, default=0.0)
        return min(SWITCH_LEAD_MAX, max(SWITCH_LEAD, SWITCH_LEAD_FACTOR * longest))

    def _take_over(self, active: GoalRecord, new: GoalRecord, now: float,
                   start: MotionStart, switch: float, at: float, why: str) -> None:
        """Plan ``new`` from the rolling ball, to take over at ``switch``; ``active`` ends.

        The running plan goes on meanwhile (:meth:`on_plan_ready` starts the new one at the
        switch, or stops the ball first when it cannot).
        """
        self._end(active, GoalState.PREEMPTED, f'preempted by goal {new.goal_id}, which takes '
                  'over the rolling ball at speed', level='info')
        self._submit_takeover(new, now, start, switch, at, 1, f'planning from the rolling '
                              f'ball ({why}: it cannot continue the running plan)')
        self._emit(Log('info', f'goal {new.goal_id} received ({new.source}, {new.path.size} '
                       f'poses): {new.message}'))

    def _submit_takeover(self, new: GoalRecord, now: float, start: MotionStart,
                         switch: float, at: float, tries: int, what: str) -> None:
        """Plan ``new`` from ``start`` on the worker, to take over at ``switch`` (a try)."""
        settings = self.settings()
        length = float(np.linalg.norm(np.diff(np.vstack([start.position, new.path.points]),
                                              axis=0), axis=1).sum())
        feedback = self._with_reserve(new, settings.feedback, settings.robot, length)
        args = (new.path.points, start, new.quat, settings.robot, settings.options, feedback)

        def job() -> tuple[tuple[Plan, Vec], GoalSettings, float]:
            clock = time.perf_counter()
            prepared = prepare_from_motion(*args)
            return prepared, settings, time.perf_counter() - clock

        new.token = self.worker.submit(job)
        self._switch = {new.token: (switch, switch - now, tries, at)}
        self._go(new, GoalState.PLANNING, Phase.GOAL, f'{what}, to take over at speed in '
                 f'{(switch - now) * 1e3:.0f} ms')

    def _try_plan(self, record: GoalRecord, now: float) -> None:
        """Plan ``record`` if the ball is known and at rest.

        Else wait (or give up after :data:`PREEMPT_REST_TIMEOUT`).
        """
        if self.execution.source == Source.RAMP:
            if record.phase != Phase.RAMP:
                self._wait(record, Phase.RAMP, 'waiting for the stop ramp to end before '
                           'planning')
            return
        if self.clock_problem:
            self._end(record, GoalState.REJECTED, self.clock_problem)
            return
        late = now - record.waiting_since > PREEMPT_REST_TIMEOUT
        if self.odom is None:
            if late:
                self._end(record, GoalState.REJECTED, 'no odometry received on odom')
            else:
                self._wait(record, Phase.ODOMETRY, 'waiting for odometry on odom')
            return
        if not (at_rest(self.odom.motion) or self.dead_rotor is not None
                and self.odom.motion <= TWO_ROTOR_REST):
            # The planner brings the ball to rest itself (a stop ramp ended, or it holds a
            # reached goal): wait for it; a ball nobody controls is not waited for.
            after_ramp = record.phase in (Phase.RAMP, Phase.REST)
            if not (after_ramp or self.execution.holding
                    or self.execution.source == Source.STILL):
                self._end(record, GoalState.REJECTED, f'the ball is moving (|v| + |Omega| = '
                          f'{self.odom.motion:.3g}); a plan starts at rest')
            elif late:
                self._end(record, GoalState.REJECTED, 'the ball did not come to rest'
                          + (' after the preemption' if after_ramp else ' at the reached goal'))
            else:
                self._wait(record, Phase.REST, record.message if record.phase == Phase.RAMP
                           else 'waiting for the ball to come to rest before planning')
            return
        settings = self.settings()
        if not self._resolve_frame(record, now, settings):
            return
        self._submit(record, record.path.points, settings, Phase.GOAL,
                     f'planning a goal of {record.path.size} poses',
                     self.dead_rotor is None and self._leads_in(record, settings))

    @staticmethod
    def _leads_in(record: GoalRecord, settings: GoalSettings) -> bool:
        """Whether a goal from rest starts with a lead-in (see GoalSettings.lead_in).

        With the time-optimal law and no requested duration, for a free final orientation
        and the no_spin ball curve (what :func:`sphere_control.planning.plan_continuation`
        takes over from); a required orientation is planned whole (its spin is spread over
        the whole path, and a path too short for it after a lead-in could not be planned).
        """
        options = settings.options
        return settings.lead_in and record.quat is None and options.profile == 'topp' \
            and options.duration is None and options.ball_curve == 'no_spin'

    def _route_ahead(self, route: Vec) -> Vec:
        """Return the waypoints of ``route`` ahead of the ball (its nearest point first)."""
        return ahead_of(self._rest_pose()[0], route)[0]

    def _refine(self, record: GoalRecord, now: float, tries: int, what: str) -> None:
        """Plan the rest of ``record``'s path to take over from its lead-in at speed.

        From where the lead-in has the ball a lead from now (as a takeover,
        :meth:`_motion_ahead`); where it has none (the lead-in ends first), it runs to its end.
        """
        ahead = self._motion_ahead(record, now) if tries <= TAKEOVER_TRIES else None
        settings = self.settings()
        route = record.lead_in
        feedback = self._with_reserve(record, settings.feedback, settings.robot, float(
            np.linalg.norm(np.diff(route, axis=0), axis=1).sum()))
        run = self.execution.run
        if ahead is None:
            # (it ends before the rest could take over at speed, or that failed: the rest
            # starts from rest at the lead-in's end, as soon as both are there)
            args: tuple = (route, run.plan, settings.robot, settings.options, feedback)
            start, switch, at = None, run.t0 + run.plan.duration, run.plan.duration
        else:
            start, switch, at = ahead
            args = (route, start, settings.robot, settings.options, feedback)

        def job() -> tuple[tuple[Plan, Vec], GoalSettings, float]:
            clock = time.perf_counter()
            prepared = prepare_rest(*args) if start is None else prepare_continuation(*args)
            return prepared, settings, time.perf_counter() - clock

        record.token = self.worker.submit(job)
        self._refining = {record.token}
        self._switch = {record.token: (switch, switch - now, tries if start is not None
                                       else TAKEOVER_TRIES + 1, at)}
        self._go(record, record.state, record.phase, f'{self.execution.message} (a lead-in): '
                 + (f'planning {what}, to take over at speed in {(switch - now) * 1e3:.0f} ms'
                    if start is not None else f'planning {what} from rest at its end'))

    def _prefix(self, now: float, at: float | None) -> tuple[Plan, float, float, float] | None:
        """Return the running plan from now to a switch at its plan time ``at`` (PlanStarted)."""
        ex = self.execution
        if ex.run is None or at is None:
            return None
        return ex.run.plan, ex.plan_time(now), float(at), now

    def _refined(self, record: GoalRecord, token: int, result: Any, now: float) -> None:
        """Start the rest of the plan at its switch, or let the lead-in run to its end."""
        self._refining.discard(token)
        switch, lead, tries, at = self._switch.pop(token)
        ex = self.execution
        if isinstance(result, tuple):
            self._planning_times.append(float(result[2]))
        if (record.state, record.phase) != (GoalState.EXECUTING, Phase.PLAN) \
                or record.lead_in is None or ex.source != Source.PLAN or ex.run is not record.run:
            return
        at_rest = tries > TAKEOVER_TRIES       # (from rest at the lead-in's end: never late)
        late = now > switch - SWITCH_MARGIN and not at_rest
        if isinstance(result, Exception) and at_rest:
            self._go(record, record.state, record.phase, f'{ex.message} (a lead-in): the rest '
                     f'of the path cannot be planned from its end ({result}); planned from '
                     'the pose the ball comes to rest in')
            self._emit(Log('warning', f'goal {record.goal_id}: {record.message}'))
            return
        if late and tries < TAKEOVER_TRIES:
            self._refine(record, now, tries + 1, f'the rest of the path again (planned '
                         f'{(now - switch + lead) * 1e3:.0f} ms after the last try, later '
                         f'than its {lead * 1e3:.0f} ms)')
            return
        if late or isinstance(result, Exception):
            why = (f'planned {(now - switch + lead) * 1e3:.0f} ms after it came, later than '
                   f'the {lead * 1e3:.0f} ms it had' if late else str(result))
            self._emit(Log('info', f'goal {record.goal_id}: the rest of the path cannot take '
                           f'over from the lead-in at speed ({why}): it starts from rest at '
                           "the lead-in's end"))
            self._refine(record, now, TAKEOVER_TRIES + 1, 'the rest of the path')
            return
        (plan, point), settings, planning_time = result
        run = Run(plan, point, max(switch, now))
        ex.begin_at(run, self._with_estimate(settings.feedback), at)
        record.run, record.notes, record.lead_in, record.lead_time = run, plan.notes, None, at
        how = 'from rest at its end' if at_rest else \
            f'at speed in {(switch - now) * 1e3:.0f} ms'
        self._go(record, record.state, record.phase, '; '.join(
            (f'the rest of the path takes over from the lead-in {how}: '
             f'{ex.message_of(run)}',) + plan.notes))
        self._emit(Log('info', f'goal {record.goal_id}: the rest of the path '
                               f'({plan.path_length:.3f} m in {plan.duration:.3f} s, planned '
                               f'in {planning_time * 1e3:.0f} ms) takes over from the lead-in'))
        self._emit(PlanStarted(record, run, None if settings.feedback else
                               settings.trajectory_rate, self._prefix(now, at)))
