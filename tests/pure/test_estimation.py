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
