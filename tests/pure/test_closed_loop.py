"""Closed-loop tracking (sphere_control.feedback) judged by the simulator's dynamics."""

from dataclasses import replace

import numpy as np
import pytest

from sphere_control.execution import Execution, Feedback
from sphere_control.feedback import Gains, measured_motion, Measurement, REST_MOTION, Tracker
from sphere_control.planning import plan_waypoints, PlanOptions
from sphere_harness.closed_loop import PATH, run
from sphere_sim.dynamics import momentum_fixed, rest_state, rotation
from sphere_sim.inputs import CallableSpeeds
from sphere_sim.integrators import integrate_adaptive, Model, rotor_step


def test_momentum_rule_gives_omega_d_at_the_middle_of_the_period(sphere_robot):
    """Check that the commanded K gives the ball Omega_d half a period ahead.

    Applied as an ideal rotor step (M conserved, the simulator's own jump), then held: the
    simulator's integrator carries the ball for dt / 2, and there its angular velocity in fixed
    axes is the plan's Omega_d to second order in dt. (K = M - A(gamma) Omega_d with the
    present gamma, the earlier rule, is off by dt/2 A' Omega: first order, 1e-2 here.)
    """
    y = rest_state(0.1, 0.2, (0.8, 0.36, 0.3, 0.3741657))
    y[6:9] = [0.7, -0.2, 0.4]
    y[12:15] = [50.0, -20.0, 30.0]
    plan = plan_waypoints(PATH, sphere_robot)
    dt = 0.01
    tracker = Tracker(plan, 0.0, dt, Gains(position=0.0, integral=0.0, heading=0.0))
    q = y[2:6] / np.linalg.norm(y[2:6])
    t = 0.4 * plan.duration
    _, _, om_d = tracker.reference(t + 0.5 * dt)    # the plan's Omega half a period ahead
    assert np.linalg.norm(om_d) > 0.1
    w, _, saturated = tracker.command(t, Measurement(t, y[0:2], q, y[6:9], y[12:15], 1.0))
    assert not saturated
    after = rotor_step(sphere_robot, 0.0, w).apply(y)
    np.testing.assert_allclose(momentum_fixed(sphere_robot, after),
                               momentum_fixed(sphere_robot, y), atol=1e-12)
    model = Model(sphere_robot, mode='speed',
                  speeds=CallableSpeeds(lambda _t: (w, np.zeros(3))))
    mid = integrate_adaptive(model, after, np.array([0.0, 0.5 * dt])).y[-1]
    error = np.linalg.norm(rotation(mid[2:6]) @ mid[6:9] - om_d)
    assert error < 1e-4 * np.linalg.norm(om_d), error


def test_saturation_is_clipped_and_reported(sphere_robot):
    """A measurement far from the plan asks for more than the rotors can give.

    The command is clipped to the limit, counted, and the result says so.
    """
    ex = Execution()
    ex.start(PATH, PATH[0], np.array([1.0, 0, 0, 0]), None, sphere_robot, PlanOptions(), 0.0,
             Feedback(Gains(position=50.0, max_correction=10.0), 0.01, settle_time=0.05))
    far = Measurement(0.5, PATH[0] + [0.5, -0.5], np.array([1.0, 0, 0, 0]),
                      np.array([0.0, 0.0, 3.0]), np.zeros(3), 3.0)
    w, u = ex.command(0.5, far)
    assert np.abs(w).max() == pytest.approx(sphere_robot.rotor_speed_limit)
    assert np.abs(u).max() <= sphere_robot.voltage_limit
    assert ex.saturated == 1
    ex.command(ex.duration + 1.0, far)
    assert ex.state == 'aborted' and 'saturated in' in ex.message
    assert ex.holding


def test_voltage_saturation_is_clipped_and_counted(sphere_robot):
    """Clip voltages to the limit when a command jumps the rotor speeds within one period.

    The clipped voltages are counted, and the final message says so.
    """
    ex = Execution()
    ex.start(PATH, PATH[0], np.array([1.0, 0, 0, 0]), None, sphere_robot, PlanOptions(), 0.0,
             Feedback(Gains(position=50.0, max_correction=10.0), 0.01, settle_time=0.05))
    at_plan = Measurement(0.0, PATH[0], np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3), 0.0)
    ex.command(0.0, at_plan)
    assert ex.voltage_saturated == 0
    far = Measurement(0.01, PATH[0] + [0.5, -0.5], np.array([1.0, 0, 0, 0]),
                      np.zeros(3), np.zeros(3), 0.0)
    _, u = ex.command(0.01, far)            # hundreds of rad/s within 10 ms
    assert np.abs(u).max() == pytest.approx(sphere_robot.voltage_limit)
    assert ex.voltage_saturated == 1
    ex.command(ex.duration + 1.0, far)
    assert 'voltages saturated in' in ex.message


def test_non_finite_measurement_aborts_without_a_bad_command(sphere_robot):
    ex = Execution()
    ex.start(PATH, PATH[0], np.array([1.0, 0, 0, 0]), None, sphere_robot, PlanOptions(), 0.0,
             Feedback(Gains(), 0.01))
    bad = Measurement(0.1, np.array([np.nan, 0.0]), np.array([1.0, 0, 0, 0]), np.zeros(3),
                      np.zeros(3), 0.0)
    w, u = ex.command(0.1, bad)
    assert np.all(np.isfinite(w)) and np.all(np.isfinite(u))
    assert ex.state == 'aborted'


@pytest.mark.parametrize('scenario', ['ideal', 'model', 'noise'])
def test_closed_loop_against_open_loop(scenario):
    """Reach the final position within 1 cm and orientation within 2 degrees in closed loop.

    Noise with a fixed seed; open loop is exact in the ideal case and misses otherwise.
    """
    closed = run(scenario, 'closed_loop')
    opened = run(scenario, 'open_loop')
    print(scenario, closed, opened)
    assert closed.final_position_error < 0.01
    assert closed.final_orientation_error < np.radians(2.0)
    assert closed.peak_rotor_speed <= 550.0 + 1e-9
    if scenario == 'ideal':
        assert closed.final_position_error <= max(2 * opened.final_position_error, 1e-4)
        assert closed.saturated_ticks == 0
    else:
        assert opened.final_position_error > 0.1
    again = run(scenario, 'closed_loop') if scenario == 'noise' else closed
    assert again.final_position_error == closed.final_position_error   # seeded: repeatable


def test_the_tracker_uses_the_plans_motor_law(sphere_robot):
    """motor_law is honoured in closed loop.

    The exact law adds i N Omega' / c_u to the paper's voltages (Omega' the plan's), for the same
    rotor-speed commands.
    """
    volts = {}
    base = plan_waypoints(PATH, sphere_robot, options=PlanOptions(profile='cycloidal'))
    for law in ('exact', 'paper'):
        plan = replace(base, motor_law=law)       # the same K(t), the two laws
        tracker = Tracker(plan, 0.0, 0.01, Gains())
        t = 0.3 * plan.duration
        tab = plan.sample(np.array([t - 0.01, t]))
        for k, s in enumerate((t - 0.01, t)):
            m = Measurement(s, tab.position[k], tab.quat[k], tab.omega[k], tab.rotor_speed[k],
                            1.0)
            w, u, _ = tracker.command(s, m)
        volts[law] = (w, u, plan.sample(np.array([t + 0.005])).domega[0])
    (w_e, u_e, dom), (w_p, u_p, _) = volts['exact'], volts['paper']
    np.testing.assert_allclose(w_e, w_p, rtol=1e-9)
    expected = sphere_robot.rotor_inertia * sphere_robot.N @ dom / sphere_robot.c_u
    assert np.linalg.norm(expected) > 1e-3
    np.testing.assert_allclose(u_e - u_p, expected, rtol=1e-9, atol=1e-12)


def test_a_goal_counts_as_reached_only_at_rest_until_the_settle_time_is_over(sphere_robot):
    """Apply the one at-rest rule (feedback.at_rest) to closed-loop success.

    At the goal but still moving, the goal is not reached; at rest it is; and once the settle
    time is over it ends whatever the motion (reached, since within the tolerance).
    """
    fb = Feedback(Gains(), 0.01, settle_time=1.0, tolerance=0.005)

    def at_goal(t, motion):
        ex = Execution()
        ex.start(PATH, PATH[0], np.array([1.0, 0, 0, 0]), None, sphere_robot, PlanOptions(),
                 0.0, fb)
        q_end = ex.plan.sample(np.array([ex.plan.duration])).quat[0]
        ex.command(t, Measurement(t, ex.goal.copy(), q_end, np.zeros(3), np.zeros(3), motion))
        return ex

    t_end = at_goal(0.0, 0.0).plan.duration
    assert at_goal(t_end + 0.1, 2 * REST_MOTION).state == 'executing'
    assert at_goal(t_end + 0.1, measured_motion(0.004, 0.0, 0.001)).state == 'succeeded'
    assert at_goal(t_end + 0.1, REST_MOTION / 2).state == 'succeeded'
    assert at_goal(t_end + 1.1, 2 * REST_MOTION).state == 'succeeded'
