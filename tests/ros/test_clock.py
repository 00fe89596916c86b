"""The planner and the simulator agree on time however they are started.

A stranger starts both with only the config file: the simulator owns sim time and publishes
/clock, the planner (no use_sim_time) would run on wall time. The planner follows the time
base its odometry is stamped in; where it may not (follow_odometry_clock:=false), it reports
the mismatch as an ERROR before any goal and refuses goals with a message naming the fix.
"""

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np

from sphere_harness.closed_loop import PATH
from tests.ros.conftest import planner_values, run_goal, spin_until, stamp_s


def final_error(executor, diags, odoms, planner):
    """Wait for the goal's end and for the ball to rest 1 s of sim time.

    Distance to the goal [m] (odometry averaged over the last 25 messages) and the final status.
    """
    assert spin_until(executor, lambda: planner_values(diags)[0].get('state') in
                      ('succeeded', 'aborted', 'rejected'), timeout=120), planner.interrupt()[1]
    t_done = stamp_s(odoms[-1])
    assert spin_until(executor, lambda: stamp_s(odoms[-1]) > t_done + 1.0, timeout=60)
    xy = np.mean([[o.pose.pose.position.x, o.pose.pose.position.y] for o in odoms[-25:]], 0)
    return float(np.hypot(*(xy - PATH[-1]))), planner_values(diags)


def test_started_with_only_the_config_the_planner_follows_sim_time(
        context, executor, processes):
    """No use_sim_time on the planner, simulator on its own /clock.

    The goal is reached within 1 mm and the planner says it now follows /clock.
    """
    node, _, diags, odoms, (sim, planner) = run_goal(
        context, executor, processes, PATH, rtf=2.0, planner_sim_time=False)
    try:
        err, (values, message) = final_error(executor, diags, odoms, planner)
        print(f'config only: {err * 1000:.3f} mm ({message})')
        assert values['state'] == 'succeeded' and err < 1e-3, (err, message)
        assert values['use_sim_time'] == 'True' and '/clock' in values['time_base']
        assert 'now follows' in planner.interrupt()[1]
    finally:
        node.destroy_node()


def test_robot_on_wall_time_with_a_planner_told_to_use_sim_time(
        context, executor, processes):
    """A simulator without /clock stamps like a robot on wall time.

    A planner started with use_sim_time:=true (and no /clock anywhere) follows wall time and
    reaches the goal.
    """
    node, _, diags, odoms, (sim, planner) = run_goal(
        context, executor, processes, PATH, sim_args=('-p', 'publish_clock:=false'))
    try:
        err, (values, message) = final_error(executor, diags, odoms, planner)
        print(f'wall time: {err * 1000:.3f} mm ({message})')
        assert values['state'] == 'succeeded' and err < 1e-3, (err, message)
        assert values['use_sim_time'] == 'False'
        assert abs(stamp_s(odoms[-1]) - node.get_clock().now().nanoseconds * 1e-9) < 1.0
    finally:
        node.destroy_node()


def test_mismatch_reported_before_any_goal_and_goals_refused(context, executor, processes):
    """follow_odometry_clock:=false, planner on wall time beside a simulator on /clock.

    An ERROR on /diagnostics naming the mismatch and the fix as soon as odometry arrives, and the
    goal is refused with that message; no rotor command is sent.
    """
    node, _, diags, odoms, (sim, planner) = run_goal(
        context, executor, processes, PATH, planner_sim_time=False,
        planner_args=('-p', 'follow_odometry_clock:=false'))
    try:
        def planner_errors():
            return [s for d in diags for s in d.status
                    if s.name.endswith('sphere_planner') and s.level == DiagnosticStatus.ERROR]
        assert spin_until(executor, lambda: planner_values(diags)[0].get('state') ==
                          'rejected', timeout=60), planner_values(diags)
        first = planner_errors()[0]
        assert 'clock mismatch' in first.message and 'use_sim_time:=true' in first.message
        assert 'idle' in [k.value for k in first.values if k.key == 'state'], \
            'the mismatch was reported only once a goal came'
        values, message = planner_values(diags)
        assert 'clock mismatch' in message and 'use_sim_time:=true' in message
        assert planner.proc.poll() is None

        def sim_statuses():
            return [s for d in diags for s in d.status if s.name.endswith('sphere_sim')]
        assert spin_until(executor, sim_statuses, timeout=60), 'simulator status expected'
        assert all(abs(float(k.value)) < 1e-12 for k in sim_statuses()[-1].values
                   if k.key in ('M_x', 'M_y', 'M_z')), 'the ball was moved'
    finally:
        node.destroy_node()
