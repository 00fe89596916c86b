"""The simulator's dynamics: invariants, closed-form cross-checks, integrators, disturbances."""

import numpy as np
import pytest
from scipy.special import ellipeinc

from sphere_common.rotations import matrix_to_quat
from sphere_sim.dynamics import contact_matrix, energy, Floor, kinematics, momentum_fixed
from sphere_sim.dynamics import rest_state, rotation, slip
from sphere_sim.inputs import CallableSpeeds
from sphere_sim.integrators import FixedStep, integrate_adaptive, Model, push
from sphere_sim.realtime import RealTimeSim, SimSettings

Q0 = (np.cos(0.3), np.sin(0.3) * 0.48, np.sin(0.3) * 0.6, np.sin(0.3) * 0.64)


def constant(w):
    w = np.asarray(w, dtype=float)
    return CallableSpeeds(lambda t: (w, np.zeros(3)))


def spinning_state(robot, quat=Q0):
    """Return a state with Omega != 0 (M != 0) and spinning rotors."""
    y = rest_state(0.3, -0.2, quat)
    y[6:9] = [1.0, -2.0, 0.5]
    y[12:15] = [40.0, -25.0, 10.0]
    return y


def test_rest_stays_at_rest(sphere_robot):
    """No input, at rest: nothing moves."""
    y0 = rest_state(1.0, 2.0, Q0)
    traj = integrate_adaptive(Model(sphere_robot, speeds=constant([0, 0, 0])), y0,
                              np.linspace(0, 5, 11))
    np.testing.assert_array_equal(traj.y, np.repeat(y0[None], 11, axis=0))


def test_varying_rotors_conserve_momentum_in_fixed_axes(sphere_robot):
    """(2.10): M in fixed axes is constant whatever the rotors do (no floor friction)."""
    w = lambda t: (np.array([50 * np.sin(t), 30 * np.cos(2 * t), 20 * t]),  # noqa: E731
                   np.array([50 * np.cos(t), -60 * np.sin(2 * t), 20.0]))
    y0 = spinning_state(sphere_robot)
    y0[12:15] = w(0.0)[0]
    traj = integrate_adaptive(Model(sphere_robot, speeds=CallableSpeeds(w)), y0,
                              np.linspace(0, 4, 41), rtol=1e-12, atol=1e-14)
    m = np.array([momentum_fixed(sphere_robot, y) for y in traj.y])
    assert np.abs(m - m[0]).max() < 1e-10 * np.abs(m[0]).max()
    assert np.abs(m[0]).max() > 1e-3


def test_energy_constant_at_constant_rotor_speeds(sphere_robot):
    """Corrected remark after (2.10): (1/2)(Omega, A Omega) is conserved; (1/2)(M, Omega) not."""
    y0 = spinning_state(sphere_robot)
    traj = integrate_adaptive(Model(sphere_robot, speeds=constant(y0[12:15])), y0,
                              np.linspace(0, 6, 61), rtol=1e-12, atol=1e-14)
    e = np.array([energy(sphere_robot, y) for y in traj.y])
    assert np.abs(e - e[0]).max() < 1e-10 * e[0]
    k = sphere_robot.rotor_inertia * sphere_robot.N.T @ y0[12:15]
    printed = np.array([0.5 * (contact_matrix(sphere_robot, rotation(y[2:6])[2]) @ y[6:9] + k)
                        @ y[6:9] for y in traj.y])
    assert np.abs(printed - printed[0]).max() > 1e-6 * abs(printed[0])


def test_no_slip_and_orthonormality(sphere_robot):
    """The constraint (2.1) holds to round-off and the rotation stays orthonormal."""
    y0 = spinning_state(sphere_robot)
    traj = integrate_adaptive(Model(sphere_robot, speeds=constant(y0[12:15])), y0,
                              np.linspace(0, 6, 61))
    for y in traj.y:
        dxy, _ = kinematics(sphere_robot, y)
        assert slip(sphere_robot, y, dxy) < 1e-15
        rq = rotation(y[2:6])
        assert np.abs(rq @ rq.T - np.eye(3)).max() < 1e-14


def test_constant_momentum_from_rest_gives_steady_motion(sphere_robot):
    """Rotors stepped from rest to constant K: Omega = -A(gamma)^-1 K at all times (M = 0)."""
    sim = RealTimeSim(sphere_robot, Floor(), SimSettings(command_timeout=0.0))
    w = np.array([80.0, -40.0, 60.0])
    sim.command_speeds(w)
    k = sphere_robot.rotor_inertia * sphere_robot.N.T @ w
    for _ in range(5):
        sim.advance(0.2)
        gamma = rotation(sim.y[2:6])[2]
        expected = -np.linalg.solve(contact_matrix(sphere_robot, gamma), k)
        np.testing.assert_allclose(sim.y[6:9], expected, atol=1e-9 * np.abs(expected).max())
    assert np.abs(momentum_fixed(sphere_robot, sim.y)).max() < 1e-12


def test_closed_form_circle_traced(paper_robot):
    """K(t) of (5.5), computed here and not by the planner, rolls the ball on the circle (5.2)."""
    i1, i2, i3 = paper_robot.inertia
    d, r, rho, smax = paper_robot.D, paper_robot.radius, 0.5, np.pi
    ri = paper_robot.rotor_inertia

    def k_of_t(t):
        s = smax * np.sin(np.pi * t / 2) ** 2
        sd = smax * np.pi / 2 * np.sin(np.pi * t)
        sdd = smax * np.pi ** 2 / 2 * np.cos(np.pi * t)
        f = np.array([i1 / rho * np.sin(s / r), i2 / rho * np.cos(s / r), (i3 + d) / r])
        df = np.array([i1 / rho / r * np.cos(s / r), -i2 / rho / r * np.sin(s / r), 0.0])
        return -sd * f, -(sdd * f + sd ** 2 * df)

    def speeds(t):
        k, dk = k_of_t(t)
        return k / ri, dk / ri   # identity rotor axes in paper.yaml

    # start aligned: body e1 along -x, gamma = e2 (docs/model.md, circle example)
    q0 = (0.5 ** 0.5, 0.5 ** 0.5, 0.0, 0.0)
    y0 = rest_state(0.0, 0.5, q0)
    t = np.linspace(0, 1, 101)
    traj = integrate_adaptive(Model(paper_robot, speeds=CallableSpeeds(speeds)), y0, t,
                              rtol=1e-12, atol=1e-14)
    s = smax * np.sin(np.pi * t / 2) ** 2
    expected = np.stack([-rho * np.sin(s / rho), rho * np.cos(s / rho)], 1)
    np.testing.assert_allclose(traj.y[:, 0:2], expected, atol=1e-9)


def test_closed_form_slalom_traced(paper_robot):
    """K(t) of (5.10), computed here, rolls the ball on the sinusoid x = -2 sin(y)."""
    i1, i2, i3 = paper_robot.inertia
    d, r, rho, nu, n = paper_robot.D, paper_robot.radius, 2.0, 1.0, 2
    ri = paper_robot.rotor_inertia

    def k_of_tau(tau, td):
        s = np.sqrt(nu ** 2 + rho ** 2) * ellipeinc(tau, rho ** 2 / (nu ** 2 + rho ** 2))
        den = nu ** 2 + rho ** 2 * np.cos(tau) ** 2
        f = nu * rho * np.sin(tau) / den
        return td * np.array([f * i1 * np.sin(s / r), f * i2 * np.cos(s / r),
                              -np.sqrt(den) * (i3 + d) / r])

    def speeds(t):
        h = 1e-6
        tau = lambda x: 2 * np.pi * n * np.sin(np.pi * x / 2) ** 2  # noqa: E731
        td = lambda x: 2 * np.pi * n * np.pi / 2 * np.sin(np.pi * x)  # noqa: E731
        k = k_of_tau(tau(t), td(t))
        dk = (k_of_tau(tau(t + h), td(t + h)) - k_of_tau(tau(t - h), td(t - h))) / (2 * h)
        return k / ri, dk / ri

    # aligned start: gamma = e2, body e1 along -r_tau(0) = (2, -1) / sqrt(5)
    tp = np.array([-2.0, 1.0, 0.0]) / np.sqrt(5.0)
    rq = np.column_stack([-tp, [0.0, 0.0, 1.0], np.cross(-tp, [0.0, 0.0, 1.0])])
    y0 = rest_state(0.0, 0.0, tuple(matrix_to_quat(rq)))
    t = np.linspace(0, 1, 201)
    traj = integrate_adaptive(Model(paper_robot, speeds=CallableSpeeds(speeds)), y0, t,
                              rtol=1e-11, atol=1e-13)
    x, yy = traj.y[:, 0], traj.y[:, 1]
    np.testing.assert_allclose(x, -rho * np.sin(yy / nu), atol=1e-6)
    assert yy[-1] == pytest.approx(2 * np.pi * n * nu, abs=1e-6)


def test_fixed_step_converges_to_adaptive_at_fourth_order(sphere_robot):
    """RK4 against DOP853: halving the step divides the error by about 16."""
    y0 = spinning_state(sphere_robot)
    model = Model(sphere_robot, speeds=constant(y0[12:15]))
    ref = integrate_adaptive(model, y0, [0.0, 1.0], rtol=1e-13, atol=1e-15).y[-1]
    errors = []
    for h in (0.02, 0.01, 0.005):
        errors.append(np.abs(FixedStep(model, y0, 0.0, h).run(1.0).y[-1] - ref)[:9].max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.7) and np.all(orders < 4.5), orders


def test_rolling_resistance_dissipates(sphere_robot):
    """With rolling and spin resistance the energy at constant rotor speeds decreases."""
    y0 = spinning_state(sphere_robot)
    floor = Floor(rolling_resistance=0.01, spin_resistance=0.005)
    traj = integrate_adaptive(Model(sphere_robot, floor, speeds=constant(y0[12:15])), y0,
                              np.linspace(0, 3, 31))
    e = np.array([energy(sphere_robot, y) for y in traj.y])
    assert np.all(np.diff(e) < 0)


def test_push_changes_momentum_by_its_moment(sphere_robot):
    """A push J at the centre changes M (fixed axes) by (R z) x J and nothing else."""
    y0 = spinning_state(sphere_robot)
    impulse = np.array([0.3, -0.1])
    model = Model(sphere_robot, speeds=constant(y0[12:15]))
    traj = integrate_adaptive(model, y0, [0.0, 0.49, 0.51, 1.0],
                              jumps=[push(sphere_robot, 0.5, impulse)], rtol=1e-12, atol=1e-14)
    m = [momentum_fixed(sphere_robot, y) for y in traj.y]
    np.testing.assert_allclose(m[1], m[0], atol=1e-10)
    expected = np.cross([0, 0, sphere_robot.radius], [impulse[0], impulse[1], 0.0])
    np.testing.assert_allclose(m[2] - m[1], expected, atol=1e-10)
    np.testing.assert_allclose(m[3], m[2], atol=1e-10)


def test_ideal_stream_conserves_momentum_and_watchdog_stops(sphere_robot):
    """Setpoint steps keep M = 0; stale commands ramp the rotors to zero and the ball stops."""
    sim = RealTimeSim(sphere_robot, Floor(), SimSettings(command_timeout=0.2,
                                                         stop_ramp_time=0.5))
    for k in range(20):
        sim.command_speeds(np.array([5.0 * k, -3.0 * k, 2.0 * k]))
        sim.advance(0.01)
        assert np.abs(momentum_fixed(sphere_robot, sim.y)).max() < 1e-12
    assert np.abs(sim.y[6:9]).max() > 0.1
    sim.advance(1.0)
    assert sim.stale
    np.testing.assert_allclose(sim.y[12:15], 0.0, atol=1e-12)
    assert np.abs(sim.y[6:9]).max() < 1e-10
