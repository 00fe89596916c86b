"""Closed loop over ROS: planner and simulator as processes.

The simulator's robot is heavier than the planner's (scenario 2) or pushed mid-path (scenario 4).
Closed loop reaches the goal within 1 cm; open loop clearly misses it.
"""

import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray

from sphere_control.planning import plan_waypoints
from sphere_harness.closed_loop import PATH
from sphere_harness.robots import load_robot
from tests.ros.conftest import planner_values, run_goal, set_remote_parameters, spin_until
from tests.ros.conftest import stamp_s

GOAL_AT = 1.0          # sim time at which the goal is published [s]


def planner_status(diags):
    return planner_values(diags)


def push_impulse():
    """Return a sideways push that changes the centre speed by 20 % of its mid-path value."""
    robot = load_robot('sphere')
    plan = plan_waypoints(PATH, robot)
    t_mid = 0.5 * plan.duration
    tab = plan.sample(np.array([t_mid - 1e-3, t_mid]))
    v = (tab.position[1] - tab.position[0]) / 1e-3
    m_eff = robot.mass + np.mean(robot.inertia) / robot.radius ** 2
    return 0.2 * np.linalg.norm(v) * m_eff * np.array([-v[1], v[0]]) / np.linalg.norm(v)


def saturating_impulse():
    """Return a push sized from the limits so that no command within them can absorb it.

    The momentum about the contact point it adds (R |J|) is twice the largest gyrostatic momentum
    the rotors can hold plus A(gamma) times the largest angular velocity the tracker can ask for.
    """
    robot = load_robot('sphere')
    k_max = robot.rotor_inertia * robot.rotor_speed_limit * np.sqrt(3) * np.linalg.norm(
        robot.N, 2)
    a_max = np.linalg.norm(np.diag(robot.inertia), 2) + robot.mass * robot.radius ** 2
    plan = plan_waypoints(PATH, robot)
    om_max = np.abs(plan.sample(plan.times(0.01)).omega).max() * np.sqrt(3) \
        + 5.0 / robot.radius + 2.0 * np.pi
    return np.array([2.0 * (k_max + a_max * om_max) / robot.radius, 0.0])


def push_when_executing(node, executor, diags, odoms, impulse, fraction=0.4):
    """Schedule a push ``fraction`` of the plan's duration (sim time) after it starts.

    Once the planner executes, the push goes through the simulator's pushes parameter: wherever
    planning ended, the push lands at that fraction of the plan.
    """
    assert spin_until(executor, lambda: planner_status(diags)[0].get('state') == 'executing',
                      timeout=60), planner_status(diags)
    duration = float(planner_status(diags)[0]['plan_duration'])
    t_push = stamp_s(odoms[-1]) + fraction * duration
    result = set_remote_parameters(node, executor, '/sphere_sim',
                                   {'pushes': [t_push, float(impulse[0]), float(impulse[1])]})
    assert result[0].successful, result[0].reason


def run(context, executor, processes, mode, sim_params, sim_args=(), planner_args=(),
        commands=None, impulse=None):
    """Return the final distance to the goal and the planner's final status.

    The distance uses the odometry averaged over the last 0.5 s; ``commands`` collects the streamed
    rotor speeds; ``impulse`` pushes the ball at 40 % of the plan.
    """
    node, _, diags, odoms, (sim, planner) = run_goal(
        context, executor, processes, PATH, sim_args=('-p', 'speed_source:=stream', *sim_args),
        planner_args=('-p', f'mode:={mode}', *planner_args), rtf=2.0, sim_params=sim_params,
        goal_at=GOAL_AT)
    if commands is not None:
        node.create_subscription(Float64MultiArray, 'rotor_speed_controller/commands',
                                 lambda m: commands.append(list(m.data)), 100)
    try:
        if impulse is not None:
            push_when_executing(node, executor, diags, odoms, impulse)
        assert spin_until(executor, lambda: planner_status(diags)[0].get('state') in
                          ('executing', 'succeeded', 'aborted'), timeout=60), \
            planner.interrupt()[1]
        assert spin_until(executor, lambda: planner_status(diags)[0].get('state') in
                          ('succeeded', 'aborted'), timeout=120), planner_status(diags)
        t_done = stamp_s(odoms[-1])
        assert spin_until(executor, lambda: stamp_s(odoms[-1]) > t_done + 1.0, timeout=60)
        last = [o.pose.pose.position for o in odoms[-25:]]
        xy = np.mean([[p.x, p.y] for p in last], axis=0)
        err = float(np.hypot(*(xy - PATH[-1])))
        status = planner_status(diags)
        code, sim_output = sim.interrupt()
        assert code == 0 and planner.interrupt()[0] == 0
        if impulse is not None:       # the simulator logs the push it applied
            assert 'push applied at t = ' in sim_output and \
                f'impulse ({impulse[0]:.4g}, {impulse[1]:.4g}) N s' in sim_output, sim_output
        return err, status
    finally:
        node.destroy_node()


@pytest.mark.parametrize('scenario', ['model', 'push'])
def test_closed_loop_reaches_the_goal_open_loop_misses(scenario, context, executor,
                                                       processes):
    if scenario == 'model':
        params, args = ('config/sphere.yaml', 'config/truth_heavier.yaml'), ()
    else:
        params, args = ('config/sphere.yaml',), ()
    impulse = push_impulse() if scenario == 'push' else None
    closed, status = run(context, executor, processes, 'closed_loop', params, args,
                         impulse=impulse)
    print(f'{scenario}: closed loop {closed * 1000:.2f} mm ({status[1]})')
    assert status[0]['state'] == 'succeeded' and closed < 0.01, (closed, status)
    assert status[0]['mode'] == 'closed_loop'
    opened, status = run(context, executor, processes, 'open_loop', params, args,
                         impulse=impulse)
    print(f'{scenario}: open loop {opened * 1000:.2f} mm')
    assert opened > 0.05, opened


def test_closed_loop_with_odometry_noise_fixed_seed(context, executor, processes):
    """Check scenario 5 over ROS: noisy odometry and a heavier robot still reach the goal.

    The odometry noise is 2 mm, 0.5 degree, 0.01 rad/s (seed 7); the goal is reached within 1 cm.
    """
    noise = ('-p', 'odom_noise_position:=0.002', '-p', 'odom_noise_angle:=0.0087', '-p',
             'odom_noise_twist:=0.01', '-p', 'noise_seed:=7')
    err, status = run(context, executor, processes, 'closed_loop',
                      ('config/sphere.yaml', 'config/truth_heavier.yaml'), noise)
    print(f'noise: closed loop {err * 1000:.2f} mm ({status[1]})')
    assert status[0]['state'] == 'succeeded' and err < 0.01, (err, status)


def test_saturation_is_clipped_and_reported_over_ros(context, executor, processes):
    """Check a push no command within the limits can absorb.

    Sized from the limits, it lands at 40 % of the plan whatever the machine's speed: the streamed
    commands never exceed the rotor speed limit, the planner reports the saturated commands, and it
    still ends.
    """
    commands = []
    err, status = run(context, executor, processes, 'closed_loop', ('config/sphere.yaml',),
                      commands=commands, impulse=saturating_impulse())
    limit = load_robot('sphere').rotor_speed_limit
    peak = float(np.abs(np.array(commands)).max())
    print(f'saturation: peak command {peak:.1f} of {limit}, {status[0]["saturated"]} '
          f'saturated, {err * 1000:.2f} mm ({status[1]})')
    assert peak <= limit + 1e-9 and np.all(np.isfinite(commands))
    assert int(status[0]['saturated']) > 0 and 'saturated in' in status[1]
    # the push leaves the ball more momentum than the rotors can hold (that is how it is
    # sized): the ball cannot be stopped, so the goal is missed and says so
    assert status[0]['state'] == 'aborted' and 'goal missed' in status[1], status
