"""Closed-loop tracking (sphere_control.feedback) judged by the simulator's dynamics."""

from dataclasses import replace

import numpy as np
import pytest

from sphere_control.execution import Execution, Feedback, Source
from sphere_control.feedback import Gains, LAMBDA_MIN, measured_motion, Measurement
from sphere_control.feedback import REST_MOTION, RestAverage, Tracker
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
    (w, u), outcome = ex.command(0.5, far)
    assert np.abs(w).max() == pytest.approx(sphere_robot.rotor_speed_limit)
    assert np.abs(u).max() <= sphere_robot.voltage_limit
    assert ex.saturated == 1 and outcome is None
    # the plan's clock runs at LAMBDA_MIN at least, so the goal ends (missed) in bounded time
    t = 0.5
    while outcome is None and t < 0.5 + ex.run.duration / LAMBDA_MIN + 1.0:
        t += 0.01
        _, outcome = ex.command(t, replace(far, t=t))
    assert not outcome.reached and 'saturated in' in outcome.message
    assert 'slowed down along the path' in outcome.message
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
    (_, u), _ = ex.command(0.01, far)       # hundreds of rad/s within 10 ms
    assert np.abs(u).max() == pytest.approx(sphere_robot.voltage_limit)
    assert ex.voltage_saturated == 1
    t, outcome = ex.run.duration, None
    while outcome is None and t < ex.run.duration + 10.0:
        t += 0.01
        _, outcome = ex.command(t, replace(far, t=t))
    assert 'voltages saturated in' in outcome.message


def test_non_finite_measurement_aborts_without_a_bad_command(sphere_robot):
    ex = Execution()
    ex.start(PATH, PATH[0], np.array([1.0, 0, 0, 0]), None, sphere_robot, PlanOptions(), 0.0,
             Feedback(Gains(), 0.01))
    bad = Measurement(0.1, np.array([np.nan, 0.0]), np.array([1.0, 0, 0, 0]), np.zeros(3),
                      np.zeros(3), 0.0)
    (w, u), outcome = ex.command(0.1, bad)
    assert np.all(np.isfinite(w)) and np.all(np.isfinite(u))
    assert not outcome.reached and 'non-finite' in outcome.message
    assert ex.source in (Source.RAMP, Source.NONE)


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


def test_a_goal_counts_as_reached_only_once_the_ball_is_held_still_and_stopped(sphere_robot):
    """Succeed only when stopped (the settle rule), else end missed after the settle time.

    At the goal and at rest the ball is set still at once; the goal is reached STILL_TIME
    later, when the motion is below STOPPED_MOTION and the pose averaged at rest is ready. A
    ball that keeps moving (more than REST_MOTION, less than PUSH_MOTION) is set still after
    the settle time but never counts as stopped: the goal ends missed STILL_EXTRA later, and
    says the ball did not come to rest.
    """
    from sphere_control.execution import STILL_EXTRA, STILL_TIME, STOPPED_MOTION
    fb = Feedback(Gains(), 0.01, settle_time=1.0, tolerance=0.005)
    ex = Execution()
    ex.start(PATH, PATH[0], np.array([1.0, 0, 0, 0]), None, sphere_robot, PlanOptions(), 0.0,
             fb)
    end = ex.run.duration
    q_end = ex.plan.sample(np.array([end])).quat[0]

    def run_until_outcome(motion):
        t, outcome = end, None
        while outcome is None and t < end + 20.0:
            t += 0.01
            _, outcome = ex.command(t, Measurement(t, ex.run.point.copy(), q_end, np.zeros(3),
                                                   np.zeros(3), motion))
        return t, outcome

    t, outcome = run_until_outcome(STOPPED_MOTION / 2)
    assert outcome.reached and outcome.stopped and ex.tracker.still
    assert STILL_TIME <= t - end <= STILL_TIME + 0.05
    ex.start(PATH, PATH[0], np.array([1.0, 0, 0, 0]), None, sphere_robot, PlanOptions(), 0.0,
             fb)
    t, outcome = run_until_outcome(2 * REST_MOTION)
    assert not outcome.reached and not outcome.stopped
    assert 'did not come to rest' in outcome.message
    assert t - end == pytest.approx(fb.settle_time + STILL_EXTRA, abs=0.02)


def _random_quats(n, seed):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@pytest.mark.parametrize('scenario', ['resistance', 'noise'])
def test_arbitrary_required_orientations_within_half_a_degree(scenario):
    """Meet issue 12's closed-loop target on the two hardest scenarios, orientations not picked.

    Rolling resistance leaves momentum in the rotors that the plan's 20 % reserve cannot hold
    near the end (the rotors would saturate and the ball leave its path by centimetres and
    tens of degrees): path-velocity control slows the ball along its path instead. With noise
    (and 2-4), the end is judged from the pose averaged at rest. The simulator judges: within
    1 mm of the goal and 0.5 degree of the required orientation.
    """
    for q in _random_quats(2, 11):
        out = run(scenario, 'closed_loop', qf=q)
        assert out.final_position_error <= 1e-3, out
        assert out.final_orientation_error <= np.radians(0.5), out
        assert out.saturated_ticks == 0, out
    if scenario == 'resistance':
        assert out.slowed_ticks > 0 and out.min_rate < 1.0


def test_path_velocity_control_slows_the_plan_instead_of_clipping(sphere_robot):
    """Stay within the speed limit by slowing the plan's clock when the rotors hold momentum.

    The measured rotors already hold a large momentum (as a rolling resistance leaves): the
    plan's K would need more than the limit. The command stays within SPEED_MARGIN of the
    limit unclipped, the plan's clock runs slower (tau advances less than the node clock), and
    once the momentum is gone the rate recovers to 1 at LAMBDA_RECOVERY per second.
    """
    from sphere_control.execution import planning_robot
    from sphere_control.feedback import LAMBDA_RECOVERY, SPEED_MARGIN
    # made as the closed loop makes its plans, with the feedback's reserve of the limits
    # (a plan at the full voltage limit would be slowed by the voltages' margin at rate 1)
    plan = replace(plan_waypoints(PATH, planning_robot(sphere_robot, Feedback(Gains(), 0.01,
                                                                              3.0))),
                   robot=sphere_robot)
    dt = 0.01
    tracker = Tracker(plan, 0.0, dt, Gains(position=0.0, integral=0.0, orientation=0.0,
                                           heading=0.0))
    t = 0.5 * plan.duration
    tab = plan.sample(np.array([t]))
    w_plan = tab.rotor_speed[0]
    limit = sphere_robot.rotor_speed_limit
    k = int(np.argmax(np.abs(w_plan)))
    held = w_plan.copy()
    # momentum stored in the busiest rotor: the plan's K would need 1.2 times its limit
    held[k] += np.sign(w_plan[k]) * (1.2 * limit - abs(w_plan[k]))
    m = Measurement(t, tab.position[0], tab.quat[0], tab.omega[0], held, 1.0)
    w, _, saturated = tracker.command(t, m)
    assert tracker.rate < 1.0 and not saturated
    assert np.abs(w).max() <= SPEED_MARGIN * limit * (1 + 1e-4)   # affine to first order
    tau = tracker.tau
    tracker.command(t + dt, replace(m, t=t + dt))
    assert tracker.tau - tau < dt           # the plan's clock runs slower than the node's
    rates = []
    for j in range(2, 200):
        s = t + j * dt
        ref = plan.sample(np.array([tracker.plan_time(s)]))
        tracker.command(s, Measurement(s, ref.position[0], ref.quat[0], ref.omega[0],
                                       ref.rotor_speed[0], 1.0))
        rates.append(tracker.rate)
    assert rates[-1] == 1.0
    assert np.all(np.diff(rates) <= LAMBDA_RECOVERY * dt + 1e-12)


def test_the_largest_rate_within_the_bound():
    """largest_rate_within: the fastest rate that keeps every component of u within the bound.

    Checked against a fine scan of the rate (u affine in it); where no rate can, the one with the
    smallest violation; a component no rate changes and within the bound does not count.
    """
    from sphere_control.feedback import largest_rate_within
    rng = np.random.default_rng(3)
    for _ in range(300):
        u0, u1 = rng.normal(0.0, 30.0, 3), rng.normal(0.0, 30.0, 3)
        if rng.random() < 0.2:
            u1[0] = u0[0] = rng.uniform(-20.0, 20.0)        # a component the rate cannot move
        high, low, bound = rng.uniform(0.5, 1.0), 0.25, 24.0
        got = largest_rate_within(u0, u1, high, low, bound)
        scan = np.linspace(low, high, 20001)
        worst = np.abs(u0[None] + scan[:, None] * ((u1 - u0) / high)[None]).max(axis=1)
        ok = scan[worst <= bound]
        assert low <= got <= high
        if ok.size:
            assert got >= ok.max() - 1e-9 and got <= ok.max() + (high - low) / 20000
        else:
            assert np.abs(u0 + got * (u1 - u0) / high).max() <= worst.min() + 1e-9


@pytest.mark.parametrize('share', [0.5, 0.7])
def test_motors_weaker_than_planned_slow_the_plan_instead_of_clipping_its_voltages(
        sphere_robot, monkeypatch, share):
    """The voltages a plan needs beyond the limit slow it down along the path (issue 24).

    A plan made for the config's 24 V run by motors that give ``share`` of its peak voltage,
    the simulator (full dynamics) driven by the commanded voltages (rotor dynamics, back-EMF)
    and clipped at that limit. Against the same run with the voltage part of path-velocity
    control switched off (largest_rate_within kept at the present rate): fewer commands
    clipped (40 % or fewer; measured 98 against 544, 102 against 306) and the goal reached
    closer (1.1 against 12.8 mm, 2.9 against 6.9 mm).
    """
    from sphere_control import feedback
    from sphere_control.motor import voltages
    from sphere_sim.dynamics import Floor, kinematics
    from sphere_sim.realtime import RealTimeSim, SimSettings
    plan = plan_waypoints(PATH, sphere_robot)
    tab = plan.sample(plan.times(0.01))
    peak = float(np.abs(voltages(sphere_robot, tab.momentum, tab.dmomentum, tab.domega)).max())
    weak = replace(sphere_robot, voltage_limit=share * peak)

    def run_it():
        tracker = Tracker(replace(plan, robot=weak), 0.0, 0.01, Gains())
        sim = RealTimeSim(weak, Floor(), SimSettings(input_mode='voltage',
                                                     physics_rate_hz=1000.0,
                                                     command_timeout=0.0))
        t = 0.0
        while tracker.ended_at is None or t < tracker.ended_at + 1.0:
            y = sim.y
            speed = float(np.linalg.norm(kinematics(weak, y)[0]))
            m = Measurement(t, y[0:2].copy(), y[2:6] / np.linalg.norm(y[2:6]), y[6:9].copy(),
                            y[12:15].copy(), measured_motion(speed, np.linalg.norm(y[6:9])))
            _, u, _ = tracker.command(t, m)
            assert np.abs(u).max() <= weak.voltage_limit
            sim.command_voltages(u)
            sim.advance(0.01)
            t += 0.01
            assert t < 3.0 * plan.duration
        return tracker, float(np.hypot(*(sim.y[0:2] - PATH[-1])))
    slowed, slowed_error = run_it()
    monkeypatch.setattr(feedback, 'largest_rate_within', lambda u0, u1, high, low, bound: high)
    clipped, clipped_error = run_it()
    print(f"motors at {share:.0%} of the plan's peak voltage: clipped in "
          f'{slowed.voltage_saturated} against {clipped.voltage_saturated} commands, '
          f'{slowed_error * 1000:.2f} against {clipped_error * 1000:.2f} mm from the goal')
    assert slowed.min_rate < 1.0 and slowed.ended_at > clipped.ended_at
    assert slowed.voltage_saturated <= 0.4 * clipped.voltage_saturated
    assert slowed_error < 0.5 * clipped_error


def test_the_mean_at_rest_is_better_than_one_sample_and_starts_again_on_motion():
    """RestAverage: sigma / sqrt(n) where one sample is sigma off; needs 150 (sigma/tol)^2."""
    rng = np.random.default_rng(5)
    q_true = np.array([0.8, 0.36, 0.3, 0.3741657])
    q_true /= np.linalg.norm(q_true)
    sigma, tol = np.radians(0.5), np.radians(0.5)
    avg = RestAverage()
    from sphere_common.rotations import angle_between, quat_multiply, rotvec_to_quat
    singles = []
    for _ in range(300):
        q = quat_multiply(rotvec_to_quat(rng.normal(0.0, sigma, 3)), q_true)
        q = -q if rng.random() < 0.5 else q          # either sign of the same rotation
        singles.append(angle_between(q_true, q))
        stamp = 0.02 * len(singles)
        avg.add(Measurement(stamp, np.array([1.0, 2.0]) + rng.normal(0, 1e-3, 2), q,
                            np.zeros(3), np.zeros(3), 0.0, 1e-3, sigma), 0.005, tol)
        # the same odometry again (commands are faster than odometry): not a new sample
        avg.add(Measurement(stamp, np.array([1.0, 2.0]), q_true, np.zeros(3), np.zeros(3), 0.0,
                            1e-3, sigma), 0.005, tol)
    assert avg.needed == 150 and avg.ready and avg.count == 150
    xy, q = avg.pose()
    assert angle_between(q_true, q) < 0.2 * np.median(singles)
    assert np.linalg.norm(xy - [1.0, 2.0]) < 3e-4
    avg.add(Measurement(7.0, xy, q, np.zeros(3), np.zeros(3), 2 * REST_MOTION), 0.005, tol)
    assert avg.count == 0 and not avg.ready


def test_a_held_ball_comes_to_rest_with_odometry_slower_than_the_commands(sphere_robot):
    """Hold the goal exactly when every other command sees a 10 ms old measurement.

    Odometry at 50 Hz, commands at 100 Hz, as over ROS: the reference for a measurement is the
    plan at the measurement's own time, held at the end once the plan's clock got there (taken
    before the end, it alternated between two points 8 um apart and the held ball never came
    to rest). Judged by the simulator: at rest (1e-9 rad/s) within HOLD_PRECISION of the goal.
    """
    from sphere_control.execution import HOLD_PRECISION
    from sphere_sim.dynamics import Floor, kinematics
    from sphere_sim.realtime import RealTimeSim, SimSettings
    square = np.array([[0.0, 0.0], [0.3, 0.0], [0.3, 0.3], [0.0, 0.3]])
    ex = Execution()
    plan = ex.start(square, square[0], np.array([1.0, 0, 0, 0]), None, sphere_robot,
                    PlanOptions(), 0.0, Feedback(Gains(), 0.01, 3.0))
    sim = RealTimeSim(sphere_robot, Floor(), SimSettings(
        input_mode='speed', stream_follow='ideal', physics_rate_hz=1000.0, command_timeout=0.0))
    t, m, outcomes = 0.0, None, []
    for k in range(int(round((plan.duration + 8.0) / 0.01))):
        if k % 2 == 0:
            y = sim.y
            speed = float(np.linalg.norm(kinematics(sphere_robot, y)[0]))
            m = Measurement(t, y[0:2].copy(), y[2:6] / np.linalg.norm(y[2:6]), y[6:9].copy(),
                            y[12:15].copy(), measured_motion(speed, np.linalg.norm(y[6:9])))
        command, outcome = ex.command(t, m)
        outcomes += [outcome] if outcome is not None else []
        if command is not None:
            sim.command_speeds(command[0])
        sim.advance(0.01)
        t += 0.01
    assert len(outcomes) == 1 and outcomes[0].reached and ex.holding and ex.tracker.still
    # held still once within HOLD_PRECISION of the goal, at rest: it stays there
    assert np.linalg.norm(sim.y[0:2] - square[-1]) < HOLD_PRECISION
    assert np.linalg.norm(sim.y[6:9]) < 1e-9


def test_pairing_a_measurement_keeps_every_other_field():
    """Measurement.paired is dataclasses.replace of the rotor speeds (and the arrival time)."""
    from dataclasses import fields
    m = Measurement(1.5, np.array([0.1, 0.2]), np.array([1.0, 0.0, 0.0, 0.0]),
                    np.array([0.3, 0.4, 0.5]), None, 0.25, 1e-4, 2e-3, 7.0)
    w = np.array([10.0, -20.0, 30.0])
    for got, want in ((m.paired(w), replace(m, rotor_speed=w)),
                      (m.paired(w, 9.0), replace(m, rotor_speed=w, received=9.0))):
        for f in fields(Measurement):
            assert np.array_equal(getattr(got, f.name), getattr(want, f.name)), f.name
