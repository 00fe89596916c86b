"""The planner's goal state machine on a fake clock (sphere_control.goal_executor).

Every goal gets an id; preemption, cancellation, rejection, waiting for odometry and rest, the
clock check, lost odometry and superseded planning jobs are driven here step by step, without
ROS and without threads (a worker that runs its job when the test says so).
"""

from dataclasses import replace

import numpy as np
import pytest

from sphere_common.rotations import quat_multiply, rotvec_to_quat
from sphere_control.correction import MAX_CORRECTIONS
from sphere_control.execution import Feedback
from sphere_control.execution import Source
from sphere_control.feedback import Gains, Measurement
from sphere_control.goal_executor import ESTIMATE_PERIOD, GoalEnded, GoalExecutor, GoalPath
from sphere_control.goal_executor import GoalSettings, GoalState, NEW, Phase, PlanStarted
from sphere_control.goal_executor import PREEMPT_REST_TIMEOUT, SWITCH_LEAD, TAKEOVER_TRIES
from sphere_control.goal_executor import TRANSITIONS
from sphere_control.planning import PlanOptions
from sphere_harness.workers import FakeWorker

Q0 = np.array([1.0, 0.0, 0.0, 0.0])


class Harness:
    """A goal executor with a fake clock, a fake worker and a ball that reports odometry."""

    def __init__(self, robot, feedback=None, **settings):
        self.worker = FakeWorker()
        self.now = 0.0
        self.settings = {'robot': robot, 'options': PlanOptions(), 'feedback': feedback,
                         'frame_id': 'odom', 'max_waypoints': 1000, 'orientation_required': False,
                         'trajectory_rate': 100.0}
        self.settings.update(settings)
        self.ex = GoalExecutor(self.worker, lambda: GoalSettings(**self.settings),
                               self.transition)
        self.ex.switch_lead = SWITCH_LEAD       # (planning takes no time on the fake clock)
        self.events = []

    @staticmethod
    def transition(record, before, after):
        TAKEN.add((before, after))

    def odom(self, xy=(0.0, 0.0), motion=0.0, quat=Q0, sigma=0.0):
        self.ex.on_odometry(odom_sample(self.now, xy, quat, motion=motion, sigma=sigma))

    def goal(self, points, source='topic', frame='odom', quat=Q0, required=None):
        pts = np.asarray(points, float).reshape(-1, 2)
        rec = self.ex.on_goal(GoalPath(frame, pts, quat if len(pts) else None, (7, 8)),
                              self.now, source, required)
        self.drain()
        return rec

    def plan(self):
        token, result = self.worker.run()
        self.ex.on_plan_ready(token, result, self.now, self.now)
        self.drain()

    def tick(self, dt=0.01, timeout=0.5):
        self.now += dt
        command = self.ex.tick(self.now, self.now, timeout)
        self.drain()
        return command

    def run_until(self, predicate, dt=0.01, limit=60.0, **odom):
        end = self.now + limit
        while not predicate() and self.now < end:
            self.odom(**odom)
            self.tick(dt)
        return predicate()

    def executing(self, points, ticks):
        """Return a goal planned from rest and executed for ``ticks`` command periods."""
        self.odom()
        record = self.goal(points)
        self.plan()
        for _ in range(ticks):
            self.odom()
            self.tick()
        return record

    def drain(self):
        self.events += self.ex.events()

    def follow_plan(self, record, limit=30.0):
        """Report the ball on the executing plan's contact path until ``record`` ends."""
        plan = self.ex.execution.plan
        end = self.now + limit
        while record.active and self.now < end:
            tab = plan.sample(np.array([min(self.now - record.run.t0, plan.duration)]))
            self.ex.on_odometry(odom_sample(self.now, tab.position[0], tab.quat[0],
                                            tab.omega[0]))
            self.tick()
        return tab.position[0].copy()

    def ended(self):
        return [(e.record.goal_id, e.record.state) for e in self.events
                if isinstance(e, GoalEnded)]


LINE = [[0.0, 0.0], [0.2, 0.0]]
#: Every (state, phase) change the tests of this module made (the last test checks the table).
TAKEN = set()


def odom_sample(t, xy, quat=Q0, omega=(0.0, 0.0, 0.0), motion=0.0, sigma=0.0):
    """Return odometry as the node's conversion gives it (received at ``t``)."""
    return Measurement(t, np.asarray(xy, float), np.asarray(quat, float),
                       np.asarray(omega, float), None, motion, 0.0, sigma, t)


def test_ids_in_order_and_the_goal_header_is_kept(sphere_robot):
    h = Harness(sphere_robot)
    h.odom()
    first = h.goal(LINE)
    assert first.goal_id == 1 and first.state == GoalState.PLANNING
    assert first.path.stamp == (7, 8) and first.path.frame_id == 'odom'
    h.plan()
    assert first.state == GoalState.EXECUTING and first.plan_duration > 0
    assert any(isinstance(e, PlanStarted) for e in h.events)
    assert h.run_until(lambda: not first.active)
    assert first.state == GoalState.SUCCEEDED and h.ex.progress(first, h.now) == 1.0
    second = h.goal([[0.0, 0.0], [0.0, 0.1]])
    assert second.goal_id == 2 and h.ex.reported is second
    assert h.ended() == [(1, GoalState.SUCCEEDED)]


def test_an_invalid_goal_is_rejected_without_disturbing_the_active_one(sphere_robot):
    h = Harness(sphere_robot)
    h.odom()
    good = h.goal(LINE)
    h.plan()
    h.tick()
    bad = h.goal(LINE, frame='map')
    assert bad.state == GoalState.REJECTED and "frame 'map'" in bad.message
    assert good.state == GoalState.EXECUTING and h.ex.reported is good
    nan = h.goal([[0.0, 0.0], [np.nan, 1.0]])
    assert nan.state == GoalState.REJECTED
    quat = h.goal(LINE, quat=[2.0, 0, 0, 0], required=True)
    assert quat.state == GoalState.REJECTED and 'unit' in quat.message
    assert h.run_until(lambda: not good.active) and good.state == GoalState.SUCCEEDED
    assert [i for i, _ in h.ended()] == [2, 3, 4, 1]


def test_preemption_stops_first_then_plans_from_rest(sphere_robot):
    h = Harness(sphere_robot, goal_update='stop')     # (blend: taken over at speed)
    old = h.executing([[0.0, 0.0], [1.0, 0.0]], 50)
    assert np.any(h.ex.execution.last != 0)
    new = h.goal([[0.0, 0.0], [0.0, 0.3]])
    assert old.state == GoalState.PREEMPTED and 'goal 2' in old.message
    assert new.state == GoalState.WAITING and 'preempted' in new.message
    assert h.ex.execution.ramp is not None
    # the ball rolls on while the ramp runs and a little after: the goal waits
    h.run_until(lambda: h.ex.execution.ramp is None, motion=0.01)
    h.odom(motion=0.01)
    h.tick()
    assert new.state == GoalState.WAITING
    h.odom(motion=0.0)
    h.tick()
    assert new.state == GoalState.PLANNING
    h.plan()
    assert new.state == GoalState.EXECUTING


def test_a_ball_that_does_not_settle_rejects_the_preempting_goal(sphere_robot):
    h = Harness(sphere_robot, goal_update='stop')     # (blend: taken over at speed)
    h.executing([[0.0, 0.0], [1.0, 0.0]], 30)
    new = h.goal(LINE)
    assert h.run_until(lambda: not new.active, dt=0.1, limit=PREEMPT_REST_TIMEOUT + 5,
                       motion=0.5)
    assert new.state == GoalState.REJECTED and 'did not come to rest' in new.message


def test_cancel_while_executing_ends_after_the_ramp(sphere_robot):
    h = Harness(sphere_robot)
    goal = h.executing([[0.0, 0.0], [1.0, 0.0]], 50)
    assert not h.ex.cancel(goal.goal_id + 1, h.now)      # not the active goal
    assert h.ex.cancel(goal.goal_id, h.now, 'goal canceled by the client')
    assert goal.state == GoalState.EXECUTING and 'bringing the ball to rest' in goal.message
    speeds = []
    while goal.active and h.now < 20:
        h.odom()
        speeds.append(h.tick()[0])
    assert goal.state == GoalState.CANCELED and 'ball brought to rest' in goal.message
    assert np.all(speeds[-1] == 0)
    steps = np.abs(np.diff(np.array(speeds), axis=0)).max()
    assert steps < 0.05 * sphere_robot.rotor_speed_limit     # a ramp, not a jump


def test_an_empty_path_cancels_the_active_goal_or_is_rejected(sphere_robot):
    h = Harness(sphere_robot)
    h.odom()
    alone = h.goal([])
    assert alone.state == GoalState.REJECTED and 'empty' in alone.message
    goal = h.goal([[0.0, 0.0], [1.0, 0.0]])
    h.plan()
    for _ in range(20):
        h.odom()
        h.tick()
    assert h.goal([]) is goal                   # a cancel request, not a goal of its own
    assert h.run_until(lambda: not goal.active)
    assert goal.state == GoalState.CANCELED and 'cancelled by an empty path' in goal.message
    assert h.ex.reported is goal and goal.goal_id == 2


def test_cancel_while_planning_drops_the_plan(sphere_robot):
    h = Harness(sphere_robot)
    h.odom()
    goal = h.goal(LINE)
    job = h.worker.jobs[0]
    assert h.ex.cancel(goal.goal_id, h.now)
    assert goal.state == GoalState.CANCELED
    h.ex.on_plan_ready(job[0], job[1](), h.now, h.now)      # a late result: dropped
    assert h.ex.execution.plan is None and not h.ex.needs_tick


def test_a_newer_goal_supersedes_one_being_planned(sphere_robot):
    h = Harness(sphere_robot)
    h.odom()
    first = h.goal(LINE)
    stale = h.worker.jobs[0]
    second = h.goal([[0.0, 0.0], [0.0, 0.2]])
    assert first.state == GoalState.PREEMPTED and second.state == GoalState.PLANNING
    h.ex.on_plan_ready(stale[0], stale[1](), h.now, h.now)
    assert second.state == GoalState.PLANNING          # the stale result was dropped
    h.plan()
    assert second.state == GoalState.EXECUTING
    np.testing.assert_allclose(second.point, [0.0, 0.2])


def test_a_goal_waits_for_the_first_odometry_and_gives_up(sphere_robot):
    h = Harness(sphere_robot)
    goal = h.goal(LINE)
    assert goal.state == GoalState.WAITING and 'waiting for odometry' in goal.message
    assert h.ex.needs_tick
    h.tick()
    h.odom()
    h.tick()
    assert goal.state == GoalState.PLANNING
    # with the node clock, the odometry itself starts the planning: no tick needed (a clock
    # held still by a simulator in lockstep brings none)
    held = Harness(sphere_robot)
    goal = held.goal(LINE)
    held.ex.on_odometry(odom_sample(held.now, (0.0, 0.0)))
    assert goal.state == GoalState.WAITING                  # (without it: the next tick's)
    held = Harness(sphere_robot)
    goal = held.goal(LINE)
    held.ex.on_odometry(odom_sample(held.now, (0.0, 0.0)), held.now)
    assert goal.state == GoalState.PLANNING and len(held.worker.jobs) == 1
    late = Harness(sphere_robot)
    goal = late.goal(LINE)
    while goal.active and late.now < PREEMPT_REST_TIMEOUT + 2:
        late.tick(0.1)
    assert goal.state == GoalState.REJECTED and 'no odometry' in goal.message


def test_a_moving_ball_or_a_clock_problem_rejects(sphere_robot):
    h = Harness(sphere_robot)
    h.odom(motion=0.1)
    moving = h.goal(LINE)
    assert moving.state == GoalState.REJECTED and 'the ball is moving' in moving.message
    h.odom()
    h.ex.set_clock_problem('clock mismatch: odometry stamps 100 s ahead')
    clock = h.goal(LINE)
    assert clock.state == GoalState.REJECTED and 'clock mismatch' in clock.message


def test_lost_odometry_aborts_an_executing_goal(sphere_robot):
    h = Harness(sphere_robot)
    goal = h.executing([[0.0, 0.0], [1.0, 0.0]], 30)
    h.ex.watchdog(h.now, h.now + 0.4, 0.5)
    assert goal.state == GoalState.EXECUTING
    h.ex.watchdog(h.now, h.now + 0.6, 0.5)
    assert goal.state == GoalState.ABORTED and 'odom_timeout 0.5 s' in goal.message
    assert h.ex.execution.ramp is not None               # the rotors ramp down


def test_a_stalled_planner_does_not_blame_the_odometry(sphere_robot):
    """A stalled planner does not abort for odometry it has not read yet.

    The watchdog called 0.7 s after its previous call: the planner itself was stalled (the
    odometry of that time is still queued): no abort until odometry stays away for the timeout
    after the stall.
    """
    h = Harness(sphere_robot)
    goal = h.executing([[0.0, 0.0], [1.0, 0.0]], 30)
    h.ex.watchdog(h.now, h.now + 0.1, 0.5)
    h.ex.watchdog(h.now, h.now + 0.8, 0.5)               # 0.7 s since the last call: a stall
    assert goal.state == GoalState.EXECUTING
    h.ex.watchdog(h.now, h.now + 1.0, 0.5)
    assert goal.state == GoalState.EXECUTING
    for k in range(1, 5):                               # no odometry after the stall either
        h.ex.watchdog(h.now, h.now + 1.0 + 0.1 * k, 0.5)
    assert goal.state == GoalState.ABORTED and 'odom_timeout 0.5 s' in goal.message


def _reached(robot):
    """Return a closed-loop harness whose fake ball reached LINE on its plan, and the goal."""
    h = Harness(robot, feedback=Feedback(Gains(), 0.01, settle_time=1.0, tolerance=0.005))
    h.odom()
    goal = h.goal(LINE)
    h.plan()
    h.follow_plan(goal)
    assert goal.state == GoalState.SUCCEEDED, goal.message
    return h, goal


def test_closed_loop_success_then_holding_until_odometry_stops(sphere_robot):
    """Reach and then hold the goal when the fake ball follows the plan's contact path exactly.

    The odometry the tracker sees is the reference.
    """
    h, _ = _reached(sphere_robot)
    assert h.ex.execution.holding and h.ex.needs_tick
    h.now += 1.0                                         # no odometry for a second
    h.tick()
    assert not h.ex.execution.holding
    assert any(e.text.startswith('odometry lost') for e in h.events if hasattr(e, 'text'))


def test_a_held_ball_repeats_its_command_until_the_next_odometry(sphere_robot):
    """Holding, a command period without new odometry sends the same speeds again.

    The voltages then lose their acceleration term (u = c_v omega / c_u); the next odometry
    steps the still loop again with the time since its last step.
    """
    from sphere_control.motor import held_voltages
    h, _ = _reached(sphere_robot)
    ex = h.ex.execution
    assert ex.holding and ex.tracker.still
    h.odom(quat=Q0)
    m = h.ex.measurement()
    w1, _ = ex.command(h.now + 0.01, replace(m, omega=np.array([0.0, 0.0, 1e-3])))[0]
    moved = replace(m, omega=np.array([0.0, 0.0, 1e-3]))
    w2, u2 = ex.command(h.now + 0.02, moved)[0]
    np.testing.assert_array_equal(w2, w1)
    np.testing.assert_allclose(u2, held_voltages(sphere_robot, w1, np.zeros(3)), rtol=1e-12)
    later = replace(moved, t=moved.t + 0.02)
    w3, _ = ex.command(h.now + 0.03, later)[0]
    assert np.abs(w3 - w1).max() > 0      # a new sample: the integral loop stepped


@pytest.mark.parametrize('required', [True, False])
def test_the_orientation_is_required_per_goal_or_by_parameter(sphere_robot, required):
    q = np.array([np.cos(0.3), 0.0, 0.0, np.sin(0.3)])
    h = Harness(sphere_robot, orientation_required=not required)
    h.odom()
    rec = h.goal([[0.0, 0.0], [1.0, 0.0]], source='action', quat=q, required=required)
    assert (rec.quat is not None) == required
    topic = Harness(sphere_robot, orientation_required=required)
    topic.odom()
    rec = topic.goal([[0.0, 0.0], [1.0, 0.0]], quat=q)
    assert (rec.quat is not None) == required


def test_a_goal_right_after_a_closed_loop_success_waits_for_rest(sphere_robot):
    """Wait for rest (the one rule, feedback.at_rest) with a goal sent right after a success.

    The held ball still settles; the goal is planned once the odometry says it is at rest.
    """
    h, _ = _reached(sphere_robot)
    assert h.ex.execution.source == Source.HOLD
    h.odom(xy=LINE[-1], motion=0.005)
    second = h.goal([[0.2, 0.0], [0.2, 0.2]])
    assert second.state == GoalState.WAITING and 'rest' in second.message
    assert second.phase == Phase.REST
    h.odom(xy=LINE[-1], motion=0.0)
    h.tick()
    assert second.state == GoalState.PLANNING


def _off(q, degrees):
    """Return q turned by ``degrees`` about a tilted axis."""
    axis = np.array([0.6, 0.0, 0.8])
    return quat_multiply(rotvec_to_quat(np.radians(degrees) * axis), q)


def _required_goal(robot):
    """Return a closed-loop harness executing LINE with a required orientation, and both."""
    fb = Feedback(Gains(), 0.01, settle_time=0.5, tolerance=0.005)
    h = Harness(robot, feedback=fb, orientation_required=True)
    q_req = np.array([np.cos(0.3), 0.0, np.sin(0.3) * 0.6, np.sin(0.3) * 0.8])
    h.odom()
    rec = h.goal(LINE, quat=q_req)
    h.plan()
    return h, rec, q_req


def test_a_missed_required_orientation_gets_corrections_then_ends(sphere_robot):
    """Plan corrections (at most MAX_CORRECTIONS) while the ball ends off the orientation.

    Closed loop, the fake ball reported at the goal and at rest but 2 degrees off after each
    plan: a reorientation is planned from there each time (the goal stays active), then the
    goal ends aborted and says how far off it is.
    """
    h, rec, q_req = _required_goal(sphere_robot)
    for loop in range(1, MAX_CORRECTIONS + 1):
        assert h.run_until(lambda: rec.state == GoalState.PLANNING, xy=LINE[-1],
                           quat=_off(q_req, 2.0))
        assert rec.corrections == loop and f'planning correction {loop}' in rec.message
        assert h.ex.execution.holding          # the ball is held while it is planned
        h.plan()
        assert rec.state == GoalState.EXECUTING
    assert h.run_until(lambda: not rec.active, xy=LINE[-1], quat=_off(q_req, 2.0))
    assert rec.state == GoalState.ABORTED and 'orientation missed' in rec.message
    assert '2.00 deg off' in rec.message and f'{MAX_CORRECTIONS} corrections' in rec.message


def test_a_reached_required_orientation_succeeds_with_its_error(sphere_robot):
    h, rec, q_req = _required_goal(sphere_robot)
    assert h.run_until(lambda: not rec.active, xy=LINE[-1], quat=_off(q_req, 0.2))
    assert rec.state == GoalState.SUCCEEDED and rec.corrections == 0
    assert '0.20 deg off the required one' in rec.message


def test_a_required_orientation_is_judged_from_the_pose_averaged_at_rest(sphere_robot):
    """Judge the end from the mean of the noisy odometry at rest, not from one sample.

    The fake ball is at the goal, at rest, 0.2 degree off the required orientation; its
    odometry jitters by 0.5 degree per angle (declared in its covariance). One sample is
    0.5-1.5 degrees off, more than the tolerance; the goal waits for the samples the average
    needs (150 (sigma / tolerance)^2) and succeeds without a correction, with the mean's
    error (0.2 degree, to 0.1).
    """
    h, rec, q_req = _required_goal(sphere_robot)
    rng = np.random.default_rng(3)
    q_true = _off(q_req, 0.2)
    sigma = np.radians(0.5)
    samples = 0
    while rec.active and h.now < 60.0:
        q = quat_multiply(rotvec_to_quat(rng.normal(0.0, sigma, 3)), q_true)
        h.ex.on_odometry(odom_sample(h.now, LINE[-1], q, sigma=sigma))
        h.tick()
        samples += h.ex.execution.tracker is not None and h.ex.execution.tracker.ended_at \
            is not None
    assert rec.state == GoalState.SUCCEEDED and rec.corrections == 0, rec.message
    assert samples >= 150
    error = float(rec.message.split('orientation ')[1].split(' deg')[0])
    assert abs(error - 0.2) < 0.1, rec.message


def test_progress_never_goes_back_during_corrections(sphere_robot):
    """The goal's progress (action feedback) stays 1 while a correction runs."""
    h, rec, q_req = _required_goal(sphere_robot)
    seen = []
    while rec.corrections == 0 and h.now < 60:
        h.odom(xy=LINE[-1], quat=_off(q_req, 2.0))
        h.tick()
        seen.append(h.ex.progress(rec, h.now))
    h.plan()                                    # the correction starts executing
    assert rec.state == GoalState.EXECUTING and rec.corrections == 1
    for _ in range(20):
        h.odom(xy=LINE[-1], quat=_off(q_req, 2.0))
        h.tick()
        seen.append(h.ex.progress(rec, h.now))
    assert seen == sorted(seen) and seen[-1] == 1.0


def test_a_failed_plan_or_a_clock_problem_while_planning_rejects(sphere_robot):
    """Planning that raises, or a clock that stops agreeing meanwhile, rejects with the reason."""
    h = Harness(sphere_robot)
    h.odom()
    goal = h.goal(LINE)
    token, _ = h.worker.run()
    h.ex.on_plan_ready(token, ValueError('no such path'), h.now, h.now)
    assert goal.state == GoalState.REJECTED and goal.message == 'no such path'
    again = h.goal(LINE)
    h.ex.set_clock_problem('clock mismatch')
    h.plan()
    assert again.state == GoalState.REJECTED and again.message == 'clock mismatch'


def test_waiting_goals_can_be_canceled_or_preempted(sphere_robot):
    """A goal waiting for odometry, for the ramp or for rest ends at a cancel or a newer goal."""
    h = Harness(sphere_robot)
    first = h.goal(LINE)                               # no odometry yet
    assert (first.state, first.phase) == (GoalState.WAITING, Phase.ODOMETRY)
    second = h.goal(LINE)
    assert first.state == GoalState.PREEMPTED and second.phase == Phase.ODOMETRY
    assert h.ex.cancel(second.goal_id, h.now) and second.state == GoalState.CANCELED
    # waiting for the ramp: canceled; waiting for the ramp: preempted
    for end in ('cancel', 'preempt'):
        h = Harness(sphere_robot, goal_update='stop')
        h.executing([[0.0, 0.0], [1.0, 0.0]], 40)
        waiting = h.goal(LINE)
        assert waiting.phase == Phase.RAMP
        if end == 'cancel':
            assert h.ex.cancel(waiting.goal_id, h.now)
            assert waiting.state == GoalState.CANCELED
        else:
            newer = h.goal(LINE)
            assert waiting.state == GoalState.PREEMPTED and newer.phase == Phase.RAMP
            # the ramp ends with the ball at rest at once: planned straight from the ramp
            assert h.run_until(lambda: newer.state != GoalState.WAITING)
            assert newer.state == GoalState.PLANNING
    # waiting for rest after the ramp: canceled, preempted, or rejected by the clock
    for end in ('cancel', 'preempt', 'clock'):
        h = Harness(sphere_robot, goal_update='stop')
        h.executing([[0.0, 0.0], [1.0, 0.0]], 40)
        waiting = h.goal(LINE)
        assert h.run_until(lambda: h.ex.execution.ramp is None, motion=0.01)
        assert waiting.phase == Phase.REST
        if end == 'cancel':
            assert h.ex.cancel(waiting.goal_id, h.now)
            assert waiting.state == GoalState.CANCELED
        elif end == 'preempt':
            h.goal(LINE)
            assert waiting.state == GoalState.PREEMPTED
        else:
            h.ex.set_clock_problem('clock mismatch')
            h.tick()
            assert waiting.state == GoalState.REJECTED


def test_a_ramp_that_ends_without_odometry_or_with_a_clock_problem_rejects(sphere_robot):
    for problem in ('clock', 'late'):
        h = Harness(sphere_robot, goal_update='stop')
        h.executing([[0.0, 0.0], [1.0, 0.0]], 40)
        waiting = h.goal(LINE)
        if problem == 'clock':
            h.ex.set_clock_problem('clock mismatch')
        else:       # the ramp outlasted the wait, and the ball still rolls
            h.now += PREEMPT_REST_TIMEOUT + 1.0
            h.odom(motion=0.5)
        while h.ex.execution.ramp is not None:
            h.tick()
        assert waiting.state == GoalState.REJECTED, waiting.message


def test_a_corrective_loop_being_planned_can_be_canceled_preempted_or_rejected(sphere_robot):
    for end in ('cancel', 'preempt', 'reject', 'rotor'):
        h, rec, q_req = _required_goal(sphere_robot)
        assert h.run_until(lambda: rec.phase == Phase.CORRECTION, xy=LINE[-1],
                           quat=_off(q_req, 2.0))
        if end == 'cancel':
            assert h.ex.cancel(rec.goal_id, h.now) and rec.state == GoalState.CANCELED
        elif end == 'preempt':
            h.goal(LINE)
            assert rec.state == GoalState.PREEMPTED
        elif end == 'reject':
            token, _ = h.worker.run()
            h.ex.on_plan_ready(token, ValueError('no loop'), h.now, h.now)
            assert rec.state == GoalState.REJECTED
        else:       # (a rotor lost: the loop was planned for three)
            h.ex.set_dead_rotor(1, h.now, 'rotor 2 failed: a test')
            assert rec.state == GoalState.ABORTED and 'rotor 2 failed' in rec.message


def test_a_rotor_lost_ends_the_goal_and_the_next_is_planned_for_two(sphere_robot):
    """A rotor declared failed (or stated: dead_rotor) while a goal is planned or executed.

    Being planned (for three rotors), the goal ends aborted at once; executing, the ball is
    brought to rest first (the stop ramp), then it ends aborted; a waiting goal waits on. The
    next goal is planned for the two rotors left: the dead one planned at rest, the plan's
    notes say so. Cleared (repaired), goals are planned for three again.
    """
    h = Harness(sphere_robot)
    h.odom()
    rec = h.goal(LINE)
    assert rec.state == GoalState.PLANNING
    h.ex.set_dead_rotor(2, h.now, 'rotor 3 failed: a test')
    h.drain()
    assert rec.state == GoalState.ABORTED and 'rotor 3 failed' in rec.message
    h.ex.set_dead_rotor(None, h.now)
    rec = h.executing(LONG, 60)
    assert rec.state == GoalState.EXECUTING
    h.ex.set_dead_rotor(0, h.now, 'rotor 1 failed: a test')
    assert rec.phase == Phase.CANCELING and rec.active
    assert h.run_until(lambda: not rec.active)
    assert rec.state == GoalState.ABORTED and 'other two rotors' in rec.message
    h.odom(xy=(0.3, 0.1))
    nxt = h.goal([[0.3, 0.1], [0.9, -0.4]])
    h.plan()
    assert nxt.state == GoalState.EXECUTING, nxt.message
    speeds = nxt.run.plan.sample(nxt.run.plan.times(0.01)).rotor_speed
    assert np.abs(speeds[:, 0]).max() < 1e-9 and np.abs(speeds[:, 1:]).max() > 10.0
    assert any('two-rotor mode' in note for note in nxt.run.plan.notes)
    h.ex.cancel(nxt.goal_id, h.now)
    assert h.run_until(lambda: not nxt.active)
    h.ex.set_dead_rotor(None, h.now)
    h.odom(xy=(0.3, 0.1))
    three = h.goal([[0.3, 0.1], [0.9, -0.4]])
    h.plan()
    speeds = three.run.plan.sample(three.run.plan.times(0.01)).rotor_speed
    assert np.abs(speeds[:, 0]).max() > 10.0


def test_a_goal_re_sent_during_its_corrective_loops_goes_on_with_them(sphere_robot):
    """The same end and orientation while a loop is planned or run: the loop goes on.

    (A navigation stack keeps re-sending its path until the goal ends; restarting the goal
    each time would never let a loop finish.)
    """
    h, rec, q_req = _required_goal(sphere_robot)
    assert h.run_until(lambda: rec.phase == Phase.CORRECTION, xy=LINE[-1],
                       quat=_off(q_req, 2.0))
    again = h.goal([[0.1, 0.0], LINE[-1]], quat=q_req)
    assert rec.state == GoalState.PREEMPTED and 'corrective loop' in rec.message
    assert (again.state, again.phase) == (GoalState.PLANNING, Phase.CORRECTION)
    h.plan()
    assert (again.state, again.phase) == (GoalState.EXECUTING, Phase.PLAN)
    h.odom(xy=LINE[-1], quat=_off(q_req, 2.0))
    h.tick()
    third = h.goal([[0.15, 0.0], LINE[-1]], quat=q_req)
    assert again.state == GoalState.PREEMPTED and third.run is again.run
    assert third.corrections == 1 and h.ex.progress(third, h.now) == 1.0


def test_a_goal_that_starts_away_from_the_ball_says_it_rolls_there_first(sphere_robot):
    """The detour to the path's first point is in the plan's notes, the status and the log."""
    h = Harness(sphere_robot)
    h.odom(xy=(0.3, -0.4))                     # 0.5 m from the path's first point
    goal = h.goal(LINE)
    h.plan()
    assert goal.state == GoalState.EXECUTING
    note = 'the path starts 0.500 m from the ball: it rolls to the first point first'
    assert goal.notes[0] == note and note in goal.message
    assert any(getattr(e, 'text', '') == f'goal {goal.goal_id}: {note}' for e in h.events)
    near = Harness(sphere_robot)
    near.odom(xy=(0.0005, 0.0))                 # within START_SNAP: no detour, no note
    goal = near.goal(LINE)
    near.plan()
    assert not any('rolls to the first point' in n for n in goal.notes)


def test_the_rotors_are_estimated_from_a_plan_not_from_a_held_ball(sphere_robot):
    """Estimation jobs come while the plan's commands move, none once the ball is held.

    Holding, the commands follow the odometry's noise (0.01 rad/s on Omega here): summed over
    a window that noise looks like movement (the planner estimated from it every 2 s), its
    range does not; a window whose newest part does not move repeats what was estimated.
    """
    h = Harness(sphere_robot, feedback=Feedback(Gains(), 0.01, settle_time=1.0,
                                                tolerance=0.005))
    h.odom()
    goal = h.goal(LINE)
    h.plan()
    plan = h.ex.execution.plan
    rng = np.random.default_rng(5)
    jobs = []
    while h.now < 14.0:
        tab = plan.sample(np.array([min(h.now - goal.run.t0, plan.duration)]))
        noise = rng.normal(0.0, 0.01, 3) if goal.state == GoalState.SUCCEEDED else 0.0
        h.ex.on_odometry(odom_sample(h.now, tab.position[0], tab.quat[0], tab.omega[0] + noise))
        command = h.tick()
        if command is not None:
            h.ex.on_rotor_speeds(command[0], h.now)     # ideal rotors
        if h.ex.estimation_job(h.now) is not None:
            jobs.append(h.now)
    assert goal.state == GoalState.SUCCEEDED and h.ex.execution.holding
    # while the plan moves the commands, and once more for its end: not from the held ball
    assert jobs and jobs[0] < plan.duration
    assert max(jobs) < plan.duration + ESTIMATE_PERIOD + 0.05, jobs


def test_a_goal_in_another_frame_waits_for_its_transform(sphere_robot):
    """A goal in a frame that tf does not yet join to odom waits for the transform.

    It waits (waiting/transform) once the ball is ready, and is planned in odom when the
    transform comes; rejected after TRANSFORM_TIMEOUT, canceled or preempted like any waiting
    goal. (The transforms themselves: test_frames.py.)
    """
    from sphere_control.frames import TransformTree
    from sphere_control.goal_executor import TRANSFORM_TIMEOUT

    def harness():
        h = Harness(sphere_robot)
        h.ex.frames = TransformTree()
        return h

    def dock(h):
        h.ex.frames.put('odom', 'dock', (1.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))

    h = harness()
    h.odom()
    goal = h.goal(LINE, frame='dock')                   # at rest: waits for the transform only
    assert (goal.state, goal.phase) == (GoalState.WAITING, Phase.TRANSFORM)
    h.tick()
    dock(h)
    h.tick()
    assert goal.state == GoalState.PLANNING
    np.testing.assert_allclose(goal.point, [1.2, 0.0], atol=1e-12)
    for end in ('timeout', 'cancel', 'preempt'):
        h = harness()
        h.odom()
        goal = h.goal(LINE, frame='dock')
        if end == 'timeout':
            assert h.run_until(lambda: not goal.active, limit=TRANSFORM_TIMEOUT + 1.0)
            assert goal.state == GoalState.REJECTED and "'dock'" in goal.message
        elif end == 'cancel':
            assert h.ex.cancel(goal.goal_id, h.now) and goal.state == GoalState.CANCELED
        else:
            h.goal(LINE)
            assert goal.state == GoalState.PREEMPTED
    # first odometry, then the transform
    h = harness()
    goal = h.goal(LINE, frame='dock')
    assert goal.phase == Phase.ODOMETRY
    h.ex.on_odometry(odom_sample(h.now, (0.0, 0.0)), h.now)
    assert goal.phase == Phase.TRANSFORM
    # a preempting goal in dock: the stop ramp, then the transform (the ball at rest at once,
    # or after it settled)
    for motion in (0.0, 0.01):
        h = harness()
        h.executing([[0.0, 0.0], [1.0, 0.0]], 40)
        goal = h.goal(LINE, frame='dock')
        assert goal.phase == Phase.RAMP
        assert h.run_until(lambda: h.ex.execution.ramp is None, motion=motion)
        if motion:
            assert goal.phase == Phase.REST
            h.odom(motion=0.0)
            h.tick()
        assert goal.phase == Phase.TRANSFORM
        dock(h)
        h.tick()
        assert goal.state == GoalState.PLANNING
    # a held ball that still moves while the goal waits for its transform: rest first
    h, _ = _reached(sphere_robot)
    h.ex.frames = TransformTree()
    goal = h.goal([[0.2, 0.0], [0.2, 0.2]], frame='dock')
    assert goal.phase == Phase.TRANSFORM
    h.odom(xy=LINE[-1], motion=0.005)
    h.tick()
    assert goal.phase == Phase.REST
    h.odom(xy=LINE[-1], motion=0.0)
    dock(h)
    h.tick()
    assert goal.state == GoalState.PLANNING


#: A path as dense as a navigation stack's (5 cm between poses), smooth (no corners).
_X = np.linspace(0.0, 1.0, 21)
DENSE = np.column_stack([_X, 0.1 * np.sin(np.pi * _X)])


def _ride(h, ticks):
    """Report the ball where the executing plan has it for ``ticks`` periods; the commands."""
    ex = h.ex.execution
    commands = []
    for _ in range(ticks):
        plan = ex.run.plan
        tab = plan.sample(np.array([ex.plan_time(h.now)]))
        h.ex.on_odometry(odom_sample(h.now, tab.position[0], tab.quat[0], tab.omega[0]))
        commands.append(h.tick())
    return commands, tab.position[0].copy()


def _update(points, xy):
    """Return the path a navigation stack re-sends: from the ball, the poses ahead of it."""
    ahead = points[1 + int(np.argmin(np.hypot(*(points - xy).T))):]
    return np.vstack([xy, ahead])


def test_a_path_re_sent_along_the_running_plan_continues_it(sphere_robot):
    """Nav2-style updates: the same end, the path from where the ball is: the plan goes on.

    The old goal ends preempted ('continued by goal N'), the new one executes the same plan at
    once (no stop ramp): the commands are those of the goal never re-sent, to the last bit,
    and it ends as that goal does. Also while the reached goal is judged.
    """
    feedback = Feedback(Gains(), 0.01, settle_time=1.0)

    def started():
        h = Harness(sphere_robot, feedback=feedback)
        h.odom()
        record = h.goal(DENSE)
        h.plan()
        return h, record
    h, old = started()
    twin, alone = started()
    _, xy = _ride(h, 60)
    _ride(twin, 60)
    new = h.goal(_update(DENSE, xy))
    assert old.state == GoalState.PREEMPTED and f'continued by goal {new.goal_id}' in old.message
    assert (new.state, new.phase) == (GoalState.EXECUTING, Phase.PLAN)
    assert f'continuing the plan of goal {old.goal_id}' in new.message, new.message
    assert new.run is old.run and h.ex.execution.ramp is None and h.ex.reported is new
    ours, _ = _ride(h, 80)
    theirs, _ = _ride(twin, 80)
    assert all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
               for a, b in zip(ours, theirs))
    # re-sent again at the end of the plan, while the reached goal is judged
    left = int((new.run.duration - h.ex.execution.plan_time(h.now)) / 0.01) + 3
    _, xy = _ride(h, left)
    _ride(twin, left)
    assert new.active and h.ex.execution.plan_time(h.now) == new.run.duration
    last = h.goal([xy - [0.01, 0.0], xy])
    assert new.state == GoalState.PREEMPTED and last.run is old.run
    h.run_until(lambda: not last.active, xy=tuple(xy))
    twin.run_until(lambda: not alone.active, xy=tuple(xy))
    assert last.state == alone.state == GoalState.SUCCEEDED


def test_a_path_re_sent_while_its_goal_is_planned_takes_over_the_planning(sphere_robot):
    """The plan being made is the one the update would get: it is not started again."""
    h = Harness(sphere_robot, feedback=Feedback(Gains(), 0.01, settle_time=1.0))
    h.odom()
    old = h.goal(DENSE)
    token = old.token
    new = h.goal(DENSE)
    assert old.state == GoalState.PREEMPTED and 'while being planned' in old.message
    assert (new.state, new.phase) == (GoalState.PLANNING, Phase.GOAL) and new.token == token
    h.plan()
    assert (new.state, new.phase) == (GoalState.EXECUTING, Phase.PLAN)
    # another path while it is planned: planned anew, the first job superseded
    h = Harness(sphere_robot, feedback=Feedback(Gains(), 0.01, settle_time=1.0))
    h.odom()
    old = h.goal(DENSE)
    new = h.goal(DENSE[:12])
    assert old.state == GoalState.PREEMPTED and 'continued' not in old.message
    assert new.state == GoalState.PLANNING and new.token != old.token


def test_a_path_that_cannot_continue_the_plan_is_taken_over_at_speed(sphere_robot):
    """Another end, a path that strays, another orientation: planned from the rolling ball.

    The old goal ends preempted ('takes over the rolling ball at speed') while its plan goes
    on; the new goal's status says why it could not continue the plan; its plan, from where
    the running plan has the ball SWITCH_LEAD later, takes over there without a stop ramp,
    and the commands change across the switch no more than from one command to the next
    before it. With goal_update stop the ball is stopped first.
    """
    feedback = Feedback(Gains(), 0.01, settle_time=1.0)
    bent = DENSE.copy()
    bent[12:15, 1] += 0.05
    moved = DENSE.copy()
    moved[-1] += [0.0, 0.03]
    turned = quat_multiply(rotvec_to_quat([0.0, 0.0, 0.3]), Q0)
    for case, why in (('end', "it ends 30.0 mm from the running plan's end"),
                      ('bent', 'its path strays'), ('orientation', 'final orientation'),
                      ('stop', '')):
        h = Harness(sphere_robot, feedback=feedback,
                    goal_update='stop' if case == 'stop' else 'blend')
        h.odom()
        old = h.goal(DENSE)
        h.plan()
        # (the switch comes a lead of 0.5 s or more later: mid-plan; in a time-optimal plan's
        # final braking no other path can stop in time, and the ball is stopped first)
        before, xy = _ride(h, 40)
        points = {'end': moved, 'bent': bent}.get(case, DENSE)
        new = h.goal(_update(points, xy), quat=turned if case == 'orientation' else Q0,
                     required=True if case == 'orientation' else None)
        assert old.state == GoalState.PREEMPTED and 'continued' not in old.message
        assert why in new.message and ('cannot continue' in new.message) == bool(why), \
            new.message
        if case == 'stop':
            assert (new.state, new.phase) == (GoalState.WAITING, Phase.RAMP)
            assert h.ex.execution.ramp is not None
            continue
        assert 'takes over the rolling ball at speed' in old.message, old.message
        assert (new.state, new.phase) == (GoalState.PLANNING, Phase.GOAL), case
        assert h.ex.execution.source == Source.PLAN and h.ex.execution.ramp is None
        running = h.ex.execution.run
        h.plan()
        assert (new.state, new.phase) == (GoalState.EXECUTING, Phase.PLAN), new.message
        assert 'taking over the rolling ball at speed' in new.message
        after, _ = _ride(h, 60)
        assert h.ex.execution.run is new.run and new.run is not running
        # no jump: no command changes by more than both its neighbours do plus 2 % of the
        # rotor speed limit (the planned speeds are continuous to round-off, test_takeover.py;
        # the commands add the feedback, which near the limits differs between the plans; a
        # required orientation's spin starts at the switch: the rotors accelerate harder
        # from there, smoothly)
        speeds = np.array([c[0] for c in before[-10:] + after])
        steps = np.abs(np.diff(speeds, axis=0)).max(axis=1)
        spike = steps[1:-1] - np.maximum(steps[:-2], steps[2:])
        assert spike.max() <= 0.02 * sphere_robot.rotor_speed_limit, (case, steps)
        assert new.run.plan.sample(np.array([0.0])).speed[0] > 0.05       # (a moving start)
    # a path that strays less than goal_update_tolerance continues
    h = Harness(sphere_robot, feedback=feedback, update_tolerance=0.08)
    h.odom()
    h.goal(DENSE)
    h.plan()
    _, xy = _ride(h, 60)
    assert h.goal(_update(bent, xy)).phase == Phase.PLAN


def test_a_goal_that_cannot_take_over_at_speed_stops_the_ball_first(sphere_robot):
    """A path that leaves against the ball's motion, or plans ready after their switch.

    A late plan is planned again (with a lead its planning time asks for) and taken over on
    time; one that is late every time (TAKEOVER_TRIES), like a path against the motion, stops
    the ball first: the goal waits for the stop ramp, its status saying why.
    """
    feedback = Feedback(Gains(), 0.01, settle_time=1.0)

    def lead_of(record):
        lead = int(record.message.split('at speed in ')[1].split(' ms')[0])
        assert lead == round(1e3 * SWITCH_LEAD), record.message
        return lead

    for case in ('back', 'late', 'late once'):
        h = Harness(sphere_robot, feedback=feedback)
        h.odom()
        h.goal(DENSE)
        h.plan()
        _, xy = _ride(h, 40)
        back = np.vstack([xy, DENSE[:5][::-1]])
        new = h.goal(back if case == 'back' else _update(DENSE + [0.0, 0.02], xy))
        assert (new.state, new.phase) == (GoalState.PLANNING, Phase.GOAL), new.message
        for attempt in range(TAKEOVER_TRIES if case == 'late' else 1):
            if case != 'back':
                lead = lead_of(new)
                for _ in range(lead // 10 + 1):     # (the plan is ready after its switch)
                    _ride(h, 1)
            h.plan()
            if new.state != GoalState.PLANNING:
                break
            assert 'planning again from the rolling ball' in new.message, new.message
        if case == 'late once':
            assert new.state == GoalState.PLANNING and 'later than' in new.message
            h.plan()                                # on time now
            assert (new.state, new.phase) == (GoalState.EXECUTING, Phase.PLAN), new.message
            assert 'taking over the rolling ball at speed' in new.message
            continue
        assert (new.state, new.phase) == (GoalState.WAITING, Phase.RAMP), new.message
        assert 'planned by stopping first' in new.message
        assert ('from the ball' in new.message) == (case == 'back'), new.message
        assert ('later than' in new.message) == (case == 'late'), new.message
        assert h.ex.execution.ramp is not None


def test_the_takeover_lead_follows_the_planning_times(sphere_robot):
    """Twice the longest of the last three planning times, within 0.5 and 2 s."""
    ex = GoalExecutor(FakeWorker(), lambda: None)
    assert ex._switch_lead() == SWITCH_LEAD                 # none measured yet
    ex._planning_times.extend([0.1, 0.6, 0.2])
    assert ex._switch_lead() == pytest.approx(1.2)
    ex._planning_times.extend([0.1, 0.1, 0.1])              # (only the last three count)
    assert ex._switch_lead() == SWITCH_LEAD
    ex._planning_times.append(5.0)
    assert ex._switch_lead() == 2.0
    ex.switch_lead = 0.7                                    # fixed (a fake clock's runs)
    assert ex._switch_lead() == 0.7


#: a 2.6 m gentle curve: one piece longer than a lead-in (10 radii of the sphere robot)
LONG = np.column_stack([np.linspace(0.0, 2.5, 40), 0.2 * np.sin(np.linspace(0.0, 2.5, 40))])


def _ride_plans(h, record, limit=40.0, progress=None):
    """Report the ball where the executing plan (the lead-in, then the rest) has it.

    ``progress``: a list the goal's progress is appended to at every command period.
    """
    ex = h.ex.execution
    end = h.now + limit
    tab = None
    while record.active and h.now < end:
        if progress is not None:
            progress.append(h.ex.progress(record, h.now))
        if ex.plan is not None:
            tab = ex.plan.sample(np.array([min(ex.plan_time(h.now), ex.plan.duration)]))
        if record.state == GoalState.PLANNING and h.worker.jobs:
            h.plan()
        h.ex.on_odometry(odom_sample(h.now, tab.position[0], tab.quat[0], tab.omega[0]))
        h.tick()
    return tab.position[0].copy()


def test_a_lead_in_then_the_rest_of_the_plan_at_speed(sphere_robot):
    """The first plan is the lead-in; the rest takes over at speed; the goal succeeds."""
    h = Harness(sphere_robot, feedback=Feedback(Gains(), 0.01, settle_time=1.0))
    h.odom()
    record = h.goal(LONG)
    h.plan()
    assert record.state == GoalState.EXECUTING and record.lead_in is not None
    lead = h.ex.execution.plan
    assert lead.path_length == pytest.approx(10 * sphere_robot.radius, rel=1e-9)
    np.testing.assert_allclose(record.point, LONG[-1])             # the goal's end, not its
    assert not h.worker.jobs        # (the rest is planned from the next command period on)
    h.tick()
    assert '(a lead-in)' in record.message and h.worker.jobs      # the rest is being planned
    h.plan()                                                      # ready before its switch
    assert record.lead_in is None and 'takes over from the lead-in at speed' in record.message
    assert h.ex.execution.pending is not None and h.ex.execution.plan is lead
    progress = []
    end = _ride_plans(h, record, progress=progress)
    assert record.state == GoalState.SUCCEEDED, record.message
    # the goal's progress (the action's feedback) runs over the lead-in and the rest as one
    assert np.all(np.diff(progress) >= 0.0) and progress[-1] > 0.95
    assert h.ex.progress(record, h.now) == 1.0
    assert np.linalg.norm(end - LONG[-1]) < 1e-6
    # late three times: the rest starts from rest where the lead-in ends
    h.odom(end)
    record = h.goal(LONG[::-1])
    h.plan()
    h.tick()
    for _ in range(3):
        h.now += 1.0                    # (the lead of 0.5 s has passed: too late)
        h.plan()
    assert 'from rest at its end' in record.message, record.message
    h.plan()
    assert 'takes over from the lead-in from rest at its end' in record.message
    assert record.state == GoalState.EXECUTING and record.lead_in is None
    end = _ride_plans(h, record)
    assert record.state == GoalState.SUCCEEDED, record.message
    assert np.linalg.norm(end - LONG[0]) < 1e-6


def test_a_lead_in_whose_rest_cannot_be_planned_ends_at_rest_first(sphere_robot):
    """Neither at speed nor from its end: the rest is planned from where the ball rests."""
    import sphere_control.goal_executor as module
    from sphere_common.errors import PlanningError

    def refuse(*args):
        raise PlanningError('refused by the test')
    h = Harness(sphere_robot, feedback=Feedback(Gains(), 0.01, settle_time=1.0))
    h.odom()
    record = h.goal(LONG)
    h.plan()
    h.tick()
    saved = module.prepare_continuation, module.prepare_rest
    module.prepare_continuation = module.prepare_rest = refuse
    try:
        h.plan()                        # at speed: refused; from its end: planned next
        h.plan()                        # refused too
    finally:
        module.prepare_continuation, module.prepare_rest = saved
    assert 'planned from the pose the ball comes to rest in' in record.message, record.message
    assert record.lead_in is not None and not h.worker.jobs
    seen = []
    h.ex._on_transition = lambda rec, before, after: (seen.append(after),
                                                      TAKEN.add((before, after)))
    end = _ride_plans(h, record)
    assert (GoalState.PLANNING, Phase.GOAL) in seen
    assert record.state == GoalState.SUCCEEDED, record.message
    assert np.linalg.norm(end - LONG[-1]) < 1e-6


def test_every_transition_of_the_table_is_taken(sphere_robot):
    """Run this module's scenarios: the (state, phase) changes they make are exactly the table.

    (Each change is checked against :data:`TRANSITIONS` as it happens; here the table is
    checked to hold nothing that no scenario takes.)
    """
    TAKEN.clear()
    for name, test in sorted(globals().items()):
        if name.startswith('test_') and name != 'test_every_transition_of_the_table_is_taken':
            if 'required' in test.__code__.co_varnames[:test.__code__.co_argcount]:
                test(sphere_robot, True)
                test(sphere_robot, False)
            else:
                test(sphere_robot)
    missing = sorted(f'{a[0]}/{a[1]} -> {b[0]}/{b[1]}' for a, b in TRANSITIONS - TAKEN)
    assert not missing, missing
    assert TAKEN <= TRANSITIONS
    # a new goal executes (or plans a correction) at once only by continuing the running one
    assert {b for a, b in TAKEN if a == NEW and b[0] != GoalState.WAITING
            and b[1] != Phase.GOAL} == {(GoalState.EXECUTING, Phase.PLAN),
                                        (GoalState.PLANNING, Phase.CORRECTION),
                                        (GoalState.REJECTED, Phase.NONE)}


def test_what_the_executor_keeps_does_not_grow_with_the_goals(sphere_robot):
    """Thirty goals back to back: after ten, the live memory stays bounded.

    Each goal's record, plan, tracker and events are let go when the next one starts (the
    executor keeps the current and the latest goal only). Python's own allocations are
    counted (tracemalloc), so the bound does not depend on the machine: a leak of 5 kB per
    goal fails it (keeping every goal's record, with its plan, does by far). (The spin-basis
    cache, which required orientations fill, has its own bound: test_plan_worker.)
    """
    import gc
    import tracemalloc
    h = Harness(sphere_robot, feedback=Feedback(Gains(), 0.01, settle_time=1.0))
    rng = np.random.default_rng(11)
    xy = np.zeros(2)

    def one_goal():
        nonlocal xy
        h.odom(xy=xy)
        goal = h.goal([xy, xy + rng.uniform(-0.2, 0.2, 2)])
        h.plan()
        xy = h.follow_plan(goal)
        h.events.clear()
        assert goal.state == GoalState.SUCCEEDED, goal.message
    for _ in range(10):
        one_goal()
    gc.collect()
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        sizes = []
        for _ in range(2):
            for _ in range(10):
                one_goal()
            gc.collect()
            sizes.append(tracemalloc.get_traced_memory()[0] - before)
    finally:
        tracemalloc.stop()
    # what the latest goals hold (their plans, the odometry kept for pairing) is bounded; what
    # 10 more goals add is not a leak (5 kB per goal would be 50 kB)
    assert sizes[0] < 150_000, f'{sizes[0]} bytes held after 10 goals'
    assert sizes[1] - sizes[0] < 40_000, f'{sizes[1] - sizes[0]} bytes more after 10 more'
