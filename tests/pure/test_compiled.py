"""The compiled integrators (numba) against scipy's and the paper's closed forms.

The same right-hand side for all.
"""

import numpy as np
import pytest

from sphere_common.errors import SimulationError
from sphere_harness.paper_slalom import slalom_inputs
from sphere_sim.compiled import fixed_step_compiled, integrate_compiled, supports
from sphere_sim.dynamics import Floor, momentum_fixed, rest_state
from sphere_sim.inputs import CallableSpeeds, HermiteSpeeds, SplineVoltages
from sphere_sim.integrators import integrate_adaptive, Model, push

Q0 = (np.cos(0.3), np.sin(0.3) * 0.48, np.sin(0.3) * 0.6, np.sin(0.3) * 0.64)


def wavy_speeds(duration=2.0, n=401):
    """Smooth, non-trivial rotor speeds on all three rotors with their exact derivatives."""
    t = np.linspace(0.0, duration, n)
    f = np.array([1.3, 2.1, 0.7])
    a = np.array([60.0, -45.0, 30.0])
    w = a * np.sin(f * t[:, None]) + np.array([5.0, 0.0, -3.0])
    dw = a * f * np.cos(f * t[:, None])
    return t, w, dw


def spinning(robot, w0):
    y = rest_state(0.3, -0.2, Q0)
    y[6:9] = [1.0, -2.0, 0.5]
    y[12:15] = w0
    return y


def test_matches_scipy_with_floor_and_skewed_axes(sphere_robot):
    floor = Floor(rolling_resistance=0.01, spin_resistance=0.004)
    axes = np.array([[1.0, 0.0, 0.0], [0.6, 0.8, 0.0], [0.3, 0.3, np.sqrt(1 - 0.18)]])
    skewed = sphere_robot.replace(rotor_axes=tuple(map(tuple, axes)))
    for robot in (sphere_robot, skewed):
        t, w, dw = wavy_speeds()
        model = Model(robot, floor, speeds=HermiteSpeeds(t, w, dw))
        y0 = spinning(robot, w[0])
        out = np.linspace(0.0, 2.0, 21)
        ours = integrate_compiled(model, y0, out, rtol=1e-12, atol=1e-14)
        ref = integrate_adaptive(model, y0, out, rtol=1e-12, atol=1e-14)
        assert np.abs(ours.y[:, :9] - ref.y[:, :9]).max() < 1e-8
        np.testing.assert_allclose(ours.y[:, 12:15], w[::20], atol=1e-8 * np.abs(w).max())


def test_momentum_conserved_without_floor(sphere_robot):
    t, w, dw = wavy_speeds()
    model = Model(sphere_robot, speeds=HermiteSpeeds(t, w, dw))
    traj = integrate_compiled(model, spinning(sphere_robot, w[0]), np.linspace(0, 2, 41),
                              rtol=1e-12, atol=1e-14)
    m = np.array([momentum_fixed(sphere_robot, y) for y in traj.y])
    assert np.abs(m - m[0]).max() < 1e-10 * np.abs(m[0]).max()


def test_voltage_input_matches_scipy(sphere_robot):
    t = np.linspace(0.0, 1.5, 151)
    u = np.stack([6 * np.sin(2 * t), -4 * np.cos(3 * t), 3 * np.sin(t) ** 2], 1)
    model = Model(sphere_robot, Floor(bearing_friction=1e-5), mode='voltage',
                  voltages=SplineVoltages(t, u))
    y0 = rest_state(0.0, 0.0, Q0)
    out = np.linspace(0.0, 1.5, 16)
    ours = integrate_compiled(model, y0, out, rtol=1e-12, atol=1e-14)
    ref = integrate_adaptive(model, y0, out, rtol=1e-12, atol=1e-14)
    assert np.abs(ours.y[:, :9] - ref.y[:, :9]).max() < 1e-8
    assert np.abs(ours.y[:, 12:15] - ref.y[:, 12:15]).max() < 1e-6


def test_closed_form_slalom_end_point(paper_robot):
    """(5.10) sampled at 5,001 knots: the contact point ends at (0, 4 pi) to 1e-9 R."""
    t, w, dw, y0, end = slalom_inputs(paper_robot, 5001)
    model = Model(paper_robot, speeds=HermiteSpeeds(t, w, dw))
    traj = integrate_compiled(model, y0, np.linspace(0, 1, 11), rtol=1e-10, atol=1e-12)
    assert np.linalg.norm(traj.y[-1, :2] - end) < 1e-9 * paper_robot.radius
    x, y = traj.y[:, 0], traj.y[:, 1]
    np.testing.assert_allclose(x, -2.0 * np.sin(y), atol=1e-9)


def test_tolerance_controls_the_error(paper_robot):
    """Looser tolerances give larger errors; a tight one reaches the interpolation floor."""
    t, w, dw, y0, end = slalom_inputs(paper_robot, 201)
    model = Model(paper_robot, speeds=HermiteSpeeds(t, w, dw))
    ref = integrate_adaptive(model, y0, [0.0, 1.0], rtol=1e-12, atol=1e-14).y[-1]
    errors = [np.abs(integrate_compiled(model, y0, [0.0, 1.0], rtol=r, atol=r * 1e-2).y[-1]
                     - ref)[:2].max() for r in (1e-3, 1e-6, 1e-9)]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-6


def test_fixed_step_is_fourth_order(sphere_robot):
    t, w, dw = wavy_speeds(1.0, 1001)
    model = Model(sphere_robot, speeds=HermiteSpeeds(t, w, dw))
    y0 = spinning(sphere_robot, w[0])
    ref = integrate_compiled(model, y0, [0.0, 1.0], rtol=1e-13, atol=1e-15).y[-1]
    errors = [np.abs(fixed_step_compiled(model, y0, 0.0, h, round(1 / h)) - ref)[:9].max()
              for h in (0.02, 0.01, 0.005)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.5) and np.all(orders < 4.5), orders


def test_push_splits_the_run_like_scipy(sphere_robot):
    t, w, dw = wavy_speeds(1.0, 201)
    model = Model(sphere_robot, speeds=HermiteSpeeds(t, w, dw))
    y0 = spinning(sphere_robot, w[0])
    jumps = [push(sphere_robot, 0.4, [0.5, -0.2])]
    out = [0.0, 0.3, 0.5, 1.0]
    ours = integrate_compiled(model, y0, out, rtol=1e-12, atol=1e-14, jumps=jumps)
    ref = integrate_adaptive(model, y0, out, rtol=1e-12, atol=1e-14, jumps=jumps)
    assert np.abs(ours.y[:, :9] - ref.y[:, :9]).max() < 1e-8
    m = [momentum_fixed(sphere_robot, y) for y in ours.y]
    np.testing.assert_allclose(m[2] - m[1], np.cross([0, 0, sphere_robot.radius],
                                                     [0.5, -0.2, 0.0]), atol=1e-9)


def test_unsupported_inputs_and_bad_arguments(sphere_robot):
    model = Model(sphere_robot, speeds=CallableSpeeds(lambda t: (np.zeros(3), np.zeros(3))))
    assert not supports(model)
    with pytest.raises(SimulationError, match='HermiteSpeeds'):
        integrate_compiled(model, rest_state(), [0.0, 1.0])
    t, w, dw = wavy_speeds()
    good = Model(sphere_robot, speeds=HermiteSpeeds(t, w, dw))
    assert supports(good)
    with pytest.raises(SimulationError, match='tolerances'):
        integrate_compiled(good, rest_state(), [0.0, 1.0], rtol=0.0)
    with pytest.raises(SimulationError, match='increasing'):
        integrate_compiled(good, rest_state(), [1.0, 0.0])
    with pytest.raises(SimulationError, match='positive'):
        fixed_step_compiled(good, rest_state(), 0.0, -1e-3, 10)


def test_non_finite_state_is_reported(sphere_robot):
    t, w, dw = wavy_speeds()
    model = Model(sphere_robot, speeds=HermiteSpeeds(t, w, dw))
    y0 = spinning(sphere_robot, w[0])
    y0[7] = np.inf
    with pytest.raises(SimulationError, match='non-finite'):
        integrate_compiled(model, y0, [0.0, 1.0])


def test_real_time_stepping_compiled_equals_python_and_reference(sphere_robot):
    """Check RealTimeSim's compiled stepping against the Python RK4 and an adaptive reference.

    Between events (commands, the watchdog's ramp, pushes, the end of a timed plan) it gives the
    Python RK4's states, and the timed plan's end matches an adaptive reference (the kink at the
    plan's end seen from one side per step).
    """
    from sphere_sim.realtime import RealTimeSim, SimSettings
    runs = {}
    for compiled in (False, True):
        for mode in ('speed', 'voltage'):
            sim = RealTimeSim(sphere_robot, Floor(rolling_resistance=0.01), SimSettings(
                input_mode=mode, command_timeout=0.3, stop_ramp_time=0.45,
                pushes=(0.333, 0.05, -0.02), compiled=compiled))
            for k in range(100):
                if k < 60:
                    if mode == 'speed':
                        sim.command_speeds(np.array([3.0 * k, -2.0 * k, 1.5 * k]))
                    else:
                        sim.command_voltages(np.array([6.0, -3.0, 2.0]) * np.sin(0.1 * k))
                sim.advance(0.0137)
            assert sim.stale
            runs[compiled, mode] = sim.y.copy()
    for mode in ('speed', 'voltage'):
        assert np.abs(runs[True, mode] - runs[False, mode]).max() < 1e-9, mode
    t, w, dw = wavy_speeds(1.0, 101)
    ends = {}
    for compiled in (False, True):
        settings = SimSettings(command_timeout=0.0, compiled=compiled)
        sim = RealTimeSim(sphere_robot, Floor(), settings)
        sim.advance(0.05)
        y0 = sim.y.copy()
        y0[12:15] = w[0]
        sim.y = y0.copy()
        sim.command_trajectory(t, w, dw)
        for _ in range(70):
            sim.advance(0.0171)
        ends[compiled] = (sim.t, sim.y.copy())
    spline = HermiteSpeeds(t, w, dw)
    model = Model(sphere_robot, speeds=CallableSpeeds(lambda s: spline(s - 0.05)))
    ref = integrate_adaptive(model, y0, [0.05, 1.05, ends[True][0]], rtol=1e-12, atol=1e-14)
    for compiled in (False, True):
        assert np.abs(ends[compiled][1][:9] - ref.y[-1][:9]).max() < 1e-8, compiled


def test_servo_is_a_mode_of_the_one_stepping_loop(sphere_robot):
    """Streamed setpoints followed by the first-order servo.

    RealTimeSim's loop with the compiled and the Python RK4 agree, and both match scipy's DOP853 on
    the same servo equation (the setpoint held from t = 0, a push at 0.3 s).
    """
    from sphere_sim.realtime import RealTimeSim, SimSettings
    setpoint = np.array([120.0, -80.0, 40.0])
    ends = {}
    for compiled in (True, False):
        sim = RealTimeSim(sphere_robot, Floor(rolling_resistance=0.01), SimSettings(
            stream_follow='servo', servo_time_constant=0.05, command_timeout=0.0,
            pushes=(0.3, 0.02, 0.01), compiled=compiled))
        sim.command_speeds(setpoint)
        for _ in range(40):
            sim.advance(0.0125)
        ends[compiled] = (sim.t, sim.y.copy())
    assert abs(ends[True][0] - 0.5) < 1e-12
    assert np.abs(ends[True][1] - ends[False][1]).max() < 1e-10
    model = Model(sphere_robot, Floor(rolling_resistance=0.01), 'servo',
                  setpoints=lambda t: setpoint, servo_tau=0.05)
    ref = integrate_adaptive(model, rest_state(), [0.0, 0.5], rtol=1e-12, atol=1e-14,
                             jumps=[push(sphere_robot, 0.3, [0.02, 0.01])])
    assert np.abs(ends[True][1][:9] - ref.y[-1][:9]).max() < 1e-8
    assert np.abs(ends[True][1][12:15] - ref.y[-1][12:15]).max() < 1e-6
    assert np.linalg.norm(ends[True][1][12:15]) > 0.9 * np.linalg.norm(setpoint)


def test_a_held_command_is_the_constant_table_and_a_non_finite_one_is_refused(sphere_robot):
    """HermiteSpeeds.held (one per streamed command) equals the two-sample constant table."""
    from sphere_sim.realtime import RealTimeSim, SimSettings
    w = np.array([40.0, -25.0, 10.0])
    held = HermiteSpeeds.held(w)
    table = HermiteSpeeds([0.0, 1.0], [w, w], [np.zeros(3), np.zeros(3)])
    for name in ('knots', 'values', 'slopes', 't_start', 't_end'):
        np.testing.assert_array_equal(getattr(held, name), getattr(table, name))
    for t in (0.0, 0.3, 1.0, 2.0):
        np.testing.assert_array_equal(held(t)[0], table(t)[0])
        np.testing.assert_array_equal(held(t)[1], table(t)[1])
    with pytest.raises(SimulationError, match='NaN or infinite'):
        HermiteSpeeds.held([1.0, np.nan, 0.0])
    sim = RealTimeSim(sphere_robot, Floor(), SimSettings(stream_follow='servo'))
    sim.command_speeds(np.array([np.inf, 0.0, 0.0]))
    with pytest.raises(SimulationError, match='NaN or infinite'):
        sim.advance(0.01)
