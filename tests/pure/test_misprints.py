"""The paper's misprints, shown numerically.

The printed form fails where the corrected one, which the code uses, holds (docs/model.md,
"Misprints").

Each check integrates equations of motion with scipy; the printed variants are written here
from the printed formulas, the corrected ones are the simulator's and the planner's own.
"""

import numpy as np
from scipy.integrate import solve_ivp

from sphere_control.control_law import spin_momentum
from sphere_control.motor import voltages
from sphere_sim.dynamics import contact_matrix, energy, kinematics, momentum_fixed
from sphere_sim.dynamics import rest_state, rotation
from sphere_sim.inputs import CallableSpeeds
from sphere_sim.integrators import integrate_adaptive, Model

Q0 = (np.cos(0.3), np.sin(0.3) * 0.48, np.sin(0.3) * 0.6, np.sin(0.3) * 0.64)
W = np.array([40.0, -25.0, 10.0])      # constant rotor speeds [rad/s]


def _spinning(robot):
    y = rest_state(0.3, -0.2, Q0)
    y[6:9] = [1.0, -2.0, 0.5]
    y[12:15] = W
    return y


def _printed_2_6(robot):
    """(2.6) as printed: A Omega' = (I Omega x K) x Omega - K' (constant rotor speeds)."""
    k = robot.rotor_inertia * robot.N.T @ W

    def rhs(t, y):
        om = y[6:9]
        gamma = rotation(y[2:6])[2]
        dom = np.linalg.solve(contact_matrix(robot, gamma),
                              np.cross(np.cross(robot.I @ om, k), om))
        dxy, dq = kinematics(robot, y)
        return np.concatenate([dxy, dq, dom, W, np.zeros(3)])
    return rhs


def test_2_6_the_printed_right_hand_side_does_not_conserve_momentum(sphere_robot):
    """Check that (I Omega + K) x Omega keeps M (2.9) constant; (I Omega x K) x Omega does not."""
    y0 = _spinning(sphere_robot)
    t = np.linspace(0.0, 3.0, 31)
    model = Model(sphere_robot, speeds=CallableSpeeds(lambda s: (W, np.zeros(3))))
    good = integrate_adaptive(model, y0, t).y
    bad = solve_ivp(_printed_2_6(sphere_robot), (0.0, 3.0), y0, t_eval=t, rtol=1e-10,
                    atol=1e-12).y.T
    m0 = momentum_fixed(sphere_robot, y0)
    drift_good = max(np.linalg.norm(momentum_fixed(sphere_robot, y) - m0) for y in good)
    drift_bad = max(np.linalg.norm(momentum_fixed(sphere_robot, y) - m0) for y in bad)
    print(f'M drift: corrected {drift_good:.2e}, printed {drift_bad:.2e} N m s '
          f'(|M| = {np.linalg.norm(m0):.3g})')
    assert drift_good < 1e-9 * np.linalg.norm(m0)
    assert drift_bad > 1e-2 * np.linalg.norm(m0)


#: Relative tolerance of the energy test's integration.
ENERGY_RTOL = 1e-12


def test_energy_is_half_omega_a_omega_not_half_m_omega(sphere_robot):
    """At constant rotor speeds (1/2)(Omega, A Omega) = (1/2)(M - K, Omega) is conserved.

    The printed (1/2)(M, Omega) is not.
    """
    y0 = _spinning(sphere_robot)
    model = Model(sphere_robot, speeds=CallableSpeeds(lambda s: (W, np.zeros(3))))
    ys = integrate_adaptive(model, y0, np.linspace(0.0, 3.0, 31), rtol=ENERGY_RTOL,
                            atol=ENERGY_RTOL * 1e-2).y
    k = sphere_robot.rotor_inertia * sphere_robot.N.T @ W
    good = np.array([energy(sphere_robot, y) for y in ys])
    printed = np.array([0.5 * (rotation(y[2:6]).T @ momentum_fixed(sphere_robot, y)) @ y[6:9]
                        for y in ys])
    via_m_minus_k = np.array([0.5 * (rotation(y[2:6]).T @ momentum_fixed(sphere_robot, y) - k)
                              @ y[6:9] for y in ys])
    print(f'relative spread: (Omega, A Omega)/2 {np.ptp(good) / good[0]:.1e}, '
          f'(M, Omega)/2 {np.ptp(printed) / abs(printed[0]):.1e}')
    # The integrator's error, not the machine, sets the conserved form's spread: a global
    # error of up to 1e3 local tolerances still leaves 1e7 between it and the printed form's.
    assert np.ptp(good) < 1e3 * ENERGY_RTOL * good[0]
    np.testing.assert_allclose(via_m_minus_k, good, rtol=1e-12)     # (an identity: round-off)
    assert np.ptp(printed) > 1e-2 * abs(printed[0])


def test_motor_voltages_need_n_inverse_transpose(sphere_robot):
    """Check u = c_u^-1 N^-T (K' + (c_v / i) K).

    Integrating the rotors i w' = c_u u - c_v w with these voltages gives back K = i N^T w; with
    N^-1 (as printed) it does not, unless N is symmetric (skewed axes here).
    """
    axes = np.array([[1.0, 0.0, 0.0], [0.6, 0.8, 0.0], [0.3, 0.3, np.sqrt(0.82)]])
    robot = sphere_robot.replace(rotor_axes=tuple(map(tuple, axes)))
    n, i = robot.N, robot.rotor_inertia
    assert np.abs(n - n.T).max() > 0.1

    def k_of(t):
        return np.array([0.02 * np.sin(t), 0.01 * (1 - np.cos(2 * t)), 0.015 * t * t])

    def dk_of(t):
        return np.array([0.02 * np.cos(t), 0.02 * np.sin(2 * t), 0.03 * t])

    def rotors(volts):
        def rhs(t, w):
            return (robot.c_u * volts(t) - robot.c_v * w) / i
        t = np.linspace(0.0, 2.0, 21)
        sol = solve_ivp(rhs, (0.0, 2.0), np.zeros(3), t_eval=t, rtol=1e-11, atol=1e-13)
        k = i * sol.y.T @ n                     # K = i N^T w, row by row
        return np.abs(k - np.array([k_of(s) for s in t])).max()

    def correct(t):
        return voltages(robot, k_of(t)[None], dk_of(t)[None], np.zeros((1, 3)), 'paper')[0]

    def printed(t):
        return np.linalg.solve(n, dk_of(t) + robot.c_v / i * k_of(t)) / robot.c_u

    good, bad = rotors(correct), rotors(printed)
    print(f'K error: N^-T {good:.1e}, N^-1 {bad:.1e} N m s')
    assert good < 1e-9 and bad > 1e-3


def test_spin_in_place_needs_the_minus_sign(sphere_robot):
    """Check the corrected (4.6): K = -mu I gamma0 turns the ball about the vertical in place.

    The ball turns with Omega = mu gamma0 without moving its contact point; the printed +mu I
    gamma0 turns it the other way (by -1.2 rad for a 1.2 rad turn).
    """
    robot = sphere_robot
    y0 = rest_state(0.0, 0.0, Q0)
    gamma0 = rotation(y0[2:6])[2]
    duration, turn = 2.0, 1.2                        # [s], [rad]

    def mu(t):
        s = np.clip(t / duration, 0, 1)
        return turn / duration * 2 * np.sin(np.pi * s) ** 2, \
            turn / duration ** 2 * 2 * np.pi * np.sin(2 * np.pi * s)

    def speeds(sign):
        def fn(t):
            m, dm = mu(t)
            k, dk = spin_momentum(robot.I, gamma0, np.array([m]), np.array([dm]))
            to_speed = np.linalg.inv(robot.N.T) / robot.rotor_inertia
            return sign * to_speed @ k[0], sign * to_speed @ dk[0]
        return CallableSpeeds(fn)

    t = np.linspace(0.0, duration, 41)
    results = {}
    for sign in (1, -1):          # 1: the law as implemented, -1: the printed sign
        ys = integrate_adaptive(Model(robot, speeds=speeds(sign)), y0, t).y
        q_rel = rotation(ys[-1, 2:6]) @ rotation(y0[2:6]).T
        angle = np.arctan2(q_rel[1, 0], q_rel[0, 0])    # rotation about the fixed z
        results[sign] = (angle, np.linalg.norm(ys[:, 0:2], axis=1).max())
    print(f'turn {turn} rad: corrected {results[1][0]:.6f} rad, moved '
          f'{results[1][1]:.1e} m; printed {results[-1][0]:.6f} rad, moved '
          f'{results[-1][1]:.1e} m')
    assert abs(results[1][0] - turn) < 1e-8 and results[1][1] < 1e-9
    assert abs(results[-1][0] + turn) < 1e-8
