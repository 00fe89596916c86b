"""Planner and simulator as processes.

A goal is reached; a bad goal is rejected and the planner still serves the next one.
"""

import numpy as np

from sphere_control.goal_node import make_path
from tests.ros.conftest import run_goal, spin_until, stamp_s
#: The planner's goal_tolerance (config/sphere.yaml leaves the default): a closed-loop goal
#: succeeds only within it.
GOAL_TOLERANCE = 0.005


def planner_state(diags):
    for d in reversed(diags):
        for s in d.status:
            if s.name.endswith('sphere_planner'):
                return {k.key: k.value for k in s.values}.get('state'), s.message
    return None, ''


def test_goal_reached_in_trajectory_mode_and_bad_goal_rejected(context, executor, processes):
    """Trajectory mode follows the plan exactly; an empty path is rejected with a reason."""
    # (the fixed-shape law: trajectory mode reproduces it to 1e-6 of the path; a time-optimal
    # plan's sharper law leaves the simulator's 1 kHz RK4 about 2e-6 and a creeping residue)
    node, pub, diags, odoms, (sim, planner) = run_goal(
        context, executor, processes, np.zeros((0, 2)),
        sim_args=('-p', 'speed_source:=trajectory'), planner_args=('-p', 'profile:=cycloidal'))
    try:
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'rejected', timeout=30)
        assert 'empty' in planner_state(diags)[1]
        goal = np.array([[0.0, 0.0], [0.2, 0.0], [0.3, 0.1]])
        pub.publish(make_path(goal, 'odom'))
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'executing', timeout=30)
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'succeeded',
                          timeout=120), planner_state(diags)
        xy, _ = final_pose(executor, odoms)
        err = np.linalg.norm(xy - goal[-1])
        length = 0.2 + np.hypot(0.1, 0.1)
        print('trajectory mode polyline: final error', err, 'of', length)
        assert err < 1e-6 * length, err
        assert sim.interrupt()[0] == 0
        assert planner.interrupt()[0] == 0
    finally:
        node.destroy_node()


def final_pose(executor, odoms):
    """Return the pose once the simulated ball is at rest, spin included.

    The simulator may lag the planner's clock: it starts a JointTrajectory when the message
    arrives.
    """
    def at_rest():
        v, w = odoms[-1].twist.twist.linear, odoms[-1].twist.twist.angular
        return np.linalg.norm([v.x, v.y, v.z]) < 1e-7 and np.linalg.norm([w.x, w.y, w.z]) < 1e-6

    t0 = stamp_s(odoms[-1])
    assert spin_until(executor, lambda: stamp_s(odoms[-1]) > t0 + 0.5, timeout=60)
    assert spin_until(executor, at_rest, timeout=60), 'the ball did not come to rest'
    t1 = stamp_s(odoms[-1])
    assert spin_until(executor, lambda: stamp_s(odoms[-1]) > t1 + 0.5, timeout=60)
    p, o = odoms[-1].pose.pose.position, odoms[-1].pose.pose.orientation
    return np.array([p.x, p.y]), np.array([o.w, o.x, o.y, o.z])


def test_required_orientation_over_ros(context, executor, processes):
    """final_orientation: path, trajectory mode: position and orientation of the last pose."""
    s = np.linspace(0, np.pi, 30)
    goal = np.stack([0.4 * np.sin(s), 0.3 * (1 - np.cos(s))], 1)
    quat = np.array([np.cos(0.6), 0.0, np.sin(0.6) * 0.6, np.sin(0.6) * 0.8])
    node, pub, diags, odoms, procs = run_goal(
        context, executor, processes, goal, quat,
        sim_args=('-p', 'speed_source:=trajectory'),
        planner_args=('-p', 'final_orientation:=path'))
    try:
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'succeeded',
                          timeout=180), planner_state(diags)
        xy, q = final_pose(executor, odoms)
        length = float(np.sum(np.hypot(*np.diff(goal, axis=0).T)))
        ang = 2 * np.arctan2(np.linalg.norm(q[1:] * quat[0] - quat[1:] * q[0]
                                            - np.cross(q[1:], quat[1:])), abs(q @ quat))
        print('trajectory mode, required orientation: errors', np.linalg.norm(xy - goal[-1]),
              ang)
        assert np.linalg.norm(xy - goal[-1]) < 1e-6 * length
        assert ang < 1e-5
    finally:
        node.destroy_node()


def test_streamed_open_loop_polyline(context, executor, processes):
    """Open loop, streamed at 100 Hz on sim time in lockstep, on the 0.34 m polyline.

    The ball ends within 0.1 mm of the goal (the plan starts when it is ready, so planning time
    does not offset the stream; a streamed setpoint held for a period costs well under a
    millimetre here). Open loop cannot correct a command that arrives late in sim time, and a
    planner starved of CPU sends late (2.18 mm with three CPU hogs on two cores, running
    free): in lockstep (lockstep_period 0.01, the planner's command period) sim time starts
    held at 0 and waits for each command, so the result does not depend on the machine's load.
    """
    goal = np.array([[0.0, 0.0], [0.2, 0.0], [0.3, 0.1]])
    node, pub, diags, odoms, (sim, planner) = run_goal(
        context, executor, processes, goal, rtf=1.0, planner_heard=False,
        sim_args=('-p', 'speed_source:=stream', '-p', 'lockstep_period:=0.01', '-p',
                  'lockstep_timeout:=10.0'),
        planner_args=('-p', 'mode:=open_loop', '-p', 'odom_timeout:=10.0'))
    try:
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'succeeded',
                          timeout=180), planner_state(diags)
        xy, _ = final_pose(executor, odoms)
        err = float(np.linalg.norm(xy - goal[-1]))
        print(f'streamed open loop polyline: final error {err * 1000:.3f} mm of 0.341 m')
        assert err < 1e-4, err
        # (held at 0 until the goal's first command: sim time never ran free before it, and
        # the lockstep never had to take up the commands again)
        assert 'commands again' not in sim.output(), sim.output()[-3000:]
    finally:
        node.destroy_node()


def test_streamed_polyline_and_preemption(context, executor, processes):
    """Streamed 100 Hz speeds on a square with corners.

    A second goal preempts the first: it takes over the rolling ball at speed (or stops it
    first) and is reached.
    """
    square = np.array([[0.0, 0.0], [0.3, 0.0], [0.3, 0.3], [0.0, 0.3]])
    node, pub, diags, odoms, procs = run_goal(context, executor, processes, square, rtf=1.0)
    try:
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'succeeded',
                          timeout=180), planner_state(diags)
        xy, _ = final_pose(executor, odoms)
        print('streamed square: final error', np.linalg.norm(xy - square[-1]))
        assert np.linalg.norm(xy - square[-1]) < GOAL_TOLERANCE, xy
        long_goal = np.array([xy, xy + [1.0, 0.0]])
        pub.publish(make_path(long_goal, 'odom'))
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'executing', timeout=30)
        t_exec = stamp_s(odoms[-1])
        assert spin_until(executor, lambda: stamp_s(odoms[-1]) > t_exec + 1.5, timeout=60)
        target = xy + np.array([0.0, -0.2])
        pub.publish(make_path(np.array([odoms[-1].pose.pose.position.x,
                                        odoms[-1].pose.pose.position.y])[None].repeat(1, 0)
                              .tolist() + [target.tolist()], 'odom'))
        # (the new goal takes over the rolling ball at speed, or stops it first: 'preempted')
        assert spin_until(executor, lambda: any(w in planner_state(diags)[1] for w in (
            'preempted', 'take over at speed')), timeout=30), planner_state(diags)
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'succeeded',
                          timeout=60), (planner_state(diags), procs[1].output()[-3000:])
        xy2, _ = final_pose(executor, odoms)
        print('streamed preemption: final error', np.linalg.norm(xy2 - target))
        assert np.linalg.norm(xy2 - target) < GOAL_TOLERANCE, xy2
        # an empty path while executing cancels: the ball is brought to rest
        pub.publish(make_path(np.array([xy2, xy2 + [0.8, 0.0]]), 'odom'))
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'executing', timeout=30)
        t_exec = stamp_s(odoms[-1])
        assert spin_until(executor, lambda: stamp_s(odoms[-1]) > t_exec + 1.0, timeout=60)
        pub.publish(make_path([], 'odom'))
        assert spin_until(executor, lambda: 'cancelled' in planner_state(diags)[1], timeout=30)
        assert spin_until(executor, lambda: np.hypot(odoms[-1].twist.twist.angular.x,
                                                     odoms[-1].twist.twist.angular.y) < 1e-9,
                          timeout=30)
    finally:
        node.destroy_node()


def test_two_namespaced_robots(context, executor, processes):
    """/ball1 and /ball2 with the same config file run side by side in one domain."""
    goals = {'/ball1': np.array([[0.0, 0.0], [0.3, 0.0]]),
             '/ball2': np.array([[0.0, 0.0], [0.0, -0.2]])}
    runs = {ns: run_goal(context, executor, processes, g, ns=ns,
                         sim_args=('-p', 'speed_source:=trajectory', '-p',
                                   'publish_clock:=false'),
                         planner_args=('-p', 'use_sim_time:=false', '-p',
                                       'odom_timeout:=5.0', '-p', 'profile:=cycloidal'))
            for ns, g in goals.items()}
    try:
        for ns, (node, pub, diags, odoms, procs) in runs.items():
            assert spin_until(executor, lambda: any(
                s.name == f'{ns}/sphere_planner' and any(
                    k.key == 'state' and k.value == 'succeeded' for k in s.values)
                for d in diags for s in d.status), timeout=120), (ns, [
                    (s.name, s.message) for d in diags[-4:] for s in d.status])
            xy, _ = final_pose(executor, odoms)
            print(ns, 'final error', np.linalg.norm(xy - goals[ns][-1]))
            assert np.linalg.norm(xy - goals[ns][-1]) < 1e-6, (ns, xy)
    finally:
        for node, *_ in runs.values():
            node.destroy_node()
