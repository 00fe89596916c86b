"""Online estimates of what the config gets wrong: the rotors' lag and delay.

The data come from the simulator (RK4 of the full ball-and-rotor dynamics, the servo a mode of
its right-hand side, the delay its command queue), which shares no code with the estimator.
"""

import numpy as np
import pytest

from sphere_control.estimation import estimate_rotor_response, NotIdentifiable, TAU_FLOOR
from sphere_sim.dynamics import Floor
from sphere_sim.realtime import RealTimeSim, SimSettings


def _run(robot, tau, delay, seconds=3.0, noise=0.1, seed=0, excite=True):
    """Stream random-walk setpoints at 100 Hz; sample the rotor speeds at 50 Hz (stamped)."""
    rng = np.random.default_rng(seed)
    follow = 'servo' if tau > 0 else 'ideal'
    sim = RealTimeSim(robot, Floor(rolling_resistance=0.005), SimSettings(
        stream_follow=follow, servo_time_constant=max(tau, 1e-3), command_timeout=0.0,
        command_delay=delay, compiled=False))
    u = np.zeros(3)
    cmd_t, cmd_u, meas_t, meas_w = [], [], [], []
    for k in range(int(round(seconds / 0.01))):
        t = k * 0.01
        if excite:
            u = np.clip(u + rng.normal(0.0, 25.0, 3), -300.0, 300.0)
        sim.command_speeds(u)
        cmd_t.append(t)
        cmd_u.append(u.copy())
        if k % 2 == 0:
            meas_t.append(sim.t)
            meas_w.append(sim.y[12:15] + rng.normal(0.0, noise, 3))
        sim.advance(0.01)
    return np.array(cmd_t), np.array(cmd_u), np.array(meas_t), np.array(meas_w)


@pytest.mark.parametrize('tau, delay', [(0.03, 0.015), (0.05, 0.0), (0.01, 0.02),
                                        (0.02, 0.007)])
def test_known_lag_and_delay_are_recovered_within_ten_percent(sphere_robot, tau, delay):
    est = estimate_rotor_response(*_run(sphere_robot, tau, delay))
    assert abs(est.time_constant - tau) <= 0.1 * tau, est
    # (the simulator applies a command on the first 1 ms physics step at or after its time)
    assert abs(est.delay - delay) <= max(0.1 * delay, 1e-3), est
    assert est.time_constant_sigma < 0.1 * tau and est.residual < 0.5
    assert not est.differs_from(tau, delay, tolerance=0.005)
    assert est.differs_from(tau + 0.02, delay, tolerance=0.005)


def test_ideal_rotors_read_as_no_lag_and_the_delay_to_its_period(sphere_robot):
    """An ideal rotor sampled on the command grid tells its delay only to a command period.

    (Any delay in (10, 20] ms gives the same samples here; the estimate says so with its
    standard deviation instead of a false digit.)
    """
    est = estimate_rotor_response(*_run(sphere_robot, 0.0, 0.012))
    assert TAU_FLOOR <= est.time_constant < 2e-3, est
    assert 1e-3 < est.delay_sigma <= 0.006, est
    assert abs(est.delay - 0.012) <= 2 * est.delay_sigma + 1e-3, est


def test_a_window_without_excitation_gives_no_estimate(sphere_robot):
    with pytest.raises(NotIdentifiable, match='no excitation'):
        estimate_rotor_response(*_run(sphere_robot, 0.03, 0.01, excite=False))
    cmd_t, cmd_u, t, w = _run(sphere_robot, 0.03, 0.01, seconds=0.2)
    with pytest.raises(NotIdentifiable, match='samples'):
        estimate_rotor_response(cmd_t, cmd_u, t, w)


def _rolling(truth, config, floor=Floor(), omega_noise=0.0, seed=3, seconds=None):
    """Odometry samples (50 Hz) and rotor speeds of ``truth`` driven by a plan of ``config``.

    The ball rolls a 1.1 m path with a corner, open loop (the plan made for the config, so the
    true ball goes somewhere else: only the excitation matters here).
    """
    from sphere_control.planning import plan_waypoints, PlanOptions
    plan = plan_waypoints(np.array([[0.0, 0.0], [0.5, 0.1], [0.7, 0.6]]), config,
                          options=PlanOptions())
    sim = RealTimeSim(truth, floor, SimSettings(input_mode='speed', stream_follow='ideal',
                                                physics_rate_hz=1000.0, command_timeout=0.0))
    rng = np.random.default_rng(seed)
    rows = []
    t, end = 0.0, seconds if seconds is not None else plan.duration
    while t < end:
        sim.command_speeds(plan.sample(np.array([min(t, plan.duration)])).rotor_speed[0])
        sim.advance(0.02)
        t += 0.02
        y = sim.y
        rows.append((t, y[2:6] / np.linalg.norm(y[2:6]),
                     y[6:9] + rng.normal(0.0, omega_noise, 3), y[12:15].copy()))
    return [np.array([r[k] for r in rows]) for k in range(4)]


def _off(robot, seed):
    """Return a robot with inertia (+-8 %) and mass (+-6 %) off the config's, drawn from seed."""
    rng = np.random.default_rng(seed)
    return robot.replace(inertia=tuple(np.array(robot.inertia) * rng.uniform(0.92, 1.08, 3)),
                         mass=robot.mass * rng.uniform(0.94, 1.06))


@pytest.mark.parametrize('seed', [21, 22])
def test_the_balls_inertia_follows_from_its_conserved_momentum(sphere_robot, seed):
    """Without dissipation M = Rq (A Omega + K) is constant: I, m R^2 and M come out exact."""
    from sphere_control.estimation import estimate_ball_inertia
    truth = _off(sphere_robot, seed)
    est = estimate_ball_inertia(*_rolling(truth, sphere_robot), sphere_robot)
    np.testing.assert_allclose(est.inertia, truth.inertia, rtol=1e-8)
    assert est.d == pytest.approx(truth.D, rel=1e-8)
    np.testing.assert_allclose(est.momentum, 0.0, atol=1e-10)     # from rest: M = 0
    assert est.precise(1e-6)


def test_the_floor_is_estimated_with_the_inertia(sphere_robot):
    """Rolling and spin resistance make M drift; their coefficients come out with the inertia.

    The issue's floor (0.01 and 0.001 N m s), and Omega read with 0.01 rad/s of noise: the
    inertia within 2 % and inside three standard deviations, the floor within 2 %.
    """
    from sphere_control.estimation import estimate_ball_inertia
    truth = _off(sphere_robot, 23)
    data = _rolling(truth, sphere_robot, Floor(rolling_resistance=0.01, spin_resistance=0.001),
                    omega_noise=0.01)
    est = estimate_ball_inertia(*data, sphere_robot)
    err = np.abs(est.inertia - truth.inertia)
    assert np.all(err < 0.02 * np.array(truth.inertia))
    assert np.all(err < 3.0 * est.inertia_sigma + 1e-12)
    assert est.d == pytest.approx(truth.D, rel=0.02)
    assert est.floor[0] == pytest.approx(0.01, rel=0.02)
    assert est.floor[1] == pytest.approx(0.001, rel=0.02)


def test_rotor_axes_off_the_config_make_the_inertia_estimate_imprecise(sphere_robot):
    """Say it cannot tell (not precise) when the rotor axes are three degrees off the config's.

    K = i N^T omega with the config's axes is off by about 5 % of |K|, as large as A Omega:
    the standard deviations grow past the share the planner trusts (BALL_SIGMA_SHARE).
    """
    from sphere_common.rotations import quat_to_matrix, rotvec_to_quat
    from sphere_control.estimation import estimate_ball_inertia
    from sphere_control.goal_executor import BALL_SIGMA_SHARE
    tilt = quat_to_matrix(rotvec_to_quat(np.radians(3.0) * np.array([0.6, -0.8, 0.0])))
    truth = _off(sphere_robot, 24).replace(rotor_axes=tuple(
        tuple(float(v) for v in tilt @ np.array(a)) for a in sphere_robot.rotor_axes))
    est = estimate_ball_inertia(*_rolling(truth, sphere_robot), sphere_robot)
    assert not est.precise(BALL_SIGMA_SHARE)


def test_a_ball_that_hardly_turns_gives_no_inertia_estimate(sphere_robot):
    from sphere_control.estimation import estimate_ball_inertia
    t, q, w, speeds = _rolling(sphere_robot, sphere_robot, seconds=0.05)
    with pytest.raises(NotIdentifiable, match='odometry samples'):
        estimate_ball_inertia(t, q, w, speeds, sphere_robot)
    n = 100
    with pytest.raises(NotIdentifiable, match='angular velocity ranged'):
        estimate_ball_inertia(np.arange(n) * 0.02, np.tile([1.0, 0, 0, 0], (n, 1)),
                              np.full((n, 3), 0.01), np.zeros((n, 3)), sphere_robot)


def test_the_compiled_grid_sums_are_the_predictions_sums():
    """_rss_grid (compiled, every delay and time constant at once) against _predict one by one.

    Setpoint changes between samples, on a sample's stamp, two at one time; two samples with
    one stamp; samples before the first setpoint (NaN, as _predict has them).
    """
    from sphere_control.estimation import _pieces, _predict, _rss_grid
    rng = np.random.default_rng(5)
    cmd_t = np.arange(0.0, 2.0, 0.01)
    cmd_t = np.sort(np.concatenate([cmd_t, [cmd_t[50]]]))
    cmd_u = np.cumsum(rng.normal(0.0, 3.0, (cmd_t.size, 3)), axis=0)
    t = np.sort(np.concatenate([rng.uniform(0.2, 2.0, 90), [0.5, 0.813]]))
    w = rng.normal(0.0, 10.0, (t.size, 3))
    taus = np.array([1e-4, 0.003, 0.02, 0.1, 0.3])
    delays = np.array([0.0, 0.013, 0.05])

    def want(t, w):
        return [[float(np.sum((_predict(_pieces(cmd_t, cmd_u, t, d), w, t, tau) - w[1:]) ** 2))
                 for tau in taus] for d in delays]
    np.testing.assert_allclose(_rss_grid(cmd_t, cmd_u, t, w, delays, taus), want(t, w),
                               rtol=1e-11)
    t2 = np.insert(t, 10, t[10])
    w2 = np.insert(w, 10, w[10], axis=0)
    np.testing.assert_allclose(_rss_grid(cmd_t, cmd_u, t2, w2, delays, taus), want(t2, w2),
                               rtol=1e-11)
    early = np.concatenate([[0.001, 0.002], t])
    we = np.vstack([w[:2], w])
    got, expected = _rss_grid(cmd_t, cmd_u, early, we, delays, taus), want(early, we)
    np.testing.assert_allclose(got[0], expected[0], rtol=1e-11)
    assert np.all(np.isnan(got[1:])) and np.all(np.isnan(expected[1:]))
