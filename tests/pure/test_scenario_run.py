"""Generated scenarios through the planner's own goal executor (sphere_harness.scenario_run).

The seeds here were not used while the planner was developed (that was 2024 and 31); the
cases are what the generator draws (servo lag, bus delays, model error, floor, noise, a push,
required orientations uniform on SO(3)).
"""

import math

import numpy as np
import pytest

from sphere_control.feedback import Measurement
from sphere_control.goal_executor import GoalExecutor
from sphere_harness.robots import load_robot
from sphere_harness.scenario_run import ORIENTATION_PASS, POSITION_PASS, run_scenario
from sphere_harness.scenario_run import summarise
from sphere_harness.scenarios import generate
from sphere_harness.workers import FakeWorker

NOMINAL = load_robot('sphere')


@pytest.mark.parametrize('index', [0, 1, 2])
def test_a_generated_scenario_ends_in_the_required_pose_and_stopped(index):
    """Succeeded within 1 mm and 0.5 degree (the simulator judges), and settled after it."""
    scenario = generate(NOMINAL, 5, index)
    result = run_scenario(scenario, NOMINAL)
    assert result.state == 'succeeded', result.log
    assert result.position_error <= POSITION_PASS, result
    assert result.orientation_error_deg <= math.degrees(ORIENTATION_PASS), result
    # the settle rule: over the next 2 s the ball moves less than 0.05 mm and 0.01 degree
    assert result.settle_motion < 5e-5 and result.settle_rotation_deg < 0.01, result
    assert result.passed
    assert summarise([result])['passed'] == 1


def _odom(t):
    return Measurement(t, np.array([0.0, 0.0]), np.array([1.0, 0.0, 0.0, 0.0]),
                       np.array([0.0, 0.0, t]), None, 0.0, 0.0, 0.0, t)


def test_odometry_and_rotor_speeds_are_paired_by_their_stamps():
    """Pair odometry and joint states by stamp, not by arrival.

    The measurement is the latest odometry at or before the latest joint state's stamp, with
    the rotor speeds interpolated to its stamp.
    """
    ex = GoalExecutor(FakeWorker(), lambda: None)
    for k in range(6):                       # odometry at 0, 0.02, ..., 0.10
        ex.on_odometry(_odom(0.02 * k))
    # joint states 25 ms late: the latest is stamped 0.07 (speeds = 100 x stamp)
    for t in (0.03, 0.05, 0.07):
        ex.on_rotor_speeds(np.full(3, 100.0 * t), t)
    m = ex.measurement()
    assert m.t == pytest.approx(0.06) and m.omega[2] == pytest.approx(0.06)
    np.testing.assert_allclose(m.rotor_speed, 6.0)      # interpolated to the odometry stamp
    assert m.received == pytest.approx(0.10)            # the watchdog sees the latest arrival
    # a joint state newer than every odometry: the latest odometry, speeds interpolated to it
    ex.on_rotor_speeds(np.full(3, 13.0), 0.13)
    m = ex.measurement()
    assert m.t == pytest.approx(0.10)
    np.testing.assert_allclose(m.rotor_speed, 7.0 + (13.0 - 7.0) * (0.03 / 0.06))
    # unstamped joint states: taken as of the latest odometry
    ex.on_rotor_speeds(np.full(3, 2.0))
    m = ex.measurement()
    assert m.t == pytest.approx(0.10) and np.all(m.rotor_speed == 2.0)
    # a clock that goes back (a replay restarted) forgets what was kept
    ex.on_rotor_speeds(np.full(3, 1.0), 0.2)
    ex.on_odometry(_odom(0.01))
    ex.on_rotor_speeds(np.full(3, 4.0), 0.005)
    m = ex.measurement()
    assert m.t == pytest.approx(0.01) and np.all(m.rotor_speed == 4.0)


@pytest.mark.parametrize('tau, delay', [(0.03, 0.012), (0.01, 0.02)])
def test_the_planner_estimates_the_rotor_lag_online_and_says_it_differs(tau, delay):
    """Recover a servo and a bus delay the config does not state, while the goal runs.

    The planner's own estimation jobs (every ESTIMATE_PERIOD from the commands it sent and
    the joint states' stamps) recover both within 10 % (the simulator's first-order servo and
    command queue, no jitter), and the log says they differ from the config (0 and 0) and
    that the next plans use them.
    """
    from dataclasses import replace
    scenario = replace(generate(NOMINAL, 11, 0), servo_time_constant=tau,
                       command_delay=delay, delay_jitter=0.0)
    result = run_scenario(scenario, NOMINAL)
    assert result.estimated_time_constant == pytest.approx(tau, rel=0.1)
    assert result.estimated_delay == pytest.approx(delay, rel=0.1)
    told = [line for line in result.log if 'rotor response estimated' in line]
    assert told and 'the config states 0.0 ms and 0.0 ms' in told[0], result.log
    assert result.state == 'succeeded', result.log


def test_the_planner_estimates_the_balls_inertia_online_and_says_it_differs():
    """Recover a ball 5-7 % off the config from the goal's own odometry and joint states.

    The generated world (servo, bus delays, floor) with the config's rotor axes, no noise and
    no push: the estimate the planner keeps is within 0.1 % of the truth (its floor and the
    stamp pairing included), the log says it is off the config and that plans keep the
    config's, and the goal succeeds as before.
    """
    from dataclasses import replace
    truth = NOMINAL.replace(inertia=tuple(np.array(NOMINAL.inertia) * [1.07, 0.93, 1.05]),
                            mass=NOMINAL.mass * 0.95)
    scenario = replace(generate(NOMINAL, 12, 3), robot=truth, odom_noise_position=0.0,
                       odom_noise_angle=0.0, push_impulse=(0.0, 0.0))
    result = run_scenario(scenario, NOMINAL)
    np.testing.assert_allclose(result.estimated_inertia, truth.inertia, rtol=1e-3)
    assert result.estimated_m_r2 == pytest.approx(truth.D, rel=1e-3)
    told = [line for line in result.log if 'ball inertia estimated' in line]
    assert told and "The plans keep the config's" in told[0], result.log
    assert result.state == 'succeeded', result.log


@pytest.mark.parametrize('index', [3, 4])
def test_a_path_re_sent_every_second_ends_as_if_sent_once(index):
    """A navigation stack's updates: a dense 3 m S-path, re-sent every second from the ball.

    The generated robot, lag, delays, floor and noise of the case (no push: a pushed ball is
    off its plan, and its path update rightly stops it first); each update continues the
    running plan: the goal ends as the one sent once does, within 1 mm and 0.5 degree, in no
    more time (the issue's bound is 1.05 of it).
    """
    from dataclasses import replace
    u = np.linspace(0.0, 1.0, 61)
    s_path = np.column_stack([3.0 * u, 0.4 * np.sin(2 * np.pi * u)])      # 5 cm apart
    scenario = replace(generate(NOMINAL, 5, index), path=tuple(map(tuple, s_path)),
                       push_impulse=(0.0, 0.0), corners=False)
    once = run_scenario(scenario, NOMINAL)
    updated = run_scenario(scenario, NOMINAL, resend=1.0)
    assert once.passed, once
    assert updated.updates >= 4 and updated.continued == updated.updates, updated
    assert updated.state == 'succeeded', updated.log
    assert updated.position_error <= POSITION_PASS, updated
    assert updated.orientation_error_deg <= math.degrees(ORIENTATION_PASS), updated
    assert updated.time_to_end <= 1.05 * once.time_to_end, (updated.time_to_end,
                                                            once.time_to_end)


def _another_goal(scenario):
    """Return a goal to another end, turning off the scenario's path (sent as the ball rolls)."""
    path = scenario.path_array
    d = path[-1] - path[0]
    n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    return np.array([path[0] + 0.3 * d, path[0] + 0.7 * d + 0.25 * n,
                     path[0] + 1.0 * d + 0.5 * n])


@pytest.mark.parametrize('index', [0, 3])
def test_a_pushed_ball_stopped_for_another_goal_comes_to_rest(index):
    """Stop the ball for another goal after a push (goal_update stop, a generated case).

    The push leaves the ball a momentum about the contact point: rotors ramped to zero left it
    rolling, and the second goal was rejected after 13 s ("did not come to rest"); the stop
    ramp now ends at the rotor speeds that hold the measured momentum, and the ball is held
    still until the goal is planned from rest.
    """
    scenario = generate(NOMINAL, 555, index)
    assert 0.0 < scenario.push_after < 2.0 and np.hypot(*scenario.push_impulse) > 0.05
    result = run_scenario(scenario, NOMINAL, planner={'goal_update': 'stop',
                                                      'final_orientation': 'free'},
                          new_goal=(2.0, _another_goal(scenario)))
    assert result.state == 'succeeded', result.log
    assert result.position_error <= 0.005, result


def test_another_goal_takes_over_the_rolling_ball_sooner_than_a_stop():
    """goal_update blend against stop, the same generated case: taken over at speed."""
    scenario = generate(NOMINAL, 555, 1)
    results = {policy: run_scenario(scenario, NOMINAL, planner={
        'goal_update': policy, 'final_orientation': 'free'},
        new_goal=(2.0, _another_goal(scenario))) for policy in ('blend', 'stop')}
    blend, stop = results['blend'], results['stop']
    assert any('takes over the rolling ball' in line for line in blend.log), blend.log
    assert not any('stopping first' in line for line in blend.log), blend.log
    assert blend.state == stop.state == 'succeeded', (blend.log, stop.log)
    assert blend.time_to_end < 0.8 * stop.time_to_end, (blend.time_to_end, stop.time_to_end)


@pytest.mark.parametrize('share', [0.3, 0.6, 0.9])
def test_a_goal_changed_at_a_share_of_the_plan(share):
    """Another goal sent at 30, 60 and 90 % of the running plan's time (a generated case).

    At 30 and 60 % a takeover at speed is planned (and made, or the ball stopped first when
    the rotors cannot follow the new path from its speed: at 30 % this case needs 1.1 % more
    speed than the limits allow, and the status says so); at 90 % the running plan ends within
    the takeover's lead (0.5 s) and the ball is stopped first, as with goal_update stop. Each
    ends within the goal tolerance.
    """
    scenario = generate(NOMINAL, 556, 0)
    from dataclasses import replace
    scenario = replace(scenario, push_impulse=(0.0, 0.0))
    result = run_scenario(scenario, NOMINAL, planner={'final_orientation': 'free'},
                          chain=(share, [_another_goal(scenario)[1:]]))
    assert result.updates == 1 and result.state == 'succeeded', result.log
    assert result.position_error <= 0.005, result
    over = any('which takes over the rolling ball' in line for line in result.log)
    stopped = any('planned by stopping first' in line for line in result.log)
    if share < 0.9:
        why = [line for line in result.log if 'planned by stopping first' in line]
        assert over and (not stopped or 'cannot keep its limits' in why[0]), result.log
    else:
        assert not over and any('preempted by goal 2' in line for line in result.log), \
            result.log
