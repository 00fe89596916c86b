"""The scenario generator: reproducible, within its ranges, uniform orientations."""

import math

import numpy as np
import pytest

from sphere_common.param_table import validate_values
from sphere_common.robot import robot_from_flat
from sphere_common.rotations import angle_between
from sphere_harness.robots import load_robot
from sphere_harness.scenarios import generate, generate_many, Ranges
from sphere_sim.sim_params import SIM_TABLE

NOMINAL = load_robot('sphere')


def _turns(path):
    d = np.diff(path, axis=0)
    h = np.arctan2(d[:, 1], d[:, 0])
    return np.abs((np.diff(h) + np.pi) % (2 * np.pi) - np.pi)


def test_a_case_is_its_seed_and_index():
    a, b = generate(NOMINAL, 11, 5), generate(NOMINAL, 11, 5)
    assert a == b
    assert generate(NOMINAL, 11, 6) != a and generate(NOMINAL, 12, 5) != a
    # (independent of how many were drawn before, or in which order)
    assert generate_many(NOMINAL, 11, 8)[5] == a


def test_every_draw_is_within_the_issues_ranges():
    g = Ranges()
    cases = generate_many(NOMINAL, 3, 300)
    for c in cases:
        r = c.robot
        ratio = np.array(r.inertia) / np.array(NOMINAL.inertia)
        assert np.all(np.abs(ratio - 1) <= g.inertia + 1e-12)
        assert abs(r.mass / NOMINAL.mass - 1) <= g.mass + 1e-12
        for n, n0 in zip(np.array(r.rotor_axes), np.array(NOMINAL.rotor_axes)):
            assert abs(np.linalg.norm(n) - 1) < 1e-12
            assert math.acos(min(1.0, float(n @ n0))) <= g.axis_angle + 1e-9
        assert 0 <= c.servo_time_constant <= g.servo and 0 <= c.command_delay <= g.command_delay
        assert 0 <= c.odom_delay <= g.odom_delay and 0 <= c.delay_jitter <= g.jitter
        assert 0 <= c.rolling_resistance <= g.rolling_resistance
        assert 0 <= c.odom_noise_position <= g.noise_position
        assert 0 <= c.odom_noise_angle <= g.noise_angle
        assert g.push[0] <= np.hypot(*c.push_impulse) <= g.push[1]
        assert g.length[0] - 1e-9 <= c.length <= g.length[1] + 1e-9
        assert np.all(c.path_array[0] == 0.0)
        turns = _turns(c.path_array)
        if c.corners:     # every vertex a corner of 45-150 degrees
            assert len(c.path) in (3, 4, 5)
            assert np.all(turns >= math.radians(45) - 1e-9)
            assert np.all(turns <= math.radians(150) + 1e-9)
        else:             # the planner's 30-degree corner rule sees none
            assert turns.max() < math.radians(30)
    shares = np.mean([c.corners for c in cases])
    assert 0.4 < shares < 0.6
    # the ranges are used, not only bounded (each draw spreads over most of its range)
    servo = [c.servo_time_constant for c in cases]
    assert max(servo) > 0.9 * g.servo and min(servo) < 0.1 * g.servo


def test_required_orientations_are_uniform_on_so3():
    """Haar measure: E[q_i^2] = 1/4, the rotation angle has density (1 - cos t) / pi."""
    qs = np.array([c.orientation for c in generate_many(NOMINAL, 5, 2000)])
    np.testing.assert_allclose(np.abs(np.linalg.norm(qs, axis=1)), 1.0, atol=1e-12)
    second = (qs ** 2).mean(axis=0)
    assert np.all(np.abs(second - 0.25) < 0.02), second
    angles = np.array([angle_between(np.array([1.0, 0, 0, 0]), q) for q in qs])
    # mean angle of a uniform rotation: pi/2 + 2/pi; its std: sqrt(pi^2/3 - 1/2 ... ) ~ 0.68
    assert abs(angles.mean() - (math.pi / 2 + 2 / math.pi)) < 0.05
    # the CDF at pi/2: (t - sin t) / pi = 1/2 - 1/pi
    assert abs(np.mean(angles < math.pi / 2) - (0.5 - 1 / math.pi)) < 0.03


def test_sim_parameters_are_the_simulators_and_build_the_true_robot():
    c = generate(NOMINAL, 9, 2)
    params = c.sim_parameters(goal_sent=12.5)
    values = validate_values(SIM_TABLE, params)      # every name and value the sim takes
    built = robot_from_flat(values)       # (the axes normalised again: to round-off)
    np.testing.assert_allclose(built.rotor_axes, c.robot.rotor_axes, rtol=0, atol=1e-15)
    assert (built.inertia, built.mass, built.radius) == (
        c.robot.inertia, c.robot.mass, c.robot.radius)
    assert values['pushes'][0] == 12.5 + c.push_after
    assert values['stream_follow'] == ('servo' if c.servo_time_constant > 0 else 'ideal')
    assert c.summary()['length'] == c.length


def test_a_servo_faster_than_the_physics_step_is_refused_or_drawn_as_ideal():
    """The RK4 at 1 kHz diverges behind a 0.15 ms servo (seen as a crash of a generated case).

    The simulator refuses such a servo with the rate it would need; the generator draws a
    servo under 1 ms as ideal rotors.
    """
    from sphere_common.errors import ParameterError
    from sphere_sim.sim_params import check_sim, SIM_TABLE
    values = {spec.name: spec.default for spec in SIM_TABLE}
    values.update(stream_follow='servo', servo_time_constant=1.5e-4)
    with pytest.raises(ParameterError, match='raise physics_rate_hz to at least 3333'):
        check_sim(values)
    values.update(physics_rate_hz=4000.0)
    check_sim(values)
    nominal = load_robot('sphere')
    servos = [generate(nominal, 7, k).servo_time_constant for k in range(60)]
    assert 0.0 in servos and all(s == 0.0 or s >= 0.001 for s in servos)
